"""The head scan: look around from where the robot stands and merge the views into one cloud.

SLAP observes its workspace through a sequence of predefined scanning actions
and merges them in the base frame. Acquisition (`head_scan`, which drives the
head) and processing (`scan_cloud`, a pure function of the frames) are split
so that training can re-process stored frames with depth augmentations.
Nothing here reads ground truth: only `step` and `observe`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from perception.detector import SegmentationDetector
from perception.pointcloud import (
    BASE_FRAME,
    DEDUP_VOXEL,
    FRAMES,
    ODOM_FRAME,
    VOXEL_BACKENDS,
    PointCloud,
    concatenate,
    deproject,
    to_base,
    voxelize,
)
from worlds.control import JOINT_TOLERANCES, RobotCommand
from worlds.observation import Observation, Proprioception

# A view's extra per-pixel channels (e.g. {"semantic": detector mask}) from its observation.
ChannelFn = Callable[[Observation], Mapping[str, np.ndarray]]


class Robot(Protocol):
    """What a scan needs of a robot: the `World` interface skills use."""

    def step(self, command: RobotCommand | None = None, duration: float | None = None) -> object: ...

    def proprioception(self) -> Proprioception: ...

    def observe(self, gripper_camera: bool | None = None) -> Observation: ...


# Head poses (pan, tilt) in rad. Pan -pi/2 looks along the arm (-y of the base), where SLAP's
# skills act. The camera is mounted in portrait: ~42 deg across, ~68 deg up-down, so pans 0.5 rad
# apart overlap by about a fifth and two tilts cover the floor at the base up to a table top.
DEFAULT_SCAN = ((-1.07, -0.45), (-1.57, -0.45), (-2.07, -0.45),
                (-2.07, -0.95), (-1.57, -0.95), (-1.07, -0.95))


@dataclass(frozen=True)
class HeadScanConfig:
    """How to scan.

    Fields:
        poses: (pan, tilt) head targets in rad, visited in order.
        tolerance: rad; a joint counts as arrived within this of its target (the controller's own
            head tolerance by default).
        still: rad; and as settled when it moved less than this over one check interval.
        check_interval: s of simulation between settle checks.
        timeout: s per pose; a view is taken anyway after it, and flagged as unsettled.
        min_range, max_range: m; depth kept for the cloud (0 = no return is always dropped).
        dedup_voxel: m; voxel size that removes duplicate points of overlapping views (SLAP: 1 mm).
        voxel_backend: "open3d" or "numpy" (same voxels, see `perception.pointcloud.voxelize`).
    """

    poses: tuple[tuple[float, float], ...] = DEFAULT_SCAN
    tolerance: float = max(JOINT_TOLERANCES["head_pan"], JOINT_TOLERANCES["head_tilt"])
    still: float = 0.002
    check_interval: float = 0.1
    timeout: float = 3.0
    min_range: float = 0.1
    max_range: float = 3.0
    dedup_voxel: float = DEDUP_VOXEL
    voxel_backend: str = "open3d"

    def __post_init__(self) -> None:
        if not self.poses:
            raise ValueError("a scan needs at least one (pan, tilt) pose")
        for pose in self.poses:
            if len(pose) != 2 or not all(np.isfinite(pose)):
                raise ValueError(f"each pose must be a finite (pan, tilt) pair in rad, got {pose!r}")
        for name in ("tolerance", "still", "check_interval", "timeout", "dedup_voxel"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.check_interval > self.timeout:
            raise ValueError(f"check_interval ({self.check_interval} s) exceeds timeout ({self.timeout} s)")
        if not 0.0 <= self.min_range < self.max_range:
            raise ValueError(f"need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}")
        if self.voxel_backend not in VOXEL_BACKENDS:
            raise ValueError(f"unknown voxel_backend {self.voxel_backend!r}; accepted: {', '.join(VOXEL_BACKENDS)}")


@dataclass(frozen=True)
class ScanResult:
    """The views of one scan, whether each settled, and the base pose (odometry) they share."""

    views: tuple[Observation, ...]
    settled: tuple[bool, ...]
    base_pose: tuple[float, float, float]


def settle_head(robot: Robot, pan: float, tilt: float, config: HeadScanConfig) -> tuple[Observation, bool]:
    """Command the head, step until it is at the target and still (or the timeout passes), observe.

    Settling is judged from the encoders alone, so waiting renders nothing.
    """
    robot.step(RobotCommand(head_pan=pan, head_tilt=tilt), config.check_interval)
    elapsed = config.check_interval
    before = robot.proprioception().joints
    settled = False
    while not settled and elapsed < config.timeout - 1e-9:
        robot.step(None, config.check_interval)
        elapsed += config.check_interval
        now = robot.proprioception().joints
        arrived = abs(now.head_pan - pan) <= config.tolerance and abs(now.head_tilt - tilt) <= config.tolerance
        still = (abs(now.head_pan - before.head_pan) <= config.still
                 and abs(now.head_tilt - before.head_tilt) <= config.still)
        settled = arrived and still
        before = now
    return robot.observe(gripper_camera=False), settled


def head_scan(robot: Robot, config: HeadScanConfig | None = None) -> ScanResult:
    """Visit the scan's head poses, waiting at each for the head to settle; the base stays put.

    The head is left at the last pose. The base is commanded to stand still, so all views share
    one base pose, the one SLAP's base-frame cloud is expressed in.
    """
    config = config or HeadScanConfig()
    views, settled = [], []
    for pan, tilt in config.poses:
        obs, ok = settle_head(robot, pan, tilt, config)
        views.append(obs)
        settled.append(ok)
    return ScanResult(tuple(views), tuple(settled), views[-1].proprio.base_pose)


def mask_channel(detector: SegmentationDetector, target: str, name: str) -> ChannelFn:
    """A `scan_cloud` channel: per view, ``detector``'s binary mask of ``target`` as feature
    ``name`` (SLAP's "semantic" point feature; goto finds a receptacle's front by it too)."""
    def channels(obs: Observation) -> dict[str, np.ndarray]:
        return {name: detector.semantic_channel(obs.head, target).astype(np.float32)}

    return channels


def scan_cloud(scan: ScanResult, config: HeadScanConfig | None = None, channels: ChannelFn | None = None,
               frame: str = BASE_FRAME) -> PointCloud:
    """The scan's head frames merged into one cloud, de-duplicated at ``config.dedup_voxel``.

    ``channels`` gives per-pixel feature images for each view (e.g. the semantic mask of the
    queried object from a detector); the points carry them. ``frame`` is "base" (SLAP's input,
    at the scan's base pose) or "odom".
    """
    config = config or HeadScanConfig()
    if frame not in FRAMES:
        raise ValueError(f"unknown frame {frame!r}; accepted: {', '.join(FRAMES)}")
    clouds = [deproject(obs.head, channels=channels(obs) if channels else None, min_range=config.min_range,
                        max_range=config.max_range) for obs in scan.views]
    merged = voxelize(concatenate(clouds), config.dedup_voxel, config.voxel_backend)
    return merged if frame == ODOM_FRAME else to_base(merged, scan.base_pose)
