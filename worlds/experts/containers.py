"""Open containers on a table: taking the lemon out of the basket, putting the held object into
the bowl or the basket (the SLAP paper's Franka tasks "pick lemon from basket", "place lemon in
bowl", "place into the basket").

The gripper points straight down throughout. The robot stands at the free side of the container's
furniture nearest to it, the arm reaching across the edge, as a person would lean over a table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.experts.base import ExpertPlan, set_object
from worlds.experts.place import front_pose, hanging_drop, held_reaches, wrist_reaches
from worlds.experts.take import support_sides
from worlds.geometry import rot2, to_base
from worlds.reach import keyframes
from worlds.world import World

DOWN = -math.pi / 2
# The container's rim must be this far below the held object's bottom (or the open fingertips)
# while the gripper moves over it.
RIM_CLEARANCE = 0.04
# Base centre to the spot below the gripper at arm = 0, across the arm (m): the arm must reach the
# edge distance plus this to keep the base clear of the furniture.
ARM_BEYOND_EDGE = 0.16
LEMON_RADIUS = 0.02
# How far in from the furniture's edge a container is set for the skill (m).
EDGE_INSET = (0.12, 0.22)


def container_frame(world: World, name: str) -> tuple[np.ndarray, float]:
    """An object's base origin (world) and its yaw (rad): a container's, or what it carries."""
    pose = world.ground_truth().object_pose(name)
    return pose[:3, 3].copy(), float(math.atan2(pose[1, 0], pose[0, 0]))


def stand_at_support(world: World, spot: np.ndarray, rng: np.random.Generator, tries: int = 40) -> list[float]:
    """Place the robot so ``spot`` (world) lies under the downward gripper, reaching across a
    free side of the furniture under it, the nearest first (arm extension 0.30-0.46 m, heading
    +-3 deg); returns the pose. Raises RuntimeError when no side leaves room."""
    found = support_sides(world, spot)
    if found is None:
        raise RuntimeError("the container does not stand on furniture")
    furniture, sides = found
    for attempt in range(tries):
        normal, edge = sides[min(attempt * len(sides) // tries, len(sides) - 1)]
        low = max(0.30, edge + ARM_BEYOND_EDGE)
        if low > 0.46:
            continue
        try:
            pose = front_pose(world, spot, normal, float(rng.uniform(low, 0.46)), rng)
        except RuntimeError:
            continue
        world.place_robot(*pose)
        return list(pose)
    raise RuntimeError(f"no room for the robot at the {furniture.name} within reach of the container")


def move_near_edge(world: World, name: str, rng: np.random.Generator, carried: tuple[str, ...] = ()) -> None:
    """Move the container ``name`` (and the objects in it, ``carried``) straight towards the
    nearest free edge of its furniture, to 12-22 cm from it, where a downward gripper reaches it
    from a standoff; a constructed start state. Where it already is that near it stays. Raises
    RuntimeError when every free side has another object in the way."""
    truth = world.ground_truth()
    origin, yaw = container_frame(world, name)
    found = support_sides(world, origin)
    if found is None:
        raise RuntimeError(f"the {name} does not stand on furniture")
    _, sides = found
    if sides[0][1] <= EDGE_INSET[1]:
        return
    radius = truth.object(name).radius
    others = [(truth.object_position(o)[:2], truth.object(o).radius) for o in truth.object_names()
              if o != name and o not in carried]
    for normal, edge in sides:
        shift = (edge - float(rng.uniform(*EDGE_INSET))) * np.asarray(normal)
        new = origin[:2] + shift
        if all(np.linalg.norm(new - xy) > r + radius + 0.02 for xy, r in others):
            moved = {o: container_frame(world, o) for o in carried}
            set_object(world, name, (*new, origin[2] + 0.002), yaw)
            for o, (at, o_yaw) in moved.items():
                set_object(world, o, (*(at[:2] + shift), at[2] + 0.004), o_yaw)
            world.step(duration=0.3)
            return
    raise RuntimeError(f"no free side of its furniture to move the {name} to")


def basket_free_spot(world: World, rng: np.random.Generator, radius: float) -> np.ndarray:
    """A spot on the basket's floor (world) along its long side, away from the lemon in it, with
    room for an object of ``radius`` (m) between the lemon and the wall."""
    truth = world.ground_truth()
    volume = truth.volume("basket")
    origin, yaw = container_frame(world, "basket")
    lemon_x = float((rot2(yaw).T @ (truth.object_position("lemon") - origin)[:2])[0])
    side = -math.copysign(1.0, lemon_x) if abs(lemon_x) > 0.01 else float(rng.choice([-1.0, 1.0]))
    far = volume.hi[0] - radius - 0.01
    near = min(far, max(0.0, LEMON_RADIUS + radius + 0.01 + side * lemon_x))
    lx = side * float(rng.uniform(near, far))
    ly = float(rng.uniform(-0.02, 0.02))
    return origin + np.array([*(rot2(yaw) @ [lx, ly]), volume.lo[2]])


@dataclass(frozen=True)
class TakeLemon:
    """Take the lemon out of the basket, from above.

    Task: the gripper pointing down, its fingers closing along the basket's long side (they open
    wider than the basket is across), comes down over the lemon, closes on its middle and lifts it
    clear of the basket's walls, then pulls the arm in 10 cm.
    Keyframes (4): above (open, 13 cm over the grasp), grasp (then closed), lifted (closed, 16 cm
    up), retracted (closed).
    Randomization: where the lemon lies in the basket (+-1.5 cm along, +-3 cm across), the standoff
    (nearest free side of the table, arm extension, heading +-3 deg), the grasp point (+-4 mm) and
    the wrist's turn (+-3 deg).
    Success: `object_held` (both fingers on the lemon, lifted off every support), after physics
    settles.
    """

    verb: str = "pick_up"
    skill: str = "take_lemon"
    target: str = "lemon"
    holds: str | None = None
    instructions: tuple[str, ...] = ("pick the lemon from inside the basket",
                                     "grab a lemon from the basket on the table", "hand me a lemon from that basket")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        move_near_edge(world, "basket", rng, ("lemon",))
        origin, yaw = container_frame(world, "basket")
        volume = world.ground_truth().volume("basket")
        lx, ly = float(rng.uniform(-0.015, 0.015)), float(rng.uniform(-0.03, 0.03))
        lemon = origin + np.array([*(rot2(yaw) @ [lx, ly]), volume.lo[2] + 0.002])
        set_object(world, "lemon", lemon, float(rng.uniform(-math.pi, math.pi)))
        world.step(duration=0.3)
        pose = stand_at_support(world, world.ground_truth().object_position("lemon"), rng)
        return {"container": "basket", "standoff": pose}

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        truth = world.ground_truth()
        base = world.proprioception().base_pose
        lemon = truth.object_position("lemon")
        middle = lemon + np.array([0.0, 0.0, truth.object("lemon").height / 2])
        grasp = middle + np.array([*rng.uniform(-0.004, 0.004, 2), 0.0])
        _, basket_yaw = container_frame(world, "basket")
        turn = (basket_yaw - base[2] + math.pi / 2) % math.pi - math.pi / 2 + float(rng.uniform(-0.05, 0.05))
        up = np.array([0.0, 0.0, 1.0])
        points = np.array([grasp + 0.13 * up, grasp, grasp + 0.16 * up])
        local = to_base(points, base)
        retracted = local[2] + np.array([0.0, 0.10, 0.0])
        above, hold, lifted, back = wrist_reaches(np.vstack([local, retracted]), turn, DOWN, 0.0)
        positions, quats, grip = keyframes([(above, False), (hold, True), (lifted, True), (back, True)])
        return ExpertPlan(to_base(middle, base), positions, quats, grip, {"container": "basket", "wrist_yaw": turn})

    def success(self, world: World) -> bool:
        return S.object_held(world.ground_truth(), "lemon")


@dataclass(frozen=True)
class PlaceInContainer:
    """Put the held object into an open container on a table (the bowl, the basket).

    Task: carry the object (held from above) over a free spot of the container, its bottom 4 cm
    above the rim, lower it until the fingers are just above the rim, open them (it drops the rest
    of the way), and lift the open gripper back over the container.
    Keyframes (4): above (closed), release height (closed), open, raised (open).
    Randomization: the spot (the bowl: +-1.5 cm around its middle; the basket: along its long side,
    away from the lemon), the standoff (nearest free side of the table, arm extension, heading
    +-3 deg).
    Success: `object_inside` the container, after physics settles.
    """

    skill: str
    target: str
    holds: str
    instructions: tuple[str, ...]
    verb: str = "place_in"

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        truth = world.ground_truth()
        move_near_edge(world, self.target, rng, ("lemon",) if self.target == "basket" else ())
        origin, _ = container_frame(world, self.target)
        volume = truth.volume(self.target)
        if self.target == "basket":
            spot = basket_free_spot(world, rng, truth.object(self.holds).radius)
        else:
            spot = origin + np.array([*rng.uniform(-0.015, 0.015, 2), volume.lo[2]])
        pose = stand_at_support(world, spot, rng)
        rim = float(origin[2] + truth.object(self.target).height)
        return {"container": self.target, "spot": spot.tolist(), "rim": rim, "standoff": pose}

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        base = world.proprioception().base_pose
        spot = np.asarray(setup["spot"])
        drop = hanging_drop(world, self.holds)
        release = np.array([spot[0], spot[1], setup["rim"] + 0.005])
        above = np.array([spot[0], spot[1], setup["rim"] + drop + RIM_CLEARANCE])
        a, b, c = held_reaches(world, to_base(np.array([above, release, above]), base))
        positions, quats, grip = keyframes([(a, True), (b, True), (b, False), (c, False)])
        return ExpertPlan(to_base(spot, base), positions, quats, grip, {"container": self.target, "drop": drop})

    def success(self, world: World) -> bool:
        return S.object_inside(world.ground_truth(), self.holds, self.target)


PLACE_IN_BOWL = PlaceInContainer(
    "place_in_bowl", "bowl", "lemon",
    ("place the lemon from your gripper into the bowl", "add the lemon to a bowl on the table",
     "put the lemon in the bowl"))
PLACE_IN_BASKET = PlaceInContainer(
    "place_in_basket", "basket", "apple",
    ("place the object in your hand into the basket", "put the object into the basket",
     "place the thing into the basket on the table"))
