"""Making a chosen grasp: the approach clear of everything seen, the final move down or along the
arm, the close, the lift and the check that the fingers hold something; backing off when the
final move fails.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.heuristic.grasp_choice import choose_grasp, plan_grasps
from skills.heuristic.grasp_geometry import GraspPlan, surface_under
from skills.heuristic.grasp_kinematics import pad_gap, solve_downward
from skills.heuristic.lifting import away_from, held_radius, lift_clear
from skills.heuristic.pick_config import PickConfig
from skills.heuristic.reaching import FIXED_BASE_IK
from skills.heuristic.ways_in import Way, clear_approach, descent_opening, side_opening
from skills.stowing import stow_arm
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand
from worlds.kinematics import JointState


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
