"""Distances on the floor plane: from points to segments, between segments, from points to
axis-aligned rectangles (x0, y0, x1, y1). What base-pose checks measure clearance with."""

from __future__ import annotations

import numpy as np


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2-D distance from points p (..., 2) to segments a-b (..., 2), broadcasting."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def segment_distance(a0, a1, b0, b1) -> np.ndarray:
    """2-D distance between segments a0-a1 and b0-b1 (arrays (..., 2)), 0 where they cross."""
    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    d1, d2 = cross(a1 - a0, b0 - a0), cross(a1 - a0, b1 - a0)
    d3, d4 = cross(b1 - b0, a0 - b0), cross(b1 - b0, a1 - b0)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    dist = np.minimum(np.minimum(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
                      np.minimum(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)))
    return np.where(crossing, 0.0, dist)


def rect_distance(p: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Distance from points p (N, 2) to the nearest rectangle (F, 4): (N,)."""
    if len(rects) == 0:
        return np.full(len(p), np.inf)
    dx = np.maximum(np.maximum(rects[None, :, 0] - p[:, None, 0], p[:, None, 0] - rects[None, :, 2]), 0.0)
    dy = np.maximum(np.maximum(rects[None, :, 1] - p[:, None, 1], p[:, None, 1] - rects[None, :, 3]), 0.0)
    return np.hypot(dx, dy).min(axis=1)
