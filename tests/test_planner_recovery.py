"""Recovery cases: the state a failure leaves, the calls truly left, and how they are prompted."""

import random

import pytest

from agent.cli import main as cli_main
from agent.executor import PlannerReplanner, recovery_kind
from agent.resume_baseline import resumed, state_of
from planner.cache import dataset_dir, read_cases
from planner.gate import PlannerInputError
from planner.grammar import Plan, SkillCall, parse_plan, plan_from_lines
from planner.recovery import (
    FAILURE_KINDS,
    GRASP_LOST,
    GRASP_MISSED,
    NO_ROOM,
    NOT_FOUND,
    RECOVERY_MAX_CALLS,
    Recovery,
    continuation,
    drafted_recovery,
    gripper_problem,
    recovery_case,
    state_after,
)
from planner.scheduling import hands_free
from planner.vocabulary import Verb
from skills.base import ExecutionState
from skills.failures import FailureKind


def plan(*lines: str) -> Plan:
    return parse_plan("\n".join(lines))


# "put away the bottle" as the executor runs it (hands-free order).
PUT_AWAY = plan('goto("fridge")', 'open_object("fridge")', 'goto("bottle")', 'pick_up("bottle")',
                'goto("fridge")', 'place_in("fridge")', 'close_object("fridge")')
BACK_TO_FRIDGE = ['goto("fridge")', 'place_in("fridge")', 'close_object("fridge")']
FETCH_AGAIN = ['goto("bottle")', 'pick_up("bottle")', *BACK_TO_FRIDGE]


@pytest.mark.parametrize(("kind", "word"), [
    (FailureKind.NOT_FOUND, "not found"),
    (FailureKind.UNREACHABLE, "unreachable"),
    (FailureKind.BLOCKED, "blocked"),
    (FailureKind.NO_ROOM, "no room"),
    (FailureKind.GRASP_MISSED, "grasp missed"),
    (FailureKind.GRASP_LOST, "grasp lost"),
    (FailureKind.NOT_HELD, "grasp lost"),
    (FailureKind.STAIN_LEFT, "failed"),
    (None, "failed"),
])
def test_a_failure_kind_is_told_to_the_planner_in_its_words(kind, word):
    assert recovery_kind(kind) == word


def test_state_after_tracks_the_gripper_and_the_open_receptacles():
    assert state_after(list(PUT_AWAY)[:4]) == ("bottle", ("fridge",))
    assert state_after(list(PUT_AWAY)[:6]) == (None, ("fridge",))
    assert state_after(list(PUT_AWAY)) == (None, ())


def test_the_failure_kind_decides_whether_the_object_is_fetched_again():
    found, rest = continuation(PUT_AWAY, 5, NOT_FOUND)
    assert (found.held, found.opened, str(found.failed)) == ("bottle", ("fridge",), 'place_in("fridge")')
    assert rest.lines() == BACK_TO_FRIDGE
    lost, rest = continuation(PUT_AWAY, 5, GRASP_LOST)
    assert lost.held is None and rest.lines() == FETCH_AGAIN
    lost_on_the_way, rest = continuation(PUT_AWAY, 4, GRASP_LOST)
    assert lost_on_the_way.held is None and rest.lines() == FETCH_AGAIN


def test_a_failed_goto_is_tried_again_and_other_calls_are_approached_again():
    assert continuation(PUT_AWAY, 2, NOT_FOUND)[1].lines() == FETCH_AGAIN
    missed, rest = continuation(PUT_AWAY, 3, GRASP_MISSED)
    assert missed.done == tuple(list(PUT_AWAY)[:3]) and rest.lines() == FETCH_AGAIN
    assert continuation(PUT_AWAY, 1, NOT_FOUND)[1].lines() == [str(c) for c in PUT_AWAY]
    assert continuation(PUT_AWAY, 6, NOT_FOUND)[1].lines() == ['goto("fridge")', 'close_object("fridge")']


def test_a_grasp_lost_while_picking_is_a_new_approach_not_a_fetch_of_nothing():
    _, rest = continuation(PUT_AWAY, 3, GRASP_LOST)
    assert rest.lines() == FETCH_AGAIN


def test_every_recovery_answer_ends_with_the_rest_of_the_plan_and_fits_the_decoder():
    rng = random.Random(0)
    path = dataset_dir(0) / "test.jsonl"
    for number, case in enumerate(read_cases(path)):
        if number % 40:
            continue
        run = hands_free(plan_from_lines(case.plan))
        recovery, answer = recovery_case(run, rng)
        index = len(recovery.done)
        assert list(recovery.done) == list(run)[:index] and recovery.failed == run[index]
        assert list(answer)[len(answer) - (len(run) - index):] == list(run)[index:]
        assert len(answer) <= RECOVERY_MAX_CALLS
        assert recovery.kind in FAILURE_KINDS
        if recovery.kind == GRASP_LOST and recovery.failed.verb not in (Verb.PICK_UP, Verb.TAKE_FROM_HUMAN):
            assert recovery.held is None and answer[1].verb == Verb.PICK_UP


def test_the_draft_is_the_rule_answer_only_when_the_guess_matches_what_was_done():
    canonical = plan('goto("bottle")', 'pick_up("bottle")', 'goto("fridge")', 'open_object("fridge")',
                     'place_in("fridge")', 'close_object("fridge")')
    recovery, answer = continuation(PUT_AWAY, 5, GRASP_LOST)
    assert drafted_recovery(canonical, recovery) == answer
    other = plan('goto("bottle")', 'pick_up("bottle")', 'goto("sink")', 'place_on("sink")')
    assert len(drafted_recovery(other, recovery)) == 0


def test_an_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="unknown failure kind"):
        Recovery((), None, (), SkillCall(Verb.GOTO, "bottle"), "exploded")


class RecordingPlanner:
    """A planner that can recover and answers with a fixed plan, keeping what it was told; its
    first plan is the put-away plan."""

    can_recover = True

    def __init__(self, answer: Plan) -> None:
        self.answer = answer
        self.told: list[tuple[str, Recovery]] = []

    def plan(self, instruction: str) -> Plan:
        return RAW_PUT_AWAY

    def recover(self, instruction: str, recovery: Recovery) -> Plan:
        self.told.append((instruction, recovery))
        return self.answer


def test_the_replanner_tells_the_planner_the_state_and_the_kind_of_failure():
    planner = RecordingPlanner(Plan(tuple(continuation(PUT_AWAY, 5, NOT_FOUND)[1])))
    state = ExecutionState(held="bottle", opened={"fridge"})
    done = list(PUT_AWAY)[:5]
    new = PlannerReplanner(planner).replan("put away the bottle", done, PUT_AWAY[5],
                                           "not found: no 'fridge' in view from here; goto it first", state,
                                           kind=FailureKind.NOT_FOUND)
    (instruction, told), = planner.told
    assert instruction == "put away the bottle"
    assert told == Recovery(tuple(done), "bottle", ("fridge",), PUT_AWAY[5], NOT_FOUND)
    assert new.lines() == BACK_TO_FRIDGE


# The baseline recovery cases are measured against: a correct fresh plan cut by resume_plan.
RAW_PUT_AWAY = plan('goto("bottle")', 'pick_up("bottle")', 'goto("fridge")', 'open_object("fridge")',
                    'place_in("fridge")', 'close_object("fridge")')
POUR_THEN_PLACE = plan('goto("cup")', 'pick_up("cup")', 'goto("bowl")', 'pour_into("bowl")', 'goto("shelf")',
                       'place_on("shelf")')


def test_cutting_a_fresh_plan_skips_what_was_delivered_and_opened():
    recovery, answer = continuation(PUT_AWAY, 6, NOT_FOUND)
    assert state_of(recovery).delivered == {"bottle": ("place_in", "fridge")}
    assert resumed(RAW_PUT_AWAY, recovery).lines() == answer.lines() == ['goto("fridge")', 'close_object("fridge")']


def test_cutting_a_fresh_plan_pours_again_where_recovery_does_not():
    recovery, answer = continuation(POUR_THEN_PLACE, 4, NOT_FOUND)
    assert answer.lines() == ['goto("shelf")', 'place_on("shelf")']
    assert resumed(POUR_THEN_PLACE, recovery).lines() == [
        'goto("bowl")', 'pour_into("bowl")', 'goto("shelf")', 'place_on("shelf")']
    no_room, answer = continuation(PUT_AWAY, 5, NO_ROOM)
    assert resumed(RAW_PUT_AWAY, no_room).lines() == answer.lines() == BACK_TO_FRIDGE


def test_the_oracle_baseline_needs_recovery_cases():
    assert cli_main(["bench", "planner", "--baseline", "oracle-resume", "--limit", "4"]) == 2


def test_a_recovery_answer_the_gripper_cannot_run_is_replaced_by_the_instruction_planned_again():
    """The shipped model's answer to the main job's open_object failure before the fetch:
    it forgot the bottle."""
    forgot = plan('goto("fridge")', 'open_object("fridge")', 'goto("fridge")', 'place_in("fridge")',
                  'close_object("fridge")')
    assert gripper_problem(forgot, None) == 'place_in("fridge") with nothing in the gripper'
    assert gripper_problem(forgot, "bottle") is None
    assert gripper_problem(RAW_PUT_AWAY, "cup") == 'pick_up("bottle") while the cup is still in the gripper'
    assert gripper_problem(plan('goto("table")', 'wipe("table")'), None) is not None
    planner = RecordingPlanner(forgot)
    new = PlannerReplanner(planner).replan("put away the bottle", list(PUT_AWAY)[:1], PUT_AWAY[1],
                                           "not found: the fridge's door", ExecutionState(),
                                           kind=FailureKind.NOT_FOUND)
    assert len(planner.told) == 1
    assert new.lines() == RAW_PUT_AWAY.lines()


class RefusingPlanner(RecordingPlanner):
    """Refuses recovery answers (as the model's answer naming a noun the instruction lacks is);
    with ``first_plans`` False it refuses first plans too."""

    def __init__(self, first_plans: bool = True) -> None:
        super().__init__(Plan(()))
        self.first_plans = first_plans

    def recover(self, instruction: str, recovery: Recovery) -> Plan:
        raise PlannerInputError("the planner's plan names 'bottom drawer', which the instruction does not mention")

    def plan(self, instruction: str) -> Plan:
        if not self.first_plans:
            raise PlannerInputError("no plan")
        return super().plan(instruction)


def test_a_refused_recovery_answer_is_replaced_and_a_refused_replan_stops_the_run():
    replanner = PlannerReplanner(RefusingPlanner())
    new = replanner.replan("put away the bottle", list(PUT_AWAY)[:1], PUT_AWAY[1], "not found: the fridge's door",
                           ExecutionState(), kind=FailureKind.NOT_FOUND)
    assert new.lines() == RAW_PUT_AWAY.lines()
    with pytest.raises(PlannerInputError):
        PlannerReplanner(RefusingPlanner(first_plans=False)).replan(
            "put away the bottle", [], PUT_AWAY[0], "not found: 'fridge'", ExecutionState(), kind=FailureKind.NOT_FOUND)
