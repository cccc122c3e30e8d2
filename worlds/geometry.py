"""Angles, rotations and frames: the one place the project wraps angles, builds rotations and
converts between quaternions and matrices.

Every formula here is kept exactly as the code that used it was written (the order of its
operations, ``math`` or ``numpy`` functions): the simulation is chaotic, so a last-bit
difference in a heading can change an episode. Where two conversions of the same quantity
compute it differently, both are kept under names that say which is which
(`mujoco_quaternion`, `matrix_quaternion`).

Quaternions are (w, x, y, z), MuJoCo's order. Base poses are (x, y, yaw) on the floor in the
odometry frame.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


# ---- angles ---------------------------------------------------------------------------------
def wrap_angle(angle: float) -> float:
    """``angle`` (rad) in [-pi, pi)."""
    return float((angle + math.pi) % (2 * math.pi) - math.pi)


def wrap_angles(angles: np.ndarray) -> np.ndarray:
    """`wrap_angle` elementwise, for an array of angles (rad)."""
    return (angles + math.pi) % (2 * math.pi) - math.pi


# ---- rotations ------------------------------------------------------------------------------
def rot2(angle: float | np.ndarray) -> np.ndarray:
    """The 2x2 rotation by ``angle`` (rad) in the plane (numpy's cos and sin, so ``angle`` may be
    an array: the result is then (2, 2, ...))."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def rot_z(angle: float) -> np.ndarray:
    """The 3x3 rotation by ``angle`` (rad) about the vertical."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """The 3x3 rotation by ``angle`` (rad) about ``axis`` (any length; Rodrigues' formula)."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


# ---- quaternions ----------------------------------------------------------------------------
def yaw_to_quat(yaw: float) -> list[float]:
    """MuJoCo quaternion (w, x, y, z) of a rotation about +z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def mujoco_quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w >= 0) of the rotation in ``R``'s upper-left 3x3, by MuJoCo's own
    conversion (`mujoco.mju_mat2Quat`): how the scripted experts store their keyframes."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R[:3, :3], dtype=float).reshape(-1))
    return -q if q[0] < 0 else q


def matrix_quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w >= 0) of a rotation matrix by the trace's branches (Shepperd's
    method), normalised: how the keyframe executor compares and interpolates orientations.
    Not bit-identical to `mujoco_quaternion`."""
    R = np.asarray(R, dtype=float)[:3, :3]
    t = np.trace(R)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q) / np.linalg.norm(q)
    return -q if q[0] < 0 else q


def pose_matrix(position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """4x4 from a position and a unit (w, x, y, z) quaternion."""
    w, x, y, z = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = position
    return T


def slerp(q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
    """The unit quaternion a share ``t`` of the way from ``q0`` to ``q1`` on the shorter arc
    (linear, renormalised, where they nearly coincide)."""
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + t * (q1 - q0)
        return q / np.linalg.norm(q)
    a = math.acos(d)
    return (math.sin((1 - t) * a) * q0 + math.sin(t * a) * q1) / math.sin(a)


# ---- frames ---------------------------------------------------------------------------------
def base_transform(base_pose: tuple[float, float, float]) -> np.ndarray:
    """4x4 of the base frame (x, y, yaw) in the odometry frame."""
    x, y, yaw = base_pose
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = [x, y]
    return T


def to_base(points: np.ndarray, base: tuple[float, float, float]) -> np.ndarray:
    """World (odometry) points (..., 3) into the base frame at ``base``."""
    x, y, yaw = base
    p = np.asarray(points, dtype=float)
    local = p.copy()
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = p[..., 0] - x, p[..., 1] - y
    local[..., 0] = c * dx + s * dy
    local[..., 1] = -s * dx + c * dy
    return local
