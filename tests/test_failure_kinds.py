"""Skill failures are a kind and a detail: what the planner is told for each kind, that a plain
message is refused, that results carry the kind, that motions report theirs, and that no code
under skills/, agent/ or planner/ reads a reason's text to decide what to do."""

import re
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from agent.executor import RECOVERY_KINDS, PlannerReplanner, recovery_kind
from planner.grammar import Plan, SkillCall
from planner.recovery import FAILURE_KINDS, Recovery
from planner.vocabulary import Verb
from skills.base import ExecutionState, SkillFailure, timed_run
from skills.failures import FailureKind, describe
from skills.motion.arm import ArmMotion
from skills.motion.base_planner import BasePath
from skills.motion.follower import PathFollower
from worlds.kinematics import JointState
from worlds.world import PhysicsFault, StepResult

ROOT = Path(__file__).resolve().parent.parent

# What the planner must be told for each kind: the word its reason began with when skills wrote
# "kind: detail" and the planner read the prefix ("not held" and "nothing held" meant a lost
# grasp; a receptacle not open read "blocked: ..."; everything else was "failed").
EXPECTED_WORDS = {
    FailureKind.NOT_FOUND: "not found",
    FailureKind.UNREACHABLE: "unreachable",
    FailureKind.BLOCKED: "blocked",
    FailureKind.COLLISION: "failed",
    FailureKind.NO_ROOM: "no room",
    FailureKind.GRASP_MISSED: "grasp missed",
    FailureKind.GRASP_LOST: "grasp lost",
    FailureKind.NOT_HELD: "grasp lost",
    FailureKind.HANDS_FULL: "failed",
    FailureKind.WRONG_GRASP: "failed",
    FailureKind.NOT_OPEN: "blocked",
    FailureKind.NO_STAIN: "failed",
    FailureKind.STAIN_LEFT: "failed",
    FailureKind.NO_SKILL: "failed",
    FailureKind.PHYSICS_FAULT: "failed",
    FailureKind.WORLD_DISAGREES: "failed",
    FailureKind.GOAL_UNMET: "failed",
    FailureKind.REJECTED: "failed",
    FailureKind.STEP_LIMIT: "failed",
    FailureKind.INTERNAL_ERROR: "failed",
}


def test_the_expected_table_covers_every_kind():
    assert set(EXPECTED_WORDS) == set(FailureKind)
    assert set(RECOVERY_KINDS) == set(FailureKind)


@pytest.mark.parametrize("kind", list(FailureKind))
def test_each_kind_is_told_to_the_planner_in_the_expected_word(kind):
    assert recovery_kind(kind) == EXPECTED_WORDS[kind]
    assert recovery_kind(kind) in FAILURE_KINDS


def test_a_failure_of_no_kind_is_told_as_failed():
    assert recovery_kind(None) == "failed"


class RecordingPlanner:
    can_recover = True

    def __init__(self) -> None:
        self.told: list[Recovery] = []

    def plan(self, instruction: str):
        raise AssertionError("a recovery answer that runs needs no fresh plan")

    def recover(self, instruction: str, recovery: Recovery) -> Plan:
        self.told.append(recovery)
        return Plan((SkillCall(Verb.GOTO, "table"),))


def test_the_replanner_tells_the_planner_the_kind_not_the_text():
    """The reason's words say "not found"; the kind says the object is not in the gripper: the
    planner hears the kind's word."""
    planner = RecordingPlanner()
    PlannerReplanner(planner).replan("put the cup on the table", [], SkillCall(Verb.PLACE_ON, "table"),
                                     "not found: something", ExecutionState(), kind=FailureKind.NOT_HELD)
    assert [r.kind for r in planner.told] == ["grasp lost"]


def test_a_skill_failure_needs_a_kind():
    with pytest.raises(TypeError):
        SkillFailure("unreachable: no path")
    with pytest.raises(TypeError):
        SkillFailure("unreachable", "no path")
    failure = SkillFailure(FailureKind.UNREACHABLE, "no path", tried=2)
    assert (failure.kind, failure.detail, failure.reason, failure.details) == (
        FailureKind.UNREACHABLE, "no path", "unreachable: no path", {"tried": 2})
    assert SkillFailure(FailureKind.NOT_OPEN).reason == "not open"


class _Clock:
    """The robot a skill body is timed on: only its clock is read."""

    def proprioception(self):
        return SimpleNamespace(time=0.0)


def _ctx():
    return SimpleNamespace(robot=_Clock())


def test_timed_run_keeps_the_kind_of_a_raised_failure():
    def body():
        raise SkillFailure(FailureKind.NO_ROOM, "x", spots=0)

    result = timed_run("place_on", "desk", _ctx(), body)
    assert not result.success
    assert (result.kind, result.reason, result.details) == (FailureKind.NO_ROOM, "no room: x", {"spots": 0})


def test_timed_run_turns_a_physics_fault_into_its_kind():
    def body():
        raise PhysicsFault("physics diverged (non-finite velocities)")

    result = timed_run("goto", "table", _ctx(), body)
    assert not result.success and result.kind == FailureKind.PHYSICS_FAULT
    assert result.reason == describe(FailureKind.PHYSICS_FAULT, "physics diverged (non-finite velocities)")
    assert result.details == {"physics_fault": "physics diverged (non-finite velocities)"}


def test_a_success_has_no_kind():
    result = timed_run("goto", "table", _ctx(), lambda: {"ok": 1})
    assert result.success and result.kind is None and result.reason == ""


class _StuckBase:
    """A base that never moves; each step reports ``fault`` or a collision."""

    def __init__(self, fault: str | None) -> None:
        self.fault = fault
        self.joints = JointState((0.0, 0.0, 0.0), 0.6, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def proprioception(self):
        return SimpleNamespace(joints=self.joints, base_pose=self.joints.base, time=0.0, gripper_width=0.0)

    def step(self, command=None, duration=None):
        return StepResult(0.0, 0 if self.fault else 1, self.fault)


def test_the_follower_says_whether_a_physics_fault_stopped_it():
    path = BasePath(((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    faulted = PathFollower(_StuckBase("physics diverged (non-finite velocities)")).follow(path)
    assert not faulted.reached and faulted.fault
    bumped = PathFollower(_StuckBase(None)).follow(path)
    assert not bumped.reached and not bumped.fault and bumped.reason == "the base touched an obstacle"


def test_an_arm_motion_with_no_clear_order_is_a_collision():
    robot = _StuckBase(None)
    arm = ArmMotion(robot)
    start = robot.joints
    around, _ = arm.spheres(start)
    result = arm.move_to(replace(start, lift=start.lift + 0.2), obstacles=np.asarray(around))
    assert not result.success and result.kind == FailureKind.COLLISION
    assert result.reason == "no collision-free arm motion to the target"


# Reading a reason's text to decide: its prefix or suffix, splitting it, or looking for words in
# it. Reasons are for people; code reads the kind.
TEXT_TESTS = (
    re.compile(r"\breason\w*\s*\.\s*(?:startswith|endswith|split|rsplit|partition|rpartition|find|index)\s*\("),
    re.compile(r"\bin\s+[\w.()\[\]]*\breason\b"),
)


def test_no_code_reads_the_text_of_a_reason():
    found = []
    for package in ("skills", "agent", "planner"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for number, line in enumerate(path.read_text().splitlines(), start=1):
                if any(pattern.search(line) for pattern in TEXT_TESTS):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not found, "reasons are read as text:\n" + "\n".join(found)


@pytest.mark.parametrize("line", [
    'if not failure.reason.startswith("unreachable"):',
    'if "physics" in reason:',
    '("collision: " if "collision" in motion.reason else "blocked: ")',
    'head = reason.split(":", 1)[0]',
    'reasons = Counter(r.reason.split(":")[0] for r in valid)',
])
def test_the_source_check_catches_reading_a_reason(line):
    assert any(pattern.search(line) for pattern in TEXT_TESTS)
