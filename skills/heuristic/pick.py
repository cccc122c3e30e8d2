"""pick_up(X) and take_from_human(X): grasp X from above (or from the side), lift, check the fingers hold it.

X is located by looking at where goto left it and detecting it; its mask and
depth give the grasp (`skills.heuristic.grasping`). Grasps are chosen by what
the arm can reach: a top-down grasp first (a side grasp first for tall objects,
like a bottle), the other when IK cannot reach the first; when neither reaches
from where the base stands, nearby base poses at each grasp's comfortable
distance are tried (the arm reaches 0.12-0.64 m out pointing down, 0.45-0.9 m
level). The arm approaches along a collision-checked motion (`skills.heuristic.ways_in`),
makes the final move (down, or along the arm), closes and lifts as high as what was
seen above allows (`skills.heuristic.lifting`); the grasp is believed to have
worked when the fingers stop short of closing (something is between them). The
world's success check judges it in evaluations.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from perception.maps import hidden_at
from perception.pointcloud import deproject, voxelize
from planner.vocabulary import VOCABULARY
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.heuristic.finding import FARTHER_LOOKS, HIDDEN_TOLERANCE, believed_position, find_in_view, look_from_farther
from skills.heuristic.grasping import (
    SIDE_MIN_HEIGHT,
    GraspConfig,
    GraspPlan,
    across_arm,
    pad_gap,
    plan_side,
    plan_tilted,
    plan_top_down,
    side_pointings,
    solve_downward,
    solve_side,
    surface_under,
)
from skills.heuristic.lifting import away_from, held_radius, in_from_under, lift_clear
from skills.heuristic.other_sides import other_side_standoffs
from skills.heuristic.ways_in import (
    LIFT_TOP,
    Way,
    back_along_axis,
    clear_approach,
    descent_opening,
    side_opening,
)
from skills.motion.base_planner import QUICK_SOLVE_ITERATIONS, BasePath, PlannerConfig
from skills.motion.follower import FollowerConfig, PathFollower
from skills.motion.ik import IKConfig, IKResult
from skills.motion.standoff import arm_direction, standoff_pose
from skills.navigation import NavigationConfig, drive_to
from skills.stowing import stow_arm
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand
from worlds.geometry import wrap_angle
from worlds.kinematics import JointState

# Base adjustments before a grasp are small and must be precise.
FINE_FOLLOWER = FollowerConfig(max_linear=0.1, max_angular=0.4, position_tolerance=0.008,
                               heading_tolerance=math.radians(0.6))
# Short base adjustments next to furniture (the base already stands close to it, maybe nearer than
# the driving margin after following a path to within a few centimetres): 2 cm of margin.
ADJUST_PLANNER = PlannerConfig(margin=0.02)
# The shortest container of something (m, as its points show it) taken from the side, so it can
# be poured from: the side grasp then closes 5.5 cm above the bottom seen, 1.5 cm below the top.
SPILLABLE_SIDE_MIN_HEIGHT = SIDE_MIN_HEIGHT + 0.015
# First try to reach without moving the base; then allow small corrections.
FIXED_BASE_IK = IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0)
PICK_IK = IKConfig(base_forward_limit=0.15, base_yaw_limit=0.35)


def reach_first(ctx: SkillContext, positions: list[np.ndarray], side: bool,
                closing: np.ndarray | None = None) -> tuple[int, JointState]:
    """The first of ``positions`` (in order of preference) the gripper reaches, level (``side``) or
    pointing down with the fingers along ``closing``: first without moving the base, then with a
    small base correction the base can drive (it is moved there). Returns the position's index and
    the joint state; raises SkillFailure when none is reachable."""
    joints = ctx.robot.proprioception().joints

    def solve(position: np.ndarray, start: JointState, config: IKConfig) -> IKResult:
        if side:
            return solve_side(ctx.ik, position, side_pointings(ctx.ik, start, position), start, config)
        return solve_downward(ctx.ik, position, closing, start, config)

    reason = ""
    for k, position in enumerate(positions):
        result = solve(position, joints, FIXED_BASE_IK)
        if result.success:
            return k, result.state
        reason = reason or result.reason
    here = joints.base
    planner = base_planner(ctx, ADJUST_PLANNER, here)
    for k, position in enumerate(positions):
        result = solve(position, joints, PICK_IK)
        if not result.success:
            continue
        pose = result.state.base
        if shift_problem(planner, here, pose) is not None:
            reason = "the base cannot shift into position"
            continue
        move_base_to(ctx, pose)
        again = solve(position, ctx.robot.proprioception().joints, FIXED_BASE_IK)
        return k, again.state if again.success else result.state
    # Out of reach from here: first drive straight along the heading until a position is abeam
    # (no turn needed), then stand closer (a wide surface's free spots beyond the arm), planning
    # the way there when a straight shift will not do (no room to turn in place).
    c, s_ = math.cos(here[2]), math.sin(here[2])
    for k, position in enumerate(positions):
        along = (position[0] - here[0]) * c + (position[1] - here[1]) * s_
        if abs(along) > MAX_SLIDE:
            continue
        pose = (here[0] + along * c, here[1] + along * s_, here[2])
        if planner.executable((here, pose)) is not None:
            continue
        result = solve(position, replace(joints, base=pose), FIXED_BASE_IK)
        if result.success:
            move_base_to(ctx, pose)
            again = solve(position, ctx.robot.proprioception().joints, PICK_IK)
            if again.success:
                move_base_to(ctx, again.state.base)
                return k, again.state
    planned = 0
    for k, position in enumerate(positions[:REPOSITION_TARGETS]):
        probe = GraspPlan(position, np.zeros(2) if closing is None else closing, 0.0, 0.0, False, side)
        for pose in reposition_poses(probe, here):
            if not planner.valid(*pose):
                continue
            straight = shift_problem(planner, here, pose) is None
            if not straight and planned >= REPOSITION_PLANS:
                continue
            result = solve(position, replace(joints, base=pose), FIXED_BASE_IK)
            if result.success:
                if straight:
                    move_base_to(ctx, pose)
                else:
                    planned += 1
                    quick = replace(ADJUST_PLANNER, solve_iterations=QUICK_SOLVE_ITERATIONS)
                    path = base_planner(ctx, quick, here).plan(here, pose)
                    if not path.ok or not PathFollower(ctx.robot, FINE_FOLLOWER).follow(path).reached:
                        here = ctx.robot.proprioception().base_pose
                        continue
                now = ctx.robot.proprioception().joints
                for config in (FIXED_BASE_IK, PICK_IK):
                    again = solve(position, now, config)
                    if again.success:
                        move_base_to(ctx, again.state.base)
                        return k, again.state
                return k, replace(result.state, base=now.base)
    raise SkillFailure(FailureKind.UNREACHABLE, f"no arm pose reaches there ({reason})")


# How many of reach_first's positions are tried from other base poses, and how many of those
# drives may need a planned path.
REPOSITION_TARGETS = 3
REPOSITION_PLANS = 2
# Longest straight drive (m) along the heading reach_first makes to bring a position abeam.
MAX_SLIDE = 0.6


# A side grasp needs this much arm extension (m) to approach along the arm.
SIDE_MIN_ARM = 0.05
# Base distances (m) from the object tried when no grasp reaches from where the base stands.
TOP_DOWN_DISTANCES = (0.5, 0.42, 0.58, 0.64)
SIDE_DISTANCES = (0.62, 0.55, 0.7, 0.78)
REPOSITION_ANGLES = (0.0, 0.3, -0.3, 0.6, -0.6, 0.9, -0.9)


def solve_grasp(ctx: SkillContext, grasp: GraspPlan, start: JointState, config: IKConfig) -> IKResult:
    """IK for a planned grasp from ``start`` (top-down, side or tilted), within ``config``'s base limits."""
    if grasp.side:
        pointings = side_pointings(ctx.ik, start, grasp.position, tilt=grasp.tilt) if grasp.pointing is None \
            else turned(grasp.pointing, POINTING_SPREAD)
        result = solve_side(ctx.ik, grasp.position, pointings, start, config, tilt=grasp.tilt)
        if result.success and result.state.arm < SIDE_MIN_ARM:
            return IKResult(False, result.state, result.position_error, result.angle_error, result.iterations,
                            "too close for a side grasp: no room to approach along the arm")
        return result
    return solve_downward(ctx.ik, grasp.position, grasp.closing, start, config)


# Turns (rad) of a grasp's required pointing tried in turn: the fingers close within a few
# degrees of the narrow side.
POINTING_SPREAD = (0.0, 0.1, -0.1, 0.2, -0.2)


def turned(direction: np.ndarray, angles: tuple[float, ...]) -> list[np.ndarray]:
    """The horizontal unit vector ``direction`` turned by each of ``angles`` (rad)."""
    base = math.atan2(direction[1], direction[0])
    return [np.array([math.cos(base + a), math.sin(base + a)]) for a in angles]


# |cos| above which a quarter-turned closing is as good as one already planned, and how much
# longer (m) than wide an object must be for the quarter turn to be another grasp (a sponge
# seen 5.7 x 8.9 cm).
SQUARE_PARALLEL = 0.9
SQUARE_MIN_EXTRA = 0.02


def plan_grasps(points: np.ndarray, joints: JointState, config: GraspConfig,
                support: float | None = None) -> list[GraspPlan]:
    """Grasps for an object's points in order of preference: top-down first, side first for
    objects at least ``side_first_height`` tall; after the first top-down grasp, one a quarter
    turn from it and one closing across the arm), a tilted grasp last (when ``config.tilted``: it
    reaches farther than a downward gripper, and what it holds is set down nearer and taken
    again, `PickUpSkill`). A side grasp comes twice: ``side_depth`` past the axis (the firmer
    hold), then on the axis, which the fingers may reach past a close neighbour when the deeper
    one would strike it. ``support``: the height of the surface the object stands on, where seen
    (`grasping.object_bottom`), for the top-down grasps: a flat object's lost sides (a sponge)
    put their pads above it; a side or tilted grasp's height is kept from the points seen
    (given the support, a cup of candies taken from the side 2.7 cm lower was then set down
    nowhere: place_on's unseen seed 103 found "no room" on the coffee table)."""
    heading = np.array([math.cos(joints.base[2]), math.sin(joints.base[2])])
    robot_xy = np.array(joints.base[:2])
    plans = [plan_top_down(points, robot_xy, config, round_closing=heading, support=support)]
    # Where the lift leaves no room above and the gripper slides in along the arm (`pushes_ahead`),
    # the fingers close across the arm; where those closing across the narrow side would come
    # down onto something beside the object (`descent_clear`: the end of a forearm beside a
    # sponge in a palm), a quarter turn from them, across its length, unless that is across the arm
    # or the object is about as long as it is wide (a round one's first closing is arbitrary: an
    # apple so taken from above instead of from the side went into a cabinet where its door's
    # push then found no clear way).
    across = across_arm(plans[0], points, heading, config)
    square = np.array([-plans[0].closing[1], plans[0].closing[0]])
    quarter = across_arm(plans[0], points, square, config)
    if (quarter is not None and quarter.width >= plans[0].width + SQUARE_MIN_EXTRA
            and (across is None or abs(float(across.closing @ square)) < SQUARE_PARALLEL)):
        plans.append(replace(quarter, turn_to=None))
    plans += [across] if across is not None else []
    tilted = []
    if config.tilted:
        with contextlib.suppress(ValueError):  # too wide for it
            tilted = [plan_tilted(points, robot_xy, config)]
    try:
        sides = [plan_side(points, robot_xy, config), plan_side(points, robot_xy, replace(config, side_depth=0.0))]
    except ValueError:
        return [*plans, *tilted]
    if plans[0].top - plans[0].bottom >= config.side_first_height:
        return [*sides, *plans, *tilted]
    return [*plans, *sides, *tilted]


def choose_grasp(ctx: SkillContext, plans: list[GraspPlan],
                 clear: Callable[[GraspPlan, JointState], bool] | None = None) -> tuple[GraspPlan, JointState]:
    """The first grasp, in order of preference, that the arm reaches and whose approach is
    ``clear`` (default: any): with the base where it stands, then with a small base correction,
    then from a nearby base pose at the grasp's comfortable distance that the base can drive to
    (the base is moved there; the reposition angles let a side grasp come in past clutter that
    blocks the straight approach). Raises SkillFailure when none does."""
    clear = clear or (lambda grasp, target: True)
    joints = ctx.robot.proprioception().joints
    here = joints.base
    planner = None
    reason = ""
    blocked = False
    for grasp in plans:
        for config in (FIXED_BASE_IK, PICK_IK):
            result = solve_grasp(ctx, grasp, joints, config)
            if result.success and config is PICK_IK:
                planner = planner or base_planner(ctx, ADJUST_PLANNER, here)
                problem = shift_problem(planner, here, result.state.base)
                if problem is not None:
                    reason = reason or f"the base cannot shift into position ({problem})"
                    continue
            if result.success and clear(grasp, result.state):
                move_base_to(ctx, result.state.base)
                return grasp, result.state
            blocked |= result.success
            reason = reason or result.reason
        planner = planner or base_planner(ctx, ADJUST_PLANNER, here)
        for pose in reposition_poses(grasp, here):
            if shift_problem(planner, here, pose) is not None:
                continue
            result = solve_grasp(ctx, grasp, replace(joints, base=pose), FIXED_BASE_IK)
            blocked |= result.success
            if result.success and clear(grasp, result.state):
                move_base_to(ctx, pose)
                settled = solve_where_stopped(ctx, grasp, result.state, clear)
                if settled is not None:
                    return grasp, settled
                # Back to where the other poses and grasps were checked from, on the map as it is
                # now (the moves looked around).
                move_base_to(ctx, here)
                planner = base_planner(ctx, ADJUST_PLANNER, here)
    if blocked:
        # The arm reaches a grasp, but every approach to it runs into what was seen around the object.
        raise SkillFailure(FailureKind.BLOCKED,
                           "every grasp the arm reaches has its approach blocked by what is around the object")
    raise SkillFailure(FailureKind.UNREACHABLE, f"no arm pose reaches there ({reason})")


def solve_where_stopped(ctx: SkillContext, grasp: GraspPlan, checked: JointState,
                         clear: Callable[[GraspPlan, JointState], bool]) -> JointState | None:
    """The grasp solved again from where the base stopped after a reposition (within the
    follower's tolerance of the ``checked`` pose), its approach checked again; None when no
    solution from there is clear. A side grasp keeps the checked solution's pointing in the room
    first, so that the gripper comes in where the check let it: traced, a base 2 mm and 0.3
    degrees off the checked pose, solved afresh, turned the wrist 1.3 degrees, and the pre-grasp
    put the gripper's body over a plate beside the cup of candies."""
    now = ctx.robot.proprioception().joints
    planner = None
    kept = [replace(grasp, pointing=gripper_pointing(ctx, checked))] if grasp.side and grasp.pointing is None else []
    for plan in (*kept, grasp):
        for config in (FIXED_BASE_IK, PICK_IK):
            again = solve_grasp(ctx, plan, now, config)
            if not again.success:
                continue
            if not already_there(now.base, again.state.base):
                # Only a base correction needs the map.
                planner = planner or base_planner(ctx, ADJUST_PLANNER, now.base)
                if shift_problem(planner, now.base, again.state.base) is not None:
                    continue
            if clear(grasp, again.state):
                move_base_to(ctx, again.state.base)
                return again.state
    return None


def gripper_pointing(ctx: SkillContext, state: JointState) -> np.ndarray:
    """The horizontal unit direction from the wrist's yaw axis to the grasp centre at ``state``:
    where a level gripper points in the room."""
    frames = ctx.ik.kin.frame_poses(state, ("link_wrist_yaw", "link_grasp_center"))
    d = frames["link_grasp_center"][:2, 3] - frames["link_wrist_yaw"][:2, 3]
    return d / max(float(np.linalg.norm(d)), 1e-9)


def already_there(here: tuple[float, float, float], pose: tuple[float, float, float]) -> bool:
    """Whether ``pose`` is within 1 cm and 1 degree of ``here``: no base adjustment is made."""
    return math.hypot(pose[0] - here[0], pose[1] - here[1]) < 0.01 and abs(
        wrap_angle(pose[2] - here[2])) < math.radians(1)


def shift_waypoints(planner, here: tuple[float, float, float], pose: tuple[float, float, float]):
    """The short base adjustment from ``here`` to ``pose``: turn toward it, drive, turn to its heading."""
    heading = planner.body_heading(here[0], here[1], here[2], pose[0], pose[1])
    return (here, (pose[0], pose[1], heading), pose)


def shift_problem(planner, here: tuple[float, float, float], pose: tuple[float, float, float]) -> str | None:
    """Why the short base adjustment `move_base_to` makes from ``here`` to ``pose`` would fail on
    the map (None when it is clear or no move at all)."""
    return None if already_there(here, pose) else planner.executable(shift_waypoints(planner, here, pose))


def reposition_poses(grasp: GraspPlan, here: tuple[float, float, float]) -> list[tuple[float, float, float]]:
    """Standoff poses around the grasp at the distances its kind reaches comfortably, facing it
    from about the side the base is on; nearest to ``here`` first."""
    p = (float(grasp.position[0]), float(grasp.position[1]))
    angle = math.atan2(p[1] - here[1], p[0] - here[0])
    poses = [standoff_pose(p, (math.cos(angle + da), math.sin(angle + da)), d)
             for d in (SIDE_DISTANCES if grasp.side else TOP_DOWN_DISTANCES) for da in REPOSITION_ANGLES]
    return sorted(poses, key=lambda q: math.hypot(q[0] - here[0], q[1] - here[1]))


@dataclass(frozen=True)
class PickConfig:
    """grasp: grasp geometry; lift: how far (m) to raise after closing; held_width: least finger gap
    (m) that means something is held; obstacle_voxel: resolution (m) of the collision cloud;
    contact_tolerance: how far (m) short of the grasp the final move may stop on contact and still
    close; side_contact_tolerance: the same along the arm for a side grasp (the pads straddle a
    bottle's axis while they are less than its radius short).
    A failed grasp backs the gripper off (open, out along the approach, stowed) before it reports,
    so that a retry, or the next skill, starts from a safe pose. other_sides: when every grasp
    from where the base stands is blocked or out of reach, how many standoffs on other sides of
    the object are driven to and tried (0: none), each turned at least ``other_side_turn`` (rad)
    from the sides tried before; navigation: how the base drives there; bottom_from_support:
    take the surface seen around the object as its bottom where the object's lower part went
    unseen (`grasping.object_bottom`; not in a person's hand, which is no flat support).
    The approach keeps clear of everything seen, the object included; only the final move onto
    the grasp (straight down, or straight along the arm) goes unchecked."""

    grasp: GraspConfig = GraspConfig()
    lift: float = 0.15
    held_width: float = 0.004
    obstacle_voxel: float = 0.02
    contact_tolerance: float = 0.015
    side_contact_tolerance: float = 0.025
    other_sides: int = 2
    other_side_turn: float = math.radians(60.0)
    navigation: NavigationConfig = NavigationConfig()
    bottom_from_support: bool = True

    def __post_init__(self) -> None:
        if self.lift <= 0 or self.held_width < 0:
            raise ValueError("lift must be > 0 and held_width >= 0")


# How near (m) to where the object is believed to be a detection must lie to be taken as it: a
# false detection on the cup 25 cm from the cup of candies, in a look that missed the real one,
# was picked instead.
LOCATE_RADIUS = 0.15


def locate(ctx: SkillContext, name: str):
    """Look at the object's believed position; return (its points, the scene's other points).
    Hidden from here (under a shelf's next level), it is looked for from farther out and the base
    comes back (`look_from_farther`): the points are where they are in the odometry frame."""
    guess = believed_position(ctx, name)
    obs, near = find_in_view(ctx, name, guess, radius=LOCATE_RADIUS)
    if not near and obs is not None and hidden_at(obs.head, guess, HIDDEN_TOLERANCE):
        obs, near = look_from_farther(ctx, name, guess, FARTHER_LOOKS, NavigationConfig(),
                                      lambda: find_in_view(ctx, name, guess, radius=LOCATE_RADIUS))
    if not near:
        raise SkillFailure(FailureKind.NOT_FOUND, f"{name!r} is not visible from here")
    best = min(near, key=lambda d: float(np.linalg.norm(d.centroid - guess)))
    obj = deproject(obs.head, mask=best.mask, max_range=3.0).xyz.astype(float)
    scene = deproject(obs.head, mask=~best.mask, max_range=2.5)
    scene_xyz = voxelize(scene, PickConfig().obstacle_voxel, backend="numpy").xyz.astype(float)
    own = ctx.world_model.occupancy.self_mask(scene_xyz, obs.proprio.joints)
    scene_xyz = scene_xyz[~own]
    return obj, np.concatenate([scene_xyz, mapped_tops(ctx, obj, scene_xyz, obs.proprio.joints)])


# How far (m) around the base the map's furniture tops join the collision cloud: the retracted
# wrist stands 0.3 m out, its gripper and bracket 0.1 m more, and the head camera looking at the
# object leaves that near ring out of view. Farther out the map's tops may be stale (its top is
# the highest point ever seen in a cell: a cup set down 14 cm nearer left its old cells 0.99 m
# high, hidden behind it, and blocked the fingers' way past it). How far (m) from the object's
# points a cell must lie to count (the object's own cells are its top).
MAPPED_TOPS_RADIUS = 0.45
MAPPED_TOPS_CLEAR = 0.05


def mapped_tops(ctx: SkillContext, obj: np.ndarray, scene: np.ndarray, joints: JointState) -> np.ndarray:
    """The occupancy map's furniture tops around the base (`OccupancyMap.top_points`) in the
    cells the current view leaves empty, away from the object, for the arm's collision checks:
    traced, a lift rising with the arm retracted over a kitchen counter's edge, out of the head
    camera's view, met the counter's top with the bracket under the wrist. Where the camera sees
    now, its points are kept instead: a cell's centre stands up to half a cell off an edge (a
    bowl's cells, 2.5 cm wider than its rim, blocked the way past it to a cup behind)."""
    occupancy = ctx.world_model.occupancy
    tops = occupancy.top_points(np.asarray(joints.base[:2]), MAPPED_TOPS_RADIUS)
    if len(tops) == 0:
        return tops
    seen = np.zeros(occupancy.config.shape, dtype=bool)
    ix, iy, inside = occupancy.cells(np.concatenate([scene[:, :2], obj[:, :2]]))
    seen[ix[inside], iy[inside]] = True
    tops = tops[~occupancy.value_at(seen, tops[:, :2])]
    if len(obj) and len(tops):
        gap, _ = cKDTree(obj[:, :2]).query(tops[:, :2])
        tops = tops[gap > MAPPED_TOPS_CLEAR]
    return tops[~occupancy.self_mask(tops, joints)]


def move_base_to(ctx: SkillContext, pose: tuple[float, float, float]) -> None:
    """A short base adjustment (drive along the heading, then turn), checked on the map."""
    here = ctx.robot.proprioception().base_pose
    if already_there(here, pose):
        return
    planner = base_planner(ctx, ADJUST_PLANNER, here)
    waypoints = shift_waypoints(planner, here, pose)
    problem = planner.executable(waypoints)
    if problem is not None:
        raise SkillFailure(FailureKind.UNREACHABLE, f"the base cannot shift into position ({problem})")
    result = PathFollower(ctx.robot, FINE_FOLLOWER).follow(BasePath(waypoints))
    if not result.reached:
        raise SkillFailure(FailureKind.BLOCKED, f"base adjustment failed ({result.reason})")


def pick_object(ctx: SkillContext, name: str, points: np.ndarray, obstacles: np.ndarray,
                config: PickConfig) -> dict:
    """Choose a grasp the arm reaches with a clear approach (`choose_grasp`, `clear_approach`),
    then approach, close and lift. Where ``config.bottom_from_support``, the surface seen around
    the object is its bottom if it lies clearly below the lowest point seen of it."""
    support = surface_under(points, obstacles) if config.bottom_from_support else None
    plans = plan_grasps(points, ctx.robot.proprioception().joints, config.grasp, support)
    ways: list[Way | None] = []

    def clear(grasp: GraspPlan, target: JointState) -> bool:
        ways.append(clear_approach(ctx, grasp, target, points, obstacles, config))
        return ways[-1] is not None

    grasp, target = choose_grasp(ctx, plans, clear)
    # choose_grasp returns the last grasp and joints it found clear: that check's way in.
    way = next(w for w in reversed(ways) if w is not None)
    return execute_grasp(ctx, name, grasp, target, points, obstacles, config, way)


def execute_grasp(ctx: SkillContext, name: str, grasp: GraspPlan, target: JointState, points: np.ndarray,
                  obstacles: np.ndarray, config: PickConfig, way: Way) -> dict:
    """From a reachable grasp and its clear ``way`` in (`clear_approach`): approach clear of
    everything seen, make the final move (down, or along the arm for a side grasp), close, lift
    and check the fingers hold something."""
    # The fingers keep their opening on the way (the collision check models them as they are) and
    # open wide only at the pre-grasp.
    pre, high, clutter = way
    if high is not None:
        unfold = ctx.arm.move_to(high, clutter)
        if not unfold.success:
            raise SkillFailure(FailureKind.UNREACHABLE, unfold.reason)
    approach = ctx.arm.move_to(pre, clutter)
    if not approach.success:
        raise SkillFailure(FailureKind.UNREACHABLE, approach.reason)
    # Coming down, fingers opened just enough miss what is around the object; coming from the
    # side, fully open fingers close on the object's axis unless they would sweep a neighbour.
    if grasp.side:
        opening = side_opening(ctx, grasp, pre, target, obstacles) or GRIPPER_OPEN
    else:
        opening = descent_opening(ctx, grasp, pre, target)
    ctx.robot.step(RobotCommand(gripper=opening), duration=1.0)
    final = ctx.arm.move_to(target, None, gripper=opening)
    short = float(np.linalg.norm(ctx.ik.forward(ctx.robot.proprioception().joints)[:3, 3] - grasp.position))
    # Stopping a little short of the grasp is contact (a fingertip on the support, a hand, a rim):
    # the pads are then still around the object, so close there.
    if not final.success and short > (config.side_contact_tolerance if grasp.side else config.contact_tolerance):
        _back_off(ctx, pre)
        raise SkillFailure(FailureKind.BLOCKED,
                           f"could not {'reach around' if grasp.side else 'descend to'} the grasp, "
                           f"stopped {short * 1000:.0f} mm short ({final.reason})")
    if grasp.turn_to is not None:
        _turn_fingers(ctx, grasp, opening)
    ctx.robot.step(RobotCommand(gripper=GRIPPER_CLOSED), duration=1.5)
    width = ctx.robot.proprioception().gripper_width
    around = away_from(obstacles, grasp.position, held_radius(points, grasp.position), grasp.bottom, grasp.top)
    ctx.arm.move_to(lift_clear(ctx, target, around, config.lift), None, gripper=GRIPPER_CLOSED)
    width = ctx.robot.proprioception().gripper_width
    if width < config.held_width:
        _back_off(ctx, replace(pre, lift=ctx.robot.proprioception().joints.lift))
        raise SkillFailure(FailureKind.GRASP_MISSED, "the fingers closed on nothing")
    ctx.state.held = name
    ctx.state.held_drop = float(grasp.position[2] - grasp.bottom)
    ctx.state.held_radius = held_radius(points, grasp.position)
    ctx.state.held_top = float(max(0.0, grasp.top - grasp.position[2]))
    ctx.state.held_side = grasp.side
    return {"grasp": [float(v) for v in grasp.position], "rim": grasp.rim, "side": grasp.side,
            "tilt": grasp.tilt, "depth": grasp.depth, "bottom": grasp.bottom, "finger_gap": width}


def _turn_fingers(ctx: SkillContext, grasp: GraspPlan, opening: float) -> None:
    """Turn the open fingers, in place around the object, to close along ``grasp.turn_to``
    (`across_arm`), when their pads clear the object's reach (`TURN_CLEARANCE` to spare) and
    the arm reaches that closing without moving the base; else they close as they are."""
    if pad_gap(ctx.ik, opening) / 2 < grasp.reach_radius + TURN_CLEARANCE:
        return
    turned = solve_downward(ctx.ik, grasp.position, grasp.turn_to, ctx.robot.proprioception().joints, FIXED_BASE_IK)
    if turned.success:
        ctx.arm.move_to(replace(turned.state, gripper=opening), None, gripper=opening)


# How much room (m) the open pads must leave beyond an object's reach to turn around it.
TURN_CLEARANCE = 0.01


def _back_off(ctx: SkillContext, pre: JointState) -> None:
    """After a failed final move: open the fingers, return to the pre-grasp (straight back up or
    out along the arm, the way the gripper came) and stow the arm."""
    ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.0)
    ctx.arm.move_to(pre, None, gripper=GRIPPER_OPEN)
    stow_arm(ctx)


class PickUpSkill:
    verb = "pick_up"

    def __init__(self, config: PickConfig | None = None) -> None:
        self.config = config or PickConfig()

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._run(ctx, argument))

    def _run(self, ctx: SkillContext, name: str) -> dict:
        """A pick, stowed; taken once more when the object slips out of the fingers while the
        arm comes in (traced: a bowl taken by its wall 7.7 cm from its centre held through the
        lift and fell as the arm retracted), so that the skill reports what it holds."""
        if ctx.state.held is not None:
            raise SkillFailure(FailureKind.HANDS_FULL, f"already holding {ctx.state.held!r}")
        details = self._pick_and_stow(ctx, name)
        if self._still_held(ctx):
            return details
        self._let_go_of_nothing(ctx)
        try:
            details = {**self._pick_and_stow(ctx, name), "slipped_while_stowing": True}
        except SkillFailure as again:
            raise SkillFailure(again.kind, f"{again.detail} (taken again after the {name} slipped out of the gripper "
                               "while the arm came in)", **again.details) from None
        if self._still_held(ctx):
            return details
        self._let_go_of_nothing(ctx)
        raise SkillFailure(FailureKind.GRASP_LOST,
                           f"the {name} slipped out of the gripper while the arm came in, twice")

    def _still_held(self, ctx: SkillContext) -> bool:
        return ctx.robot.proprioception().gripper_width >= self.config.held_width

    @staticmethod
    def _let_go_of_nothing(ctx: SkillContext) -> None:
        """Open the fingers that closed on nothing and forget the object as held."""
        ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.0)
        ctx.state.held, ctx.state.held_side = None, False
        stow_arm(ctx)

    def _pick_and_stow(self, ctx: SkillContext, name: str) -> dict:
        points, obstacles = locate(ctx, name)
        config = self.config
        if name in VOCABULARY.spillable:
            # Held from above, the gripper's palm would cover the mouth: a container of something
            # is taken from the side, as a person would, so that it can be poured from. Traced: the
            # 9 cm cup of candies showed 7.7 cm of points (the eroded mask lost its bottom cm), was
            # too short for the usual side grasp, was taken from above and poured nothing.
            config = replace(config, grasp=replace(config.grasp, side_first_height=SIDE_MIN_HEIGHT,
                                                   side_min_object_height=SPILLABLE_SIDE_MIN_HEIGHT))
        try:
            details = pick_object(ctx, name, points, obstacles, config)
        except SkillFailure as failure:
            if failure.kind not in (FailureKind.BLOCKED, FailureKind.UNREACHABLE) or self.config.other_sides <= 0:
                raise
            details = self._from_other_sides(ctx, name, config, failure)
        if details["tilt"]:
            # Held tilted, the object could not be wiped with nor poured from: it is set down
            # within a downward gripper's reach and taken again, never tilted this time. Where no
            # free support lies nearer, it stays held as taken from the side (place_on sets it
            # down with the gripper level: a mug at the back of a counter was so delivered).
            if self._reseat(ctx, name, details, obstacles, self._nearer_shifts(ctx, details)):
                # Folded high over the base, the gripper hides the object from the head camera.
                stow_arm(ctx)
                ctx.arm.move_to(replace(ctx.robot.proprioception().joints, lift=LOOK_LIFT), None, gripper=GRIPPER_OPEN)
                points, obstacles = locate(ctx, name)
                untilted = replace(config, grasp=replace(config.grasp, tilted=False))
                details = {**pick_object(ctx, name, points, obstacles, untilted), "regrasped": True}
        elif details["side"] and details["depth"] < config.grasp.side_depth and self._reseat(
                ctx, name, details, obstacles, (RESEAT_SHIFT,)):
            points, obstacles = locate(ctx, name)
            details = {**pick_object(ctx, name, points, obstacles, config), "reseated": True}
        if ctx.state.held is not None:
            in_from_under(ctx, away_from(obstacles, np.asarray(details["grasp"]), ctx.state.held_radius,
                                          float(details["bottom"]), float(details["grasp"][2]) + ctx.state.held_top))
        stow_arm(ctx, holding=True)
        return details

    def _from_other_sides(self, ctx: SkillContext, name: str, config: PickConfig, first: SkillFailure) -> dict:
        """No grasp from here could be made (``first``: blocked or out of reach): drive to
        standoffs on other sides of the object (`skills.heuristic.other_sides`) and try from each
        in turn; the first pick's details, with the pose it was made from. When none serves, the
        failure is ``first``'s kind, its detail followed by what each side said."""
        poses = other_side_standoffs(ctx, believed_position(ctx, name), self.config.other_sides,
                                     self.config.other_side_turn, self.config.navigation.planner)
        tried = []
        for pose in poses:
            stow_arm(ctx)
            try:
                drive_to(ctx, pose, self.config.navigation, [name])
                points, obstacles = locate(ctx, name)
                return {**pick_object(ctx, name, points, obstacles, config), "other_side": list(pose)}
            except SkillFailure as again:
                if again.kind not in (FailureKind.BLOCKED, FailureKind.UNREACHABLE, FailureKind.NOT_FOUND):
                    raise
                tried.append(again.reason)
        raise SkillFailure(first.kind, f"{first.detail} (and from {len(tried)} other side(s): "
                           f"{'; '.join(tried) or 'no free standoff'})")

    @staticmethod
    def _nearer_shifts(ctx: SkillContext, details: dict) -> tuple[float, ...]:
        """How far (m) toward the base to set down an object taken tilted, most first: to where a
        downward gripper reaches comfortably (`REGRASP_REACH` out from the base), then by less."""
        joints = ctx.robot.proprioception().joints
        out = float((np.asarray(details["grasp"][:2]) - np.asarray(joints.base[:2])) @ arm_direction(joints.base[2]))
        most = out - REGRASP_REACH
        return tuple(float(v) for v in np.arange(most, RESEAT_SHIFT - 1e-9, -0.04)) or (RESEAT_SHIFT,)

    def _reseat(self, ctx: SkillContext, name: str, details: dict, scene: np.ndarray,
                shifts: tuple[float, ...]) -> bool:
        """Set the object just taken down again nearer the base, by the first of ``shifts`` (m)
        that puts it on its support and clear of what stood beside it, let go and back out along
        the gripper's axis; whether it did. The belief of where the object is moves with it.
        Held on its axis (a neighbour kept the fingers from going deeper), the pads squeeze the
        near half of a bottle, which slides out of them on the way (traced: the finger gap shrank
        from 5.2 to 3.8 cm over a 2 m drive, and the bottle fell as the arm swung it into a
        fridge); moved away from the neighbour, it is taken again past its axis. Taken tilted
        (`plan_tilted`), it is set down within a downward gripper's reach."""
        lifted = ctx.robot.proprioception().joints
        tilt = float(details.get("tilt", 0.0))
        outward = arm_direction(lifted.base[2])
        bottom = support_height(scene, np.asarray(details["grasp"][:2]), float(details["bottom"]))
        if bottom is None:
            return False
        for shift in shifts:
            if lifted.arm - shift < RESEAT_BACK_OUT * math.cos(tilt):
                continue
            spot = np.asarray(details["grasp"][:2]) - shift * outward
            near = np.linalg.norm(scene[:, :2] - spot, axis=1)
            support = (near < RESEAT_SUPPORT_RADIUS) & (np.abs(scene[:, 2] - bottom) < 0.015)
            in_way = (near < 0.04) & (scene[:, 2] > bottom + 0.02) & (scene[:, 2] < bottom + 0.3)
            if support.sum() >= 5 and not in_way.any():
                break
        else:
            return False
        ctx.arm.move_to(replace(lifted, arm=lifted.arm - shift), None, gripper=GRIPPER_CLOSED)
        # Down to the height it was taken at (plus a few millimetres): lower, the fingertips
        # would meet the support as they open.
        moved = ctx.robot.proprioception().joints
        drop = float(ctx.ik.forward(moved)[2, 3]) - (float(details["grasp"][2]) + SET_DOWN_ABOVE)
        ctx.arm.move_to(replace(moved, lift=moved.lift - drop), None, gripper=GRIPPER_CLOSED)
        ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.0)
        ctx.state.held, ctx.state.held_side = None, False
        belief = believed_position(ctx, name)
        ctx.state.target, ctx.state.target_position = name, np.array([*(belief[:2] - shift * outward), belief[2]])
        now = ctx.robot.proprioception().joints
        ctx.arm.move_to(back_along_axis(now, RESEAT_BACK_OUT, tilt), None, gripper=GRIPPER_OPEN)
        ctx.arm.move_to(replace(ctx.robot.proprioception().joints, lift=min(LIFT_TOP, now.lift + 0.1)), None,
                        gripper=GRIPPER_OPEN)
        return True


def support_height(scene: np.ndarray, xy: np.ndarray, bottom: float) -> float | None:
    """The height (m) of the surface an object stood on at ``xy``: the top of the scene's points
    around it (within 12 cm) from 8 cm below its estimated ``bottom`` to 1 cm above it (a ball's
    bottom is hidden from the camera and estimated a few centimetres high); None when too few
    points show it."""
    near = np.linalg.norm(scene[:, :2] - xy, axis=1) < 0.12
    level = scene[near & (scene[:, 2] > bottom - 0.08) & (scene[:, 2] < bottom + 0.01), 2]
    return float(np.percentile(level, 90)) if len(level) >= 10 else None


# How far (m) toward the base an object held on its axis is set down to be taken again, and how
# far the open fingers back out along the arm after letting it go.
RESEAT_SHIFT = 0.08
RESEAT_BACK_OUT = 0.12
# How near (m) a spot to set an object down must have 5 points of its support: a table seen
# obliquely from the head shows 4 within 3 cm of spots on it (traced on a 0.5 m table 0.7-0.8 m
# out), and the smallest objects set down so are 6-8 cm across.
RESEAT_SUPPORT_RADIUS = 0.04
# How far (m) above the height it was taken at an object is set down again (it drops onto its support).
SET_DOWN_ABOVE = 0.003
# How far out (m) from the base an object taken tilted is set down: where a downward gripper
# reaches comfortably (0.12-0.64 m).
REGRASP_REACH = 0.55
# Lift height (m) of the folded arm while the head looks at the object set down: a driving stow's.
LOOK_LIFT = 0.35

# In the person's cupped hand an object's lower part is hidden and the visible bottom is not a
# support: the pads close lower (1.5 cm above the bottom seen, not 2.2 cm), and a fingertip
# meeting the (soft) hand stops the descent. At 0.5 cm above it the fingertips of a sponge's
# grasp across its length came down onto the hand's rims, 1-1.5 cm above the palm, and stopped
# 16-36 mm short (traced, unseen seeds 105 and 108). The hand is held out where the person
# stands: no other side of it is driven to.
TAKE_CONFIG = PickConfig(grasp=GraspConfig(min_height=0.015, tilted=False), other_sides=0, bottom_from_support=False)


class TakeFromHumanSkill(PickUpSkill):
    """The same grasp choice, of an object resting in the person's open hand."""

    verb = "take_from_human"

    def __init__(self, config: PickConfig | None = None) -> None:
        super().__init__(config or TAKE_CONFIG)
