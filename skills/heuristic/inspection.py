"""Search by inspecting furniture tops, after the floor is explored.

Frontier exploration ends when the robot has seen all the floor it can reach, but a small
object on a desk seen only from 2-3 m covers a few dozen pixels, which the detector's mask
erosion and confidence threshold often drop (a 7 cm apple at 2.3 m: about 100 pixels
unperturbed, about 30 after a 2-pixel erosion, at the 0.5 threshold). So when no frontier is
left, goto drives to look at each furniture top the occupancy map has never seen from within
``close_range`` (`WorldModel.surfaces_to_inspect`), nearest first, from a free pose
``distances`` out facing it with the surface in sight over the mapped obstacles (a wall
between would hide it), with a few head views at it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.maps import OccupancyMap
from skills.base import SkillContext
from skills.looking import HEAD_HEIGHT, head_angles_to, observe_views
from skills.motion.base_planner import BasePlanner
from worlds.joint_limits import HEAD_PAN_RANGE


@dataclass(frozen=True)
class InspectionConfig:
    """max_inspections: surfaces looked at before the search gives up; close_range: m, a surface
    seen from nearer than this counts as inspected (the apple above leaves about 80 pixels
    after erosion at 1.6 m); heights: m, the range of a cell's highest point that makes it a
    furniture top (tables 0.45-0.8, counters to 1.1, with objects on them), walls and tall
    cupboards being higher; distances: m, (least, most) distance of the viewing pose from the
    surface point; pan_offsets: rad, head pans about the direction of the point for its views
    (the head camera sees about 68 degrees across); tried_radius: m, a surface point this near
    one already inspected is not driven to again; max_poses: free cells tried as viewing poses
    per surface, nearest the robot first."""

    max_inspections: int = 8
    close_range: float = 1.6
    heights: tuple[float, float] = (0.3, 1.25)
    distances: tuple[float, float] = (0.7, 1.3)
    pan_offsets: tuple[float, ...] = (0.0, 0.55, -0.55)
    tried_radius: float = 0.5
    max_poses: int = 400

    def __post_init__(self) -> None:
        if self.max_inspections < 0:
            raise ValueError(f"max_inspections must be >= 0, got {self.max_inspections}")
        lo, hi = self.distances
        if not 0.0 < lo < hi < self.close_range:
            raise ValueError(f"need 0 < distances[0] < distances[1] < close_range, got {self.distances}, "
                             f"{self.close_range}")
        if not self.heights[0] < self.heights[1]:
            raise ValueError(f"heights must be (low, high) with low < high, got {self.heights}")


def in_sight(occupancy: OccupancyMap, eye: np.ndarray, point: np.ndarray, near_end: float = 0.3) -> bool:
    """Whether the straight line from ``eye`` (x, y, z) down to ``point`` (x, y, z) passes over
    every mapped obstacle on the way: a cell blocks where its highest point reaches the line.
    The last ``near_end`` m are not checked (the surface itself and what stands on it)."""
    span = float(np.linalg.norm(point[:2] - eye[:2]))
    if span <= near_end:
        return True
    step = occupancy.config.cell_size / 2
    t = np.arange(0.0, span - near_end, step) / span
    along = eye[None, :] + t[:, None] * (point - eye)[None, :]
    occupied = occupancy.value_at(occupancy.occupied, along[:, :2])
    top = occupancy.value_at(occupancy.top, along[:, :2])
    return not bool(np.any(occupied & (top >= along[:, 2])))


def viewing_pose(planner: BasePlanner, region: np.ndarray, point: np.ndarray, here: Sequence[float],
                 config: InspectionConfig, occupancy: OccupancyMap | None = None) -> tuple[float, float, float] | None:
    """The free pose in ``region`` (the robot's passable cells) from which to look at ``point``
    (x, y, z): between ``config.distances`` out, facing it, with the point in sight over the
    obstacles of ``occupancy`` (when given) from the head camera's height, the nearest to the
    robot of those; None if there is none."""
    cells = np.argwhere(region)
    if len(cells) == 0:
        return None
    spots = np.array(planner.grid.origin) + (cells + 0.5) * planner.grid.resolution
    d = np.linalg.norm(spots - point[:2], axis=1)
    lo, hi = config.distances
    spots = spots[(d >= lo) & (d <= hi)]
    order = np.argsort(np.linalg.norm(spots - np.asarray(here[:2]), axis=1))
    for k in order[:config.max_poses]:
        x, y = spots[k]
        pose = (float(x), float(y), float(math.atan2(point[1] - y, point[0] - x)))
        if not planner.valid(*pose):
            continue
        if occupancy is None or in_sight(occupancy, np.array([x, y, HEAD_HEIGHT]), point):
            return pose
    return None


def next_inspection(ctx: SkillContext, planner: BasePlanner, tried: list[np.ndarray],
                    config: InspectionConfig) -> tuple[tuple[float, float, float], np.ndarray] | None:
    """The viewing pose and the surface point (x, y, top height) of the nearest surface left to
    inspect that has a viewing pose; every surface considered goes into ``tried``. None when
    none is left."""
    here = ctx.robot.proprioception().base_pose
    region = planner.region(here)
    surfaces = ctx.world_model.surfaces_to_inspect(config.close_range, config.heights)
    surfaces = [(xy, h) for xy, h in surfaces if all(np.linalg.norm(xy - t) >= config.tried_radius for t in tried)]
    surfaces.sort(key=lambda s: float(np.linalg.norm(s[0] - np.asarray(here[:2]))))
    for xy, height in surfaces:
        tried.append(xy)
        point = np.array([xy[0], xy[1], height])
        pose = viewing_pose(planner, region, point, here, config, ctx.world_model.occupancy)
        if pose is not None:
            return pose, point
    return None


def look_at_surface(ctx: SkillContext, point: np.ndarray, queries: Sequence[str], config: InspectionConfig) -> int:
    """Head views at ``point`` and beside it; returns the detections made."""
    pan, tilt = head_angles_to(ctx, point)
    views = [(float(np.clip(pan + offset, *HEAD_PAN_RANGE)), tilt) for offset in config.pan_offsets]
    return observe_views(ctx, views, queries)
