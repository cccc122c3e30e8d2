"""The procedural apartment: rooms, furniture, objects and the robot's start, all from one seed.

Task: none (this is the stage every task and skill plays on).

Randomizations (one `numpy.random.Generator` seeded by ``seed``):
  - layout: room order, room widths and depth, doorway positions (`layout.sample_layout`);
  - furniture: which wall each piece stands against, where along it, its size within
    its kind's ranges; free-standing pieces (dining table, chair, coffee table, person)
    anywhere their region allows; every piece keeps floor free in front of it;
  - objects: every task object (bottle, cup, mug, bowl, basket with a lemon in it,
    apple, sponge, plate, spoon, pot, a cup of candies) on a surface its kind allows,
    sometimes one of them in the person's hand, plus 4-6 distractors;
  - stains: one on a surface of each wipe-target category, clear of the objects
    (`stains`, from a stream of its own);
  - the robot's start: a free, reachable floor pose in any room, any heading.

Splits (as the SLAP paper's two test conditions; `SplitRanges` holds the numbers):
  - ``seen``: furniture offsets along walls and object positions on surfaces within the
    training ranges, object headings within +-30 deg, distractors from the seen library;
  - ``unseen``: the same kinds of furniture, but offsets and object positions outside the
    training ranges, any heading, and distractors from the unseen library.

Every layout is checked for reachability: the robot's start and a standoff spot in
front of every piece of furniture lie in one connected free region of the floor,
for a robot of radius `ROBOT_RADIUS`. A layout that fails is redrawn.

One module of some 570 lines: furniture, objects and the start pose are drawn from one generator
in one order, which every seeded apartment (and so every recorded episode) depends on; here that
order reads top to bottom. The pieces it builds with live beside it (`layout`, `furniture`,
`objects`, `stains`, `parts`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import mujoco
import numpy as np
from scipy import ndimage

from worlds import contacts
from worlds.apartment import furniture as fur
from worlds.apartment.geometry import Pose2D, Rect, footprint_rect
from worlds.apartment.layout import SIDE_YAW, Layout, sample_layout
from worlds.apartment.objects import (
    CANDY_COLOURS,
    SEEN_DISTRACTORS,
    TARGET_OBJECTS,
    UNSEEN_DISTRACTORS,
    ObjectKind,
    build_candy,
    candy_offsets,
)
from worlds.apartment.parts import FurnitureInfo, GeomStyle, ObjectInfo, Stain, Surface, Volume, add_box
from worlds.apartment.stains import STAIN_STREAM, add_stains, plan_stains
from worlds.geometry import wrap_angle, yaw_to_quat

SPLITS = ("seen", "unseen")
# Clearance kept around the robot's start and along corridors: enough for it to turn in place.
ROBOT_RADIUS = 0.4
GRID_CELL = 0.05
PERSON_HOLDS = ("apple", "sponge", "cup")


@dataclass(frozen=True)
class SplitRanges:
    """The training ranges that separate ``seen`` from ``unseen``.

    ``offset_band``: where along its free wall span (0..1) a wall piece may stand in the seen
    split; unseen draws outside it (free-standing pieces stand anywhere in both).
    ``position_band``: where on a surface (0..1 per axis of the usable area) a target object
    may stand when seen; unseen draws with at least one axis outside it.
    ``seen_yaw``: largest object heading (rad) relative to its furniture when seen.
    """

    offset_band: tuple[float, float] = (0.25, 0.75)
    position_band: tuple[float, float] = (0.2, 0.8)
    seen_yaw: float = math.radians(30)


@dataclass(frozen=True)
class ApartmentInfo:
    """Static description of a generated apartment (no live state)."""

    seed: int
    split: str
    layout: Layout
    furniture: tuple[FurnitureInfo, ...]
    objects: tuple[ObjectInfo, ...]
    robot_start: Pose2D
    floor_geom: str = "floor"
    wall_geoms: tuple[str, ...] = ()
    stains: tuple[Stain, ...] = ()


def _sample_band(rng: np.random.Generator, band: tuple[float, float], inside: bool) -> float:
    """A number in [0, 1]: within ``band`` when ``inside``, else in the part of [0, 1] outside it."""
    lo, hi = band
    if inside:
        return float(rng.uniform(lo, hi))
    left, right = lo, 1.0 - hi
    u = float(rng.uniform(0.0, left + right))
    return u if u < left else hi + (u - left)


@dataclass
class _Placer:
    """Mutable bookkeeping while one apartment is drawn."""

    rng: np.random.Generator
    split: str
    layout: Layout
    ranges: SplitRanges
    footprints: list[Rect] = field(default_factory=list)
    fronts: list[Rect] = field(default_factory=list)

    @property
    def seen(self) -> bool:
        return self.split == "seen"

    def blocked(self, rect: Rect, front: Rect | None) -> bool:
        if any(rect.overlaps(r.expanded(0.05)) for r in self.footprints):
            return True
        if any(rect.overlaps(f) for f in self.fronts):
            return True
        if front is not None and any(front.overlaps(r) for r in self.footprints):
            return True
        keep_clear = [d.keep_clear() for d in self.layout.doorways]
        return any(rect.overlaps(k) or (front is not None and front.overlaps(k)) for k in keep_clear)

    def commit(self, rect: Rect, front: Rect | None) -> None:
        self.footprints.append(rect)
        if front is not None:
            self.fronts.append(front)


def _front_zone(pose: Pose2D, depth: float, width: float, kind: fur.FurnitureKind) -> Rect | None:
    """The floor kept free in front of a piece: ``front_clearance`` deep, as wide as the piece and
    ``handle_clearance`` wider on its doors' handle side (+y in the piece's frame), where the robot
    stands to pull a hinged door along its arc, and ``hinge_clearance`` on the other side, where it
    stands to push the open door shut."""
    if kind.front_clearance <= 0:
        return None
    centre = pose.transform(depth / 2 + kind.front_clearance / 2,
                            (kind.handle_clearance - kind.hinge_clearance) / 2)
    return footprint_rect(Pose2D(centre[0], centre[1], pose.yaw), kind.front_clearance,
                          width + kind.handle_clearance + kind.hinge_clearance)


def _wall_pose(room: Rect, side: str, depth: float, width: float, s: float) -> Pose2D | None:
    """Pose of a piece standing with its back against ``side`` of ``room``, at fraction s along it."""
    gap = 0.01
    if side in ("west", "east"):
        span = room.depth - width
        if span < 0:
            return None
        y = room.y0 + width / 2 + s * span
        x = room.x0 + depth / 2 + gap if side == "west" else room.x1 - depth / 2 - gap
    else:
        span = room.width - width
        if span < 0:
            return None
        x = room.x0 + width / 2 + s * span
        y = room.y0 + depth / 2 + gap if side == "south" else room.y1 - depth / 2 - gap
    return Pose2D(x, y, SIDE_YAW[side])


def _place_wall_piece(p: _Placer, room: Rect, kind: fur.FurnitureKind, size) -> Pose2D | None:
    depth, width, _ = size
    for side in p.rng.permutation(list(SIDE_YAW)):
        for _ in range(15):
            pose = _wall_pose(room, str(side), depth, width, _sample_band(p.rng, p.ranges.offset_band, p.seen))
            if pose is None:
                break
            rect = footprint_rect(pose, depth, width)
            front = _front_zone(pose, depth, width, kind)
            if not room.contains_rect(rect) or (front and not room.contains_rect(front)):
                continue
            if not p.blocked(rect, front):
                p.commit(rect, front)
                return pose
    return None


def _place_free_piece(p: _Placer, region: Rect, kind: fur.FurnitureKind, size,
                      yaw: float | None = None) -> Pose2D | None:
    """Anywhere in the region (uniformly: the split bands apply to wall pieces and objects)."""
    depth, width, _ = size
    half = max(depth, width) / 2 + 0.05
    if region.width < 2 * half or region.depth < 2 * half:
        return None
    for _ in range(100):
        heading = float(p.rng.choice(list(SIDE_YAW.values()))) if yaw is None else yaw
        pose = Pose2D(float(p.rng.uniform(region.x0 + half, region.x1 - half)),
                      float(p.rng.uniform(region.y0 + half, region.y1 - half)), heading)
        rect = footprint_rect(pose, depth, width)
        front = _front_zone(pose, depth, width, kind)
        if not region.contains_rect(rect) or (front and not region.contains_rect(front)):
            continue
        if not p.blocked(rect, front):
            p.commit(rect, front)
            return pose
    return None


def _place_coffee_table(p: _Placer, room: Rect, sofa: FurnitureInfo, size) -> Pose2D | None:
    """In front of the sofa, facing the same way (the robot works it from the far side)."""
    depth, width, _ = size
    kind = fur.FURNITURE_KINDS["coffee_table"]
    keep_clear = [d.keep_clear() for d in p.layout.doorways]
    for _ in range(40):
        gap = float(p.rng.uniform(0.45, 0.6))
        shift = float(p.rng.uniform(-0.2, 0.2))
        cx, cy = sofa.pose.transform(sofa.size[0] / 2 + gap + depth / 2, shift)
        pose = Pose2D(cx, cy, sofa.pose.yaw)
        rect = footprint_rect(pose, depth, width)
        front = _front_zone(pose, depth, width, kind)
        if not room.contains_rect(rect) or not room.contains_rect(front):
            continue
        if any(rect.overlaps(r.expanded(0.05)) or front.overlaps(r) for r in p.footprints):
            continue
        if any(rect.overlaps(k) or front.overlaps(k) for k in keep_clear):
            continue
        p.commit(rect, front)
        return pose
    return None


class _Rejected(Exception):
    """This draw of the apartment could not be completed; draw again."""


def _sample_furniture(p: _Placer) -> list[tuple[str, fur.FurnitureKind, str, Pose2D, tuple]]:
    placed: list[tuple[str, fur.FurnitureKind, str, Pose2D, tuple]] = []
    for room in p.layout.rooms:
        interior = room.interior
        sofa_info = None
        for kind_name in fur.ROOM_FURNITURE[room.name]:
            kind = fur.FURNITURE_KINDS[kind_name]
            size = kind.sample_size(p.rng)
            if kind_name == "coffee_table":
                if sofa_info is None:
                    raise _Rejected
                pose = _place_coffee_table(p, interior, sofa_info, size)
            elif kind.placement == "wall":
                pose = _place_wall_piece(p, interior, kind, size)
            elif kind_name == "chair":
                pose = _place_free_piece(p, interior, kind, size, yaw=float(p.rng.uniform(-math.pi, math.pi)))
            else:
                pose = _place_free_piece(p, interior, kind, size)
            if pose is None:
                raise _Rejected
            name = kind_name
            placed.append((name, kind, room.name, pose, size))
            if kind_name == "sofa":
                sofa_info = FurnitureInfo(name, kind.category, room.name, pose, size, name)
    return placed


def rasterize(layout: Layout, rects: list[Rect], cell: float = GRID_CELL) -> np.ndarray:
    """Boolean grid (True = blocked) over ``layout.bounds``: the walls and the given footprints.

    Index [i, j] covers x in bounds.x0 + [i, i+1) * cell, likewise y.
    """
    b = layout.bounds
    nx = int(math.ceil(b.width / cell))
    ny = int(math.ceil(b.depth / cell))
    grid = np.zeros((nx, ny), dtype=bool)
    for r in [w.footprint for w in layout.walls] + rects:
        i0 = max(0, int((r.x0 - b.x0) / cell))
        i1 = min(nx, int(math.ceil((r.x1 - b.x0) / cell)))
        j0 = max(0, int((r.y0 - b.y0) / cell))
        j1 = min(ny, int(math.ceil((r.y1 - b.y0) / cell)))
        grid[i0:i1, j0:j1] = True
    return grid


def furniture_occupancy(apartment: ApartmentInfo, cell: float = GRID_CELL) -> np.ndarray:
    """The apartment's walls and furniture footprints on a grid over its bounds (see `rasterize`)."""
    rects = [footprint_rect(f.pose, f.size[0], f.size[1]) for f in apartment.furniture]
    return rasterize(apartment.layout, rects, cell)


def _occupancy(layout: Layout, rects: list[Rect]) -> tuple[np.ndarray, Rect]:
    """Blocked cells with obstacles inflated by the robot radius."""
    k = int(math.ceil(ROBOT_RADIUS / GRID_CELL))
    yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
    disk = xx ** 2 + yy ** 2 <= k ** 2
    return ndimage.binary_dilation(rasterize(layout, rects), structure=disk), layout.bounds


def _cell(b: Rect, x: float, y: float) -> tuple[int, int]:
    return int((x - b.x0) / GRID_CELL), int((y - b.y0) / GRID_CELL)


def _standoff_points(pose: Pose2D, size) -> list[tuple[float, float]]:
    """Spots in front of a piece from which the robot could work it; one must be reachable."""
    depth, width, _ = size
    return [pose.transform(depth / 2 + dist, t * width / 2)
            for dist in (0.45, 0.7, 0.9) for t in (0.0, -0.4, 0.4, -0.8, 0.8)]


def _check_reachable(layout: Layout, placed, rng: np.random.Generator) -> Pose2D:
    """Pick a robot start in the free space; every piece must be reachable from it."""
    blocked, b = _occupancy(layout, [footprint_rect(pose, size[0], size[1]) for _, _, _, pose, size in placed])
    labels, _ = ndimage.label(~blocked)
    targets = []
    for _, kind, _, pose, size in placed:
        if kind.kind == "chair":
            continue
        cells = [_cell(b, *pt) for pt in _standoff_points(pose, size)]
        ids = {labels[c] for c in cells if 0 <= c[0] < labels.shape[0] and 0 <= c[1] < labels.shape[1]}
        ids.discard(0)
        if not ids:
            raise _Rejected
        targets.append(ids)
    common = set.intersection(*targets)
    if not common:
        raise _Rejected
    component = min(common)
    free = np.argwhere(labels == component)
    i, j = free[rng.integers(len(free))]
    x = b.x0 + (i + 0.5) * GRID_CELL
    y = b.y0 + (j + 0.5) * GRID_CELL
    return Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))


def add_floor_walls_lights(spec: mujoco.MjSpec, layout: Layout) -> tuple[str, ...]:
    b = layout.bounds
    tex = spec.add_texture()
    tex.name = "floor_tex"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1 = [0.62, 0.58, 0.52]
    tex.rgb2 = [0.58, 0.54, 0.48]
    tex.width = 256
    tex.height = 256
    mat = spec.add_material()
    mat.name = "floor_mat"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_tex"
    mat.texrepeat = [b.width / 0.5, b.depth / 0.5]
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    cx, cy = b.center
    floor.pos = [cx, cy, 0.0]
    floor.size = [b.width / 2 + 1, b.depth / 2 + 1, 0.1]
    floor.material = "floor_mat"
    floor.contype = contacts.FLOOR
    floor.conaffinity = contacts.FLOOR_HITS
    style = GeomStyle(rgba=(0.88, 0.86, 0.80, 1.0))
    for i, wall in enumerate(layout.walls):
        r = wall.footprint
        add_box(spec.worldbody, f"wall{i}", (r.width / 2, r.depth / 2, wall.height / 2),
                (r.center[0], r.center[1], wall.height / 2), style)
    for room in layout.rooms:
        light = spec.worldbody.add_light()
        light.name = f"light/{room.name}"
        x, y = room.interior.center
        light.pos = [x, y, 2.3]
        light.dir = [0, 0, -1]
        light.diffuse = [0.45, 0.45, 0.45]
        light.specular = [0.1, 0.1, 0.1]
        light.castshadow = False
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    return tuple(style.names)


def _describe_furniture(placed) -> tuple[FurnitureInfo, ...]:
    """Furniture descriptions (surfaces, volumes, joints) from building each piece into a scratch spec."""
    scratch = mujoco.MjSpec()
    return tuple(_build_piece(scratch, entry) for entry in placed)


def _build_piece(spec: mujoco.MjSpec, entry) -> FurnitureInfo:
    name, kind, room, pose, size = entry
    body = spec.worldbody.add_body()
    body.name = name
    body.pos = [pose.x, pose.y, 0.0]
    body.quat = yaw_to_quat(pose.yaw)
    built = kind.build(body, name, size)
    return FurnitureInfo(name, kind.category, room, pose, size, name, built.surfaces, built.volumes,
                         built.articulations)


def _add_furniture(spec: mujoco.MjSpec, placed) -> None:
    for entry in placed:
        _build_piece(spec, entry)


def _surface_world(furn: FurnitureInfo, surface: Surface, u: float, v: float) -> tuple[float, float]:
    r = surface.rect
    return furn.pose.transform(r.x0 + u * r.width, r.y0 + v * r.depth)


@dataclass
class _SurfaceSlots:
    """Circles already taken on each surface (in the surface's local frame)."""

    taken: dict[str, list[tuple[float, float, float]]] = field(default_factory=dict)

    def free(self, surface: str, x: float, y: float, radius: float) -> bool:
        return all(math.hypot(x - ox, y - oy) > radius + orad + 0.02 for ox, oy, orad in self.taken.get(surface, []))

    def take(self, surface: str, x: float, y: float, radius: float) -> None:
        self.taken.setdefault(surface, []).append((x, y, radius))


def _place_on_surfaces(p: _Placer, slots: _SurfaceSlots, candidates: list[tuple[FurnitureInfo, Surface]],
                       radius: float, height: float, target: bool):
    """Choose a surface and a spot for one object; returns (furniture, surface, local x, y, yaw) or None."""
    for _ in range(80):
        furn, surface = candidates[p.rng.integers(len(candidates))]
        if height > surface.clearance - 0.02:
            continue
        r = surface.rect
        margin = radius + 0.01
        if r.width < 2 * margin or r.depth < 2 * margin:
            continue
        if target:
            u = _sample_band(p.rng, p.ranges.position_band, p.seen)
            v = _sample_band(p.rng, p.ranges.position_band, True if p.seen else bool(p.rng.random() < 0.5))
            if not p.seen and p.rng.random() < 0.5:
                u, v = v, u
        else:
            u, v = float(p.rng.random()), float(p.rng.random())
        x = r.x0 + margin + u * (r.width - 2 * margin)
        y = r.y0 + margin + v * (r.depth - 2 * margin)
        if not slots.free(surface.name, x, y, radius):
            continue
        slots.take(surface.name, x, y, radius)
        if target and p.seen:
            yaw = float(p.rng.uniform(-p.ranges.seen_yaw, p.ranges.seen_yaw))
        elif target:
            yaw = float(p.rng.uniform(p.ranges.seen_yaw, math.pi)) * float(p.rng.choice([-1, 1]))
        else:
            yaw = float(p.rng.uniform(-math.pi, math.pi))
        return furn, surface, x, y, yaw
    return None


def _add_object(spec: mujoco.MjSpec, kind: ObjectKind, name: str, role: str, pos, yaw: float) -> ObjectInfo:
    body = spec.worldbody.add_body()
    body.name = name
    body.pos = list(pos)
    body.quat = yaw_to_quat(yaw)
    free = body.add_freejoint()
    free.name = f"{name}/free"
    shape = kind.build(body, name)
    volume = None
    if shape.inside is not None:
        volume = Volume(name, kind.category, name, *shape.inside)
    return ObjectInfo(name, kind.category, name, role, shape.radius, shape.height, shape.mass, volume)


def _surfaces_by_category(furniture: tuple[FurnitureInfo, ...]) -> dict[str, list[tuple[FurnitureInfo, Surface]]]:
    out: dict[str, list[tuple[FurnitureInfo, Surface]]] = {}
    for f in furniture:
        for s in f.surfaces:
            out.setdefault(s.category, []).append((f, s))
    return out


@dataclass(frozen=True)
class _ObjectPlan:
    kind: ObjectKind
    name: str
    role: str
    pos: tuple[float, float, float]
    yaw: float


def _plan_objects(p: _Placer, furniture: tuple[FurnitureInfo, ...]) -> list[_ObjectPlan]:
    """Where every object goes; raises _Rejected when a task object finds no room."""
    by_cat = _surfaces_by_category(furniture)
    slots = _SurfaceSlots()
    plans: list[_ObjectPlan] = []
    person = next(f for f in furniture if f.category == "human")
    hand = person.surfaces[0]
    held = str(p.rng.choice(PERSON_HOLDS)) if p.rng.random() < 0.5 else None
    for category, kind in TARGET_OBJECTS.items():
        if category == "lemon":
            continue
        if category == held:
            hx, hy = person.pose.transform(*hand.rect.center)
            # Across the palm: the sponge's long side then lies between thumb and heel rims.
            plans.append(_ObjectPlan(kind, category, "target", (hx, hy, hand.z + 0.002),
                                     wrap_angle(person.pose.yaw + math.pi / 2)))
            continue
        candidates = [c for cat in kind.surfaces for c in by_cat.get(cat, [])]
        radius, height = _probe_shape(kind)
        spot = _place_on_surfaces(p, slots, candidates, radius, height, target=True)
        if spot is None:
            raise _Rejected
        furn, surface, x, y, yaw = spot
        wx, wy = furn.pose.transform(x, y)
        plans.append(_ObjectPlan(kind, category, "target", (wx, wy, surface.z + 0.002),
                                 wrap_angle(furn.pose.yaw + yaw)))
    basket = next(o for o in plans if o.name == "basket")
    bx, by, bz = basket.pos
    plans.append(_ObjectPlan(TARGET_OBJECTS["lemon"], "lemon", "target", (bx, by, bz + 0.008), basket.yaw))
    library = SEEN_DISTRACTORS if p.seen else UNSEEN_DISTRACTORS
    count = int(p.rng.integers(4, 7))
    for category in p.rng.choice(sorted(library), size=count, replace=False):
        kind = library[str(category)]
        candidates = [c for cat in kind.surfaces for c in by_cat.get(cat, [])]
        radius, height = _probe_shape(kind)
        spot = _place_on_surfaces(p, slots, candidates, radius, height, target=False)
        if spot is None:
            continue
        furn, surface, x, y, yaw = spot
        wx, wy = furn.pose.transform(x, y)
        plans.append(_ObjectPlan(kind, str(category), "distractor", (wx, wy, surface.z + 0.002),
                                 wrap_angle(furn.pose.yaw + yaw)))
    return plans


def _add_objects(spec: mujoco.MjSpec, plans: list[_ObjectPlan]) -> tuple[ObjectInfo, ...]:
    infos = [_add_object(spec, o.kind, o.name, o.role, o.pos, o.yaw) for o in plans]
    cup = next(o for o in plans if o.name == "cup of candies")
    _add_candies(spec, infos, cup.pos, cup.yaw)
    return tuple(infos)


def _add_candies(spec: mujoco.MjSpec, infos: list[ObjectInfo], cup_pos, cup_yaw: float) -> None:
    c, s = math.cos(cup_yaw), math.sin(cup_yaw)
    for i, (ox, oy, oz) in enumerate(candy_offsets()):
        name = f"candy{i}"
        body = spec.worldbody.add_body()
        body.name = name
        body.pos = [cup_pos[0] + c * ox - s * oy, cup_pos[1] + s * ox + c * oy, cup_pos[2] + oz]
        free = body.add_freejoint()
        free.name = f"{name}/free"
        shape = build_candy(body, name, CANDY_COLOURS[i % len(CANDY_COLOURS)])
        infos.append(ObjectInfo(name, "candy", name, "candy", shape.radius, shape.height, shape.mass))


@cache
def _probe_shape(kind: ObjectKind) -> tuple[float, float]:
    """Footprint radius and height of a kind, from building it once into a scratch spec."""
    scratch = mujoco.MjSpec()
    shape = kind.build(scratch.worldbody.add_body(), "probe")
    return shape.radius, shape.height


def generate_apartment(spec: mujoco.MjSpec, seed: int, split: str,
                       ranges: SplitRanges | None = None, max_draws: int = 1000) -> ApartmentInfo:
    """Add a seeded apartment to ``spec`` (which already holds the robot) and describe it."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; accepted: {', '.join(SPLITS)}")
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    ranges = ranges or SplitRanges()
    rng = np.random.default_rng([int(seed), SPLITS.index(split)])
    for _ in range(max_draws):
        layout = sample_layout(rng)
        placer = _Placer(rng, split, layout, ranges)
        try:
            placed = _sample_furniture(placer)
            start = _check_reachable(layout, placed, rng)
            furniture = _describe_furniture(placed)
            objects = _plan_objects(placer, furniture)
        except _Rejected:
            continue
        wall_geoms = add_floor_walls_lights(spec, layout)
        _add_furniture(spec, placed)
        standing = [(*o.pos, _probe_shape(o.kind)[0]) for o in objects]
        stains = plan_stains(np.random.default_rng([int(seed), SPLITS.index(split), STAIN_STREAM]), furniture,
                             standing)
        add_stains(spec, furniture, stains)
        return ApartmentInfo(int(seed), split, layout, furniture, _add_objects(spec, objects), start, "floor",
                             wall_geoms, stains)
    raise RuntimeError(f"could not draw a valid apartment for seed {seed} in {max_draws} tries")
