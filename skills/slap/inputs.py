"""From a base-frame point cloud to the tensors SLAP's models read, the same at training and at run time.

Two views of a scene:

* `SceneInput` (pi_I and the monolithic baseline): the cloud capped at ``max_points`` (the source
  of the first set-abstraction layer's neighbourhoods) and the evenly voxel-downsampled set P of
  centres, one score per centre. P's voxel starts at ``voxel_size`` and grows by ``voxel_growth``
  until P has at most ``max_tokens`` voxels: the attention cost is linear in |P|, and a coarser
  but still even grid keeps SLAP's guarantee that no region falls between tokens (subsampling P
  would not).
* `CropInput` (pi_R): the points within ``crop_radius`` of a centre (p_I), in coordinates relative
  to it, with the voxel centres of its two set-abstraction layers.

Per-point features are colour in [0, 1] and the detector's binary mask channel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from perception.pointcloud import PointCloud, voxelize
from skills.slap.demos import MASK_CHANNEL

POINT_FEATURES = 4  # r, g, b, mask


def point_features(cloud: PointCloud, mask_channel: str = MASK_CHANNEL) -> np.ndarray:
    """(N, 4) float32: rgb in [0, 1] and the mask channel (0 where the cloud has none)."""
    mask = cloud.channels.get(mask_channel)
    mask = np.zeros(len(cloud), np.float32) if mask is None else mask
    return np.concatenate([cloud.rgb.astype(np.float32) / 255.0, mask[:, None]], axis=1).astype(np.float32)


def subsample(cloud: PointCloud, max_points: int, rng: np.random.Generator, mask_priority: float = 1.0,
              mask_channel: str = MASK_CHANNEL) -> PointCloud:
    """At most ``max_points`` points drawn without replacement; a masked point is ``mask_priority``
    times likelier to be kept (the target's detail matters most), via Gumbel top-k."""
    n = len(cloud)
    if n <= max_points:
        return cloud
    logits = rng.gumbel(size=n)
    if mask_priority != 1.0 and mask_channel in cloud.channels:
        logits += np.log(mask_priority) * (cloud.channels[mask_channel] >= 0.5)
    keep = np.sort(np.argpartition(-logits, max_points)[:max_points])
    return cloud.select(keep)


@dataclass(frozen=True)
class SceneInputConfig:
    """How a scene becomes pi_I's input.

    Fields:
        max_points: the cloud is randomly subsampled to at most this many points (speed: the
            first SA layer gathers neighbours from them).
        mask_priority: masked points are this many times likelier to survive subsampling.
        voxel_size: metres; the first voxel size tried for the set P (the paper: 5 mm on a table
            top; 1 cm here because the apartment scans are larger and the CPU smaller).
        max_tokens: the most voxels P may have; the voxel grows until P fits.
        voxel_growth: the least factor the voxel size grows by per try; a try grows it by
            max(voxel_growth, sqrt(|P| / max_tokens)), as the voxels of a surface fall with the
            square of their size, so P lands just under max_tokens in two or three tries.
        mask_channel: the cloud channel holding the detector's binary mask.
        focus_radius: m, or None. If set, the cloud is first cut to this radius around the
            centroid of its masked points (left whole when nothing is masked). Not in the paper,
            which keeps the whole table-top scene; in a room-sized scan it keeps P fine where the
            target is instead of spreading ``max_tokens`` over the whole room. Applied alike at
            training and at run time.
    """

    max_points: int = 16000
    mask_priority: float = 4.0
    voxel_size: float = 0.01
    max_tokens: int = 2048
    voxel_growth: float = 1.05
    mask_channel: str = MASK_CHANNEL
    focus_radius: float | None = None

    def __post_init__(self) -> None:
        if self.focus_radius is not None and not self.focus_radius > 0:
            raise ValueError(f"focus_radius must be positive (m) or None, got {self.focus_radius}")
        if self.max_points < 1 or self.max_tokens < 1:
            raise ValueError(f"max_points and max_tokens must be >= 1, got {self.max_points}, {self.max_tokens}")
        if not self.voxel_size > 0:
            raise ValueError(f"voxel_size must be positive (m), got {self.voxel_size}")
        if not self.voxel_growth > 1:
            raise ValueError(f"voxel_growth must be > 1, got {self.voxel_growth}")
        if not self.mask_priority > 0:
            raise ValueError(f"mask_priority must be positive, got {self.mask_priority}")


@dataclass(frozen=True, eq=False)
class SceneInput:
    """Fields: xyz (N, 3) and features (N, 4) of the capped cloud, centres (M, 3) = P, voxel_size used."""

    xyz: torch.Tensor
    features: torch.Tensor
    centres: torch.Tensor
    voxel_size: float


def scene_input(cloud: PointCloud, config: SceneInputConfig, rng: np.random.Generator) -> SceneInput:
    if not len(cloud):
        raise ValueError("SLAP needs a non-empty point cloud")
    if config.focus_radius is not None and config.mask_channel in cloud.channels:
        masked = cloud.binary(config.mask_channel)
        near = cloud.within(cloud.xyz[masked].mean(axis=0), config.focus_radius) if masked.any() else masked
        if near.any():
            cloud = cloud.select(near)
    capped = subsample(cloud, config.max_points, rng, config.mask_priority, config.mask_channel)
    size = config.voxel_size
    while True:
        centres = voxelize(capped, size, backend="numpy").xyz
        if len(centres) <= config.max_tokens:
            break
        size *= max(config.voxel_growth, float(np.sqrt(len(centres) / config.max_tokens)))
    return SceneInput(_tensor(capped.xyz), _tensor(point_features(capped, config.mask_channel)), _tensor(centres),
                      float(size))


def _tensor(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.array(a, dtype=np.float32, copy=True))


def nearest_index(centres: torch.Tensor, point: np.ndarray) -> int:
    """Index of the centre of P nearest ``point``: the class the interaction loss targets."""
    d = (centres - torch.as_tensor(point, dtype=torch.float32)).square().sum(dim=1)
    return int(torch.argmin(d))


@dataclass(frozen=True)
class CropInputConfig:
    """How the neighbourhood of an interaction point becomes pi_R's input.

    Fields:
        crop_radius: metres (the paper: 0.1).
        max_points: the crop is randomly subsampled to at most this many points.
        sa1_voxel, sa2_voxel: voxel sizes (m) of the centres of pi_R's two SA layers.
        mask_channel: the cloud channel holding the detector's binary mask.
    """

    crop_radius: float = 0.1
    max_points: int = 1024
    sa1_voxel: float = 0.02
    sa2_voxel: float = 0.05
    mask_channel: str = MASK_CHANNEL

    def __post_init__(self) -> None:
        if not self.crop_radius > 0:
            raise ValueError(f"crop_radius must be positive (m), got {self.crop_radius}")
        if self.max_points < 1:
            raise ValueError(f"max_points must be >= 1, got {self.max_points}")
        if not 0 < self.sa1_voxel <= self.sa2_voxel:
            raise ValueError(f"need 0 < sa1_voxel <= sa2_voxel, got {self.sa1_voxel}, {self.sa2_voxel}")


@dataclass(frozen=True, eq=False)
class CropInput:
    """Fields: xyz (N, 3) relative to the crop centre, features (N, 4), centres1 (M1, 3) and
    centres2 (M2, 3) of the SA layers (relative too).

    An empty crop (nothing seen within the radius: an occluded shelf spot, a point predicted in
    free space) becomes one featureless point at the centre, so pi_R still runs on language and
    proprioception alone instead of failing."""

    xyz: torch.Tensor
    features: torch.Tensor
    centres1: torch.Tensor
    centres2: torch.Tensor


def crop_input(cloud: PointCloud, centre: np.ndarray, config: CropInputConfig, rng: np.random.Generator
               ) -> CropInput:
    centre = np.asarray(centre, dtype=np.float32).reshape(3)
    crop = cloud.select(cloud.within(centre, config.crop_radius))
    crop = subsample(crop, config.max_points, rng, 1.0, config.mask_channel)
    if not len(crop):
        origin = np.zeros((1, 3), np.float32)
        channels = {name: np.zeros(1, np.float32) for name in crop.channels}
        empty = PointCloud(origin, np.zeros((1, 3), np.uint8), crop.frame, channels)
        return CropInput(_tensor(origin), _tensor(point_features(empty, config.mask_channel)), _tensor(origin),
                         _tensor(origin))
    local = PointCloud(crop.xyz - centre, crop.rgb, crop.frame, crop.channels)
    c1 = voxelize(local, config.sa1_voxel, backend="numpy").xyz
    c2 = voxelize(local, config.sa2_voxel, backend="numpy").xyz

    return CropInput(_tensor(local.xyz), _tensor(point_features(local, config.mask_channel)), _tensor(c1),
                     _tensor(c2))
