"""Handing over: the palm found among a person's points (not the body's most common level), and
a real hand-over into the mannequin's hand in a fixed apartment."""

import numpy as np
import pytest

from perception.detector import DetectorConfig
from skills.context import context_for
from skills.failures import FailureKind
from skills.heuristic.goto import GotoSkill
from skills.heuristic.goto_poses import look_poses_around
from skills.heuristic.handover import HandOverConfig, HandOverSkill, hand_spots
from skills.heuristic.pick import PickUpSkill
from worlds import make
from worlds import success as S


def grid(x0, x1, y0, y1, z0, z1, step=0.005):
    xs, ys, zs = (np.arange(a, b + 1e-9, step) if b > a else np.array([a]) for a, b in ((x0, x1), (y0, y1), (z0, z1)))
    return np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), -1).reshape(-1, 3)


def mannequin(palm_z=0.79):
    """A person seen from the front-left: a torso (a vertical cylinder, many points at every
    height), a forearm out along +x, a 15 x 13 cm palm at ``palm_z`` centred at (0.52, 0) with
    2 cm rims at its far end and sides."""
    a = np.linspace(0, np.pi, 60)
    torso = np.concatenate([np.stack([0.16 * np.cos(a), 0.16 * np.sin(a) + 0.0, np.full(60, z)], 1)
                            for z in np.arange(0.1, 1.5, 0.004)])
    forearm = grid(0.12, 0.42, -0.03, 0.03, palm_z + 0.05, palm_z + 0.05)
    palm = grid(0.445, 0.595, -0.065, 0.065, palm_z, palm_z)
    rims = np.concatenate([grid(0.595, 0.6, -0.065, 0.065, palm_z, palm_z + 0.02),
                           grid(0.46, 0.58, 0.065, 0.07, palm_z, palm_z + 0.015),
                           grid(0.46, 0.58, -0.07, -0.065, palm_z, palm_z + 0.012)])
    return np.concatenate([torso, forearm, palm, rims])


def test_the_palm_is_found_between_its_rims_and_not_on_the_body():
    points = mannequin()
    spots, height = hand_spots(points, points, HandOverConfig())
    assert height == pytest.approx(0.79, abs=0.003)
    assert len(spots) > 0
    # 2.5 cm kept from the rims, less one 1 cm raster cell
    assert np.all((spots[:, 0] > 0.445) & (spots[:, 0] < 0.595 - 0.015)), "inside the palm, clear of the finger rim"
    assert np.all(np.abs(spots[:, 1]) < 0.065 - 0.015), "clear of thumb and heel"


def test_something_already_in_the_hand_takes_its_room():
    points = mannequin()
    cup = grid(0.49, 0.55, -0.03, 0.03, 0.80, 0.88)
    spots, _ = hand_spots(points, np.concatenate([points, cup]), HandOverConfig())
    dx = np.maximum.reduce([0.49 - spots[:, 0], spots[:, 0] - 0.55, np.zeros(len(spots))])
    dy = np.maximum.reduce([-0.03 - spots[:, 1], spots[:, 1] - 0.03, np.zeros(len(spots))])
    assert len(spots) and np.all(np.hypot(dx, dy) >= 0.015), "2.5 cm (less a raster cell) kept from the cup"


def test_no_hand_no_spots():
    points = mannequin()
    body = points[np.linalg.norm(points[:, :2], axis=1) < 0.2]
    assert hand_spots(body, body, HandOverConfig()) is None


def test_looks_for_a_hidden_hand_go_round_the_person_not_back():
    body, first = np.array([2.0, 1.0]), 0.0  # the first look was from +x
    firsts = [look_poses_around(body, first, look, 1.1)[0] for look in range(3)]
    expected = [(2.0, 2.1), (2.0, -0.1), (0.9, 1.0)]  # +90, -90 and 180 degrees around
    for (x, y, yaw), (ex, ey) in zip(firsts, expected, strict=True):
        assert (x, y) == pytest.approx((ex, ey), abs=1e-9)
        arm = np.array([np.cos(yaw - np.pi / 2), np.sin(yaw - np.pi / 2)])
        assert arm @ (body - [x, y]) == pytest.approx(1.1), "the arm side faces the person"
    assert len(look_poses_around(body, first, 0, 1.1)) == 3


def test_hand_over_refuses_an_object_it_does_not_hold():
    with make(seed=0, render_gripper_camera=False) as world:
        ctx = context_for(world, DetectorConfig(seed=0))
        before = world.proprioception().joints
        result = HandOverSkill().run(ctx, "cup")
        assert not result.success and result.kind == FailureKind.NOT_HELD
        assert "holds nothing" in result.reason
        assert world.proprioception().joints.base == pytest.approx(before.base, abs=1e-3), "the robot did not move"


def test_the_cup_taken_from_the_person_is_handed_back_into_the_hand():
    with make(seed=0, render_gripper_camera=False) as world:
        ctx = context_for(world, DetectorConfig(seed=0))
        steps = ((GotoSkill(), "cup"), (PickUpSkill(), "cup"), (GotoSkill(), "human"), (HandOverSkill(), "cup"))
        for skill, arg in steps:
            result = skill.run(ctx, arg)
            assert result.success, (skill.verb, result.reason)
        world.step(duration=2.0)
        assert S.object_in_hand(world.ground_truth(), "cup")
