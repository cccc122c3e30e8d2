"""Point clouds from RGB-D frames: deprojection, frames, merging and voxelization.

SLAP's scene is a point cloud in the robot's base frame, merged from several head
views. A camera's pose comes from the `Observation` (joint encoders through the
robot model, as on the real robot), so everything here uses only what a policy
may see. Clouds carry a frame name so that mixing frames is an error, not a
silent offset.

open3d does the voxelization; it takes about a second to import, so it is
imported inside `voxelize` and ``import perception`` stays cheap.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from worlds.geometry import base_transform
from worlds.observation import CameraImage, Observation

ODOM_FRAME = "odom"
BASE_FRAME = "base"
FRAMES = (ODOM_FRAME, BASE_FRAME)

# SLAP's two resolutions: 1 mm removes duplicates of overlapping views, 5 mm is the set P it predicts over.
DEDUP_VOXEL = 0.001
SLAP_VOXEL = 0.005


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    if a.flags.writeable:
        a = a.copy()
        a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class PointCloud:
    """Points with colour and optional per-point channels, in a named frame.

    Fields:
        xyz: (N, 3) float32 positions in metres.
        rgb: (N, 3) colours, stored as uint8; float input is read as [0, 1].
        frame: "odom" (the odometry frame the camera poses are in) or "base" (the robot's base
            frame: x forward, y left, z up from the floor, at the base pose).
        channels: name -> (N,) float32 per-point features, e.g. "semantic", SLAP's binary
            query-mask channel (1 on the object, 0 elsewhere). After voxelization a channel holds
            the mean over the merged points; `binary` thresholds it back.

    Arrays are stored read-only: a cloud is a value, transforms return new clouds.
    """

    xyz: np.ndarray
    rgb: np.ndarray
    frame: str
    channels: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        xyz = np.asarray(self.xyz, dtype=np.float32)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise ValueError(f"xyz must be (N, 3), got shape {xyz.shape}")
        rgb = np.asarray(self.rgb)
        if rgb.shape != xyz.shape:
            raise ValueError(f"rgb must be (N, 3) like xyz {xyz.shape}, got {rgb.shape}")
        if np.issubdtype(rgb.dtype, np.floating):
            if rgb.size and (rgb.min() < 0.0 or rgb.max() > 1.0 + 1e-6):
                raise ValueError("float rgb must lie in [0, 1]; pass uint8 for 0..255 colours")
            rgb = np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)
        elif rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be uint8 (0..255) or float in [0, 1], got {rgb.dtype}")
        if self.frame not in FRAMES:
            raise ValueError(f"unknown frame {self.frame!r}; accepted: {', '.join(FRAMES)}")
        channels = {}
        for name, values in self.channels.items():
            v = np.asarray(values, dtype=np.float32)
            if v.shape != (len(xyz),):
                raise ValueError(f"channel {name!r} must have shape ({len(xyz)},), got {v.shape}")
            channels[name] = _readonly(v)
        object.__setattr__(self, "xyz", _readonly(xyz))
        object.__setattr__(self, "rgb", _readonly(rgb))
        object.__setattr__(self, "channels", channels)

    def __len__(self) -> int:
        return len(self.xyz)

    @classmethod
    def empty(cls, frame: str, channels: Sequence[str] = ()) -> PointCloud:
        return cls(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8), frame,
                   {c: np.zeros(0, np.float32) for c in channels})

    def select(self, keep: np.ndarray) -> PointCloud:
        """The points picked by a boolean mask or index array, with their colours and channels."""
        return PointCloud(self.xyz[keep], self.rgb[keep], self.frame,
                          {k: v[keep] for k, v in self.channels.items()})

    def transformed(self, transform: np.ndarray, frame: str) -> PointCloud:
        """The same points expressed in ``frame``, given the 4x4 pose of this cloud's frame in it."""
        t = np.asarray(transform, dtype=np.float64)
        if t.shape != (4, 4):
            raise ValueError(f"transform must be 4x4, got {t.shape}")
        xyz = self.xyz.astype(np.float64) @ t[:3, :3].T + t[:3, 3]
        return PointCloud(xyz, self.rgb, frame, self.channels)

    def with_channel(self, name: str, values: np.ndarray) -> PointCloud:
        return PointCloud(self.xyz, self.rgb, self.frame, {**self.channels, name: values})

    def binary(self, name: str, threshold: float = 0.5) -> np.ndarray:
        """A channel as a boolean mask (majority vote after voxel averaging)."""
        if name not in self.channels:
            raise KeyError(f"cloud has no channel {name!r}; it has: {', '.join(self.channels) or 'none'}")
        return self.channels[name] >= threshold

    def within(self, centre: np.ndarray, radius: float) -> np.ndarray:
        """Boolean mask of the points within ``radius`` metres of ``centre``."""
        d = self.xyz - np.asarray(centre, dtype=np.float32)
        return np.einsum("ij,ij->i", d, d) <= radius * radius

    def nearest(self, point: np.ndarray) -> int:
        """Index of the point closest to ``point`` (e.g. a label snapped to the voxel set P)."""
        if not len(self):
            raise ValueError("empty cloud has no nearest point")
        d = self.xyz - np.asarray(point, dtype=np.float32)
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))


def base_pose_matrix(base_pose: tuple[float, float, float]) -> np.ndarray:
    """4x4 pose of the base frame in the odometry frame from proprioception's (x, y, yaw).

    The base frame is the URDF's base_link under the planar root joint: on the floor, x forward.
    """
    return base_transform(base_pose)


def to_base(cloud: PointCloud, base_pose: tuple[float, float, float]) -> PointCloud:
    """An odometry-frame cloud in the base frame of ``base_pose``.

    A cloud already in a base frame is refused: the frame name does not say at which pose.
    """
    if cloud.frame != ODOM_FRAME:
        raise ValueError(f"to_base needs an {ODOM_FRAME!r} cloud, got one in {cloud.frame!r}")
    return cloud.transformed(np.linalg.inv(base_pose_matrix(base_pose)), BASE_FRAME)


def to_odom(cloud: PointCloud, base_pose: tuple[float, float, float]) -> PointCloud:
    """A base-frame cloud (taken at ``base_pose``) in the odometry frame."""
    if cloud.frame != BASE_FRAME:
        raise ValueError(f"to_odom needs a {BASE_FRAME!r} cloud, got one in {cloud.frame!r}")
    return cloud.transformed(base_pose_matrix(base_pose), ODOM_FRAME)


def valid_depth(depth: np.ndarray, min_range: float, max_range: float) -> np.ndarray:
    """Pixels with a usable depth: 0 means no return, beyond ``max_range`` the sensor is too noisy."""
    return (depth > min_range) & (depth <= max_range) & np.isfinite(depth)


def pixel_rays(intrinsics: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(N, 3) optical-frame directions with z = 1 through pixel centres (u + 0.5, v + 0.5)."""
    k = np.asarray(intrinsics, dtype=np.float64)
    x = (cols + 0.5 - k[0, 2]) / k[0, 0]
    y = (rows + 0.5 - k[1, 2]) / k[1, 1]
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def project(image: CameraImage, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Odometry-frame points (N, 3) into one frame: pixel coordinates (N, 2) as (column, row),
    continuous (the centre of pixel (u, v) is at (u + 0.5, v + 0.5)), and depth along the optical
    axis (N,); the inverse of `deproject` for points in front of the camera (depth > 0)."""
    pose = np.asarray(image.pose, dtype=np.float64)
    cam = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - pose[:3, 3]) @ pose[:3, :3]
    z = cam[:, 2]
    k = np.asarray(image.intrinsics, dtype=np.float64)
    safe = np.where(np.abs(z) > 1e-9, z, 1e-9)
    uv = np.stack([k[0, 0] * cam[:, 0] / safe + k[0, 2], k[1, 1] * cam[:, 1] / safe + k[1, 2]], axis=1)
    return uv, z


def deproject(image: CameraImage, mask: np.ndarray | None = None, channels: Mapping[str, np.ndarray] | None = None,
              min_range: float = 0.1, max_range: float = 4.0) -> PointCloud:
    """The pixels of one frame with valid depth as an odometry-frame cloud.

    ``mask`` (H, W) bool restricts the pixels (e.g. a detection); ``channels`` maps a name to an
    (H, W) image of per-pixel features (bool or float) that the points carry, such as a
    detector's semantic mask. Depth 0 (no return) and depth beyond ``max_range`` are dropped.
    """
    if not 0.0 <= min_range < max_range:
        raise ValueError(f"need 0 <= min_range < max_range, got {min_range}, {max_range}")
    depth = image.depth
    keep = valid_depth(depth, min_range, max_range)
    if mask is not None:
        if mask.shape != depth.shape:
            raise ValueError(f"mask shape {mask.shape} differs from the image's {depth.shape}")
        keep &= mask.astype(bool)
    rows, cols = np.nonzero(keep)
    cam = pixel_rays(image.intrinsics, rows, cols) * depth[rows, cols, None].astype(np.float64)
    pose = np.asarray(image.pose, dtype=np.float64)
    xyz = cam @ pose[:3, :3].T + pose[:3, 3]
    extra = {}
    for name, values in (channels or {}).items():
        if values.shape != depth.shape:
            raise ValueError(f"channel {name!r} shape {values.shape} differs from the image's {depth.shape}")
        extra[name] = values[rows, cols]
    return PointCloud(xyz, image.rgb[rows, cols], ODOM_FRAME, extra)


def observation_cloud(obs: Observation, camera: str = "head", frame: str = BASE_FRAME,
                      channels: Mapping[str, np.ndarray] | None = None, min_range: float = 0.1,
                      max_range: float = 4.0) -> PointCloud:
    """One camera of an observation as a cloud in the base frame (at the observation's base pose)
    or the odometry frame; ``camera`` is "head" or "gripper"."""
    if camera not in ("head", "gripper"):
        raise ValueError(f"unknown camera {camera!r}; accepted: head, gripper")
    if frame not in FRAMES:
        raise ValueError(f"unknown frame {frame!r}; accepted: {', '.join(FRAMES)}")
    image = obs.head if camera == "head" else obs.gripper
    if image is None:
        raise ValueError("this observation has no gripper image (render it with observe(gripper_camera=True))")
    cloud = deproject(image, channels=channels, min_range=min_range, max_range=max_range)
    return to_base(cloud, obs.proprio.base_pose) if frame == BASE_FRAME else cloud


def concatenate(clouds: Sequence[PointCloud]) -> PointCloud:
    """One cloud of several in the same frame with the same channels."""
    if not clouds:
        raise ValueError("nothing to concatenate")
    frame = clouds[0].frame
    names = set(clouds[0].channels)
    for c in clouds[1:]:
        if c.frame != frame:
            raise ValueError(f"clouds are in different frames: {frame!r} and {c.frame!r}")
        if set(c.channels) != names:
            raise ValueError(f"clouds have different channels: {sorted(names)} and {sorted(c.channels)}")
    return PointCloud(np.concatenate([c.xyz for c in clouds]), np.concatenate([c.rgb for c in clouds]), frame,
                      {n: np.concatenate([c.channels[n] for c in clouds]) for n in names})


VOXEL_BACKENDS = ("open3d", "numpy")


def voxelize(cloud: PointCloud, voxel_size: float, backend: str = "open3d") -> PointCloud:
    """One point per occupied voxel: the mean position, colour and channels of its points.

    The grid is fixed in the cloud's frame (cell = floor(xyz / voxel_size)), so merging clouds
    and voxelizing gives the same voxels as voxelizing their union: a point seen twice by
    overlapping views counts once, and distinct points more than a voxel apart stay distinct.

    ``backend``: "open3d" (its tensor ``voxel_down_sample``) or "numpy" (the same grid and means
    by sorting cell keys; about ten times faster on 600k points at 1 mm, measured on 2 cores).
    Both give the same voxels in the same order (sorted by cell, x first), so a run is repeatable.
    """
    if not voxel_size > 0:
        raise ValueError(f"voxel_size must be positive (m), got {voxel_size}")
    if backend not in VOXEL_BACKENDS:
        raise ValueError(f"unknown voxel backend {backend!r}; accepted: {', '.join(VOXEL_BACKENDS)}")
    if not len(cloud):
        return cloud
    names = sorted(cloud.channels)
    if backend == "numpy":
        return _voxelize_numpy(cloud, voxel_size, names)
    import open3d as o3d

    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(cloud.xyz, dtype=np.float32)))
    pcd.point["colors"] = o3d.core.Tensor(cloud.rgb.astype(np.float32) / 255.0)
    for i, name in enumerate(names):
        pcd.point[f"channel{i}"] = o3d.core.Tensor(cloud.channels[name].reshape(-1, 1))
    down = pcd.voxel_down_sample(voxel_size)
    xyz = down.point.positions.numpy()
    # open3d's hash map returns voxels in an arbitrary order that changes from run to run.
    order = np.lexsort(np.floor(xyz / np.float32(voxel_size)).astype(np.int64).T[::-1])
    return PointCloud(xyz[order], np.clip(down.point.colors.numpy()[order], 0.0, 1.0), cloud.frame,
                      {name: down.point[f"channel{i}"].numpy().reshape(-1)[order] for i, name in enumerate(names)})


def _voxelize_numpy(cloud: PointCloud, voxel_size: float, names: list[str]) -> PointCloud:
    cells = np.floor(cloud.xyz / np.float32(voxel_size)).astype(np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    if np.all(span < 2**21):
        keys = (cells[:, 0] << 42) | (cells[:, 1] << 21) | cells[:, 2]
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    else:
        _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)

    def mean(values: np.ndarray) -> np.ndarray:
        return np.bincount(inverse, weights=values, minlength=len(counts)) / counts

    xyz = np.stack([mean(cloud.xyz[:, i].astype(np.float64)) for i in range(3)], axis=1)
    rgb = np.stack([mean(cloud.rgb[:, i].astype(np.float64)) for i in range(3)], axis=1) / 255.0
    return PointCloud(xyz, np.clip(rgb, 0.0, 1.0), cloud.frame, {n: mean(cloud.channels[n]) for n in names})


def merge_views(clouds: Sequence[PointCloud], voxel_size: float = DEDUP_VOXEL, backend: str = "open3d"
                ) -> PointCloud:
    """Aggregate clouds of overlapping views and remove duplicates with a fine voxel grid (1 mm)."""
    return voxelize(concatenate(clouds), voxel_size, backend)
