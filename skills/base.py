"""Skills: what they are given, what they return, and the registry that finds them by verb.

A skill sees the robot (commands in, observations out), the robot's own
world model and the execution state; never the simulator's ground truth. It
returns a `SkillResult` with a success flag and, when it fails, a reason a
person (or a replanning planner) can act on. Skills report their own belief of
success; evaluations judge them with the world's success checks instead.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from skills.failures import FailureKind, describe
from skills.motion.arm import ArmMotion
from skills.motion.follower import Robot
from skills.motion.ik import StretchIK
from skills.world_model import WorldModel
from worlds.world import PhysicsFault


@dataclass(frozen=True)
class SkillResult:
    """Outcome of one skill call: success, reason (empty on success: the failure's kind and
    detail in words, for people), simulated and wall seconds, and the failure's ``kind`` (None
    on success), which is what code reads."""

    verb: str
    argument: str
    success: bool
    reason: str
    sim_seconds: float
    wall_seconds: float
    details: dict = field(default_factory=dict)
    kind: FailureKind | None = None


@dataclass
class ExecutionState:
    """What the agent believes it has done: the object in the gripper (how far its bottom hangs
    below the grasp centre and its top stands above it, its horizontal radius about the grasp
    centre as seen when it was taken, and whether it was taken from the side, gripper level), the last goto
    target (name and estimated position), which receptacles it opened and, per receptacle, the
    front goto found (face centre x, y and outward normal, odometry frame) for skills that stand
    before it again once a door hides the handle it was found by, and, per hinged door it opened,
    the door model it perceived (`skills.heuristic.doors.PerceivedDoor`) for closing it again,
    and, per object put down since it was last taken, the call that put it down (verb, argument:
    the executor records it, so that a replanned fetch of an object already delivered is skipped)."""

    held: str | None = None
    held_drop: float = 0.0
    held_radius: float = 0.05
    held_top: float = 0.0
    target: str | None = None
    target_position: np.ndarray | None = None
    opened: set[str] = field(default_factory=set)
    held_side: bool = False
    fronts: dict[str, tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=dict)
    doors: dict[str, object] = field(default_factory=dict)
    delivered: dict[str, tuple[str, str]] = field(default_factory=dict)


@dataclass
class SkillContext:
    """Everything a skill may use."""

    robot: Robot
    world_model: WorldModel
    ik: StretchIK
    arm: ArmMotion
    state: ExecutionState = field(default_factory=ExecutionState)


class Skill(Protocol):
    verb: str

    def run(self, ctx: SkillContext, argument: str) -> SkillResult: ...


class SkillFailure(Exception):
    """Raised inside a skill to stop it with a kind and a detail; `timed_run` turns it into a
    result. ``reason`` is the two in words."""

    def __init__(self, kind: FailureKind, detail: str = "", **details) -> None:
        if not isinstance(kind, FailureKind):
            raise TypeError(f"a SkillFailure needs a FailureKind first, got {kind!r}")
        self.kind = kind
        self.detail = detail
        self.reason = describe(kind, detail)
        super().__init__(self.reason)
        self.details = details


def timed_run(verb: str, argument: str, ctx: SkillContext, body: Callable[[], dict | None]) -> SkillResult:
    """Run a skill body, timing it; a `SkillFailure` (or a physics fault, which ends the episode)
    becomes a failed result, not an exception."""
    sim0 = ctx.robot.proprioception().time
    wall0 = time.perf_counter()
    kind: FailureKind | None = None
    try:
        details = body() or {}
        success, reason = True, ""
    except SkillFailure as failure:
        details, success, reason, kind = failure.details, False, failure.reason, failure.kind
    except PhysicsFault as fault:
        kind = FailureKind.PHYSICS_FAULT
        details, success, reason = {"physics_fault": str(fault)}, False, describe(kind, str(fault))
    return SkillResult(verb, argument, success, reason, ctx.robot.proprioception().time - sim0,
                       time.perf_counter() - wall0, details, kind)


@dataclass
class RoutedSkill:
    """One verb served by different implementations per argument: ``routes`` maps an argument to
    the skill that runs it, every other argument goes to ``default`` (None: not served). How
    open_object runs a fridge's door heuristically and a drawer with SLAP."""

    verb: str
    routes: dict[str, Skill]
    default: Skill | None = None

    def skill_for(self, argument: str) -> Skill | None:
        return self.routes.get(argument, self.default)

    def trained_for(self, argument: str) -> bool:
        skill = self.skill_for(argument)
        return skill is not None and getattr(skill, "trained_for", lambda arg: True)(argument)

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        skill = self.skill_for(argument)
        if skill is None:
            return timed_run(self.verb, argument, ctx, lambda: _refuse(self.verb, argument, self.routes))
        return skill.run(ctx, argument)


def _refuse(verb: str, argument: str, routes: dict[str, Skill]) -> None:
    raise SkillFailure(FailureKind.NO_SKILL,
                       f"no {verb} skill serves {argument!r}; served: {', '.join(sorted(routes))}")


class SkillRegistry:
    """Skills by verb. Built explicitly (no import-time registration), so two agents can hold
    different registries, e.g. heuristic-only and heuristic+SLAP."""

    def __init__(self, skills: Iterable[Skill] = ()) -> None:
        self._skills: dict[str, Skill] = {}
        for skill in skills:
            self.register(skill)

    def register(self, skill: Skill) -> None:
        self._skills[skill.verb] = skill

    def get(self, verb: str) -> Skill:
        try:
            return self._skills[verb]
        except KeyError:
            raise KeyError(f"no skill for verb {verb!r}; registered: {', '.join(sorted(self._skills))}") from None

    @property
    def verbs(self) -> tuple[str, ...]:
        return tuple(sorted(self._skills))
