"""The container experts' set-up geometry (worlds.experts.containers): where the container is
moved to, where the basket leaves room beside the lemon, and that the lemon travels with the
basket. Their physical episodes are in test_experts.py's slow set."""

import math

import numpy as np
import pytest

from worlds import make
from worlds.experts.containers import EDGE_INSET, LEMON_RADIUS, basket_free_spot, container_frame, move_near_edge
from worlds.experts.take import support_sides


@pytest.fixture(scope="module")
def basket_world():
    world = make(seed=1, split="seen", render_gripper_camera=False)
    yield world
    world.close()


def _basket_local(world, point):
    origin, yaw = container_frame(world, "basket")
    d = np.asarray(point) - origin
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def test_basket_moves_to_its_nearest_free_edge_with_the_lemon_inside(basket_world):
    world = basket_world
    truth = world.ground_truth()
    rng = np.random.default_rng(3)
    before = _basket_local(world, truth.object_position("lemon"))
    assert support_sides(world, container_frame(world, "basket")[0])[1][0][1] > EDGE_INSET[1]  # it must move
    move_near_edge(world, "basket", rng, ("lemon",))
    origin, _ = container_frame(world, "basket")
    _, sides = support_sides(world, origin)
    assert EDGE_INSET[0] - 0.01 <= sides[0][1] <= EDGE_INSET[1] + 0.01
    after = _basket_local(world, truth.object_position("lemon"))
    assert np.linalg.norm(after[:2] - before[:2]) < 0.01
    assert truth.in_volume(truth.object_com("lemon"), truth.volume("basket"))
    # Once near the edge it stays where it is.
    move_near_edge(world, "basket", rng, ("lemon",))
    assert np.allclose(container_frame(world, "basket")[0], origin, atol=0.005)


def test_free_spot_in_the_basket_leaves_room_for_the_object_beside_the_lemon(basket_world):
    world = basket_world
    truth = world.ground_truth()
    volume = truth.volume("basket")
    radius = truth.object("apple").radius
    lemon = _basket_local(world, truth.object_position("lemon"))
    rng = np.random.default_rng(0)
    for _ in range(30):
        local = _basket_local(world, basket_free_spot(world, rng, radius))
        assert abs(local[0]) + radius <= volume.hi[0] - 0.009
        assert abs(local[1]) <= 0.02 + 1e-9
        assert abs(local[0] - lemon[0]) >= LEMON_RADIUS + radius + 0.01 - 1e-9
        assert local[2] == pytest.approx(volume.lo[2], abs=0.006)
