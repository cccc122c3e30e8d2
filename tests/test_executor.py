"""The executor's control flow (check before moving, retry, replan, stop) and its fault handling.

Control flow is tested with scripted test skills whose outcomes are fixed, so each branch is
exercised exactly; the physics-fault test drives the real heuristic goto in a real world.
"""

from dataclasses import dataclass, field

import pytest

from agent.executor import (
    Executor,
    ExecutorConfig,
    PlanRejected,
    ResumeReplanner,
    load_plan,
    note_delivery,
    resume_plan,
)
from planner.gate import PlannerInputError
from planner.grammar import Plan, SkillCodeError, parse_plan
from skills.base import ExecutionState, SkillRegistry, SkillResult
from skills.context import context_for
from skills.failures import FailureKind, describe
from skills.heuristic import heuristic_registry
from skills.world_model import WorldModel
from worlds.world import World, WorldConfig


@dataclass
class ScriptedSkill:
    """A test skill that returns the outcomes it is given, in order, and counts its calls. An
    outcome is True (success), False (a failure of no kind), a `FailureKind` (a failure of that
    kind), "fault" or "interrupt"."""

    verb: str
    outcomes: list = field(default_factory=lambda: [True])
    calls: int = 0

    def run(self, ctx, argument: str) -> SkillResult:
        ok = self.outcomes[min(self.calls, len(self.outcomes) - 1)]
        self.calls += 1
        if ok == "interrupt":
            raise KeyboardInterrupt
        details = {"physics_fault": "nan"} if ok == "fault" else {}
        if self.verb == "pick_up" and ok is True:
            ctx.state.held = argument
        if isinstance(ok, FailureKind):
            return SkillResult(self.verb, argument, False, describe(ok, f"{self.verb} failed"), 1.0, 0.0, details,
                               ok)
        return SkillResult(self.verb, argument, ok is True, "" if ok is True else f"{self.verb} failed", 1.0, 0.0,
                           details)


@dataclass
class Ctx:
    state: ExecutionState = field(default_factory=ExecutionState)
    world_model: WorldModel = field(default_factory=lambda: WorldModel(detector=None))


class CountingReplanner:
    def __init__(self, plan: Plan) -> None:
        self.plan, self.asked, self.kinds = plan, [], []

    def replan(self, instruction, done, failed, reason, state, *, kind):
        self.asked.append((instruction, [str(c) for c in done], str(failed), reason, state.held))
        self.kinds.append(kind)
        return resume_plan(self.plan, state)


PLAN = parse_plan('goto("table")\npick_up("mug")\ngoto("desk")\nplace_on("desk")')


def executor_with(outcomes: dict, replanner=None, **config):
    skills = {v: ScriptedSkill(v, outcomes.get(v, [True])) for v in ("goto", "pick_up", "place_on")}
    looks = []
    ex = Executor(SkillRegistry(skills.values()), ExecutorConfig(**config), replanner,
                  reobserve_fn=lambda ctx, call: looks.append(str(call)))
    return ex, skills, looks


def test_all_steps_succeed_in_order():
    ex, skills, looks = executor_with({})
    report = ex.run(PLAN, Ctx())
    assert report.completed and not report.stop_reason
    assert [str(o.call) for o in report.outcomes] == PLAN.lines()
    assert skills["goto"].calls == 2 and looks == []


def test_a_failed_step_is_retried_once_after_reobserving():
    ex, skills, looks = executor_with({"pick_up": [False, True]})
    report = ex.run(PLAN, Ctx())
    assert report.completed
    assert [(o.index, o.attempt, o.result.success) for o in report.outcomes][1:3] == [(1, 0, False), (1, 1, True)]
    assert looks == ['pick_up("mug")']


def test_after_the_retry_the_planner_is_asked_with_the_reason_and_the_state():
    replanner = CountingReplanner(PLAN)
    ex, skills, _ = executor_with({"place_on": [False, False, True]}, replanner)
    report = ex.run(PLAN, Ctx(), instruction="move the mug to the desk")
    assert report.completed and len(report.plans) == 2
    assert replanner.asked == [("move the mug to the desk", PLAN.lines()[:3], 'place_on("desk")', "place_on failed",
                                "mug")]
    assert report.plans[1].lines() == ['goto("desk")', 'place_on("desk")']
    assert replanner.kinds == [None]


def test_the_planner_is_told_the_kind_of_the_failure():
    replanner = CountingReplanner(PLAN)
    ex, _, _ = executor_with({"place_on": [FailureKind.NO_ROOM, FailureKind.NO_ROOM, True]}, replanner)
    report = ex.run(PLAN, Ctx())
    assert report.completed and replanner.kinds == [FailureKind.NO_ROOM]
    assert replanner.asked[0][3] == "no room: place_on failed"


def test_every_look_maps_the_nouns_of_the_plan_being_run():
    seen = []
    ex, skills, _ = executor_with({"place_on": [False, False, True]}, CountingReplanner(PLAN))
    original = skills["goto"].run

    def goto(c, argument):
        seen.append((argument, c.world_model.also_look_for))
        return original(c, argument)

    skills["goto"].run = goto
    ctx = Ctx()
    assert ex.run(PLAN, ctx).completed
    assert seen[0] == ("table", ("table", "mug", "desk"))
    assert seen[-1] == ("desk", ("desk",)), "the replan left only the desk to find"
    ex_off, _, _ = executor_with({}, map_plan_nouns=False)
    off = Ctx()
    ex_off.run(PLAN, off)
    assert off.world_model.also_look_for == ()


def test_a_given_plan_is_resumed_from_the_current_state_when_a_step_fails_twice():
    # The mug slips out on the way: place_on fails twice and the state no longer holds it, so the
    # resumed plan fetches it again from a fresh search.
    ex, skills, _ = executor_with({"place_on": [False, False, True]}, ResumeReplanner(PLAN))
    ctx = Ctx()
    original = skills["place_on"].run

    def place(c, argument):
        result = original(c, argument)
        if not result.success:
            c.state.held = None
        return result

    skills["place_on"].run = place
    report = ex.run(PLAN, ctx)
    assert report.completed and len(report.plans) == 2
    assert report.plans[1].lines() == PLAN.lines(), "nothing held: the whole plan again"
    assert skills["pick_up"].calls == 2, "picked up again"


def test_the_run_stops_with_the_reason_when_replans_are_used_up():
    ex, skills, _ = executor_with({"goto": [False]}, CountingReplanner(PLAN), max_replans=1)
    report = ex.run(PLAN, Ctx())
    assert not report.completed and report.stop_reason == 'goto("table") failed: goto failed'
    assert len(report.plans) == 2 and skills["goto"].calls == 4 and skills["pick_up"].calls == 0
    assert report.failures_by_verb == {"goto": 4}


class RefusingReplanner:
    def replan(self, instruction, done, failed, reason, state, *, kind):
        raise PlannerInputError("the plan names 'bottom drawer', which the instruction does not mention")


def test_a_refused_replan_stops_the_run_with_both_reasons():
    ex, skills, _ = executor_with({"goto": [False]}, RefusingReplanner())
    report = ex.run(PLAN, Ctx())
    assert not report.completed and skills["goto"].calls == 2 and len(report.plans) == 1
    assert report.stop_reason.startswith('goto("table") failed: goto failed; replanning was refused: the plan names')


def test_without_a_replanner_the_run_stops_after_the_retry():
    ex, skills, _ = executor_with({"pick_up": [False]}, retries=1)
    report = ex.run(PLAN, Ctx())
    assert report.stop_reason == 'pick_up("mug") failed: pick_up failed' and skills["pick_up"].calls == 2


def test_a_physics_fault_stops_at_once_without_retry():
    ex, skills, looks = executor_with({"pick_up": ["fault"]}, CountingReplanner(PLAN))
    report = ex.run(PLAN, Ctx())
    assert skills["pick_up"].calls == 1 and looks == [] and len(report.plans) == 1
    assert "ended the episode" in report.stop_reason


def test_plans_are_checked_before_anything_moves():
    ex, skills, _ = executor_with({})
    bad = parse_plan('goto("table")\npour_into("bowl")\ngoto("keys")')
    with pytest.raises(PlanRejected) as err:
        ex.run(bad, Ctx(), inventory={"table", "bowl", "mug"})
    assert any("no skill is registered for 'pour_into'" in p for p in err.value.problems)
    assert any("this apartment has no 'keys'" in p for p in err.value.problems)
    assert all(s.calls == 0 for s in skills.values())
    with pytest.raises(PlanRejected, match="empty"):
        ex.check(Plan(()))


def test_an_interrupt_carries_the_report_so_far():
    ex, skills, _ = executor_with({"pick_up": ["interrupt"]})
    with pytest.raises(KeyboardInterrupt) as err:
        ex.run(PLAN, Ctx())
    report = err.value.report
    assert report.interrupted and [str(o.call) for o in report.outcomes] == ['goto("table")']


def test_resume_skips_what_the_state_already_has():
    plan = parse_plan('goto("fridge")\nopen_object("fridge")\npick_up("bottle")\nclose_object("fridge")\n'
                      'goto("table")\nplace_on("table")')
    state = ExecutionState(held="bottle", opened={"fridge"})
    assert resume_plan(plan, state).lines() == ['close_object("fridge")', 'goto("table")', 'place_on("table")']
    state = ExecutionState(opened={"fridge"})
    assert resume_plan(plan, state).lines() == [line for line in plan.lines() if "open_object" not in line]


def test_resume_skips_an_object_already_delivered_but_not_what_follows_it():
    # The bottle is in the fridge and closing it failed twice: the plan again is only the closing
    # (and the goto before the fridge), not a search for a bottle no longer to be seen.
    plan = parse_plan('goto("bottle")\npick_up("bottle")\ngoto("fridge")\nopen_object("fridge")\n'
                      'place_in("fridge")\nclose_object("fridge")')
    state = ExecutionState(opened={"fridge"}, delivered={"bottle": ("place_in", "fridge")})
    assert resume_plan(plan, state).lines() == ['goto("fridge")', 'close_object("fridge")']
    # Put somewhere else than the plan says, it is fetched again.
    state = ExecutionState(delivered={"bottle": ("place_on", "table")})
    assert resume_plan(plan, state).lines() == plan.lines()


def test_the_executor_records_deliveries_and_a_fetch_takes_them_back():
    state = ExecutionState()
    note_delivery(state, parse_plan('place_in("fridge")')[0], "bottle")
    assert state.delivered == {"bottle": ("place_in", "fridge")}
    note_delivery(state, parse_plan('place_on("table")')[0], None)
    assert state.delivered == {"bottle": ("place_in", "fridge")}, "nothing was held: nothing delivered"
    note_delivery(state, parse_plan('pick_up("bottle")')[0], None)
    assert state.delivered == {}


def test_plan_files_allow_comments_and_reject_garbage():
    assert load_plan('# fetch\ngoto("mug")\n\npick_up("mug")\n').lines() == ['goto("mug")', 'pick_up("mug")']
    with pytest.raises(SkillCodeError):
        load_plan("fly_to(\"moon\")")
    with pytest.raises(SkillCodeError, match="empty"):
        load_plan("# nothing\n")


def test_a_physics_blow_up_in_a_real_world_ends_the_run_with_that_reason():
    world = World(WorldConfig(seed=0))
    world.data.qvel[:] = 1e9
    ctx = context_for(world)
    report = Executor(heuristic_registry()).run(parse_plan('goto("bottle")\npick_up("bottle")'), ctx)
    assert not report.completed and len(report.outcomes) == 1
    assert "physics fault" in report.stop_reason and world.fault is not None
