"""Placing the held object into an open receptacle: onto the fridge's shelf, into the top drawer.

The object is held from above (gripper pointing down), as the heuristic pick leaves it; the
collection's setup makes that grasp physically before the episode. The expert lowers the object
until its bottom is just above the support, opens the fingers, lifts them clear and backs off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.experts.base import ExpertPlan, furniture_rects, set_joint, wall_rects
from worlds.experts.doors import close_all, read_door
from worlds.geometry import rot2, to_base
from worlds.joint_limits import ARM_RANGE, LIFT_RANGE
from worlds.kinematics import GRASP_FRAME
from worlds.moving_standoff import BASE_CENTRE, BASE_RADIUS
from worlds.planar import point_segment_distance, rect_distance
from worlds.reach import Reach, keyframes, kinematics
from worlds.world import World

HELD = "bottle"


def _obstacles(world: World) -> np.ndarray:
    return np.concatenate([furniture_rects(world), wall_rects(world)])


def wrist_reaches(points_base: np.ndarray, yaw: float, pitch: float, roll: float) -> list[Reach]:
    """Keyframes with the wrist fixed at (yaw, pitch, roll): the base drives along its heading,
    the arm and lift put the grasp centre on each point (base frame); raises when one is out of
    the arm's or the lift's range."""
    kin = kinematics()
    zero = Reach(0.0, 0.0, yaw, pitch, roll)
    g = kin.frame_pose(zero.state(), GRASP_FRAME)[:3, 3]
    out = []
    for p in points_base:
        arm, lift = float(g[1] - p[1]), float(p[2] - g[2])
        if not (ARM_RANGE[0] <= arm <= ARM_RANGE[1] and LIFT_RANGE[0] <= lift <= LIFT_RANGE[1]):
            raise RuntimeError(f"a keyframe at {np.round(p, 3).tolist()} (base frame) is out of reach")
        out.append(Reach(lift, arm, yaw, pitch, roll, float(p[0] - g[0])))
    return out


def held_reaches(world: World, points_base: np.ndarray) -> list[Reach]:
    """Keyframes keeping the current wrist orientation (pointing down, holding the object)."""
    joints = world.joint_state()
    return wrist_reaches(points_base, joints.wrist_yaw, joints.wrist_pitch, joints.wrist_roll)


def in_gripper_frame(world: World, name: str) -> np.ndarray:
    """The held object's pose (4x4, its base frame) in the grasp frame, from the grasp it has now."""
    grasp = kinematics().frame_pose(world.joint_state(), GRASP_FRAME)
    return np.linalg.inv(grasp) @ world.ground_truth().object_pose(name)


def hanging_drop(world: World, name: str) -> float:
    """How far the held object's bottom hangs below the grasp centre now (m)."""
    kin = kinematics()
    grasp = kin.frame_pose(world.joint_state(), GRASP_FRAME)[:3, 3]
    return float(grasp[2] - world.ground_truth().object_position(name)[2])


def front_pose(world: World, spot: np.ndarray, normal: np.ndarray, arm: float, rng: np.random.Generator,
                panel: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[float, float, float]:
    """The base pose putting ``spot`` under the (downward) gripper at extension ``arm``, the arm
    pointing against ``normal`` (+-3 deg); raises when the base would hit furniture or the door."""
    kin = kinematics()
    alpha = math.atan2(-normal[1], -normal[0]) + float(rng.uniform(-0.05, 0.05))
    heading = alpha + math.pi / 2
    R = rot2(heading)
    g = kin.frame_pose(Reach(0.0, arm, 0.0, -math.pi / 2, 0.0).state(), GRASP_FRAME)[:3, 3]
    xy = spot[:2] - R @ g[:2]
    centre = xy + R @ np.array(BASE_CENTRE)
    if rect_distance(centre[None], _obstacles(world))[0] < BASE_RADIUS + 0.02:
        raise RuntimeError("no room for the robot in front of the receptacle")
    if panel is not None and point_segment_distance(centre, *panel) < BASE_RADIUS + 0.03:
        raise RuntimeError("the open door leaves no room for the robot")
    return float(xy[0]), float(xy[1]), float(heading)


@dataclass(frozen=True)
class PlaceInFridge:
    """Put the held object (the bottle) onto the shelf inside the open fridge.

    Task: carry the object level into the fridge just above the shelf, over a free spot, lower it
    until its bottom is 1.2 cm above the shelf, open the fingers, back out between them (they
    open across the arm, so the object passes between them).
    Keyframes (6): in front (closed, 10 cm before the fridge, 1 cm above release height), above
    the spot (closed, 1 cm up), release height (closed), open, raised (open, 2 cm), out (open).
    Randomization: the door's opening (66-80 deg, what opening it leaves), the spot on the shelf
    (its front 8-20 cm inside, on the handle side of the door's sweep), the standoff (arm
    extension 0.30-0.46 m at the spot, heading +-3 deg).
    Success: `object_inside` the fridge (at rest, centre of mass inside its inner box), after
    physics settles.
    """

    verb: str = "place_in"
    skill: str = "place_in_fridge"
    target: str = "fridge"
    holds: str | None = HELD
    instructions: tuple[str, ...] = ("put it in the fridge", "place the object into the open fridge",
                                     "add the object to the fridge shelf")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        close_all(world)
        truth = world.ground_truth()
        door_name = next(a.name for a in truth.index.articulations.values() if a.category == "fridge")
        door = read_door(world, door_name)
        theta = float(rng.uniform(math.radians(66), math.radians(80)))
        set_joint(world, door.joint, theta)
        shelf = truth.surfaces("fridge/shelf")[0]
        pose = truth.body_pose(shelf.body)
        for _ in range(20):
            lx = float(rng.uniform(shelf.rect.x1 - 0.20, shelf.rect.x1 - 0.08))
            ly = float(rng.uniform(0.0, shelf.rect.y1 - 0.05))
            spot = pose[:3, :3] @ np.array([lx, ly, shelf.z]) + pose[:3, 3]
            try:
                base = front_pose(world, spot, door.normal(0.0), float(rng.uniform(0.30, 0.46)), rng,
                                  door.panel(theta))
            except RuntimeError:
                continue
            world.place_robot(*base)
            return {"articulation": door_name, "theta": theta, "spot": spot.tolist(), "standoff": list(base)}
        raise RuntimeError("no standoff in front of the fridge shelf")

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        door = read_door(world, setup["articulation"])
        base = world.proprioception().base_pose
        spot = np.asarray(setup["spot"])
        drop = hanging_drop(world, HELD)
        release = spot + np.array([0.0, 0.0, drop + 0.012])
        front = door.hinge + 0.10 * door.normal(0.0)
        # In front of the fridge: the spot moved out along the fridge's normal to 10 cm before it.
        # The shelf is near the top of the lift's range: the object goes in just above it.
        out_dist = float((front - spot)[:2] @ door.normal(0.0)[:2])
        up = np.array([0.0, 0.0, 1.0])
        outside = release + out_dist * door.normal(0.0) + 0.01 * up
        points = np.array([outside, release + 0.01 * up, release, release + 0.02 * up, outside + 0.02 * up])
        a, b, c, d, e = held_reaches(world, to_base(points, base))
        positions, quats, grip = keyframes([(a, True), (b, True), (c, True), (c, False), (d, False), (e, False)])
        return ExpertPlan(to_base(spot, base), positions, quats, grip,
                          {"articulation": door.name, "theta": setup["theta"], "drop": drop})

    def success(self, world: World) -> bool:
        return S.object_inside(world.ground_truth(), HELD, "fridge")


@dataclass(frozen=True)
class PlaceInDrawer:
    """Put the held object (the bottle) into the open top drawer.

    Task: come over a free spot of the drawer's pulled-out part from above, lower the object until
    its bottom is 1.5 cm above the drawer's floor, open the fingers, lift them clear.
    Keyframes (4): above (closed, the object's bottom 2 cm over the drawer's front), release height
    (closed), open, lifted (open, 12 cm up).
    Randomization: how far the drawer is open (80-95% of its travel), the spot in its pulled-out
    part, the standoff (arm extension 0.30-0.46 m, heading +-3 deg).
    Success: `object_inside` the drawer, after physics settles.
    """

    verb: str = "place_in"
    skill: str = "place_in_drawer"
    target: str = "drawer"
    holds: str | None = HELD
    instructions: tuple[str, ...] = ("put it into the drawer", "place the object into the open drawer",
                                     "add the object to the drawer")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        close_all(world)
        truth = world.ground_truth()
        a = next(a for a in truth.index.articulations.values() if a.category == "top drawer")
        q = float(rng.uniform(0.80, 0.95) * a.open_range[1])
        set_joint(world, a.joint, q)
        volume = truth.volume(a.name)
        pose = truth.body_pose(a.name)
        normal = pose[:3, 0]
        set_joint(world, a.joint, q)
        for _ in range(20):
            lx = float(rng.uniform(max(volume.lo[0] + 0.05, -q + 0.07), -0.06))
            ly = float(rng.uniform(volume.lo[1] + 0.06, volume.hi[1] - 0.06))
            spot = pose[:3, :3] @ np.array([lx, ly, volume.lo[2]]) + pose[:3, 3]
            try:
                base = front_pose(world, spot, normal, float(rng.uniform(0.30, 0.46)), rng)
            except RuntimeError:
                continue
            world.place_robot(*base)
            top = float(pose[2, 3] + volume.hi[2])
            return {"articulation": a.name, "open": q, "spot": spot.tolist(), "front_top": top,
                    "standoff": list(base)}
        raise RuntimeError("no standoff in front of the open drawer")

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        base = world.proprioception().base_pose
        spot = np.asarray(setup["spot"])
        drop = hanging_drop(world, HELD)
        release = spot + np.array([0.0, 0.0, drop + 0.015])
        above = spot + np.array([0.0, 0.0, max(drop + 0.015 + 0.10, setup["front_top"] + 0.02 + drop - spot[2])])
        up = np.array([0.0, 0.0, 1.0])
        a, b, c = held_reaches(world, to_base(np.array([above, release, release + 0.12 * up]), base))
        positions, quats, grip = keyframes([(a, True), (b, True), (b, False), (c, False)])
        return ExpertPlan(to_base(spot, base), positions, quats, grip,
                          {"articulation": setup["articulation"], "open": setup["open"], "drop": drop})

    def success(self, world: World) -> bool:
        truth = world.ground_truth()
        name = next(a.name for a in truth.index.articulations.values() if a.category == "top drawer")
        return S.object_inside(truth, HELD, name)
