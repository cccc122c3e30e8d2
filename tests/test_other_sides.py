"""Standoffs on the other sides of an object whose grasps are blocked from where the robot stands."""

import math
from types import SimpleNamespace

import numpy as np

from skills.base import ExecutionState
from skills.base_planning import base_planner
from skills.heuristic.other_sides import other_side_standoffs
from skills.motion.base_planner import PlannerConfig
from skills.motion.standoff import arm_direction
from skills.world_model import WorldModel


def _room_with_table(base_pose):
    """A mapped 4 x 4 m room (walls 1.6 m high) with a 0.6 x 0.6 m table in its middle."""
    model = WorldModel(detector=None)
    occ = model.occupancy
    ix, iy, _ = occ.cells(np.array([[0.0, 0.0]]))
    i0, j0 = ix[0], iy[0]
    room = (slice(i0, i0 + 80), slice(j0, j0 + 80))
    occ.explored[room] = True
    occ.log_odds[room] = -2.0
    for wall in ((slice(i0, i0 + 80), j0), (slice(i0, i0 + 80), j0 + 79), (i0, slice(j0, j0 + 80)),
                 (i0 + 79, slice(j0, j0 + 80))):
        occ.log_odds[wall], occ.top[wall] = 2.0, 1.6
        occ.layers[(slice(None), *wall)] = True
    table = (slice(i0 + 34, i0 + 46), slice(j0 + 34, j0 + 46))  # x and y from 1.7 to 2.3 m
    occ.log_odds[table], occ.top[table] = 2.0, 0.75
    occ.layers[(slice(0, 7), *table)] = True
    robot = SimpleNamespace(proprioception=lambda: SimpleNamespace(base_pose=base_pose))
    return SimpleNamespace(robot=robot, world_model=model, state=ExecutionState())


def test_other_sides_turn_away_from_the_present_arm_direction_and_from_each_other():
    # The robot stands south of the table, its arm (to its right) pointing north at the apple.
    here = (2.0, 1.2, 0.0 + math.pi / 2 + math.pi / 2)  # heading -x: the arm points +y
    assert np.allclose(arm_direction(here[2]), [0.0, 1.0], atol=1e-9)
    ctx = _room_with_table(here)
    apple = np.array([2.0, 1.85, 0.8])  # 15 cm in from the table's south edge
    turn = math.radians(60.0)
    poses = other_side_standoffs(ctx, apple, 3, turn, PlannerConfig())
    assert len(poses) == 3
    directions = [arm_direction(p[2]) for p in poses]
    sides = [arm_direction(here[2]), *directions]
    for a in range(len(sides)):
        for b in range(a + 1, len(sides)):
            assert math.acos(float(np.clip(sides[a] @ sides[b], -1, 1))) >= turn - 1e-6
    for pose, direction in zip(poses, directions, strict=True):
        to_apple = apple[:2] - np.array(pose[:2])
        # The arm points at the apple, which lies within the downward reach (0.64 m) of the axle.
        assert 0.0 <= float(to_apple @ direction) <= 0.64 + 1e-9
        assert base_planner(ctx, PlannerConfig()).valid(*pose), "free floor, clear of the table and walls"
    # Only the table's far side is turned that far, and from there the apple (0.45 m in from
    # that edge, the base's half width and margin beyond it) is out of the downward reach.
    assert other_side_standoffs(ctx, apple, 2, math.radians(179.0), PlannerConfig()) == []
