"""Reaching a position with the arm, moving the base as little as it must: without moving it, with
a small correction, after a straight slide along the heading, or from a nearby standoff at the
grasp's comfortable distance. The short, precise base adjustments these make are checked on the
map with a narrow margin (the base stands close to furniture).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.heuristic.grasp_geometry import GraspPlan
from skills.heuristic.grasp_kinematics import side_pointings, solve_downward, solve_side
from skills.motion.base_planner import QUICK_SOLVE_ITERATIONS, BasePath, PlannerConfig
from skills.motion.follower import FollowerConfig, PathFollower
from skills.motion.ik import IKConfig, IKResult
from skills.motion.standoff import standoff_pose
from worlds.geometry import wrap_angle
from worlds.kinematics import JointState

# Base adjustments before a grasp are small and must be precise.
FINE_FOLLOWER = FollowerConfig(max_linear=0.1, max_angular=0.4, position_tolerance=0.008,
                               heading_tolerance=math.radians(0.6))
# Short base adjustments next to furniture (the base already stands close to it, maybe nearer than
# the driving margin after following a path to within a few centimetres): 2 cm of margin.
ADJUST_PLANNER = PlannerConfig(margin=0.02)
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
    solve = _reach_solver(ctx, side, closing)
    reason = ""
    for k, position in enumerate(positions):
        result = solve(position, joints, FIXED_BASE_IK)
        if result.success:
            return k, result.state
        reason = reason or result.reason
    planner = base_planner(ctx, ADJUST_PLANNER, joints.base)
    found, shift_blocked = _reach_with_correction(ctx, positions, solve, joints, planner)
    if shift_blocked:
        reason = "the base cannot shift into position"
    # Out of reach from here: first drive straight along the heading until a position is abeam
    # (no turn needed), then stand closer (a wide surface's free spots beyond the arm), planning
    # the way there when a straight shift will not do (no room to turn in place).
    found = (found or _reach_by_sliding(ctx, positions, solve, joints, planner)
             or _reach_from_nearby(ctx, positions, side, closing, solve, joints, planner))
    if found is None:
        raise SkillFailure(FailureKind.UNREACHABLE, f"no arm pose reaches there ({reason})")
    return found


# Solves for the gripper at a position from a start state within an IK config's base limits.
Solver = Callable[[np.ndarray, JointState, IKConfig], IKResult]


def _reach_solver(ctx: SkillContext, side: bool, closing: np.ndarray | None) -> Solver:
    """IK for the gripper at a position, level (``side``) or pointing down with the fingers along
    ``closing``."""
    def solve(position: np.ndarray, start: JointState, config: IKConfig) -> IKResult:
        if side:
            return solve_side(ctx.ik, position, side_pointings(ctx.ik, start, position), start, config)
        return solve_downward(ctx.ik, position, closing, start, config)

    return solve


def _reach_with_correction(ctx: SkillContext, positions: list[np.ndarray], solve: Solver, joints: JointState,
                           planner) -> tuple[tuple[int, JointState] | None, bool]:
    """The first position reached with a small base correction the base can make on the map (it
    is moved there), and whether any correction was refused by the map."""
    here = joints.base
    shift_blocked = False
    for k, position in enumerate(positions):
        result = solve(position, joints, PICK_IK)
        if not result.success:
            continue
        pose = result.state.base
        if shift_problem(planner, here, pose) is not None:
            shift_blocked = True
            continue
        move_base_to(ctx, pose)
        again = solve(position, ctx.robot.proprioception().joints, FIXED_BASE_IK)
        return (k, again.state if again.success else result.state), shift_blocked
    return None, shift_blocked


def _reach_by_sliding(ctx: SkillContext, positions: list[np.ndarray], solve: Solver, joints: JointState,
                      planner) -> tuple[int, JointState] | None:
    """The first position reached after a straight drive along the heading (at most `MAX_SLIDE`)
    that brings it abeam, the base then corrected a little; None when none is."""
    here = joints.base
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
    return None


def _reach_from_nearby(ctx: SkillContext, positions: list[np.ndarray], side: bool, closing: np.ndarray | None,
                       solve: Solver, joints: JointState, planner) -> tuple[int, JointState] | None:
    """The first of the first `REPOSITION_TARGETS` positions reached from a nearby base pose at its
    comfortable distance (`reposition_poses`), driven to straight or, at most `REPOSITION_PLANS`
    times, along a planned path; None when none is."""
    here = joints.base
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
            if not result.success:
                continue
            planned += not straight
            if not _drive_for_reach(ctx, here, pose, straight):
                here = ctx.robot.proprioception().base_pose
                continue
            return k, _solve_where_arrived(ctx, position, solve, result)
    return None


def _drive_for_reach(ctx: SkillContext, here: tuple[float, float, float], pose: tuple[float, float, float],
                     straight: bool) -> bool:
    """Move the base from ``here`` to ``pose``: a short adjustment where it is ``straight``, else
    along a quickly planned path; whether it got there."""
    if straight:
        move_base_to(ctx, pose)
        return True
    quick = replace(ADJUST_PLANNER, solve_iterations=QUICK_SOLVE_ITERATIONS)
    path = base_planner(ctx, quick, here).plan(here, pose)
    return path.ok and PathFollower(ctx.robot, FINE_FOLLOWER).follow(path).reached


def _solve_where_arrived(ctx: SkillContext, position: np.ndarray, solve: Solver, planned: IKResult) -> JointState:
    """The reach solved again from where the base arrived (fixed, then a small correction, which
    is driven); else the ``planned`` solution at the base's pose now."""
    now = ctx.robot.proprioception().joints
    for config in (FIXED_BASE_IK, PICK_IK):
        again = solve(position, now, config)
        if again.success:
            move_base_to(ctx, again.state.base)
            return again.state
    return replace(planned.state, base=now.base)


# How many of reach_first's positions are tried from other base poses, and how many of those
# drives may need a planned path.
REPOSITION_TARGETS = 3
REPOSITION_PLANS = 2
# Longest straight drive (m) along the heading reach_first makes to bring a position abeam.
MAX_SLIDE = 0.6
# Base distances (m) from the object tried when no grasp reaches from where the base stands.
TOP_DOWN_DISTANCES = (0.5, 0.42, 0.58, 0.64)
SIDE_DISTANCES = (0.62, 0.55, 0.7, 0.78)
REPOSITION_ANGLES = (0.0, 0.3, -0.3, 0.6, -0.6, 0.9, -0.9)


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
