"""Planner metrics, as docs/SKILLS.md defines them.

Predicted and gold plans are compared position by position over
``max(len(pred), len(gold))`` steps: a missing or extra step is wrong at its
position, so a plan that stops early or rambles on cannot score well.

- verb accuracy: share of positions with the right verb
- noun accuracy: share of positions with the right argument
- accuracy: share of positions with both right
- task correctness: share of plans exactly equal to gold

Aggregates pool positions over all cases ("share of positions"), so a long plan
weighs more than a short one; task correctness counts plans. A prediction that
does not parse scores as an empty plan: every gold position is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass

from planner.grammar import Plan, SkillCodeError, parse_plan


@dataclass(frozen=True)
class PlanScore:
    """How one predicted plan compares with its gold plan."""

    steps: int
    verb_hits: int
    noun_hits: int
    hits: int
    correct: bool

    def __post_init__(self) -> None:
        if min(self.steps, self.verb_hits, self.noun_hits, self.hits) < 0:
            raise ValueError("step and hit counts must be non-negative")
        if self.hits > min(self.verb_hits, self.noun_hits):
            raise ValueError("a position with both right is also a verb hit and a noun hit")
        if max(self.verb_hits, self.noun_hits) > self.steps:
            raise ValueError("hits cannot exceed the number of compared steps")

    @property
    def verb_accuracy(self) -> float:
        return _share(self.verb_hits, self.steps)

    @property
    def noun_accuracy(self) -> float:
        return _share(self.noun_hits, self.steps)

    @property
    def accuracy(self) -> float:
        return _share(self.hits, self.steps)


def _share(hits: int, steps: int) -> float:
    """hits / steps; two empty plans agree perfectly."""
    return 1.0 if steps == 0 else hits / steps


def score_plan(predicted: Plan | None, gold: Plan) -> PlanScore:
    """Score one prediction; ``None`` (nothing usable was produced) counts as an empty plan."""
    pred = tuple(predicted) if predicted is not None else ()
    ref = tuple(gold)
    steps = max(len(pred), len(ref))
    verb_hits = noun_hits = hits = 0
    for p, g in zip(pred, ref, strict=False):
        verb_ok, noun_ok = p.verb == g.verb, p.arg == g.arg
        verb_hits += verb_ok
        noun_hits += noun_ok
        hits += verb_ok and noun_ok
    return PlanScore(steps, verb_hits, noun_hits, hits, pred == ref)


def score_text(predicted_text: str, gold: Plan) -> PlanScore:
    """Score raw model output: parse it first; unparseable output scores as an empty plan."""
    try:
        predicted = parse_plan(predicted_text)
    except SkillCodeError:
        predicted = None
    return score_plan(predicted, gold)


@dataclass(frozen=True)
class Metrics:
    """Aggregate metrics over a set of cases (fractions in [0, 1])."""

    cases: int
    steps: int
    verb_accuracy: float
    noun_accuracy: float
    accuracy: float
    task_correctness: float

    def to_dict(self) -> dict[str, float | int]:
        return {
            "cases": self.cases,
            "steps": self.steps,
            "verb_accuracy": self.verb_accuracy,
            "noun_accuracy": self.noun_accuracy,
            "accuracy": self.accuracy,
            "task_correctness": self.task_correctness,
        }


def aggregate(scores: Iterable[PlanScore]) -> Metrics:
    """Pool positions over cases; raises ValueError when there is nothing to aggregate."""
    items = list(scores)
    if not items:
        raise ValueError("no cases to score")
    steps = sum(s.steps for s in items)
    return Metrics(
        cases=len(items),
        steps=steps,
        verb_accuracy=_share(sum(s.verb_hits for s in items), steps),
        noun_accuracy=_share(sum(s.noun_hits for s in items), steps),
        accuracy=_share(sum(s.hits for s in items), steps),
        task_correctness=sum(s.correct for s in items) / len(items),
    )


def aggregate_by(keyed: Iterable[tuple[Hashable, PlanScore]]) -> dict[Hashable, Metrics]:
    """Metrics per key (e.g. per task family), keys in first-seen order."""
    groups: dict[Hashable, list[PlanScore]] = {}
    for key, score in keyed:
        groups.setdefault(key, []).append(score)
    return {key: aggregate(group) for key, group in groups.items()}


def percentile(values: Sequence[float], q: float) -> float:
    """The q-th percentile (0..100) with linear interpolation between order statistics."""
    if not values:
        raise ValueError("no values")
    if not 0.0 <= q <= 100.0:
        raise ValueError(f"percentile must be in [0, 100], got {q}")
    if any(math.isnan(v) for v in values):
        raise ValueError("values contain NaN")
    ordered = sorted(values)
    rank = (len(ordered) - 1) * q / 100.0
    low = math.floor(rank)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (rank - low)


@dataclass(frozen=True)
class Latency:
    """Seconds from instruction to parsed plan: median and 95th percentile."""

    count: int
    p50: float
    p95: float
    mean: float

    def to_dict(self) -> dict[str, float | int]:
        return {"count": self.count, "p50_s": self.p50, "p95_s": self.p95, "mean_s": self.mean}


def latency_summary(seconds: Sequence[float]) -> Latency:
    """p50/p95/mean of per-instruction latencies; raises ValueError on none or negative values."""
    if not seconds:
        raise ValueError("no latencies to summarize")
    if any(s < 0 for s in seconds):
        raise ValueError("latencies must be non-negative seconds")
    return Latency(len(seconds), percentile(seconds, 50), percentile(seconds, 95), sum(seconds) / len(seconds))
