"""pi_R, SLAP's relative action predictor: keyframes as offsets from the interaction point.

Input: the points within 0.1 m of p_I, in coordinates relative to it (`inputs.CropInput`). A
cascade of modified set-abstraction layers (centres: the crop voxelized at 2 cm, then at 5 cm,
then the crop centre alone) gives one global feature of the local geometry. The instruction's
sentence embedding, the proprioception and the keyframe's time step are embedded; a recurrent
cell (LSTM as in the paper's Stretch version, GRU selectable) runs over the K keyframes of the
skill, so one network serves skills with 3 or 4 (or any number up to ``max_keyframes``) of them,
and each keyframe is predicted knowing the ones before. Three heads per step: the position offset
dp from p_I (metres), a unit quaternion q (w, x, y, z) and a gripper-closed logit g.

`KeyframeDecoder` (the recurrent part and the heads) is shared with the monolithic baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from skills.slap.inputs import POINT_FEATURES, CropInput
from skills.slap.interaction import mlp
from skills.slap.language import EMBEDDING_DIM
from skills.slap.set_abstraction import SetAbstraction, SetAbstractionConfig

RECURRENT_CELLS = ("lstm", "gru")


@dataclass(frozen=True)
class KeyframeDecoderConfig:
    """Fields:
        context_dim: width of the per-skill context vector fed at every step.
        max_keyframes: the most keyframes a skill may have (size of the time-step embedding).
        time_hidden: width of the time-step embedding.
        hidden: recurrent state width.
        cell: "lstm" (the paper) or "gru".
        position_scale: metres per unit of the position head's output (keeps the head's targets
            near unit size: 0.1 for offsets from p_I, 1.0 for absolute base-frame positions).
    """

    context_dim: int
    max_keyframes: int = 8
    time_hidden: int = 16
    hidden: int = 256
    cell: str = "lstm"
    position_scale: float = 0.1

    def __post_init__(self) -> None:
        for name in ("context_dim", "max_keyframes", "time_hidden", "hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.cell not in RECURRENT_CELLS:
            raise ValueError(f"unknown recurrent cell {self.cell!r}; accepted: {', '.join(RECURRENT_CELLS)}")
        if not self.position_scale > 0:
            raise ValueError(f"position_scale must be positive, got {self.position_scale}")


class KeyframeDecoder(nn.Module):
    """``forward(context (C,), num_keyframes) -> (positions (K, 3) m, quaternions (K, 4), gripper logits (K,))``."""

    def __init__(self, config: KeyframeDecoderConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        self.time = nn.Embedding(c.max_keyframes, c.time_hidden)
        rnn = nn.LSTM if c.cell == "lstm" else nn.GRU
        self.rnn = rnn(c.context_dim + c.time_hidden, c.hidden, batch_first=True)
        self.position = mlp((c.hidden, c.hidden // 2, 3))
        self.orientation = mlp((c.hidden, c.hidden // 2, 4))
        self.gripper = mlp((c.hidden, c.hidden // 4, 1))

    def forward(self, context: torch.Tensor, num_keyframes: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        k = int(num_keyframes)
        if not 1 <= k <= self.config.max_keyframes:
            raise ValueError(f"num_keyframes must be in 1..{self.config.max_keyframes}, got {k}")
        steps = torch.cat([context.reshape(1, -1).expand(k, -1), self.time(torch.arange(k))], dim=1)
        h, _ = self.rnn(steps[None])
        h = h[0]
        q = F.normalize(self.orientation(h), dim=-1, eps=1e-6)
        return self.position(h) * self.config.position_scale, q, self.gripper(h).squeeze(-1)


@dataclass(frozen=True)
class RelativeActionConfig:
    """pi_R.

    Fields:
        point_features: raw per-point channels (rgb + mask = 4).
        crop_radius: metres; relative positions in the SA layers are scaled by their radius, the
            global layer's by this.
        sa1_radius, sa1_neighbours, sa1_hidden: first SA layer (crop -> 2 cm voxels).
        sa2_radius, sa2_neighbours, sa2_hidden: second SA layer (2 cm -> 5 cm voxels).
        global_hidden: the global layer's MLP (5 cm voxels -> one vector).
        language_dim, language_hidden: sentence embedding width and its projection.
        proprio_dim, proprio_hidden: proprioception length and its embedding.
        anchor: add a learned keypoint to every dp: a softmax over the first SA layer's centres
            (scored from their features and the instruction) gives a weighted mean position in
            the crop, e.g. "the handle is 2 cm left of the crop centre". Not in the paper; it
            gives pi_R a direct, translation-equivariant way to correct an interaction point that
            is off by a few centimetres, which the global max-pooled feature learns only slowly.
        decoder: the `KeyframeDecoderConfig` fields other than context_dim (cell, hidden, ...).
    """

    point_features: int = POINT_FEATURES
    crop_radius: float = 0.1
    sa1_radius: float = 0.03
    sa1_neighbours: int = 16
    sa1_hidden: tuple[int, ...] = (32, 64)
    sa2_radius: float = 0.06
    sa2_neighbours: int = 16
    sa2_hidden: tuple[int, ...] = (64, 128)
    global_hidden: tuple[int, ...] = (128, 256)
    language_dim: int = EMBEDDING_DIM
    language_hidden: int = 64
    proprio_dim: int = 8
    proprio_hidden: int = 32
    anchor: bool = True
    decoder: dict | None = None

    def __post_init__(self) -> None:
        for name in ("sa1_hidden", "sa2_hidden", "global_hidden"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not self.crop_radius > 0:
            raise ValueError(f"crop_radius must be positive (m), got {self.crop_radius}")
        for name in ("language_dim", "language_hidden", "proprio_dim", "proprio_hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        object.__setattr__(self, "decoder", dict(self.decoder or {}))
        if "context_dim" in self.decoder:
            raise ValueError("decoder.context_dim is derived from the other widths; leave it out")
        self.decoder_config()
        self.sa_configs()

    def sa_configs(self) -> tuple[SetAbstractionConfig, SetAbstractionConfig, SetAbstractionConfig]:
        return (SetAbstractionConfig(self.point_features, self.sa1_radius, self.sa1_neighbours, self.sa1_hidden),
                SetAbstractionConfig(self.sa1_hidden[-1], self.sa2_radius, self.sa2_neighbours, self.sa2_hidden),
                # every 5 cm voxel of a 0.1 m ball lies within 2 radii of its centre: "group all"
                SetAbstractionConfig(self.sa2_hidden[-1], 2.0 * self.crop_radius, 256, self.global_hidden))

    def decoder_config(self) -> KeyframeDecoderConfig:
        context = self.global_hidden[-1] + self.language_hidden + self.proprio_hidden + (3 if self.anchor else 0)
        return KeyframeDecoderConfig(context_dim=context, **{"position_scale": 0.1, **self.decoder})


class RelativeActionPredictor(nn.Module):
    """``forward(crop, sentence (384,), proprio (8,), num_keyframes) -> (dp (K, 3), q (K, 4), g logits (K,))``.

    dp is relative to the crop centre (p_I); the keyframe position is p_I + dp.
    """

    def __init__(self, config: RelativeActionConfig) -> None:
        super().__init__()
        self.config = config
        s1, s2, s3 = config.sa_configs()
        self.sa1, self.sa2, self.sa_global = SetAbstraction(s1), SetAbstraction(s2), SetAbstraction(s3)
        self.language = mlp((config.language_dim, config.language_hidden))
        self.proprio = mlp((config.proprio_dim, config.proprio_hidden, config.proprio_hidden))
        self.decoder = KeyframeDecoder(config.decoder_config())
        if config.anchor:
            self.keypoint = mlp((config.sa1_hidden[-1] + config.language_hidden, 64, 1))

    def encode(self, crop: CropInput, language: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The crop's global geometry feature (global_hidden[-1],) and the anchor (3,) (None when off)."""
        f1 = self.sa1(crop.xyz, crop.features, crop.centres1)
        f2 = self.sa2(crop.centres1, f1, crop.centres2)
        feature = self.sa_global(crop.centres2, f2, torch.zeros(1, 3))[0]
        if not self.config.anchor:
            return feature, None
        logits = self.keypoint(torch.cat([f1, language.expand(len(f1), -1)], dim=1)).squeeze(-1)
        return feature, torch.softmax(logits, dim=0) @ crop.centres1

    def forward(self, crop: CropInput, sentence: torch.Tensor, proprio: torch.Tensor, num_keyframes: int
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        language = self.language(sentence.reshape(-1))
        feature, anchor = self.encode(crop, language)
        parts = [feature, language, self.proprio(proprio.reshape(-1))]
        if anchor is not None:
            parts.append(anchor / self.config.crop_radius)
        dp, q, g = self.decoder(torch.cat(parts), num_keyframes)
        return (dp + anchor if anchor is not None else dp), q, g
