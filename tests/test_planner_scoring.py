"""Planner metrics on small hand-computed cases, including plans of the wrong length."""

from __future__ import annotations

import pytest

from planner.grammar import Plan, parse_plan
from planner.scoring import (
    PlanScore,
    aggregate,
    aggregate_by,
    latency_summary,
    percentile,
    score_plan,
    score_text,
)

GOLD = parse_plan('goto("kitchen counter")\npick_up("mug")\ngoto("table")\nplace_on("table")')
GOLD6 = parse_plan(
    'goto("table")\npick_up("mug")\ngoto("fridge")\nopen_object("fridge")\nplace_in("fridge")\nclose_object("fridge")'
)


def _acc(score: PlanScore) -> tuple[float, float, float, bool]:
    return score.verb_accuracy, score.noun_accuracy, score.accuracy, score.correct


def test_identical_plans_score_perfectly() -> None:
    score = score_plan(GOLD, GOLD)
    assert (score.steps, score.verb_hits, score.noun_hits, score.hits) == (4, 4, 4, 4)
    assert _acc(score) == (1.0, 1.0, 1.0, True)


def test_one_wrong_noun() -> None:
    pred = parse_plan('goto("kitchen counter")\npick_up("cup")\ngoto("table")\nplace_on("table")')
    assert _acc(score_plan(pred, GOLD)) == (1.0, 0.75, 0.75, False)


def test_one_wrong_verb_and_one_wrong_noun_elsewhere() -> None:
    pred = parse_plan('goto("kitchen counter")\npick_up("mug")\ngoto("desk")\nplace_in("table")')
    # position 3: verb right, noun wrong; position 4: verb wrong, noun right.
    assert _acc(score_plan(pred, GOLD)) == (0.75, 0.75, 0.5, False)


def test_shorter_prediction_counts_missing_steps_as_wrong() -> None:
    pred = Plan(GOLD6.calls[:4])
    score = score_plan(pred, GOLD6)
    assert score.steps == 6
    assert _acc(score) == (4 / 6, 4 / 6, 4 / 6, False)


def test_longer_prediction_counts_extra_steps_as_wrong() -> None:
    pred = parse_plan(f'{GOLD}\ngoto("human")\nhand_over("mug")')
    score = score_plan(pred, GOLD)
    assert score.steps == 6
    assert _acc(score) == (4 / 6, 4 / 6, 4 / 6, False)


def test_a_missing_first_step_shifts_every_position() -> None:
    pred = Plan(GOLD.calls[1:])  # pick_up(mug) goto(table) place_on(table) vs the 4 gold steps
    score = score_plan(pred, GOLD)
    # pos1 pick_up/mug vs goto/counter: none; pos2 goto/table vs pick_up/mug: none;
    # pos3 place_on/table vs goto/table: noun; pos4 missing vs place_on/table: none.
    assert (score.steps, score.verb_hits, score.noun_hits, score.hits) == (4, 0, 1, 0)
    assert _acc(score) == (0.0, 0.25, 0.0, False)


def test_no_prediction_and_unparseable_text_score_zero() -> None:
    for score in (score_plan(None, GOLD), score_text("goto(kitchen counter", GOLD), score_text("", GOLD)):
        assert (score.steps, score.verb_hits, score.noun_hits, score.hits) == (4, 0, 0, 0)
        assert _acc(score) == (0.0, 0.0, 0.0, False)
    assert score_text("goto('kitchen counter')\npick_up('mug')\ngoto('table')\nplace_on('table')", GOLD).correct


def test_aggregate_pools_positions_and_counts_plans() -> None:
    perfect = score_plan(GOLD, GOLD)  # 4 steps, 4 right
    partial = score_plan(Plan(GOLD6.calls[:3]), GOLD6)  # 6 steps, 3 right
    wrong_noun = score_plan(parse_plan('goto("table")\npick_up("cup")'), Plan(GOLD6.calls[:2]))  # 2 steps
    metrics = aggregate([perfect, partial, wrong_noun])
    assert (metrics.cases, metrics.steps) == (3, 12)
    assert metrics.verb_accuracy == pytest.approx((4 + 3 + 2) / 12)
    assert metrics.noun_accuracy == pytest.approx((4 + 3 + 1) / 12)
    assert metrics.accuracy == pytest.approx((4 + 3 + 1) / 12)
    assert metrics.task_correctness == pytest.approx(1 / 3)
    assert metrics.to_dict()["cases"] == 3


def test_aggregate_per_family() -> None:
    keyed = [(3, score_plan(GOLD, GOLD)), (4, score_plan(None, GOLD6)), (3, score_plan(None, GOLD))]
    per_family = aggregate_by(keyed)
    assert list(per_family) == [3, 4]
    assert per_family[3].accuracy == pytest.approx(0.5) and per_family[3].task_correctness == 0.5
    assert per_family[4].accuracy == 0.0 and per_family[4].steps == 6


def test_aggregate_of_nothing_is_an_error() -> None:
    with pytest.raises(ValueError, match="no cases"):
        aggregate([])


def test_plan_score_rejects_impossible_counts() -> None:
    with pytest.raises(ValueError):
        PlanScore(steps=2, verb_hits=3, noun_hits=1, hits=1, correct=False)
    with pytest.raises(ValueError):
        PlanScore(steps=2, verb_hits=1, noun_hits=1, hits=2, correct=False)


def test_percentiles_interpolate_linearly() -> None:
    values = [4.0, 1.0, 3.0, 2.0]
    assert percentile(values, 50) == pytest.approx(2.5)
    assert percentile(values, 95) == pytest.approx(3.85)  # rank 2.85 between 3 and 4
    assert percentile(values, 0) == 1.0 and percentile(values, 100) == 4.0
    assert percentile([7.0], 95) == 7.0
    with pytest.raises(ValueError):
        percentile([], 50)
    with pytest.raises(ValueError):
        percentile(values, 101)


def test_latency_summary() -> None:
    summary = latency_summary([0.5, 1.5, 1.0, 2.0, 10.0])
    assert summary.count == 5
    assert summary.p50 == pytest.approx(1.5)
    assert summary.p95 == pytest.approx(2.0 + 0.8 * 8.0)  # rank 3.8 between 2.0 and 10.0
    assert summary.mean == pytest.approx(3.0)
    with pytest.raises(ValueError):
        latency_summary([])
    with pytest.raises(ValueError):
        latency_summary([1.0, -0.1])
