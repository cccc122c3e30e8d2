"""What a policy or skill sees: camera images and proprioception, nothing else.

These are plain frozen dataclasses of read-only numpy arrays and numbers: no
handle to the simulator, its model, or the world's ground truth can be reached
from an `Observation` (a test walks the object graph to make sure).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worlds.kinematics import JointState


def frozen_array(a: np.ndarray, dtype=None) -> np.ndarray:
    """An owned, read-only copy (never a view into simulator memory)."""
    out = np.array(a, dtype=dtype, copy=True)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class CameraImage:
    """One RGB-D frame in the sensor's own orientation.

    rgb: (H, W, 3) uint8. depth: (H, W) float32 metres along the optical axis (0 where nothing
    was hit within range). segmentation: (H, W) int32 instance ids, 0 for none; what an id is
    is not part of the observation. intrinsics: 3x3 K, pixel (u, v) centre at (u + 0.5, v + 0.5).
    pose: 4x4 optical frame (x right, y down, z forward) in the odometry frame, computed from
    proprioception through the robot model.
    """

    name: str
    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    intrinsics: np.ndarray
    pose: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape


@dataclass(frozen=True)
class Proprioception:
    """Odometry and joint encoders: base pose (x, y, yaw), joints, gripper opening (m), sim time (s)."""

    joints: JointState
    gripper_width: float
    time: float

    @property
    def base_pose(self) -> tuple[float, float, float]:
        return self.joints.base


@dataclass(frozen=True)
class Observation:
    """Head camera (D435i-like), gripper camera (D405-like; None if not rendered), proprioception."""

    head: CameraImage
    gripper: CameraImage | None
    proprio: Proprioception
