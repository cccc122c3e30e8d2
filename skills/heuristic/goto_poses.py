"""Where goto stands and how it gets there: the first free pose of a list that a path leads to,
distinct standoff candidates, the nearest free floor toward a point, and the poses before a
receptacle's front and around the person it looks or stands from.
"""

from __future__ import annotations

import math

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.motion.base_planner import BasePlanner
from skills.motion.standoff import facing_yaw
from skills.navigation import NavigationConfig, drive_to


def drive_to_first(ctx: SkillContext, planner: BasePlanner, poses, target: str, navigation: NavigationConfig):
    """Drive to the first of ``poses`` that is free on ``planner``'s map and that a path leads
    to; that pose, or None."""
    for pose in poses:
        if not planner.valid(*pose):
            continue
        try:
            drive_to(ctx, pose, navigation, [target])
        except SkillFailure as failure:
            if failure.kind != FailureKind.UNREACHABLE:
                raise
            continue
        return pose
    return None


def spread(candidates: list, n: int) -> list:
    """The best candidate, then the next best ones at least 0.3 m from those taken (a failed
    drive to one pose would fail to its neighbours too)."""
    out = []
    for c in candidates:
        if all(math.hypot(c.pose[0] - o.pose[0], c.pose[1] - o.pose[1]) >= 0.3 for o in out):
            out.append(c)
            if len(out) == n:
                break
    return out


def closest_reachable(planner: BasePlanner, point: np.ndarray, here) -> tuple[float, float, float] | None:
    """A free pose in the robot's region as near ``point`` as possible but at least 0.7 m away,
    heading toward the point."""
    cells = np.argwhere(planner.region(here))
    if len(cells) == 0:
        return None
    spots = np.array(planner.grid.origin) + (cells + 0.5) * planner.grid.resolution
    d = np.linalg.norm(spots - np.asarray(point)[:2], axis=1)
    d[d < 0.7] = np.inf
    for k in np.argsort(d)[:200]:
        if not np.isfinite(d[k]):
            return None
        x, y = spots[k]
        pose = (float(x), float(y), float(math.atan2(point[1] - y, point[0] - x)))
        if planner.valid(*pose):
            return pose
    return None


def open_front_poses(centre, normal, distances: tuple[float, ...], door, shifts: tuple[float, ...]
                     ) -> list[tuple[float, float, float]]:
    """Poses to stand at on the return to a front, arm toward it: ``distances`` (m) out from its
    ``centre`` along its ``normal``; then, for a door the agent opened (``door``, a
    `skills.heuristic.doors.PerceivedDoor`, or None), the same moved ``shifts`` (m) along the
    front away from the hinge, those that keep the arm's line 10 cm inside the opening. Traced: a
    fridge door swung to 74 degrees stood over all five poses before the front's centre, and the
    return with the bottle found no front and no shelf."""
    yaw = facing_yaw(normal)
    c, n = np.asarray(centre, dtype=float), np.asarray(normal, dtype=float)
    offsets = [0.0] + ([] if door is None else [s for s in shifts if 0 < s <= door.width / 2 - 0.1])
    tangent = np.zeros(2) if door is None else np.asarray(door.tangent, dtype=float)
    return [(float(p[0]), float(p[1]), yaw) for s in offsets for d in distances
            for p in [c + d * n + s * tangent]]


def look_poses_before(centre, normal, distances: tuple[float, ...] = (1.0, 1.2, 0.8),
                      turns: tuple[float, ...] = (0.0, 0.4, -0.4, 0.7, -0.7)) -> list[tuple[float, float, float]]:
    """Poses to look at a face from: ``distances`` out from its ``centre`` along its ``normal``
    turned by each of ``turns`` (rad; within 0.7 the face is still seen face-on enough to judge,
    `FaceCandidate.seen`), the arm toward the centre; straight out first. The floor straight out
    may not be mapped yet (the planner takes unknown floor for blocked: a fridge approached
    from its side had no look pose at all), while the floor to one side is."""
    base = math.atan2(normal[1], normal[0])
    poses = []
    for turn in turns:
        u = (math.cos(base + turn), math.sin(base + turn))
        poses += [(float(centre[0] + d * u[0]), float(centre[1] + d * u[1]), facing_yaw(u)) for d in distances]
    return poses


def look_poses_around(body: np.ndarray, first_side: float, look: int, distance: float
                      ) -> list[tuple[float, float, float]]:
    """Poses ``distance`` from ``body`` (x, y) with the arm toward it, on other sides than
    ``first_side`` (the direction, from the body, of the first look): a quarter turn around for
    look 0, the other quarter for look 1, behind for look 2, then the remaining ones in turn
    (to try when the first cannot be reached)."""
    turns = (math.pi / 2, -math.pi / 2, math.pi)
    k = look % len(turns)
    poses = []
    for turn in turns[k:] + turns[:k]:
        normal = (math.cos(first_side + turn), math.sin(first_side + turn))
        poses.append((float(body[0] + distance * normal[0]), float(body[1] + distance * normal[1]),
                      facing_yaw(normal)))
    return poses
