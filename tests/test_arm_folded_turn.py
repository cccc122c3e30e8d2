"""The wrist turned with the gripper hanging down (skills.motion.arm, FOLDED_TURN): the way from
the stowed arm to a gripper pointing backwards past a wall 0.19 m ahead of the axle (the
close_cabinet evaluation's seed 100, unseen split)."""

import numpy as np

from skills.motion.arm import FOLD_LIFT, FOLD_PITCH, FOLDED_REACH, FOLDED_TURN, ArmMotion, Payload
from worlds.kinematics import JointState

STOWED = JointState((0.0, 0.0, 0.0), 0.35, 0.0, 3.0, -0.5, 0.0, 0.0, 0.0, 0.0)
# The learned close's first keyframe there: the gripper level, pointing back and to the arm's side.
BACKWARDS = JointState((0.0, 0.0, 0.0), 0.318, 0.141, -1.157, -0.049, 0.02, 0.0, 0.0, 0.0)


def _wall(x: float) -> np.ndarray:
    """A wall across the robot's heading at base x, 2 cm points, floor to 1.2 m."""
    y, z = np.meshgrid(np.arange(-0.8, 0.8, 0.02), np.arange(0.0, 1.2, 0.02))
    return np.column_stack([np.full(y.size, x), y.ravel(), z.ravel()])


def test_a_level_turn_sweeps_the_gripper_0_2_m_ahead_and_a_hanging_one_does_not():
    arm = ArmMotion(robot=None)
    def ahead(pitch: float) -> float:
        """How far ahead of the axle the gripper's and wrist's spheres reach over the turn (m)."""
        most = 0.0
        for yaw in np.linspace(3.0, -1.157, 30):
            c, r = arm.spheres(JointState((0.0, 0.0, 0.0), FOLD_LIFT, 0.0, yaw, pitch, 0.0, 0.0, 0.0, 0.0))
            most = max(most, float((c[:6, 0] + r[:6]).max()))
        return most

    assert ahead(STOWED.wrist_pitch) > 0.19
    assert ahead(FOLD_PITCH) < 0.05


def test_the_folded_turn_passes_a_wall_the_other_orders_strike():
    arm = ArmMotion(robot=None)
    wall = _wall(0.19)
    assert arm.first_clear_order(STOWED, BACKWARDS, None)[0] == "together"
    name, corners = arm.first_clear_order(STOWED, BACKWARDS, wall)
    assert name == FOLDED_TURN
    folded = corners[1]
    assert folded[0] == FOLD_LIFT and folded[3] == FOLD_PITCH and folded[2] == STOWED.wrist_yaw
    assert corners[2][2] == BACKWARDS.wrist_yaw and corners[2][3] == FOLD_PITCH, "turned while hanging"
    assert np.allclose(corners[-1], [0.318, 0.141, -1.157, -0.049, 0.02])
    assert arm.first_clear_order(STOWED, BACKWARDS, _wall(0.03)) is None, "a wall at the base's front"


def test_a_held_object_is_never_turned_hanging_down():
    arm = ArmMotion(robot=None)
    assert arm.first_clear_order(STOWED, BACKWARDS, _wall(0.19), Payload(below=0.05, above=0.05)) is None


def test_the_folded_reach_unfolds_at_the_goal_past_what_stands_where_the_arm_starts():
    """A post where the gripper would unfold with the arm still in (an open door beside the
    robot, apple-into-cabinet seed 100): the folded turn strikes it, the folded reach does not."""
    arm = ArmMotion(robot=None)
    wall = _wall(0.19)
    corners = dict(arm._orders(STOWED, BACKWARDS))[FOLDED_TURN]
    unfolded = corners[3]
    c, r = arm.spheres(JointState((0.0, 0.0, 0.0), *unfolded[:5], 0.0, 0.0, 0.0))
    post = c[0][None]  # the grasp centre, unfolded over the retracted arm
    name, reach = arm.first_clear_order(STOWED, BACKWARDS, np.concatenate([wall, post]))
    assert name == FOLDED_REACH
    assert np.allclose(reach[3][:2], [0.318, 0.141]) and reach[3][3] == FOLD_PITCH, "lift and arm there, hanging"
