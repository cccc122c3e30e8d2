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
            "instructions" (skill -> its phrasings), "train_demos", "val_demos".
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


def prepare_demos(demos: list[Demo], val_fraction: float, seed: int,
                  embedder: InstructionEmbedder | None = None) -> TrainingDemos:
    """Embed (``embedder``, MiniLM by default) and split ``demos``; raises ValueError for none."""
    if not demos:
        raise ValueError("no demos to train on")
    embedder = embedder or MiniLMEmbedder()
    embeddings = embed_all(embedder, (d.instruction for d in demos))
    check_embeddings(embeddings, demos)
    train, val = split_demos(demos, val_fraction, seed)
    phrasings: dict[str, set[str]] = {}
    for d in demos:
        phrasings.setdefault(d.skill, set()).add(d.instruction)
    meta = {"skills": keyframe_counts(demos), "embedder": embedder.name, "seed": seed,
            "instructions": {skill: sorted(texts) for skill, texts in phrasings.items()},
            "train_demos": len(train), "val_demos": len(val)}
    return TrainingDemos(train, val, embeddings, meta)
