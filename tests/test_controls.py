"""Controllers: joint targets are reached, the base drives exactly and stops at walls,
drawers and doors move through their joints."""

import math

import mujoco
import numpy as np
import pytest
from helpers import push_joint, set_articulation

from worlds import RobotCommand, World, WorldConfig, make
from worlds.control import JOINT_TOLERANCES, ControlLimits, JointController
from worlds.stretch import StretchConfig
from worlds.testbeds import tabletop


@pytest.fixture(scope="module")
def lab():
    """Robot alone in a 4 x 4 m room with a table on its arm side."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.3, -0.7)))
    yield world
    world.close()


def joint_value(world, name):
    js = world.joint_state()
    return getattr(js, name)


TARGETS = [
    {"lift": 0.9, "arm": 0.0, "wrist_yaw": 3.0, "wrist_pitch": 0.0, "wrist_roll": 0.0, "gripper": 0.3,
     "head_pan": -1.5, "head_tilt": -0.8},
    {"lift": 0.95, "arm": 0.3, "wrist_yaw": 0.5, "wrist_pitch": -0.8, "wrist_roll": 1.2, "gripper": 0.1,
     "head_pan": 0.5, "head_tilt": 0.2},
]


@pytest.mark.parametrize("targets", TARGETS)
def test_every_joint_reaches_its_target_within_tolerance(lab, targets):
    lab.reset()
    lab.step(RobotCommand(lift=targets["lift"]), duration=3.0)
    lab.step(RobotCommand(**targets), duration=4.0)
    for name, goal in targets.items():
        assert abs(joint_value(lab, name) - goal) < JOINT_TOLERANCES[name], (name, joint_value(lab, name), goal)


def test_lift_holds_its_height_when_commanded_and_idle(lab):
    lab.reset()
    lab.step(RobotCommand(lift=1.0), duration=5.0)
    before = joint_value(lab, "lift")
    lab.step(duration=3.0)
    assert abs(joint_value(lab, "lift") - 1.0) < JOINT_TOLERANCES["lift"]
    assert abs(joint_value(lab, "lift") - before) < 1e-3


def test_base_drives_a_metre_and_turns_a_quarter(lab):
    lab.reset()
    start = lab.joint_state().base
    lab.step(RobotCommand(base_linear=0.25), duration=4.0)
    lab.step(RobotCommand(base_linear=0.0), duration=1.0)
    x, y, yaw = lab.joint_state().base
    # 0.25 m/s for 4 s with a 1 m/s^2 ramp up and down: the ramps cancel, 1.0 m in total.
    assert x - start[0] == pytest.approx(1.0, abs=0.01)
    assert abs(y - start[1]) < 1e-3 and abs(yaw - start[2]) < 1e-3
    lab.step(RobotCommand(base_angular=math.pi / 8), duration=4.0)
    lab.step(RobotCommand(base_angular=0.0), duration=1.0)
    x2, y2, yaw2 = lab.joint_state().base
    assert yaw2 - yaw == pytest.approx(math.pi / 2, abs=0.01)
    assert math.hypot(x2 - x, y2 - y) < 0.005, "turning in place does not translate a differential drive"


def test_base_cannot_slide_sideways_and_stops_at_a_wall(lab):
    lab.reset()
    lab.step(RobotCommand(base_linear=0.5), duration=8.0)
    x, y, _ = lab.joint_state().base
    assert abs(y) < 5e-3
    assert 1.5 < x < 2.0, "the base's front stops at the wall at x = 2 m"
    assert lab.collision_steps > 0
    depths = [lab.data.contact[i].dist for i in range(lab.data.ncon)]
    assert min(depths) > -0.01


def test_controller_rate_limits_and_clips():
    limits = ControlLimits()
    c = JointController(limits, np.full(8, -1.0), np.full(8, 1.0))
    c.hold(np.zeros(8))
    c.command(RobotCommand(lift=5.0, base_linear=3.0))
    assert c.target[0] == 1.0, "targets are clipped to the joint range"
    c.advance(0.1)
    assert c.setpoint[0] == pytest.approx(limits.joint_speed["lift"] * 0.1)
    assert c.base_velocity[0] == pytest.approx(limits.base_linear_accel * 0.1)
    assert c.base_goal[0] == limits.base_max_linear


def test_commands_must_be_finite():
    with pytest.raises(ValueError, match="finite"):
        RobotCommand(lift=float("nan"))


@pytest.fixture(scope="module")
def apartment():
    world = make(seed=2, split="seen", render_gripper_camera=False)
    yield world
    world.close()


@pytest.mark.parametrize("name", ["chest_of_drawers/top_drawer", "chest_of_drawers/bottom_drawer",
                                  "cabinet/door", "fridge/door"])
def test_drawers_and_doors_open_and_close_through_their_joints(apartment, name):
    truth = apartment.ground_truth()
    art = truth.articulation(name)
    set_articulation(apartment, name, 0.0)
    effort = 40.0 if art.kind == "slide" else 15.0
    push_joint(apartment, art.joint, effort, seconds=2.0)
    apartment.step(duration=0.5)
    assert truth.open_fraction(name) > 0.9
    opened = truth.open_fraction(name)
    apartment.step(duration=1.0)
    assert truth.open_fraction(name) == pytest.approx(opened, abs=0.02), "stays where it was left"
    push_joint(apartment, art.joint, -effort, seconds=2.0)
    apartment.step(duration=0.5)
    assert truth.open_fraction(name) < 0.05


def _sideways_drift(world: World) -> float:
    """How far (m) the base slides across its heading while it creeps ahead at 3 cm/s for 3 s
    with a steady 100 N push on it across the heading (what the arm's pull on a door does)."""
    world.step(duration=0.5)
    x0, y0, yaw = world.joint_state().base
    across = np.array([-math.sin(yaw), math.cos(yaw)])
    body = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, "base_link")
    world.data.xfrc_applied[body, :2] = 100.0 * across
    world.step(RobotCommand(base_linear=0.03), duration=3.0)
    world.data.xfrc_applied[body, :2] = 0.0
    x, y, _ = world.joint_state().base
    return float(np.array([x - x0, y - y0]) @ across)


def test_the_wheels_grip_holds_the_base_against_a_sideways_pull_while_it_moves():
    """Without the lateral grip a moving base's world-axis velocity servos (kv 2000 N s/m) let a
    100 N sideways force drift it at 5 cm/s, about 15 cm in 3 s (the open fridge's failure);
    with it the base slides less than 1 cm, as a differential drive's wheels would."""
    assert StretchConfig().base_lateral_kv == 50000.0, "on by default"
    drifts = {}
    for kv in (0.0, 50000.0):
        robot = StretchConfig(base_lateral_kv=kv)
        with World(WorldConfig(render_gripper_camera=False, robot=robot),
                   scene=tabletop("apple", (0.3, -0.7), robot)) as world:
            drifts[kv] = _sideways_drift(world)
            if kv:
                # The grip acts along the base's own axis: it holds at any heading.
                world.place_robot(0.0, 0.3, 1.2)
                drifts["turned"] = _sideways_drift(world)
    free, gripped, turned = drifts.values()
    assert free == pytest.approx(0.15, abs=0.03)
    assert abs(gripped) < 0.01 and abs(turned) < 0.01
    with pytest.raises(ValueError, match="base_lateral_kv"):
        StretchConfig(base_lateral_kv=-1.0)


def test_base_holds_its_pose_and_a_placed_robot_stays_placed(lab):
    lab.reset()
    lab.step(RobotCommand(arm=0.4, lift=0.8), duration=3.0)
    x, y, yaw = lab.joint_state().base
    assert math.hypot(x, y) < 2e-3 and abs(yaw) < 2e-3, "arm motion does not push the standing base"
    lab.place_robot(0.5, 0.3, 1.0)
    lab.step(duration=1.0)
    x, y, yaw = lab.joint_state().base
    assert (x, y, yaw) == pytest.approx((0.5, 0.3, 1.0), abs=2e-3)
