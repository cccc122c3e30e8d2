"""pi_I, SLAP's interaction predictor: one score per voxel of P, and p_I = the argmax voxel.

Architecture (paper, "Interaction Prediction Module"):

1. Two modified set-abstraction layers, both with the voxel set P as centres: the first gathers
   raw points (colour, mask) of the cloud within ``sa1_radius``; the second gathers the first's
   features over P within the wider ``sa2_radius``. Each voxel's token thus describes its local
   structure at two scales (a handle, and the drawer front around it).
2. The token is the concatenation of both SA features and the embedded proprioception, projected
   to ``width``, plus an embedding of its base-frame position (absolute positions matter: "top"
   drawer vs "bottom" drawer).
3. MiniLM's sentence and token embeddings (384-d) are projected to ``width`` and appended.
4. A PerceiverIO: a learned latent array cross-attends into all input tokens, a few
   self-attention layers process the latents, and every voxel token then cross-attends back into
   the latents (the decoder queries are the voxel tokens themselves). A small head scores each.

`SceneEncoder` (steps 1-4 up to the latents) is shared with the monolithic baseline. The
modules work on one scene at a time (no padding of clouds of different sizes); training
accumulates gradients over several scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from skills.slap.inputs import POINT_FEATURES
from skills.slap.language import EMBEDDING_DIM
from skills.slap.set_abstraction import SetAbstraction, SetAbstractionConfig


@dataclass(frozen=True)
class SceneEncoderConfig:
    """The point + language encoder of pi_I (and of the monolithic baseline).

    Fields:
        point_features: raw per-point channels (rgb + mask = 4).
        sa1_radius, sa1_neighbours, sa1_hidden: first SA layer (cloud -> P): radius (m), k, MLP widths.
        sa2_radius, sa2_neighbours, sa2_hidden: second SA layer (P -> P).
        proprio_dim: length of the proprioception vector (`PROPRIO_FIELDS`: 8).
        proprio_hidden: width of its embedding, concatenated to every voxel token.
        language_dim: instruction embedding width (MiniLM: 384).
        width: token / latent width of the PerceiverIO.
        latents: number of latent vectors.
        heads: attention heads.
        self_attention_layers: latent self-attention blocks.
        dropout: in attention and MLPs (0 for the small-data regime SLAP targets).
        search: SA neighbour search ("kdtree" or "torch").
    """

    point_features: int = POINT_FEATURES
    sa1_radius: float = 0.03
    sa1_neighbours: int = 16
    sa1_hidden: tuple[int, ...] = (32, 64)
    sa2_radius: float = 0.08
    sa2_neighbours: int = 16
    sa2_hidden: tuple[int, ...] = (64, 128)
    proprio_dim: int = 8
    proprio_hidden: int = 32
    language_dim: int = EMBEDDING_DIM
    width: int = 128
    latents: int = 64
    heads: int = 4
    self_attention_layers: int = 2
    dropout: float = 0.0
    search: str = "kdtree"

    def __post_init__(self) -> None:
        object.__setattr__(self, "sa1_hidden", tuple(self.sa1_hidden))
        object.__setattr__(self, "sa2_hidden", tuple(self.sa2_hidden))
        if not 0 < self.sa1_radius <= self.sa2_radius:
            raise ValueError(f"need 0 < sa1_radius <= sa2_radius (m), got {self.sa1_radius}, {self.sa2_radius}")
        for name in ("proprio_dim", "proprio_hidden", "language_dim", "width", "latents", "heads"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.width % self.heads:
            raise ValueError(f"width ({self.width}) must be a multiple of heads ({self.heads})")
        if self.self_attention_layers < 0 or not 0 <= self.dropout < 1:
            raise ValueError("self_attention_layers must be >= 0 and dropout in [0, 1)")
        self.sa1()  # validates the SA settings too
        self.sa2()

    def sa1(self) -> SetAbstractionConfig:
        return SetAbstractionConfig(self.point_features, self.sa1_radius, self.sa1_neighbours, self.sa1_hidden,
                                    self.search)

    def sa2(self) -> SetAbstractionConfig:
        return SetAbstractionConfig(self.sa1_hidden[-1], self.sa2_radius, self.sa2_neighbours, self.sa2_hidden,
                                    self.search)


def mlp(widths: tuple[int, ...]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if i < len(widths) - 2:
            layers.append(nn.GELU())
    return nn.Sequential(*layers)


class CrossAttentionBlock(nn.Module):
    """Pre-norm cross-attention (queries attend into a context) followed by an MLP, both residual."""

    def __init__(self, width: int, heads: int, dropout: float) -> None:
        super().__init__()
        self.norm_q, self.norm_kv, self.norm_mlp = nn.LayerNorm(width), nn.LayerNorm(width), nn.LayerNorm(width)
        self.attention = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.mlp = nn.Sequential(mlp((width, 2 * width, width)), nn.Dropout(dropout))

    def forward(self, queries: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        kv = self.norm_kv(context)
        x = queries + self.attention(self.norm_q(queries), kv, kv, need_weights=False)[0]
        return x + self.mlp(self.norm_mlp(x))


class SceneEncoder(nn.Module):
    """Cloud + P + instruction + proprioception -> (voxel tokens (M, width), latents (L, width))."""

    def __init__(self, config: SceneEncoderConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        self.sa1, self.sa2 = SetAbstraction(c.sa1()), SetAbstraction(c.sa2())
        self.proprio = mlp((c.proprio_dim, c.proprio_hidden, c.proprio_hidden))
        self.token = mlp((c.sa1_hidden[-1] + c.sa2_hidden[-1] + c.proprio_hidden, c.width, c.width))
        self.position = mlp((3, c.width, c.width))
        self.language = nn.Linear(c.language_dim, c.width)
        self.type_embedding = nn.Parameter(torch.zeros(2, c.width))  # 0: voxel token, 1: language token
        self.latents = nn.Parameter(torch.randn(c.latents, c.width) * 0.02)
        self.encode = CrossAttentionBlock(c.width, c.heads, c.dropout)
        self.process = nn.ModuleList(
            nn.TransformerEncoderLayer(c.width, c.heads, 2 * c.width, c.dropout, activation="gelu",
                                       batch_first=True, norm_first=True)
            for _ in range(c.self_attention_layers))

    def forward(self, xyz: torch.Tensor, features: torch.Tensor, centres: torch.Tensor, language: torch.Tensor,
                proprio: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        f1 = self.sa1(xyz, features, centres)
        f2 = self.sa2(centres, f1, centres)
        p = self.proprio(proprio.reshape(1, -1)).expand(len(centres), -1)
        tokens = self.token(torch.cat([f1, f2, p], dim=1)) + self.position(centres) + self.type_embedding[0]
        words = self.language(language.reshape(-1, self.config.language_dim)) + self.type_embedding[1]
        inputs = torch.cat([tokens, words])[None]
        latents = self.encode(self.latents[None], inputs)
        for layer in self.process:
            latents = layer(latents)
        return tokens, latents[0]


@dataclass(frozen=True)
class InteractionConfig:
    """pi_I: the scene encoder and the decoder that scores every voxel of P.

    Fields:
        encoder: the `SceneEncoderConfig`.
        score_hidden: width of the per-voxel score head.
    """

    encoder: SceneEncoderConfig = SceneEncoderConfig()
    score_hidden: int = 64

    def __post_init__(self) -> None:
        if isinstance(self.encoder, dict):
            object.__setattr__(self, "encoder", SceneEncoderConfig(**self.encoder))
        if self.score_hidden < 1:
            raise ValueError(f"score_hidden must be >= 1, got {self.score_hidden}")


class InteractionPredictor(nn.Module):
    """``forward(xyz, features, centres, language, proprio) -> scores (M,)``, one logit per voxel of P."""

    def __init__(self, config: InteractionConfig) -> None:
        super().__init__()
        self.config = config
        w = config.encoder.width
        self.encoder = SceneEncoder(config.encoder)
        self.decode = CrossAttentionBlock(w, config.encoder.heads, config.encoder.dropout)
        self.score = nn.Sequential(nn.LayerNorm(w), mlp((w, config.score_hidden, 1)))

    def forward(self, xyz: torch.Tensor, features: torch.Tensor, centres: torch.Tensor, language: torch.Tensor,
                proprio: torch.Tensor) -> torch.Tensor:
        tokens, latents = self.encoder(xyz, features, centres, language, proprio)
        out = self.decode(tokens[None], latents[None])[0]
        return self.score(out).squeeze(-1)
