"""Keyframe execution (skills.slap.execution): the way between keyframes when the straight path
leaves the arm's reach."""

import numpy as np

from perception.detector import DetectorConfig, NoiseModel
from skills.context import context_for
from skills.heuristic.grasping import downward_targets
from skills.motion.ik import IKResult
from skills.slap.execution import KeyframeExecutor, matrix_quaternion
from worlds import World, WorldConfig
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
    assert result.reason.startswith("unreachable: the path to keyframe 1 leaves the arm's reach")
