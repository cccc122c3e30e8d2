"""The paper's ablation baseline: keyframes regressed from the whole scene, with no interaction point.

Same scene encoder as pi_I (set abstraction over P, language and proprioception tokens, PerceiverIO
latents) and the same recurrent keyframe decoder as pi_R, but the decoder's context is a pooling
of the latents (mean and max) and it predicts *absolute* keyframe positions in the base frame.
Comparing it with pi_I + pi_R, trained on the same data volume, measures what factoring a skill
into "where" and "how, relative to there" buys.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from skills.slap.interaction import SceneEncoder, SceneEncoderConfig, mlp
from skills.slap.relative_action import KeyframeDecoder, KeyframeDecoderConfig


@dataclass(frozen=True)
class MonolithicConfig:
    """Fields:
        encoder: the `SceneEncoderConfig` (as pi_I's).
        language_hidden, proprio_hidden: widths of the sentence and proprioception embeddings
            added to the pooled latents.
        decoder: `KeyframeDecoderConfig` fields other than context_dim (positions are absolute,
            so position_scale defaults to 1 m).
    """

    encoder: SceneEncoderConfig = SceneEncoderConfig()
    language_hidden: int = 64
    proprio_hidden: int = 32
    decoder: dict | None = None

    def __post_init__(self) -> None:
        if isinstance(self.encoder, dict):
            object.__setattr__(self, "encoder", SceneEncoderConfig(**self.encoder))
        if self.language_hidden < 1 or self.proprio_hidden < 1:
            raise ValueError("language_hidden and proprio_hidden must be >= 1")
        object.__setattr__(self, "decoder", dict(self.decoder or {}))
        if "context_dim" in self.decoder:
            raise ValueError("decoder.context_dim is derived from the other widths; leave it out")
        self.decoder_config()

    def decoder_config(self) -> KeyframeDecoderConfig:
        context = 2 * self.encoder.width + self.language_hidden + self.proprio_hidden
        return KeyframeDecoderConfig(context_dim=context, **{"position_scale": 1.0, **self.decoder})


class MonolithicPolicy(nn.Module):
    """``forward(xyz, features, centres, language (1+T, 384), proprio, num_keyframes)
    -> (positions (K, 3) base frame, q (K, 4), g logits (K,))``."""

    def __init__(self, config: MonolithicConfig) -> None:
        super().__init__()
        self.config = config
        e = config.encoder
        self.encoder = SceneEncoder(e)
        self.language = mlp((e.language_dim, config.language_hidden))
        self.proprio = mlp((e.proprio_dim, config.proprio_hidden, config.proprio_hidden))
        self.decoder = KeyframeDecoder(config.decoder_config())

    def forward(self, xyz: torch.Tensor, features: torch.Tensor, centres: torch.Tensor, language: torch.Tensor,
                proprio: torch.Tensor, num_keyframes: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        _, latents = self.encoder(xyz, features, centres, language, proprio)
        sentence = language.reshape(-1, self.config.encoder.language_dim)[0]
        context = torch.cat([latents.mean(dim=0), latents.amax(dim=0), self.language(sentence),
                             self.proprio(proprio.reshape(-1))])
        return self.decoder(context, num_keyframes)
