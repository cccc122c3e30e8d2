"""Stains: the marked areas the wipe task cleans, one on a surface of every wipe-target category.

A stain is a rectangle of flat tiles (visual only: nothing collides with them) lying on the
surface, away from the objects standing on it and within an arm's reach of one of the surface's
edges. They are drawn from their own random stream (seeded like the apartment), so adding them
left every apartment's furniture and objects where they were.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from worlds.apartment.geometry import Rect
from worlds.apartment.parts import FurnitureInfo, GeomStyle, Stain, Surface, add_box
from worlds.geometry import yaw_to_quat

# The surfaces a plan may wipe (docs/SKILLS.md's wipe targets) and what wipes them (its wipe tools).
WIPE_TARGETS = ("table", "kitchen counter", "coffee table", "desk")
WIPE_TOOLS = ("sponge", "brush", "towel")
STAIN_STREAM = 7
TILE = 0.04
TILE_THICKNESS = 0.0005
TILES_ALONG = (4, 6)
TILES_ACROSS = (3, 5)
EDGE_MARGIN = 0.03
OBJECT_MARGIN = 0.03
# The farthest (m) a stain's centre lies from the surface's nearest edge: the arm reaches about
# half a metre past the base's side.
MAX_EDGE_DISTANCE = 0.35
STAIN_RGBA = (0.55, 0.12, 0.35, 1.0)


def _circle_hits_rect(rect: Rect, x: float, y: float, radius: float) -> bool:
    dx = max(rect.x0 - x, 0.0, x - rect.x1)
    dy = max(rect.y0 - y, 0.0, y - rect.y1)
    return math.hypot(dx, dy) < radius


def _local(furn: FurnitureInfo, x: float, y: float) -> tuple[float, float]:
    """A world point in the furniture's frame."""
    c, s = math.cos(furn.pose.yaw), math.sin(furn.pose.yaw)
    dx, dy = x - furn.pose.x, y - furn.pose.y
    return c * dx + s * dy, -s * dx + c * dy


def _draw_rect(rng: np.random.Generator, surface: Surface, nx: int, ny: int,
               occupied: list[tuple[float, float, float]]) -> Rect | None:
    """A tile rectangle on ``surface`` clear of the ``occupied`` discs (local x, y, radius), or None."""
    w, d = nx * TILE, ny * TILE
    if surface.rect.width < w + 2 * EDGE_MARGIN or surface.rect.depth < d + 2 * EDGE_MARGIN:
        return None
    free = surface.rect.expanded(-EDGE_MARGIN)
    for _ in range(60):
        x0 = free.x0 + float(rng.uniform(0.0, free.width - w))
        y0 = free.y0 + float(rng.uniform(0.0, free.depth - d))
        rect = Rect(x0, y0, x0 + w, y0 + d)
        cx, cy = rect.center
        edge = min(cx - surface.rect.x0, surface.rect.x1 - cx, cy - surface.rect.y0, surface.rect.y1 - cy)
        if edge > MAX_EDGE_DISTANCE:
            continue
        if any(_circle_hits_rect(rect, ox, oy, r + OBJECT_MARGIN) for ox, oy, r in occupied):
            continue
        return rect
    return None


def plan_stains(rng: np.random.Generator, furniture: tuple[FurnitureInfo, ...],
                objects: list[tuple[float, float, float, float]]) -> tuple[Stain, ...]:
    """One stain on one surface of each wipe-target category present.

    ``objects``: (world x, y, z, footprint radius) of everything placed on a surface."""
    stains = []
    for category in WIPE_TARGETS:
        candidates = [(f, s) for f in furniture for s in f.surfaces if s.category == category]
        for k in rng.permutation(len(candidates)):
            furn, surface = candidates[int(k)]
            on_it = [(*_local(furn, x, y), r) for x, y, z, r in objects if abs(z - surface.z) < 0.01]
            nx = int(rng.integers(TILES_ALONG[0], TILES_ALONG[1] + 1))
            ny = int(rng.integers(TILES_ACROSS[0], TILES_ACROSS[1] + 1))
            rect = _draw_rect(rng, surface, nx, ny, on_it)
            if rect is None:
                continue
            name = f"{surface.name}/stain"
            tiles = tuple((rect.x0 + (i + 0.5) * TILE, rect.y0 + (j + 0.5) * TILE)
                          for i in range(nx) for j in range(ny))
            stains.append(Stain(name, surface.name, category, name, tiles, TILE / 2,
                                surface.z + TILE_THICKNESS, tuple(f"{name}/tile{i}" for i in range(len(tiles)))))
            break
    return tuple(stains)


def add_stains(spec: mujoco.MjSpec, furniture: tuple[FurnitureInfo, ...], stains: tuple[Stain, ...]) -> None:
    """Each stain as a static body in its furniture's frame holding one visual box per tile."""
    by_surface = {s.name: f for f in furniture for s in f.surfaces}
    style = GeomStyle(rgba=STAIN_RGBA, contype=0, conaffinity=0)
    for stain in stains:
        furn = by_surface[stain.surface]
        body = spec.worldbody.add_body()
        body.name = stain.body
        body.pos = [furn.pose.x, furn.pose.y, 0.0]
        body.quat = yaw_to_quat(furn.pose.yaw)
        for geom, (x, y) in zip(stain.geoms, stain.tiles, strict=True):
            add_box(body, geom, (stain.half, stain.half, TILE_THICKNESS), (x, y, stain.z), style)
