"""A base pose from which the gripper follows a path exactly, the base driving along its heading
as needed: how a door's arc, a drawer's pull or a bottle's lift is planned so that every point
of it is reachable (the experts' and the heuristic door skill's standoffs).

The robot's outline for these checks: the base as a circle, the arm's tube as a segment from the
mast to the wrist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds.geometry import rot2, to_base
from worlds.planar import point_segment_distance, rect_distance, segment_distance
from worlds.reach import Reach, ReachTable, solve_moving, yaw_index

# The base footprint as a circle in the base frame (the axle is near the front of the body).
BASE_CENTRE = (-0.08, 0.0)
BASE_RADIUS = 0.24
# Where the arm's tube leaves the mast and where the wrist sits at arm = 0 (base frame, x and y).
ARM_ROOT = (-0.021, -0.10)
WRIST_AT_ZERO = (-0.021, -0.145)


@dataclass(frozen=True)
class MovingStandoff:
    """A standoff for a path the base follows by driving along its heading (see `moving_standoff`)."""

    pose: tuple[float, float, float]
    reaches: list[Reach]


def moving_standoff(table: ReachTable, points: np.ndarray, approach: np.ndarray, arm_directions: list[float],
                    obstacles: np.ndarray, panels: list[tuple[np.ndarray, np.ndarray]] | None,
                    rng: np.random.Generator, arm0: tuple[float, float] = (0.3, 0.45),
                    forward_range: tuple[float, float] = (-0.3, 1.0), tries: int = 40,
                    base_clearance: float = 0.04, arm_clearance: float = 0.045,
                    stats: dict | None = None) -> MovingStandoff | None:
    """A base pose from which the gripper can follow ``points`` (J, 3 world) pointing along
    ``approach`` (J, 2 world) exactly, the base driving along its heading as needed.

    Candidates: the arm pointing along one of ``arm_directions`` (world angles, rad), the arm
    extended ``arm0`` (random in the range) at the first point. Feasible when every point has a
    solution with the base's travel in ``forward_range``, the base (at each point's travel) keeps
    clear of ``obstacles`` (F, 4 rectangles) and of the panel, and the arm's tube of the panel.
    """
    for _ in range(tries):
        alpha = float(arm_directions[int(rng.integers(len(arm_directions)))])
        heading = alpha + math.pi / 2
        R = rot2(heading)
        a_dir = np.array([*(R.T @ approach[0][:2]), 0.0])
        i = yaw_index(table, a_dir)
        if i is None:
            continue
        a0 = float(rng.uniform(*arm0))
        base_xy = points[0, :2] - R @ (table.g[i][:2] + np.array([0.0, -a0]))
        pose = (float(base_xy[0]), float(base_xy[1]), float(heading))
        local = to_base(points, pose)
        reaches = []
        for k in range(len(points)):
            d = np.array([*(R.T @ approach[k][:2]), 0.0])
            found = solve_moving(table, local[k], d, margin=0.02)
            if found is None or not forward_range[0] <= found[1] <= forward_range[1]:
                _count(stats, f"reach{k}")
                break
            reach, fwd = found
            centre = base_xy + R @ np.array([fwd + BASE_CENTRE[0], BASE_CENTRE[1]])
            if rect_distance(centre[None], obstacles)[0] < BASE_RADIUS + base_clearance:
                _count(stats, f"furniture{k}")
                break
            if panels is not None:
                p0, p1 = panels[k]
                if point_segment_distance(centre, p0, p1) < BASE_RADIUS + base_clearance:
                    _count(stats, f"panel{k}")
                    break
                root = base_xy + R @ np.array([fwd + ARM_ROOT[0], ARM_ROOT[1]])
                wrist = base_xy + R @ np.array([fwd + WRIST_AT_ZERO[0], WRIST_AT_ZERO[1] - reach.arm])
                if segment_distance(root, wrist, p0, p1) < arm_clearance:
                    _count(stats, f"arm{k}")
                    break
            reaches.append(reach)
        else:
            return MovingStandoff(pose, reaches)
    return None


def _count(stats: dict | None, key: str) -> None:
    if stats is not None:
        stats[key] = stats.get(key, 0) + 1
