"""Leaving a start pose that the map, seen closer since, puts within the planner's margin."""

import math
from types import SimpleNamespace

import numpy as np

from skills.base import ExecutionState
from skills.base_planning import base_planner
from skills.motion.base_planner import PlannerConfig
from skills.navigation import ESCAPE_RADII, _step_clear, escape_path
from skills.world_model import WorldModel


def _beside_a_counter(base_pose):
    """A mapped 4 x 4 m room with a counter along y = 2.5-3.1 m, x = 0.5-3.5 m."""
    model = WorldModel(detector=None)
    occ = model.occupancy
    ix, iy, _ = occ.cells(np.array([[0.0, 0.0]]))
    i0, j0 = ix[0], iy[0]
    occ.explored[i0:i0 + 80, j0:j0 + 80] = True
    occ.log_odds[i0:i0 + 80, j0:j0 + 80] = -2.0
    counter = (slice(i0 + 10, i0 + 70), slice(j0 + 50, j0 + 62))
    occ.log_odds[counter], occ.top[counter] = 2.0, 0.9
    robot = SimpleNamespace(proprioception=lambda: SimpleNamespace(base_pose=base_pose))
    return SimpleNamespace(robot=robot, world_model=model, state=ExecutionState())


def test_the_way_out_from_beside_a_counter_ends_where_the_full_margin_holds():
    config = PlannerConfig()
    # Heading +x along the counter, its left side (the base's half width is 0.17 m) 3 cm from the
    # counter's edge: on the 5 cm grid, a clearance of one cell, not more than the margin.
    here = (2.0, 2.5 - 0.17 - 0.03, 0.0)
    ctx = _beside_a_counter(here)
    strict = base_planner(ctx, config, here)
    assert not strict.valid(*here), "within the 5 cm margin"
    assert not _step_clear(ctx, strict), "driving along the counter gains no clearance"
    path = escape_path(ctx, config)
    assert path is not None and path.waypoints[0] == here
    end = path.waypoints[-1]
    assert strict.valid(*end)
    assert math.hypot(end[0] - here[0], end[1] - here[1]) <= max(ESCAPE_RADII) + 1e-9
    assert end[1] < here[1], "away from the counter"
    relaxed = base_planner(ctx, PlannerConfig(margin=0.0), here)
    assert relaxed.executable(list(path.waypoints)) is None, "every motion keeps the footprint off the counter"
    # Pressed against the counter (the footprint on its cells), there is no way out to plan.
    assert escape_path(_beside_a_counter((2.0, 2.5 - 0.17 + 0.03, 0.0)), config) is None
