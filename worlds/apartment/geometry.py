"""Planar geometry for laying out the apartment: rectangles and poses on the floor."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle on the floor (metres), x0 < x1, y0 < y1."""

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        if not (self.x0 <= self.x1 and self.y0 <= self.y1):
            raise ValueError(f"degenerate Rect {self}")

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0

    @property
    def center(self) -> tuple[float, float]:
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))

    def expanded(self, margin: float) -> Rect:
        return Rect(self.x0 - margin, self.y0 - margin, self.x1 + margin, self.y1 + margin)

    def overlaps(self, other: Rect) -> bool:
        return self.x0 < other.x1 and other.x0 < self.x1 and self.y0 < other.y1 and other.y0 < self.y1

    def contains(self, x: float, y: float) -> bool:
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1

    def contains_rect(self, other: Rect) -> bool:
        return (self.x0 <= other.x0 and other.x1 <= self.x1 and self.y0 <= other.y0
                and other.y1 <= self.y1)


@dataclass(frozen=True)
class Pose2D:
    """A pose on the floor: position (m) and heading (rad, counter-clockwise from +x)."""

    x: float
    y: float
    yaw: float

    def transform(self, local_x: float, local_y: float) -> tuple[float, float]:
        """A point given in this pose's frame, expressed in the world frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return (self.x + c * local_x - s * local_y, self.y + s * local_x + c * local_y)


def footprint_rect(pose: Pose2D, depth: float, width: float) -> Rect:
    """World-frame bounding rectangle of a depth x width footprint centred at pose.

    Exact for headings that are multiples of 90 degrees (all wall-standing furniture);
    a conservative bound otherwise.
    """
    corners = [pose.transform(sx * depth / 2, sy * width / 2) for sx in (-1, 1) for sy in (-1, 1)]
    xs, ys = zip(*corners, strict=True)
    return Rect(min(xs), min(ys), max(xs), max(ys))
