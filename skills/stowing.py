"""The arm's postures for driving: stowed (in, the wrist folded over the base or, holding
something, the lift high), and a held object tucked (turned to point backwards over the base's
rear corner) and turned back on arrival.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from skills.base import SkillContext
from skills.base_planning import carried_footprint, cells_within, grasp_in_base
from skills.motion.base_planner import Footprint
from worlds.control import RobotCommand

STOW_ARM = {"arm": 0.0, "wrist_yaw": 3.0, "wrist_pitch": -0.5, "wrist_roll": 0.0}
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
    blocked[cells_within(grid, grasp[:2], radius + grid.resolution)] = False
    for value in np.linspace(joints.wrist_yaw, yaw, samples)[1:]:
        centre = ctx.ik.forward(replace(joints, wrist_yaw=float(value)))[:3, 3]
        if np.any(blocked & cells_within(grid, centre[:2], radius)):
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
    now = overhang(grasp_in_base(ctx, joints), radius)
    tucked = overhang(grasp_in_base(ctx, replace(joints, wrist_yaw=TUCK_YAW)), radius)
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
