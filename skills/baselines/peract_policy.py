"""Run-time PerAct baseline: every keyframe of a skill from one observation, SLAP's prediction record.

`PerActPolicy` has the interface the SLAP skill and evaluation code use (`.skills`,
`.instructions`, `.predict(...) -> SlapPrediction`), so they run it unchanged. The prediction's
``interaction_point`` is None (PerAct has none); ``voxels`` are the centres of the occupied
voxels of the cube and ``scores`` keyframe 0's translation logits there (its attention picture);
positions are argmax voxel centres, quaternions the argmax rotation bins, gripper the
probability of closed. The collision flag the model also predicts is available from
`predict_actions`.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from perception.pointcloud import PointCloud
from skills.baselines.checkpoint import load_peract
from skills.baselines.peract_training import OUT_NAME, decode_actions
from skills.baselines.voxel_grid import unflat_index, voxel_centres, voxelize_scene
from skills.slap.checkpoint import CONFIG
from skills.slap.language import InstructionEmbedder, MiniLMEmbedder
from skills.slap.policy import SlapPrediction, _Base, _check_cloud


class PerActPolicy:
    """The PerAct baseline from a `train_peract` output folder (``folder/peract``, or that folder itself).

    ``embedder`` defaults to MiniLM (must match the one recorded at training); ``threads`` sets
    torch's thread count.
    """

    def __init__(self, folder: str | Path, embedder: InstructionEmbedder | None = None,
                 threads: int | None = None) -> None:
        folder = Path(folder)
        if (folder / OUT_NAME / CONFIG).is_file():
            folder = folder / OUT_NAME
        self.checkpoint = load_peract(folder)
        self.model = self.checkpoint.model
        self.voxels = self.checkpoint.inputs
        meta = self.checkpoint.meta
        self.skills: dict[str, int] = dict(meta.get("skills", {}))
        self.instructions: dict[str, list[str]] = dict(meta.get("instructions", {}))
        self._base = _Base(embedder, threads, meta.get("embedder", MiniLMEmbedder.name), self.skills)

    @property
    def embedder(self) -> InstructionEmbedder:
        return self._base.embedder

    @torch.no_grad()
    def predict_actions(self, cloud: PointCloud, language: torch.Tensor | np.ndarray, proprio: np.ndarray,
                        num_keyframes: int, seed: int = 0) -> dict[str, np.ndarray]:
        """The model alone: "positions" (K, 3), "quaternions" (K, 4), "gripper" and "collision"
        probabilities (K,), "voxels" (M, 3) occupied voxel centres, "scores" (M,) keyframe 0's
        logits there, "voxelize_ms"; ``language`` = ``self.embedder.embed(text)``."""
        limit = self.model.config.max_keyframes
        if not 1 <= num_keyframes <= limit:
            raise ValueError(f"num_keyframes must be in [1, {limit}] for this model, got {num_keyframes}")
        t = time.perf_counter()
        grid = voxelize_scene(cloud, self.voxels, np.random.default_rng(seed))
        voxelize_ms = (time.perf_counter() - t) * 1e3
        out = self.model(torch.from_numpy(grid.features), torch.as_tensor(language),
                         torch.as_tensor(proprio, dtype=torch.float32), torch.arange(num_keyframes))
        positions, quaternions, gripper, collision = decode_actions(out, self.voxels,
                                                                    self.model.config.rotation_bin_deg)
        centres = voxel_centres(unflat_index(grid.occupied, self.voxels.grid_size), self.voxels).reshape(-1, 3)
        scores = out["translation"][0, torch.from_numpy(grid.occupied)].numpy()
        return {"positions": positions, "quaternions": quaternions, "gripper": gripper, "collision": collision,
                "voxels": centres, "scores": scores, "voxelize_ms": voxelize_ms}

    def predict(self, cloud: PointCloud, instruction: str, proprio: np.ndarray, num_keyframes: int | None = None,
                skill: str | None = None, seed: int = 0) -> SlapPrediction:
        """The skill's keyframes for one observation (``cloud`` in the base frame with the mask
        channel, ``proprio`` (8,), ``num_keyframes`` or ``skill``), as SLAP's record."""
        _check_cloud(cloud)
        k = self._base._keyframes(skill, num_keyframes)
        start = time.perf_counter()
        language, embed_ms = self._base._embed(instruction)
        t = time.perf_counter()
        a = self.predict_actions(cloud, language, proprio, k, seed)
        model_ms = (time.perf_counter() - t) * 1e3
        return SlapPrediction(None, a["voxels"], a["scores"], a["positions"], a["quaternions"], a["gripper"],
                              {"embed": embed_ms, "voxelize": a["voxelize_ms"], "peract": model_ms,
                               "total": (time.perf_counter() - start) * 1e3})
