"""Movable objects: the task objects and the seen / unseen distractor libraries.

Each builder adds geoms to a free body whose origin is the centre of the
object's base (z = 0 is where it touches the surface), and returns the
object's footprint radius, height, mass and, for containers, its inside.
Hollow things (cup, mug, bowl, basket, pot) are rings of boxes on a base, so
candies poured into them and lemons dropped into them stay physically inside.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco

from worlds import contacts
from worlds.apartment.parts import (
    GeomStyle,
    add_box,
    add_capsule,
    add_cylinder,
    add_ellipsoid,
    add_sphere,
)


@dataclass(frozen=True)
class Shape:
    """What a builder made: footprint radius, height, total mass, and the inner box of a container
    as (lo, hi) in the object's frame (None for solid objects)."""

    radius: float
    height: float
    mass: float
    inside: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


ObjectBuilder = Callable[[mujoco.MjsBody, str], Shape]


def object_style(rgba) -> GeomStyle:
    return GeomStyle(rgba=rgba, contype=contacts.OBJECT, conaffinity=contacts.OBJECT_HITS,
                     friction=(1.0, 0.01, 0.001), condim=4)


def round_style(rgba) -> GeomStyle:
    """For fruit: rolling friction (condim 6), as a real apple's uneven skin stops it rolling."""
    return GeomStyle(rgba=rgba, contype=contacts.OBJECT, conaffinity=contacts.OBJECT_HITS,
                     friction=(1.0, 0.01, 0.003), condim=6)


def _ring(body, name: str, radius: float, wall: float, z0: float, height: float, style: GeomStyle,
          mass: float, segments: int = 12, flare: float = 0.0) -> None:
    """A hollow cylinder (or a cone when flare > 0: the rim radius grows by flare) of box segments."""
    seg_mass = mass / segments
    half_len = (radius + flare / 2) * math.tan(math.pi / segments) + wall / 2
    tilt = math.atan2(flare, height)
    for i in range(segments):
        a = 2 * math.pi * i / segments
        r = radius + flare / 2
        quat_yaw = [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]
        # Tilted about the segment's tangent so that its top leans outward (the rim is wider).
        quat_tilt = [math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0]
        quat = _qmul(quat_yaw, quat_tilt)
        add_box(body, f"{name}/wall{i}", (wall / 2, half_len, height / (2 * math.cos(tilt))),
                (r * math.cos(a), r * math.sin(a), z0 + height / 2), style, quat=quat, mass=seg_mass)


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw]


def build_bottle(body, name) -> Shape:
    """A 6 cm wide, 24 cm tall water bottle (body plus neck and cap)."""
    st = object_style((0.35, 0.65, 0.9, 1.0))
    add_cylinder(body, f"{name}/body", 0.03, 0.095, (0, 0, 0.095), st, mass=0.26)
    add_cylinder(body, f"{name}/neck", 0.015, 0.02, (0, 0, 0.21), st, mass=0.02)
    add_cylinder(body, f"{name}/cap", 0.016, 0.008, (0, 0, 0.238), st, rgba=(0.1, 0.3, 0.8, 1), mass=0.01)
    return Shape(0.03, 0.246, 0.29)


def _cup_like(body, name, radius: float, height: float, rgba, mass: float) -> Shape:
    st = object_style(rgba)
    wall = 0.005
    add_cylinder(body, f"{name}/base", radius, 0.004, (0, 0, 0.004), st, mass=mass * 0.35)
    _ring(body, name, radius - wall / 2, wall, 0.008, height - 0.008, st, mass * 0.65)
    inner = radius - wall
    return Shape(radius, height, mass, ((-inner, -inner, 0.008), (inner, inner, height)))


def build_cup(body, name) -> Shape:
    return _cup_like(body, name, 0.04, 0.10, (0.95, 0.95, 0.95, 1.0), 0.12)


def build_mug(body, name) -> Shape:
    shape = _cup_like(body, name, 0.042, 0.095, (0.8, 0.25, 0.2, 1.0), 0.25)
    st = object_style((0.8, 0.25, 0.2, 1.0))
    add_box(body, f"{name}/handle_top", (0.02, 0.006, 0.006), (0.058, 0, 0.078), st, mass=0.01)
    add_box(body, f"{name}/handle_bottom", (0.02, 0.006, 0.006), (0.058, 0, 0.022), st, mass=0.01)
    add_box(body, f"{name}/handle_side", (0.006, 0.006, 0.034), (0.074, 0, 0.05), st, mass=0.01)
    return Shape(0.08, shape.height, 0.28, shape.inside)


def build_bowl(body, name) -> Shape:
    """A flared bowl, 17 cm across the rim, 6 cm deep."""
    st = object_style((0.95, 0.85, 0.55, 1.0))
    add_cylinder(body, f"{name}/base", 0.055, 0.005, (0, 0, 0.005), st, mass=0.1)
    _ring(body, name, 0.055, 0.006, 0.01, 0.05, st, 0.15, segments=16, flare=0.03)
    return Shape(0.087, 0.06, 0.25, ((-0.055, -0.055, 0.01), (0.055, 0.055, 0.07)))


def build_basket(body, name) -> Shape:
    """An open wicker-like box, 26 x 20 x 11 cm."""
    st = object_style((0.7, 0.55, 0.3, 1.0))
    lx, ly, h, t = 0.13, 0.10, 0.11, 0.006
    add_box(body, f"{name}/base", (lx, ly, t / 2), (0, 0, t / 2), st, mass=0.1)
    wall_h = (h - t) / 2
    wz = t + wall_h
    add_box(body, f"{name}/wall_x+", (t / 2, ly, wall_h), (lx - t / 2, 0, wz), st, mass=0.05)
    add_box(body, f"{name}/wall_x-", (t / 2, ly, wall_h), (-lx + t / 2, 0, wz), st, mass=0.05)
    add_box(body, f"{name}/wall_y+", (lx - t, t / 2, wall_h), (0, ly - t / 2, wz), st, mass=0.05)
    add_box(body, f"{name}/wall_y-", (lx - t, t / 2, wall_h), (0, -ly + t / 2, wz), st, mass=0.05)
    return Shape(math.hypot(lx, ly), h, 0.3, ((-lx + t, -ly + t, t), (lx - t, ly - t, h + 0.02)))


def build_pot(body, name) -> Shape:
    """A cooking pot with two side handles: a pour target on the counter."""
    st = object_style((0.3, 0.3, 0.32, 1.0))
    add_cylinder(body, f"{name}/base", 0.1, 0.005, (0, 0, 0.005), st, mass=0.4)
    _ring(body, name, 0.097, 0.006, 0.01, 0.11, st, 0.5, segments=16)
    for side in (-1, 1):
        add_box(body, f"{name}/handle{side:+d}", (0.025, 0.02, 0.006), (side * 0.12, 0, 0.11), st, mass=0.05)
    return Shape(0.145, 0.12, 1.0, ((-0.09, -0.09, 0.01), (0.09, 0.09, 0.13)))


def build_lemon(body, name) -> Shape:
    """A 4 cm lemon; a small flat patch underneath and rolling friction let it rest."""
    st = round_style((0.97, 0.87, 0.2, 1.0))
    add_sphere(body, f"{name}/fruit", 0.02, (0, 0, 0.02), st, mass=0.08)
    add_cylinder(body, f"{name}/rest", 0.008, 0.001, (0, 0, 0.001), st, mass=0.001)
    return Shape(0.02, 0.04, 0.08)


def build_apple(body, name) -> Shape:
    st = round_style((0.8, 0.1, 0.1, 1.0))
    add_sphere(body, f"{name}/fruit", 0.035, (0, 0, 0.035), st, mass=0.15)
    add_cylinder(body, f"{name}/rest", 0.012, 0.001, (0, 0, 0.001), st, mass=0.001)
    return Shape(0.035, 0.07, 0.15)


def build_sponge(body, name) -> Shape:
    add_box(body, f"{name}/foam", (0.05, 0.033, 0.015), (0, 0, 0.015), object_style((0.95, 0.8, 0.2, 1.0)),
            mass=0.03)
    add_box(body, f"{name}/scrub", (0.05, 0.033, 0.004), (0, 0, 0.034), object_style((0.2, 0.6, 0.3, 1.0)),
            mass=0.005)
    return Shape(0.06, 0.038, 0.035)


def build_plate(body, name) -> Shape:
    add_cylinder(body, f"{name}/disc", 0.11, 0.008, (0, 0, 0.008), object_style((0.97, 0.97, 0.97, 1.0)),
                 mass=0.3)
    return Shape(0.11, 0.016, 0.3)


def build_spoon(body, name) -> Shape:
    st = object_style((0.8, 0.8, 0.82, 1.0))
    add_box(body, f"{name}/handle", (0.06, 0.008, 0.004), (-0.03, 0, 0.004), st, mass=0.02)
    add_ellipsoid(body, f"{name}/bowl", (0.03, 0.018, 0.006), (0.055, 0, 0.006), st, mass=0.01)
    return Shape(0.09, 0.012, 0.03)


def build_cup_of_candies(body, name) -> Shape:
    """A cup for the pour skill; the candies are separate bodies added by the scene builder."""
    return _cup_like(body, name, 0.04, 0.09, (0.5, 0.8, 0.95, 1.0), 0.12)


CANDY_RADIUS = 0.008
CANDY_COUNT = 12


def candy_offsets() -> list[tuple[float, float, float]]:
    """Where the candies start inside the cup: two layers of six on a 1.8 cm ring."""
    out = []
    for layer in range(2):
        for i in range(6):
            a = 2 * math.pi * i / 6 + layer * math.pi / 6
            out.append((0.018 * math.cos(a), 0.018 * math.sin(a), 0.018 + layer * 0.02))
    return out


def build_candy(body, name, rgba) -> Shape:
    add_sphere(body, f"{name}/ball", CANDY_RADIUS, (0, 0, 0), object_style(rgba), mass=0.003)
    return Shape(CANDY_RADIUS, 2 * CANDY_RADIUS, 0.003)


# ---- distractors ---------------------------------------------------------------------------------

def build_book(body, name) -> Shape:
    add_box(body, f"{name}/cover", (0.075, 0.11, 0.015), (0, 0, 0.015), object_style((0.2, 0.3, 0.6, 1)), mass=0.3)
    return Shape(0.133, 0.03, 0.3)


def build_remote(body, name) -> Shape:
    add_box(body, f"{name}/case", (0.025, 0.085, 0.01), (0, 0, 0.01), object_style((0.1, 0.1, 0.1, 1)), mass=0.1)
    return Shape(0.089, 0.02, 0.1)


def build_phone(body, name) -> Shape:
    add_box(body, f"{name}/case", (0.036, 0.075, 0.004), (0, 0, 0.004), object_style((0.15, 0.15, 0.2, 1)),
            mass=0.17)
    return Shape(0.083, 0.008, 0.17)


def build_keys(body, name) -> Shape:
    st = object_style((0.85, 0.75, 0.3, 1))
    add_cylinder(body, f"{name}/ring", 0.015, 0.002, (0, 0, 0.002), st, mass=0.01)
    add_box(body, f"{name}/key1", (0.03, 0.008, 0.002), (0.04, 0, 0.002), st, mass=0.01)
    add_box(body, f"{name}/key2", (0.008, 0.028, 0.002), (0, 0.038, 0.002), st, mass=0.01)
    return Shape(0.07, 0.004, 0.03)


def build_toy(body, name) -> Shape:
    """A rubber duck."""
    st = object_style((1.0, 0.85, 0.1, 1))
    add_ellipsoid(body, f"{name}/body", (0.045, 0.035, 0.03), (0, 0, 0.03), st, mass=0.04)
    add_cylinder(body, f"{name}/rest", 0.02, 0.002, (0, 0, 0.002), st, mass=0.002)
    add_sphere(body, f"{name}/head", 0.022, (0.028, 0, 0.07), st, mass=0.01)
    add_ellipsoid(body, f"{name}/beak", (0.012, 0.01, 0.005), (0.052, 0, 0.068), object_style((1, 0.5, 0.1, 1)),
                  mass=0.002)
    return Shape(0.065, 0.092, 0.052)


def build_banana(body, name) -> Shape:
    st = object_style((0.95, 0.85, 0.3, 1))
    a = 0.35
    for side in (-1, 1):
        q = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]
        qz = [math.cos(side * a / 2), 0.0, 0.0, math.sin(side * a / 2)]
        add_capsule(body, f"{name}/half{side:+d}", 0.018, 0.045, (side * 0.045, 0.015 * math.cos(a), 0.018), st,
                    quat=_qmul(qz, q), mass=0.06)
    return Shape(0.11, 0.036, 0.12)


def build_brush(body, name) -> Shape:
    st = object_style((0.5, 0.3, 0.2, 1))
    add_box(body, f"{name}/head", (0.05, 0.03, 0.015), (0.04, 0, 0.015), st, mass=0.05)
    add_box(body, f"{name}/bristles", (0.048, 0.028, 0.006), (0.04, 0, 0.036), object_style((0.9, 0.9, 0.85, 1)),
            mass=0.01)
    add_box(body, f"{name}/grip", (0.05, 0.012, 0.01), (-0.06, 0, 0.012), st, mass=0.03)
    return Shape(0.11, 0.042, 0.09)


def build_towel(body, name) -> Shape:
    add_box(body, f"{name}/cloth", (0.1, 0.15, 0.012), (0, 0, 0.012), object_style((0.85, 0.3, 0.4, 1)), mass=0.15)
    return Shape(0.18, 0.024, 0.15)


def build_soda_can(body, name) -> Shape:
    add_cylinder(body, f"{name}/can", 0.033, 0.061, (0, 0, 0.061), object_style((0.8, 0.05, 0.05, 1)), mass=0.35)
    return Shape(0.033, 0.122, 0.35)


def build_candle(body, name) -> Shape:
    add_cylinder(body, f"{name}/wax", 0.035, 0.05, (0, 0, 0.05), object_style((0.96, 0.93, 0.85, 1)), mass=0.3)
    return Shape(0.035, 0.1, 0.3)


def build_vase(body, name) -> Shape:
    st = object_style((0.3, 0.5, 0.55, 1))
    add_cylinder(body, f"{name}/belly", 0.05, 0.07, (0, 0, 0.07), st, mass=0.4)
    add_cylinder(body, f"{name}/neck", 0.03, 0.04, (0, 0, 0.18), st, mass=0.1)
    return Shape(0.05, 0.22, 0.5)


def build_tissue_box(body, name) -> Shape:
    add_box(body, f"{name}/box", (0.06, 0.12, 0.05), (0, 0, 0.05), object_style((0.6, 0.75, 0.9, 1)), mass=0.15)
    return Shape(0.134, 0.1, 0.15)


def build_shoe(body, name) -> Shape:
    st = object_style((0.35, 0.2, 0.12, 1))
    add_box(body, f"{name}/sole", (0.14, 0.045, 0.015), (0, 0, 0.015), st, mass=0.2)
    add_box(body, f"{name}/upper", (0.08, 0.042, 0.035), (-0.05, 0, 0.065), st, mass=0.15)
    return Shape(0.147, 0.1, 0.35)


def build_stapler(body, name) -> Shape:
    st = object_style((0.2, 0.2, 0.25, 1))
    add_box(body, f"{name}/base", (0.075, 0.02, 0.008), (0, 0, 0.008), st, mass=0.1)
    add_box(body, f"{name}/arm", (0.07, 0.018, 0.012), (0.003, 0, 0.03), object_style((0.7, 0.1, 0.1, 1)), mass=0.1)
    return Shape(0.078, 0.042, 0.2)


def build_glasses_case(body, name) -> Shape:
    q = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    add_capsule(body, f"{name}/case", 0.022, 0.055, (0, 0, 0.022), object_style((0.1, 0.4, 0.3, 1)), quat=q,
                mass=0.08)
    return Shape(0.08, 0.044, 0.08)


def build_salt_shaker(body, name) -> Shape:
    st = object_style((0.95, 0.95, 0.95, 1))
    add_cylinder(body, f"{name}/body", 0.022, 0.035, (0, 0, 0.035), st, mass=0.08)
    add_sphere(body, f"{name}/top", 0.021, (0, 0, 0.072), object_style((0.7, 0.7, 0.72, 1)), mass=0.02)
    return Shape(0.022, 0.093, 0.1)


@dataclass(frozen=True)
class ObjectKind:
    """A movable object kind: its category (vocabulary name), builder, and the surface categories
    it may be placed on."""

    category: str
    build: ObjectBuilder
    surfaces: tuple[str, ...]


_TABLES = ("table", "kitchen counter", "coffee table")
_ANY = ("table", "kitchen counter", "coffee table", "desk", "nightstand", "shelf")

TARGET_OBJECTS: dict[str, ObjectKind] = {k.category: k for k in (
    ObjectKind("bottle", build_bottle, ("kitchen counter", "table", "coffee table", "desk")),
    ObjectKind("cup", build_cup, _TABLES + ("desk",)),
    ObjectKind("mug", build_mug, _TABLES + ("desk", "shelf")),
    ObjectKind("bowl", build_bowl, _TABLES),
    ObjectKind("basket", build_basket, _TABLES),
    ObjectKind("lemon", build_lemon, _TABLES),
    ObjectKind("apple", build_apple, _ANY),
    ObjectKind("sponge", build_sponge, ("kitchen counter", "table")),
    ObjectKind("plate", build_plate, ("table", "kitchen counter")),
    ObjectKind("spoon", build_spoon, ("table", "kitchen counter")),
    ObjectKind("pot", build_pot, ("kitchen counter",)),
    ObjectKind("cup of candies", build_cup_of_candies, _TABLES),
)}

SEEN_DISTRACTORS: dict[str, ObjectKind] = {k.category: k for k in (
    ObjectKind("book", build_book, _ANY + ("sofa",)),
    ObjectKind("remote", build_remote, _ANY + ("sofa",)),
    ObjectKind("phone", build_phone, _ANY + ("sofa",)),
    ObjectKind("keys", build_keys, _ANY),
    ObjectKind("toy", build_toy, _ANY + ("sofa",)),
    ObjectKind("banana", build_banana, _TABLES),
    ObjectKind("brush", build_brush, _TABLES),
    ObjectKind("towel", build_towel, _ANY + ("sofa",)),
)}

UNSEEN_DISTRACTORS: dict[str, ObjectKind] = {k.category: k for k in (
    ObjectKind("soda can", build_soda_can, _ANY),
    ObjectKind("candle", build_candle, _ANY),
    ObjectKind("vase", build_vase, _ANY),
    ObjectKind("tissue box", build_tissue_box, _ANY),
    ObjectKind("shoe", build_shoe, ("shelf",)),
    ObjectKind("stapler", build_stapler, _ANY),
    ObjectKind("glasses case", build_glasses_case, _ANY + ("sofa",)),
    ObjectKind("salt shaker", build_salt_shaker, _TABLES),
)}

CANDY_COLOURS = ((0.9, 0.2, 0.3, 1), (0.2, 0.7, 0.3, 1), (0.95, 0.75, 0.1, 1), (0.3, 0.4, 0.9, 1))
