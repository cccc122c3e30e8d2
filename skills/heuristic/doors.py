"""open_object(Y) for hinged doors (fridge, cabinet): hook the perceived handle and swing the door.

The learned skill's hook misses the slot between a door and its bar handle by 1-2 cm (the bar
stands 4 cm proud, so the rear finger has about a centimetre to spare) and its later keyframes
leave the arc by several centimetres; a door needs the handle's position to a few millimetres.
This skill measures it instead, from a head scan with the detector's mask of the receptacle:

* The front (`skills.heuristic.fronts.receptacle_front`): the face with a handle and free floor.
  A single door covers the whole front of every fridge and cabinet in the vocabulary.
* The bar: the masked points standing 2.5-8 cm proud of the front, away from its ends. Its
  axis lies ``bar_radius`` behind the farthest of them (the camera sees the bar's front), at
  their median height and position along the face.
* The hinge: at the end of the front farther from the handle (handles are mounted by the free
  edge), ``door_thickness`` behind the face.

From that door model the motion is the scripted expert's (`worlds.experts.doors`, whose geometry
and reach helpers take the door as an argument and read no ground truth here): a base pose from
which the hooked grasp can follow the whole swing with the base driving along its heading,
clear of the obstacles on the robot's map; a drive there; a second scan from close by, whose
door model gives the keyframes, level gripper poses along the swing that the executor's IK
reaches from the pose the base actually stopped at (driving along its heading where it must);
executed as the experts' are (`skills.slap.execution`). Afterwards a third scan checks that the
door has moved: fewer than ``closed_share`` of the handle points found before may remain where
the bar was, else the skill fails with "the door did not open" so that the executor retries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from perception.scan import HeadScanConfig
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.heuristic.common import NavigationConfig, drive_to, masked_scan, stow_arm
from skills.heuristic.fronts import FrontConfig, receptacle_front
from skills.motion.base_planner import BasePlanner, GridMap
from skills.slap.execution import ExecutionConfig, execute_keyframes
from skills.slap.skill import arm_obstacles
from worlds.experts.doors import DoorGeometry, arc_standoff, level_keyframes, open_path

HINGED = ("fridge", "cabinet")


@dataclass(frozen=True)
class DoorOpenConfig:
    """Settings (lengths in m, angles in rad).

    open_angle: how far the door is swung (the success check asks for half its travel, ~57 deg
    on a fridge); door_thickness, bar_radius: assumed (not visible from the front);
    handle_offset: how far proud of the front a point counts as the handle; edge_margin: points
    this near the front's ends are not handle points; min_handle_points: fewer means no handle
    was seen; obstacle_radius: map obstacles within this of the hinge constrain the standoff;
    standoff_rounds: base poses tried in turn when the drive to one cannot be planned;
    closed_share: see the module docstring; verify: whether to look after the swing.
    """

    open_angle: float = math.radians(74.0)
    door_thickness: float = 0.02
    bar_radius: float = 0.01
    handle_offset: tuple[float, float] = (0.025, 0.08)
    edge_margin: float = 0.03
    min_handle_points: int = 10
    obstacle_radius: float = 3.0
    standoff_rounds: int = 4
    closed_share: float = 0.3
    verify: bool = True
    seed: int = 0
    scan: HeadScanConfig = field(default_factory=HeadScanConfig)
    front: FrontConfig = field(default_factory=FrontConfig)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)

    def __post_init__(self) -> None:
        if not 0 < self.open_angle < math.pi:
            raise ValueError(f"open_angle must be in (0, pi), got {self.open_angle}")
        if not 0 < self.handle_offset[0] < self.handle_offset[1]:
            raise ValueError(f"handle_offset must be 0 < near < far, got {self.handle_offset}")
        if self.standoff_rounds < 1:
            raise ValueError(f"standoff_rounds must be >= 1, got {self.standoff_rounds}")


@dataclass(frozen=True)
class PerceivedDoor:
    """A closed hinged door as seen (odometry frame): the hinge on the floor, the front's outward
    normal, the direction along the face from the hinge to the handle, the front's width, the
    bar's axis point at the handle's height and the handle points it came from (N, 3)."""

    hinge: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    width: float
    bar: np.ndarray
    handle_points: np.ndarray

    def geometry(self, thickness: float, name: str = "perceived") -> DoorGeometry:
        """The expert's door model of this door (closed, opening outward about the hinge)."""
        x = np.array([self.normal[0], self.normal[1], 0.0])
        y = np.array([self.tangent[0], self.tangent[1], 0.0])
        rotation = np.column_stack([x, y, np.cross(x, y)])
        return DoorGeometry(name, name, self.hinge.copy(), rotation, rotation.T @ (self.bar - self.hinge),
                            self.width, thickness, (0.0, math.pi / 2))


def perceive_door(xyz: np.ndarray, grid: GridMap, viewpoint, config: DoorOpenConfig | None = None
                  ) -> PerceivedDoor:
    """The door of the receptacle whose masked points (N, 3, odometry) are ``xyz``, seen from
    ``viewpoint`` (x, y); raises ValueError when no front with a handle is in view."""
    config = config or DoorOpenConfig()
    front = receptacle_front(xyz, grid, viewpoint, config.front)
    if front is None:
        raise ValueError("no side in view has a handle and free floor")
    normal, centre = np.asarray(front.normal, dtype=float), np.asarray(front.centre, dtype=float)
    tangent = np.array([-normal[1], normal[0]])
    pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
    s, t = (pts[:, :2] - centre) @ normal, (pts[:, :2] - centre) @ tangent
    proud = (s > config.handle_offset[0]) & (s < config.handle_offset[1])
    handle = proud & (np.abs(t) < front.width / 2 - config.edge_margin)
    if handle.sum() < config.min_handle_points:
        raise ValueError(f"only {int(handle.sum())} handle points on the front (need {config.min_handle_points})")
    along = float(np.median(t[handle]))
    out = float(np.percentile(s[handle], 95)) - config.bar_radius
    bar = np.array([*(centre + out * normal + along * tangent), float(np.median(pts[handle, 2]))])
    side = -1.0 if along > 0 else 1.0
    hinge_xy = centre + side * front.width / 2 * tangent - config.door_thickness * normal
    return PerceivedDoor(np.array([*hinge_xy, 0.0]), normal, -side * tangent, front.width, bar, pts[handle])


def obstacle_rects(grid: GridMap, centre: np.ndarray, radius: float) -> np.ndarray:
    """(F, 4) boxes (x0, y0, x1, y1) of the map's blocked cells within ``radius`` of ``centre``."""
    cells = np.argwhere(grid.blocked)
    x0 = grid.origin[0] + cells[:, 0] * grid.resolution
    y0 = grid.origin[1] + cells[:, 1] * grid.resolution
    rects = np.column_stack([x0, y0, x0 + grid.resolution, y0 + grid.resolution])
    mid = (rects[:, :2] + rects[:, 2:]) / 2
    return rects[np.linalg.norm(mid - np.asarray(centre, dtype=float)[:2], axis=1) <= radius]


@dataclass
class OpenHingedDoorSkill:
    """open_object(Y) for a fridge or cabinet from perception (see the module docstring)."""

    config: DoorOpenConfig = field(default_factory=DoorOpenConfig)
    verb: str = "open_object"

    def handles(self, argument: str) -> bool:
        return argument in HINGED

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._body(ctx, argument))

    def _door(self, ctx: SkillContext, argument: str) -> tuple[PerceivedDoor, object]:
        xyz, cloud = masked_scan(ctx, argument, self.config.scan)
        try:
            door = perceive_door(xyz, ctx.world_model.obstacles(), ctx.robot.proprioception().base_pose[:2],
                                 self.config)
        except ValueError as err:
            raise SkillFailure(f"not found: the {argument}'s door ({err})") from None
        return door, cloud

    def _body(self, ctx: SkillContext, argument: str) -> dict:
        if argument not in HINGED:
            raise SkillFailure(f"this skill opens hinged doors ({', '.join(HINGED)}), not {argument!r}")
        if ctx.state.held is not None:
            raise SkillFailure(f"the gripper holds the {ctx.state.held}: opening a door needs it empty")
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        door, _ = self._door(ctx, argument)
        stow_arm(ctx)
        standoff = self._drive_to_standoff(ctx, argument, door, rng)
        door, cloud = self._door(ctx, argument)
        base = ctx.robot.proprioception().base_pose
        positions, quats, grip = level_keyframes(*open_path(door.geometry(cfg.door_thickness), cfg.open_angle),
                                                 base)
        joints = ctx.robot.proprioception().joints
        obstacles = arm_obstacles(cloud, joints, positions[0], base)
        result = execute_keyframes(ctx.robot, ctx.ik, ctx.arm, positions, quats, grip, base, obstacles, cfg.execution)
        details = {"standoff": list(standoff), "bar": door.bar.tolist(), "hinge": door.hinge.tolist(),
                   "keyframes_reached": result.reached}
        if not result.success:
            raise SkillFailure(result.reason, **details)
        stow_arm(ctx)
        if cfg.verify:
            remaining = self._handle_points_left(ctx, argument, door)
            details["handle_points_left"] = remaining
            if remaining > cfg.closed_share * len(door.handle_points):
                raise SkillFailure("blocked: the door did not open (its handle is still where it was)", **details)
        ctx.state.opened.add(argument)
        return details

    def _drive_to_standoff(self, ctx: SkillContext, argument: str, door: PerceivedDoor,
                           rng: np.random.Generator) -> tuple[float, float, float]:
        """Drive to the first base pose that reaches the whole swing and that a path leads to."""
        cfg = self.config
        geometry = door.geometry(cfg.door_thickness)
        obstacles = obstacle_rects(ctx.world_model.obstacles(), door.hinge, cfg.obstacle_radius)
        stats: dict = {}
        tried = 0
        for _ in range(cfg.standoff_rounds):
            found = arc_standoff(geometry, cfg.open_angle, obstacles, rng, stats=stats)
            if found is None:
                continue
            pose = tuple(float(v) for v in found.pose)
            planner = BasePlanner(ctx.world_model.grid(ctx.robot.proprioception().base_pose),
                                  config=cfg.navigation.planner)
            if not planner.valid(*pose):
                continue
            tried += 1
            try:
                drive_to(ctx, pose, cfg.navigation, [argument])
            except SkillFailure as failure:
                if not failure.reason.startswith("unreachable"):
                    raise
                continue
            return pose
        raise SkillFailure(f"unreachable: no base pose reaches the {argument} door's swing "
                           f"({tried} drives tried; {stats})")

    def _handle_points_left(self, ctx: SkillContext, argument: str, door: PerceivedDoor) -> int:
        """Masked points now within 3 cm of where the handle points were."""
        xyz, _ = masked_scan(ctx, argument, self.config.scan)
        near = np.zeros(len(xyz), dtype=bool)
        for chunk in np.array_split(np.arange(len(xyz)), max(1, len(xyz) // 2000)):
            d = np.linalg.norm(xyz[chunk, None] - door.handle_points[None], axis=2)
            near[chunk] = (d < 0.03).any(axis=1)
        return int(near.sum())
