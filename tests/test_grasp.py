"""The grasp is physical: the fingers hold a bottle and a lemon through a 30 cm lift and a 1 m drive."""

import numpy as np
import pytest

from worlds import GRIPPER_CLOSED, RobotCommand, World, WorldConfig
from worlds.kinematics import GRASP_FRAME, JointState, StretchKinematics
from worlds.success import object_held
from worlds.testbeds import TABLE_SIZE, tabletop

TABLE_TOP = TABLE_SIZE[2]
OPEN = 0.35


def grasp_point(kin: StretchKinematics, lift: float, arm: float, pitch: float) -> np.ndarray:
    state = JointState((0.0, 0.0, 0.0), lift, arm, 0.0, pitch, 0.0, 0.0, 0.0, 0.0)
    return kin.frame_pose(state, GRASP_FRAME)[:3, 3]


def settle(world: World, command: RobotCommand, seconds: float) -> None:
    world.step(command, duration=seconds)


def lift_and_drive(world: World, obj: str, lift: float) -> dict:
    """Raise the lift 30 cm, then drive 1 m forward; report slip and the lift's tracking error."""
    truth = world.ground_truth()
    site = world.model.site("grasp_center").id
    offset0 = truth.object_position(obj) - world.data.site_xpos[site]
    held_after_close = object_held(truth, obj)
    settle(world, RobotCommand(lift=lift + 0.3), 2.5)
    lift_error = abs(world.joint_state().lift - (lift + 0.3))
    held_after_lift = object_held(truth, obj)
    start_x = world.joint_state().base[0]
    while world.joint_state().base[0] - start_x < 1.0:
        world.step(RobotCommand(base_linear=0.3))
    settle(world, RobotCommand(base_linear=0.0), 1.5)
    offset1 = truth.object_position(obj) - world.data.site_xpos[site]
    return {"held_after_close": held_after_close, "held_after_lift": held_after_lift,
            "held_after_drive": object_held(truth, obj), "slip": float(np.linalg.norm(offset1 - offset0)),
            "lift_error": lift_error, "driven": world.joint_state().base[0] - start_x,
            "height_gain": truth.object_position(obj)[2]}


@pytest.fixture(scope="module")
def kin():
    return StretchKinematics()


def test_side_grasp_holds_bottle_through_lift_and_drive(kin):
    lift = TABLE_TOP + 0.08 - grasp_point(kin, 0.0, 0.0, 0.0)[2]
    at_arm0 = grasp_point(kin, lift, 0.0, 0.0)
    bottle_xy = (at_arm0[0], -0.62)
    arm = at_arm0[1] - bottle_xy[1]
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("bottle", bottle_xy))
    with world:
        settle(world, RobotCommand(lift=lift + 0.05), 2.0)
        settle(world, RobotCommand(wrist_yaw=0.0, wrist_pitch=0.0, gripper=OPEN), 2.5)
        settle(world, RobotCommand(arm=arm), 2.0)
        settle(world, RobotCommand(lift=lift), 1.0)
        assert not object_held(world.ground_truth(), "bottle")
        settle(world, RobotCommand(gripper=GRIPPER_CLOSED), 1.5)
        z0 = world.ground_truth().object_position("bottle")[2]
        r = lift_and_drive(world, "bottle", lift)
    # Pinched but still standing on the table is not "held": held means lifted off every support.
    assert not r["held_after_close"] and r["held_after_lift"] and r["held_after_drive"], r
    assert r["slip"] < 0.01, r
    assert r["lift_error"] < 0.005, r
    assert 1.0 <= r["driven"] < 1.1, r
    assert r["height_gain"] - z0 == pytest.approx(0.3, abs=0.02)


def test_top_down_grasp_holds_lemon_through_lift_and_drive(kin):
    pitch = -np.pi / 2
    high = 0.75
    reach = 0.45
    above = grasp_point(kin, high, reach, pitch)
    lemon_centre_z = TABLE_TOP + 0.02
    lift = high - (above[2] - lemon_centre_z)
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("lemon", (above[0], above[1])))
    with world:
        settle(world, RobotCommand(lift=high), 2.5)
        settle(world, RobotCommand(wrist_yaw=0.0, wrist_pitch=pitch, gripper=OPEN, arm=reach), 3.0)
        settle(world, RobotCommand(lift=lift), 2.0)
        settle(world, RobotCommand(gripper=GRIPPER_CLOSED), 1.5)
        z0 = world.ground_truth().object_position("lemon")[2]
        r = lift_and_drive(world, "lemon", lift)
    assert not r["held_after_close"] and r["held_after_lift"] and r["held_after_drive"], r
    assert r["slip"] < 0.01, r
    assert 1.0 <= r["driven"] < 1.1, r
    assert r["height_gain"] - z0 == pytest.approx(0.3, abs=0.02)


def test_the_robot_models_pad_gap_is_the_gap_the_fingers_open():
    """The openings the pick skill commands come from `pad_gap` (robot model); the simulated
    pads must open that wide, within 2 mm, from closed to fully open."""
    from skills.heuristic.grasp_kinematics import opening_for, pad_gap
    from skills.motion.ik import StretchIK

    ik = StretchIK()
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7)))
    with world:
        for opening in (0.0, 0.15, 0.3, 0.45):
            settle(world, RobotCommand(gripper=opening), 1.5)
            assert pad_gap(ik, world.joint_state().gripper) == pytest.approx(world.gripper_width(), abs=0.002)
    cup = 0.084
    assert pad_gap(ik, opening_for(ik, cup, 0.06)) == pytest.approx(cup + 0.06, abs=0.002)


def test_apple_pinched_from_above_stays_in_the_grip_while_the_base_turns(kin):
    """Soft pad contacts let a pinched apple creep out of the fingers as the base turns (1.6 cm
    per half turn at 1.2 rad/s, dropped after the third, at MuJoCo's default contact stiffness).
    Four half turns at full speed must leave it held, within 1 cm of where it was pinched."""
    pitch = -np.pi / 2
    high, reach = 0.9, 0.45
    above = grasp_point(kin, high, reach, pitch)
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (above[0], above[1])))
    with world:
        settle(world, RobotCommand(), 1.0)
        truth = world.ground_truth()
        pinch_z = truth.object_com("apple")[2] - 0.005
        lift = high - (above[2] - pinch_z)
        settle(world, RobotCommand(lift=high), 2.5)
        settle(world, RobotCommand(wrist_yaw=0.0, wrist_pitch=pitch, gripper=OPEN, arm=reach), 3.0)
        settle(world, RobotCommand(lift=lift), 2.0)
        settle(world, RobotCommand(gripper=GRIPPER_CLOSED), 1.5)
        settle(world, RobotCommand(lift=lift + 0.2), 2.5)
        site = world.model.site("grasp_center").id
        start = truth.object_com("apple") - world.data.site_xpos[site]
        assert object_held(truth, "apple")
        for turn in range(4):
            settle(world, RobotCommand(base_angular=1.2 if turn % 2 == 0 else -1.2), 2.5)
            settle(world, RobotCommand(base_angular=0.0), 0.6)
        slip = float(np.linalg.norm(truth.object_com("apple") - world.data.site_xpos[site] - start))
        assert object_held(truth, "apple")
    assert slip < 0.01, slip
