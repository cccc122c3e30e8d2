"""PerAct's discretization, as pure functions: the scene as a dense voxel cube, the voxel
heatmap targets of keyframe positions, and rotation bins (5 degrees per Euler axis).

The cube is fixed in the robot's base frame (PerAct's "scene bounds"): a cube of side
``side`` metres centred at ``centre``, cut into ``grid_size`` voxels per axis. Points outside
it are dropped. Each voxel carries `VOXEL_FEATURES` channels, in this order:

    0-2  mean point position of the voxel, in cube coordinates [0, 1] (0 where empty)
    3-5  mean colour in [0, 1] (0 where empty)
    6    mean of the detector's mask channel (0 where empty)
    7    occupancy (1 where at least one point fell in the voxel)
    8-10 the voxel's index / (grid_size - 1) per axis (every voxel, as PerAct's coordinate channels)

Flat voxel indices are C-order over (x, y, z): ``(i * G + j) * G + k``.

Rotations: a unit quaternion (w, x, y, z) becomes extrinsic x-y-z Euler angles (R = Rz(c) Ry(b)
Rx(a), as PerAct via scipy's "xyz"), each rounded to the nearest multiple of ``bin_deg`` degrees
on [-180, 180) and numbered from -180: bin = round((angle + 180) / bin_deg) mod (360 / bin_deg).
Going back gives the bin's angle, so a round trip is off by at most half a bin per axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.pointcloud import PointCloud
from skills.slap.demos import MASK_CHANNEL

VOXEL_FEATURES = 11


@dataclass(frozen=True)
class VoxelGridConfig:
    """The fixed cube PerAct sees and how a cloud fills it.

    Fields:
        grid_size: voxels per axis. The paper used 100 at a 1.5 m side (1.5 cm voxels, 100^3 = 1M
            voxels, 8000 patch tokens, on a GPU). The default 50 gives 3 cm voxels, 125k voxels
            and 1000 patch tokens of 5^3: one skill call (all keyframes) then runs in well under a
            second on one CPU thread, and training costs about a second per sample; 100 would be
            8x the voxel work and 8x the tokens. A multiple of the model's patch size.
        side: m, the cube's edge (the paper: 1.5 m for the mobile manipulator, up from PerAct's 1 m).
        centre: (x, y, z) m in the base frame. The default covers x in [-0.75, 0.75], y in
            [-1.35, 0.15] (the Stretch's arm reaches to its -y side) and z in [0, 1.5]: every
            collected drawer / cabinet / place keyframe; the far ends of a fridge door's swing
            (|x| up to 1 m) fall outside and are clipped to the boundary voxel in training (counted
            in the training summary), a limit of the fixed cube the paper points out.
        max_points: the points inside the cube are uniformly subsampled (seeded) to at most this
            many before voxelizing, at training and at run time alike.
        mask_channel: the cloud channel holding the detector's binary mask.
    """

    grid_size: int = 50
    side: float = 1.5
    centre: tuple[float, float, float] = (0.0, -0.6, 0.75)
    max_points: int = 65536
    mask_channel: str = MASK_CHANNEL

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(float(c) for c in self.centre))
        if len(self.centre) != 3:
            raise ValueError(f"centre must be (x, y, z) metres, got {self.centre}")
        if self.grid_size < 2:
            raise ValueError(f"grid_size must be >= 2 voxels per axis, got {self.grid_size}")
        if not self.side > 0:
            raise ValueError(f"side must be positive (m), got {self.side}")
        if self.max_points < 1:
            raise ValueError(f"max_points must be >= 1, got {self.max_points}")

    @property
    def voxel_size(self) -> float:
        return self.side / self.grid_size

    @property
    def lower(self) -> np.ndarray:
        """(3,) the cube's lower corner, base frame."""
        return np.asarray(self.centre, dtype=np.float64) - self.side / 2

    @property
    def num_voxels(self) -> int:
        return self.grid_size ** 3


@dataclass(frozen=True, eq=False)
class VoxelGrid:
    """Fields: features (VOXEL_FEATURES, G, G, G) float32; occupied (M,) sorted flat indices of
    the voxels holding points; points (int) the number of cloud points that went in."""

    features: np.ndarray
    occupied: np.ndarray
    points: int


def voxel_indices(xyz: np.ndarray, config: VoxelGridConfig) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) base-frame points -> ((N, 3) int64 voxel indices, (N,) bool inside the cube)."""
    ijk = np.floor((np.asarray(xyz, dtype=np.float64) - config.lower) / config.voxel_size).astype(np.int64)
    inside = np.all((ijk >= 0) & (ijk < config.grid_size), axis=1)
    return ijk, inside


def flat_index(ijk: np.ndarray, grid_size: int) -> np.ndarray:
    ijk = np.asarray(ijk, dtype=np.int64)
    return (ijk[..., 0] * grid_size + ijk[..., 1]) * grid_size + ijk[..., 2]


def unflat_index(flat: np.ndarray, grid_size: int) -> np.ndarray:
    """Flat indices -> (..., 3) voxel indices."""
    flat = np.asarray(flat, dtype=np.int64)
    return np.stack([flat // (grid_size * grid_size), (flat // grid_size) % grid_size, flat % grid_size], axis=-1)


def voxel_centres(ijk: np.ndarray, config: VoxelGridConfig) -> np.ndarray:
    """(..., 3) voxel indices -> (..., 3) float32 centres in the base frame (m)."""
    return (config.lower + (np.asarray(ijk, dtype=np.float64) + 0.5) * config.voxel_size).astype(np.float32)


def target_voxels(positions: np.ndarray, config: VoxelGridConfig) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) keyframe positions -> ((K, 3) voxel indices, clipped into the cube; (K,) bool: was
    the position inside it)."""
    ijk, inside = voxel_indices(np.asarray(positions).reshape(-1, 3), config)
    return np.clip(ijk, 0, config.grid_size - 1), inside


def voxelize_scene(cloud: PointCloud, config: VoxelGridConfig, rng: np.random.Generator | None = None) -> VoxelGrid:
    """The cloud as PerAct's dense voxel cube (channels in the module docstring).

    Points outside the cube are dropped; if more than ``config.max_points`` remain, a uniform
    random subset of that many is kept (``rng``, default seed 0).
    """
    g = config.grid_size
    ijk, inside = voxel_indices(cloud.xyz, config)
    keep = np.flatnonzero(inside)
    if len(keep) > config.max_points:
        rng = rng if rng is not None else np.random.default_rng(0)
        keep = np.sort(rng.choice(keep, size=config.max_points, replace=False))
    flat = flat_index(ijk[keep], g)
    counts = np.bincount(flat, minlength=g ** 3).astype(np.float64)
    occupied = np.flatnonzero(counts)
    mask = cloud.channels.get(config.mask_channel)
    mask = np.zeros(len(cloud), np.float32) if mask is None else mask
    values = np.concatenate([(cloud.xyz[keep].astype(np.float64) - config.lower) / config.side,
                             cloud.rgb[keep].astype(np.float64) / 255.0, mask[keep, None].astype(np.float64)], axis=1)
    features = np.zeros((VOXEL_FEATURES, g ** 3), dtype=np.float32)
    safe = np.maximum(counts, 1.0)
    for c in range(values.shape[1]):
        features[c] = np.bincount(flat, weights=values[:, c], minlength=g ** 3) / safe
    features[7] = counts > 0
    coords = unflat_index(np.arange(g ** 3), g).T / max(g - 1, 1)
    features[8:11] = coords
    return VoxelGrid(features.reshape(VOXEL_FEATURES, g, g, g), occupied, len(keep))


def heatmap_target(ijk: np.ndarray, grid_size: int, sigma: float = 0.0) -> np.ndarray:
    """(G, G, G) float32 target distribution for a keyframe at voxel ``ijk`` (3,): a Gaussian of
    ``sigma`` voxels about it (one-hot when sigma is 0, PerAct's label), summing to 1."""
    ijk = np.asarray(ijk, dtype=np.int64).reshape(3)
    if np.any(ijk < 0) or np.any(ijk >= grid_size):
        raise ValueError(f"voxel {ijk.tolist()} is outside a {grid_size}^3 grid")
    if sigma < 0:
        raise ValueError(f"sigma must be >= 0 voxels, got {sigma}")
    if sigma == 0:
        target = np.zeros((grid_size,) * 3, dtype=np.float32)
        target[tuple(ijk)] = 1.0
        return target
    axis = np.arange(grid_size)
    g = [np.exp(-0.5 * ((axis - c) / sigma) ** 2) for c in ijk]
    target = g[0][:, None, None] * g[1][None, :, None] * g[2][None, None, :]
    return (target / target.sum()).astype(np.float32)


# ---- rotations ---------------------------------------------------------------------------------

def quaternion_to_euler(q: np.ndarray) -> np.ndarray:
    """(K, 4) unit (w, x, y, z) -> (K, 3) extrinsic x-y-z Euler angles (rad), R = Rz(c) Ry(b) Rx(a).
    At gimbal lock (|b| = 90 degrees) a is set to 0."""
    q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + w * z)
    r20 = 2 * (x * z - w * y)
    r21 = 2 * (y * z + w * x)
    r22 = 1 - 2 * (x * x + y * y)
    r01 = 2 * (x * y - w * z)
    r11 = 1 - 2 * (x * x + z * z)
    b = np.arcsin(np.clip(-r20, -1.0, 1.0))
    locked = np.abs(r20) > 1 - 1e-9
    a = np.where(locked, 0.0, np.arctan2(r21, r22))
    c = np.where(locked, np.arctan2(-r01, r11), np.arctan2(r10, r00))
    return np.stack([a, b, c], axis=1)


def euler_to_quaternion(euler: np.ndarray) -> np.ndarray:
    """(K, 3) extrinsic x-y-z Euler angles (rad) -> (K, 4) unit (w, x, y, z) with w >= 0."""
    a, b, c = (np.asarray(euler, dtype=np.float64).reshape(-1, 3) / 2).T
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    q = np.stack([cc * cb * ca + sc * sb * sa, cc * cb * sa - sc * sb * ca,
                  cc * sb * ca + sc * cb * sa, sc * cb * ca - cc * sb * sa], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q).astype(np.float32)


def rotation_bins(bin_deg: float) -> int:
    """Bins per Euler axis (72 at PerAct's 5 degrees); 360 must be a multiple of bin_deg."""
    n = 360.0 / bin_deg
    if bin_deg <= 0 or abs(n - round(n)) > 1e-9:
        raise ValueError(f"bin_deg must divide 360 degrees, got {bin_deg}")
    return int(round(n))


def euler_to_bins(euler: np.ndarray, bin_deg: float = 5.0) -> np.ndarray:
    """(K, 3) rad -> (K, 3) int64 bins in [0, 360 / bin_deg)."""
    n = rotation_bins(bin_deg)
    return np.rint((np.rad2deg(np.asarray(euler, dtype=np.float64)) + 180.0) / bin_deg).astype(np.int64) % n


def bins_to_euler(bins: np.ndarray, bin_deg: float = 5.0) -> np.ndarray:
    """(K, 3) bins -> (K, 3) rad in [-pi, pi)."""
    return np.deg2rad(np.asarray(bins, dtype=np.float64) * bin_deg - 180.0)


def quaternion_to_bins(q: np.ndarray, bin_deg: float = 5.0) -> np.ndarray:
    return euler_to_bins(quaternion_to_euler(q), bin_deg)


def bins_to_quaternion(bins: np.ndarray, bin_deg: float = 5.0) -> np.ndarray:
    return euler_to_quaternion(bins_to_euler(bins, bin_deg))
