"""SLAP's training augmentations as small composable transforms with explicit random generators.

Two kinds, applied at the two stages where the paper applies them:

* depth transforms, ``(depth, rng) -> depth`` on one (H, W) metre image before deprojection:
  `EllipticalDropout` (occlusion-like holes) and `GammaNoise` (multiplicative noise);
* sample transforms, ``(sample, rng) -> sample`` on a merged cloud with its labels:
  `AdditiveNoise` (per-point Gaussian jitter), `RotateZ` (the whole scene about the vertical)
  and `RandomCrop` (a ball around the jittered interaction point).

Geometric transforms move the labels (interaction point, keyframe poses) with the scene, so a
transformed sample stays a correct training example. Every transform takes the generator from
its caller and holds no state: the same seed gives the same sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Generic, TypeVar

import numpy as np

from perception.pointcloud import PointCloud
from worlds.observation import CameraImage, frozen_array

T = TypeVar("T")
Transform = Callable[[T, np.random.Generator], T]


@dataclass(frozen=True)
class Compose(Generic[T]):
    """Apply transforms in order, all drawing from the one generator passed in."""

    transforms: tuple[Transform, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "transforms", tuple(self.transforms))
        for t in self.transforms:
            if not callable(t):
                raise TypeError(f"transforms must be callables (x, rng) -> x, got {t!r}")

    def __call__(self, x: T, rng: np.random.Generator) -> T:
        for t in self.transforms:
            x = t(x, rng)
        return x


# ---- depth images -------------------------------------------------------------------------------

@dataclass(frozen=True)
class EllipticalDropout:
    """Zero the depth inside random ellipses, as occlusions and sensor holes do.

    Fields:
        mean_count: the number of ellipses is Poisson with this mean (the paper: 10).
        semi_axis_range: (min, max) semi-axis length in pixels, each axis drawn uniformly.

    Centres are uniform over the image, orientations uniform. Only ever removes depth.
    """

    mean_count: float = 10.0
    semi_axis_range: tuple[float, float] = (2.0, 15.0)

    def __post_init__(self) -> None:
        if self.mean_count < 0:
            raise ValueError(f"mean_count must be >= 0, got {self.mean_count}")
        lo, hi = self.semi_axis_range
        if not 0 < lo <= hi:
            raise ValueError(f"semi_axis_range must be 0 < min <= max pixels, got {self.semi_axis_range}")

    def sample(self, shape: tuple[int, int], rng: np.random.Generator) -> list[Ellipse]:
        """One draw of ellipses for an image of ``shape`` (H, W)."""
        h, w = shape
        out = []
        for _ in range(rng.poisson(self.mean_count)):
            cy, cx = rng.uniform(0, h), rng.uniform(0, w)
            a, b = rng.uniform(*self.semi_axis_range, size=2)
            out.append(Ellipse(float(cy), float(cx), float(a), float(b), float(rng.uniform(0, math.pi))))
        return out

    def __call__(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = np.array(depth, dtype=np.float32, copy=True)
        out[rasterize(self.sample(out.shape, rng), out.shape)] = 0.0
        return out


@dataclass(frozen=True)
class Ellipse:
    """A filled ellipse in pixels: centre (row, col), semi-axes ``a`` (along ``angle``, measured
    from the column axis in rad) and ``b``."""

    row: float
    col: float
    a: float
    b: float
    angle: float


def rasterize(ellipses: Sequence[Ellipse], shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: pixels whose centres lie inside any of the ellipses."""
    h, w = shape
    out = np.zeros(shape, dtype=bool)
    for e in ellipses:
        r = max(e.a, e.b)
        r0, r1 = max(0, int(e.row - r)), min(h, int(e.row + r) + 1)
        c0, c1 = max(0, int(e.col - r)), min(w, int(e.col + r) + 1)
        if r0 >= r1 or c0 >= c1:
            continue
        yy, xx = np.mgrid[r0:r1, c0:c1]
        dy, dx = yy + 0.5 - e.row, xx + 0.5 - e.col
        u = dx * math.cos(e.angle) + dy * math.sin(e.angle)
        v = -dx * math.sin(e.angle) + dy * math.cos(e.angle)
        out[r0:r1, c0:c1] |= (u / e.a) ** 2 + (v / e.b) ** 2 <= 1.0
    return out


@dataclass(frozen=True)
class GammaNoise:
    """Multiply depth by Gamma(shape, 1/shape) noise: mean 1, standard deviation 1/sqrt(shape).

    Fields:
        shape: the gamma shape k; 1000 gives ~3 % scale noise.
        per_pixel: draw a factor per pixel; by default one factor scales the whole image, the
            error a mis-calibrated depth sensor makes.

    Missing depth (0) stays missing.
    """

    shape: float = 1000.0
    per_pixel: bool = False

    def __post_init__(self) -> None:
        if not self.shape > 0:
            raise ValueError(f"shape must be positive, got {self.shape}")

    def __call__(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        d = np.asarray(depth, dtype=np.float32)
        size = d.shape if self.per_pixel else None
        factor = rng.gamma(self.shape, 1.0 / self.shape, size=size)
        return (d * factor).astype(np.float32)


def augment_image(image: CameraImage, transform: Transform, rng: np.random.Generator) -> CameraImage:
    """The same frame with its depth transformed (colour, segmentation and poses untouched)."""
    return replace(image, depth=frozen_array(transform(image.depth, rng), np.float32))


# ---- merged clouds with labels ------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Sample:
    """A training input and the labels that live in its space.

    Fields:
        cloud: the scene.
        points: (M, 3) label positions in the cloud's frame, the interaction point first.
        poses: (K, 4, 4) label poses in the cloud's frame (e.g. end-effector keyframes).
    """

    cloud: PointCloud
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        poses = np.asarray(self.poses, dtype=np.float64).reshape(-1, 4, 4)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "poses", poses)

    def transformed(self, transform: np.ndarray) -> Sample:
        """Scene and labels moved rigidly by a 4x4 transform (the frame name is kept)."""
        cloud = self.cloud.transformed(transform, self.cloud.frame)
        points = self.points @ transform[:3, :3].T + transform[:3, 3]
        return Sample(cloud, points, transform @ self.poses)


@dataclass(frozen=True)
class AdditiveNoise:
    """Gaussian jitter on every point; its standard deviation is drawn per sample.

    Fields:
        sigma_range: (min, max) metres; sigma ~ U(min, max), then each coordinate gets N(0, sigma).

    Labels do not move: they are where the scene really is.
    """

    sigma_range: tuple[float, float] = (0.0, 0.005)

    def __post_init__(self) -> None:
        lo, hi = self.sigma_range
        if not 0 <= lo <= hi:
            raise ValueError(f"sigma_range must be 0 <= min <= max metres, got {self.sigma_range}")

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        sigma = rng.uniform(*self.sigma_range)
        c = sample.cloud
        xyz = c.xyz + rng.normal(0.0, sigma, size=c.xyz.shape).astype(np.float32)
        return replace(sample, cloud=PointCloud(xyz, c.rgb, c.frame, c.channels))


ROTATION_CENTRES = ("centroid", "origin", "label")


@dataclass(frozen=True)
class RotateZ:
    """Rotate the whole scene, labels included, about a vertical axis by U(-max, max).

    Fields:
        max_angle: rad (the paper: 45 degrees).
        centre: where the axis passes: "centroid" (mean x, y of the points), "origin" of the
            frame, or the first "label" point.
    """

    max_angle: float = math.pi / 4
    centre: str = "centroid"

    def __post_init__(self) -> None:
        if not 0 <= self.max_angle <= math.pi:
            raise ValueError(f"max_angle must be in [0, pi] rad, got {self.max_angle}")
        if self.centre not in ROTATION_CENTRES:
            raise ValueError(f"unknown centre {self.centre!r}; accepted: {', '.join(ROTATION_CENTRES)}")

    def matrix(self, sample: Sample, angle: float) -> np.ndarray:
        """The 4x4 rotation by ``angle`` about this transform's axis for ``sample``."""
        if self.centre == "origin":
            pivot = np.zeros(3)
        elif self.centre == "label":
            if not len(sample.points):
                raise ValueError("RotateZ(centre='label') needs a label point in the sample")
            pivot = sample.points[0]
        else:
            pivot = sample.cloud.xyz.mean(axis=0).astype(np.float64) if len(sample.cloud) else np.zeros(3)
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        pivot = np.array([pivot[0], pivot[1], 0.0])
        t = np.eye(4)
        t[:3, :3] = rot
        t[:3, 3] = pivot - rot @ pivot
        return t

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        return sample.transformed(self.matrix(sample, rng.uniform(-self.max_angle, self.max_angle)))


@dataclass(frozen=True)
class RandomCrop:
    """With some probability, keep only the points in a ball around the jittered interaction point.

    Fields:
        probability: chance of cropping a sample (the paper: 0.75).
        radius_range: (min, max) ball radius in metres, drawn uniformly (the paper: 1 to 2).
        jitter_sigma: m; the ball's centre is the first label point plus N(0, sigma) per axis,
            with the offset shortened to at most half the radius so the label stays inside.

    Labels are kept as they are; the cropped cloud always contains the neighbourhood of the
    interaction point.
    """

    probability: float = 0.75
    radius_range: tuple[float, float] = (1.0, 2.0)
    jitter_sigma: float = 0.1

    def __post_init__(self) -> None:
        if not 0 <= self.probability <= 1:
            raise ValueError(f"probability must be in [0, 1], got {self.probability}")
        lo, hi = self.radius_range
        if not 0 < lo <= hi:
            raise ValueError(f"radius_range must be 0 < min <= max metres, got {self.radius_range}")
        if self.jitter_sigma < 0:
            raise ValueError(f"jitter_sigma must be >= 0, got {self.jitter_sigma}")

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        if not len(sample.points):
            raise ValueError("RandomCrop needs the interaction point as the sample's first label point")
        crop = rng.uniform() < self.probability
        radius = rng.uniform(*self.radius_range)
        offset = rng.normal(0.0, self.jitter_sigma, size=3)
        if not crop:
            return sample
        norm = float(np.linalg.norm(offset))
        if norm > radius / 2:
            offset *= radius / 2 / norm
        centre = sample.points[0] + offset
        return replace(sample, cloud=sample.cloud.select(sample.cloud.within(centre, radius)))


def slap_depth_augmentation() -> Compose[np.ndarray]:
    """The paper's depth-channel augmentations with their stated parameters."""
    return Compose((EllipticalDropout(), GammaNoise()))


def slap_cloud_augmentation(transforms: Sequence[Transform] | None = None) -> Compose[Sample]:
    """The paper's cloud augmentations for the interaction predictor: noise, rotation, crop."""
    return Compose(tuple(transforms) if transforms is not None else (AdditiveNoise(), RotateZ(), RandomCrop()))
