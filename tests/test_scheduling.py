"""Hands-free order: openings move before the fetch that would fill the gripper, nothing else changes."""

from collections import Counter
from dataclasses import dataclass, field

import pytest

from agent.executor import Executor, ExecutorConfig
from planner.grammar import parse_plan
from planner.scheduling import hands_free
from skills.base import ExecutionState, SkillRegistry, SkillResult
from skills.world_model import WorldModel


def plan(*lines: str):
    return parse_plan("\n".join(lines))


FAMILY_4 = plan('goto("table")', 'pick_up("bottle")', 'goto("fridge")', 'open_object("fridge")',
                'place_in("fridge")', 'close_object("fridge")')


def test_family_4_opens_the_destination_before_fetching():
    assert hands_free(FAMILY_4).lines() == [
        'goto("fridge")', 'open_object("fridge")', 'goto("table")', 'pick_up("bottle")', 'goto("fridge")',
        'place_in("fridge")', 'close_object("fridge")']


def test_family_5_moves_the_opening_before_going_to_the_person():
    p = plan('goto("human")', 'take_from_human("cup")', 'goto("cabinet")', 'open_object("cabinet")',
             'place_in("cabinet")', 'close_object("cabinet")')
    assert hands_free(p).lines()[:4] == ['goto("cabinet")', 'open_object("cabinet")', 'goto("human")',
                                         'take_from_human("cup")']


def test_family_11_keeps_the_source_opening_inside_the_fetch():
    p = plan('goto("top drawer")', 'open_object("top drawer")', 'pick_up("spoon")', 'close_object("top drawer")',
             'goto("fridge")', 'open_object("fridge")', 'place_in("fridge")', 'close_object("fridge")')
    assert hands_free(p).lines() == [
        'goto("fridge")', 'open_object("fridge")', 'goto("top drawer")', 'open_object("top drawer")',
        'pick_up("spoon")', 'close_object("top drawer")', 'goto("fridge")', 'place_in("fridge")',
        'close_object("fridge")']


@pytest.mark.parametrize("p", [
    plan('goto("table")', 'pick_up("mug")', 'goto("desk")', 'place_on("desk")'),
    plan('goto("fridge")', 'open_object("fridge")', 'pick_up("bottle")', 'close_object("fridge")'),
    FAMILY_4,
])
def test_the_calls_are_kept_and_no_opening_runs_with_a_full_gripper(p):
    scheduled = hands_free(p)
    original, after = Counter(p.lines()), Counter(scheduled.lines())
    extra = after - original
    assert original - after == Counter()
    assert all(line.startswith("goto(") for line in extra)
    held = None
    for call in scheduled:
        if str(call.verb) in ("pick_up", "take_from_human"):
            held = call.arg
        elif str(call.verb) in ("place_on", "place_in", "hand_over"):
            held = None
        elif str(call.verb) == "open_object":
            assert held is None
    assert hands_free(scheduled) == scheduled


def test_an_object_held_from_the_start_leaves_the_plan_as_it_is():
    p = plan('goto("fridge")', 'open_object("fridge")', 'place_in("fridge")')
    assert hands_free(p, held_at_start="bottle") == p


class Recorder:
    def __init__(self, verb: str, log: list) -> None:
        self.verb, self.log = verb, log

    def run(self, ctx, argument: str) -> SkillResult:
        self.log.append(f"{self.verb}({argument})")
        return SkillResult(self.verb, argument, True, "", 0.0, 0.0, {})


@dataclass
class Ctx:
    state: ExecutionState = field(default_factory=ExecutionState)
    world_model: WorldModel = field(default_factory=lambda: WorldModel(detector=None))


def test_the_executor_runs_the_hands_free_order_and_reports_both():
    log: list[str] = []
    verbs = ("goto", "pick_up", "open_object", "place_in", "close_object")
    executor = Executor(SkillRegistry(Recorder(v, log) for v in verbs))
    ctx = Ctx()
    report = executor.run(FAMILY_4, ctx)
    assert log[:2] == ["goto(fridge)", "open_object(fridge)"]
    assert sorted(ctx.world_model.also_look_for) == ["bottle", "fridge", "table"]
    assert report.planned == [FAMILY_4] and report.plans == [hands_free(FAMILY_4)]
    log.clear()
    Executor(SkillRegistry(Recorder(v, log) for v in verbs), ExecutorConfig(free_hands=False)).run(FAMILY_4, Ctx())
    assert log[:2] == ["goto(table)", "pick_up(bottle)"]
