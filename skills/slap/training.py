"""Training SLAP: pi_I and pi_R separately (as the paper), and the monolithic baseline.

`train_slap(demos, out, config)` embeds every distinct instruction once, splits the demos per
skill into train and validation (`skills.slap.training_demos`), and trains each requested model with the one loop every
trainer shares (`skills.learning.fit`): AdamW, one scene per forward pass with gradients
accumulated over ``batch_size`` scenes, fresh augmentations every epoch, validation on
un-augmented examples after every epoch. The checkpoint with the best validation loss is
written as soon as it is found (so an interrupted run keeps it); with no validation demos the
last epoch's is kept. The paper's optional rule "if validation did not improve, reset to the
last best model" is `FitConfig.reset_to_best`.

Output: ``out/interaction``, ``out/relative_action``, ``out/monolithic`` checkpoint folders and
``out/train_summary.json``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from skills.learning.configs import coerce_nested
from skills.learning.fit import FitConfig, FitResult, FitTask, fit
from skills.learning.summary import write_train_summary
from skills.slap.alignment import FaceAlignment, aligned_demo, face_alignment
from skills.slap.approach import FaceConfig, start_pose_statistics
from skills.slap.checkpoint import save_checkpoint
from skills.slap.datasets import (
    CropAugmentConfig,
    InteractionExample,
    KeyframeExample,
    SceneAugmentConfig,
    interaction_example,
    local_scene,
    monolithic_example,
    relative_example,
)
from skills.slap.demos import Demo
from skills.slap.inputs import CropInputConfig, SceneInputConfig
from skills.slap.interaction import InteractionConfig, InteractionPredictor
from skills.slap.language import InstructionEmbedder
from skills.slap.losses import ActionLossConfig, InteractionLossConfig, action_loss, interaction_loss
from skills.slap.monolithic import MonolithicConfig, MonolithicPolicy
from skills.slap.relative_action import RelativeActionConfig, RelativeActionPredictor
from skills.slap.training_demos import TrainingDemos, prepare_demos

MODELS = ("interaction", "relative_action", "monolithic")


@dataclass(frozen=True)
class SlapTrainConfig:
    """Everything a SLAP training run depends on (with the demos and the seed it is reproducible).

    Fields:
        models: which of "interaction", "relative_action", "monolithic" to train.
        seed: seeds the split, the augmentations and the initial weights.
        threads: torch.set_num_threads (1: the 2 cores are shared).
        val_fraction: per skill, the share of demos held out for validation.
        progress: show tqdm bars.
        approach_face: the face estimator whose demo start-pose statistics (`skills.slap.approach`,
            on the training demos) go into the checkpoints' metadata as "approach"; None: none.
        face_aligned_share, face_aligned_spread: pi_R reads face-aligned crops
            (`skills.slap.alignment`) for the skills whose training demos gave a face fit (with
            ``approach_face``, or the default estimator) at least ``face_aligned_share`` of the
            time, with face directions spread over at least ``face_aligned_spread`` rad, recorded
            in its checkpoint as "face_alignment"; share None: every skill in the base frame, as
            the paper.
        scene_cache_points: before training, each demo's cloud is uniformly capped to this many
            points for pi_I and the monolithic baseline (memory, augmentation time; they read at
            most scene_inputs.max_points of it), and cut to the crop radius plus the largest
            centre shift around p_I, at full density, for pi_R.
        scene_inputs, crop_inputs: how clouds become model inputs (`inputs`).
        scene_augment, crop_augment: the training augmentations (`datasets`).
        interaction, relative_action, monolithic: the model configs.
        interaction_loss, action_loss: loss settings (action_loss holds the per-skill-group weights).
        interaction_fit, relative_fit, monolithic_fit: the optimization of each model. The monolithic
            baseline defaults to pi_I's data volume (same epochs and samples per demo).
    """

    models: tuple[str, ...] = ("interaction", "relative_action")
    seed: int = 0
    threads: int = 1
    val_fraction: float = 0.2
    progress: bool = True
    approach_face: FaceConfig | None = FaceConfig()
    face_aligned_share: float | None = 0.9
    face_aligned_spread: float = 0.2
    scene_cache_points: int = 65536
    scene_inputs: SceneInputConfig = SceneInputConfig()
    crop_inputs: CropInputConfig = CropInputConfig()
    scene_augment: SceneAugmentConfig = SceneAugmentConfig()
    crop_augment: CropAugmentConfig = CropAugmentConfig()
    interaction: InteractionConfig = InteractionConfig()
    relative_action: RelativeActionConfig = RelativeActionConfig()
    monolithic: MonolithicConfig = MonolithicConfig()
    interaction_loss: InteractionLossConfig = InteractionLossConfig()
    action_loss: ActionLossConfig = field(default_factory=ActionLossConfig)
    interaction_fit: FitConfig = FitConfig(epochs=40)
    relative_fit: FitConfig = FitConfig(epochs=100, samples_per_demo=1, batch_size=4)
    monolithic_fit: FitConfig = FitConfig(epochs=40)

    def __post_init__(self) -> None:
        object.__setattr__(self, "models", tuple(self.models))
        unknown = [m for m in self.models if m not in MODELS]
        if unknown or not self.models:
            raise ValueError(f"unknown or no models {unknown}; accepted: {', '.join(MODELS)}")
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")
        if self.scene_cache_points < 1:
            raise ValueError(f"scene_cache_points must be >= 1, got {self.scene_cache_points}")
        if not 0 <= self.val_fraction < 1:
            raise ValueError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if self.face_aligned_share is not None and not 0 < self.face_aligned_share <= 1:
            raise ValueError(f"face_aligned_share must be in (0, 1] or None, got {self.face_aligned_share}")
        coerce_nested(self, {"scene_inputs": SceneInputConfig, "crop_inputs": CropInputConfig,
                             "scene_augment": SceneAugmentConfig, "crop_augment": CropAugmentConfig,
                             "interaction": InteractionConfig, "relative_action": RelativeActionConfig,
                             "monolithic": MonolithicConfig, "interaction_loss": InteractionLossConfig,
                             "action_loss": ActionLossConfig, "interaction_fit": FitConfig,
                             "relative_fit": FitConfig, "monolithic_fit": FitConfig, "approach_face": FaceConfig})
        if abs(self.crop_inputs.crop_radius - self.relative_action.crop_radius) > 1e-9:
            raise ValueError(f"crop_inputs.crop_radius ({self.crop_inputs.crop_radius}) must equal "
                             f"relative_action.crop_radius ({self.relative_action.crop_radius})")


# ---- per-model loss and metrics ------------------------------------------------------------------

def _interaction_step(model: InteractionPredictor, ex: InteractionExample, config: SlapTrainConfig
                      ) -> tuple[torch.Tensor, dict[str, float]]:
    s = ex.scene
    scores = model(s.xyz, s.features, s.centres, ex.language, ex.proprio)
    loss, parts = interaction_loss(scores, s.centres, ex.target_index, ex.target_point, config.interaction_loss)
    parts["error_m"] = torch.linalg.norm(s.centres[int(torch.argmax(scores))] - ex.target_point).item()
    return loss, parts


def _keyframe_metrics(pos, q, g, ex: KeyframeExample) -> dict[str, float]:
    pos, q, g = pos.detach(), q.detach(), g.detach()
    dot = (q * ex.quaternions).sum(-1).abs().clamp(max=1.0)
    return {"position_error_m": float(torch.linalg.norm(pos - ex.positions, dim=-1).mean()),
            "angle_error_deg": float(torch.rad2deg(2 * torch.arccos(dot)).mean()),
            "gripper_accuracy": float(((g > 0).float() == ex.gripper).float().mean())}


def _relative_step(model: RelativeActionPredictor, ex: KeyframeExample, config: SlapTrainConfig):
    pos, q, g = model(ex.crop, ex.language, ex.proprio, ex.num_keyframes)
    loss, parts = action_loss(pos, q, g, ex.positions, ex.quaternions, ex.gripper,
                              config.action_loss.weights_for(ex.skill))
    return loss, {**parts, **_keyframe_metrics(pos, q, g, ex)}


def _monolithic_step(model: MonolithicPolicy, ex: KeyframeExample, config: SlapTrainConfig):
    s = ex.scene
    pos, q, g = model(s.xyz, s.features, s.centres, ex.language, ex.proprio, ex.num_keyframes)
    loss, parts = action_loss(pos, q, g, ex.positions, ex.quaternions, ex.gripper,
                              config.action_loss.weights_for(ex.skill))
    return loss, {**parts, **_keyframe_metrics(pos, q, g, ex)}


def train_slap(demos: list[Demo], out: str | Path, config: SlapTrainConfig | None = None,
               embedder: InstructionEmbedder | None = None) -> dict[str, FitResult]:
    """Train the models ``config.models`` on ``demos``; checkpoints go to ``out/<model>``.

    ``embedder`` defaults to MiniLM; its name is recorded so `SlapPolicy` embeds the same way.
    """
    config = config or SlapTrainConfig()
    torch.set_num_threads(config.threads)
    run = prepare_demos(demos, config.val_fraction, config.seed, embedder)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scene_sets = run.capped(config.scene_cache_points, config.seed)
    alignment = None
    if config.face_aligned_share is not None and "relative_action" in config.models:
        alignment = face_alignment(run.train, config.approach_face or FaceConfig(), config.face_aligned_share,
                                   config.face_aligned_spread)
    local_radius = config.crop_inputs.crop_radius + config.crop_augment.max_shift * np.sqrt(3.0) + 1e-3
    local_sets = tuple([_local_demo(d, local_radius, alignment) for d in part] for part in (run.train, run.val))
    meta = _checkpoint_meta(run, config)
    scene_aug = config.scene_augment.transform()
    results: dict[str, FitResult] = {}

    def saver(kind: str, inputs):
        extra = {"face_alignment": alignment.to_meta()} if kind == "relative_action" and alignment else {}

        def save(model: nn.Module, history: list[dict]) -> Path:
            return save_checkpoint(out / kind, model, inputs, {**meta, **extra, **history[-1]})
        return save

    for kind in config.models:
        seed = config.seed * 1000 + MODELS.index(kind)  # a model's run does not depend on which others run
        torch.manual_seed(seed)
        model, make, step, fit_config, inputs = _setup(kind, config, run.embeddings, scene_aug, alignment)
        train_k, val_k = local_sets if kind == "relative_action" else scene_sets
        task = FitTask(kind, model, make, step, saver(kind, inputs))
        results[kind] = fit(task, train_k, val_k, fit_config, seed, config.progress)
        write_train_summary(out, config, results=results)
    return results


def _checkpoint_meta(run: TrainingDemos, config: SlapTrainConfig) -> dict:
    """The demos' meta, with the demo start-pose statistics of the approach step."""
    meta = dict(run.meta)
    if config.approach_face is not None:
        meta["approach"] = start_pose_statistics(run.train, config.approach_face).to_meta()
    return meta


def _local_demo(demo: Demo, radius: float, alignment: FaceAlignment | None) -> Demo:
    """What pi_R trains on of a demo: its points near p_I (`local_scene`), face-aligned where
    its skill is (the face is fitted on the whole cloud: its radius exceeds the crop's)."""
    local = local_scene(demo, radius)
    if alignment is None or not alignment.aligned(demo.skill):
        return local
    return aligned_demo(local, alignment.yaw(demo.skill, demo.cloud, demo.interaction_point)[0])


def _setup(kind: str, config: SlapTrainConfig, embeddings: dict[str, np.ndarray], scene_aug,
           alignment: FaceAlignment | None = None):
    """(model, make_example, step, fit config, input config) of one model kind."""
    if kind == "interaction":
        def make(d, rng, is_train):
            return interaction_example(d, embeddings[d.instruction], config.scene_inputs,
                                       scene_aug if is_train else None, rng)
        return (InteractionPredictor(config.interaction), make, lambda m, ex: _interaction_step(m, ex, config),
                config.interaction_fit, config.scene_inputs)
    if kind == "relative_action":
        no_shift = dataclasses.replace(config.crop_augment, enabled=False)

        def make(d, rng, is_train):
            if is_train and alignment is not None and alignment.aligned(d.skill):
                d = aligned_demo(d, config.crop_augment.turn(rng))  # the run-time fit's error
            return relative_example(d, embeddings[d.instruction], config.crop_inputs,
                                    config.crop_augment if is_train else no_shift, rng)
        return (RelativeActionPredictor(config.relative_action), make, lambda m, ex: _relative_step(m, ex, config),
                config.relative_fit, config.crop_inputs)

    def make(d, rng, is_train):
        return monolithic_example(d, embeddings[d.instruction], config.scene_inputs,
                                  scene_aug if is_train else None, rng)
    return (MonolithicPolicy(config.monolithic), make, lambda m, ex: _monolithic_step(m, ex, config),
            config.monolithic_fit, config.scene_inputs)
