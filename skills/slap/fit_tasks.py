"""SLAP's three models as `skills.learning.fit` tasks: what differs between their trainings.

Each kind ("interaction" = pi_I, "relative_action" = pi_R, "monolithic" = the ablation) is a
`SlapModelKind` in `MODEL_KINDS`: the model built from the config, how one example is built from
a demo (`skills.slap.datasets`), the loss and the figures logged beside it
(`skills.slap.losses`), where its optimisation settings and input config live in the config,
and whether it trains on whole (capped) scenes or on the local scenes around the interaction
point. Everything else about training (epochs, batches, steps, validation, checkpoints) is
`fit`'s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from operator import attrgetter
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from perception.augment import Transform
from skills.learning.fit import Figures, FitConfig, FitTask, seeded_model
from skills.slap.alignment import FaceAlignment, aligned_demo
from skills.slap.datasets import (
    InteractionExample,
    KeyframeExample,
    interaction_example,
    monolithic_example,
    relative_example,
)
from skills.slap.demos import Demo
from skills.slap.inputs import CropInputConfig, SceneInputConfig
from skills.slap.interaction import InteractionPredictor
from skills.slap.losses import action_loss, interaction_loss
from skills.slap.monolithic import MonolithicPolicy
from skills.slap.relative_action import RelativeActionPredictor

if TYPE_CHECKING:
    from skills.slap.training import SlapTrainConfig


# ---- losses and logged figures -------------------------------------------------------------------

def interaction_step(model: InteractionPredictor, ex: InteractionExample, config: SlapTrainConfig
                     ) -> tuple[torch.Tensor, Figures]:
    """pi_I's loss on one scene, with its parts and the distance (m) of the top-scoring voxel to p_I."""
    s = ex.scene
    scores = model(s.xyz, s.features, s.centres, ex.language, ex.proprio)
    loss, parts = interaction_loss(scores, s.centres, ex.target_index, ex.target_point, config.interaction_loss)
    parts["error_m"] = torch.linalg.norm(s.centres[int(torch.argmax(scores))] - ex.target_point).item()
    return loss, parts


def keyframe_figures(pos: torch.Tensor, q: torch.Tensor, g: torch.Tensor, ex: KeyframeExample) -> Figures:
    """Mean position error (m), angle error (deg) and gripper accuracy of predicted keyframes."""
    pos, q, g = pos.detach(), q.detach(), g.detach()
    dot = (q * ex.quaternions).sum(-1).abs().clamp(max=1.0)
    return {"position_error_m": float(torch.linalg.norm(pos - ex.positions, dim=-1).mean()),
            "angle_error_deg": float(torch.rad2deg(2 * torch.arccos(dot)).mean()),
            "gripper_accuracy": float(((g > 0).float() == ex.gripper).float().mean())}


def relative_step(model: RelativeActionPredictor, ex: KeyframeExample, config: SlapTrainConfig
                  ) -> tuple[torch.Tensor, Figures]:
    """pi_R's loss on one crop (its skill's loss weights), with its parts and keyframe figures."""
    pos, q, g = model(ex.crop, ex.language, ex.proprio, ex.num_keyframes)
    loss, parts = action_loss(pos, q, g, ex.positions, ex.quaternions, ex.gripper,
                              config.action_loss.weights_for(ex.skill))
    return loss, {**parts, **keyframe_figures(pos, q, g, ex)}


def monolithic_step(model: MonolithicPolicy, ex: KeyframeExample, config: SlapTrainConfig
                    ) -> tuple[torch.Tensor, Figures]:
    """The monolithic ablation's loss on one scene (pi_R's loss on absolute keyframes), with figures."""
    s = ex.scene
    pos, q, g = model(s.xyz, s.features, s.centres, ex.language, ex.proprio, ex.num_keyframes)
    loss, parts = action_loss(pos, q, g, ex.positions, ex.quaternions, ex.gripper,
                              config.action_loss.weights_for(ex.skill))
    return loss, {**parts, **keyframe_figures(pos, q, g, ex)}


# ---- examples ------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ExampleSource:
    """What SLAP's examples are built from besides their demo.

    Fields:
        config: the run's `SlapTrainConfig`.
        embeddings: instruction -> its embedding.
        scene_augment: ``config.scene_augment.transform()``, built once (None: off).
        alignment: pi_R's face alignment of the run (None: every skill in the base frame).
    """

    config: SlapTrainConfig
    embeddings: Mapping[str, np.ndarray]
    scene_augment: Transform | None
    alignment: FaceAlignment | None = None


def interaction_examples(source: ExampleSource, demo: Demo, rng: np.random.Generator, train: bool
                         ) -> InteractionExample:
    return interaction_example(demo, source.embeddings[demo.instruction], source.config.scene_inputs,
                               source.scene_augment if train else None, rng)


def relative_examples(source: ExampleSource, demo: Demo, rng: np.random.Generator, train: bool) -> KeyframeExample:
    """A crop at a shifted p_I; a face-aligned skill's training demo is first turned by the yaw
    error a run-time face fit may make (`CropAugmentConfig.turn`)."""
    augment, alignment = source.config.crop_augment, source.alignment
    if train and alignment is not None and alignment.aligned(demo.skill):
        demo = aligned_demo(demo, augment.turn(rng))
    if not train:
        augment = dataclasses.replace(augment, enabled=False)
    return relative_example(demo, source.embeddings[demo.instruction], source.config.crop_inputs, augment, rng)


def monolithic_examples(source: ExampleSource, demo: Demo, rng: np.random.Generator, train: bool) -> KeyframeExample:
    return monolithic_example(demo, source.embeddings[demo.instruction], source.config.scene_inputs,
                              source.scene_augment if train else None, rng)


# ---- the kinds -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class SlapModelKind:
    """One SLAP model's part in training.

    Fields:
        build: config -> the untrained model.
        example: ``(source, demo, rng, train) -> example``.
        step: ``(model, example, config) -> (loss, figures)``.
        fit_config: config -> its `FitConfig`.
        inputs: config -> its input config (saved in its checkpoints).
        local: trains on the demos' local scenes around p_I (pi_R) rather than capped whole scenes.
    """

    build: Callable[[SlapTrainConfig], nn.Module]
    example: Callable[[ExampleSource, Demo, np.random.Generator, bool], object]
    step: Callable[[nn.Module, object, SlapTrainConfig], tuple[torch.Tensor, Figures]]
    fit_config: Callable[[SlapTrainConfig], FitConfig]
    inputs: Callable[[SlapTrainConfig], SceneInputConfig | CropInputConfig]
    local: bool = False

    def task(self, name: str, source: ExampleSource, seed: int, save: Callable[[nn.Module, list[dict]], Path]
             ) -> FitTask[Demo, object]:
        """The `FitTask` of this kind, its model initialised from ``seed``."""
        config = source.config
        model = seeded_model(seed, lambda: self.build(config))

        def example(demo: Demo, rng: np.random.Generator, train: bool) -> object:
            return self.example(source, demo, rng, train)

        def loss(model: nn.Module, ex: object) -> tuple[torch.Tensor, Figures]:
            return self.step(model, ex, config)

        return FitTask(name, model, example, loss, save)


MODEL_KINDS: dict[str, SlapModelKind] = {
    "interaction": SlapModelKind(lambda c: InteractionPredictor(c.interaction), interaction_examples,
                                 interaction_step, attrgetter("interaction_fit"), attrgetter("scene_inputs")),
    "relative_action": SlapModelKind(lambda c: RelativeActionPredictor(c.relative_action), relative_examples,
                                     relative_step, attrgetter("relative_fit"), attrgetter("crop_inputs"), local=True),
    "monolithic": SlapModelKind(lambda c: MonolithicPolicy(c.monolithic), monolithic_examples, monolithic_step,
                                attrgetter("monolithic_fit"), attrgetter("scene_inputs")),
}
