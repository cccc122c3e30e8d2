"""What kind of failure stopped a skill: one enum that skills raise, retries branch on,
replanning translates for the planner and evaluations count.

A failure is a kind and a detail. The kind is what code reads: whether to try another side or
standoff, what the planner is told (`agent.executor.recovery_kind`), which row of an
evaluation's failure table it falls in. The detail is for people: what was seen, which
keyframe, how many millimetres short. No code parses a detail.

The last group of kinds is never raised by a skill: an evaluation sets them where the episode
went wrong outside any one skill (the world's check disagreeing with the skill's report, a
plan that finished without reaching its goal, an exception that is a bug).
"""

from __future__ import annotations

from enum import StrEnum


class FailureKind(StrEnum):
    """Kinds of failure; the value is the words an episode's reason starts with."""

    # -- raised by skills and the motions they run --------------------------------------------
    NOT_FOUND = "not found"
    """The detector has not seen the target (or not from where the skill must act)."""
    UNREACHABLE = "unreachable"
    """No base pose, base path or arm pose reaches what the skill must reach."""
    BLOCKED = "blocked"
    """A motion was stopped before its goal, or the world did not move as pushed (a door that
    stayed shut)."""
    COLLISION = "collision"
    """No arm motion to the goal clears what the robot sees around it."""
    NO_ROOM = "no room"
    """No free space to put the object where it must go."""
    GRASP_MISSED = "grasp missed"
    """The fingers closed on nothing."""
    GRASP_LOST = "grasp lost"
    """The object held slipped out of the gripper."""
    NOT_HELD = "not held"
    """The skill needs an object in the gripper that is not there."""
    HANDS_FULL = "hands full"
    """The skill needs an empty gripper."""
    WRONG_GRASP = "wrong grasp"
    """The object is held in a way the skill cannot use (from the side where it needs above)."""
    NOT_OPEN = "not open"
    """The receptacle must stand open first."""
    NO_STAIN = "no stain"
    """Nothing to wipe was seen on the surface."""
    STAIN_LEFT = "stain left"
    """Wiping ended with part of the stain still seen."""
    NO_SKILL = "no skill"
    """No implementation serves this argument (no trained skill, a receptacle kind the skill
    does not handle, a door the agent did not open)."""
    PHYSICS_FAULT = "physics fault"
    """The simulation became invalid; the episode ends."""

    # -- set by evaluations, never raised by a skill ---------------------------------------------
    WORLD_DISAGREES = "world disagrees"
    """The skill reported success and the world's success check says otherwise."""
    GOAL_UNMET = "goal unmet"
    """Every call of the plan ran and the world's check of its goal fails."""
    REJECTED = "rejected"
    """The plan was refused before the robot moved."""
    STEP_LIMIT = "step limit"
    """The executor stopped after its bound on skill calls."""
    INTERNAL_ERROR = "internal error"
    """An exception that is a bug, not a skill's reported failure."""


EVALUATION_KINDS = frozenset({FailureKind.WORLD_DISAGREES, FailureKind.GOAL_UNMET, FailureKind.REJECTED,
                              FailureKind.STEP_LIMIT, FailureKind.INTERNAL_ERROR})


def describe(kind: FailureKind, detail: str) -> str:
    """The reason shown to people: the kind's words, then the detail."""
    return f"{kind.value}: {detail}" if detail else kind.value

