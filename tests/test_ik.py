"""Gripper IK reaches sampled reachable poses within 5 mm / 3 degrees and refuses unreachable ones."""

import dataclasses
import math

import numpy as np
import pytest

from skills.motion.ik import IKConfig, StretchIK
from worlds.kinematics import JointState


@pytest.fixture(scope="module")
def ik():
    return StretchIK()


def random_state(rng, base=(0.0, 0.0, 0.0)):
    return JointState(base, rng.uniform(0.1, 1.05), rng.uniform(0.0, 0.5), rng.uniform(-1.5, 3.8),
                      rng.uniform(-1.5, 0.5), rng.uniform(-3.0, 3.0), 0.0, 0.0, 0.0)


def angle_between(a, b):
    return math.acos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1, 1))


def test_reaches_sampled_reachable_poses(ik):
    rng = np.random.default_rng(7)
    for _ in range(25):
        target = ik.forward(random_state(rng, base=(1.0, 2.0, 0.4)))
        start = JointState((1.1, 2.05, 0.6), 0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        result = ik.solve(target, start)
        assert result.success, result.reason
        reached = ik.forward(result.state)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 0.005
        assert angle_between(reached, target) < math.radians(3)
        lo, hi = ik.config.limits["arm"]
        assert lo <= result.state.arm <= hi and 0.0 <= result.state.lift <= 1.1


def test_base_moves_only_along_its_heading(ik):
    rng = np.random.default_rng(3)
    start = JointState((0.5, -0.2, 1.0), 0.6, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for _ in range(10):
        moved = random_state(rng)
        shift = rng.uniform(-0.3, 0.3)
        turn = rng.uniform(-0.5, 0.5)
        base = (0.5 + shift * math.cos(1.0), -0.2 + shift * math.sin(1.0), 1.0 + turn)
        target = ik.forward(dataclasses.replace(moved, base=base))
        result = ik.solve(target, start)
        assert result.success, result.reason
        bx, by, _ = result.state.base
        lateral = -(bx - 0.5) * math.sin(1.0) + (by + 0.2) * math.cos(1.0)
        assert abs(lateral) < 1e-9, "a differential drive cannot slide sideways"


def test_refuses_unreachable_targets():
    fixed = StretchIK(IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0))
    start = JointState((0.0, 0.0, 0.0), 0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    far = np.eye(4)
    far[:3, 3] = [3.0, 3.0, 0.5]
    result = fixed.solve(far, start)
    assert not result.success and "unreachable" in result.reason
    too_high = np.eye(4)
    too_high[:3, 3] = [0.0, -0.5, 2.5]
    assert not fixed.solve(too_high, start).success


def test_a_seed_stuck_short_of_an_unreachable_target_is_given_up_early():
    """With the base fixed, a gripper pose 10 cm ahead of one the arm reaches is out of reach (the
    arm extends sideways); the seeds settle a few cm short within a few iterations. The solver
    stops there instead of running out its iterations, with the verdict and the residual that
    running them out gives."""
    start = JointState((0.0, 0.0, 0.0), 0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    fixed = IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0)
    early, patient = StretchIK(fixed), StretchIK(dataclasses.replace(fixed, stall_step=0.0))
    target = early.forward(JointState((0.0, 0.0, 0.0), 0.8, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    target[0, 3] += 0.1
    for seed in early._seeds(start)[:3]:
        quick, slow = early._solve_from(target, start, seed), patient._solve_from(target, start, seed)
        assert not quick.success and not slow.success
        assert "stalled" in quick.reason and quick.iterations < 20
        assert slow.iterations == fixed.max_iterations
        assert quick.position_error == pytest.approx(slow.position_error, abs=1e-4)
        assert quick.position_error > 0.05


def test_rejects_a_non_rigid_target(ik):
    start = JointState((0.0, 0.0, 0.0), 0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="rigid"):
        ik.solve(np.full((4, 4), 2.0), start)
