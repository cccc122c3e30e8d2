"""Wiping: which tiles of the stains a wipe tool has passed over.

A tile counts as wiped when a wipe tool (sponge, brush, towel) touches the stain's surface with a
geom whose horizontal footprint covers the tile's centre: pressed on the surface, not hovering
over it. The world checks this after every physics step (`WipeTracker.update`), so a stroke is
followed however fast the skill moves. A wiped tile sinks `HIDE_DEPTH` into the surface: the
cameras no longer see it, and the model itself holds the state, which `GroundTruth` reads back
(`wiped_tiles`) and `reset` undoes.
"""

from __future__ import annotations

import mujoco
import numpy as np

from worlds.apartment.parts import Stain
from worlds.scene_index import SceneIndex

HIDE_DEPTH = 0.01


def wiped_tiles(model: mujoco.MjModel, tile_geoms: np.ndarray, stain: Stain) -> np.ndarray:
    """Which of a stain's tiles have been wiped (sunk below their place on the surface)."""
    return model.geom_pos[tile_geoms, 2] < stain.z - HIDE_DEPTH / 2


def covered(model: mujoco.MjModel, data: mujoco.MjData, geom: int, points: np.ndarray) -> np.ndarray:
    """Which ``points`` lie under ``geom``'s horizontal footprint: inside a box's rectangle in its
    own frame, or within the radius of any other shape."""
    local = (points - data.geom_xpos[geom]) @ data.geom_xmat[geom].reshape(3, 3)
    size = model.geom_size[geom]
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX:
        return (np.abs(local[:, 0]) <= size[0]) & (np.abs(local[:, 1]) <= size[1])
    flat = points[:, :2] - data.geom_xpos[geom][:2]
    return np.linalg.norm(flat, axis=1) <= size[0]


class WipeTracker:
    """Marks stain tiles wiped as wipe tools pass over them on their surface."""

    def __init__(self, model: mujoco.MjModel, index: SceneIndex) -> None:
        self._model = model
        stains = list(index.stains.values())
        tiles = [index.stain_tiles[s.name] for s in stains]
        self._tiles = np.concatenate(tiles) if tiles else np.zeros(0, dtype=int)
        self._tile_stain = np.concatenate([np.full(len(t), k) for k, t in enumerate(tiles)]) if tiles \
            else np.zeros(0, dtype=int)
        order = np.argsort(self._tiles)
        self._tiles, self._tile_stain = self._tiles[order], self._tile_stain[order]
        self._home_z = model.geom_pos[self._tiles, 2].copy()
        scratch = mujoco.MjData(model)
        mujoco.mj_forward(model, scratch)
        self._home_xpos = scratch.geom_xpos[self._tiles].copy()
        self._geom_stain = np.full(model.ngeom, -1)
        for k, s in enumerate(stains):
            for g in index.stain_surface_geoms[s.name]:
                self._geom_stain[g] = k
        self._tool = index.wipe_tool_geom
        self.active = bool(len(self._tiles)) and bool(self._tool.any())

    def reset(self, data: mujoco.MjData) -> None:
        """Every stain back, unwiped."""
        self._model.geom_pos[self._tiles, 2] = self._home_z
        self._sink(data, self._tiles, 0.0)

    def _sink(self, data: mujoco.MjData, tiles: np.ndarray, depth: float) -> None:
        """Put ``tiles`` ``depth`` below their place, in the model (the state `wiped_tiles` reads)
        and in ``data``: MuJoCo computes the world positions of geoms on static bodies (fused
        into the world body) once, not at every step, so the renderer would still draw them."""
        self._model.geom_pos[tiles, 2] = self._home_z[np.searchsorted(self._tiles, tiles)] - depth
        data.geom_xpos[tiles] = self._home_xpos[np.searchsorted(self._tiles, tiles)] - np.array([0.0, 0.0, depth])

    def update(self, data: mujoco.MjData) -> None:
        """Wipe the tiles under every tool geom touching a stained surface now."""
        if not self.active or not data.ncon:
            return
        geoms = data.contact.geom[: data.ncon]
        a, b = geoms[:, 0], geoms[:, 1]
        forward = self._tool[a] & (self._geom_stain[b] >= 0)
        backward = self._tool[b] & (self._geom_stain[a] >= 0)
        if not (forward.any() or backward.any()):
            return
        pairs = {(int(t), int(self._geom_stain[s])) for t, s in zip(a[forward], b[forward], strict=True)}
        pairs |= {(int(t), int(self._geom_stain[s])) for t, s in zip(b[backward], a[backward], strict=True)}
        z = self._model.geom_pos[self._tiles, 2]
        for tool, stain in pairs:
            pending = np.flatnonzero((self._tile_stain == stain) & (z > self._home_z - HIDE_DEPTH / 2))
            if not len(pending):
                continue
            under = covered(self._model, data, tool, data.geom_xpos[self._tiles[pending]])
            if under.any():
                self._sink(data, self._tiles[pending[under]], HIDE_DEPTH)
