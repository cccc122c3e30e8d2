"""Synthetic SLAP demos: a cabinet front with a handle, for tests, benchmarks and smoke runs.

Not a simulation: points are sampled on a few planes (floor, cabinet front, a handle bar, a
distractor box) in the base frame, the cabinet and its handle carry the mask channel, and the
"expert" keyframes are a fixed approach / grasp / pull sequence relative to the handle. The
handle's position varies with the seed, so a model must find it in the cloud. Real demos come
from the scripted experts in `worlds.experts`.
"""

from __future__ import annotations

import numpy as np

from perception.pointcloud import BASE_FRAME, PointCloud
from skills.slap.demos import MASK_CHANNEL, Demo

# the gripper pointing along +x (forward), (w, x, y, z)
FORWARD = np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)


def _plane(rng: np.random.Generator, n: int, origin, u, v) -> np.ndarray:
    a, b = rng.uniform(size=(2, n, 1))
    return np.asarray(origin) + a * np.asarray(u) + b * np.asarray(v)


def synthetic_scene(seed: int, points: int = 8000) -> tuple[PointCloud, np.ndarray]:
    """(cloud, handle centre): floor, a cabinet front at x ~ 0.8 m with a horizontal handle, and an
    unmasked distractor box with a handle-like ledge of its own."""
    rng = np.random.default_rng(seed)
    front_x = 0.8 + rng.uniform(-0.1, 0.1)
    handle = np.array([front_x - 0.04, rng.uniform(-0.2, 0.2), rng.uniform(0.45, 0.8)])
    n_floor, n_front, n_handle = int(points * 0.35), int(points * 0.35), int(points * 0.06)
    n_ledge = int(points * 0.03)
    n_box = points - n_floor - n_front - n_handle - n_ledge
    floor = _plane(rng, n_floor, (0.2, -1.0, 0.0), (1.5, 0, 0), (0, 2.0, 0))
    front = _plane(rng, n_front, (front_x, -0.35, 0.3), (0, 0.7, 0), (0, 0, 0.6))
    bar = _plane(rng, n_handle, handle + (-0.01, -0.06, -0.01), (0.02, 0, 0), (0, 0.12, 0))
    bar[:, 2] += rng.uniform(0, 0.02, size=len(bar))
    box_y = -0.7 if handle[1] > 0 else 0.7
    box = _plane(rng, n_box, (0.7, box_y - 0.15, 0.0), (0, 0.3, 0), (0, 0, 0.5))
    ledge = _plane(rng, n_ledge, (0.66, box_y - 0.06, 0.4), (0.02, 0, 0), (0, 0.12, 0))
    xyz = np.concatenate([floor, front, bar, box, ledge]).astype(np.float32)
    rgb = np.concatenate([np.tile([120, 110, 100], (n_floor, 1)), np.tile([200, 180, 140], (n_front, 1)),
                          np.tile([60, 60, 60], (n_handle, 1)), np.tile([90, 140, 200], (n_box + n_ledge, 1))])
    mask = np.concatenate([np.zeros(n_floor), np.ones(n_front + n_handle), np.zeros(n_box + n_ledge)])
    rgb = np.clip(rgb + rng.integers(-10, 11, size=rgb.shape), 0, 255).astype(np.uint8)
    return PointCloud(xyz, rgb, BASE_FRAME, {MASK_CHANNEL: mask}), handle.astype(np.float32)


def synthetic_demo(seed: int, skill: str = "open_drawer", instruction: str = "open the drawer",
                   points: int = 8000, keyframes: int = 3) -> Demo:
    """One demo on `synthetic_scene`: approach 10 cm in front of the handle, grasp, pull back
    (and, with 4 keyframes, release). Keyframe offsets depend on the skill name so that two
    skills really differ."""
    cloud, handle = synthetic_scene(seed, points)
    pull = 0.25 if "open" in skill else -0.15
    offsets = np.array([[-0.10, 0, 0], [0, 0, 0], [-pull, 0, 0.02], [-pull - 0.05, 0, 0.1]])[:keyframes]
    gripper = np.array([0.0, 1.0, 1.0, 0.0])[:keyframes]
    yaw = 0.3 if "close" in skill else 0.0
    q = np.tile([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], (keyframes, 1))
    rng = np.random.default_rng(seed + 10_000)
    proprio = np.array([0.6, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, -0.6]) + rng.normal(0, 0.01, size=8)
    return Demo(skill, instruction, cloud, proprio, handle, handle + offsets, q, gripper, seed=seed)
