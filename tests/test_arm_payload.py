"""The held object in the arm's collision check (skills.motion.arm.Payload)."""

from dataclasses import replace

import numpy as np
import pytest

from skills.motion.arm import ArmMotion, Payload
from worlds.kinematics import JointState

POSE = JointState((0.0, 0.0, 0.0), 0.8, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_payload_spheres_hang_from_the_grasp_centre():
    arm = ArmMotion(robot=None)
    bare, bare_r = arm.spheres(POSE)
    held, held_r = arm.spheres(POSE, Payload(below=0.1, above=0.05, radius=0.035))
    extra, extra_r = held[len(bare):], held_r[len(bare):]
    assert np.allclose(held[:len(bare)], bare) and np.allclose(extra_r, 0.035)
    assert np.allclose(extra[:, :2], bare[0, :2])  # a vertical column through the grasp centre
    assert extra[:, 2].min() == pytest.approx(bare[0, 2] - 0.1)
    assert extra[:, 2].max() == pytest.approx(bare[0, 2] + 0.05)
    assert np.all(np.diff(extra[:, 2]) <= 0.035 + 1e-9)  # no gaps between the spheres


def test_a_shelf_edge_under_the_held_object_blocks_only_with_the_payload():
    arm = ArmMotion(robot=None)
    grasp = arm.spheres(POSE)[0][0]
    edge = grasp + np.array([0.0, 0.0, -0.08])
    goal = replace(POSE, lift=0.82)
    assert arm.first_clear_order(POSE, goal, edge[None]) is not None
    assert arm.first_clear_order(POSE, goal, edge[None], Payload(below=0.1, above=0.0)) is None
    with pytest.raises(ValueError):
        Payload(below=-0.1, above=0.0)
