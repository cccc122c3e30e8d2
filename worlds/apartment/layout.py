"""Room layout: three rooms in a row joined by doorways, with walls.

Randomization (from the seed): which end is the kitchen and which the bedroom
(the living room is always in the middle, joining both), each room's width,
the common depth, and where along each dividing wall its doorway sits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds.apartment.geometry import Rect

WALL_THICKNESS = 0.1
WALL_HEIGHT = 2.4
DOOR_WIDTH = 1.0
# Free floor kept on both sides of a doorway so nothing blocks the passage.
DOOR_CLEARANCE = 1.0


@dataclass(frozen=True)
class Room:
    """A room's name (kitchen, living room, bedroom) and its free floor inside the walls."""

    name: str
    interior: Rect


@dataclass(frozen=True)
class Doorway:
    """An opening in the wall at x = ``x`` spanning y in [y_center - width/2, y_center + width/2]."""

    x: float
    y_center: float
    width: float
    rooms: tuple[str, str]

    def keep_clear(self) -> Rect:
        """Floor that must stay free so the robot can pass."""
        half = self.width / 2 + 0.15
        return Rect(self.x - DOOR_CLEARANCE, self.y_center - half, self.x + DOOR_CLEARANCE, self.y_center + half)


@dataclass(frozen=True)
class Wall:
    """A wall box: its footprint and height."""

    footprint: Rect
    height: float = WALL_HEIGHT


@dataclass(frozen=True)
class Layout:
    """Rooms, doorways and walls of one apartment; the apartment spans ``bounds``."""

    rooms: tuple[Room, ...]
    doorways: tuple[Doorway, ...]
    walls: tuple[Wall, ...]
    bounds: Rect

    def room(self, name: str) -> Room:
        for room in self.rooms:
            if room.name == name:
                return room
        raise KeyError(f"no room {name!r}; rooms are {[r.name for r in self.rooms]}")

    def room_at(self, x: float, y: float) -> str | None:
        for room in self.rooms:
            if room.interior.expanded(WALL_THICKNESS / 2).contains(x, y):
                return room.name
        return None


ROOM_WIDTH_RANGE = (3.6, 4.6)
ROOM_DEPTH_RANGE = (4.2, 5.2)


def sample_layout(rng: np.random.Generator) -> Layout:
    """Three rooms side by side along x; the living room joins kitchen and bedroom."""
    names = ["kitchen", "living room", "bedroom"]
    if rng.random() < 0.5:
        names.reverse()
    widths = rng.uniform(*ROOM_WIDTH_RANGE, size=3)
    depth = float(rng.uniform(*ROOM_DEPTH_RANGE))
    edges = np.concatenate([[0.0], np.cumsum(widths)])
    t = WALL_THICKNESS
    rooms = tuple(Room(name, Rect(edges[i] + t / 2, t / 2, edges[i + 1] - t / 2, depth - t / 2))
                  for i, name in enumerate(names))
    doorways = []
    walls = [Wall(Rect(-t / 2, -t / 2, edges[-1] + t / 2, t / 2)),
             Wall(Rect(-t / 2, depth - t / 2, edges[-1] + t / 2, depth + t / 2)),
             Wall(Rect(-t / 2, -t / 2, t / 2, depth + t / 2)),
             Wall(Rect(edges[-1] - t / 2, -t / 2, edges[-1] + t / 2, depth + t / 2))]
    margin = 0.4 + DOOR_WIDTH / 2
    for i in (1, 2):
        x = float(edges[i])
        yc = float(rng.uniform(margin, depth - margin))
        doorways.append(Doorway(x, yc, DOOR_WIDTH, (names[i - 1], names[i])))
        walls.append(Wall(Rect(x - t / 2, t / 2, x + t / 2, yc - DOOR_WIDTH / 2)))
        walls.append(Wall(Rect(x - t / 2, yc + DOOR_WIDTH / 2, x + t / 2, depth - t / 2)))
    bounds = Rect(-t / 2, -t / 2, float(edges[-1]) + t / 2, depth + t / 2)
    return Layout(rooms, tuple(doorways), tuple(walls), bounds)


# Headings of furniture standing against each side of a room: its front faces the room.
SIDE_YAW = {"west": 0.0, "east": math.pi, "south": math.pi / 2, "north": -math.pi / 2}
