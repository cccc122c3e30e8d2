"""Training SLAP: pi_I and pi_R separately (as the paper), and the monolithic baseline.

`train_slap(demos, out, config)` embeds every distinct instruction once, splits the demos per
skill into train and validation (`skills.slap.training_demos`), and trains each requested model
with the one loop every trainer shares (`skills.learning.fit`): AdamW, one scene per forward
pass with gradients accumulated over ``batch_size`` scenes, fresh augmentations every epoch,
validation on un-augmented examples after every epoch. The checkpoint with the best validation
loss is written as soon as it is found (so an interrupted run keeps it); with no validation
demos the last epoch's is kept. The paper's optional rule "if validation did not improve, reset
to the last best model" is `FitConfig.reset_to_best`. What differs between the three models
(their examples, losses and figures) is in `skills.slap.fit_tasks`.

Output: ``out/interaction``, ``out/relative_action``, ``out/monolithic`` checkpoint folders and
``out/train_summary.json`` (rewritten as each model finishes).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from skills.learning.configs import coerce_nested
from skills.learning.fit import FitConfig, FitResult, fit
from skills.learning.summary import write_train_summary
from skills.slap.alignment import FaceAlignment, aligned_demo, face_alignment
from skills.slap.approach import FaceConfig, start_pose_statistics
from skills.slap.checkpoint import save_checkpoint
from skills.slap.datasets import CropAugmentConfig, SceneAugmentConfig, local_scene
from skills.slap.demos import Demo
from skills.slap.fit_tasks import MODEL_KINDS, ExampleSource, interaction_step, relative_step
from skills.slap.inputs import CropInputConfig, SceneInputConfig
from skills.slap.interaction import InteractionConfig
from skills.slap.language import InstructionEmbedder
from skills.slap.losses import ActionLossConfig, InteractionLossConfig
from skills.slap.monolithic import MonolithicConfig
from skills.slap.relative_action import RelativeActionConfig
from skills.slap.training_demos import TrainingDemos, prepare_demos

# the order fixes each model's seed (config.seed * 1000 + its index): never reorder
MODELS = ("interaction", "relative_action", "monolithic")

# skills.slap.benchmark times training steps under these names
_interaction_step = interaction_step
_relative_step = relative_step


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


def train_slap(demos: list[Demo], out: str | Path, config: SlapTrainConfig | None = None,
               embedder: InstructionEmbedder | None = None, files: list[dict] | None = None) -> dict[str, FitResult]:
    """Train the models ``config.models`` on ``demos``; checkpoints go to ``out/<model>``.

    ``embedder`` defaults to MiniLM; its name is recorded so `SlapPolicy` embeds the same way.
    ``files`` describes the demo files, recorded in every checkpoint (`prepare_demos`).
    """
    config = config or SlapTrainConfig()
    torch.set_num_threads(config.threads)
    run = prepare_demos(demos, config.val_fraction, config.seed, embedder, files)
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
    source = ExampleSource(config, run.embeddings, config.scene_augment.transform(), alignment)
    results: dict[str, FitResult] = {}
    for name in config.models:
        kind = MODEL_KINDS[name]
        seed = config.seed * 1000 + MODELS.index(name)  # a model's run does not depend on which others run
        extra = {"face_alignment": alignment.to_meta()} if name == "relative_action" and alignment else {}
        save = _saver(out / name, kind.inputs(config), {**meta, **extra})
        train, val = local_sets if kind.local else scene_sets
        results[name] = fit(kind.task(name, source, seed, save), train, val, kind.fit_config(config), seed,
                            config.progress)
        write_train_summary(out, config, results=results)
    return results


def _checkpoint_meta(run: TrainingDemos, config: SlapTrainConfig) -> dict:
    """The demos' meta, with the demo start-pose statistics of the approach step."""
    meta = dict(run.meta)
    if config.approach_face is not None:
        meta["approach"] = start_pose_statistics(run.train, config.approach_face).to_meta()
    return meta


def _saver(folder: Path, inputs: SceneInputConfig | CropInputConfig, meta: dict
           ) -> Callable[[nn.Module, list[dict]], Path]:
    """``save(model, history)`` for `fit`: the checkpoint with the run's meta and the epoch's record."""

    def save(model: nn.Module, history: list[dict]) -> Path:
        return save_checkpoint(folder, model, inputs, {**meta, **history[-1]})
    return save


def _local_demo(demo: Demo, radius: float, alignment: FaceAlignment | None) -> Demo:
    """What pi_R trains on of a demo: its points near p_I (`local_scene`), face-aligned where
    its skill is (the face is fitted on the whole cloud: its radius exceeds the crop's)."""
    local = local_scene(demo, radius)
    if alignment is None or not alignment.aligned(demo.skill):
        return local
    return aligned_demo(local, alignment.yaw(demo.skill, demo.cloud, demo.interaction_point)[0])
