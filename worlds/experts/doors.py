"""Hinged doors (fridge, cabinet): open by the handle along its arc, close by pushing the door.

The door's hinge is vertical at one edge; a handle held while the door swings moves on a circle
about it. Keeping the grasp rigid to the door along a 70-degree arc is beyond the arm and wrist
alone, so the experts plan the arc for the base driving along its heading with the arm and wrist
(`moving_standoff` picks a start pose from which every point of the path is reachable so, the
base keeping clear of furniture, walls and the swinging door).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.experts.base import (
    ExpertPlan,
    furniture_rects,
    keyframes,
    moving_standoff,
    quaternion,
    rot2,
    rot_z,
    set_joint,
    site_local,
    to_base,
    wall_rects,
)
from worlds.experts.reach import HORIZONTAL, Reach, solve_moving, table
from worlds.world import World

OPEN_FRACTION = 0.5
# The pads close 13 mm short of the grasp centre along the gripper.
PAD_OFFSET = 0.013
# Wide open, the pad centres sit 9.1 cm either side of the gripper's axis: with the axis this far
# in front of the bar, the rear pad passes through the slot between the bar and the door.
HOOK_OUT = 0.0625


@dataclass(frozen=True)
class DoorGeometry:
    """A door's hinge, closed orientation, handle and panel, read from the ground truth."""

    name: str
    joint: str
    hinge: np.ndarray
    closed_rotation: np.ndarray
    handle_local: np.ndarray
    width: float
    thickness: float
    open_range: tuple[float, float]

    @classmethod
    def read(cls, world: World, articulation: str) -> DoorGeometry:
        truth = world.ground_truth()
        a = truth.articulation(articulation)
        pose = truth.body_pose(a.name)
        q = truth.joint_position(a.name)
        panel = world.model.geom(f"{a.name}/panel")
        return cls(a.name, a.joint, pose[:3, 3].copy(), pose[:3, :3] @ rot_z(q), site_local(world, a.handle_site),
                   float(2 * panel.size[1]), float(2 * panel.size[0]), a.open_range)

    def rotation(self, theta: float) -> np.ndarray:
        # The hinge axis is the door body's -z.
        return self.closed_rotation @ rot_z(-theta)

    def point(self, theta: float, local) -> np.ndarray:
        return self.hinge + self.rotation(theta) @ np.asarray(local, dtype=float)

    def handle(self, theta: float) -> np.ndarray:
        return self.point(theta, self.handle_local)

    def normal(self, theta: float) -> np.ndarray:
        """Outward normal of the door's front face (world, horizontal unit 3-vector)."""
        return self.rotation(theta) @ np.array([1.0, 0.0, 0.0])

    def angle_at(self, point: np.ndarray, most: float) -> float:
        """The door angle at which its face passes through ``point`` (clipped to [0, most])."""
        d = np.asarray(point, dtype=float) - self.hinge
        x, y = float(d @ self.normal(0.0)), float(d @ self.tangent(0.0))
        return float(np.clip(math.atan2(x, y), 0.0, most))

    def tangent(self, theta: float) -> np.ndarray:
        """Along the door's face from the hinge toward the handle (world, horizontal unit 3-vector)."""
        return self.rotation(theta) @ np.array([0.0, 1.0, 0.0])

    def panel(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """The outer face as a 2-D segment (world) at door angle theta."""
        a = self.point(theta, (self.thickness, 0.0, 0.0))[:2]
        return a, self.point(theta, (self.thickness, self.width, 0.0))[:2]

    def face_point(self, theta: float, along: float, z: float, out: float = 0.0) -> np.ndarray:
        """A point ``out`` metres in front of the outer face, ``along`` metres from the hinge, at
        height z (world)."""
        p = self.point(theta, (self.thickness + out, along, 0.0))
        p[2] = z
        return p


def _obstacles(world: World) -> np.ndarray:
    return np.concatenate([furniture_rects(world), wall_rects(world)])


def close_all(world: World) -> None:
    truth = world.ground_truth()
    for name in truth.index.articulations:
        set_joint(world, truth.articulation(name).joint, truth.articulation(name).open_range[0])


def moving_reaches(points_world: np.ndarray, approach_world: np.ndarray, base: tuple[float, float, float]
                   ) -> list[Reach] | None:
    """Solutions (base driving along its heading) for world points with world approach directions;
    None when any point is out of reach from ``base``."""
    tb = table(*HORIZONTAL)
    local = to_base(points_world, base)
    R = rot2(base[2])
    out = []
    for p, a in zip(local, approach_world, strict=True):
        found = solve_moving(tb, p, np.array([*(R.T @ a[:2]), 0.0]))
        if found is None:
            return None
        out.append(found[0])
    return out


def hook_pose(door: DoorGeometry, theta: float, dz: float = 0.0, along: float = 0.0, out: float = HOOK_OUT,
              side: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Grasp-centre point and gripper direction hooking the bar at door angle theta, the gripper
    coming from beyond the door's free edge (side 1) or from the hinge's side (side -1)."""
    local = door.handle_local + np.array([out, side * (-PAD_OFFSET + along), dz])
    return door.point(theta, local), -side * door.tangent(theta)[:2]


def arc_points(door: DoorGeometry, theta: float, side: int = 1, samples: int = 17
               ) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """The hooked grasp along the whole swing to ``theta``: points (samples, 3), gripper
    directions (samples, 2) and the door's panel at each sample (for standoff checks)."""
    thetas = np.linspace(0.0, theta, samples)
    hooks = [hook_pose(door, t, out=HOOK_OUT if t == 0 else 0.0, side=side) for t in thetas]
    return (np.array([h[0] for h in hooks]), np.array([h[1] for h in hooks]),
            [door.panel(t) for t in thetas])


def arc_standoff(door: DoorGeometry, theta: float, obstacles: np.ndarray, rng: np.random.Generator,
                 side: int = 1, stats: dict | None = None):
    """A base pose (`moving_standoff`) from which the hooked grasp can follow the swing to
    ``theta``, the arm pointing -23..+52 degrees off the arc's mean gripper direction; None if
    no candidate keeps clear of ``obstacles`` (F, 4 rectangles) and the door."""
    points, approach, panels = arc_points(door, theta, side)
    mean = -side * door.tangent(theta / 2)
    arm_dirs = [math.atan2(mean[1], mean[0]) + float(rng.uniform(-0.4, 0.9)) for _ in range(20)]
    return moving_standoff(table(*HORIZONTAL), points, approach, arm_dirs, obstacles, panels, rng,
                           arm0=(0.2, 0.5), forward_range=(-0.3, 1.2), tries=80, base_clearance=0.02, stats=stats)


def open_path(door: DoorGeometry, theta: float, dz: float = 0.0, along: float = 0.0, side: int = 1
              ) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    """`OpenDoor`'s six keyframes in the world: grasp-centre points (6, 3), gripper directions
    (6, 2) and whether the gripper is closed at each (the last two share the slide-out point)."""
    hook, direction = hook_pose(door, 0.0, dz, along, side=side)
    mid, mid_dir = hook_pose(door, theta / 2, dz, along, out=0.0, side=side)
    end, end_dir = hook_pose(door, theta, dz, along, out=0.0, side=side)
    t0, tf = side * door.tangent(0.0), side * door.tangent(theta)
    points = np.array([hook + 0.12 * t0, hook, mid, end, end + 0.12 * tf, end + 0.12 * tf])
    directions = np.array([direction, direction, mid_dir, end_dir, end_dir, end_dir])
    return points, directions, [False, True, True, True, True, False]


def open_keyframes(door: DoorGeometry, theta: float, base: tuple[float, float, float], dz: float = 0.0,
                   along: float = 0.0, side: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`open_path` as keyframes solved from ``base`` (base frame: positions, quaternions,
    gripper); raises RuntimeError when the arc is out of reach from there."""
    points, directions, closed = open_path(door, theta, dz, along, side)
    reaches = moving_reaches(points[:5], directions[:5], base)
    if reaches is None:
        raise RuntimeError("the handle's arc is out of reach from the standoff")
    return keyframes(list(zip([*reaches, reaches[-1]], closed, strict=True)))


def level_keyframes(points: np.ndarray, directions: np.ndarray, closed: list[bool],
                    base: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keyframes (base frame at ``base``) with the gripper level and pointing along each world
    direction, not solved for reach: the executor's IK, which may drive the base along its
    heading, finds the joints (for a base that stopped near, not at, a planned standoff)."""
    tb = table(*HORIZONTAL)
    R = rot2(base[2])
    quats = []
    for d in directions:
        local = R.T @ np.asarray(d, dtype=float)[:2]
        i = int(np.argmax(tb.rotations[:, :2, 0] @ (local / np.linalg.norm(local))))
        ref = tb.rotations[i, :2, 0]
        turn = math.atan2(local[1], local[0]) - math.atan2(ref[1], ref[0])
        quats.append(quaternion(rot_z(turn) @ tb.rotations[i]))
    return to_base(points, base), np.array(quats), np.array([1.0 if c else 0.0 for c in closed])


def push_line(door: DoorGeometry, theta0: float, along: float, until: float, z: float, end_out: float = -0.005
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`CloseDoor`'s push: from the open door's face (``along`` m from the hinge, 1 cm out) to
    ``end_out`` m before the closed face (5 mm past it: the expert knows where it is), ``until``
    m from the hinge, at height z: start, end (world) and the horizontal unit direction."""
    start = door.face_point(theta0, along, z, 0.01)
    end = door.face_point(0.0, until, z, end_out)
    direction = (end - start)[:2] / np.linalg.norm((end - start)[:2])
    return start, end, direction


def push_keyframe_points(start: np.ndarray, end: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The push's four keyframe points: 8 cm back along it, contact, shut, 10 cm back."""
    d3 = np.r_[direction, 0.0]
    return np.array([start - 0.08 * d3, start, end, end - 0.10 * d3])


def push_standoff(door: DoorGeometry, theta0: float, line: tuple[np.ndarray, np.ndarray, np.ndarray],
                  obstacles: np.ndarray, rng: np.random.Generator, stats: dict | None = None):
    """A base pose (`moving_standoff`) from which the closed gripper can follow the whole push,
    the arm pointing near the push or into the closed door; None if none keeps clear."""
    start, end, direction = line
    points = np.array([start + t * (end - start) for t in np.linspace(0.0, 1.0, 7)])
    d3 = np.r_[direction, 0.0]
    points = np.concatenate([[start - 0.08 * d3], points, [end - 0.10 * d3]])
    approach = np.repeat(direction[None], len(points), axis=0)
    angle = math.atan2(direction[1], direction[0])
    inward = -door.normal(0.0)
    dirs = [angle + float(rng.uniform(-0.6, 0.6)) for _ in range(8)] + [
        math.atan2(inward[1], inward[0]) + float(rng.uniform(-0.4, 0.4)) for _ in range(8)]
    return moving_standoff(table(*HORIZONTAL), points, approach, dirs, obstacles,
                           [door.panel(door.angle_at(p, theta0)) for p in points], rng, arm0=(0.03, 0.3),
                           forward_range=(-0.9, 1.2), tries=60, base_clearance=0.02, stats=stats)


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
        door = DoorGeometry.read(world, self.articulation(world))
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
        door = DoorGeometry.read(world, setup["articulation"])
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
        door = DoorGeometry.read(world, name)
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
        door = DoorGeometry.read(world, setup["articulation"])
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
