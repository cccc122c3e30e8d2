"""Procedurally generate (instruction, skill code) pairs for the 16 task families.

What it makes, per family (families.py) and from its templates (templates.py):

- ``train`` and ``test``: phrasings from the train templates filled with objects
  of the train object set; 10% of each family's samples are held out as ``test``.
- ``unseen-phrasing``: phrasings from held-out templates (never used in train),
  train objects only.
- ``unseen-objects``: train templates filled with at least one held-out object
  (a noun that appears nowhere in train).

Why it samples as it does: the combinations of templates, synonyms and nouns
run into the millions, so each family gets a target count (the paper's table by
default) spread as evenly as possible over its templates, so that a template
with three slots does not drown one with a single slot, such as "put away the
X". Within a template, distinct combinations are drawn without replacement.
Every instruction is unique across all splits and always maps to one plan.

Determinism: every random choice comes from ``random.Random`` streams seeded
with strings derived from the config seed, and all iteration is over ordered
tuples, so a seed always gives byte-identical files.

Files are written into a temporary directory next to the destination and
renamed into place at the end, so an interrupted run leaves nothing half-written.

One module for the generator's config, sampling and writing: the three depend on one
another's determinism (seeded streams, ordered iteration), which is easier to keep whole.
"""

from __future__ import annotations

import itertools
import json
import os
import random
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from tqdm import tqdm

from planner.families import FAMILIES, FAMILY_BY_ID, Family
from planner.grammar import SkillCall, format_call
from planner.templates import TEMPLATES, Template, agreement
from planner.vocabulary import (
    CORE_VOCABULARY,
    HOME_RECEPTACLES,
    HUMAN,
    NOUN_ALIASES,
    SIM_APARTMENT_OBJECTS,
    VOCABULARY,
    Vocabulary,
)

SPLITS = ("train", "test", "unseen-phrasing", "unseen-objects")
_POOLS = ("train", "unseen-phrasing", "unseen-objects")  # train and test share the "train" pool
STATS_FILE = "stats.json"
PAPER_FAMILY_COUNTS: Mapping[int, int] = MappingProxyType({fam.id: fam.paper_count for fam in FAMILIES})
_ALIAS_SHARE = 0.5  # how often a noun with everyday names is written with one of them


@dataclass(frozen=True)
class DatasetConfig:
    """What to generate.

    Attributes:
        seed: the one source of randomness; the same seed gives the same files.
        limit: if set, at most this many train+test samples per family (for quick
            runs and tests); the unseen splits shrink with it.
        test_fraction: share of each family's samples held out as ``test`` (the paper: 10%).
        unseen_fraction: size of each unseen split, as a share of the family's train+test count.
        held_out_object_fraction: share of the eligible objects (not core, not in the simulated
            apartment) of each X pool (plain movables, spillables, wipe tools) kept out of train.
        family_targets: train+test samples per family id; defaults to the paper's table.
    """

    seed: int = 0
    limit: int | None = None
    test_fraction: float = 0.1
    unseen_fraction: float = 0.05
    held_out_object_fraction: float = 0.1
    family_targets: Mapping[int, int] = field(default_factory=lambda: PAPER_FAMILY_COUNTS)

    def __post_init__(self) -> None:
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.limit is not None and (not isinstance(self.limit, int) or self.limit < 1):
            raise ValueError(f"limit must be a positive integer (samples per family), got {self.limit!r}")
        for name in ("test_fraction", "unseen_fraction", "held_out_object_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {value!r}")
        if unknown := sorted(set(self.family_targets) - set(FAMILY_BY_ID)):
            raise ValueError(
                f"family_targets names unknown families {unknown}; families are 1 to {len(FAMILIES)}"
            )
        for family_id, count in self.family_targets.items():
            if not isinstance(count, int) or count < 0:
                raise ValueError(f"family_targets[{family_id}] must be a non-negative integer, got {count!r}")
        object.__setattr__(self, "family_targets", MappingProxyType(dict(self.family_targets)))

    def target(self, family_id: int) -> int:
        """Train+test samples wanted for a family, after the limit."""
        wanted = self.family_targets.get(family_id, 0)
        return wanted if self.limit is None else min(wanted, self.limit)


@dataclass(frozen=True, slots=True)
class Sample:
    """One dataset line."""

    family: int
    instruction: str
    plan: tuple[str, ...]
    objects: tuple[str, ...]
    template: str

    def to_json(self) -> str:
        return json.dumps(
            {
                "family": self.family,
                "instruction": self.instruction,
                "plan": list(self.plan),
                "objects": list(self.objects),
                "template": self.template,
            },
            ensure_ascii=False,
        )


@dataclass(frozen=True)
class FamilyCounts:
    """Samples per split for one family, and what was wanted."""

    family: int
    name: str
    target: int
    counts: Mapping[str, int]

    @property
    def total(self) -> int:
        return sum(self.counts.values())


@dataclass(frozen=True)
class DatasetStats:
    """What a run produced; written as stats.json."""

    config: DatasetConfig
    families: tuple[FamilyCounts, ...]
    held_out_objects: tuple[str, ...]
    held_out_templates: tuple[str, ...]
    dropped_duplicates: int

    @property
    def split_totals(self) -> dict[str, int]:
        return {split: sum(fam.counts[split] for fam in self.families) for split in SPLITS}

    @property
    def total(self) -> int:
        return sum(self.split_totals.values())

    def to_dict(self) -> dict[str, object]:
        return {
            "seed": self.config.seed,
            "limit": self.config.limit,
            "test_fraction": self.config.test_fraction,
            "unseen_fraction": self.config.unseen_fraction,
            "total": self.total,
            "splits": self.split_totals,
            "families": [
                {"id": fam.family, "name": fam.name, "target": fam.target, "total": fam.total, **fam.counts}
                for fam in self.families
            ],
            "held_out_objects": list(self.held_out_objects),
            "held_out_templates": list(self.held_out_templates),
            "dropped_duplicates": self.dropped_duplicates,
        }

    def table(self) -> str:
        """The per-family count table, as printed by ``agent dataset generate``."""
        header = ("#", "family", *SPLITS, "total")
        rows = [
            (str(fam.family), fam.name, *(str(fam.counts[s]) for s in SPLITS), str(fam.total))
            for fam in self.families
        ]
        rows.append(("", "all families", *(str(self.split_totals[s]) for s in SPLITS), str(self.total)))
        widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]

        def line(row: Sequence[str]) -> str:
            cells = [row[0].rjust(widths[0]), row[1].ljust(widths[1])]
            cells += [cell.rjust(width) for cell, width in zip(row[2:], widths[2:], strict=True)]
            return "  ".join(cells)

        rule = "-" * len(line(header))
        return "\n".join([line(header), rule, *(line(row) for row in rows[:-1]), rule, line(rows[-1])])


def held_out_objects(config: DatasetConfig, vocabulary: Vocabulary = VOCABULARY) -> tuple[str, ...]:
    """The objects kept out of train for the unseen-objects split.

    Core nouns and the simulated apartment's objects are never held out: the robot
    meets them every day, so the planner must be trained on them.
    """
    protected = set(CORE_VOCABULARY.names) | set(SIM_APARTMENT_OBJECTS)
    special = set(vocabulary.spillable) | set(vocabulary.wipe_tools)
    pools = (
        tuple(name for name in vocabulary.movable if name not in special),
        vocabulary.spillable,
        vocabulary.wipe_tools,
    )
    rng = random.Random(f"slap-dataset:{config.seed}:held-out-objects")
    chosen: list[str] = []
    for pool in pools:
        eligible = [name for name in pool if name not in protected]
        count = round(config.held_out_object_fraction * len(eligible))
        if config.held_out_object_fraction > 0 and eligible:
            count = max(1, count)
        chosen.extend(sorted(rng.sample(eligible, count)))
    return tuple(chosen)


def allocate(total: int, capacities: Sequence[int], rng: random.Random) -> list[int]:
    """Spread ``total`` over bins as evenly as their capacities allow (water filling).

    Bins that fill up pass their share to the others; the remainder that does not
    divide evenly goes to bins in a seeded random order, so no template is favoured.
    """
    quotas = [0] * len(capacities)
    order = [i for i, cap in enumerate(capacities) if cap > 0]
    rng.shuffle(order)
    remaining = min(total, sum(capacities))
    while remaining > 0 and order:
        share = remaining // len(order)
        if share == 0:
            for i in order[:remaining]:
                quotas[i] += 1
            break
        for i in order:
            add = min(share, capacities[i] - quotas[i])
            quotas[i] += add
            remaining -= add
        order = [i for i in order if quotas[i] < capacities[i]]
    return quotas


@dataclass(frozen=True)
class _Source:
    """One template's part of a pool: its usable phrasings and slot combinations."""

    template: Template
    phrasings: tuple[str, ...]
    slots: tuple[str, ...]  # names of the combo entries (may include a derived "z")
    combos: Sequence[tuple[str, ...]]

    @property
    def capacity(self) -> int:
        return len(self.phrasings) * len(self.combos)


class _FamilyBuilder:
    """Turns a family's templates into samples; holds only per-family caches."""

    def __init__(
        self,
        fam: Family,
        vocabulary: Vocabulary,
        held_out: frozenset[str],
        train_phrasings: frozenset[str],
    ) -> None:
        self.family = fam
        self.vocabulary = vocabulary
        self.held_out = held_out
        self.train_phrasings = train_phrasings
        self._combos: dict[
            tuple[tuple[str, ...], bool], tuple[list[tuple[str, ...]], list[tuple[str, ...]]]
        ] = {}
        self._calls: dict[tuple[str, str], str] = {}
        # The plan's steps with the source rule applied: unnamed surface source -> goto(X) first.
        self._steps = {True: fam.steps, False: ((fam.steps[0][0], "x"), *fam.steps[1:])}

    def combos(
        self, template: Template
    ) -> tuple[tuple[str, ...], list[tuple[str, ...]], list[tuple[str, ...]]]:
        """(slot names, combos with train objects only, combos with a held-out object)."""
        slots = template.slots + (("z",) if template.put_away else ())
        key = (template.slots, template.put_away)
        if key not in self._combos:
            domains = [self.vocabulary.members(self.family.slot(slot).kind) for slot in template.slots]
            if template.put_away:
                homes = set(self.vocabulary.members(self.family.slot("z").kind))
                domains[0] = tuple(x for x in domains[0] if HOME_RECEPTACLES.get(x) in homes)
            distinct = [
                (slots.index(a), slots.index(b)) for a, b in self.family.distinct if {a, b} <= set(slots)
            ]
            seen: list[tuple[str, ...]] = []
            unseen: list[tuple[str, ...]] = []
            for combo in itertools.product(*domains):
                if template.put_away:
                    combo = (*combo, HOME_RECEPTACLES[combo[0]])
                if any(combo[a] == combo[b] for a, b in distinct):
                    continue
                (unseen if any(noun in self.held_out for noun in combo) else seen).append(combo)
            self._combos[key] = (seen, unseen)
        seen, unseen = self._combos[key]
        return slots, seen, unseen

    def sources(self, pool: str) -> list[_Source]:
        """The templates and combinations a pool draws from."""
        out = []
        for template in TEMPLATES:
            if template.family != self.family.id or template.held_out != (pool == "unseen-phrasing"):
                continue
            phrasings = template.phrasings
            if template.held_out:
                phrasings = tuple(p for p in phrasings if p not in self.train_phrasings)
            slots, seen, unseen = self.combos(template)
            out.append(_Source(template, phrasings, slots, unseen if pool == "unseen-objects" else seen))
        return out

    def _call(self, verb: str, noun: str) -> str:
        key = (verb, noun)
        text = self._calls.get(key)
        if text is None:
            text = self._calls[key] = format_call(SkillCall(verb, noun))
        return text

    def make(self, source: _Source, index: int, rng: random.Random) -> Sample:
        """Render sample ``index`` of a source: which phrasing and which combination."""
        combo_index, phrasing_index = divmod(index, len(source.phrasings))
        values = dict(zip(source.slots, source.combos[combo_index], strict=True))
        values[HUMAN] = HUMAN
        steps = self._steps[source.template.names_source]
        plan = tuple(self._call(verb, values[target]) for verb, target in steps)
        objects = tuple(dict.fromkeys(values[target] for _, target in steps if target != HUMAN))
        words = {slot: _surface(values[slot], rng) for slot in source.slots}
        words.update(agreement(values["x"]))
        instruction = source.phrasings[phrasing_index].format_map(words)
        return Sample(self.family.id, instruction, plan, objects, source.template.id)


def _surface(noun: str, rng: random.Random) -> str:
    """How an instruction writes a noun: the canonical name, or now and then an everyday alias."""
    aliases = NOUN_ALIASES.get(noun)
    if aliases and rng.random() < _ALIAS_SHARE:
        return rng.choice(aliases)
    return noun


@dataclass
class _Draw:
    """Draws distinct samples from a pool's sources into a shared instruction registry."""

    builder: _FamilyBuilder
    rng: random.Random
    registry: dict[str, tuple[str, ...]]
    on_sample: Callable[[], None]
    dropped: int = 0

    def __call__(self, sources: Sequence[_Source], target: int) -> list[Sample]:
        """``target`` distinct samples, spread over the sources by ``allocate``.

        Each source draws a few spare combinations beyond its quota; they replace
        samples whose instruction already exists (in any split or family).
        """
        quotas = allocate(target, [src.capacity for src in sources], self.rng)
        queues: list[Iterator[int]] = []
        for src, quota in zip(sources, quotas, strict=True):
            spare = min(src.capacity - quota, max(2, quota // 50)) if quota else 0
            queues.append(iter(self.rng.sample(range(src.capacity), quota + spare)))
        samples: list[Sample] = []
        for i, quota in enumerate(quotas):
            for _ in range(quota):
                if not self._take(sources[i], queues[i], samples):
                    break
        goal = sum(quotas)
        live = [i for i, quota in enumerate(quotas) if quota]
        while len(samples) < goal and live:
            still = []
            for i in live:
                if len(samples) >= goal:
                    break
                if self._take(sources[i], queues[i], samples):
                    still.append(i)
            live = still
        return samples

    def _take(self, source: _Source, queue: Iterator[int], samples: list[Sample]) -> bool:
        for index in queue:
            sample = self.builder.make(source, index, self.rng)
            if sample.instruction in self.registry:
                self.dropped += 1
                continue
            self.registry[sample.instruction] = sample.plan
            samples.append(sample)
            self.on_sample()
            return True
        return False


@dataclass(frozen=True)
class FamilyResult:
    """One family's samples by split, its counts and the duplicate draws it discarded."""

    counts: FamilyCounts
    samples: Mapping[str, tuple[Sample, ...]]
    dropped: int


def _unseen_target(config: DatasetConfig, target: int) -> int:
    if not target or not config.unseen_fraction:
        return 0
    return max(1, round(config.unseen_fraction * target))


def generate(
    config: DatasetConfig,
    vocabulary: Vocabulary = VOCABULARY,
    on_sample: Callable[[], None] | None = None,
) -> Iterator[FamilyResult]:
    """Generate the dataset family by family (a generator, so callers can stream to disk)."""
    held = frozenset(held_out_objects(config, vocabulary))
    train_phrasings = frozenset(p for t in TEMPLATES if not t.held_out for p in t.phrasings)
    registry: dict[str, tuple[str, ...]] = {}
    for fam in FAMILIES:
        rng = random.Random(f"slap-dataset:{config.seed}:family-{fam.id}")
        builder = _FamilyBuilder(fam, vocabulary, held, train_phrasings)
        draw = _Draw(builder, rng, registry, on_sample or (lambda: None))
        target = config.target(fam.id)
        seen = draw(builder.sources("train"), target)
        rng.shuffle(seen)
        n_test = round(config.test_fraction * len(seen))
        samples = {"train": tuple(seen[n_test:]), "test": tuple(seen[:n_test])}
        for pool in ("unseen-phrasing", "unseen-objects"):
            samples[pool] = tuple(draw(builder.sources(pool), _unseen_target(config, target)))
        counts = FamilyCounts(
            fam.id, fam.name, target, MappingProxyType({s: len(samples[s]) for s in SPLITS})
        )
        yield FamilyResult(counts, MappingProxyType(samples), draw.dropped)


def capacities(config: DatasetConfig, vocabulary: Vocabulary = VOCABULARY) -> dict[int, dict[str, int]]:
    """How many distinct samples each family's pools could yield (before cross-family dedup).

    Cheap enough to check that the targets are reachable without generating.
    """
    held = frozenset(held_out_objects(config, vocabulary))
    train_phrasings = frozenset(p for t in TEMPLATES if not t.held_out for p in t.phrasings)
    out = {}
    for fam in FAMILIES:
        builder = _FamilyBuilder(fam, vocabulary, held, train_phrasings)
        out[fam.id] = {pool: sum(src.capacity for src in builder.sources(pool)) for pool in _POOLS}
    return out


def expected_total(config: DatasetConfig) -> int:
    """An upper bound on the samples a run yields, for the progress bar."""
    return sum(config.target(fam.id) + 2 * _unseen_target(config, config.target(fam.id)) for fam in FAMILIES)


def write_dataset(
    out: Path | str,
    config: DatasetConfig,
    *,
    overwrite: bool = False,
    progress: bool = True,
    vocabulary: Vocabulary = VOCABULARY,
) -> DatasetStats:
    """Generate the dataset into ``out`` (one JSONL file per split, plus stats.json).

    Refuses to replace a non-empty ``out`` unless ``overwrite``. Writes into a
    temporary sibling directory and renames it into place only when complete.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise FileExistsError(f"{out} is not empty")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        tmp.chmod(0o777 & ~_umask())  # mkdtemp makes it private; the dataset should not be
        bar = tqdm(
            total=expected_total(config), unit="sample", desc="dataset", disable=not progress, leave=False
        )
        families: list[FamilyCounts] = []
        dropped = 0
        handles = {split: (tmp / f"{split}.jsonl").open("w", encoding="utf-8") for split in SPLITS}
        try:
            for result in generate(config, vocabulary, on_sample=bar.update):
                families.append(result.counts)
                dropped += result.dropped
                for split, samples in result.samples.items():
                    handles[split].writelines(sample.to_json() + "\n" for sample in samples)
        finally:
            for handle in handles.values():
                handle.close()
            bar.close()
        stats = DatasetStats(
            config=config,
            families=tuple(families),
            held_out_objects=held_out_objects(config, vocabulary),
            held_out_templates=tuple(t.id for t in TEMPLATES if t.held_out),
            dropped_duplicates=dropped,
        )
        (tmp / STATS_FILE).write_text(json.dumps(stats.to_dict(), indent=2) + "\n", encoding="utf-8")
        _replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return stats


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _replace_dir(new: Path, out: Path) -> None:
    """Move ``new`` to ``out``; an existing ``out`` is moved aside first and deleted after."""
    if not out.exists():
        os.replace(new, out)
        return
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    os.replace(out, old)
    os.replace(new, out)
    shutil.rmtree(old, ignore_errors=True)


def read_split(path: Path | str) -> Iterator[dict[str, object]]:
    """Read one JSONL split file back, line by line."""
    with Path(path).open(encoding="utf-8") as handle:
        for line in handle:
            if line.strip():
                yield json.loads(line)


__all__ = [
    "SPLITS",
    "DatasetConfig",
    "DatasetStats",
    "FamilyCounts",
    "FamilyResult",
    "Sample",
    "allocate",
    "capacities",
    "generate",
    "held_out_objects",
    "read_split",
    "write_dataset",
]
