"""Fixed-base reach of the Stretch's gripper, for planning keyframes (the experts, and the door
motion the heuristic door skill shares with them).

With the base still and the wrist's pitch and roll fixed, the grasp centre is
``g(yaw) + (0, -arm, lift)`` in the base frame: the lift moves it straight up,
the arm straight out along -y, and only the wrist yaw moves it sideways. So for a
target point the yaw follows from its along-heading coordinate, then arm and lift
from the other two. `ReachTable` tabulates g and the gripper's rotation over the
yaw range where g's x grows monotonically (the gripper pointing away from the base).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from worlds.geometry import mujoco_quaternion
from worlds.joint_limits import ARM_RANGE, LIFT_RANGE
from worlds.kinematics import GRASP_FRAME, JointState, StretchKinematics


@dataclass(frozen=True)
class Reach:
    """A joint solution in the base frame: lift, arm, wrist yaw, pitch and roll, and how far
    (m) the base has driven forward along its heading (0: fixed base)."""

    lift: float
    arm: float
    yaw: float
    pitch: float
    roll: float
    forward: float = 0.0

    def state(self, gripper: float = 0.0) -> JointState:
        return JointState((self.forward, 0.0, 0.0), self.lift, self.arm, self.yaw, self.pitch, self.roll, gripper,
                          0.0, 0.0)


class ReachTable:
    """g(yaw) and the gripper's rotation, in the base frame, for one wrist pitch and roll."""

    def __init__(self, pitch: float, roll: float, yaw_range: tuple[float, float] = (-1.57, 1.57),
                 samples: int = 629) -> None:
        self.pitch, self.roll = pitch, roll
        self.kin = kinematics()
        yaws = np.linspace(*yaw_range, samples)
        poses = [self.kin.frame_pose(JointState((0, 0, 0), 0.0, 0.0, float(y), pitch, roll, 0.0, 0.0, 0.0),
                                     GRASP_FRAME) for y in yaws]
        g = np.array([p[:3, 3] for p in poses])
        keep = np.concatenate([[True], np.diff(g[:, 0]) > 1e-6])
        # Keep the longest monotonically increasing run of g_x.
        runs, start = [], 0
        for i in range(1, len(keep)):
            if not keep[i]:
                runs.append((start, i))
                start = i
        runs.append((start, len(keep)))
        a, b = max(runs, key=lambda r: r[1] - r[0])
        if g[:, 0].max() - g[:, 0].min() < 0.01:
            a, b = 0, 1
        self.yaws = yaws[a:b]
        self.g = g[a:b]
        self.rotations = np.array([p[:3, :3] for p in poses])[a:b]

    @property
    def yaw_free(self) -> bool:
        """True when the grasp centre lies on the wrist's yaw axis (gripper pointing down): then
        the yaw does not move it and is free; the point must lie under the arm."""
        return len(self.yaws) < 3

    def solve(self, point: np.ndarray, yaw: float = 0.0, tolerance: float = 0.004) -> Reach | None:
        """The fixed-base solution putting the grasp centre at ``point`` (base frame), or None.
        ``yaw`` is used only when the yaw is free."""
        point = np.asarray(point, dtype=float)
        if self.yaw_free:
            g = self.kin.frame_pose(Reach(0.0, 0.0, yaw, self.pitch, self.roll).state(), GRASP_FRAME)[:3, 3]
            arm, lift = g[1] - point[1], point[2] - g[2]
            if (abs(point[0] - g[0]) > tolerance or not ARM_RANGE[0] <= arm <= ARM_RANGE[1]
                    or not LIFT_RANGE[0] <= lift <= LIFT_RANGE[1]):
                return None
            return Reach(float(lift), float(arm), yaw, self.pitch, self.roll)
        lift, arm, yaw, ok = self.solve_many(point[None])
        if not ok[0]:
            return None
        return Reach(float(lift[0]), float(arm[0]), float(yaw[0]), self.pitch, self.roll)

    def solve_many(self, points: np.ndarray, margin: float = 0.0):
        """Vectorized `solve`: (lift, arm, yaw, ok) arrays for (N, 3) base-frame points;
        ``margin`` keeps that far inside the joint ranges."""
        gx = self.g[:, 0]
        px, py, pz = points[..., 0], points[..., 1], points[..., 2]
        inside = (px >= gx[0]) & (px <= gx[-1])
        yaw = np.interp(px, gx, self.yaws)
        arm = np.interp(yaw, self.yaws, self.g[:, 1]) - py
        lift = pz - np.interp(yaw, self.yaws, self.g[:, 2])
        ok = (inside & (arm >= ARM_RANGE[0] + margin) & (arm <= ARM_RANGE[1] - margin)
              & (lift >= LIFT_RANGE[0] + margin) & (lift <= LIFT_RANGE[1] - margin))
        return lift, arm, yaw, ok

    def approach(self, yaw: np.ndarray) -> np.ndarray:
        """(..., 3) the gripper's pointing direction (grasp frame x) at the given yaws, base frame."""
        return np.stack([np.interp(yaw, self.yaws, self.rotations[:, i, 0]) for i in range(3)], axis=-1)

    def pose(self, reach: Reach) -> np.ndarray:
        """4x4 grasp-centre pose of a solution in the base frame."""
        return self.kin.frame_pose(reach.state(), GRASP_FRAME)


@lru_cache(maxsize=1)
def kinematics() -> StretchKinematics:
    """The one robot model the reach tables and the experts' forward kinematics share."""
    return StretchKinematics()


@lru_cache(maxsize=8)
def table(pitch: float = 0.0, roll: float = 0.0) -> ReachTable:
    """A cached table for a wrist pitch and roll (rad)."""
    return ReachTable(pitch, roll)


HORIZONTAL = (0.0, 0.0)
HORIZONTAL_ROLLED = (0.0, math.pi / 2)
DOWNWARD = (-math.pi / 2, 0.0)


def yaw_index(tb: ReachTable, approach: np.ndarray) -> int | None:
    """Index into the table of the yaw pointing the gripper along ``approach`` (base frame,
    horizontal part), None if no yaw does (within 1 degree)."""
    a = np.asarray(approach, dtype=float)[:2]
    a = a / np.linalg.norm(a)
    dirs = tb.rotations[:, :2, 0]
    dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    i = int(np.argmax(dirs @ a))
    return i if float(dirs[i] @ a) >= math.cos(math.radians(1.0)) else None


def solve_moving(tb: ReachTable, point: np.ndarray, approach: np.ndarray, margin: float = 0.0
                 ) -> tuple[Reach, float] | None:
    """A solution with the gripper pointing along ``approach`` (base frame, horizontal part used)
    at ``point`` (base frame), the base driven ``forward`` metres along its heading: returns
    (reach, forward) or None. The yaw follows from the direction, then forward, arm and lift
    from the point."""
    i = yaw_index(tb, approach)
    if i is None:
        return None
    g = tb.g[i]
    p = np.asarray(point, dtype=float)
    forward = float(p[0] - g[0])
    arm = float(g[1] - p[1])
    lift = float(p[2] - g[2])
    if not (ARM_RANGE[0] + margin <= arm <= ARM_RANGE[1] - margin and LIFT_RANGE[0] + margin <= lift
            <= LIFT_RANGE[1] - margin):
        return None
    return Reach(lift, arm, float(tb.yaws[i]), tb.pitch, tb.roll, forward), forward


def keyframes(reaches: list[tuple[Reach, bool]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, quaternions and gripper flags (base frame) of keyframes given as fixed-base
    solutions with a closed flag each."""
    kin = kinematics()
    positions, quats, grip = [], [], []
    for reach, closed in reaches:
        T = kin.frame_pose(reach.state(), GRASP_FRAME)
        positions.append(T[:3, 3])
        quats.append(mujoco_quaternion(T))
        grip.append(1.0 if closed else 0.0)
    return np.array(positions), np.array(quats), np.array(grip)
