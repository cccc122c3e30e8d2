"""Keyframe execution (skills.slap.execution): the way between keyframes when the straight path
leaves the arm's reach."""

import contextlib
import math
import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from perception.detector import DetectorConfig, NoiseModel
from skills.context import context_for
from skills.failures import FailureKind
from skills.heuristic.grasp_kinematics import downward_targets
from skills.motion.arm import ArmMotion
from skills.motion.ik import IKResult, StretchIK
from skills.slap.execution import HALF_TURN, ExecutionConfig, KeyframeExecutor
from skills.slap.keyframe_paths import arc_points, circle_through, offset_pose
from skills.slap.skill import LEARNED_EXECUTION
from worlds import World, WorldConfig
from worlds.geometry import matrix_quaternion
from worlds.kinematics import JointState
from worlds.testbeds import tabletop


class _NoPathSamples:
    """An IK that solves no intermediate sample: every straight path leaves the arm's reach."""

    def solve(self, target, start):
        return IKResult(False, start, 0.1, 1.0, 0, "forced: the sample is out of reach")


def _run(gripper):
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.3, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        executor = KeyframeExecutor(ctx.robot, ctx.ik, ctx.arm)
        executor.sample_ik = executor.moving_ik = _NoPathSamples()
        positions = np.array([[0.0, -0.5, 0.85], [0.05, -0.6, 0.75]])
        quaternions = np.array([matrix_quaternion(downward_targets(ctx.ik, p, np.array([1.0, 0.0]))[0][:3, :3])
                                for p in positions])
        result = executor.execute(positions, quaternions, np.array(gripper, dtype=float), (0.0, 0.0, 0.0))
        reached = ctx.ik.forward(world.joint_state())[:3, 3]
        return result, reached, positions[-1]


def test_an_open_gripper_goes_to_the_next_keyframe_in_joint_space():
    result, reached, goal = _run([0, 0])
    assert result.success and result.reached == 2, result.reason
    assert np.linalg.norm(reached - goal) < 0.02


def test_a_closed_gripper_keeps_to_the_straight_path_or_fails():
    """Holding or pulling something (a drawer's handle), the path is the motion: no way round."""
    result, _, _ = _run([1, 1])
    assert not result.success and result.reached == 1
    assert result.kind == FailureKind.UNREACHABLE
    assert result.reason.startswith("unreachable: the path to keyframe 1 leaves the arm's reach")


def test_a_hook_retry_turns_about_the_keyframe_and_shifts_along_the_closing_axis():
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 0.0, 0.5]
    pivot = np.array([0.0, 0.0, 0.9])
    # A quarter turn about the vertical through the pivot: (1, 0) goes to (0, 1), the height stays.
    turned = offset_pose(pose, pivot, np.array([0.0, 1.0, 0.0]), 0.0, math.pi / 2)
    assert np.allclose(turned[:3, 3], [0.0, 1.0, 0.5])
    assert np.allclose(turned[:3, 0], [0.0, 1.0, 0.0]) and np.allclose(turned[:3, 2], [0.0, 0.0, 1.0])
    # The closing axis (the frame's y) now points along -x: 2 cm sideways moves the pose to x = -0.02.
    shifted = offset_pose(pose, pivot, np.array([0.0, 1.0, 0.0]), 0.02, math.pi / 2)
    assert np.allclose(shifted[:3, 3], [-0.02, 1.0, 0.5]) and np.allclose(shifted[:3, :3], turned[:3, :3])
    # A closing axis with a vertical part is shifted along its horizontal part only, by the full amount.
    tilted = offset_pose(pose, pivot, np.array([0.0, 0.6, 0.8]), 0.03, 0.0)
    assert np.allclose(tilted[:3, 3], [1.0, 0.03, 0.5])


def _pose_at(x: float) -> np.ndarray:
    pose = np.eye(4)
    pose[0, 3] = x
    return pose


def test_only_the_last_move_of_a_pull_before_one_release_may_let_go():
    config = ExecutionConfig(let_go_radius=0.02)
    executor = SimpleNamespace(config=config)
    door = [_pose_at(x) for x in (0.0, 0.1, 0.3, 0.5, 0.6, 0.61)]  # approach, hook, arc, arc end, slide, release
    door_closed = np.array([False, True, True, True, True, False])
    lets_go = [KeyframeExecutor._lets_go_after(executor, k, door, door_closed) for k in range(len(door) - 1)]
    assert lets_go == [False, False, False, False, True], "only the slide off the bar, right before the release"
    far = [*door[:5], _pose_at(0.7)]  # the release 10 cm on: a move, not letting go where it stands
    assert not KeyframeExecutor._lets_go_after(executor, 4, far, door_closed)
    place = [_pose_at(x) for x in (0.0, 0.1, 0.1, 0.2)]  # above, release height, open, raised
    place_closed = np.array([True, True, False, False])
    assert not any(KeyframeExecutor._lets_go_after(executor, k, place, place_closed) for k in range(3)), \
        "a held object is never let go short of where it is to be released"
    assert not KeyframeExecutor._lets_go_after(SimpleNamespace(config=ExecutionConfig()), 4, door, door_closed), \
        "the experts' executor never lets go early"


@contextlib.contextmanager
def _expert_set_up(skill: str):
    """The expert of ``skill`` set up in the seen apartment of seed 0, its plan made:
    (world, set-up, plan), the world open while the block runs."""
    from worlds.experts import expert_for
    from worlds.experts.feasibility import setup_rng
    from worlds.world import make

    expert = expert_for(skill)
    rng = setup_rng(skill, 0)
    world = make(seed=0, split="seen", render_gripper_camera=False)
    with world:
        setup = expert.setup(world, rng)
        world.step(duration=0.5)
        yield world, setup, expert.plan(world, rng, setup)


def _door_opening_with_hook_moved_toward_the_door(config: ExecutionConfig):
    """The cabinet expert's opening (seen seed 0) with its approach and hook keyframes 1.5 cm
    nearer the door, as SLAP's predictions lie: (the execution's result, the door's open fraction)."""
    from skills.slap.execution import execute_keyframes
    from worlds.experts.doors import read_door
    from worlds.geometry import to_base

    with _expert_set_up("open_cabinet") as (world, setup, plan):
        base = world.proprioception().base_pose
        door = read_door(world, setup["articulation"])
        toward = to_base(door.handle(0.0) - 0.015 * door.normal(0.0), base) - to_base(door.handle(0.0), base)
        positions = plan.positions.copy()
        positions[:2] += toward
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        result = execute_keyframes(world, ctx.ik, ctx.arm, positions, plan.quaternions, plan.gripper, base,
                                   None, config)
        world.step(duration=1.0)
        return result, world.ground_truth().open_fraction(setup["articulation"])


def test_hook_retries_put_the_finger_into_the_slot_behind_the_bar():
    """Without retries the finger meets the door and nothing opens; with them the shifted hook
    is reached and the pull moves the door. (The pull's later keyframes then start from a base
    the blocked first try pushed aside: the arc's end may be out of reach, so only the hook and
    the door's motion are asserted.)"""
    plain, plain_open = _door_opening_with_hook_moved_toward_the_door(ExecutionConfig())
    assert not plain.success and plain.kind == FailureKind.BLOCKED, plain.reason
    assert plain.reason.startswith("blocked: keyframe 1 missed"), plain.reason
    assert plain.reached == 1 and plain_open < 0.05
    retried, retried_open = _door_opening_with_hook_moved_toward_the_door(LEARNED_EXECUTION)
    assert retried.reached >= 3, (retried.reason, retried.note)
    assert retried.note.startswith(("keyframes 0-1 shifted +15 mm", "keyframes 0-1 shifted -15 mm")), retried.note
    assert retried_open > plain_open + 0.2, (retried_open, plain_open)


def _held_pull_to(y_end: float, config: ExecutionConfig):
    """A held move from 0.5 m to ``y_end`` beside the robot (the arm reaches about 0.65 m out there):
    (result, where the gripper ended)."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.3, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        positions = np.array([[0.0, -0.5, 0.85], [0.0, y_end, 0.85]])
        down = matrix_quaternion(downward_targets(ctx.ik, positions[0], np.array([1.0, 0.0]))[0][:3, :3])
        result = KeyframeExecutor(ctx.robot, ctx.ik, ctx.arm, config).execute(
            positions, np.array([down, down]), np.array([1.0, 1.0]), (0.0, 0.0, 0.0))
        return result, ctx.ik.forward(world.joint_state())[:3, 3]


def test_a_held_pull_beyond_reach_goes_as_far_as_the_arm_reaches_within_the_slack():
    result, reached = _held_pull_to(-0.68, ExecutionConfig(pull_reach_slack=0.05))
    assert result.success and result.reached == 2, result.reason
    assert "short of keyframe 1 (out of reach)" in result.note
    assert -0.68 < reached[1] < -0.62 and abs(reached[0]) < 0.02  # along the line, to the end of the reach
    result, _ = _held_pull_to(-0.68, ExecutionConfig())
    assert not result.success and result.reason.startswith("unreachable: keyframe 1"), "the experts: no slack"
    result, _ = _held_pull_to(-0.85, ExecutionConfig(pull_reach_slack=0.05))
    assert not result.success and result.reason.startswith("unreachable: keyframe 1"), "18 cm beyond the slack"


def test_only_held_moves_pull_short():
    executor = SimpleNamespace(config=ExecutionConfig(pull_reach_slack=0.05))
    near, far = IKResult(False, None, 0.03, 0.01, 0, ""), IKResult(False, None, 0.08, 0.01, 0, "")
    held = np.array([False, True, True])
    assert KeyframeExecutor._pulls_short(executor, 2, held, near)
    assert not KeyframeExecutor._pulls_short(executor, 2, held, far)
    assert not KeyframeExecutor._pulls_short(executor, 1, held, near), "the hook itself must be reached"
    assert not KeyframeExecutor._pulls_short(executor, 2, held, IKResult(False, None, 0.03, 0.5, 0, "")), \
        "a turned wrist is not a shorter pull"
    assert not KeyframeExecutor._pulls_short(SimpleNamespace(config=ExecutionConfig()), 2, held, near)


def _drawer_close_ending_short(config: ExecutionConfig, short: float = 0.08):
    """The close_drawer expert's push (seen seed 0) with its shut keyframe ``short`` back toward
    the robot, as a learned shut falls short when the drawer stands farther open than the demos'
    (a crop around the front does not show how far): (result, the drawer's open fraction after)."""
    from skills.slap.execution import execute_keyframes

    with _expert_set_up("close_drawer") as (world, setup, plan):
        positions = plan.positions.copy()
        push = positions[2] - positions[1]
        positions[2] -= short * push / np.linalg.norm(push)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        result = execute_keyframes(world, ctx.ik, ctx.arm, positions, plan.quaternions, plan.gripper,
                                   world.proprioception().base_pose, None, config)
        world.step(duration=1.0)
        return result, world.ground_truth().open_fraction(setup["articulation"]), setup["open"]


def test_a_short_shut_pushes_on_until_the_drawer_stops_the_gripper():
    plain, plain_open, start = _drawer_close_ending_short(ExecutionConfig())
    assert plain.success and plain_open > 0.1, ("left open without it", plain.reason, plain_open, start)
    pushed, pushed_open, _ = _drawer_close_ending_short(ExecutionConfig(push_through=0.10))
    assert pushed.success, pushed.reason
    assert "past keyframe 2 (blocked)" in pushed.note, pushed.note
    assert pushed_open < 0.1, "closed by the world's criterion (within 10% of the travel)"


def test_only_a_held_push_followed_by_a_retreat_pushes_on():
    executor = SimpleNamespace(config=ExecutionConfig(push_through=0.1))
    targets = [_pose_at(x) for x in (0.0, 0.1, 0.3, 0.2)]
    held = np.array([True, True, True, True])
    assert KeyframeExecutor._pushes_on(executor, 2, targets, held)
    assert not KeyframeExecutor._pushes_on(executor, 1, targets, held), "the push goes on after keyframe 1"
    assert not KeyframeExecutor._pushes_on(executor, 3, targets, held), "nothing after the last keyframe"
    assert not KeyframeExecutor._pushes_on(executor, 2, targets, np.array([True, True, True, False])), \
        "a release after the push is a place, not a shut"
    assert not KeyframeExecutor._pushes_on(SimpleNamespace(config=ExecutionConfig()), 2, targets, held)


def _held_move_with_a_short_last_step():
    """Three held keyframes 5 cm under the downward gripper's top whose last step is short and turns
    45 degrees down: the circle through them bulges 3.7 cm up between the first two, past the
    lift's top, while the straight line between them stays within reach."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.3, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        positions = np.array([[0.0, -0.35, 0.95], [0.0, -0.55, 0.95], [0.0, -0.565, 0.935]])
        down = matrix_quaternion(downward_targets(ctx.ik, positions[0], np.array([1.0, 0.0]))[0][:3, :3])
        executor = KeyframeExecutor(ctx.robot, ctx.ik, ctx.arm)
        bulge = max(p[2] for p in arc_points(positions[0], positions[1], circle_through(*positions), 20))
        result = executor.execute(positions, np.array([down] * 3), np.ones(3), (0.0, 0.0, 0.0))
        return result, bulge, ctx.ik.forward(world.joint_state())[:3, 3], positions[-1]


def test_an_arc_that_leaves_the_reach_is_finished_on_the_straight_line():
    result, bulge, reached, goal = _held_move_with_a_short_last_step()
    assert bulge == pytest.approx(0.987, abs=0.003), "the arc rises above the keyframes"
    assert result.success and result.reached == 3, result.reason
    assert "the arc to keyframe 1 left the reach: straight from there" in result.note
    assert np.linalg.norm(reached - goal) < 0.02


def _held_pull_then_release(config: ExecutionConfig):
    """A held move from 0.5 m to 0.68 m beside the robot, past the reach, then letting go at the
    same point (a door's slide off its bar): (result, whether the gripper ended open)."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.3, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        positions = np.array([[0.0, -0.5, 0.85], [0.0, -0.68, 0.85], [0.0, -0.68, 0.85]])
        down = matrix_quaternion(downward_targets(ctx.ik, positions[0], np.array([1.0, 0.0]))[0][:3, :3])
        result = KeyframeExecutor(ctx.robot, ctx.ik, ctx.arm, config).execute(
            positions, np.array([down] * 3), np.array([1.0, 1.0, 0.0]), (0.0, 0.0, 0.0))
        return result, world.joint_state().gripper > 0.2


def test_the_release_after_a_short_pull_happens_where_the_pull_stopped():
    result, opened = _held_pull_then_release(ExecutionConfig(pull_reach_slack=0.05, let_go_radius=0.02))
    assert result.success and result.reached == 3, result.reason
    assert opened
    result, _ = _held_pull_then_release(ExecutionConfig(pull_reach_slack=0.05))
    assert not result.success and result.reason.startswith("unreachable: keyframe 2"), "no let-go radius: no move"


def test_the_first_motion_is_judged_from_a_standoff_the_robot_is_not_at():
    """A door's closing checks a standoff before driving there: keyframe 0 solved from that base
    (moving along the heading if need be) and the arm's way to it checked against points."""
    ik = StretchIK()
    executor = KeyframeExecutor(None, ik, ArmMotion(None, kinematics=ik.kin))
    stowed = JointState((2.0, 1.0, 0.0), 0.5, 0.0, 3.0, -0.5, 0.0, 0.45, 0.0, 0.0)
    goal = JointState((2.0, 1.0, 0.0), 0.7, 0.3, 0.0, -1.57, 0.0, 0.45, 0.0, 0.0)
    target = ik.forward(goal)
    assert executor.first_motion_clear(target, stowed, None)
    # A wall across the arm's way, 10 cm short of the target (the arm points along -y).
    g = np.arange(-0.4, 0.4, 0.02)
    x, z = np.meshgrid(target[0, 3] + g, np.arange(0.05, 1.2, 0.02))
    wall = np.column_stack([x.ravel(), np.full(x.size, target[1, 3] + 0.1), z.ravel()])
    assert not executor.first_motion_clear(target, stowed, wall)
    far = target.copy()
    far[1, 3] -= 0.6
    assert not executor.first_motion_clear(far, stowed, None), "out of the arm's reach from there"
    behind = replace(stowed, base=(2.3, 1.0, 0.0))
    assert executor.first_motion_clear(target, behind, None), "the base drives 30 cm along its heading first"


def _push_along_the_heading(config: ExecutionConfig):
    """A held push 10 cm backwards along the base's heading, then a 5 cm retreat, in the open:
    the arm alone cannot move the gripper along the heading, the base can."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.3, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        positions = np.array([[0.0, -0.5, 0.85], [-0.1, -0.5, 0.85], [-0.05, -0.5, 0.85]])
        down = matrix_quaternion(downward_targets(ctx.ik, positions[0], np.array([1.0, 0.0]))[0][:3, :3])
        return KeyframeExecutor(ctx.robot, ctx.ik, ctx.arm, config).execute(
            positions, np.array([down] * 3), np.ones(3), (0.0, 0.0, 0.0))


def test_a_push_on_beyond_the_fixed_base_reach_drives_the_base_along_its_heading():
    result = _push_along_the_heading(ExecutionConfig(push_through=0.10))
    assert result.success, result.reason
    gone = re.search(r"pushed on (\d+) mm past keyframe 1 \(covered\)", result.note)
    assert gone and 95 <= int(gone.group(1)) <= 110, result.note


def test_a_keyframe_whose_way_collides_is_taken_with_the_gripper_turned_half_a_turn():
    """The bracket under the wrist stands on one side of the gripper: where a point sits there at
    keyframe 0, the same grasp with the fingers traded (a half turn about the gripper's axis)
    keeps it clear."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.3, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        position = np.array([0.0, -0.5, 0.85])
        target = downward_targets(ctx.ik, position, np.array([1.0, 0.0]))[0]
        quaternion = matrix_quaternion(target[:3, :3])
        executor = KeyframeExecutor(ctx.robot, ctx.ik, ctx.arm)
        as_predicted = executor.fixed.solve(target, world.joint_state())
        turned = executor.fixed.solve(target @ HALF_TURN, world.joint_state())
        assert as_predicted.success and turned.success
        # A point 1 cm beyond the bracket's outer end, inside its outer sphere.
        bracket = ctx.arm.spheres(as_predicted.state)[0][6:9]
        out = (bracket[2] - bracket[0]) / np.linalg.norm(bracket[2] - bracket[0])
        obstacle = bracket[2] + 0.01 * out + np.random.default_rng(0).normal(0.0, 0.002, size=(20, 3))
        centres, radii = ctx.arm.spheres(turned.state)
        gaps = np.linalg.norm(centres[:, None] - obstacle[None], axis=2).min(axis=1) - radii
        assert gaps.min() > ctx.arm.config.clearance, "turned, the gripper keeps clear of the point"
        result = executor.execute(position[None], quaternion[None], np.zeros(1), (0.0, 0.0, 0.0), obstacles=obstacle)
        assert result.success and "half a turn" in result.note, result.reason
        reached = ctx.ik.forward(world.joint_state())
        assert reached[:3, 0] @ target[:3, 0] > 0.99, "the gripper points the same way"
        assert reached[:3, 1] @ target[:3, 1] < -0.99, "its fingers traded places"
        assert np.linalg.norm(reached[:3, 3] - position) < 0.02, "the same grasp centre"
