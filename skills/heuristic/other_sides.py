"""Standoffs on other sides of an object whose every grasp is blocked from where the robot stands.

A grasp is blocked when the gripper's way onto the object strikes a neighbour: an apple 5 cm
from a pot, whose wide-open fingers meet the pot's rim from the counter's front. The arm's
direction fixes which grasps the wrist can make, so from another side of the object other
grasps are possible: `pick_up` then drives to the best free standoffs whose arm direction
turns at least ``min_turn`` from every side already tried, and tries again from each.
"""

from __future__ import annotations

import math

import numpy as np

from skills.base import SkillContext
from skills.base_planning import base_planner
from skills.motion.base_planner import PlannerConfig
from skills.motion.standoff import StandoffSearchConfig, arm_direction, rank_standoffs


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    return math.acos(float(np.clip(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)), -1.0, 1.0)))


def other_side_standoffs(ctx: SkillContext, position: np.ndarray, count: int, min_turn: float,
                         planner_config: PlannerConfig, search: StandoffSearchConfig | None = None
                         ) -> list[tuple[float, float, float]]:
    """Up to ``count`` standoff poses for grasping the object at ``position`` (x, y, z), best
    first (`rank_standoffs`, walls respected), from which the arm reaches it, each with its
    arm direction at least ``min_turn`` (rad) from the robot's present one and from each
    other's."""
    search = search or StandoffSearchConfig()
    here = ctx.robot.proprioception().base_pose
    planner = base_planner(ctx, planner_config, here)
    z = float(position[2])
    walls = ctx.world_model.walls(search.wall_height, search.wall_heights(z))
    candidates = rank_standoffs(planner, (float(position[0]), float(position[1])), here, search, height=z,
                                grasp=True, walls=walls)
    near, far = search.reach_band(z)
    sides = [arm_direction(here[2])]
    chosen: list[tuple[float, float, float]] = []
    for candidate in candidates:
        direction = np.asarray(candidate.direction, dtype=float)
        out = float((np.asarray(position[:2], dtype=float) - np.asarray(candidate.pose[:2])) @ direction)
        if not near <= out <= far:
            continue
        if all(_angle(direction, side) >= min_turn for side in sides):
            chosen.append(candidate.pose)
            sides.append(direction)
            if len(chosen) == count:
                break
    return chosen
