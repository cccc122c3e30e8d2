"""A plan's goal conditions (read off symbolically) and the world's verdict on them in constructed states."""

import numpy as np

from agent.goals import ApartmentNouns, Condition, goal_conditions, judge
from planner.grammar import parse_plan
from tests.helpers import place_object, set_articulation, volume_centre
from worlds.world import World, WorldConfig

PUT_AWAY = 'goto("bottle")\npick_up("bottle")\ngoto("fridge")\nopen_object("fridge")\nplace_in("fridge")\n' \
           'close_object("fridge")'


def test_put_away_goal_is_inside_and_closed():
    assert goal_conditions(parse_plan(PUT_AWAY)) == (Condition("inside", "bottle", "fridge"),
                                                     Condition("closed", "fridge"))


def test_family_goals_follow_the_held_object():
    pour_then_place = parse_plan('goto("table")\npick_up("cup of candies")\ngoto("bowl")\npour_into("bowl")\n'
                                 'goto("desk")\nplace_on("desk")')
    assert goal_conditions(pour_then_place) == (Condition("on", "cup of candies", "desk"), Condition("poured", "bowl"))
    from_drawer_to_human = parse_plan('goto("drawer")\nopen_object("drawer")\npick_up("spoon")\n'
                                      'close_object("drawer")\ngoto("human")\nhand_over("spoon")')
    assert goal_conditions(from_drawer_to_human) == (Condition("in_hand", "spoon"), Condition("closed", "drawer"))
    still_holding = parse_plan('goto("human")\ntake_from_human("cup of candies")\ngoto("pot")\npour_into("pot")')
    assert goal_conditions(still_holding) == (Condition("poured", "pot"), Condition("held", "cup of candies"))
    assert goal_conditions(parse_plan('goto("table")')) == ()


def test_inventory_names_the_apartment_by_canonical_nouns():
    world = World(WorldConfig(seed=0))
    nouns = ApartmentNouns(world.ground_truth())
    assert {"bottle", "fridge", "kitchen counter", "table", "drawer", "top drawer", "human"} <= nouns.all()
    assert sorted(nouns.articulations["drawer"]) == ["chest_of_drawers/bottom_drawer", "chest_of_drawers/top_drawer"]
    categories = {o.category for o in world.apartment.objects}
    absent = next(n for n in ("keys", "teapot", "stapler", "umbrella") if n not in categories)
    assert absent not in nouns.all()


def test_verdict_on_a_bottle_in_the_fridge():
    world = World(WorldConfig(seed=0))
    set_articulation(world, "fridge/door", 0.0)
    place_object(world, "bottle", volume_centre(world, "fridge", lift=0.005))
    for _ in range(20):
        world.step(None, 0.1)
    conditions = goal_conditions(parse_plan(PUT_AWAY))
    verdict = judge(world.ground_truth(), conditions)
    assert verdict.success, verdict.summary()
    lo, hi = world.ground_truth().articulation("fridge/door").open_range
    set_articulation(world, "fridge/door", 0.6 * hi)
    verdict = judge(world.ground_truth(), conditions)
    assert not verdict.success and [r.satisfied for r in verdict.results] == [True, False]


def test_verdict_names_what_the_apartment_lacks():
    world = World(WorldConfig(seed=0))
    verdict = judge(world.ground_truth(), [Condition("on", "teapot", "table")])
    assert not verdict.success and "no teapot" in verdict.results[0].reason
    assert not judge(world.ground_truth(), []).success
    bottle = world.ground_truth().object_position("bottle")
    assert np.all(np.isfinite(bottle))
