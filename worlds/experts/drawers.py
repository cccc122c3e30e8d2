"""Drawers of the chest of drawers: open the top or bottom drawer by its handle, close the open one.

Both handles are horizontal bars a few centimetres in front of the drawer (a small loop on the
top drawer, a long bar on the bottom one). A thin bar slips out of a plain pinch when pulled along
the gripper, so the opening expert hooks it: the gripper points down, fingers wide open and
closing along the pull, and descends so that one finger drops into the gap between the bar and
the drawer front; closed, the pull presses the bar against that finger.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.experts.base import ExpertPlan, furniture_rects, set_joint, site_local, wall_rects
from worlds.geometry import rot2, to_base, wrap_angle
from worlds.joint_limits import ARM_RANGE, LIFT_RANGE
from worlds.moving_standoff import BASE_CENTRE, BASE_RADIUS
from worlds.planar import rect_distance
from worlds.reach import DOWNWARD, HORIZONTAL, Reach, keyframes, solve_moving, table
from worlds.world import World

OPEN_FRACTION = 0.5
PAD_OFFSET = 0.013
# Pad centres sit 9.1 cm either side of the gripper's axis when wide open; with the axis this far
# in front of the bar's centre, the rear pad drops into the gap behind the bar.
HOOK_OUT = 0.066


@dataclass(frozen=True)
class DrawerGeometry:
    """A drawer's handle site, pull direction (outward normal), travel and front face."""

    name: str
    joint: str
    handle: np.ndarray
    normal: np.ndarray
    travel: float
    position: float
    front_half_width: float
    handle_kind: str

    @classmethod
    def read(cls, world: World, articulation: str) -> DrawerGeometry:
        truth = world.ground_truth()
        a = truth.articulation(articulation)
        pose = truth.body_pose(a.name)
        handle = pose[:3, :3] @ site_local(world, a.handle_site) + pose[:3, 3]
        front = world.model.geom(f"{a.name}/front")
        return cls(a.name, a.joint, handle, pose[:3, 0].copy(), float(a.open_range[1]),
                   truth.joint_position(a.name), float(front.size[1]), a.handle_kind)

    def handle_at(self, q: float) -> np.ndarray:
        """The handle site with the drawer at slide position q."""
        return self.handle + (q - self.position) * self.normal


def _drawers(world: World) -> dict[str, str]:
    truth = world.ground_truth()
    return {a.category: a.name for a in truth.index.articulations.values() if a.kind == "slide"}


def _close_all(world: World) -> None:
    truth = world.ground_truth()
    for name in truth.index.articulations:
        a = truth.articulation(name)
        set_joint(world, a.joint, a.open_range[0])


def _obstacles(world: World) -> np.ndarray:
    return np.concatenate([furniture_rects(world), wall_rects(world)])


def _place_in_front(world: World, point: np.ndarray, normal: np.ndarray, reach_local: np.ndarray,
                    rng: np.random.Generator, spread: float = math.radians(3.0)) -> tuple[float, float, float]:
    """A base pose with the arm pointing against ``normal`` (into the furniture, +-spread) that puts
    ``point`` at ``reach_local`` (x, y in the base frame); raises if the base would hit something."""
    alpha = math.atan2(-normal[1], -normal[0]) + float(rng.uniform(-spread, spread))
    heading = alpha + math.pi / 2
    R = rot2(heading)
    xy = point[:2] - R @ reach_local[:2]
    centre = xy + R @ np.array(BASE_CENTRE)
    if rect_distance(centre[None], _obstacles(world))[0] < BASE_RADIUS + 0.02:
        raise RuntimeError("no room for the robot in front of the drawer")
    return float(xy[0]), float(xy[1]), float(heading)


def _solve(points: np.ndarray, directions: np.ndarray, pitch_roll, base) -> list[Reach]:
    """Solutions for world points; ``directions`` are world directions the gripper's x axis must
    point along (horizontal grasps) or, pointing down, its closing (y) axis."""
    tb = table(*pitch_roll)
    local = to_base(points, base)
    R = rot2(base[2])
    out = []
    for p, d in zip(local, directions, strict=True):
        dl = np.array([*(R.T @ d[:2]), 0.0])
        if tb.yaw_free:
            yaw = math.atan2(dl[1], dl[0])
            reach = _down_reach(tb, p, yaw)
        else:
            found = solve_moving(tb, p, dl)
            reach = None if found is None else found[0]
        if reach is None:
            raise RuntimeError(f"a keyframe at {np.round(p, 3).tolist()} (base frame) is out of reach")
        out.append(reach)
    return out


def _down_reach(tb, p: np.ndarray, closing_angle: float) -> Reach | None:
    """Pointing down with the fingers closing along ``closing_angle`` (base frame; pointing down,
    the fingers close along (cos yaw, sin yaw)): the wrist yaw that gives it (either way round,
    the one needing the least base travel), the base driven along its heading to put p under the
    grasp centre."""
    best = None
    for yaw in (closing_angle, closing_angle - math.pi, closing_angle + math.pi):
        yaw = wrap_angle(yaw) if abs(yaw) > 2 * math.pi else yaw
        if not -1.7 <= yaw <= 3.9:
            continue
        g = tb.pose(Reach(0.0, 0.0, yaw, tb.pitch, tb.roll))
        arm, lift = g[1, 3] - p[1], p[2] - g[2, 3]
        if ARM_RANGE[0] <= arm <= ARM_RANGE[1] and LIFT_RANGE[0] <= lift <= LIFT_RANGE[1]:
            r = Reach(float(lift), float(arm), float(yaw), tb.pitch, tb.roll, float(p[0] - g[0, 3]))
            if best is None or abs(r.forward) < abs(best.forward) - 1e-3:
                best = r
    return best


@dataclass(frozen=True)
class OpenDrawer:
    """Open the top or bottom drawer of the chest of drawers by its handle.

    Task: hook the handle from above (gripper down, fingers wide open and closing along the pull,
    one finger dropping behind the bar), close, pull the drawer out by retracting the arm, lift the
    fingers off the bar and open them.
    Keyframes (5): above (open, 12 cm over the hook), hook (then closed), pulled (closed), lifted
    (closed, 8 cm up), release (open).
    Randomization: the standoff (arm direction +-3 deg, extension at the hook), the pull (65-85% of
    the travel), the hook point (+-5 mm in height; along the bar +-2 cm on the top drawer's loop,
    7-10 cm either side of the centre on the bottom drawer's long bar, clear of the loop above).
    Success: `articulation_open` with fraction 0.5 (the paper's criterion), after physics settles.
    """

    which: str = "top drawer"
    verb: str = "open_object"
    holds: str | None = None
    target: str = "drawer"

    @property
    def skill(self) -> str:
        return f"open_{self.which.replace(' ', '_')}"

    @property
    def instructions(self) -> tuple[str, ...]:
        if self.which == "top drawer":
            return ("open the top drawer", "pull the first drawer out", "open the highest drawer")
        return ("open the bottom drawer", "pull the second drawer out", "open the lowest drawer")

    def articulation(self, world: World) -> str:
        return _drawers(world)[self.which]

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        _close_all(world)
        drawer = DrawerGeometry.read(world, self.articulation(world))
        pull = float(rng.uniform(0.65, 0.85) * drawer.travel)
        arm = float(rng.uniform(pull + 0.06, 0.48))
        g = table(*DOWNWARD).pose(Reach(0.0, 0.0, math.pi / 2, *DOWNWARD))[:3, 3]
        if drawer.handle_kind == "bar":
            # Off-centre on the long bar: above its centre the wrist would meet the top drawer's loop.
            offset = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.07, 0.10))
        else:
            offset = float(rng.uniform(-0.02, 0.02))
        hook = drawer.handle + HOOK_OUT * drawer.normal + offset * np.cross([0.0, 0.0, 1.0], drawer.normal)
        pose = _place_in_front(world, hook, drawer.normal, np.array([g[0], g[1] - arm]), rng)
        world.place_robot(*pose)
        return {"articulation": drawer.name, "pull": pull, "offset": offset, "standoff": list(pose)}

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        drawer = DrawerGeometry.read(world, setup["articulation"])
        base = world.proprioception().base_pose
        along = np.cross([0.0, 0.0, 1.0], drawer.normal) * setup["offset"]
        hook = drawer.handle + HOOK_OUT * drawer.normal + along
        hook[2] += -PAD_OFFSET + float(rng.uniform(-0.005, 0.005))
        pulled = hook + setup["pull"] * drawer.normal
        up = np.array([0.0, 0.0, 1.0])
        points = np.array([hook + 0.12 * up, hook, pulled, pulled + 0.08 * up])
        directions = np.array([drawer.normal[:2]] * 4)
        above, grasp, out, lifted = _solve(points, directions, DOWNWARD, base)
        positions, quats, grip = keyframes([(above, False), (grasp, True), (out, True), (lifted, True),
                                            (lifted, False)])
        return ExpertPlan(to_base(drawer.handle, base), positions, quats, grip,
                          {"articulation": drawer.name, "pull": setup["pull"]})

    def success(self, world: World) -> bool:
        return S.articulation_open(world.ground_truth(), self.articulation(world), OPEN_FRACTION)


@dataclass(frozen=True)
class CloseDrawer:
    """Close whichever drawer of the chest is open (the instruction does not say which).

    Task: with the fingers closed, point the gripper level at the open drawer's front beside its
    handle, push it shut by extending the arm, back off.
    Keyframes (4, all closed): approach (8 cm in front), contact, shut (1 cm past closed), retreat.
    Randomization: which drawer is open (top or bottom) and how far (50-90% of the travel), the
    standoff, where beside the handle the push lands (either side, 12-25 cm from the centre).
    Success: `articulation_closed` for that drawer (within 10% of the travel; the paper's
    criterion), after physics settles.
    """

    verb: str = "close_object"
    holds: str | None = None
    target: str = "drawer"
    skill: str = "close_drawer"
    instructions: tuple[str, ...] = ("close the drawer", "push in the drawer", "close the drawer with your gripper")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        _close_all(world)
        names = _drawers(world)
        which = ("top drawer", "bottom drawer")[int(rng.integers(2))]
        drawer = DrawerGeometry.read(world, names[which])
        q = float(rng.uniform(0.5, 0.9) * drawer.travel)
        set_joint(world, drawer.joint, q)
        drawer = DrawerGeometry.read(world, names[which])
        side = float(rng.choice([-1.0, 1.0]))
        offset = side * float(rng.uniform(0.12, min(0.25, drawer.front_half_width - 0.06)))
        if drawer.handle_kind == "bar":
            offset = side * float(rng.uniform(0.21, max(0.22, drawer.front_half_width - 0.05)))
        lateral = np.cross([0.0, 0.0, 1.0], drawer.normal)
        contact = drawer.handle + offset * lateral - 0.05 * drawer.normal
        g = table(*HORIZONTAL).pose(Reach(0.0, 0.0, 0.0, *HORIZONTAL))[:3, 3]
        arm = float(rng.uniform(0.10, max(0.11, 0.475 - q)))
        pose = _place_in_front(world, contact + 0.015 * drawer.normal, drawer.normal,
                               np.array([g[0], g[1] - arm]), rng)
        world.place_robot(*pose)
        return {"articulation": drawer.name, "which": which, "offset": offset, "open": q, "standoff": list(pose)}

    def articulation(self, world: World, setup: dict | None = None) -> str:
        if setup is not None:
            return setup["articulation"]
        truth = world.ground_truth()
        names = _drawers(world).values()
        return max(names, key=truth.open_fraction)

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        drawer = DrawerGeometry.read(world, setup["articulation"])
        base = world.proprioception().base_pose
        lateral = np.cross([0.0, 0.0, 1.0], drawer.normal)
        face = drawer.handle + setup["offset"] * lateral - 0.05 * drawer.normal
        face[2] += float(rng.uniform(-0.03, 0.03))
        shut = face - drawer.position * drawer.normal
        points = np.array([face + 0.08 * drawer.normal, face + 0.015 * drawer.normal, shut - 0.01 * drawer.normal,
                           shut + 0.12 * drawer.normal])
        directions = np.array([-drawer.normal[:2]] * 4)
        reaches = _solve(points, directions, HORIZONTAL, base)
        positions, quats, grip = keyframes([(r, True) for r in reaches])
        return ExpertPlan(to_base(face, base), positions, quats, grip,
                          {"articulation": drawer.name, "which": setup["which"], "open": setup["open"]})

    def success(self, world: World) -> bool:
        truth = world.ground_truth()
        return all(S.articulation_closed(truth, name) for name in _drawers(world).values())
