"""A PerAct-style policy (Shridhar et al., "Perceiver-Actor", CoRL 2022) as SLAP's baseline: nn.Module only.

Convolutions whose kernel equals their stride (patchify, upsample) or is 1 (stem, heads) are
written as the equivalent linear maps on voxels held in patch-major order (patch, offset inside
the patch): the same functions as `nn.Conv3d` / `nn.ConvTranspose3d`, at a fraction of their
CPU cost; only the final one-channel heatmap is reordered to the grid's C-order.

What it computes, for one scene and K keyframe indices at once (the paper's Stretch comparison
predicts every keyframe of a skill separately and absolutely from the skill's first
observation, conditioned on the keyframe index as PerAct conditions on its time step):

1. The voxel cube (`voxel_grid.VOXEL_FEATURES` channels) goes through a pointwise stem (a 1^3
   3D convolution; PerAct's is 3^3, pointwise is what a CPU affords at 125k voxels) and is
   patchified by a 3D convolution with kernel = stride = ``patch_size`` (5^3 patches, as
   PerAct), plus a learned position embedding per patch.
2. Input tokens: the patch tokens, the instruction's MiniLM token embeddings (the same text
   encoder SLAP uses, projected), one proprioception token; a learned embedding of the
   keyframe index is added to every input token (PerAct concatenates its time step to every
   voxel) - so each keyframe gets its own input sequence, the K of them a batch.
3. A PerceiverIO: latents cross-attend into the inputs, self-attend, and the patch tokens
   cross-attend back into the latents (the decoder queries are the patch tokens).
4. The decoded patches are upsampled to voxels by a transposed 3D convolution with kernel =
   stride = ``patch_size``, joined with the stem's voxel features (skip connection, as PerAct)
   and mapped by a pointwise ReLU MLP to one translation logit per voxel: the translation heatmap,
   whose argmax voxel centre is the keyframe position.
5. From the heatmap-weighted and max-pooled per-voxel hidden features, the max-pooled decoded patches and
   the mean latent, an MLP gives 3 x ``360 / rotation_bin_deg`` rotation logits (one softmax per
   Euler axis), a gripper logit (closed) and a collision logit (1: collision-avoiding motion to
   this keyframe, PerAct's "ignore collisions" flag inverted).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from skills.baselines.voxel_grid import VOXEL_FEATURES, rotation_bins
from skills.slap.interaction import CrossAttentionBlock, mlp
from skills.slap.language import EMBEDDING_DIM


@dataclass(frozen=True)
class PerActConfig:
    """Fields:
        grid_size: voxels per axis of the input cube (must equal the `VoxelGridConfig`'s).
        patch_size: edge of the cubic patches (PerAct: 5); divides grid_size.
        voxel_features: input channels per voxel (`VOXEL_FEATURES`).
        stem_channels: width of the pointwise stem's voxel features (also the skip features).
        width: token / latent width of the PerceiverIO (PerAct: 512 on a GPU).
        latents: number of latent vectors (PerAct: 2048).
        heads: attention heads; self_attention_layers: latent self-attention blocks (PerAct: 6).
        voxel_hidden: channels per voxel of the upsampled patches (the transposed convolution
            writes straight into the per-voxel translation MLP's hidden layer, ReLU).
        head_hidden: width of the rotation / gripper / collision MLP.
        language_dim: text token width (MiniLM: 384); proprio_dim: proprioception length (8).
        max_keyframes: keyframe indices 0 .. max_keyframes-1 have an embedding.
        rotation_bin_deg: degrees per rotation bin (PerAct: 5 -> 72 bins per axis).
        dropout: in attention and MLPs.
    """

    grid_size: int = 50
    patch_size: int = 5
    voxel_features: int = VOXEL_FEATURES
    stem_channels: int = 16
    width: int = 128
    latents: int = 128
    heads: int = 4
    self_attention_layers: int = 4
    voxel_hidden: int = 16
    head_hidden: int = 128
    language_dim: int = EMBEDDING_DIM
    proprio_dim: int = 8
    max_keyframes: int = 8
    rotation_bin_deg: float = 5.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        for name in ("grid_size", "patch_size", "voxel_features", "stem_channels", "width", "latents", "heads",
                     "voxel_hidden", "head_hidden", "language_dim", "proprio_dim", "max_keyframes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.grid_size % self.patch_size:
            raise ValueError(f"patch_size ({self.patch_size}) must divide grid_size ({self.grid_size})")
        if self.width % self.heads:
            raise ValueError(f"width ({self.width}) must be a multiple of heads ({self.heads})")
        if self.self_attention_layers < 0 or not 0 <= self.dropout < 1:
            raise ValueError("self_attention_layers must be >= 0 and dropout in [0, 1)")
        rotation_bins(self.rotation_bin_deg)  # validates

    @property
    def patches_per_axis(self) -> int:
        return self.grid_size // self.patch_size

    @property
    def bins(self) -> int:
        return rotation_bins(self.rotation_bin_deg)


def to_patch_major(grid: torch.Tensor, patch_size: int) -> torch.Tensor:
    """(C, G, G, G) -> (N, p^3, C): voxels grouped by patch (patches and offsets in C-order)."""
    c, g = grid.shape[0], grid.shape[1]
    n, p = g // patch_size, patch_size
    x = grid.reshape(c, n, p, n, p, n, p).permute(1, 3, 5, 2, 4, 6, 0)
    return x.reshape(n ** 3, p ** 3, c)


def from_patch_major(values: torch.Tensor, grid_size: int, patch_size: int) -> torch.Tensor:
    """(..., N * p^3) per-voxel values in patch-major order -> (..., G^3) in the grid's C-order."""
    n, p = grid_size // patch_size, patch_size
    lead = values.shape[:-1]
    x = values.reshape(*lead, n, n, n, p, p, p)
    d = len(lead)
    x = x.permute(*range(d), d, d + 3, d + 1, d + 4, d + 2, d + 5)
    return x.reshape(*lead, grid_size ** 3)


class PerActModel(nn.Module):
    """``forward(voxels (C, G, G, G), language (1+T, 384), proprio (8,), keyframes (K,) long)`` ->
    dict of ``translation`` (K, G^3) logits over flat voxel indices (C-order), ``rotation``
    (K, 3, bins) logits, ``gripper`` (K,) and ``collision`` (K,) logits."""

    def __init__(self, config: PerActConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        n, cells = c.patches_per_axis ** 3, c.patch_size ** 3
        self.stem = nn.Sequential(nn.Linear(c.voxel_features, c.stem_channels), nn.GELU())
        self.patchify = nn.Linear(cells * c.stem_channels, c.width)  # Conv3d(kernel = stride = patch)
        self.patch_position = nn.Parameter(torch.randn(n, c.width) * 0.02)
        self.language = nn.Linear(c.language_dim, c.width)
        self.proprio = mlp((c.proprio_dim, c.width, c.width))
        self.type_embedding = nn.Parameter(torch.zeros(3, c.width))  # patch, language, proprio
        self.keyframe = nn.Embedding(c.max_keyframes, c.width)
        self.latents = nn.Parameter(torch.randn(c.latents, c.width) * 0.02)
        self.encode = CrossAttentionBlock(c.width, c.heads, c.dropout)
        self.process = nn.ModuleList(
            nn.TransformerEncoderLayer(c.width, c.heads, 2 * c.width, c.dropout, activation="gelu",
                                       batch_first=True, norm_first=True)
            for _ in range(c.self_attention_layers))
        self.decode = CrossAttentionBlock(c.width, c.heads, c.dropout)
        self.upsample = nn.Linear(c.width, cells * c.voxel_hidden)  # ConvTranspose3d(kernel = stride = patch)
        self.voxel_skip = nn.Linear(c.stem_channels, c.voxel_hidden, bias=False)
        self.voxel_out = nn.Linear(c.voxel_hidden, 1)
        pooled = 2 * c.voxel_hidden + 2 * c.width
        self.action_head = nn.Sequential(nn.LayerNorm(pooled), mlp((pooled, c.head_hidden, c.head_hidden,
                                                                    3 * c.bins + 2)))

    def forward(self, voxels: torch.Tensor, language: torch.Tensor, proprio: torch.Tensor,
                keyframes: torch.Tensor) -> dict[str, torch.Tensor]:
        c = self.config
        if voxels.shape != (c.voxel_features, c.grid_size, c.grid_size, c.grid_size):
            raise ValueError(f"voxels must be ({c.voxel_features}, {c.grid_size}, {c.grid_size}, {c.grid_size}), "
                             f"got {tuple(voxels.shape)}")
        keyframes = keyframes.reshape(-1).long()
        if keyframes.numel() == 0 or int(keyframes.min()) < 0 or int(keyframes.max()) >= c.max_keyframes:
            raise ValueError(f"keyframe indices must lie in [0, {c.max_keyframes}), got {keyframes.tolist()}")
        k = len(keyframes)
        stem = self.stem(to_patch_major(voxels, c.patch_size))  # (N, p^3, S)
        n = len(stem)
        patches = self.patchify(stem.reshape(n, -1)) + self.patch_position + self.type_embedding[0]
        words = self.language(language.reshape(-1, c.language_dim)) + self.type_embedding[1]
        state = self.proprio(proprio.reshape(1, -1)) + self.type_embedding[2]
        inputs = torch.cat([patches, words, state])[None] + self.keyframe(keyframes)[:, None]  # (K, N+T+1, W)
        latents = self.encode(self.latents[None].expand(k, -1, -1), inputs)
        for layer in self.process:
            latents = layer(latents)
        decoded = self.decode(inputs[:, :n], latents)  # (K, N, W)
        up = self.upsample(decoded).reshape(k, n, -1, c.voxel_hidden)  # (K, N, p^3, H)
        hidden = torch.relu(up + self.voxel_skip(stem)).reshape(k, -1, c.voxel_hidden)
        logits = self.voxel_out(hidden).squeeze(-1)  # (K, N * p^3), patch-major
        weights = torch.softmax(logits.detach(), dim=1)
        pooled = torch.cat([torch.bmm(weights[:, None], hidden)[:, 0], hidden.amax(1), decoded.amax(1),
                            latents.mean(1)], dim=1)
        out = self.action_head(pooled)
        return {"translation": from_patch_major(logits, c.grid_size, c.patch_size),
                "rotation": out[:, :3 * c.bins].reshape(k, 3, c.bins),
                "gripper": out[:, 3 * c.bins], "collision": out[:, 3 * c.bins + 1]}
