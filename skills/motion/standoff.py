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

`rank_standoffs` is the reach-aware search the skills use: it scores many
candidates (directions, distances, p ahead of or behind the axle) by how well
the arm reaches p from there, their clearance and how directly the robot gets
there, all in one vectorized pass over the planner's clearance field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skills.motion.base_planner import BasePlanner, GridMap
from worlds.geometry import wrap_angle, wrap_angles

ARM_SIDE = -math.pi / 2


def arm_direction(yaw: float) -> np.ndarray:
    """The horizontal unit vector the arm extends along for a base heading ``yaw``: the
    Stretch's arm reaches out to the base's right."""
    return np.array([math.cos(yaw - math.pi / 2), math.sin(yaw - math.pi / 2)])


def facing_yaw(normal: tuple[float, float]) -> float:
    """Heading of a base whose arm (its -y side) points against ``normal``, i.e. at the face."""
    return math.atan2(-normal[1], -normal[0]) + math.pi / 2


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
    angles.sort(key=lambda a: abs(wrap_angle(a - toward_angle)))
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


@dataclass(frozen=True)
class StandoffSearchConfig:
    """Reach-aware standoff search (`rank_standoffs`).

    distances: candidate distances (m) of p from the axle, out along the arm; along_offsets: how far
    (m) p may lie ahead of (+) or behind (-) the axle along the heading (the IK's base correction
    and the arm's wrist take it up); directions: candidate directions around p.
    high_point: above this height (m) the preferred distance is ``side_distance`` (the level
    gripper reaches 0.45-0.9 m out) instead of ``top_distance`` (0.13-0.68 m pointing down).
    top_height, top_reach: the downward gripper reaches grasp points up to ``top_height`` (m)
    high (0.96 m: the lift's top), at most ``top_reach`` (m) out from the axle (0.68 m at the
    arm's full extension, less a margin for the object's size and the detector's error);
    side_reach: how far out (m) the level gripper reaches a point above ``top_height``.
    out_of_reach: for a point to be grasped, added to the score of a candidate from which the
    arm cannot reach it (`reach_band`), so every candidate that can comes first: a standoff 0.75 m
    from a flat sponge on a counter (side grasps need 5.5 cm of height) leaves the pick nothing to
    do. A surface's point is its centre, where nothing is grasped: there the preferred distance
    alone decides (placing an object held from the side needs room to extend the arm).
    wanted_clearance: clearance (m) beyond the planner's margin that a pose should keep from
    obstacles; less is penalised (tight spots make the drive and the final turn fragile).
    The weights score a candidate (lower is better): distance off the preferred one, along offset,
    turn away from the robot's line of approach, clearance shortfall and the drive's length.
    wall_height, wall_band: obstacles reaching ``wall_height`` (m) that also fill the band
    ``wall_band`` (m above p) where the arm passes are walls to `rank_standoffs`'s ``walls``
    (furniture tops with objects on them stay lower; wall cupboards over a counter leave the
    band free); wall_margin: m, the end of the arm's line at p that is not checked (the
    object's own cells).
    """

    distances: tuple[float, ...] = (0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75)
    along_offsets: tuple[float, ...] = (0.0, 0.1, -0.1, 0.2, -0.2, 0.25, -0.25)
    directions: int = 36
    high_point: float = 0.85
    top_height: float = 0.96
    top_reach: float = 0.64
    side_reach: tuple[float, float] = (0.45, 0.8)
    out_of_reach: float = 10.0
    top_distance: float = 0.55
    side_distance: float = 0.62
    wanted_clearance: float = 0.1
    distance_weight: float = 2.0
    along_weight: float = 1.0
    angle_weight: float = 0.3
    clearance_weight: float = 2.0
    drive_weight: float = 0.05
    wall_height: float = 1.3
    wall_band: tuple[float, float] = (0.05, 0.25)
    wall_margin: float = 0.1

    def __post_init__(self) -> None:
        if not self.distances or min(self.distances) <= 0 or self.directions < 4:
            raise ValueError("distances must be positive (at least one) and directions >= 4")
        if self.wanted_clearance < 0:
            raise ValueError("wanted_clearance must be >= 0")
        if not 0 < self.side_reach[0] < self.side_reach[1] or self.top_reach <= 0:
            raise ValueError("top_reach must be > 0 and side_reach an increasing pair of positive distances")

    def wall_heights(self, z: float) -> tuple[float, float]:
        """The band (m) the arm passes at for a point at height ``z``."""
        return z + self.wall_band[0], z + self.wall_band[1]

    def reach_band(self, height: float | None) -> tuple[float, float]:
        """How far out (m) from the axle the arm reaches a point at ``height`` (unknown: taken as
        low): any distance a downward grasp reaches up to ``top_height``, the level gripper's
        band above it."""
        if height is not None and height > self.top_height:
            return self.side_reach
        return (0.0, self.top_reach)


@dataclass(frozen=True)
class StandoffCandidate:
    """A standoff pose, its direction v, the along offset used, its clearance (m, beyond the
    planner's margin) and its score (lower is better)."""

    pose: Pose
    direction: tuple[float, float]
    along: float
    clearance: float
    score: float


def rank_standoffs(planner: BasePlanner, p, robot_pose: Pose, config: StandoffSearchConfig | None = None,
                   height: float | None = None, grasp: bool = False,
                   walls: GridMap | None = None) -> list[StandoffCandidate]:
    """Every free standoff pose around point p (x, y) that the robot can get to, best first.

    Candidates combine the directions around p, the distances and the along offsets; each must
    put the footprint on free floor with the planner's margin, in the robot's region. They are
    scored by how well the arm reaches p from there (the preferred distance depends on p's
    ``height``: high points are taken from the side; when p is to be grasped (``grasp``),
    candidates out of the arm's reach come last), clearance, and how directly the robot
    approaches. With ``walls`` (obstacles too tall to reach over: walls, tall cupboards), a
    candidate whose arm would have to pass through one to get to p is left out: the other side
    of a wall can be free floor within reach, and the map knows the wall. All checks are
    vectorized over the candidates.
    """
    config = config or StandoffSearchConfig()
    px, py = float(p[0]), float(p[1])
    toward = np.array([px - robot_pose[0], py - robot_pose[1]])
    toward_angle = math.atan2(toward[1], toward[0]) if np.linalg.norm(toward) > 1e-6 else 0.0
    angles = toward_angle + 2 * math.pi * np.arange(config.directions) / config.directions
    a, d, s = np.meshgrid(angles, np.asarray(config.distances, float), np.asarray(config.along_offsets, float),
                          indexing="ij")
    a, d, s = a.ravel(), d.ravel(), s.ravel()
    vx, vy = np.cos(a), np.sin(a)
    yaw = a - ARM_SIDE
    # The base stands d back from p along v, shifted by -s along its heading (so p lies s ahead).
    x = px - d * vx - s * np.cos(yaw)
    y = py - d * vy - s * np.sin(yaw)
    poses = np.column_stack([x, y, yaw])
    pts = planner.footprint.points_many(poses)
    n, m, _ = pts.shape
    clearance = planner.clearance.at(pts.reshape(-1, 2)).reshape(n, m).min(axis=1) - planner.config.margin
    region = planner.region(robot_pose)
    x0, x1, _ = planner.footprint.box
    mid = (x0 + x1) / 2
    ci = np.floor((x + mid * np.cos(yaw) - planner.grid.origin[0]) / planner.grid.resolution).astype(int)
    cj = np.floor((y + mid * np.sin(yaw) - planner.grid.origin[1]) / planner.grid.resolution).astype(int)
    nx, ny = region.shape
    inside = (ci >= 0) & (ci < nx) & (cj >= 0) & (cj < ny)
    ok = clearance > 0
    if planner.footprint.payload is not None:
        ok &= planner.valid_many(poses)
    ok[inside] &= region[ci[inside], cj[inside]]
    ok &= inside
    if walls is not None:
        # The arm leaves the mast where the base, driven along its heading as the IK asks, puts it
        # abreast of p: neither that drive nor the arm may pass through a wall.
        roots = np.column_stack([px - d * vx, py - d * vy])
        ok &= ~arm_path_blocked(walls, np.column_stack([x, y]), roots)
        ok &= ~arm_path_blocked(walls, roots, (px, py), config.wall_margin)
    preferred = config.side_distance if height is not None and height > config.high_point else config.top_distance
    turn = np.abs(wrap_angles(a - toward_angle)) / math.pi
    drive = np.hypot(x - robot_pose[0], y - robot_pose[1])
    shortfall = np.maximum(0.0, config.wanted_clearance - clearance)
    near, far = config.reach_band(height)
    unreachable = ((d < near) | (d > far)) & grasp
    score = (config.distance_weight * np.abs(d - preferred) + config.along_weight * np.abs(s)
             + config.angle_weight * turn + config.clearance_weight * shortfall + config.drive_weight * drive
             + config.out_of_reach * unreachable)
    order = np.flatnonzero(ok)[np.argsort(score[ok], kind="stable")]
    return [StandoffCandidate((float(x[k]), float(y[k]), wrap_angle(yaw[k])), (float(vx[k]), float(vy[k])),
                              float(s[k]), float(clearance[k]), float(score[k])) for k in order]


def arm_path_blocked(walls: GridMap, starts: np.ndarray, ends, end_margin: float = 0.0) -> np.ndarray:
    """For each of (N, 2) ``starts``, whether the straight line from it to its end ((N, 2), or
    one (2,) for all), short of the last ``end_margin`` m, crosses a blocked cell of ``walls``."""
    starts = np.asarray(starts, dtype=float).reshape(-1, 2)
    ends = np.broadcast_to(np.asarray(ends, dtype=float)[..., :2], starts.shape)
    span = np.linalg.norm(ends - starts, axis=1)
    t = np.linspace(0.0, 1.0, int(np.ceil(float(span.max(initial=0.0)) / (walls.resolution / 2))) + 2)
    reach = np.clip((span - end_margin) / np.maximum(span, 1e-9), 0.0, 1.0)
    along = starts[:, None, :] + (t[None, :, None] * reach[:, None, None]) * (ends - starts)[:, None, :]
    i = np.floor((along[..., 0] - walls.origin[0]) / walls.resolution).astype(int)
    j = np.floor((along[..., 1] - walls.origin[1]) / walls.resolution).astype(int)
    nx, ny = walls.blocked.shape
    inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    hit = np.zeros(i.shape, dtype=bool)
    hit[inside] = walls.blocked[i[inside], j[inside]]
    return hit.any(axis=1)
