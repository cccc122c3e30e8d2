"""Driving the base to a pose on the robot's map: plan, follow, and when blocked look around and
plan again; a start pose the map puts too near an obstacle is first stepped or planned out of.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.looking import look_around
from skills.motion.base_planner import QUICK_SOLVE_ITERATIONS, BasePath, BasePlanner, PlannerConfig
from skills.motion.follower import PathFollower


@dataclass(frozen=True)
class NavigationConfig:
    """replans: how often a blocked drive is re-planned after looking around again."""

    replans: int = 3
    planner: PlannerConfig = PlannerConfig()

    def __post_init__(self) -> None:
        if self.replans < 0:
            raise ValueError("replans must be >= 0")


def drive_to(ctx: SkillContext, goal: tuple[float, float, float], config: NavigationConfig | None = None,
             queries: Sequence[str] = ()) -> BasePath:
    """Plan on the robot's map and drive to ``goal``; look around and re-plan when blocked."""
    config = config or NavigationConfig()
    reason = ""
    for _ in range(config.replans + 1):
        planner = base_planner(ctx, config.planner)
        start = ctx.robot.proprioception().base_pose
        if not planner.valid(*start) and (_step_clear(ctx, planner) or _escape(ctx, config.planner)):
            start = ctx.robot.proprioception().base_pose
        path = planner.plan(start, goal)
        if not path.ok:
            raise SkillFailure(FailureKind.UNREACHABLE, path.reason)
        result = PathFollower(ctx.robot).follow(path)
        if result.reached:
            return path
        reason = result.reason
        if result.fault:
            raise SkillFailure(FailureKind.PHYSICS_FAULT, reason)
        look_around(ctx, queries)
    raise SkillFailure(FailureKind.BLOCKED, f"{reason} (after {config.replans} re-plans)")


# Straight moves (m along the heading, backwards first) tried to step off a start pose that the
# map, seen closer since, puts within the planner's margin of an obstacle.
CLEARING_STEPS = (-0.1, 0.1, -0.2, 0.2, -0.3, 0.3)


def _step_clear(ctx: SkillContext, planner: BasePlanner) -> bool:
    """Drive straight (along the heading) to the nearest pose the planner's margin accepts, on a
    move that only ever gains clearance: the robot stands where it is without touching
    anything, but the map, seen closer since, may put an obstacle within the margin (or in
    its 5 cm cells, under the base's edge), and a plan cannot start in collision. Whether it
    moved."""
    here = ctx.robot.proprioception().base_pose
    c, s = math.cos(here[2]), math.sin(here[2])
    for d in CLEARING_STEPS:
        t = np.linspace(0.0, 1.0, max(2, int(abs(d) / planner.config.check_step) + 1))
        poses = np.column_stack([here[0] + t * d * c, here[1] + t * d * s, np.full(len(t), here[2])])
        if planner.valid(*poses[-1]) and np.all(np.diff(planner.clearance_many(poses)) >= -1e-9):
            return PathFollower(ctx.robot).follow(BasePath((here, tuple(poses[-1])))).reached
    return False


# The escape from a start pose within the planner's margin: plans with no margin beyond the
# footprint, to the nearest pose the full margin accepts, this far (m) away at most, in rings.
ESCAPE_RADII = (0.15, 0.3, 0.45)
ESCAPE_DIRECTIONS = 16
ESCAPE_TRIES = 6


def _escape(ctx: SkillContext, config: PlannerConfig) -> bool:
    """Drive `escape_path`, if there is one; whether the robot moved."""
    path = escape_path(ctx, config)
    return path is not None and PathFollower(ctx.robot).follow(path).reached


def escape_path(ctx: SkillContext, config: PlannerConfig) -> BasePath | None:
    """Where no straight step clears the margin (a counter along the arm side: driving along
    the heading keeps the same clearance), a short way out planned with no margin beyond the
    footprint, which the pose the robot stands in still has, to the nearest pose that the full
    margin accepts (`ESCAPE_RADII`, facing as now or along the way out); None if there is none."""
    here = ctx.robot.proprioception().base_pose
    quick = min(config.solve_iterations, QUICK_SOLVE_ITERATIONS)
    relaxed = base_planner(ctx, replace(config, margin=0.0, solve_iterations=quick), here)
    strict = base_planner(ctx, config, here)
    if not relaxed.valid(*here):
        return None
    goals = []
    for radius in ESCAPE_RADII:
        for angle in np.linspace(0.0, 2 * math.pi, ESCAPE_DIRECTIONS, endpoint=False):
            x, y = here[0] + radius * math.cos(angle), here[1] + radius * math.sin(angle)
            goals += [pose for pose in ((x, y, here[2]), (x, y, float(angle))) if strict.valid(*pose)]
    for goal in goals[:ESCAPE_TRIES]:
        path = relaxed.plan(here, goal)
        if path.ok:
            return path
    return None
