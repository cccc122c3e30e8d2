"""PerAct checkpoints in SLAP's format: the "peract" kind registered with `skills.slap.checkpoint`.

A PerAct checkpoint is an ordinary SLAP checkpoint folder (``model.safetensors`` + ``config.json``
naming kind "peract", the `PerActConfig`, the `VoxelGridConfig` as its input config, and
metadata), written and read by `skills.slap.checkpoint.save_checkpoint` / `load_checkpoint`:
importing this module adds the kind to that module's registry.
"""

from __future__ import annotations

from pathlib import Path

from skills.baselines.peract import PerActConfig, PerActModel
from skills.baselines.voxel_grid import VoxelGridConfig
from skills.slap import checkpoint as slap_checkpoint

KIND = "peract"
slap_checkpoint.KINDS.setdefault(KIND, (PerActConfig, PerActModel, VoxelGridConfig))


def save_peract(folder: str | Path, model: PerActModel, voxels: VoxelGridConfig, meta: dict | None = None) -> Path:
    return slap_checkpoint.save_checkpoint(folder, model, voxels, meta)


def load_peract(folder: str | Path) -> slap_checkpoint.Checkpoint:
    """The PerAct checkpoint in ``folder`` (eval mode); raises if it holds another kind."""
    return slap_checkpoint.load_checkpoint(folder, expect=KIND)
