"""The demos of a training run, prepared once for every model trained on them.

SLAP's trainer (`skills.slap.training`) and the PerAct baseline's
(`skills.baselines.peract_training`) start alike: every distinct instruction is embedded once,
the demos are split per skill into training and validation (`split_demos`: the same seed gives
both trainers the same split), the scene clouds are capped once for the models that read whole
scenes, and every checkpoint records the same facts about the demos (its "meta").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skills.slap.datasets import capped_scene, check_embeddings, keyframe_counts, split_demos
from skills.slap.demos import Demo
from skills.slap.language import InstructionEmbedder, MiniLMEmbedder, embed_all

# the capping generator's seed is [run seed, CAP_STREAM]: a stream of its own, apart from the split's
CAP_STREAM = 7


@dataclass(frozen=True, eq=False)
class TrainingDemos:
    """A run's demos, embedded and split.

    Fields:
        train, val: the demos as recorded, split per skill.
        embeddings: instruction -> (1 + T, 384) embedding, for every instruction in the demos.
        meta: what every checkpoint of the run records about its demos: "skills" (skill -> its
            most common keyframe count), "embedder" (the text model's name), "seed",
            "instructions" (skill -> its phrasings), "train_demos", "val_demos", "demos" (their
            provenance: split, seeds per skill, files; `provenance`).
    """

    train: list[Demo]
    val: list[Demo]
    embeddings: dict[str, np.ndarray]
    meta: dict

    def capped(self, max_points: int, seed: int) -> tuple[list[Demo], list[Demo]]:
        """(train, val) with every cloud uniformly capped to ``max_points`` (`capped_scene`), the
        training demos first, from one generator seeded by the run's seed."""
        rng = np.random.default_rng([seed, CAP_STREAM])
        train = [capped_scene(d, max_points, rng) for d in self.train]
        return train, [capped_scene(d, max_points, rng) for d in self.val]


TRAINING_SPLIT = "seen"


def refuse_unseen(demos: list[Demo]) -> None:
    """Training takes demonstrations of the seen split only (docs/DESIGN.md): the unseen split's
    apartments are what evaluations measure generalization on. Raises ValueError naming the
    skills and seeds of any other demo."""
    other = sorted({(d.skill, d.split, d.seed) for d in demos if d.split != TRAINING_SPLIT})
    if other:
        shown = ", ".join(f"{skill} seed {seed} ({split})" for skill, split, seed in other[:8])
        more = f" and {len(other) - 8} more" if len(other) > 8 else ""
        raise ValueError(f"{len(other)} demo(s) are not of the {TRAINING_SPLIT} split: {shown}{more}; training "
                         f"takes {TRAINING_SPLIT}-split demonstrations only (collect them with "
                         f"`agent demos collect --split {TRAINING_SPLIT}`)")


def provenance(demos: list[Demo], files: list[dict] | None = None) -> dict:
    """What a checkpoint records of the demos it was trained on: their split, each skill's
    seeds, and (where the caller read them from files) each file's path, size and sha256."""
    seeds: dict[str, list[int]] = {}
    for d in demos:
        seeds.setdefault(d.skill, []).append(int(d.seed))
    record = {"split": sorted({d.split for d in demos}), "seeds": {k: sorted(v) for k, v in sorted(seeds.items())}}
    if files is not None:
        record["files"] = files
    return record


def prepare_demos(demos: list[Demo], val_fraction: float, seed: int,
                  embedder: InstructionEmbedder | None = None, files: list[dict] | None = None) -> TrainingDemos:
    """Embed (``embedder``, MiniLM by default) and split ``demos``; raises ValueError for none and
    for demos of the unseen split (`refuse_unseen`). ``files`` describes the demo files they came
    from, for the checkpoints' provenance."""
    if not demos:
        raise ValueError("no demos to train on")
    refuse_unseen(demos)
    embedder = embedder or MiniLMEmbedder()
    embeddings = embed_all(embedder, (d.instruction for d in demos))
    check_embeddings(embeddings, demos)
    train, val = split_demos(demos, val_fraction, seed)
    phrasings: dict[str, set[str]] = {}
    for d in demos:
        phrasings.setdefault(d.skill, set()).add(d.instruction)
    meta = {"skills": keyframe_counts(demos), "embedder": embedder.name, "seed": seed,
            "instructions": {skill: sorted(texts) for skill, texts in phrasings.items()},
            "train_demos": len(train), "val_demos": len(val), "demos": provenance(demos, files)}
    return TrainingDemos(train, val, embeddings, meta)
