"""Driving with an object held from the side (skills.stowing: tuck_held, untuck_held):
turned to point backwards, the object hangs over the base's rear corner instead of 0.41 m out
beside it, so the base plans with a footprint hardly wider than the base."""

import math
from dataclasses import replace

import numpy as np
import pytest

from perception.detector import DetectorConfig, NoiseModel
from skills.base_planning import carried_footprint
from skills.context import context_for
from skills.heuristic.goto import GotoSkill
from skills.heuristic.pick import PickUpSkill
from skills.stowing import TUCK_YAW, overhang, tuck_held, untuck_held
from worlds import World, WorldConfig
from worlds import success as S
from worlds.testbeds import tabletop


@pytest.fixture(scope="module")
def holding_a_bottle():
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("bottle", (0.2, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off(), seed=0))
        assert GotoSkill().run(ctx, "bottle").success
        picked = PickUpSkill().run(ctx, "bottle")
        assert picked.success and picked.details["side"], picked.details
        yield world, ctx


def test_a_side_held_bottle_is_tucked_behind_the_base_and_turned_back(holding_a_bottle):
    world, ctx = holding_a_bottle
    truth = world.ground_truth()
    out, _ = carried_footprint(ctx)
    assert out.payload[1] < -0.25 and math.hypot(*out.payload[:2]) > 0.3, ("held out beside the base", out.payload)
    before = ctx.robot.proprioception().joints.wrist_yaw
    tucked = tuck_held(ctx)
    assert tucked == pytest.approx(before)
    world.step(duration=0.5)
    assert ctx.robot.proprioception().joints.wrist_yaw == pytest.approx(TUCK_YAW, abs=0.05)
    behind, _ = carried_footprint(ctx)
    x, y, r = behind.payload
    assert x < -0.25 and -0.2 < y < -0.1, behind.payload
    assert overhang(behind.payload[:2], r) < overhang(out.payload[:2], r) - 0.15, "far less beyond the base"
    assert S.object_held(truth, "bottle")
    assert untuck_held(ctx, tucked)
    world.step(duration=0.5)
    assert ctx.robot.proprioception().joints.wrist_yaw == pytest.approx(before, abs=0.05)
    assert np.allclose(carried_footprint(ctx)[0].payload[:2], out.payload[:2], atol=0.02)
    assert S.object_held(truth, "bottle")


def test_nothing_is_tucked_where_the_turn_would_meet_an_obstacle(holding_a_bottle):
    """A post at the bottle's height where it would pass halfway round: it stays out beside the base."""
    world, ctx = holding_a_bottle
    occupancy = ctx.world_model.occupancy
    saved = occupancy.log_odds.copy(), occupancy.top.copy()
    joints = ctx.robot.proprioception().joints
    halfway = ctx.ik.forward(replace(joints, wrist_yaw=(joints.wrist_yaw + TUCK_YAW) / 2))[:3, 3]
    ix, iy, inside = occupancy.cells(halfway[None, :2])
    assert inside[0]
    try:
        occupancy.log_odds[ix[0] - 1:ix[0] + 2, iy[0] - 1:iy[0] + 2] = 5.0
        occupancy.top[ix[0] - 1:ix[0] + 2, iy[0] - 1:iy[0] + 2] = 2.0
        assert tuck_held(ctx) is None
        assert ctx.robot.proprioception().joints.wrist_yaw == pytest.approx(joints.wrist_yaw, abs=0.02)
    finally:
        occupancy.log_odds[:], occupancy.top[:] = saved
    assert tuck_held(ctx) is not None, "clear again"


def test_overhang_is_the_reach_of_the_disc_beyond_the_base_rectangle():
    box = (-0.29, 0.05, 0.17)
    assert overhang(np.array([-0.02, -0.415]), 0.07, box) == pytest.approx(0.315)
    assert overhang(np.array([-0.29, -0.145]), 0.07, box) == pytest.approx(math.hypot(0.07, 0.045))
    assert overhang(np.array([0.21, -0.28]), 0.08, box) == pytest.approx(math.hypot(0.24, 0.19))
    assert overhang(np.array([-0.1, 0.0]), 0.05, box) == 0.0


def test_a_hold_tilted_down_is_tucked_too_but_not_one_hanging_lower(holding_a_bottle):
    """The tilted side grasp (0.7 rad down) held, not set down again (an apple from under a
    shelf's next level): tucked like a level one; pitched past `TUCK_MAX_TILT`, not."""
    from skills.stowing import TUCK_MAX_TILT
    from worlds import RobotCommand

    world, ctx = holding_a_bottle
    level = ctx.robot.proprioception().joints  # as the tests before left it (maybe tucked)
    try:
        for pitch, tucks in ((-0.7, True), (-(TUCK_MAX_TILT + 0.2), False)):
            # Held out beside the base, pointing along the arm.
            ctx.robot.step(RobotCommand(wrist_pitch=pitch, wrist_yaw=0.0), duration=2.0)
            assert ctx.robot.proprioception().joints.wrist_pitch == pytest.approx(pitch, abs=0.05)
            tucked = tuck_held(ctx)
            assert (tucked is not None) == tucks, pitch
            if tucks:
                world.step(duration=0.5)
                assert ctx.robot.proprioception().joints.wrist_yaw == pytest.approx(TUCK_YAW, abs=0.05)
    finally:
        ctx.robot.step(RobotCommand(wrist_pitch=level.wrist_pitch, wrist_yaw=level.wrist_yaw), duration=2.0)
    assert ctx.robot.proprioception().joints.wrist_yaw == pytest.approx(level.wrist_yaw, abs=0.05)
