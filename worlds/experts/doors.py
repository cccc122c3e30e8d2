"""Hinged doors (fridge, cabinet): open by the handle along its arc, close by pushing the door.

The door's hinge is vertical at one edge; a handle held while the door swings moves on a circle
about it. Keeping the grasp rigid to the door along a 70-degree arc is beyond the arm and wrist
alone, so the experts plan the arc for the base driving along its heading with the arm and wrist
(`moving_standoff` picks a start pose from which every point of the path is reachable so, the
base keeping clear of furniture, walls and the swinging door). The door's geometry and these
motions read no ground truth (`worlds.door_geometry`, shared with the heuristic door skill);
here the door is read from the simulator and the start states are set up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.door_geometry import (
    DoorGeometry,
    arc_standoff,
    moving_reaches,
    open_keyframes,
    push_keyframe_points,
    push_line,
    push_standoff,
)
from worlds.experts.base import ExpertPlan, furniture_rects, set_joint, site_local, wall_rects
from worlds.geometry import rot_z, to_base
from worlds.reach import keyframes
from worlds.world import World

OPEN_FRACTION = 0.5


def read_door(world: World, articulation: str) -> DoorGeometry:
    """The door model of ``articulation`` read from the ground truth."""
    truth = world.ground_truth()
    a = truth.articulation(articulation)
    pose = truth.body_pose(a.name)
    q = truth.joint_position(a.name)
    panel = world.model.geom(f"{a.name}/panel")
    return DoorGeometry(a.name, a.joint, pose[:3, 3].copy(), pose[:3, :3] @ rot_z(q), site_local(world, a.handle_site),
                        float(2 * panel.size[1]), float(2 * panel.size[0]), a.open_range)


def _obstacles(world: World) -> np.ndarray:
    return np.concatenate([furniture_rects(world), wall_rects(world)])


def close_all(world: World) -> None:
    truth = world.ground_truth()
    for name in truth.index.articulations:
        set_joint(world, truth.articulation(name).joint, truth.articulation(name).open_range[0])


@dataclass(frozen=True)
class OpenDoor:
    """Open a hinged door (fridge or cabinet) by its handle.

    Task: hook the vertical bar handle from the side. The gripper comes in level and parallel to
    the door's face from beyond its free edge, fingers wide open, so that one finger slides into
    the slot between the bar and the door; closing pinches the bar, and pulling presses the bar
    against that finger (a thin bar slips out of a plain pinch: the squeeze on 2 cm is weak). The
    handle is then pulled along its arc about the hinge with the grasp rigid to the door (the base
    drives along its heading while the arm and wrist follow), slid out of the fingers along the
    door's face, and let go.
    Keyframes (6): approach (open, 12 cm beyond the bar along the face), hook (then closed),
    half-way along the arc, end of the arc, slide out (closed, 12 cm along the face), release (open).
    Randomization: the standoff (arm direction -23..+52 deg off the arc's mean gripper direction,
    extension 0.20-0.45 m at the hook), the
    final door angle (72-83 deg), the hook point (+-5 mm along the face, +-1.5 cm in height).
    Success: `articulation_open` with fraction 0.5 (the door at least half of its travel, about
    57 deg for the fridge), after physics settles.
    """

    category: str = "fridge"
    verb: str = "open_object"
    holds: str | None = None

    @property
    def skill(self) -> str:
        return f"open_{self.category}"

    @property
    def target(self) -> str:
        return self.category

    @property
    def instructions(self) -> tuple[str, ...]:
        c = self.category
        return (f"open the {c}", f"pull the {c} door open", f"open the door of the {c}")

    def articulation(self, world: World) -> str:
        truth = world.ground_truth()
        return next(a for a in truth.index.articulations.values() if a.category == self.category).name

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        close_all(world)
        door = read_door(world, self.articulation(world))
        stats: dict = {}
        # Side -1 (hooking from the hinge's side) would free more standoffs, but its approach runs
        # along the door's face and no collision-free arm motion reaches it from the stowed arm.
        side = 1
        for _ in range(3):
            theta = float(rng.uniform(math.radians(66), math.radians(78)))
            found = arc_standoff(door, theta, _obstacles(world), rng, side, stats)
            if found is not None:
                world.place_robot(*found.pose)
                return {"articulation": door.name, "theta": theta, "side": side, "standoff": list(found.pose)}
        raise RuntimeError(f"no standoff reaches the {self.category} handle's arc in this apartment ({stats})")

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        door = read_door(world, setup["articulation"])
        base = world.proprioception().base_pose
        theta = setup["theta"]
        dz, along = float(rng.uniform(-0.015, 0.015)), float(rng.uniform(-0.005, 0.005))
        side = int(setup.get("side", 1))
        positions, quats, grip = open_keyframes(door, theta, base, dz, along, side)
        return ExpertPlan(to_base(door.handle(0.0), base), positions, quats, grip,
                          {"articulation": door.name, "theta": theta, "side": side})

    def success(self, world: World) -> bool:
        return S.articulation_open(world.ground_truth(), self.articulation(world), OPEN_FRACTION)


@dataclass(frozen=True)
class CloseDoor:
    """Close an open hinged door (fridge or cabinet) by pushing its front face.

    Task: with the fingers closed, touch the outer face of the open door between the hinge and the
    handle and push along a straight line that ends in front of the closed door's face near its
    free edge: the door turns shut ahead of the gripper while the contact slides along its face.
    The gripper points along the push. Keyframes (4, all closed): approach (8 cm back along the
    push), contact, shut (5 mm past the closed face), retreat (10 cm back).
    Randomization: the start angle of the door (69-92 deg), the standoff, where along the face the
    push starts (50-65% of the width from the hinge) and ends (75-90%), its height (+-5 cm).
    Success: `articulation_closed` (within 10% of the travel), after physics settles.
    """

    category: str = "fridge"
    verb: str = "close_object"
    holds: str | None = None

    @property
    def skill(self) -> str:
        return f"close_{self.category}"

    @property
    def target(self) -> str:
        return self.category

    @property
    def instructions(self) -> tuple[str, ...]:
        c = self.category
        return (f"close the {c}", f"push the {c} door shut", f"shut the door of the {c}")

    articulation = OpenDoor.articulation

    @staticmethod
    def _line(door: DoorGeometry, theta0: float, setup: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return push_line(door, theta0, setup["along"], setup["until"], setup["z"])

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        close_all(world)
        name = self.articulation(world)
        door = read_door(world, name)
        stats: dict = {}
        for _ in range(6):
            theta0 = float(rng.uniform(1.2, 1.6))
            set_joint(world, door.joint, theta0)
            info = {"articulation": name, "theta": theta0, "along": float(rng.uniform(0.50, 0.65) * door.width),
                    "until": float(rng.uniform(0.75, 0.90) * door.width),
                    "z": float(door.handle(0.0)[2] + rng.uniform(-0.05, 0.05))}
            found = push_standoff(door, theta0, self._line(door, theta0, info), _obstacles(world), rng, stats)
            if found is not None:
                world.place_robot(*found.pose)
                return {**info, "standoff": list(found.pose)}
        raise RuntimeError(f"no standoff reaches the open {self.category} door's face ({stats})")

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        door = read_door(world, setup["articulation"])
        base = world.proprioception().base_pose
        theta0 = world.ground_truth().joint_position(door.name)
        start, end, direction = self._line(door, theta0, setup)
        points = push_keyframe_points(start, end, direction)
        reaches = moving_reaches(points, np.repeat(direction[None], 4, axis=0), base)
        if reaches is None:
            raise RuntimeError("the push is out of reach from the standoff")
        positions, quats, grip = keyframes([(r, True) for r in reaches])
        return ExpertPlan(to_base(start, base), positions, quats, grip, {"articulation": door.name, "theta": theta0})

    def success(self, world: World) -> bool:
        return S.articulation_closed(world.ground_truth(), self.articulation(world))
