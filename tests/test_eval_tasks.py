"""The evaluation task registry: one place for every evaluation's set-up, validity and success."""

import numpy as np
import pytest

from agent.eval_tasks import (
    SKILL_TASKS,
    SLAP_TASKS,
    DeliverTask,
    DoorTask,
    FetchTask,
    Invalid,
    SkillSetup,
    all_tasks,
    load_plan_tasks,
)
from worlds import success as S
from worlds.experts import EXPERTS
from worlds.world import make


def test_the_registry_names_every_task_of_the_three_evaluations():
    tasks = all_tasks()
    assert {n for n in tasks if n.startswith("skill/")} == {f"skill/{k}" for k in SKILL_TASKS}
    assert {n for n in tasks if n.startswith("slap/")} == {f"slap/{k}" for k in EXPERTS}
    assert {n for n in tasks if n.startswith("e2e/")} == {f"e2e/{t.id}" for t in load_plan_tasks()}
    assert set(SKILL_TASKS) == {"goto", "pick_up", "place_on", "take_from_human", "open_object", "close_object",
                                "wipe", "pour_into", "hand_over"}
    assert all(t.name == k for k, t in (*SKILL_TASKS.items(), *SLAP_TASKS.items()))
    with pytest.raises(ValueError, match="place_on, wipe, pour_into or hand_over"):
        DeliverTask("juggle")


def _setup(task, seed: int):
    world = make(seed=seed, split="unseen", render_gripper_camera=False)
    world.step(duration=1.0)
    return world, task.set_up(world, np.random.default_rng(seed))


def test_a_delivery_fetches_first_as_preconditions_and_names_its_destination_from_the_drive_there():
    world, setup = _setup(DeliverTask("place_on"), 100000)
    with world:
        assert isinstance(setup, SkillSetup)
        verbs = [s.verb for s in setup.steps]
        assert verbs == ["goto", "pick_up", "goto", "place_on"]
        assert [s.precondition for s in setup.steps] == [True, True, False, False]
        assert setup.steps[0].argument == setup.steps[1].argument == setup.target
        destination = setup.steps[3].argument
        assert setup.steps[2].argument == destination and setup.steps[2].label == f"{setup.target} -> {destination}"
        # The pick's check is the world's: nothing is held at the start.
        assert setup.steps[1].check is not None and not setup.steps[1].check(world)
        assert not S.object_held(world.ground_truth(), setup.target)
        # The robot was put about 1.2 m from the object, on free floor.
        x, y, _ = world.joint_state().base
        obj = world.ground_truth().object_position(setup.target)
        assert 0.8 < float(np.hypot(obj[0] - x, obj[1] - y)) < 1.8


def test_closing_a_door_needs_the_opening_to_have_worked():
    world, setup = _setup(DoorTask("close_object"), 100000)
    with world:
        assert isinstance(setup, SkillSetup)
        assert [(s.verb, s.precondition) for s in setup.steps] == [
            ("goto", True), ("open_object", True), ("close_object", False)]
        assert setup.steps[1].check is not None and not setup.steps[1].check(world), "the door starts shut"
    world, opening = _setup(DoorTask("open_object"), 100000)
    with world:
        assert [(s.verb, s.precondition) for s in opening.steps] == [("goto", False), ("open_object", False)]


def test_taking_from_the_person_is_invalid_where_the_person_holds_nothing():
    task = FetchTask("take_from_human", from_person=True)
    outcomes = []
    for seed in range(100000, 100006):
        with make(seed=seed, split="unseen", render_gripper_camera=False) as world:
            world.step(duration=1.0)
            truth = world.ground_truth()
            held = [o for o in truth.object_names(role="target") if S.object_in_hand(truth, o)]
            setup = task.set_up(world, np.random.default_rng(seed))
            outcomes.append(bool(held))
            if not held:
                assert isinstance(setup, Invalid) and setup.reason == "the person holds nothing here"
            elif isinstance(setup, SkillSetup):
                assert setup.target == held[0] and [s.verb for s in setup.steps] == ["goto", "take_from_human"]
            else:
                assert setup.reason == f"no free floor near the {held[0]}"
    assert any(outcomes), "some apartment has the person holding something"
