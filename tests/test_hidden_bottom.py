"""An object whose lower part went unseen (its side faces lost to the mask's erosion) stands on
the surface seen around it: the pads close that high above the surface, not above the top face
seen alone."""

from __future__ import annotations

import numpy as np
import pytest

from skills.heuristic.grasp_geometry import (
    GRASP_CENTER_BEYOND_PADS,
    GraspConfig,
    object_bottom,
    plan_top_down,
    surface_under,
)
from skills.heuristic.pick import TAKE_CONFIG
from skills.heuristic.pick_config import PickConfig

TABLE = 0.731


def grid(centre, half, z, step=0.01):
    xs = np.arange(centre[0] - half[0], centre[0] + half[0] + 1e-9, step)
    ys = np.arange(centre[1] - half[1], centre[1] + half[1] + 1e-9, step)
    x, y = np.meshgrid(xs, ys)
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])


def sponge_top_only(table_step: float = 0.01, rim_step: float = 0.005):
    """The top centimetre of a 10 x 6.6 cm sponge standing on the table (its sides unseen), and
    the scene: the table around it, less the sponge's footprint, plus the sponge's rim just
    outside the eroded mask: its side faces, from the table to its top."""
    rng = np.random.default_rng(0)
    top = grid((1.0, 2.0), (0.04, 0.023), 0.769, 0.005)
    points = np.concatenate([top, top - [0.0, 0.0, 0.011]]) + rng.normal(0.0, 0.001, (2 * len(top), 3))
    table = grid((1.0, 2.0), (0.2, 0.2), TABLE, table_step)
    table = table[(np.abs(table[:, 0] - 1.0) > 0.055) | (np.abs(table[:, 1] - 2.0) > 0.038)]
    ring = grid((1.0, 2.0), (0.05, 0.033), 0.0, rim_step)
    ring = ring[(np.abs(ring[:, 0] - 1.0) > 0.045) | (np.abs(ring[:, 1] - 2.0) > 0.028)]
    rim = np.concatenate([ring + [0.0, 0.0, z] for z in np.arange(0.735, 0.769, rim_step)])
    return points, np.concatenate([table, rim])


def test_the_surface_under_is_the_table_not_the_objects_own_rim():
    points, scene = sponge_top_only()
    assert surface_under(points, scene) == pytest.approx(TABLE, abs=0.003)


def test_the_rim_does_not_count_even_where_its_points_outnumber_the_tables():
    points, scene = sponge_top_only(table_step=0.02, rim_step=0.0025)
    near = np.linalg.norm(scene[:, :2] - [1.0, 2.0], axis=1) < 0.12
    assert (scene[near, 2] > TABLE + 0.003).sum() > 5 * (scene[near, 2] < TABLE + 0.003).sum()
    assert surface_under(points, scene) == pytest.approx(TABLE, abs=0.003)
    assert surface_under(points, scene, gap=0.0) > TABLE + 0.005, "the gap is what keeps the sides out"


def test_a_neighbours_side_does_not_raise_the_surface():
    points, scene = sponge_top_only()
    # A bottle 9 cm away: its near side, points spread from the table up.
    z = np.linspace(TABLE, 0.95, 60)
    side = np.column_stack([np.full(60, 1.09), np.full(60, 2.0), z])
    assert surface_under(points, np.concatenate([scene, side, side + [0.0, 0.005, 0.0]])) == pytest.approx(
        TABLE, abs=0.003)


def test_no_surface_in_view_is_none():
    points, _ = sponge_top_only()
    assert surface_under(points, np.zeros((0, 3))) is None
    assert surface_under(points, grid((1.0, 2.0), (0.2, 0.2), 0.5)) is None, "more than 5 cm below: not its support"


@pytest.mark.parametrize(("support", "bottom"), [
    (TABLE, TABLE),            # 2.7 cm below the lowest point seen: the lower part was hidden
    (0.752, 0.758),            # 6 mm below: the points seen are the bottom
    (0.70, 0.758),             # 5.8 cm below: another surface
    (None, 0.758),
])  # fmt: skip
def test_the_bottom_is_the_support_only_where_it_lies_clearly_lower(support, bottom):
    points = np.column_stack([np.zeros(100), np.zeros(100), np.linspace(0.758, 0.769, 100)])
    assert object_bottom(points, support) == pytest.approx(bottom, abs=2e-4)


def test_the_pads_close_above_the_table_not_above_the_top_face_seen():
    points, scene = sponge_top_only()
    config = GraspConfig()
    seen = plan_top_down(points, np.array([1.0, 1.2]), config)
    supported = plan_top_down(points, np.array([1.0, 1.2]), config, support=surface_under(points, scene))
    # Seen alone, the bottom is 1.1 cm under the top and the pads close min_height above it:
    # above the sponge's real top (0.769).
    assert seen.position[2] + GRASP_CENTER_BEYOND_PADS > 0.769
    # Standing on the table, the pads close pinch_depth under the top, inside the sponge.
    assert supported.bottom == pytest.approx(TABLE, abs=0.003)
    assert supported.position[2] + GRASP_CENTER_BEYOND_PADS == pytest.approx(
        max(TABLE + config.min_height, supported.top - config.pinch_depth), abs=1e-9)
    assert TABLE < supported.position[2] + GRASP_CENTER_BEYOND_PADS < 0.769


def test_a_persons_hand_is_not_taken_for_a_support():
    assert PickConfig().bottom_from_support and not TAKE_CONFIG.bottom_from_support
