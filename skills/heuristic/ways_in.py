"""The ways in to a grasp: where the gripper waits before its final move, how it gets there
clear of what the cameras saw, and how wide the fingers open on the way.

A top-down grasp waits above the object (lower where the lift has no room, or along the arm at
grasp height near the lift's top); a side grasp waits back along the gripper's axis. Each way
in is checked as the arm will move: from the joints it has now, through a side grasp's high
unfolding pose where there is one, to the pre-grasp, against the scene's points less the final
move's own corridor. The final move is slow and may end on contact: it is checked only against
what stands beside the object (`side_opening`, `descent_clear`), not against the object's own
points or its support.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from skills.base import SkillContext
from skills.heuristic.grasp_geometry import GraspPlan
from skills.heuristic.grasp_kinematics import opening_for
from skills.heuristic.pick_config import PickConfig
from skills.motion.arm import LIFT_TOP, ArmMotion
from skills.motion.standoff import arm_direction
from worlds.control import GRIPPER_OPEN
from worlds.kinematics import JointState

# Pad openings (m wider than the object) tried, after wide open, for a side grasp's final move.
SIDE_MARGINS = (0.02, 0.0)
# Radius (m) of the final move's corridor, left out of the approach's collision check.
CORRIDOR_RADIUS = 0.025


# A way in to a grasp: the pre-grasp, a side grasp's high unfolding pose (else None), the clutter to miss.
Way = tuple[JointState, JointState | None, np.ndarray]


def approaches(ctx: SkillContext, grasp: GraspPlan, target: JointState, clutter: np.ndarray, config: PickConfig
               ) -> list[Way]:
    """The ways in, in order of preference: each a pre-grasp, the high unfolding pose of a side
    grasp (else None) and the clutter the approach must miss (without the final move's
    corridor). A top-down grasp waits `approach_height` above, or lower (`lower_pre_grasps`); a
    side grasp `approach_height` back along its axis (a tilted one also as far back along the
    arm but only `SHALLOW_RISE` above), coming through the high pose first, else straight."""
    if not grasp.side:
        needed = grasp.top - grasp.position[2] + TOP_CLEARANCE
        first = pre_grasp(target, config, needed=needed)
        return [(pre, None, clutter[~in_corridor(ctx, clutter, pre, target)])
                for pre in (first, *lower_pre_grasps(target, first, needed))]
    ways = []
    for pre in side_pre_grasps(target, config, grasp.tilt):
        free = clutter[~in_corridor(ctx, clutter, pre, target)]
        # A level gripper unfolding next to the support would sweep its fingertips over it (and
        # over whatever the camera has not seen): turn the wrist out retracted and high, then
        # come down; where that is blocked (a shelf's next level above), unfold on the way.
        ways += [(pre, replace(pre, lift=min(LIFT_TOP, pre.lift + 0.15), arm=0.0), free), (pre, None, free)]
    return ways


def clear_approach(ctx: SkillContext, grasp: GraspPlan, target: JointState, points: np.ndarray,
                   obstacles: np.ndarray, config: PickConfig) -> Way | None:
    """The first way in (`approaches`) on which the arm has a collision-free way from its current
    joints (at the target's base pose) to the pre-grasp, through the high pose for a side grasp,
    and whose final move clears what stands beside the object (`side_opening` finds a finger
    opening for a side grasp that does, `descent_clear` checks a top-down one's); None when
    there is none."""
    start = replace(ctx.robot.proprioception().joints, base=target.base)
    for pre, high, clutter in approaches(ctx, grasp, target, np.concatenate([obstacles, points]), config):
        if pushes_ahead(grasp, pre, target):
            continue
        legs = [start, *([high] if high is not None else []), pre]
        if not all(ctx.arm.first_clear_order(a, b, clutter) is not None for a, b in zip(legs, legs[1:], strict=False)):
            continue
        if grasp.side and side_opening(ctx, grasp, pre, target, obstacles) is None:
            continue
        if not grasp.side and not descent_clear(ctx, grasp, pre, target, obstacles):
            continue
        return pre, high, clutter
    return None


# Most |cos| between a downward grasp's closing direction and the arm for the fingers to slide in
# along the arm at grasp height and straddle the object (about 25 degrees off square).
LEVEL_CLOSING_MAX = 0.42


def pushes_ahead(grasp: GraspPlan, pre: JointState, target: JointState) -> bool:
    """Whether a top-down grasp's final move runs along the arm at grasp height (no room above,
    `pre_grasp`) with the fingers closing along the arm: the leading finger then pushes the object
    ahead of it instead of passing beside it (`across_arm` is the grasp that does not)."""
    if grasp.side or grasp.rim or pre.lift >= target.lift + 0.01:
        return False
    return abs(float(grasp.closing @ arm_direction(target.base[2]))) > LEVEL_CLOSING_MAX


def beside_object(grasp: GraspPlan, pre: JointState, obstacles: np.ndarray) -> np.ndarray:
    """What stands beside the object for its grasp's final move: points more than 2 cm above its
    bottom (so not its support) and more than 1.5 cm outside its width (the detector's eroded
    mask leaves the object's own rim among the scene points), around the grasp centre and, for
    a side grasp, around the object's axis too (``depth`` nearer the robot: a tilted gripper
    comes down over the object's near top, where its mask's eroded edge leaves points)."""
    toward = np.array([grasp.closing[1], -grasp.closing[0]])
    toward = toward if toward @ (grasp.position[:2] - np.asarray(pre.base[:2])) > 0 else -toward
    keep = grasp.width / 2 + 0.015
    outside = ((np.linalg.norm(obstacles[:, :2] - grasp.position[:2], axis=1) > keep)
               & (np.linalg.norm(obstacles[:, :2] - (grasp.position[:2] - grasp.depth * toward), axis=1) > keep))
    return obstacles[(obstacles[:, 2] > grasp.bottom + 0.02) & outside]


def final_move_clear(ctx: SkillContext, pre: JointState, target: JointState, opening: float,
                     beside: np.ndarray, clearance: float = 0.0) -> bool:
    """Whether the final move, straight in joint space from ``pre`` to ``target`` with the fingers
    at ``opening``, keeps ``clearance`` (m) from ``beside``. The move is slow and may end on
    contact: its spheres need not keep the approach's margin."""
    touching = ArmMotion(ctx.arm.robot, replace(ctx.arm.config, clearance=clearance), ctx.arm.kin)
    order = touching.first_clear_order(replace(pre, gripper=opening), replace(target, gripper=opening), beside)
    return order is not None and order[0] == "together"


def side_opening(ctx: SkillContext, grasp: GraspPlan, pre: JointState, target: JointState,
                 obstacles: np.ndarray) -> float | None:
    """The finger opening for a side grasp's straight final move along the arm: wide open if
    that misses what stands beside the object (`beside_object`), else the pads opened
    `SIDE_MARGINS` wider than it (a bottle 8 cm from a cup), else None."""
    beside = beside_object(grasp, pre, obstacles)
    narrow = (opening_for(ctx.ik, grasp.width, margin, fully_open=GRIPPER_OPEN) for margin in SIDE_MARGINS)
    return next((o for o in (GRIPPER_OPEN, *narrow) if final_move_clear(ctx, pre, target, o, beside)), None)


def descent_opening(ctx: SkillContext, grasp: GraspPlan, pre: JointState, target: JointState) -> float:
    """The finger opening for a top-down grasp's final move: `DESCENT_MARGIN` wider than the
    object coming down, `LEVEL_APPROACH_MARGIN` coming along the arm at grasp height."""
    level = pre.lift < target.lift + 0.01  # along the arm at grasp height: the object comes in between the pads
    margin = LEVEL_APPROACH_MARGIN if level else DESCENT_MARGIN
    return opening_for(ctx.ik, grasp.width, margin, fully_open=GRIPPER_OPEN)


def descent_clear(ctx: SkillContext, grasp: GraspPlan, pre: JointState, target: JointState,
                  obstacles: np.ndarray) -> bool:
    """Whether a top-down grasp's final move, the fingers at `descent_opening`, misses what
    stands beside the object (`beside_object`). Traced: a sponge lying across a person's palm,
    pinched across its narrow side along the hand, put one fingertip onto the end of the
    forearm, 5 cm above the palm; the descent stopped 28-63 mm short, three times in ten. Not
    for a rim grasp, nor for a level approach along the arm at grasp height (no room above:
    its fingers open 6 cm wider and slide in past what is near; checked so, an apple beside a
    cup of candies on a kitchen counter, taken so before, had no grasp left)."""
    if grasp.rim or pre.lift < target.lift + 0.01:
        return True
    opening = descent_opening(ctx, grasp, pre, target)
    return final_move_clear(ctx, pre, target, opening, beside_object(grasp, pre, obstacles), FINGERTIP_SHORTFALL)


# How far (m) a fingertip's rubber tip reaches beyond its sphere in the arm's model: the tip is
# 4 x 4 x 1.7 cm, its corners 3.3 cm from the frame the 1.8 cm sphere is centred on (measured
# on the model). Checked with the bare spheres, a descent whose fingertip met a forearm's end
# 3 cm from that frame passed as clear.
FINGERTIP_SHORTFALL = 0.015


# How much wider (m) than the object the pads open for a top-down grasp's final move: coming
# down, 2 cm (a cupped hand or a basket's walls leave little more); coming along the arm at
# grasp height (no room above), 6 cm: the object's wall passes between the pads across the
# whole move (a cup on a kitchen counter met a pad with 1.7 cm, and a mask's centre is off by
# up to a centimetre).
DESCENT_MARGIN = 0.02
LEVEL_APPROACH_MARGIN = 0.06


def in_corridor(ctx: SkillContext, points: np.ndarray, pre: JointState, target: JointState) -> np.ndarray:
    """Points within ``CORRIDOR_RADIUS`` of the grasp centre's straight final move (pre -> target),
    between the fingers. That move goes unchecked; the approach only ends at its start, so what
    lies in it (an object's rim just below a pre-grasp squeezed under the lift's top) must not
    block the approach."""
    a = ctx.ik.forward(pre)[:3, 3]
    b = ctx.ik.forward(target)[:3, 3]
    ab = b - a
    t = np.clip((points - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1) < CORRIDOR_RADIUS


def pre_grasp(target: JointState, config: PickConfig, needed: float | None = None) -> JointState:
    """Where the gripper waits before the final move: above the grasp if the lift reaches that
    high, else as high as the lift goes if that leaves ``needed`` (m) above the grasp (default
    `MIN_ABOVE`), else level with it and pulled back along the arm (near the lift's top, e.g. on
    a kitchen counter, there is no room above)."""
    # The lift moves the gripper straight up, so "above" is the grasp with the lift raised.
    if target.lift + config.grasp.approach_height <= LIFT_TOP:
        return replace(target, lift=target.lift + config.grasp.approach_height)
    if LIFT_TOP - target.lift >= (MIN_ABOVE if needed is None else needed):
        return replace(target, lift=LIFT_TOP)
    return replace(target, arm=max(0.0, target.arm - config.grasp.approach_height))


# Least room (m) above a grasp worth approaching from when the object's top is not known (the
# fingertips then clear a rim).
MIN_ABOVE = 0.045
# How far (m) the fingertips must clear an object's top when they come down onto it: the
# approach along the arm at grasp height, the alternative, pushes a low object away (a sponge
# on a kitchen counter, 3.7 cm under the lift's reach, slid 3 cm off its grasp).
TOP_CLEARANCE = 0.008


def lower_pre_grasps(target: JointState, first: JointState, needed: float) -> list[JointState]:
    """Pre-grasps straight above a top-down grasp lower than ``first``: `LOWER_APPROACH` above
    it, and the least that leaves ``needed`` (m) above it; none when ``first`` waits level with
    the grasp."""
    above = first.lift - target.lift
    if above < 0.01:
        return []
    heights = sorted({h for h in (LOWER_APPROACH, needed) if needed <= h < above - 0.005}, reverse=True)
    return [replace(target, lift=target.lift + h) for h in heights]


# Height (m) above a top-down grasp that its pre-grasp is also tried at, before the lowest, when
# the way to the higher one is blocked: under a shelf's next level, 30 cm above an apple on the
# level below, the arm raised to 12 cm above the grasp met the upper board from every base pose tried.
LOWER_APPROACH = 0.08


# How far (m) above a tilted side grasp its pre-grasp also waits, as far back along the arm as
# the one back along the gripper's axis: under a shelf's next level, a gripper tilted down 0.7
# rad and pulled back 12 cm along its axis from an apple rose 8 cm, which put the arm against
# the upper board; pulled back along the arm at this height, the open fingers still straddle
# the object on the final move.
SHALLOW_RISE = 0.015


def side_pre_grasps(target: JointState, config: PickConfig, tilt: float) -> list[JointState]:
    """Where the gripper waits before a side grasp tilted ``tilt`` (rad) below level: pulled
    back `approach_height` along its axis; tilted, also as far back along the arm but only
    `SHALLOW_RISE` above the grasp."""
    full = back_along_axis(target, config.grasp.approach_height, tilt)
    if tilt <= 0 or full.lift <= target.lift + SHALLOW_RISE:
        return [full]
    return [full, replace(full, lift=target.lift + SHALLOW_RISE)]


def back_along_axis(state: JointState, distance: float, tilt: float) -> JointState:
    """``state`` with the gripper moved ``distance`` (m) back along its axis when it points
    ``tilt`` (rad) below level along the arm: the arm retracts, the lift rises (within limits)."""
    return replace(state, arm=max(0.0, state.arm - distance * math.cos(tilt)),
                   lift=min(LIFT_TOP, state.lift + distance * math.sin(tilt)))
