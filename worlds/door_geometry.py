"""A hinged door's geometry and the motions that open and close it: the hooked handle's arc about
the hinge, the push that shuts it, and the base poses from which the arm follows either.

Nothing here reads the ground truth: the scripted experts build a `DoorGeometry` from the
simulator (`worlds.experts.doors.read_door`), the heuristic door skill from what its head scan
saw (`skills.heuristic.doors.PerceivedDoor.geometry`), and both plan the same motion with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds.geometry import mujoco_quaternion, rot2, rot_z, to_base
from worlds.moving_standoff import moving_standoff
from worlds.reach import HORIZONTAL, Reach, keyframes, solve_moving, table

# The pads close 13 mm short of the grasp centre along the gripper.
PAD_OFFSET = 0.013
# Wide open, the pad centres sit 9.1 cm either side of the gripper's axis: with the axis this far
# in front of the bar, the rear pad passes through the slot between the bar and the door.
HOOK_OUT = 0.0625


@dataclass(frozen=True)
class DoorGeometry:
    """A door's hinge, closed orientation, handle and panel (world frame)."""

    name: str
    joint: str
    hinge: np.ndarray
    closed_rotation: np.ndarray
    handle_local: np.ndarray
    width: float
    thickness: float
    open_range: tuple[float, float]

    def rotation(self, theta: float) -> np.ndarray:
        # The hinge axis is the door body's -z.
        return self.closed_rotation @ rot_z(-theta)

    def point(self, theta: float, local) -> np.ndarray:
        return self.hinge + self.rotation(theta) @ np.asarray(local, dtype=float)

    def handle(self, theta: float) -> np.ndarray:
        return self.point(theta, self.handle_local)

    def normal(self, theta: float) -> np.ndarray:
        """Outward normal of the door's front face (world, horizontal unit 3-vector)."""
        return self.rotation(theta) @ np.array([1.0, 0.0, 0.0])

    def angle_at(self, point: np.ndarray, most: float) -> float:
        """The door angle at which its face passes through ``point`` (clipped to [0, most])."""
        d = np.asarray(point, dtype=float) - self.hinge
        x, y = float(d @ self.normal(0.0)), float(d @ self.tangent(0.0))
        return float(np.clip(math.atan2(x, y), 0.0, most))

    def tangent(self, theta: float) -> np.ndarray:
        """Along the door's face from the hinge toward the handle (world, horizontal unit 3-vector)."""
        return self.rotation(theta) @ np.array([0.0, 1.0, 0.0])

    def panel(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """The outer face as a 2-D segment (world) at door angle theta."""
        a = self.point(theta, (self.thickness, 0.0, 0.0))[:2]
        return a, self.point(theta, (self.thickness, self.width, 0.0))[:2]

    def face_point(self, theta: float, along: float, z: float, out: float = 0.0) -> np.ndarray:
        """A point ``out`` metres in front of the outer face, ``along`` metres from the hinge, at
        height z (world)."""
        p = self.point(theta, (self.thickness + out, along, 0.0))
        p[2] = z
        return p


def moving_reaches(points_world: np.ndarray, approach_world: np.ndarray, base: tuple[float, float, float]
                   ) -> list[Reach] | None:
    """Solutions (base driving along its heading) for world points with world approach directions;
    None when any point is out of reach from ``base``."""
    tb = table(*HORIZONTAL)
    local = to_base(points_world, base)
    R = rot2(base[2])
    out = []
    for p, a in zip(local, approach_world, strict=True):
        found = solve_moving(tb, p, np.array([*(R.T @ a[:2]), 0.0]))
        if found is None:
            return None
        out.append(found[0])
    return out


def hook_pose(door: DoorGeometry, theta: float, dz: float = 0.0, along: float = 0.0, out: float = HOOK_OUT,
              side: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Grasp-centre point and gripper direction hooking the bar at door angle theta, the gripper
    coming from beyond the door's free edge (side 1) or from the hinge's side (side -1)."""
    local = door.handle_local + np.array([out, side * (-PAD_OFFSET + along), dz])
    return door.point(theta, local), -side * door.tangent(theta)[:2]


def arc_points(door: DoorGeometry, theta: float, side: int = 1, samples: int = 17
               ) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """The hooked grasp along the whole swing to ``theta``: points (samples, 3), gripper
    directions (samples, 2) and the door's panel at each sample (for standoff checks)."""
    thetas = np.linspace(0.0, theta, samples)
    hooks = [hook_pose(door, t, out=HOOK_OUT if t == 0 else 0.0, side=side) for t in thetas]
    return (np.array([h[0] for h in hooks]), np.array([h[1] for h in hooks]),
            [door.panel(t) for t in thetas])


def arc_standoff(door: DoorGeometry, theta: float, obstacles: np.ndarray, rng: np.random.Generator,
                 side: int = 1, stats: dict | None = None):
    """A base pose (`moving_standoff`) from which the hooked grasp can follow the swing to
    ``theta``, the arm pointing -23..+52 degrees off the arc's mean gripper direction; None if
    no candidate keeps clear of ``obstacles`` (F, 4 rectangles) and the door."""
    points, approach, panels = arc_points(door, theta, side)
    mean = -side * door.tangent(theta / 2)
    arm_dirs = [math.atan2(mean[1], mean[0]) + float(rng.uniform(-0.4, 0.9)) for _ in range(20)]
    return moving_standoff(table(*HORIZONTAL), points, approach, arm_dirs, obstacles, panels, rng,
                           arm0=(0.2, 0.5), forward_range=(-0.3, 1.2), tries=80, base_clearance=0.02, stats=stats)


def open_path(door: DoorGeometry, theta: float, dz: float = 0.0, along: float = 0.0, side: int = 1
              ) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    """`OpenDoor`'s six keyframes in the world: grasp-centre points (6, 3), gripper directions
    (6, 2) and whether the gripper is closed at each (the last two share the slide-out point)."""
    hook, direction = hook_pose(door, 0.0, dz, along, side=side)
    mid, mid_dir = hook_pose(door, theta / 2, dz, along, out=0.0, side=side)
    end, end_dir = hook_pose(door, theta, dz, along, out=0.0, side=side)
    t0, tf = side * door.tangent(0.0), side * door.tangent(theta)
    points = np.array([hook + 0.12 * t0, hook, mid, end, end + 0.12 * tf, end + 0.12 * tf])
    directions = np.array([direction, direction, mid_dir, end_dir, end_dir, end_dir])
    return points, directions, [False, True, True, True, True, False]


def open_keyframes(door: DoorGeometry, theta: float, base: tuple[float, float, float], dz: float = 0.0,
                   along: float = 0.0, side: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`open_path` as keyframes solved from ``base`` (base frame: positions, quaternions,
    gripper); raises RuntimeError when the arc is out of reach from there."""
    points, directions, closed = open_path(door, theta, dz, along, side)
    reaches = moving_reaches(points[:5], directions[:5], base)
    if reaches is None:
        raise RuntimeError("the handle's arc is out of reach from the standoff")
    return keyframes(list(zip([*reaches, reaches[-1]], closed, strict=True)))


def level_keyframes(points: np.ndarray, directions: np.ndarray, closed: list[bool],
                    base: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keyframes (base frame at ``base``) with the gripper level and pointing along each world
    direction, not solved for reach: the executor's IK, which may drive the base along its
    heading, finds the joints (for a base that stopped near, not at, a planned standoff)."""
    tb = table(*HORIZONTAL)
    R = rot2(base[2])
    quats = []
    for d in directions:
        local = R.T @ np.asarray(d, dtype=float)[:2]
        i = int(np.argmax(tb.rotations[:, :2, 0] @ (local / np.linalg.norm(local))))
        ref = tb.rotations[i, :2, 0]
        turn = math.atan2(local[1], local[0]) - math.atan2(ref[1], ref[0])
        quats.append(mujoco_quaternion(rot_z(turn) @ tb.rotations[i]))
    return to_base(points, base), np.array(quats), np.array([1.0 if c else 0.0 for c in closed])


def push_line(door: DoorGeometry, theta0: float, along: float, until: float, z: float, end_out: float = -0.005
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`CloseDoor`'s push: from the open door's face (``along`` m from the hinge, 1 cm out) to
    ``end_out`` m before the closed face (5 mm past it: the expert knows where it is), ``until``
    m from the hinge, at height z: start, end (world) and the horizontal unit direction."""
    start = door.face_point(theta0, along, z, 0.01)
    end = door.face_point(0.0, until, z, end_out)
    direction = (end - start)[:2] / np.linalg.norm((end - start)[:2])
    return start, end, direction


def push_keyframe_points(start: np.ndarray, end: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The push's four keyframe points: 8 cm back along it, contact, shut, 10 cm back."""
    d3 = np.r_[direction, 0.0]
    return np.array([start - 0.08 * d3, start, end, end - 0.10 * d3])


def push_standoff(door: DoorGeometry, theta0: float, line: tuple[np.ndarray, np.ndarray, np.ndarray],
                  obstacles: np.ndarray, rng: np.random.Generator, stats: dict | None = None):
    """A base pose (`moving_standoff`) from which the closed gripper can follow the whole push,
    the arm pointing near the push or into the closed door; None if none keeps clear."""
    start, end, direction = line
    points = np.array([start + t * (end - start) for t in np.linspace(0.0, 1.0, 7)])
    d3 = np.r_[direction, 0.0]
    points = np.concatenate([[start - 0.08 * d3], points, [end - 0.10 * d3]])
    approach = np.repeat(direction[None], len(points), axis=0)
    angle = math.atan2(direction[1], direction[0])
    inward = -door.normal(0.0)
    dirs = [angle + float(rng.uniform(-0.6, 0.6)) for _ in range(8)] + [
        math.atan2(inward[1], inward[0]) + float(rng.uniform(-0.4, 0.4)) for _ in range(8)]
    return moving_standoff(table(*HORIZONTAL), points, approach, dirs, obstacles,
                           [door.panel(door.angle_at(p, theta0)) for p in points], rng, arm0=(0.03, 0.3),
                           forward_range=(-0.9, 1.2), tries=60, base_clearance=0.02, stats=stats)
