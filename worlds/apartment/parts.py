"""What the apartment knows about its furniture and objects, and helpers to add geoms.

Everything here is static description (names, categories, local geometry);
the live state (where a drawer is, where the bottle went) is read from the
simulation by `worlds.ground_truth`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from worlds import contacts
from worlds.apartment.geometry import Pose2D, Rect


@dataclass(frozen=True)
class Surface:
    """A flat, upward-facing area objects can rest on.

    ``rect`` and ``z`` (top height) are in the frame of ``body``; ``clearance`` is the free
    height above it (a shelf board under another board), ``geoms`` the geoms forming it.
    """

    name: str
    category: str
    body: str
    rect: Rect
    z: float
    clearance: float = 1.0
    geoms: tuple[str, ...] = ()


@dataclass(frozen=True)
class Volume:
    """The inside of a receptacle: a box [lo, hi] in the frame of ``body`` (which may move)."""

    name: str
    category: str
    body: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def contains_local(self, point: np.ndarray) -> bool:
        return bool(np.all(point >= np.asarray(self.lo)) and np.all(point <= np.asarray(self.hi)))


@dataclass(frozen=True)
class Stain:
    """A marked area on a surface to be wiped: square tiles of side ``2 * half`` lying on the
    surface, centred at ``tiles`` (x, y in the frame of ``body``) and ``z`` (their centre height).
    A tile is wiped once a wipe tool pressed on the surface has passed over its centre; it then
    sinks out of sight into the surface (`worlds.wiping`), so what is left can be seen."""

    name: str
    surface: str
    category: str
    body: str
    tiles: tuple[tuple[float, float], ...]
    half: float
    z: float
    geoms: tuple[str, ...]


@dataclass(frozen=True)
class Articulation:
    """A drawer (slide) or door (hinge): its joint, how far it opens, and its handle site.

    ``open_range`` is (closed, fully open) in joint units (m or rad).
    """

    name: str
    category: str
    joint: str
    kind: str
    open_range: tuple[float, float]
    handle_site: str
    handle_kind: str


@dataclass(frozen=True)
class FurnitureInfo:
    """One piece of furniture: instance name, category, room, floor pose and size (depth, width, height)."""

    name: str
    category: str
    room: str
    pose: Pose2D
    size: tuple[float, float, float]
    body: str
    surfaces: tuple[Surface, ...] = ()
    volumes: tuple[Volume, ...] = ()
    articulations: tuple[Articulation, ...] = ()


@dataclass(frozen=True)
class ObjectInfo:
    """A movable object: instance name, category, body, whether it is a target or a distractor.

    ``radius`` bounds its footprint, ``height`` its extent; ``volume`` is its inside if it is a
    container (bowl, basket, cup).
    """

    name: str
    category: str
    body: str
    role: str
    radius: float
    height: float
    mass: float
    volume: Volume | None = None


@dataclass
class GeomStyle:
    """Collision class and look of the geoms a builder adds."""

    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    contype: int = contacts.FURNITURE
    conaffinity: int = contacts.FURNITURE_HITS
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    condim: int = 3
    names: list[str] = field(default_factory=list)


def add_box(body: mujoco.MjsBody, name: str, half: tuple[float, float, float],
            pos: tuple[float, float, float], style: GeomStyle, quat: list[float] | None = None,
            rgba: tuple[float, float, float, float] | None = None, mass: float | None = None) -> mujoco.MjsGeom:
    """Add a box geom; its name is recorded in ``style.names``."""
    return _add_geom(body, name, mujoco.mjtGeom.mjGEOM_BOX, list(half), pos, style, quat, rgba, mass)


def add_cylinder(body: mujoco.MjsBody, name: str, radius: float, half_height: float,
                 pos: tuple[float, float, float], style: GeomStyle, quat: list[float] | None = None,
                 rgba: tuple[float, float, float, float] | None = None, mass: float | None = None
                 ) -> mujoco.MjsGeom:
    return _add_geom(body, name, mujoco.mjtGeom.mjGEOM_CYLINDER, [radius, half_height, 0.0], pos, style,
                     quat, rgba, mass)


def add_capsule(body: mujoco.MjsBody, name: str, radius: float, half_length: float,
                pos: tuple[float, float, float], style: GeomStyle, quat: list[float] | None = None,
                rgba: tuple[float, float, float, float] | None = None, mass: float | None = None
                ) -> mujoco.MjsGeom:
    return _add_geom(body, name, mujoco.mjtGeom.mjGEOM_CAPSULE, [radius, half_length, 0.0], pos, style,
                     quat, rgba, mass)


def add_sphere(body: mujoco.MjsBody, name: str, radius: float, pos: tuple[float, float, float],
               style: GeomStyle, rgba: tuple[float, float, float, float] | None = None,
               mass: float | None = None) -> mujoco.MjsGeom:
    return _add_geom(body, name, mujoco.mjtGeom.mjGEOM_SPHERE, [radius, 0.0, 0.0], pos, style, None, rgba,
                     mass)


def add_ellipsoid(body: mujoco.MjsBody, name: str, radii: tuple[float, float, float],
                  pos: tuple[float, float, float], style: GeomStyle,
                  rgba: tuple[float, float, float, float] | None = None, mass: float | None = None
                  ) -> mujoco.MjsGeom:
    return _add_geom(body, name, mujoco.mjtGeom.mjGEOM_ELLIPSOID, list(radii), pos, style, None, rgba, mass)


def _add_geom(body, name, kind, size, pos, style, quat, rgba, mass):
    g = body.add_geom()
    g.name = name
    g.type = kind
    g.size = size
    g.pos = list(pos)
    if quat is not None:
        g.quat = quat
    g.rgba = list(rgba or style.rgba)
    g.contype = style.contype
    g.conaffinity = style.conaffinity
    g.friction = list(style.friction)
    g.condim = style.condim
    g.group = 0
    if mass is not None:
        g.mass = mass
    style.names.append(name)
    return g


def add_site(body: mujoco.MjsBody, name: str, pos: tuple[float, float, float]) -> None:
    s = body.add_site()
    s.name = name
    s.pos = list(pos)
    s.size = [0.01, 0.01, 0.01]
    s.group = 4
