"""Training the PerAct baseline on the same demos, augmentations and data volume as SLAP's pi_I.

`train_peract(demos, out, config)` embeds every distinct instruction once, splits the demos per
skill into train and validation exactly as `train_slap` does (same `split_demos`, same seed ->
same split), and trains one multi-task `PerActModel`:

* Data volume: every epoch draws ``fit.samples_per_demo`` freshly augmented scenes per training
  demo (pi_I's `SceneAugmentConfig`: noise, rotation about z, random crop; keyframe poses move
  with the scene), for ``fit.epochs`` epochs; the default `FitConfig` is pi_I's (40 epochs x 1
  sample). The paper's rule is "the same number of augmented samples per collected sample";
  PerAct then learns from every keyframe of each augmented scene (one keyframe = one PerAct
  sample), all K in one forward pass.
* One optimizer step per ``fit.batch_size`` scenes (gradients accumulated), AdamW. The default
  is one scene (its K ~ 5 keyframes, PerAct's per-sample updates) at lr 1e-3: with pi_I's 8
  scenes at 5e-4, 40 epochs of 20 demos are 100 steps, in which the 125k-way translation
  heatmap does not leave uniform (measured: translation loss 11.75 -> 11.67 in 36 steps,
  while batch 1 at 1e-3 halved the validation position error within 8 epochs). The paper
  matches data volume, not steps ("this results in different number of training steps per
  model").
* Loss (PerAct's, equal weights by default): cross-entropy of the translation logits over all
  voxels against the target heatmap (`voxel_grid.heatmap_target`, one-hot at
  ``heatmap_sigma`` = 0 as PerAct; a 1-voxel Gaussian by default, which learns faster from few
  demos: on 24 drawer demos, validation position error after 8 epochs 0.25 m vs 0.53 m one-hot),
  cross-entropy per Euler axis over the rotation bins (summed over the axes), and binary
  cross-entropy of the gripper (closed) and collision (keyframe 0 is reached by a
  collision-checked motion, later ones by contact-rich Cartesian moves; see
  `skills.slap.execution`) logits.
* The LAST epoch's checkpoint is kept (PerAct's practice, and the paper's for its PerAct runs):
  it is written after every epoch, so an interrupted run keeps its last finished epoch; the
  validation loss of every epoch is recorded (checkpoint metadata and the summary) but selects
  nothing.

The loop itself (order of demos, accumulation, steps, validation, checkpoints, progress) is
`skills.learning.fit`, the one SLAP's models train with; the demos are prepared and augmented
as SLAP's are (`skills.slap.training_demos`, `skills.slap.datasets.augment_scene`). This module
supplies PerAct's examples, loss and figures.

Output: ``out/peract`` (checkpoint) and ``out/peract/train_summary.json`` (rewritten after every
epoch).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from perception.augment import Transform
from skills.baselines.checkpoint import save_peract
from skills.baselines.peract import PerActConfig, PerActModel
from skills.baselines.voxel_grid import (
    VoxelGridConfig,
    bins_to_quaternion,
    heatmap_target,
    quaternion_to_bins,
    target_voxels,
    unflat_index,
    voxel_centres,
    voxelize_scene,
)
from skills.learning.configs import coerce_nested
from skills.learning.fit import Figures, FitConfig, FitResult, FitTask, fit, seeded_model
from skills.learning.summary import write_train_summary
from skills.slap.datasets import SceneAugmentConfig, augment_scene, float_tensor
from skills.slap.demos import Demo
from skills.slap.language import InstructionEmbedder
from skills.slap.training_demos import prepare_demos

OUT_NAME = "peract"


@dataclass(frozen=True)
class PerActTrainConfig:
    """Everything a PerAct training run depends on (with the demos and the seed it is reproducible).

    Fields:
        seed: seeds the split, the augmentations and the initial weights.
        threads: torch.set_num_threads (1: the 2 cores are shared).
        val_fraction: per skill, the share of demos held out for validation (as SLAP's).
        progress: show a tqdm bar.
        scene_cache_points: each demo's cloud is uniformly capped to this many points before
            training (as SLAP's pi_I cache: memory and augmentation time).
        voxels: the cube and its voxelization (`VoxelGridConfig`); its grid_size must equal the
            model's.
        scene_augment: the training augmentations, pi_I's by default.
        model: the `PerActConfig`.
        fit: epochs, samples per demo, batch size, AdamW settings. Default: pi_I's epochs and
            samples per demo (the same data volume), one scene per step at lr 1e-3 (see the module
            docstring); ``reset_to_best`` must stay off (the last checkpoint is kept).
        heatmap_sigma: voxels; the translation target's Gaussian (0: PerAct's one-hot).
        translation_weight, rotation_weight, gripper_weight, collision_weight: loss weights.
    """

    seed: int = 0
    threads: int = 1
    val_fraction: float = 0.2
    progress: bool = True
    scene_cache_points: int = 65536
    voxels: VoxelGridConfig = VoxelGridConfig()
    scene_augment: SceneAugmentConfig = SceneAugmentConfig()
    model: PerActConfig = PerActConfig()
    fit: FitConfig = FitConfig(epochs=40, samples_per_demo=1, batch_size=1, lr=1e-3)
    heatmap_sigma: float = 1.0
    translation_weight: float = 1.0
    rotation_weight: float = 1.0
    gripper_weight: float = 1.0
    collision_weight: float = 1.0

    def __post_init__(self) -> None:
        coerce_nested(self, {"voxels": VoxelGridConfig, "scene_augment": SceneAugmentConfig, "model": PerActConfig,
                             "fit": FitConfig})
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")
        if self.scene_cache_points < 1:
            raise ValueError(f"scene_cache_points must be >= 1, got {self.scene_cache_points}")
        if not 0 <= self.val_fraction < 1:
            raise ValueError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if self.voxels.grid_size != self.model.grid_size:
            raise ValueError(f"voxels.grid_size ({self.voxels.grid_size}) must equal model.grid_size "
                             f"({self.model.grid_size})")
        if self.fit.reset_to_best:
            raise ValueError("PerAct keeps the last checkpoint: fit.reset_to_best must be False")
        if self.heatmap_sigma < 0:
            raise ValueError(f"heatmap_sigma must be >= 0 voxels, got {self.heatmap_sigma}")
        for name in ("translation_weight", "rotation_weight", "gripper_weight", "collision_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True, eq=False)
class PerActExample:
    """One scene with its K keyframe targets.

    Fields: voxels (C, G, G, G); language (1+T, 384); proprio (8,); keyframes (K,) indices;
    target_voxels (K, 3) voxel indices (clipped into the cube); inside (K,) bool, the position
    was inside the cube; positions (K, 3) true positions (m); quaternions (K, 4); rotation_bins
    (K, 3); gripper (K,); collision (K,); skill.
    """

    voxels: torch.Tensor
    language: torch.Tensor
    proprio: torch.Tensor
    keyframes: torch.Tensor
    target_voxels: np.ndarray
    inside: np.ndarray
    positions: torch.Tensor
    quaternions: torch.Tensor
    rotation_bins: torch.Tensor
    gripper: torch.Tensor
    collision: torch.Tensor
    skill: str


def collision_targets(num_keyframes: int) -> np.ndarray:
    """1.0 where the motion to the keyframe is collision-checked: the first only."""
    target = np.zeros(num_keyframes, np.float32)
    target[0] = 1.0
    return target


def peract_example(demo: Demo, language: np.ndarray, config: PerActTrainConfig,
                   augment: Transform | None, rng: np.random.Generator) -> PerActExample:
    """The demo's scene augmented (`augment_scene`, as pi_I's) and voxelized, with its K keyframes' targets."""
    augmented = augment_scene(demo, augment, rng)
    grid = voxelize_scene(augmented.cloud, config.voxels, rng)
    positions, quaternions = augmented.positions, augmented.quaternions
    ijk, inside = target_voxels(positions, config.voxels)
    k = demo.num_keyframes
    bins = quaternion_to_bins(quaternions, config.model.rotation_bin_deg)
    return PerActExample(
        torch.from_numpy(grid.features), float_tensor(language), float_tensor(demo.proprio), torch.arange(k), ijk,
        inside, float_tensor(positions), float_tensor(quaternions), torch.as_tensor(bins), float_tensor(demo.gripper),
        float_tensor(collision_targets(k)), demo.skill)


def peract_loss(out: dict[str, torch.Tensor], ex: PerActExample, config: PerActTrainConfig
                ) -> tuple[torch.Tensor, dict[str, float]]:
    """PerAct's loss on one example and its logged figures (loss parts and errors)."""
    g = config.model.grid_size
    target = torch.from_numpy(np.stack([heatmap_target(v, g, config.heatmap_sigma).reshape(-1)
                                        for v in ex.target_voxels]))
    translation = -(target * torch.log_softmax(out["translation"], dim=1)).sum(1).mean()
    bins = config.model.bins
    rotation = nn.functional.cross_entropy(out["rotation"].reshape(-1, bins), ex.rotation_bins.reshape(-1)) * 3
    gripper = nn.functional.binary_cross_entropy_with_logits(out["gripper"], ex.gripper)
    collision = nn.functional.binary_cross_entropy_with_logits(out["collision"], ex.collision)
    loss = (config.translation_weight * translation + config.rotation_weight * rotation
            + config.gripper_weight * gripper + config.collision_weight * collision)
    return loss, {"translation": translation.item(), "rotation": rotation.item(), "gripper": gripper.item(),
                  "collision": collision.item(), **_metrics(out, ex, config)}


def decode_actions(out: dict[str, torch.Tensor], voxels: VoxelGridConfig, bin_deg: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Model outputs -> (positions (K, 3): argmax voxel centres, quaternions (K, 4) of the argmax
    bins, gripper probabilities (K,), collision probabilities (K,))."""
    flat = torch.argmax(out["translation"].detach(), dim=1).numpy()
    positions = voxel_centres(unflat_index(flat, voxels.grid_size), voxels)
    quaternions = bins_to_quaternion(torch.argmax(out["rotation"].detach(), dim=2).numpy(), bin_deg)
    return (positions, quaternions, torch.sigmoid(out["gripper"].detach()).numpy(),
            torch.sigmoid(out["collision"].detach()).numpy())


def _metrics(out: dict[str, torch.Tensor], ex: PerActExample, config: PerActTrainConfig) -> dict[str, float]:
    positions, q, g, _ = decode_actions(out, config.voxels, config.model.rotation_bin_deg)
    g_idx = torch.argmax(out["translation"].detach(), dim=1).numpy()
    target_flat = (ex.target_voxels[:, 0] * config.model.grid_size + ex.target_voxels[:, 1]) \
        * config.model.grid_size + ex.target_voxels[:, 2]
    dot = np.clip(np.abs((q * ex.quaternions.numpy()).sum(-1)), 0, 1)
    return {"position_error_m": float(np.linalg.norm(positions - ex.positions.numpy(), axis=1).mean()),
            "voxel_accuracy": float((g_idx == target_flat).mean()),
            "angle_error_deg": float(np.rad2deg(2 * np.arccos(dot)).mean()),
            "gripper_accuracy": float(((g >= 0.5) == (ex.gripper.numpy() >= 0.5)).mean()),
            "outside_cube": float((~ex.inside).mean())}


@dataclass
class PerActResult:
    """The training record: last epoch's figures, per-epoch history (train and validation), seconds."""

    last_epoch: int
    last_train: dict
    last_val: dict
    history: list[dict]
    seconds: float
    seconds_per_sample: float
    samples: int
    checkpoint: str

    @classmethod
    def of(cls, fitted: FitResult) -> PerActResult:
        """PerAct's view of `fit`'s record (it keeps the last epoch)."""
        last = fitted.history[-1]
        return cls(last["epoch"], last["train"], last["val"], fitted.history, fitted.seconds,
                   fitted.seconds_per_sample, fitted.samples, fitted.checkpoint)


def train_peract(demos: list[Demo], out: str | Path, config: PerActTrainConfig | None = None,
                 embedder: InstructionEmbedder | None = None, files: list[dict] | None = None) -> PerActResult:
    """Train the PerAct baseline on ``demos``; the checkpoint goes to ``out/peract``.

    ``embedder`` defaults to MiniLM; its name is recorded so `PerActPolicy` embeds the same way.
    ``files`` describes the demo files, recorded in the checkpoint (`prepare_demos`).
    """
    config = config or PerActTrainConfig()
    longest = max((d.num_keyframes for d in demos), default=0)
    if longest > config.model.max_keyframes:
        raise ValueError(f"a demo has {longest} keyframes; model.max_keyframes is {config.model.max_keyframes}")
    torch.set_num_threads(config.threads)
    run = prepare_demos(demos, config.val_fraction, config.seed, embedder, files)
    folder = Path(out) / OUT_NAME
    folder.mkdir(parents=True, exist_ok=True)
    train, val = run.capped(config.scene_cache_points, config.seed)
    meta = {**run.meta, "checkpoint_rule": "last epoch"}
    augment = config.scene_augment.transform()
    model = seeded_model(config.seed, lambda: PerActModel(config.model))

    def example(d: Demo, rng: np.random.Generator, is_train: bool) -> PerActExample:
        return peract_example(d, run.embeddings[d.instruction], config, augment if is_train else None, rng)

    def loss(model: PerActModel, ex: PerActExample) -> tuple[torch.Tensor, Figures]:
        return peract_loss(model(ex.voxels, ex.language, ex.proprio, ex.keyframes), ex, config)

    def save(model: PerActModel, history: list[dict]) -> Path:
        return save_peract(folder, model, config.voxels,
                           {**meta, **history[-1], "val_loss_per_epoch": [h["val"].get("loss") for h in history]})

    def write_summary(fitted: FitResult) -> None:
        write_train_summary(folder, config, result=PerActResult.of(fitted))

    task = FitTask(OUT_NAME, model, example, loss, save, keep="last")
    return PerActResult.of(fit(task, train, val, config.fit, config.seed, config.progress, on_epoch=write_summary))
