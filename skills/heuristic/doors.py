"""open_object(Y) and close_object(Y) for hinged doors (fridge, cabinet) from perception.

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

From that door model the motion is the scripted expert's (`worlds.door_geometry`, which both
plan with; it takes the door as an argument and reads no ground truth): a base pose from
which the hooked grasp can follow the whole swing with the base driving along its heading,
clear of the obstacles on the robot's map; a drive there; a second scan from close by, whose
door model gives the keyframes, level gripper poses along the swing that the executor's IK
reaches from the pose the base actually stopped at (driving along its heading where it must);
executed as the experts' are (`skills.slap.execution`). Afterwards a third scan checks that the
door has moved: fewer than ``closed_share`` of the handle points found before may remain where
the bar was, else the skill fails with "the door did not open" so that the executor retries.

Closing (`CloseHingedDoorSkill`) needs the door model its opening perceived (kept in
``ctx.state.doors``): the door's angle is measured from a scan (the angle whose panel has the most
masked points within ``panel_tolerance``), and the scripted expert's push follows: the closed
gripper touches the open door's face half-way along and pushes along a line that ends just past
the closed face near the free edge, from a base pose that reaches the whole line. Afterwards the
handle must be back where it was (at least ``back_share`` of its points: an open door leaves none
there, and the view after the push may be poorer than the one before the opening).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from perception.pointcloud import voxelize
from perception.scan import HeadScanConfig
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.heuristic.fronts import FrontConfig, receptacle_front
from skills.looking import masked_scan
from skills.motion.base_planner import BasePath, BasePlanner, GridMap
from skills.motion.follower import FollowerConfig, PathFollower
from skills.navigation import NavigationConfig, drive_to
from skills.slap.execution import ExecutionConfig, KeyframeExecutor, execute_keyframes
from skills.slap.skill import arm_obstacles
from skills.stowing import stow_arm
from worlds.door_geometry import (
    DoorGeometry,
    arc_standoff,
    level_keyframes,
    moving_reaches,
    open_path,
    push_keyframe_points,
    push_line,
    push_standoff,
)
from worlds.geometry import base_transform, pose_matrix, wrap_angle
from worlds.kinematics import JointState

HINGED = ("fridge", "cabinet")


@dataclass(frozen=True)
class DoorConfig:
    """Settings (lengths in m, angles in rad).

    open_angle: how far the door is swung (the success check asks for half its travel, ~57 deg
    on a fridge); door_thickness, bar_radius: assumed (not visible from the front);
    edge_margin: points this near the front's ends are not handle points (how far proud of the
    front a point must stand is the front finder's ``front.handle_offset``); min_handle_points: fewer means no handle
    was seen; obstacle_radius: map obstacles within this of the hinge constrain the standoff;
    standoff_rounds: base poses tried in turn when the drive to one cannot be planned;
    face_tolerance: after the drive the base turns in place to within this of the standoff's
    heading (the drive stops within 2 degrees, and the swing's keyframes are reached by driving
    up to a metre along the heading: 2 degrees put the last of them 3 cm across it, past the
    arm's reach where the wheels do not slide sideways);
    closed_share, back_share, panel_tolerance: see the module docstring; min_panel_points: with
    fewer on the best panel the door is taken to be where the opening left it (``open_angle``);
    push_along, push_until: where the closing push starts on the open door and ends on the closed
    one (shares of the width from the hinge); push_end_out: the push stops this far before the
    perceived closed face (a door within a couple of degrees of shut counts as closed, and a face
    estimated 1-2 cm out would otherwise have the gripper push against the carcass); execution:
    how the opening's keyframes are followed (exactly, as the experts': the hooked bar must stay
    on its arc; but a held keyframe up to 3 cm out of reach, the swing's end or the slide off the
    bar, is followed as far as the arm reaches and the bar let go there: the base stops a
    centimetre or two off its standoff, and the last keyframe is a metre's drive away, traced 7-15
    mm out of reach in three unseen apartments); push_execution: the closing push's keyframes may
    be met within 2 cm and 8 degrees (the door resists the gripper at the end of the push);
    clear_push_start: the closing's standoff must also let the arm move from stowed to the push's
    first keyframe clear of the scan (traced: a cabinet door swung open toward a wall 41 cm from
    its hinge was pushed from between door and wall, where the wrist's turn out of its stowed
    pose swept the wall from every standoff drawn, and the closing failed on its first motion);
    push_standoffs: standoffs driven to in turn, each checked again from its own scan, before the
    closing gives up on a clear first motion;
    verify: whether to look after the motion.
    """

    open_angle: float = math.radians(74.0)
    door_thickness: float = 0.02
    bar_radius: float = 0.01
    edge_margin: float = 0.03
    min_handle_points: int = 10
    obstacle_radius: float = 3.0
    standoff_rounds: int = 4
    face_tolerance: float = math.radians(0.5)
    closed_share: float = 0.3
    back_share: float = 0.1
    panel_tolerance: float = 0.03
    min_panel_points: int = 60
    push_along: float = 0.58
    push_until: float = 0.82
    push_end_out: float = 0.02
    clear_push_start: bool = True
    push_standoffs: int = 3
    verify: bool = True
    seed: int = 0
    scan: HeadScanConfig = field(default_factory=HeadScanConfig)
    front: FrontConfig = field(default_factory=FrontConfig)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    execution: ExecutionConfig = field(default_factory=lambda: ExecutionConfig(pull_reach_slack=0.03,
                                                                               let_go_radius=0.02))
    push_execution: ExecutionConfig = field(default_factory=lambda: ExecutionConfig(
        keyframe_position_tolerance=0.02, keyframe_angle_tolerance=math.radians(8.0)))

    def __post_init__(self) -> None:
        if not 0 < self.open_angle < math.pi:
            raise ValueError(f"open_angle must be in (0, pi), got {self.open_angle}")
        if self.standoff_rounds < 1 or self.push_standoffs < 1:
            raise ValueError(f"standoff_rounds and push_standoffs must be >= 1, got {self.standoff_rounds} and "
                             f"{self.push_standoffs}")
        if self.face_tolerance <= 0:
            raise ValueError(f"face_tolerance must be > 0 rad, got {self.face_tolerance}")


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


def perceive_door(xyz: np.ndarray, grid: GridMap, viewpoint, config: DoorConfig | None = None
                  ) -> PerceivedDoor:
    """The door of the receptacle whose masked points (N, 3, odometry) are ``xyz``, seen from
    ``viewpoint`` (x, y); raises ValueError when no front with a handle is in view."""
    config = config or DoorConfig()
    front = receptacle_front(xyz, grid, viewpoint, config.front)
    if front is None:
        raise ValueError("no side in view has a handle and free floor")
    normal, centre = np.asarray(front.normal, dtype=float), np.asarray(front.centre, dtype=float)
    tangent = np.array([-normal[1], normal[0]])
    pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
    s, t = (pts[:, :2] - centre) @ normal, (pts[:, :2] - centre) @ tangent
    near, far = config.front.handle_offset
    proud = (s > near) & (s < far)
    handle = proud & (np.abs(t) < front.width / 2 - config.edge_margin)
    if handle.sum() < config.min_handle_points:
        raise ValueError(f"only {int(handle.sum())} handle points on the front (need {config.min_handle_points})")
    along = float(np.median(t[handle]))
    out = float(np.percentile(s[handle], 95)) - config.bar_radius
    bar = np.array([*(centre + out * normal + along * tangent), float(np.median(pts[handle, 2]))])
    side = -1.0 if along > 0 else 1.0
    hinge_xy = centre + side * front.width / 2 * tangent - config.door_thickness * normal
    return PerceivedDoor(np.array([*hinge_xy, 0.0]), normal, -side * tangent, front.width, bar, pts[handle])


def obstacle_rects(grid: GridMap, centre: np.ndarray, radius: float, door: DoorGeometry | None = None,
                   swept: float = 0.0) -> np.ndarray:
    """(F, 4) boxes (x0, y0, x1, y1) of the map's blocked cells within ``radius`` of ``centre``,
    without the cells ``door`` sweeps between closed and ``swept`` rad (the door itself, seen
    open: the standoff checks keep the base clear of the moving panel instead)."""
    cells = np.argwhere(grid.blocked)
    x0 = grid.origin[0] + cells[:, 0] * grid.resolution
    y0 = grid.origin[1] + cells[:, 1] * grid.resolution
    rects = np.column_stack([x0, y0, x0 + grid.resolution, y0 + grid.resolution])
    mid = (rects[:, :2] + rects[:, 2:]) / 2
    keep = np.linalg.norm(mid - np.asarray(centre, dtype=float)[:2], axis=1) <= radius
    if door is not None and swept > 0:
        v = mid - door.hinge[:2]
        out, along = v @ door.normal(0.0)[:2], v @ door.tangent(0.0)[:2]
        angle = np.arctan2(out, along)
        keep &= ~((np.hypot(out, along) <= door.width + 0.08) & (angle > -0.1) & (angle < swept + 0.15))
    return rects[keep]


def _points_near(xyz: np.ndarray, reference: np.ndarray, radius: float = 0.03) -> int:
    """How many of the points (N, 3) lie within ``radius`` of any reference point (M, 3)."""
    if len(xyz) == 0 or len(reference) == 0:
        return 0
    distance, _ = cKDTree(reference).query(xyz, distance_upper_bound=radius)
    return int(np.count_nonzero(distance < radius))


def _free_near(planner: BasePlanner, pose: tuple[float, float, float], reaches,
               shifts=(0.05, 0.1, 0.15, 0.2)) -> tuple[float, float, float] | None:
    """``pose`` or the nearest pose shifted along its heading or sideways by up to 0.2 m that the
    planner finds free and from which ``reaches(pose)`` still holds: the standoff search keeps
    2 cm from the door's exact panel, the map's 5 cm cells and driving margin want more."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    candidates = [(0.0, 0.0)] + [(a * d, b * d) for d in shifts for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    for forward, left in candidates:
        shifted = (x + c * forward - s * left, y + s * forward + c * left, yaw)
        if planner.valid(*shifted) and reaches(shifted):
            return shifted
    return None


def _drive_to_first(ctx: SkillContext, argument: str, config: DoorConfig, propose, reaches, failure: str
                    ) -> tuple[float, float, float]:
    """Drive to the first proposed base pose (``propose()``: a `MovingStandoff` or None), or a
    free pose next to it (`_free_near`), that a path leads to, over ``config.standoff_rounds``
    proposals."""
    tried = 0
    for _ in range(config.standoff_rounds):
        found = propose()
        if found is None:
            continue
        planner = base_planner(ctx, config.navigation.planner)
        pose = _free_near(planner, tuple(float(v) for v in found.pose), reaches)
        if pose is None:
            continue
        tried += 1
        try:
            drive_to(ctx, pose, config.navigation, [argument])
        except SkillFailure as err:
            if err.kind != FailureKind.UNREACHABLE:
                raise
            continue
        _face(ctx, pose[2], config.face_tolerance)
        return pose
    raise SkillFailure(FailureKind.UNREACHABLE, f"{failure} ({tried} drives tried)")


def _face(ctx: SkillContext, heading: float, tolerance: float) -> None:
    """Turn in place to within ``tolerance`` of ``heading`` (see `DoorConfig.face_tolerance`).
    A turn that stops early (the base touching something) leaves the base where it stopped:
    the keyframes are solved from there and the executor reports what it cannot reach."""
    here = ctx.robot.proprioception().base_pose
    fine = FollowerConfig(max_linear=0.1, max_angular=0.4, position_tolerance=0.02, heading_tolerance=tolerance)
    PathFollower(ctx.robot, fine).follow(BasePath((here, (here[0], here[1], heading))))


def _handle_points_seen(ctx: SkillContext, argument: str, door: PerceivedDoor, config: DoorConfig) -> int:
    """A new masked scan's points within 3 cm of where the handle points were when it was closed."""
    return _points_near(masked_scan(ctx, argument, config.scan)[0], door.handle_points)


def _push_start_clear(ctx: SkillContext, cloud, scanned_from: JointState, point: np.ndarray,
                      direction: np.ndarray, execution: ExecutionConfig):
    """A test of standoffs: whether from a base pose the arm, stowed as it is now, moves to the
    push's first keyframe (``point`` with the gripper level along ``direction``, odometry frame)
    clear of the scan ``cloud`` (odometry frame, taken with the robot at ``scanned_from``), as
    `_execute` will check it there."""
    stowed = ctx.robot.proprioception().joints
    executor = KeyframeExecutor(ctx.robot, ctx.ik, ctx.arm, execution)
    sparse = voxelize(cloud, 0.02, backend="numpy")

    def clear(pose: tuple[float, float, float]) -> bool:
        positions, quats, _ = level_keyframes(point[None], direction[None], [True], pose)
        target = base_transform(pose) @ pose_matrix(positions[0], quats[0])
        obstacles = arm_obstacles(sparse, scanned_from, positions[0], pose)
        return executor.first_motion_clear(target, replace(stowed, base=tuple(pose)), obstacles)

    return clear


def _execute(ctx: SkillContext, cloud, keyframes: tuple[np.ndarray, np.ndarray, np.ndarray],
             base: tuple[float, float, float], execution: ExecutionConfig, details: dict) -> None:
    """Run keyframes (base frame at ``base``), the first motion checked against the scan
    ``cloud``; stow the arm after; raise SkillFailure (with ``details``) when they fail."""
    positions, quats, grip = keyframes
    obstacles = arm_obstacles(cloud, ctx.robot.proprioception().joints, positions[0], base)
    result = execute_keyframes(ctx.robot, ctx.ik, ctx.arm, positions, quats, grip, base, obstacles, execution)
    details["keyframes_reached"] = result.reached
    if not result.success:
        raise SkillFailure(result.kind, result.detail, **details)
    stow_arm(ctx, holding=ctx.state.held is not None)


def door_angle(door: DoorGeometry, xyz: np.ndarray, tolerance: float, most: float = 2.0) -> tuple[float, int]:
    """The door angle (rad, 1 degree steps in [0, most]) whose outer face has the most of the
    points (N, 3) within ``tolerance`` between 0.2 and 1.5 m up, and that count."""
    pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
    pts = pts[(pts[:, 2] > 0.2) & (pts[:, 2] < 1.5), :2]
    best = (0.0, -1)
    for theta in np.radians(np.arange(0.0, math.degrees(most) + 1e-9, 1.0)):
        a, b = door.panel(float(theta))
        ab = b - a
        t = np.clip((pts - a) @ ab / (ab @ ab), 0.0, 1.0)
        count = int((np.linalg.norm(pts - (a + t[:, None] * ab), axis=1) < tolerance).sum())
        if count > best[1]:
            best = (float(theta), count)
    return best


@dataclass
class _HingedDoorSkill:
    """What the door skills share: their settings, the arguments they serve, timing."""

    config: DoorConfig = field(default_factory=DoorConfig)
    verb: str = ""

    def handles(self, argument: str) -> bool:
        return argument in HINGED

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._body(ctx, argument))

    def _body(self, ctx: SkillContext, argument: str) -> dict:
        raise NotImplementedError


@dataclass
class OpenHingedDoorSkill(_HingedDoorSkill):
    """open_object(Y) for a fridge or cabinet from perception (see the module docstring)."""

    verb: str = "open_object"

    def _door(self, ctx: SkillContext, argument: str) -> tuple[PerceivedDoor, object]:
        xyz, cloud = masked_scan(ctx, argument, self.config.scan)
        try:
            door = perceive_door(xyz, ctx.world_model.obstacles(), ctx.robot.proprioception().base_pose[:2],
                                 self.config)
        except ValueError as err:
            raise SkillFailure(FailureKind.NOT_FOUND, f"the {argument}'s door ({err})") from None
        return door, cloud

    def _body(self, ctx: SkillContext, argument: str) -> dict:
        if not self.handles(argument):
            raise SkillFailure(FailureKind.NO_SKILL,
                               f"this skill opens hinged doors ({', '.join(HINGED)}), not {argument!r}")
        if ctx.state.held is not None:
            raise SkillFailure(FailureKind.HANDS_FULL,
                               f"the gripper holds the {ctx.state.held}: opening a door needs it empty")
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        door, cloud = self._door(ctx, argument)
        stow_arm(ctx)
        geometry = door.geometry(cfg.door_thickness)
        obstacles = obstacle_rects(ctx.world_model.obstacles(), door.hinge, cfg.obstacle_radius)
        path, directions, _ = open_path(geometry, cfg.open_angle)
        standoff = _drive_to_first(ctx, argument, cfg, lambda: arc_standoff(geometry, cfg.open_angle, obstacles, rng),
                                   lambda pose: moving_reaches(path[:5], directions[:5], pose) is not None,
                                   f"no base pose reaches the {argument} door's swing")
        # From close by, the handle is measured again and the keyframes come from where the base
        # stopped. Beside the door's swing the front can be in view too obliquely to be judged a
        # front again (traced: 67 degrees off a fridge's front, whose handle the first look had
        # found); the first look's door and cloud, in the same odometry frame, are then used.
        remeasured = True
        try:
            door, cloud = self._door(ctx, argument)
        except SkillFailure:
            remeasured = False
        base = ctx.robot.proprioception().base_pose
        details = {"standoff": list(standoff), "bar": door.bar.tolist(), "hinge": door.hinge.tolist(),
                   "remeasured": remeasured,
                   "heading_error_deg": math.degrees(wrap_angle(base[2] - standoff[2]))}
        _execute(ctx, cloud, level_keyframes(*open_path(door.geometry(cfg.door_thickness), cfg.open_angle), base),
                 base, cfg.execution, details)
        if cfg.verify:
            details["handle_points_left"] = left = _handle_points_seen(ctx, argument, door, cfg)
            if left > cfg.closed_share * len(door.handle_points):
                raise SkillFailure(FailureKind.BLOCKED, "the door did not open (its handle is still where it was)",
                                   **details)
        ctx.state.opened.add(argument)
        ctx.state.doors[argument] = door
        return details


@dataclass
class CloseHingedDoorSkill(_HingedDoorSkill):
    """close_object(Y) for a fridge or cabinet this agent opened (see the module docstring)."""

    verb: str = "close_object"

    def _body(self, ctx: SkillContext, argument: str) -> dict:
        cfg = self.config
        door = ctx.state.doors.get(argument)
        if not isinstance(door, PerceivedDoor):
            raise SkillFailure(FailureKind.NO_SKILL,
                               f"no door model of the {argument}: this skill closes doors the agent opened")
        geometry = door.geometry(cfg.door_thickness)
        xyz, cloud = masked_scan(ctx, argument, cfg.scan)
        scanned_from = ctx.robot.proprioception().joints
        theta0, support = self._angle(geometry, xyz)
        details: dict = {"door_angle_deg": math.degrees(theta0), "panel_points": support}
        if theta0 < math.radians(5.0):
            ctx.state.opened.discard(argument)
            return {**details, "already_closed": True}
        line, points = self._push(door, geometry, theta0)
        stow_arm(ctx, holding=ctx.state.held is not None)
        rng = np.random.default_rng(cfg.seed)
        obstacles = obstacle_rects(ctx.world_model.obstacles(), door.hinge, cfg.obstacle_radius, geometry, theta0)
        directions = np.repeat(line[2][None], len(points), axis=0)
        start_clear = _push_start_clear(ctx, cloud, scanned_from, points[0], directions[0], cfg.push_execution)

        def pushes(pose: tuple[float, float, float]) -> bool:
            return moving_reaches(points, directions, pose) is not None and (
                not cfg.clear_push_start or start_clear(pose))

        for tries in range(1, cfg.push_standoffs + 1):
            details["standoff"] = list(_drive_to_first(
                ctx, argument, cfg, lambda t=theta0, push=line: push_standoff(geometry, t, push, obstacles, rng),
                pushes,
                f"no base pose reaches the {argument} door's push"
                + (" with a clear first motion" if cfg.clear_push_start else "")))
            xyz, cloud = masked_scan(ctx, argument, cfg.scan)
            theta0, _ = self._angle(geometry, xyz)
            line, points = self._push(door, geometry, theta0)
            base = ctx.robot.proprioception().base_pose
            # Seen from the standoff itself, what stands in the first motion's way is seen best
            # (traced: the wall it struck had been hidden behind the open door).
            if not cfg.clear_push_start or _push_start_clear(
                    ctx, cloud, ctx.robot.proprioception().joints, points[0], directions[0], cfg.push_execution)(base):
                break
            details["standoffs_refused"] = tries
        else:
            raise SkillFailure(FailureKind.COLLISION, f"from none of {cfg.push_standoffs} standoffs could the arm move "
                               "to the push's start clear of what it saw", **details)
        _execute(ctx, cloud, level_keyframes(points, directions, [True] * len(points), base), base,
                 cfg.push_execution, details)
        if cfg.verify:
            details["handle_points_back"] = back = _handle_points_seen(ctx, argument, door, cfg)
            if back < cfg.back_share * len(door.handle_points):
                raise SkillFailure(FailureKind.BLOCKED, "the door did not close (its handle is not back)", **details)
        ctx.state.opened.discard(argument)
        return details

    def _angle(self, geometry: DoorGeometry, xyz: np.ndarray) -> tuple[float, int]:
        """The door's angle from masked points (the opening's angle when too little of it shows)."""
        theta, support = door_angle(geometry, xyz, self.config.panel_tolerance)
        return (theta if support >= self.config.min_panel_points else self.config.open_angle), support

    def _push(self, door: PerceivedDoor, geometry: DoorGeometry, theta0: float):
        """The push line (start, end, direction) from door angle ``theta0`` and its keyframe points."""
        cfg = self.config
        line = push_line(geometry, theta0, cfg.push_along * door.width, cfg.push_until * door.width, door.bar[2],
                         cfg.push_end_out)
        return line, push_keyframe_points(*line)
