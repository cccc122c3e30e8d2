"""Building blocks the heuristic skills share: looking around, looking at a point, planning on
the robot's map with what it carries, driving to a pose with re-planning, looking again from
farther out, stowing the arm."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from perception.pointcloud import PointCloud
from perception.scan import HeadScanConfig, head_scan, mask_channel, scan_cloud, settle_head
from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.motion.base_planner import QUICK_SOLVE_ITERATIONS, BasePath, BasePlanner, Footprint, GridMap, PlannerConfig
from skills.motion.follower import PathFollower
from worlds.control import RobotCommand
from worlds.joint_limits import HEAD_PAN_RANGE
from worlds.observation import Observation

HEAD_HEIGHT = 1.3
# All around at two tilts, far (furniture, the person) and near (table tops, the floor); the
# second row sweeps back the way the first came, so each view is a short turn from the last.
SEARCH_PANS = np.linspace(1.4, -3.8, 8)
SEARCH_POSES = tuple((pan, tilt) for tilt, pans in ((-0.3, SEARCH_PANS), (-0.7, SEARCH_PANS[::-1])) for pan in pans)
# How long (s) a look waits for the head to arrive and stand still: a swing across the whole pan
# range (5.2 rad) takes 2.9 s, and with 1.5 s the first view of each search row was taken
# halfway there (at pan -0.9 instead of 1.4), so the robot's left was never looked at. Settling
# ends the wait as soon as the head is there.
HEAD_SETTLE_TIMEOUT = 4.0
# Steeply down, all around: the floor within a metre of the base, which the search poses miss
# (where an object the gripper lost lies).
NEAR_FLOOR_POSES = tuple((pan, -1.1) for pan in SEARCH_PANS)
STOW_ARM = {"arm": 0.0, "wrist_yaw": 3.0, "wrist_pitch": -0.5, "wrist_roll": 0.0}
# Slack (m) added to a held object's measured radius, and the height below its bottom down to which
# furniture counts as in its way, when the base plans with it.
PAYLOAD_SLACK = 0.02
PAYLOAD_CLEARANCE = 0.03
# Where an object hidden from close by is looked for instead (m out from it; `look_from_farther`)
# and how far (m) in front of it the depth at its pixel must be for it to count as hidden.
FARTHER_LOOKS = (0.9, 1.2)
HIDDEN_TOLERANCE = 0.1


@dataclass(frozen=True)
class NavigationConfig:
    """replans: how often a blocked drive is re-planned after looking around again."""

    replans: int = 3
    planner: PlannerConfig = PlannerConfig()

    def __post_init__(self) -> None:
        if self.replans < 0:
            raise ValueError("replans must be >= 0")


def arm_direction(yaw: float) -> np.ndarray:
    """The horizontal unit vector the arm extends along for a base heading ``yaw``: the
    Stretch's arm reaches out to the base's right."""
    return np.array([math.cos(yaw - math.pi / 2), math.sin(yaw - math.pi / 2)])


def _grasp_in_base(ctx: SkillContext, joints) -> np.ndarray:
    """The grasp centre at ``joints`` in the base frame (m)."""
    grasp = ctx.ik.forward(joints)[:3, 3]
    x, y, yaw = joints.base
    dx, dy = grasp[0] - x, grasp[1] - y
    return np.array([math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy, grasp[2]])


def carried_footprint(ctx: SkillContext) -> tuple[Footprint, float]:
    """The robot's footprint with the held object (if any) as its payload, where the arm holds it
    now, and the height (m) of the object's bottom less ``PAYLOAD_CLEARANCE`` (-inf when nothing
    is held). Held beside the base, an object sweeps a circle much wider than the base when it
    turns: this is what drove a bottle into a fridge's side before the planners knew of it."""
    if ctx.state.held is None:
        return Footprint(), -math.inf
    local = _grasp_in_base(ctx, ctx.robot.proprioception().joints)
    payload = (float(local[0]), float(local[1]), ctx.state.held_radius + PAYLOAD_SLACK)
    return Footprint(payload=payload), float(local[2] - ctx.state.held_drop - PAYLOAD_CLEARANCE)


def base_planner(ctx: SkillContext, config: PlannerConfig, here: tuple[float, float, float] | None = None
                 ) -> BasePlanner:
    """A planner on the robot's map around ``here`` (default: where the base stands). While an
    object is held it is part of the footprint, checked against the obstacles that reach its
    height: it passes over a table, not into a fridge or a wall (`carried_footprint`). The cells
    around the object where it hangs now are free on that map: it is there, so nothing else is
    (what the map holds there is the object itself, seen before it was taken)."""
    here = here or ctx.robot.proprioception().base_pose
    grid = ctx.world_model.grid(here)
    footprint, bottom = carried_footprint(ctx)
    if footprint.payload is None:
        return BasePlanner(grid, config=config)
    payload_grid = ctx.world_model.grid(here, above=bottom)
    now = footprint.points(*ctx.robot.proprioception().base_pose, footprint.payload_outline)[0]
    clear = footprint.payload[2] + config.margin + payload_grid.resolution
    payload_grid.blocked[_cells_within(payload_grid, now, clear)] = False
    return BasePlanner(grid, footprint, config, payload_grid=payload_grid)


def _cells_within(grid: GridMap, centre: np.ndarray, radius: float) -> np.ndarray:
    """Mask of the grid cells whose centres lie within ``radius`` of ``centre``."""
    nx, ny = grid.blocked.shape
    xs = grid.origin[0] + (np.arange(nx) + 0.5) * grid.resolution
    ys = grid.origin[1] + (np.arange(ny) + 0.5) * grid.resolution
    return (xs[:, None] - centre[0]) ** 2 + (ys[None, :] - centre[1]) ** 2 <= radius ** 2


def observe_views(ctx: SkillContext, poses: Sequence[tuple[float, float]], queries: Sequence[str]) -> int:
    """Point the head at each (pan, tilt), update the world model; returns detections made."""
    config = HeadScanConfig(timeout=HEAD_SETTLE_TIMEOUT)
    found = 0
    for pan, tilt in poses:
        obs, _ = settle_head(ctx.robot, float(pan), float(tilt), config)
        found += len(ctx.world_model.update(obs, queries))
    return found


def look_around(ctx: SkillContext, queries: Sequence[str]) -> int:
    return observe_views(ctx, SEARCH_POSES, queries)


def head_angles_to(ctx: SkillContext, point: np.ndarray) -> tuple[float, float]:
    """Pan and tilt that point the head camera at ``point`` (odometry frame), approximately."""
    x, y, yaw = ctx.robot.proprioception().base_pose
    dx, dy = point[0] - x, point[1] - y
    local_x = math.cos(-yaw) * dx - math.sin(-yaw) * dy
    local_y = math.sin(-yaw) * dx + math.cos(-yaw) * dy
    pan = math.atan2(local_y, local_x)
    if pan > HEAD_PAN_RANGE[1]:
        pan -= 2 * math.pi
    tilt = -math.atan2(HEAD_HEIGHT - point[2], math.hypot(local_x, local_y))
    return float(np.clip(pan, *HEAD_PAN_RANGE)), float(np.clip(tilt, -1.5, 0.7))


def look_at(ctx: SkillContext, point: np.ndarray, queries: Sequence[str]):
    """Observe with the head pointed at ``point``; returns the observation and detections."""
    pan, tilt = head_angles_to(ctx, point)
    obs, _ = settle_head(ctx.robot, pan, tilt, HeadScanConfig(timeout=HEAD_SETTLE_TIMEOUT))
    return obs, ctx.world_model.update(obs, queries)


def believed_position(ctx: SkillContext, name: str) -> np.ndarray:
    """Where ``name`` is believed to be: the position the last goto refined, if it went there,
    else the mapped instance most likely real; SkillFailure when it was never seen."""
    if ctx.state.target == name and ctx.state.target_position is not None:
        return np.asarray(ctx.state.target_position, dtype=float)
    mapped = ctx.world_model.best_instance(name, np.array(ctx.robot.proprioception().base_pose[:2]))
    if mapped is None:
        raise SkillFailure(FailureKind.NOT_FOUND, f"{name!r} has not been seen; goto it first")
    return mapped.position


# Where find_in_view points the head on successive looks: at the guess, a little lower, higher.
LOOK_HEIGHTS = (0.0, -0.1, 0.1, 0.0)


def find_in_view(ctx: SkillContext, name: str, guess: np.ndarray, radius: float = 0.5, tries: int = 3,
                 needed: int = 1):
    """Look toward ``guess`` (a little lower and higher on retries, at most ``tries`` looks) until
    ``needed`` looks have detected ``name`` within ``radius`` of it; returns the last observation
    and those looks' detections (empty unless ``needed`` looks saw it)."""
    obs = None
    near: list = []
    seen = 0
    for dz in LOOK_HEIGHTS[:tries]:
        obs, detections = look_at(ctx, np.asarray(guess) + np.array([0.0, 0.0, dz]), [name])
        found = [d for d in detections
                 if d.centroid is not None and np.linalg.norm(d.centroid[:2] - np.asarray(guess)[:2]) < radius]
        near += found
        seen += bool(found)
        if seen == needed:
            return obs, near
    return obs, []


def look_from_farther(ctx: SkillContext, name: str, position: np.ndarray, distances: Sequence[float],
                      navigation: NavigationConfig, look: Callable[[], tuple[Observation | None, list]]
                      ) -> tuple[Observation | None, list]:
    """For ``name`` hidden from where the base stands: drive out to each of ``distances`` (m
    from ``position``, on the line from it through the base, the heading kept) in turn and
    ``look()`` there (returns an observation and detections); at the first look that detects
    it, drive back and return that look. (None, []) when none did (the base then stays at the
    last pose it reached). What hides an object on a shelf's lower level from close by, the
    level above, lets the head see under it from farther out."""
    here = ctx.robot.proprioception().base_pose
    away = np.asarray(here[:2], dtype=float) - np.asarray(position[:2], dtype=float)
    if np.linalg.norm(away) < 1e-6:
        return None, []
    away /= np.linalg.norm(away)
    planner = base_planner(ctx, navigation.planner, here)
    for distance in distances:
        pose = (float(position[0] + distance * away[0]), float(position[1] + distance * away[1]), here[2])
        if not planner.valid(*pose):
            continue
        try:
            drive_to(ctx, pose, navigation, [name])
        except SkillFailure as failure:
            if failure.kind != FailureKind.UNREACHABLE:
                raise
            continue
        obs, found = look()
        if found:
            drive_to(ctx, here, navigation, [name])
            return obs, found
    return None, []


# A level gripper holding something from the side points along the arm: with the arm in, the
# object hangs 0.41 m out from the axle beside the base and sweeps a circle 0.98 m across when
# the base turns. Turned to point backwards (this wrist yaw), it hangs over the base's rear
# corner, 0.15 m out: the footprint the base plans with is then hardly wider than the base.
TUCK_YAW = -math.pi / 2
# Held level: wrist pitch and roll within this (rad) of zero; tucked only where that leaves the
# object at least this much (m) less beyond the base's rectangle (`overhang`).
LEVEL_TOLERANCE = 0.35
# A side grasp tilted down up to this (rad; the tilted grasp's 0.7 rad) is tucked too: an apple
# taken so from under a shelf's next level and not set down again stuck out 0.5 m beside the
# base, and no path left the living room.
TUCK_MAX_TILT = 0.8
TUCK_GAIN = 0.05


def overhang(centre: np.ndarray, radius: float, box: tuple[float, float, float] = Footprint().box) -> float:
    """How far (m) a held object's disc (``centre`` in the base frame, ``radius``) reaches
    beyond the base's rectangle ``box`` (x from, x to, half width; `Footprint`)."""
    x0, x1, half = box
    dx = max(x0 - (centre[0] - radius), centre[0] + radius - x1, 0.0)
    dy = max(abs(centre[1]) + radius - half, 0.0)
    return math.hypot(dx, dy)


def _held_turn_clear(ctx: SkillContext, yaw: float, samples: int = 9) -> bool:
    """Whether the held object, turned with the wrist from where it is to ``yaw``, stays off
    what the map has at its height (the obstacles above its bottom, as the base planner checks
    it; the cells around where it hangs now are free: it is there)."""
    joints = ctx.robot.proprioception().joints
    footprint, bottom = carried_footprint(ctx)
    radius = footprint.payload[2]
    grasp = ctx.ik.forward(joints)[:3, 3]
    grid = ctx.world_model.grid(joints.base, above=bottom)
    blocked = grid.blocked.copy()
    blocked[_cells_within(grid, grasp[:2], radius + grid.resolution)] = False
    for value in np.linspace(joints.wrist_yaw, yaw, samples)[1:]:
        centre = ctx.ik.forward(replace(joints, wrist_yaw=float(value)))[:3, 3]
        if np.any(blocked & _cells_within(grid, centre[:2], radius)):
            return False
    return True


def _turn_wrist(ctx: SkillContext, yaw: float) -> None:
    ctx.robot.step(RobotCommand(wrist_yaw=yaw), duration=0.1)
    _wait(ctx, lambda j: abs(j.wrist_yaw - yaw) < 0.05, 6.0)


def tuck_held(ctx: SkillContext) -> float | None:
    """With something held from the side (level, or tilted down up to `TUCK_MAX_TILT`), turn it
    to point backwards (`TUCK_YAW`) for driving where that leaves it `TUCK_GAIN` less beyond the
    base (`overhang`) and the turn is clear on the map; the wrist yaw it had (for
    `untuck_held`), or None when it was not turned."""
    if ctx.state.held is None:
        return None
    joints = ctx.robot.proprioception().joints
    if not -TUCK_MAX_TILT < joints.wrist_pitch < LEVEL_TOLERANCE or abs(joints.wrist_roll) >= LEVEL_TOLERANCE:
        return None
    radius = carried_footprint(ctx)[0].payload[2]
    now = overhang(_grasp_in_base(ctx, joints), radius)
    tucked = overhang(_grasp_in_base(ctx, replace(joints, wrist_yaw=TUCK_YAW)), radius)
    if tucked > now - TUCK_GAIN or not _held_turn_clear(ctx, TUCK_YAW):
        return None
    _turn_wrist(ctx, TUCK_YAW)
    return float(joints.wrist_yaw)


def untuck_held(ctx: SkillContext, yaw: float) -> bool:
    """Turn a tucked object back to the wrist ``yaw`` it was held at (the skills that act with
    it, and the learned ones' proprioception, know that posture), where that turn is clear on
    the map; whether it was turned."""
    if ctx.state.held is None or not _held_turn_clear(ctx, yaw):
        return False
    _turn_wrist(ctx, yaw)
    return True


# The lift (m) a held object is stowed at, high enough for it to pass over furniture.
STOW_HELD_LIFT = 0.9


def stow_arm(ctx: SkillContext, holding: bool = False) -> None:
    """Arm in for driving. Empty-handed the wrist folds over the base; holding something, the
    wrist stays as it is (the object hangs clear beside the base) and the lift goes high enough
    for the object to pass over furniture."""
    joints = ctx.robot.proprioception().joints
    lift = max(joints.lift, STOW_HELD_LIFT) if holding else max(joints.lift, 0.35)
    ctx.robot.step(RobotCommand(lift=lift), duration=0.1)
    raised = _wait(ctx, lambda j: abs(j.lift - lift) < 0.01, 6.0)
    if holding:
        if not raised:
            # Blocked above (a shelf's next level over the arm): in first, where the lift stopped, then up.
            ctx.robot.step(RobotCommand(lift=ctx.robot.proprioception().joints.lift, arm=0.0), duration=0.1)
            _wait(ctx, lambda j: j.arm < 0.01, 6.0)
            ctx.robot.step(RobotCommand(lift=lift), duration=0.1)
            _wait(ctx, lambda j: abs(j.lift - lift) < 0.01, 6.0)
        ctx.robot.step(RobotCommand(arm=0.0), duration=0.1)
        _wait(ctx, lambda j: j.arm < 0.01, 6.0)
        return
    ctx.robot.step(RobotCommand(**STOW_ARM), duration=0.1)
    _wait(ctx, lambda j: j.arm < 0.01 and abs(j.wrist_yaw - STOW_ARM["wrist_yaw"]) < 0.05, 6.0)


def _wait(ctx: SkillContext, done, timeout: float) -> bool:
    t = 0.0
    while t < timeout:
        if done(ctx.robot.proprioception().joints):
            return True
        ctx.robot.step(duration=0.1)
        t += 0.1
    return False


def drive_to(ctx: SkillContext, goal: tuple[float, float, float], config: NavigationConfig | None = None,
             queries: Sequence[str] = ()) -> BasePath:
    """Plan on the robot's map and drive to ``goal``; look around and re-plan when blocked."""
    config = config or NavigationConfig()
    reason = ""
    for _ in range(config.replans + 1):
        planner = base_planner(ctx, config.planner)
        start = ctx.robot.proprioception().base_pose
        if not planner.valid(*start) and (_step_clear(ctx, planner) or _escape(ctx, config.planner)):
            start = ctx.robot.proprioception().base_pose
        path = planner.plan(start, goal)
        if not path.ok:
            raise SkillFailure(FailureKind.UNREACHABLE, path.reason)
        result = PathFollower(ctx.robot).follow(path)
        if result.reached:
            return path
        reason = result.reason
        if result.fault:
            raise SkillFailure(FailureKind.PHYSICS_FAULT, reason)
        look_around(ctx, queries)
    raise SkillFailure(FailureKind.BLOCKED, f"{reason} (after {config.replans} re-plans)")


# Straight moves (m along the heading, backwards first) tried to step off a start pose that the
# map, seen closer since, puts within the planner's margin of an obstacle.
CLEARING_STEPS = (-0.1, 0.1, -0.2, 0.2, -0.3, 0.3)


def _step_clear(ctx: SkillContext, planner: BasePlanner) -> bool:
    """Drive straight (along the heading) to the nearest pose the planner's margin accepts, on a
    move that only ever gains clearance: the robot stands where it is without touching
    anything, but the map, seen closer since, may put an obstacle within the margin (or in
    its 5 cm cells, under the base's edge), and a plan cannot start in collision. Whether it
    moved."""
    here = ctx.robot.proprioception().base_pose
    c, s = math.cos(here[2]), math.sin(here[2])
    for d in CLEARING_STEPS:
        t = np.linspace(0.0, 1.0, max(2, int(abs(d) / planner.config.check_step) + 1))
        poses = np.column_stack([here[0] + t * d * c, here[1] + t * d * s, np.full(len(t), here[2])])
        if planner.valid(*poses[-1]) and np.all(np.diff(planner.clearance_many(poses)) >= -1e-9):
            return PathFollower(ctx.robot).follow(BasePath((here, tuple(poses[-1])))).reached
    return False


# The escape from a start pose within the planner's margin: plans with no margin beyond the
# footprint, to the nearest pose the full margin accepts, this far (m) away at most, in rings.
ESCAPE_RADII = (0.15, 0.3, 0.45)
ESCAPE_DIRECTIONS = 16
ESCAPE_TRIES = 6


def _escape(ctx: SkillContext, config: PlannerConfig) -> bool:
    """Drive `escape_path`, if there is one; whether the robot moved."""
    path = escape_path(ctx, config)
    return path is not None and PathFollower(ctx.robot).follow(path).reached


def escape_path(ctx: SkillContext, config: PlannerConfig) -> BasePath | None:
    """Where no straight step clears the margin (a counter along the arm side: driving along
    the heading keeps the same clearance), a short way out planned with no margin beyond the
    footprint, which the pose the robot stands in still has, to the nearest pose that the full
    margin accepts (`ESCAPE_RADII`, facing as now or along the way out); None if there is none."""
    here = ctx.robot.proprioception().base_pose
    quick = min(config.solve_iterations, QUICK_SOLVE_ITERATIONS)
    relaxed = base_planner(ctx, replace(config, margin=0.0, solve_iterations=quick), here)
    strict = base_planner(ctx, config, here)
    if not relaxed.valid(*here):
        return None
    goals = []
    for radius in ESCAPE_RADII:
        for angle in np.linspace(0.0, 2 * math.pi, ESCAPE_DIRECTIONS, endpoint=False):
            x, y = here[0] + radius * math.cos(angle), here[1] + radius * math.sin(angle)
            goals += [pose for pose in ((x, y, here[2]), (x, y, float(angle))) if strict.valid(*pose)]
    for goal in goals[:ESCAPE_TRIES]:
        path = relaxed.plan(here, goal)
        if path.ok:
            return path
    return None


def masked_scan(ctx: SkillContext, target: str, scan: HeadScanConfig) -> tuple[np.ndarray, PointCloud]:
    """Head scan (its views added to the maps): the odometry-frame points the detector marks as
    ``target`` and the whole merged cloud (odometry frame, with the "mask" channel)."""
    result = head_scan(ctx.robot, scan)
    for view in result.views:
        ctx.world_model.update(view)
    cloud = scan_cloud(result, scan, channels=mask_channel(ctx.world_model.detector, target, "mask"), frame="odom")
    return cloud.xyz[cloud.channels["mask"] >= 0.5], cloud
