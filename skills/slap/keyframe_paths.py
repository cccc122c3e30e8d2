"""The way between keyframes: the circle through three of them (a handle's arc about a hinge), points
along its shorter arc, how sharply a chain of keyframes turns, and a pose turned about a vertical
axis and moved along its own closing axis (a hook's retry)."""

from __future__ import annotations

import math

import numpy as np

from worlds.geometry import rot_z


def circle_through(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float, np.ndarray] | None:
    """Centre, radius and unit normal of the circle through three points, None if collinear."""
    ab, ac = b - a, c - a
    n = np.cross(ab, ac)
    nn = float(np.dot(n, n))
    if nn < 1e-10:
        return None
    centre = a + (np.dot(ac, ac) * np.cross(n, ab) + np.dot(ab, ab) * np.cross(ac, n)) / (2 * nn)
    return centre, float(np.linalg.norm(a - centre)), n / math.sqrt(nn)


def arc_points(p0: np.ndarray, p1: np.ndarray, circle: tuple[np.ndarray, float, np.ndarray],
               n: int) -> list[np.ndarray]:
    """``n`` points from p0 (excluded) to p1 (included) along the shorter arc of ``circle``."""
    centre, _, normal = circle
    u0, u1 = p0 - centre, p1 - centre
    angle = math.atan2(float(np.dot(np.cross(u0, u1), normal)), float(np.dot(u0, u1)))
    out = []
    for t in np.linspace(0.0, 1.0, n + 1)[1:]:
        a = angle * t
        # Rodrigues rotation of u0 about the normal.
        u = u0 * math.cos(a) + np.cross(normal, u0) * math.sin(a) + normal * np.dot(normal, u0) * (1 - math.cos(a))
        out.append(centre + u)
    return out


def offset_pose(pose: np.ndarray, pivot: np.ndarray, closing_local: np.ndarray, sideways: float,
                 turn: float) -> np.ndarray:
    """``pose`` turned by ``turn`` about the vertical through ``pivot``, then moved ``sideways``
    along its own closing axis (``closing_local``, in the pose's frame), made horizontal."""
    out = pose.copy()
    R = rot_z(turn)
    out[:3, :3] = R @ pose[:3, :3]
    out[:3, 3] = pivot + R @ (pose[:3, 3] - pivot)
    axis = out[:3, :3] @ closing_local
    axis[2] = 0.0
    norm = float(np.linalg.norm(axis))
    if norm > 1e-6:
        out[:3, 3] += sideways * axis / norm
    return out


def chord_turn(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """The angle (rad) between the chords a-b and b-c; pi when either is shorter than 1 cm."""
    u, v = b - a, c - b
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < 0.01 or nv < 0.01:
        return math.pi
    return math.acos(float(np.clip(np.dot(u, v) / (nu * nv), -1.0, 1.0)))
