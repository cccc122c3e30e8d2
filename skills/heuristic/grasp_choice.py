"""Which grasp to make: the grasps planned for an object's points in order of preference
(`plan_grasps`), and the first the arm reaches with a clear approach, from where the base stands
or a nearby pose (`choose_grasp`), solved again where the base stopped.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.heuristic.grasp_geometry import GraspConfig, GraspPlan, across_arm, plan_side, plan_tilted, plan_top_down
from skills.heuristic.grasp_kinematics import side_pointings, solve_downward, solve_side
from skills.heuristic.reaching import (
    ADJUST_PLANNER,
    FIXED_BASE_IK,
    PICK_IK,
    already_there,
    move_base_to,
    reposition_poses,
    shift_problem,
)
from skills.motion.ik import IKConfig, IKResult
from worlds.kinematics import JointState

# A side grasp needs this much arm extension (m) to approach along the arm.
SIDE_MIN_ARM = 0.05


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
