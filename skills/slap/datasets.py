"""Training examples for pi_I, pi_R and the monolithic baseline, built from `Demo` records.

Each example is drawn fresh from a demo with the caller's generator, so every epoch sees new
augmentations (the paper's "data volume" = augmented samples per collected demo):

* pi_I: the scene cloud goes through `perception.augment`'s cloud augmentations (additive noise,
  rotation about z, random crop; labels move with the scene), is capped and voxelized to P; the
  target is the voxel of P nearest the (moved) interaction point.
* pi_R: the crop around the interaction point is taken at a shifted centre p_I' = p_I + delta,
  delta ~ N(0, sigma) per axis clipped to +-max_shift, and the position targets are re-expressed
  relative to p_I' (dp* = keyframe - p_I'), so pi_R learns to correct an interaction point that
  is off by a few centimetres, as pi_I's will be.
* monolithic: pi_I's scene augmentation, with the keyframe poses moved with the scene.

pi_I, the monolithic ablation and the PerAct baseline (`skills.baselines.peract_training`) all
augment scenes through `augment_scene`, so they see the same augmentations of the same demos.

Instruction embeddings are looked up in a precomputed table (MiniLM runs once per distinct text).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch

from perception.augment import (
    AdditiveNoise,
    Compose,
    RandomCrop,
    RotateZ,
    Sample,
    Transform,
    slap_cloud_augmentation,
)
from perception.pointcloud import PointCloud
from skills.slap.demos import Demo
from skills.slap.inputs import (
    CropInput,
    CropInputConfig,
    SceneInput,
    SceneInputConfig,
    crop_input,
    nearest_index,
    scene_input,
)


@dataclass(frozen=True)
class SceneAugmentConfig:
    """pi_I's (and the monolithic baseline's) training augmentations, `perception.augment`'s transforms.

    Fields:
        enabled: off gives the demo's cloud as it is (validation, overfitting tests).
        noise_sigma_range: (min, max) m of `AdditiveNoise`.
        max_rotation: rad of `RotateZ` (the paper: 45 degrees), about the scene's centroid.
        crop_probability, crop_radius_range, crop_jitter: `RandomCrop` (the paper: 0.75, 1-2 m).
    """

    enabled: bool = True
    noise_sigma_range: tuple[float, float] = (0.0, 0.005)
    max_rotation: float = float(np.pi / 4)
    crop_probability: float = 0.75
    crop_radius_range: tuple[float, float] = (1.0, 2.0)
    crop_jitter: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_sigma_range", tuple(self.noise_sigma_range))
        object.__setattr__(self, "crop_radius_range", tuple(self.crop_radius_range))
        self.transform()  # validates through the transforms' own checks

    def transform(self) -> Compose[Sample] | None:
        if not self.enabled:
            return None
        return slap_cloud_augmentation((AdditiveNoise(self.noise_sigma_range), RotateZ(self.max_rotation),
                                        RandomCrop(self.crop_probability, self.crop_radius_range, self.crop_jitter)))


@dataclass(frozen=True)
class CropAugmentConfig:
    """pi_R's training augmentation of the interaction point.

    Fields:
        enabled: off crops at the true interaction point.
        centre_sigma: m, standard deviation of the per-axis shift of p_I (the paper's N(0, sigma)).
        max_shift: m, the per-axis shift is clipped to +-this (the paper: up to 0.025 m).
        yaw_jitter: rad; a face-aligned example (`skills.slap.alignment`) is turned by up to
            +-this about p_I, as the run-time face fit may be off by a degree or two.
    """

    enabled: bool = True
    centre_sigma: float = 0.025
    max_shift: float = 0.025
    yaw_jitter: float = 0.035

    def __post_init__(self) -> None:
        if self.centre_sigma < 0 or self.max_shift < 0:
            raise ValueError(f"centre_sigma and max_shift must be >= 0 m, got {self.centre_sigma}, {self.max_shift}")
        if self.yaw_jitter < 0:
            raise ValueError(f"yaw_jitter must be >= 0 rad, got {self.yaw_jitter}")

    def turn(self, rng: np.random.Generator) -> float:
        if not self.enabled or self.yaw_jitter == 0:
            return 0.0
        return float(rng.uniform(-self.yaw_jitter, self.yaw_jitter))

    def shift(self, rng: np.random.Generator) -> np.ndarray:
        if not self.enabled:
            return np.zeros(3)
        return np.clip(rng.normal(0.0, self.centre_sigma, size=3), -self.max_shift, self.max_shift)


@dataclass(frozen=True, eq=False)
class InteractionExample:
    scene: SceneInput
    language: torch.Tensor
    proprio: torch.Tensor
    target_index: int
    target_point: torch.Tensor
    skill: str


@dataclass(frozen=True, eq=False)
class KeyframeExample:
    """pi_R (positions relative to the crop centre, `crop` set) or monolithic (absolute, `scene` set)."""

    language: torch.Tensor
    proprio: torch.Tensor
    positions: torch.Tensor
    quaternions: torch.Tensor
    gripper: torch.Tensor
    skill: str
    crop: CropInput | None = None
    scene: SceneInput | None = None

    @property
    def num_keyframes(self) -> int:
        return len(self.positions)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """(K, 4) unit (w, x, y, z) -> (K, 3, 3) rotation matrices."""
    w, x, y, z = np.asarray(q, dtype=np.float64).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], axis=1)


def matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations -> (K, 4) unit (w, x, y, z) with w >= 0 (largest-pivot method)."""
    out = []
    for r in np.asarray(m, dtype=np.float64):
        t = np.trace(r)
        if t > 0:
            s = 2.0 * np.sqrt(t + 1.0)
            q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        else:
            i = int(np.argmax(np.diag(r)))
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-12))
            q = [0.0, 0.0, 0.0, 0.0]
            q[0] = (r[k, j] - r[j, k]) / s
            q[1 + i] = 0.25 * s
            q[1 + j] = (r[j, i] + r[i, j]) / s
            q[1 + k] = (r[k, i] + r[i, k]) / s
        q = np.asarray(q) / np.linalg.norm(q)
        out.append(-q if q[0] < 0 else q)
    return np.asarray(out, dtype=np.float32).reshape(-1, 4)


@dataclass(frozen=True, eq=False)
class AugmentedScene:
    """One training draw of a demo's scene: the (augmented) cloud with the labels moved along.

    Fields:
        sample: the `perception.augment.Sample`: the cloud, the interaction point as its first
            label point and the keyframe poses.
    """

    sample: Sample

    @property
    def cloud(self) -> PointCloud:
        return self.sample.cloud

    @property
    def interaction_point(self) -> np.ndarray:
        """(3,) float64."""
        return self.sample.points[0]

    @property
    def positions(self) -> np.ndarray:
        """(K, 3) float64 keyframe positions."""
        return self.sample.poses[:, :3, 3]

    @property
    def quaternions(self) -> np.ndarray:
        """(K, 4) float32 unit (w, x, y, z) keyframe orientations, w >= 0."""
        return matrix_to_quaternion(self.sample.poses[:, :3, :3])


def augment_scene(demo: Demo, transform: Transform | None, rng: np.random.Generator) -> AugmentedScene:
    """The demo's scene through ``transform`` (e.g. `SceneAugmentConfig.transform`; None: as it is).

    The one scene-augmentation path of training, for pi_I, the monolithic ablation and the PerAct
    baseline alike: the interaction point and the keyframe poses are labels of the cloud's
    `Sample`, so geometric transforms move them with the scene.
    """
    poses = np.tile(np.eye(4), (demo.num_keyframes, 1, 1))
    poses[:, :3, :3] = quaternion_to_matrix(demo.quaternions)
    poses[:, :3, 3] = demo.positions
    sample = Sample(demo.cloud, demo.interaction_point[None], poses)
    return AugmentedScene(transform(sample, rng) if transform is not None else sample)


def float_tensor(a) -> torch.Tensor:
    """A float32 tensor of ``a`` (an array, a list, a scalar)."""
    return torch.as_tensor(np.asarray(a, dtype=np.float32))


def interaction_example(demo: Demo, language: np.ndarray, inputs: SceneInputConfig,
                        augment: Transform | None, rng: np.random.Generator) -> InteractionExample:
    augmented = augment_scene(demo, augment, rng)
    scene = scene_input(augmented.cloud, inputs, rng)
    point = augmented.interaction_point
    return InteractionExample(scene, float_tensor(language), float_tensor(demo.proprio),
                              nearest_index(scene.centres, point), float_tensor(point), demo.skill)


def relative_example(demo: Demo, language: np.ndarray, inputs: CropInputConfig, augment: CropAugmentConfig,
                     rng: np.random.Generator) -> KeyframeExample:
    centre = demo.interaction_point + augment.shift(rng)
    crop = crop_input(demo.cloud, centre, inputs, rng)
    return KeyframeExample(float_tensor(language[0]), float_tensor(demo.proprio), float_tensor(demo.positions - centre),
                           float_tensor(demo.quaternions), float_tensor(demo.gripper), demo.skill, crop=crop)


def monolithic_example(demo: Demo, language: np.ndarray, inputs: SceneInputConfig,
                       augment: Transform | None, rng: np.random.Generator) -> KeyframeExample:
    augmented = augment_scene(demo, augment, rng)
    scene = scene_input(augmented.cloud, inputs, rng)
    return KeyframeExample(float_tensor(language), float_tensor(demo.proprio), float_tensor(augmented.positions),
                           float_tensor(augmented.quaternions), float_tensor(demo.gripper), demo.skill, scene=scene)


def capped_scene(demo: Demo, max_points: int, rng: np.random.Generator) -> Demo:
    """The demo with its cloud uniformly subsampled to at most ``max_points``: done once before
    training, it bounds memory and the cost of augmenting a million-point scan every sample."""
    if len(demo.cloud) <= max_points:
        return demo
    keep = np.sort(rng.choice(len(demo.cloud), size=max_points, replace=False))
    return dataclasses.replace(demo, cloud=demo.cloud.select(keep))


def local_scene(demo: Demo, radius: float) -> Demo:
    """The demo with only the points within ``radius`` of its interaction point, at full density:
    all pi_R ever sees of it (radius = crop radius + the largest centre shift)."""
    return dataclasses.replace(demo, cloud=demo.cloud.select(demo.cloud.within(demo.interaction_point, radius)))


def split_demos(demos: list[Demo], val_fraction: float, seed: int) -> tuple[list[Demo], list[Demo]]:
    """Per skill, hold out round(val_fraction * n) demos (at least one where a skill has 3 or more),
    so every skill is validated and trained on; order is seeded."""
    rng = np.random.default_rng(seed)
    train, val = [], []
    by_skill: dict[str, list[Demo]] = {}
    for d in demos:
        by_skill.setdefault(d.skill, []).append(d)
    for skill in sorted(by_skill):
        group = by_skill[skill]
        order = rng.permutation(len(group))
        n_val = 0 if len(group) < 3 or val_fraction <= 0 else max(1, round(val_fraction * len(group)))
        val += [group[i] for i in order[:n_val]]
        train += [group[i] for i in order[n_val:]]
    return train, val


def keyframe_counts(demos: list[Demo]) -> dict[str, int]:
    """skill -> its most common number of keyframes (what the policy predicts when asked by skill)."""
    counts: dict[str, dict[int, int]] = {}
    for d in demos:
        c = counts.setdefault(d.skill, {})
        c[d.num_keyframes] = c.get(d.num_keyframes, 0) + 1
    return {s: max(c, key=lambda k: (c[k], -k)) for s, c in sorted(counts.items())}


def check_embeddings(embeddings: Mapping[str, np.ndarray], demos: list[Demo]) -> None:
    missing = sorted({d.instruction for d in demos} - set(embeddings))
    if missing:
        raise KeyError(f"no embedding for instructions {missing[:3]}{'...' if len(missing) > 3 else ''}")
