"""Standoff poses: where the base stands to work at a point, as the SLAP paper defines them.

Given a predicted interaction point p, a standoff direction v and a distance d,
the base stands at ``p - d * v`` facing v. The Stretch's arm reaches out of the
base's right side (-y), so "facing v" means the arm points along v and the
base's heading is v turned by +90 degrees.

The direction v comes from the map: the receptacle's front is taken to be the
side of p with free floor. Candidate directions all around p are tried; each
must put the whole base footprint on free floor in the region the robot can
reach; among those, the
one nearest to the straight line from the robot to p wins (it approaches from
the side the robot already sees, usually the front).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skills.motion.base_planner import BasePlanner

ARM_SIDE = -math.pi / 2


@dataclass(frozen=True)
class StandoffConfig:
    """distance: from p to the base's axle (m), where a top-down grasp reaches comfortably (the arm
    reaches 0.15-0.68 m out pointing down); directions: candidates tried around p; extra_distances:
    offsets tried when no direction fits at ``distance``."""

    distance: float = 0.55
    directions: int = 24
    extra_distances: tuple[float, ...] = (0.0, -0.05, 0.05, -0.1, 0.1, 0.13)

    def __post_init__(self) -> None:
        if self.distance <= 0 or self.directions < 4:
            raise ValueError("distance must be > 0 and directions >= 4")


def standoff_pose(p: tuple[float, float], v: tuple[float, float], d: float) -> tuple[float, float, float]:
    """pos = p - d * v, heading such that the arm (base -y) points along v."""
    n = math.hypot(*v)
    if n < 1e-9:
        raise ValueError("standoff direction must be non-zero")
    vx, vy = v[0] / n, v[1] / n
    return (p[0] - d * vx, p[1] - d * vy, math.atan2(vy, vx) - ARM_SIDE)


Pose = tuple[float, float, float]


def choose_standoff(planner: BasePlanner, p: tuple[float, float], robot_pose: Pose,
                    config: StandoffConfig | None = None) -> tuple[Pose, tuple[float, float]] | None:
    """A reachable standoff pose for point p and the direction v it uses, or None if p has no
    free side the robot can get to."""
    config = config or StandoffConfig()
    region = planner.region(robot_pose)
    toward = np.array(p) - np.array(robot_pose[:2])
    toward_angle = math.atan2(toward[1], toward[0]) if np.linalg.norm(toward) > 1e-6 else 0.0
    angles = [toward_angle + 2 * math.pi * k / config.directions for k in range(config.directions)]
    angles.sort(key=lambda a: abs((a - toward_angle + math.pi) % (2 * math.pi) - math.pi))
    for extra in config.extra_distances:
        for a in angles:
            v = (math.cos(a), math.sin(a))
            pose = standoff_pose(p, v, config.distance + extra)
            if planner.can_reach(robot_pose, pose, region):
                return pose, v
    return None


def in_reach(pose: Pose, p, out_range: tuple[float, float] = (0.35, 0.65), along_limit: float = 0.25) -> bool:
    """Whether point p is already where a standoff would put it: on the arm side, ``out_range``
    metres out from the axle and within ``along_limit`` of it along the heading."""
    x, y, yaw = pose
    dx, dy = p[0] - x, p[1] - y
    along = dx * math.cos(yaw) + dy * math.sin(yaw)
    out = dx * math.sin(yaw) - dy * math.cos(yaw)
    return out_range[0] <= out <= out_range[1] and abs(along) <= along_limit
