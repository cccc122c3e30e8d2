"""The planner benchmark: the paper's table (verb, noun, accuracy, task correctness, latency).

Cases come from a split of the default dataset or from any case file in the
docs/SKILLS.md format. ``limit`` keeps the run short without letting family 4 (half
of every split) swamp the others: the cases are spread as evenly as possible
over the families (``dataset.allocate``), drawn with a seeded RNG. The overall
row pools the chosen cases, so it is family-balanced; the split-weighted task
correctness (each family's correctness weighted by its share of the split) is
reported next to it.

``recovery`` scores replanning instead: each chosen case's plan, in the order the
executor runs it, fails at a seeded random call in a way that call can fail
(`planner.recovery.recovery_case`), and the planner's answer to that recovery case
is scored against the calls truly left.

Latency is wall-clock seconds of ``Planner.plan_with_details`` per case: input
gate, retrieval (icl), prompt, constrained decoding and plan checks. One
warm-up call before the timed cases is not counted. A refused instruction
(``PlannerInputError``) scores as an empty plan and is counted as rejected.
"""

from __future__ import annotations

import contextlib
import random
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from planner.cache import CaseRecord, Log, dataset_dir, log_to_stderr, read_cases
from planner.dataset import allocate
from planner.families import FAMILY_BY_ID
from planner.gate import PlannerInputError
from planner.grammar import Plan, SkillCodeError, plan_from_lines
from planner.llm_planner import EXAMPLE_SOURCES, MODES, Planner, PlannerConfig
from planner.recovery import Recovery, recovery_case
from planner.scheduling import hands_free
from planner.scoring import Latency, Metrics, PlanScore, aggregate, latency_summary, score_plan

BENCH_SPLITS = ("test", "unseen-phrasing", "unseen-objects")
WARM_UP = "move the mug from the table to the desk"


class CaseFileError(ValueError):
    """A case file that cannot be read; the message names the line and what a case looks like."""


def load_case_file(path: Path | str) -> list[CaseRecord]:
    """Read and check a JSONL case file: each line ``{"instruction": ..., "plan": [...]}`` (``family`` optional)."""
    import json

    path = Path(path)
    if not path.is_file():
        raise CaseFileError(f"{path}: no such case file")
    shape = 'each line a JSON object {"instruction": "...", "plan": ["goto(\\"table\\")", ...]}'
    cases = []
    with path.open(encoding="utf-8") as handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as err:
                raise CaseFileError(f"{path}:{number}: not JSON ({err.msg}); expected {shape}") from None
            if not isinstance(row, dict) or not isinstance(row.get("instruction"), str):
                raise CaseFileError(f"{path}:{number}: missing the instruction text; expected {shape}")
            if not row["instruction"].strip():
                raise CaseFileError(f"{path}:{number}: the instruction is empty")
            try:
                plan_from_lines(row.get("plan"))
            except SkillCodeError as err:
                raise CaseFileError(f"{path}:{number}: bad plan: {err}; expected {shape}") from None
            family = row.get("family")
            if family is not None and family not in FAMILY_BY_ID:
                raise CaseFileError(f"{path}:{number}: unknown family {family!r}; families are 1 to 16")
            cases.append(CaseRecord(row["instruction"], tuple(row["plan"]), family, row.get("template")))
    if not cases:
        raise CaseFileError(f"{path}: no cases; expected {shape}")
    return cases


def choose_cases(cases: Sequence[CaseRecord], limit: int | None, seed: int = 0) -> list[CaseRecord]:
    """At most ``limit`` cases, spread evenly over families, in a seeded order (all when ``limit`` is None)."""
    if limit is None or limit >= len(cases):
        return list(cases)
    groups: dict[int | None, list[CaseRecord]] = {}
    for case in cases:
        groups.setdefault(case.family, []).append(case)
    keys = sorted(groups, key=lambda k: (k is None, k or 0))
    rng = random.Random(f"slap-planner-bench:{seed}")
    quotas = allocate(limit, [len(groups[k]) for k in keys], rng)
    chosen = []
    for key, quota in zip(keys, quotas, strict=True):
        chosen.extend(rng.sample(groups[key], quota))
    return chosen


@dataclass(frozen=True)
class PlannerBenchConfig:
    """One benchmark run.

    Attributes:
        mode: ``lora`` or ``icl``.
        split: dataset split to score (ignored when ``cases`` is given).
        cases: a case file (docs/SKILLS.md JSONL format) instead of a split.
        limit: at most this many cases, spread over families.
        seed: seeds the choice of cases.
        examples: in-context examples: ``structure`` or ``similar`` (retrieved by the instruction's
            structure or as written) or ``oracle-family`` (the paper's setting).
        shots: in-context examples per prompt.
        model: base checkpoint folder (default SmolLM2-135M-Instruct).
        adapter: LoRA adapter folder (default: the shipped adapter).
        precision: ``auto`` (bf16 where the CPU runs it natively, else fp32), ``bf16`` or ``fp32`` inference.
        draft: verify a retrieved plan guess instead of decoding every decision (same plans, faster).
        threads: torch threads (the machine has 2 shared cores; 1 is faster when the other is busy).
        data: a dataset folder from ``agent dataset generate`` (default: the cached default dataset).
        cache: cache root.
        recovery: score replanning after a failure (module docstring) instead of first plans.
    """

    mode: str = "lora"
    split: str = "test"
    cases: str | None = None
    limit: int | None = None
    seed: int = 0
    examples: str = "structure"
    shots: int = 5
    model: str | None = None
    adapter: str | None = None
    precision: str = "auto"
    draft: bool = True
    threads: int = 1
    data: str | None = None
    cache: str | None = None
    recovery: bool = False

    def __post_init__(self) -> None:
        if self.recovery and self.mode != "lora":
            raise ValueError("recovery cases are planned by the fine-tuned model only: use --mode lora")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.split not in BENCH_SPLITS:
            raise ValueError(f"split must be one of {', '.join(BENCH_SPLITS)}, got {self.split!r}")
        if self.examples not in EXAMPLE_SOURCES:
            raise ValueError(f"examples must be one of {', '.join(EXAMPLE_SOURCES)}, got {self.examples!r}")
        if self.limit is not None and self.limit < 1:
            raise ValueError(f"limit must be a positive number of cases, got {self.limit}")
        if self.threads < 1:
            raise ValueError(f"threads must be positive, got {self.threads}")

    def planner_config(self) -> PlannerConfig:
        return PlannerConfig(mode=self.mode, model=self.model, adapter=self.adapter, shots=self.shots,
                             examples=self.examples, precision=self.precision, draft=self.draft,
                             cache=self.cache)  # fmt: skip


@dataclass(frozen=True)
class CaseResult:
    instruction: str
    family: int | None
    gold: tuple[str, ...]
    predicted: tuple[str, ...] | None
    error: str | None
    seconds: float
    forwards: int
    drafted: int
    accepted: int
    score: PlanScore
    example_families: tuple[int | None, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"instruction": self.instruction, "family": self.family, "gold": list(self.gold),
                "predicted": None if self.predicted is None else list(self.predicted), "error": self.error,
                "seconds": round(self.seconds, 4), "forwards": self.forwards, "drafted": self.drafted,
                "accepted": self.accepted, "example_families": list(self.example_families),
                "correct": self.score.correct}  # fmt: skip


@dataclass(frozen=True)
class GroupResult:
    key: str
    name: str
    metrics: Metrics
    latency: Latency
    rejected: int


@dataclass(frozen=True)
class PlannerBenchResult:
    config: PlannerBenchConfig
    source: str
    load_seconds: float
    overall: GroupResult
    families: tuple[GroupResult, ...]
    weighted_task_correctness: float | None
    cases: tuple[CaseResult, ...] = field(repr=False)
    model: str = ""

    def report_lines(self) -> list[str]:
        c = self.config
        setting = f"{c.mode}" + (f", {c.shots} {c.examples} examples" if c.mode == "icl" else "")
        header = ("family", "name", "cases", "verb", "noun", "acc", "task", "rejected", "p50 s", "p95 s")
        rows = [self._row(g) for g in self.families] + [self._row(self.overall)]
        widths = [max(len(str(r[i])) for r in (header, *rows)) for i in range(len(header))]

        def line(row: Sequence[str]) -> str:
            cells = [str(row[0]).rjust(widths[0]), str(row[1]).ljust(widths[1])]
            return "  ".join(cells + [str(v).rjust(w) for v, w in zip(row[2:], widths[2:], strict=True)])

        rule = "-" * len(line(header))
        out = [
            f"planner benchmark: {setting}; model {self.model}; {self.source}; "
            f"{torch.get_num_threads()} thread(s); load {self.load_seconds:.1f} s",
            line(header), rule, *(line(r) for r in rows[:-1]), rule, line(rows[-1]),
        ]
        if self.weighted_task_correctness is not None:
            out.append(f"task correctness weighted by the split's family sizes: {self.weighted_task_correctness:.1%}")
        share = self.examples_of_family
        if share is not None:
            out.append(f"in-context examples of the case's own task family: {share:.1%}")
        return out

    @property
    def examples_of_family(self) -> float | None:
        """The share of in-context examples (over all cases planned) whose task family is the
        case's own; None without examples or families."""
        pairs = [(c.family, f) for c in self.cases if c.family is not None for f in c.example_families]
        return sum(a == b for a, b in pairs) / len(pairs) if pairs else None

    @staticmethod
    def _row(group: GroupResult) -> tuple[str, ...]:
        m, lat = group.metrics, group.latency
        return (group.key, group.name, str(m.cases), f"{m.verb_accuracy:.1%}", f"{m.noun_accuracy:.1%}",
                f"{m.accuracy:.1%}", f"{m.task_correctness:.1%}", str(group.rejected), f"{lat.p50:.3f}",
                f"{lat.p95:.3f}")  # fmt: skip

    def as_dict(self) -> dict[str, Any]:
        def group(g: GroupResult) -> dict[str, Any]:
            return {"key": g.key, "name": g.name, **g.metrics.to_dict(), "latency": g.latency.to_dict(),
                    "rejected": g.rejected}  # fmt: skip

        return {
            "config": {k: getattr(self.config, k) for k in self.config.__dataclass_fields__},
            "model": self.model,
            "source": self.source,
            "threads": torch.get_num_threads(),
            "load_seconds": round(self.load_seconds, 2),
            "overall": group(self.overall),
            "weighted_task_correctness": self.weighted_task_correctness,
            "examples_of_family": self.examples_of_family,
            "families": [group(g) for g in self.families],
            "cases": [c.to_dict() for c in self.cases],
        }


def _group(key: str, name: str, results: Sequence[CaseResult]) -> GroupResult:
    return GroupResult(key, name, aggregate(r.score for r in results),
                       latency_summary([r.seconds for r in results]), sum(r.error is not None for r in results))


def run_case(planner: Planner, case: CaseRecord, gold: Plan, recovery: Recovery | None = None) -> CaseResult:
    """One case: its first plan, or with ``recovery`` the answer to that recovery case."""
    started = time.perf_counter()
    predicted: Plan | None = None
    error = None
    forwards = drafted = accepted = 0
    example_families: tuple[int | None, ...] = ()
    try:
        if recovery is None:
            result = planner.plan_with_details(case.instruction, family=case.family)
        else:
            result = planner.recover_with_details(case.instruction, recovery)
        predicted, forwards, drafted, accepted = result.plan, result.forwards, result.drafted, result.accepted
        example_families = result.example_families
    except PlannerInputError as err:
        error = f"{type(err).__name__}: {err}"
    seconds = time.perf_counter() - started
    return CaseResult(case.instruction, case.family, tuple(gold.lines()),
                      None if predicted is None else tuple(predicted.lines()),
                      error, seconds, forwards, drafted, accepted, score_plan(predicted, gold),
                      example_families)  # fmt: skip


def recovery_of(case: CaseRecord, seed: int) -> tuple[Recovery, Plan]:
    """The recovery case a benchmark makes of ``case`` (seeded by the case) and its answer."""
    rng = random.Random(f"slap-recovery-bench:{seed}:{case.instruction}")
    return recovery_case(hands_free(plan_from_lines(case.plan)), rng)


def case_pool(config: PlannerBenchConfig, log: Log = log_to_stderr) -> tuple[list[CaseRecord], str]:
    """All cases the benchmark chooses from (the case file, or the split of the dataset) and
    a phrase naming them."""
    if config.cases is not None:
        return load_case_file(config.cases), f"cases {config.cases}"
    folder = Path(config.data) if config.data else dataset_dir(0, config.cache, log)
    path = folder / f"{config.split}.jsonl"
    if not path.is_file():
        raise CaseFileError(f"{path}: no such split file (expected a folder from `agent dataset generate`)")
    return list(read_cases(path)), f"split {config.split}"


def run_planner_benchmark(
    config: PlannerBenchConfig,
    *,
    planner: Planner | None = None,
    progress: bool = True,
    log: Log = log_to_stderr,
) -> PlannerBenchResult:
    """Score the planner on the configured cases."""
    torch.set_num_threads(config.threads)
    pool, source = case_pool(config, log)
    chosen = choose_cases(pool, config.limit, config.seed)
    source += f" ({len(chosen)} of {len(pool)} cases" + (", family-balanced)" if len(chosen) < len(pool) else ")")
    if config.recovery:
        source += ", as recovery cases"
    if config.mode == "icl" and config.examples == "oracle-family" and any(c.family is None for c in chosen):
        raise CaseFileError("oracle-family examples need a family on every case; this case file has none")
    started = time.perf_counter()
    planner = planner or Planner(config.planner_config(), log=log)
    with contextlib.suppress(PlannerInputError):
        planner.plan(WARM_UP, family=3)
    load_seconds = time.perf_counter() - started
    results = []
    for case in tqdm(chosen, desc="planner", unit="case", disable=not progress, leave=False):
        if config.recovery:
            recovery, gold = recovery_of(case, config.seed)
            results.append(run_case(planner, case, gold, recovery))
        else:
            results.append(run_case(planner, case, plan_from_lines(case.plan)))
    by_family: dict[int | None, list[CaseResult]] = {}
    for result in results:
        by_family.setdefault(result.family, []).append(result)
    keys = sorted(by_family, key=lambda k: (k is None, k or 0))
    families = tuple(
        _group(str(k) if k is not None else "-", FAMILY_BY_ID[k].name if k is not None else "(no family)",
               by_family[k]) for k in keys
    )  # fmt: skip
    weighted = None
    if all(k is not None for k in keys) and len(chosen) < len(pool):
        sizes: dict[int | None, int] = {}
        for case in pool:
            sizes[case.family] = sizes.get(case.family, 0) + 1
        total = sum(sizes[k] for k in keys)
        weighted = sum(sizes[k] / total * g.metrics.task_correctness for k, g in zip(keys, families, strict=True))
    return PlannerBenchResult(config, source, load_seconds, _group("all", "all families", results), families,
                              weighted, tuple(results), planner.model.name)  # fmt: skip
