"""Furniture builders, registered by kind.

Every builder adds geoms to a body whose frame sits on the floor at the centre
of the footprint with +x pointing out of the furniture's front (into the room),
and returns what it built: surfaces, receptacle volumes and articulations.
Sizes come from each kind's ranges (sampled by the apartment sampler).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from worlds.apartment.geometry import Rect
from worlds.apartment.parts import (
    Articulation,
    GeomStyle,
    Surface,
    Volume,
    add_box,
    add_capsule,
    add_cylinder,
    add_site,
    add_sphere,
)

WOOD = (0.62, 0.45, 0.30, 1.0)
DARK_WOOD = (0.40, 0.28, 0.18, 1.0)
WHITE = (0.92, 0.92, 0.90, 1.0)
STEEL = (0.75, 0.77, 0.80, 1.0)
FABRIC = (0.35, 0.45, 0.60, 1.0)
STONE = (0.55, 0.55, 0.52, 1.0)
HANDLE = (0.25, 0.25, 0.27, 1.0)
SKIN = (0.85, 0.70, 0.58, 1.0)
CLOTH = (0.30, 0.50, 0.35, 1.0)


@dataclass(frozen=True)
class Built:
    """What a builder made, in the furniture's local frame."""

    surfaces: tuple[Surface, ...] = ()
    volumes: tuple[Volume, ...] = ()
    articulations: tuple[Articulation, ...] = ()


Builder = Callable[[mujoco.MjsBody, str, tuple[float, float, float]], Built]


@dataclass(frozen=True)
class FurnitureKind:
    """A kind of furniture: its category name, size ranges (depth, width, height) and builder.

    ``placement`` is "wall" (back against a wall) or "free" (stands in the room).
    ``front_clearance`` is the free floor (m) kept in front for the robot to stand;
    ``handle_clearance`` widens it on the handle side of a hinged door (hinges are on the right,
    seen from the front), where the robot stands while it pulls the door open (without it a chair
    beside a fridge can leave no base pose from which the handle's arc is reachable), and
    ``hinge_clearance`` on the hinge side, where it stands to push the open door shut. The values
    cover the expert standoffs: the base centre 0.45-0.65 m beyond the handle edge, and up to
    0.2 m beyond the hinge edge about 1 m out, with its 0.24 m radius.
    """

    kind: str
    category: str
    depth: tuple[float, float]
    width: tuple[float, float]
    height: tuple[float, float]
    placement: str
    front_clearance: float
    build: Builder
    handle_clearance: float = 0.0
    hinge_clearance: float = 0.0

    def sample_size(self, rng: np.random.Generator) -> tuple[float, float, float]:
        return tuple(float(rng.uniform(*r)) for r in (self.depth, self.width, self.height))


def _style(rgba) -> GeomStyle:
    return GeomStyle(rgba=rgba)


def _top_surface(name: str, category: str, body: str, depth: float, width: float, z: float,
                 geoms: tuple[str, ...], margin: float = 0.03, clearance: float = 1.0) -> Surface:
    return Surface(name, category, body, Rect(-depth / 2 + margin, -width / 2 + margin,
                                              depth / 2 - margin, width / 2 - margin), z, clearance, geoms)


def build_table(body: mujoco.MjsBody, name: str, size, category: str = "table",
                rgba=WOOD, leg: float = 0.05) -> Built:
    """Top slab on four legs."""
    d, w, h = size
    st = _style(rgba)
    top_t = 0.04
    add_box(body, f"{name}/top", (d / 2, w / 2, top_t / 2), (0, 0, h - top_t / 2), st)
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        add_box(body, f"{name}/leg{i}", (leg / 2, leg / 2, (h - top_t) / 2),
                (sx * (d / 2 - leg), sy * (w / 2 - leg), (h - top_t) / 2), st)
    return Built(surfaces=(_top_surface(name, category, body.name, d, w, h, (f"{name}/top",)),))


def build_coffee_table(body, name, size) -> Built:
    return build_table(body, name, size, category="coffee table", rgba=DARK_WOOD, leg=0.04)


def build_desk(body, name, size) -> Built:
    """Top on two side panels with a modesty panel at the back."""
    d, w, h = size
    st = _style(WHITE)
    t = 0.03
    add_box(body, f"{name}/top", (d / 2, w / 2, t / 2), (0, 0, h - t / 2), st)
    for side in (-1, 1):
        add_box(body, f"{name}/side{side:+d}", (d / 2 - 0.02, 0.015, (h - t) / 2),
                (0, side * (w / 2 - 0.015), (h - t) / 2), st)
    add_box(body, f"{name}/back", (0.01, w / 2 - 0.03, 0.15), (-d / 2 + 0.03, 0, h - t - 0.15), st)
    return Built(surfaces=(_top_surface(name, "desk", body.name, d, w, h, (f"{name}/top",)),))


def build_nightstand(body, name, size) -> Built:
    d, w, h = size
    st = _style(DARK_WOOD)
    add_box(body, f"{name}/body", (d / 2, w / 2, h / 2), (0, 0, h / 2), st)
    return Built(surfaces=(_top_surface(name, "nightstand", body.name, d, w, h, (f"{name}/body",)),))


def build_shelf(body, name, size) -> Built:
    """Open bookshelf: two sides, a back and boards; every board is a 'shelf' surface."""
    d, w, h = size
    st = _style(WOOD)
    t = 0.02
    for side in (-1, 1):
        add_box(body, f"{name}/side{side:+d}", (d / 2, t / 2, h / 2), (0, side * (w / 2 - t / 2), h / 2), st)
    add_box(body, f"{name}/back", (t / 2, w / 2 - t, h / 2), (-d / 2 + t / 2, 0, h / 2), st)
    levels = [0.06, 0.42, 0.78, h - t / 2]
    surfaces = []
    for i, z in enumerate(levels):
        geom = f"{name}/board{i}"
        add_box(body, geom, (d / 2 - t / 2, w / 2 - t, t / 2), (t / 2, 0, z), st)
        above = levels[i + 1] - t / 2 if i + 1 < len(levels) else z + 1.0
        top = z + t / 2
        surfaces.append(Surface(f"{name}/level{i}", "shelf", body.name,
                                Rect(-d / 2 + t + 0.02, -w / 2 + t + 0.02, d / 2 - 0.02, w / 2 - t - 0.02),
                                top, above - top, (geom,)))
    # Boards above the robot's reach stay in the scene but are not offered as placements.
    return Built(surfaces=tuple(s for s in surfaces if s.z < 1.15))


def build_sofa(body, name, size) -> Built:
    """Base, seat cushion, back and arms; the seat is a 'sofa' surface."""
    d, w, h = size
    frame = _style(FABRIC)
    seat_h = 0.45
    arm_w = 0.15
    back_d = 0.2
    add_box(body, f"{name}/base", (d / 2, w / 2, 0.15), (0, 0, 0.15), frame)
    add_box(body, f"{name}/seat", ((d - back_d) / 2, w / 2 - arm_w, (seat_h - 0.3) / 2),
            (back_d / 2, 0, 0.3 + (seat_h - 0.3) / 2), frame, rgba=(0.42, 0.52, 0.68, 1))
    add_box(body, f"{name}/back", (back_d / 2, w / 2, (h - 0.3) / 2), (-d / 2 + back_d / 2, 0, 0.3 + (h - 0.3) / 2),
            frame)
    for side in (-1, 1):
        add_box(body, f"{name}/arm{side:+d}", (d / 2, arm_w / 2, 0.16), (0, side * (w / 2 - arm_w / 2), 0.46), frame)
    seat = Surface(name, "sofa", body.name,
                   Rect(-d / 2 + back_d + 0.03, -w / 2 + arm_w + 0.03, d / 2 - 0.03, w / 2 - arm_w - 0.03),
                   seat_h, 1.0, (f"{name}/seat",))
    return Built(surfaces=(seat,))


def build_bed(body, name, size) -> Built:
    d, w, h = size
    add_box(body, f"{name}/frame", (d / 2, w / 2, 0.15), (0, 0, 0.15), _style(DARK_WOOD))
    add_box(body, f"{name}/mattress", (d / 2 - 0.03, w / 2 - 0.03, (h - 0.3) / 2), (0, 0, 0.3 + (h - 0.3) / 2),
            _style(WHITE))
    add_box(body, f"{name}/headboard", (0.03, w / 2, 0.45), (-d / 2 + 0.03, 0, 0.45), _style(DARK_WOOD))
    return Built()


def build_chair(body, name, size) -> Built:
    """Seat on four legs with a back at -x."""
    d, w, h = size
    st = _style(WOOD)
    seat_h = 0.45
    add_box(body, f"{name}/seat", (d / 2, w / 2, 0.02), (0, 0, seat_h - 0.02), st)
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        add_box(body, f"{name}/leg{i}", (0.02, 0.02, (seat_h - 0.04) / 2),
                (sx * (d / 2 - 0.03), sy * (w / 2 - 0.03), (seat_h - 0.04) / 2), st)
    add_box(body, f"{name}/back", (0.02, w / 2, (h - seat_h) / 2), (-d / 2 + 0.02, 0, seat_h + (h - seat_h) / 2), st)
    return Built()


def _loop_handle(body, name: str, pos, style: GeomStyle) -> None:
    """Small U-shaped pull: a 9 cm bar on two 3.5 cm posts (the paper's 'small loop handle')."""
    x, y, z = pos
    for side in (-1, 1):
        add_box(body, f"{name}/post{side:+d}", (0.0175, 0.006, 0.006), (x + 0.0175, y + side * 0.04, z), style)
    add_box(body, f"{name}/bar", (0.006, 0.05, 0.008), (x + 0.035 + 0.006, y, z), style)


def _bar_handle(body, name: str, pos, style: GeomStyle, length: float = 0.30, vertical: bool = False) -> None:
    """Long bar pull on two 4 cm posts; horizontal on drawers, vertical on doors."""
    x, y, z = pos
    half = length / 2
    for side in (-1, 1):
        offset = (0.0, 0.0, side * (half - 0.02)) if vertical else (0.0, side * (half - 0.02), 0.0)
        add_box(body, f"{name}/post{side:+d}", (0.02, 0.007, 0.007),
                (x + 0.02, y + offset[1], z + offset[2]), style)
    quat = None if vertical else [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    add_capsule(body, f"{name}/bar", 0.01, half, (x + 0.05, y, z), style, quat=quat)


def _drawer(parent, name: str, category: str, front_x: float, width: float, depth: float, z0: float,
            height: float, handle: str) -> Articulation:
    """A drawer box on a slide joint along +x; returns its articulation (the volume is added by the caller)."""
    body = parent.add_body()
    body.name = name
    body.pos = [front_x, 0.0, z0]
    joint = body.add_joint()
    joint.name = f"{name}/slide"
    joint.type = mujoco.mjtJoint.mjJNT_SLIDE
    joint.axis = [1, 0, 0]
    travel = 0.8 * depth
    joint.range = [0.0, travel]
    joint.limited = True
    joint.damping = [8.0, 0.0, 0.0]
    joint.frictionloss = 1.5
    joint.armature = 0.05
    st = _style(WHITE)
    t = 0.012
    add_box(body, f"{name}/front", (0.01, width / 2 + 0.008, height / 2), (0.01, 0, height / 2), st,
            mass=0.6)
    add_box(body, f"{name}/bottom", (depth / 2, width / 2, t / 2), (-depth / 2, 0, t / 2), st, mass=0.5)
    for side in (-1, 1):
        add_box(body, f"{name}/side{side:+d}", (depth / 2, t / 2, height * 0.4),
                (-depth / 2, side * (width / 2 - t / 2), height * 0.4), st, mass=0.2)
    add_box(body, f"{name}/back", (t / 2, width / 2, height * 0.4), (-depth + t / 2, 0, height * 0.4), st, mass=0.2)
    handle_pos = (0.02, 0.0, height / 2)
    hst = _style(HANDLE)
    if handle == "loop":
        _loop_handle(body, f"{name}/handle", handle_pos, hst)
        site_pos = (0.02 + 0.041, 0.0, height / 2)
    else:
        _bar_handle(body, f"{name}/handle", handle_pos, hst)
        site_pos = (0.02 + 0.05, 0.0, height / 2)
    add_site(body, f"{name}/handle", site_pos)
    return Articulation(name, category, joint.name, "slide", (0.0, travel), f"{name}/handle", handle)


def build_chest_of_drawers(body, name, size) -> Built:
    """Carcass with a top drawer (small loop handle) and a bottom drawer (bar handle)."""
    d, w, h = size
    st = _style(WOOD)
    t = 0.02
    for side in (-1, 1):
        add_box(body, f"{name}/side{side:+d}", (d / 2, t / 2, h / 2), (0, side * (w / 2 - t / 2), h / 2), st)
    add_box(body, f"{name}/back", (t / 2, w / 2 - t, h / 2), (-d / 2 + t / 2, 0, h / 2), st)
    add_box(body, f"{name}/top", (d / 2, w / 2, t / 2), (0, 0, h - t / 2), st)
    add_box(body, f"{name}/plinth", (d / 2, w / 2 - t, 0.03), (0, 0, 0.03), st)
    gap = 0.02
    drawer_h = (h - 0.06 - t - 3 * gap) / 2
    inner_w = w - 2 * t - 0.01
    drawer_d = d - t - 0.03
    bottom_z = 0.06 + gap
    top_z = bottom_z + drawer_h + gap
    add_box(body, f"{name}/divider", (d / 2 - t, w / 2 - t, t / 4), (t / 2, 0, top_z - gap / 2), st)
    articulations, volumes = [], []
    for drawer, z0, handle in (("top drawer", top_z, "loop"), ("bottom drawer", bottom_z, "bar")):
        dname = f"{name}/{drawer.replace(' ', '_')}"
        art = _drawer(body, dname, drawer, d / 2 - 0.0, inner_w, drawer_d, z0, drawer_h, handle)
        articulations.append(art)
        volumes.append(Volume(dname, drawer, dname, (-drawer_d + 0.012, -inner_w / 2 + 0.012, 0.012),
                              (-0.0, inner_w / 2 - 0.012, drawer_h)))
    top = _top_surface(f"{name}/top", "chest of drawers", body.name, d, w, h, (f"{name}/top",))
    return Built(surfaces=(top,), volumes=tuple(volumes), articulations=tuple(articulations))


def _hinged_door(parent, name: str, category: str, hinge_pos, width: float, z0: float, height: float,
                 rgba, max_angle: float = 1.9) -> Articulation:
    """A door on a vertical hinge at its right edge (seen from the front), opening outward."""
    body = parent.add_body()
    body.name = name
    body.pos = list(hinge_pos)
    joint = body.add_joint()
    joint.name = f"{name}/hinge"
    joint.type = mujoco.mjtJoint.mjJNT_HINGE
    joint.axis = [0, 0, -1]
    joint.range = [0.0, max_angle]
    joint.limited = True
    joint.damping = [1.5, 0.0, 0.0]
    joint.frictionloss = 0.4
    joint.armature = 0.05
    t = 0.02
    add_box(body, f"{name}/panel", (t / 2, width / 2, height / 2), (t / 2, width / 2, z0 + height / 2),
            _style(rgba), mass=2.0)
    handle_y = width - 0.06
    handle_z = z0 + min(height / 2, 0.95 - z0 if z0 < 0.95 else height / 2)
    _bar_handle(body, f"{name}/handle", (t, handle_y, handle_z), _style(HANDLE), length=0.22, vertical=True)
    add_site(body, f"{name}/handle", (t + 0.05, handle_y, handle_z))
    return Articulation(name, category, joint.name, "hinge", (0.0, max_angle), f"{name}/handle", "bar")


def _carcass(body, name: str, d: float, w: float, h: float, rgba, t: float = 0.02) -> None:
    """Open-front box: back, sides, top and bottom."""
    st = _style(rgba)
    for side in (-1, 1):
        add_box(body, f"{name}/side{side:+d}", (d / 2, t / 2, h / 2), (0, side * (w / 2 - t / 2), h / 2), st)
    add_box(body, f"{name}/back", (t / 2, w / 2 - t, h / 2), (-d / 2 + t / 2, 0, h / 2), st)
    add_box(body, f"{name}/top", (d / 2, w / 2, t / 2), (0, 0, h - t / 2), st)
    add_box(body, f"{name}/bottom", (d / 2, w / 2 - t, 0.04), (0, 0, 0.04), st)


def build_cabinet(body, name, size) -> Built:
    """Cupboard with one hinged door and a shelf inside."""
    d, w, h = size
    t = 0.02
    _carcass(body, name, d, w, h, DARK_WOOD, t)
    shelf_z = 0.08 + (h - 0.08) * 0.5
    add_box(body, f"{name}/shelf", (d / 2 - t, w / 2 - t, t / 2), (t / 2, 0, shelf_z), _style(DARK_WOOD))
    door = _hinged_door(body, f"{name}/door", "cabinet", (d / 2, -w / 2, 0.0), w, 0.02, h - 0.04, WOOD)
    inside = Volume(name, "cabinet", body.name, (-d / 2 + t, -w / 2 + t, 0.08), (d / 2, w / 2 - t, h - t))
    top = _top_surface(f"{name}/top", "cabinet", body.name, d, w, h, (f"{name}/top",))
    return Built(surfaces=(top,), volumes=(inside,), articulations=(door,))


def build_fridge(body, name, size) -> Built:
    """Tall white box with a hinged door and a glass-like shelf at reachable height."""
    d, w, h = size
    t = 0.03
    _carcass(body, name, d - 0.03, w, h, WHITE, t)
    shelf_z = 0.75
    add_box(body, f"{name}/shelf", ((d - 0.03) / 2 - t, w / 2 - t, 0.008), (t / 2, 0, shelf_z), _style(STEEL))
    front = (d - 0.03) / 2
    door = _hinged_door(body, f"{name}/door", "fridge", (front, -w / 2, 0.0), w, 0.02, h - 0.04, WHITE,
                        max_angle=2.0)
    inside = Volume(name, "fridge", body.name, (-front + t, -w / 2 + t, 0.08), (front, w / 2 - t, h - t))
    shelf = Surface(f"{name}/shelf", "fridge", body.name,
                    Rect(-front + t + 0.02, -w / 2 + t + 0.02, front - 0.03, w / 2 - t - 0.02),
                    shelf_z + 0.008, 0.4, (f"{name}/shelf",))
    return Built(surfaces=(shelf,), volumes=(inside,), articulations=(door,))


def build_kitchen_counter(body, name, size) -> Built:
    """Base cabinets under a worktop with a sink basin cut into it, 40% along from the left end."""
    d, w, h = size
    top_t = 0.04
    sink_w, sink_d, sink_depth = 0.45, 0.36, 0.18
    sink_y = -w / 2 + 0.4 * w
    sink_x = 0.02
    worktop = _style(STONE)
    cab = _style(WHITE)
    z_top = h - top_t / 2
    y_lo, y_hi = sink_y - sink_w / 2, sink_y + sink_w / 2
    x_lo, x_hi = sink_x - sink_d / 2, sink_x + sink_d / 2
    add_box(body, f"{name}/top_left", (d / 2, (y_lo + w / 2) / 2, top_t / 2), (0, (-w / 2 + y_lo) / 2, z_top), worktop)
    add_box(body, f"{name}/top_right", (d / 2, (w / 2 - y_hi) / 2, top_t / 2), (0, (y_hi + w / 2) / 2, z_top), worktop)
    add_box(body, f"{name}/top_back", ((x_lo + d / 2) / 2, sink_w / 2, top_t / 2), ((-d / 2 + x_lo) / 2, sink_y, z_top),
            worktop)
    add_box(body, f"{name}/top_front", ((d / 2 - x_hi) / 2, sink_w / 2, top_t / 2), ((x_hi + d / 2) / 2, sink_y, z_top),
            worktop)
    base_h = h - top_t
    add_box(body, f"{name}/base_left", (d / 2 - 0.02, (y_lo + w / 2) / 2, base_h / 2),
            (-0.02, (-w / 2 + y_lo) / 2, base_h / 2), cab)
    add_box(body, f"{name}/base_right", (d / 2 - 0.02, (w / 2 - y_hi) / 2, base_h / 2),
            (-0.02, (y_hi + w / 2) / 2, base_h / 2), cab)
    basin_floor = h - top_t - sink_depth
    add_box(body, f"{name}/base_sink", (d / 2 - 0.02, sink_w / 2, basin_floor / 2),
            (-0.02, sink_y, basin_floor / 2), cab)
    steel = _style(STEEL)
    add_box(body, f"{name}/sink_floor", (sink_d / 2, sink_w / 2, 0.01), (sink_x, sink_y, basin_floor + 0.01), steel)
    wall_h = sink_depth / 2
    wz = basin_floor + wall_h
    add_box(body, f"{name}/sink_wall_back", (0.005, sink_w / 2, wall_h), (x_lo + 0.005, sink_y, wz), steel)
    add_box(body, f"{name}/sink_wall_front", (0.005, sink_w / 2, wall_h), (x_hi - 0.005, sink_y, wz), steel)
    add_box(body, f"{name}/sink_wall_left", (sink_d / 2, 0.005, wall_h), (sink_x, y_lo + 0.005, wz), steel)
    add_box(body, f"{name}/sink_wall_right", (sink_d / 2, 0.005, wall_h), (sink_x, y_hi - 0.005, wz), steel)
    add_cylinder(body, f"{name}/faucet", 0.012, 0.12, (x_lo - 0.05, sink_y, h + 0.12), steel)
    m = 0.03
    surfaces = []
    if y_lo - (-w / 2) > 0.25:
        surfaces.append(Surface(f"{name}/left", "kitchen counter", body.name,
                                Rect(-d / 2 + m, -w / 2 + m, d / 2 - m, y_lo - m), h, 1.0, (f"{name}/top_left",)))
    if w / 2 - y_hi > 0.25:
        surfaces.append(Surface(f"{name}/right", "kitchen counter", body.name,
                                Rect(-d / 2 + m, y_hi + m, d / 2 - m, w / 2 - m), h, 1.0, (f"{name}/top_right",)))
    sink = Volume(f"{name}/sink", "sink", body.name, (x_lo + 0.01, y_lo + 0.01, basin_floor + 0.02),
                  (x_hi - 0.01, y_hi - 0.01, h))
    return Built(surfaces=tuple(surfaces), volumes=(sink,))


def build_person(body, name, size) -> Built:
    """A standing mannequin with its right arm held out, palm up and cupped, at about 0.8 m
    (offering or receiving at the height of a table top, within the robot's top-down reach).

    The hand is a palm plate with low finger and thumb rims, so an object handed over
    rests in it and an object placed in it can be taken.
    """
    _, _, h = size
    scale = h / 1.7
    st = _style(CLOTH)
    skin = _style(SKIN)
    hip = 0.9 * scale
    for side in (-1, 1):
        add_capsule(body, f"{name}/leg{side:+d}", 0.065 * scale, (hip - 0.08) / 2,
                    (0, side * 0.1 * scale, hip / 2 + 0.02), _style((0.2, 0.22, 0.3, 1)))
    add_capsule(body, f"{name}/torso", 0.16 * scale, 0.2 * scale, (0, 0, hip + 0.3 * scale), st)
    add_sphere(body, f"{name}/head", 0.11 * scale, (0, 0, h - 0.11 * scale), skin)
    shoulder_z = hip + 0.5 * scale
    add_capsule(body, f"{name}/left_arm", 0.045 * scale, 0.28 * scale, (0, 0.22 * scale, shoulder_z - 0.28 * scale),
                st)
    # Right arm: upper arm down and slightly forward, forearm straight out in front.
    hand_z = 0.8 * scale
    upper_top = (0.0, -0.22 * scale, shoulder_z)
    elbow = (0.12 * scale, -0.22 * scale, hand_z + 0.02)
    _segment(body, f"{name}/upper_arm", upper_top, elbow, 0.045 * scale, st)
    wrist = (0.42 * scale, -0.22 * scale, hand_z + 0.02)
    _segment(body, f"{name}/forearm", elbow, wrist, 0.04 * scale, skin)
    palm_c = (wrist[0] + 0.1, wrist[1], hand_z)
    add_box(body, f"{name}/palm", (0.075, 0.065, 0.008), palm_c, skin)
    add_box(body, f"{name}/fingers", (0.008, 0.065, 0.02), (palm_c[0] + 0.083, palm_c[1], hand_z + 0.012), skin)
    add_box(body, f"{name}/thumb", (0.06, 0.008, 0.015), (palm_c[0], palm_c[1] + 0.073, hand_z + 0.007), skin)
    add_box(body, f"{name}/heel", (0.06, 0.008, 0.012), (palm_c[0], palm_c[1] - 0.073, hand_z + 0.004), skin)
    add_box(body, f"{name}/wrist_pad", (0.01, 0.04, 0.01), (palm_c[0] - 0.085, palm_c[1], hand_z + 0.002), skin)
    add_site(body, f"{name}/hand", (palm_c[0], palm_c[1], hand_z + 0.008))
    hand = Surface(f"{name}/hand", "human", body.name,
                   Rect(palm_c[0] - 0.065, palm_c[1] - 0.06, palm_c[0] + 0.07, palm_c[1] + 0.06),
                   hand_z + 0.008, 0.5,
                   (f"{name}/palm", f"{name}/fingers", f"{name}/thumb", f"{name}/heel", f"{name}/wrist_pad"))
    return Built(surfaces=(hand,))


def _segment(body, name: str, a, b, radius: float, style: GeomStyle) -> None:
    """A capsule from point a to point b."""
    pa, pb = np.asarray(a, float), np.asarray(b, float)
    mid = (pa + pb) / 2
    axis = pb - pa
    length = float(np.linalg.norm(axis))
    z = np.array([0.0, 0.0, 1.0])
    u = axis / length
    v = np.cross(z, u)
    s = np.linalg.norm(v)
    if s < 1e-9:
        quat = [1.0, 0.0, 0.0, 0.0]
    else:
        angle = math.atan2(s, float(np.dot(z, u)))
        v = v / s
        quat = [math.cos(angle / 2), *(math.sin(angle / 2) * v)]
    add_capsule(body, name, radius, length / 2, tuple(mid), style, quat=quat)


FURNITURE_KINDS: dict[str, FurnitureKind] = {k.kind: k for k in (
    FurnitureKind("kitchen_counter", "kitchen counter", (0.6, 0.65), (1.7, 2.3), (0.88, 0.92), "wall", 0.9,
                  build_kitchen_counter),
    FurnitureKind("fridge", "fridge", (0.68, 0.72), (0.7, 0.78), (1.75, 1.85), "wall", 1.3, build_fridge,
                  handle_clearance=0.9, hinge_clearance=0.35),
    FurnitureKind("cabinet", "cabinet", (0.42, 0.48), (0.55, 0.7), (0.85, 0.95), "wall", 1.2, build_cabinet,
                  handle_clearance=0.9, hinge_clearance=0.35),
    FurnitureKind("dining_table", "table", (0.8, 0.95), (1.2, 1.5), (0.73, 0.77), "free", 0.8, build_table),
    FurnitureKind("chair", "chair", (0.42, 0.46), (0.42, 0.46), (0.85, 0.95), "free", 0.0, build_chair),
    FurnitureKind("sofa", "sofa", (0.85, 0.9), (1.8, 2.1), (0.8, 0.9), "wall", 0.5, build_sofa),
    FurnitureKind("coffee_table", "coffee table", (0.5, 0.6), (0.9, 1.1), (0.42, 0.47), "free", 0.7,
                  build_coffee_table),
    FurnitureKind("shelf", "shelf", (0.34, 0.38), (0.8, 1.0), (1.3, 1.45), "wall", 0.9, build_shelf),
    FurnitureKind("desk", "desk", (0.6, 0.65), (1.1, 1.3), (0.73, 0.77), "wall", 0.9, build_desk),
    FurnitureKind("nightstand", "nightstand", (0.38, 0.42), (0.4, 0.46), (0.52, 0.58), "wall", 0.8,
                  build_nightstand),
    FurnitureKind("chest_of_drawers", "chest of drawers", (0.45, 0.48), (0.75, 0.85), (0.78, 0.84), "wall", 1.0,
                  build_chest_of_drawers),
    FurnitureKind("bed", "bed", (1.95, 2.05), (1.3, 1.5), (0.5, 0.55), "wall", 0.6, build_bed),
    # The footprint spans the outstretched arm too (the hand reaches 0.6 m in front of the body).
    FurnitureKind("person", "human", (1.3, 1.3), (0.5, 0.5), (1.65, 1.8), "free", 0.6, build_person),
)}

# Which furniture each room holds, in placement order (big wall pieces first).
ROOM_FURNITURE: dict[str, tuple[str, ...]] = {
    "kitchen": ("kitchen_counter", "fridge", "cabinet", "dining_table", "chair"),
    "living room": ("sofa", "shelf", "coffee_table", "person"),
    "bedroom": ("bed", "chest_of_drawers", "desk", "nightstand"),
}
