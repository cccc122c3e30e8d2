"""Each success check is true in a constructed true state and false in a constructed false state."""

import numpy as np
import pytest
from helpers import free_floor_point, place_object, push_joint, set_articulation, volume_centre

from worlds import RobotCommand, World, WorldConfig, make
from worlds import success as S
from worlds.testbeds import tabletop


@pytest.fixture()
def world():
    w = make(seed=11, split="seen", render_gripper_camera=False)
    w.step(duration=1.0)
    yield w
    w.close()


def _surface_of(truth, obj):
    categories = {s.category for s in truth.index.surfaces}
    return [c for c in categories if S.object_on_surface(truth, obj, c)]


def test_object_on_surface(world):
    truth = world.ground_truth()
    where = _surface_of(truth, "plate")
    assert len(where) == 1
    place_object(world, "plate", free_floor_point(world))
    world.step(duration=1.0)
    assert _surface_of(truth, "plate") == []
    with pytest.raises(KeyError, match="no surface"):
        S.object_on_surface(truth, "plate", "trampoline")


def test_object_inside_basket_and_not_after_removal(world):
    truth = world.ground_truth()
    assert S.object_inside(truth, "lemon", "basket")
    place_object(world, "lemon", free_floor_point(world))
    world.step(duration=1.0)
    assert not S.object_inside(truth, "lemon", "basket")


@pytest.mark.parametrize("drawer", ["chest_of_drawers/top_drawer", "chest_of_drawers/bottom_drawer"])
def test_object_inside_an_open_drawer_then_closed_in(world, drawer):
    truth = world.ground_truth()
    other = ({"chest_of_drawers/top_drawer", "chest_of_drawers/bottom_drawer"} - {drawer}).pop()
    set_articulation(world, drawer, truth.articulation(drawer).open_range[1])
    place_object(world, "apple", volume_centre(world, drawer, lift=0.005))
    world.step(duration=1.0)
    assert S.object_inside(truth, "apple", drawer)
    assert not S.object_inside(truth, "apple", other)
    push_joint(world, truth.articulation(drawer).joint, -40.0, seconds=2.0)
    world.step(duration=1.0)
    assert S.object_inside(truth, "apple", drawer), "the apple rides in the drawer as it closes"
    assert S.articulation_closed(truth, drawer)


@pytest.mark.parametrize("receptacle", ["cabinet", "fridge"])
def test_object_inside_hinged_receptacles(world, receptacle):
    truth = world.ground_truth()
    door = f"{receptacle}/door"
    set_articulation(world, door, truth.articulation(door).open_range[1])
    assert not S.object_inside(truth, "sponge", receptacle)
    place_object(world, "sponge", volume_centre(world, receptacle, lift=0.005))
    world.step(duration=1.0)
    assert S.object_inside(truth, "sponge", receptacle)


def test_open_and_closed_thresholds(world):
    truth = world.ground_truth()
    name = "chest_of_drawers/top_drawer"
    travel = truth.articulation(name).open_range[1]
    cases = [(0.0, False, False, True), (0.08, False, False, True), (0.2, False, False, False),
             (0.6, True, False, False), (0.97, True, True, False)]
    for fraction, half, full, closed in cases:
        set_articulation(world, name, fraction * travel)
        assert S.articulation_open(truth, name, 0.5) is half, fraction
        assert S.articulation_open(truth, name, 1.0) is full, fraction
        assert S.articulation_closed(truth, name) is closed, fraction
    with pytest.raises(ValueError):
        S.articulation_open(truth, name, 1.5)


def test_candies_in_bowl(world):
    truth = world.ground_truth()
    assert not S.candies_in(truth, "bowl")
    centre = volume_centre(world, "bowl", lift=0.01)
    candies = truth.object_names(role="candy")
    for i, name in enumerate(candies):
        a = 2 * np.pi * i / len(candies)
        r = 0.02 if i % 2 else 0.035
        place_object(world, name, centre + [r * np.cos(a), r * np.sin(a), 0.008 + 0.016 * (i % 3)])
    world.step(duration=1.0)
    assert S.candies_in(truth, "bowl")
    # Half is enough: move all but half of them out again.
    for name in candies[: len(candies) // 2 + 1]:
        place_object(world, name, free_floor_point(world) + [0, 0.03 * candies.index(name), 0.01])
    world.step(duration=0.5)
    assert not S.candies_in(truth, "bowl")


def test_object_in_hand(world):
    truth = world.ground_truth()
    person = next(f for f in world.apartment.furniture if f.category == "human")
    hand = person.surfaces[0]
    held = [o for o in truth.object_names(role="target") if S.object_in_hand(truth, o)]
    other = "apple" if "apple" not in held else "sponge"
    assert not S.object_in_hand(truth, other)
    hx, hy = person.pose.transform(*hand.rect.center)
    for name in held:
        place_object(world, name, free_floor_point(world))
    place_object(world, other, (hx, hy, hand.z + 0.002))
    world.step(duration=1.5)
    assert S.object_in_hand(truth, other)


def test_object_held_false_when_resting_and_collision_check():
    """Resting on a table is not held; pushing the gripper into the table is a collision."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("bottle", (0.25, -0.7)))
    with world:
        truth = world.ground_truth()
        world.step(duration=0.5)
        assert S.object_on_surface(truth, "bottle", "table")
        assert not S.object_held(truth, "bottle")
        assert not S.robot_collided_with_furniture(truth)
        world.step(RobotCommand(lift=0.25, wrist_yaw=0.0, wrist_pitch=0.0), duration=2.0)
        assert world.collision_steps == 0
        world.step(RobotCommand(arm=0.3), duration=2.0)
        assert S.robot_collided_with_furniture(truth)
        assert world.collision_steps > 0


def test_unknown_names_say_what_exists(world):
    truth = world.ground_truth()
    with pytest.raises(KeyError, match="bottle"):
        truth.object("unicorn")
    with pytest.raises(KeyError, match="top_drawer"):
        truth.articulation("trapdoor")
    with pytest.raises(KeyError, match="basket"):
        truth.volume("vault")
