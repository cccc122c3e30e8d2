"""Taking a grasped object up and in: how high the lift may raise it under what was seen
above (a shelf's next level), which scene points are the object's own and so not in its way,
and how far it reaches out from the grasp (its footprint while carried).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skills.base import SkillContext
from skills.stowing import STOW_HELD_LIFT
from worlds.control import GRIPPER_CLOSED
from worlds.joint_limits import LIFT_RANGE
from worlds.kinematics import JointState


def away_from(obstacles: np.ndarray, centre: np.ndarray, radius: float, bottom: float, top: float) -> np.ndarray:
    """``obstacles`` without the points within ``radius`` (m, plus `OWN_MARGIN`) of ``centre``
    horizontally between ``bottom`` and ``top`` (m, widened by the margin): the held object's
    own rim, which its eroded mask leaves among the scene's points, is not in the way of the
    lift that takes it up (traced: a cup's rim held the lift to a quarter, the arm came in at
    that height and the cup slipped out against the counter)."""
    near = np.linalg.norm(obstacles[:, :2] - np.asarray(centre)[:2], axis=1) < radius + OWN_MARGIN
    inside = (obstacles[:, 2] > bottom - OWN_MARGIN) & (obstacles[:, 2] < top + OWN_MARGIN)
    return obstacles[~(near & inside)]


# How far (m) beyond the held object's extent its own leftover points may lie.
OWN_MARGIN = 0.02


def lift_clear(ctx: SkillContext, target: JointState, obstacles: np.ndarray, lift: float) -> JointState:
    """The joints with the lift raised ``lift`` (m) above the grasp, or less (`LIFT_FRACTIONS`)
    where the arm would meet what was seen above (a shelf's next level: the arm lifted 15 cm
    into it and, pressed there, neither rose nor came in when stowed)."""
    now = ctx.robot.proprioception().joints
    for fraction in LIFT_FRACTIONS:
        lifted = replace(now, lift=min(LIFT_RANGE[1], target.lift + fraction * lift))
        if ctx.arm.first_clear_order(now, lifted, obstacles) is not None:
            break
    return lifted


# Shares of the pick's lift tried, highest first, until the arm's way up is clear.
LIFT_FRACTIONS = (1.0, 0.5, 0.25)


def in_from_under(ctx: SkillContext, obstacles: np.ndarray) -> None:
    """Holding something under what was seen above the arm (a shelf's next level), bring the
    arm in at its height before the stow raises it: raised first, the arm pressed into the
    board for the stow's 6 s and the apple, pinched from the side, fell out as it then came in."""
    now = ctx.robot.proprioception().joints
    if now.arm < 0.01:
        return
    order = ctx.arm.first_clear_order(now, replace(now, lift=max(now.lift, STOW_HELD_LIFT)), obstacles)
    if order is None or order[0] != "together":
        ctx.arm.move_to(replace(now, arm=0.0), None, gripper=GRIPPER_CLOSED)



def held_radius(points: np.ndarray, grasp: np.ndarray, low: float = 0.02, high: float = 0.2) -> float:
    """How far (m) the object's points reach horizontally from the grasp centre (95th
    percentile, so stray depth does not count), within [low, high]."""
    if len(points) == 0:
        return high
    reach = np.linalg.norm(points[:, :2] - np.asarray(grasp)[:2], axis=1)
    return float(np.clip(np.percentile(reach, 95), low, high))
