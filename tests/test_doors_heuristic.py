"""Opening hinged doors from perception (skills.heuristic.doors) and how the agent routes to it."""

import math

import numpy as np
import pytest

from agent.skill_choice import SkillChoice, build_registry
from skills.base import RoutedSkill
from skills.heuristic.doors import CloseHingedDoorSkill, OpenHingedDoorSkill, door_angle, obstacle_rects, perceive_door
from skills.motion.base_planner import GridMap
from skills.motion.standoff import facing_yaw
from tests.test_fronts import _free_grid, _fridge
from worlds import make
from worlds import success as S
from worlds.door_geometry import hook_pose


def test_perceived_door_has_its_hinge_at_the_end_away_from_the_handle():
    # The fixture: front x = 0 facing +x, y in [-0.4, 0.4]; bar points on x = 0.05 at y 0.33-0.35,
    # z 0.8-1.1: the bar's axis is one radius (1 cm) behind them.
    door = perceive_door(_fridge(np.random.default_rng(0)), _free_grid(), viewpoint=(1.2, 1.0))
    assert np.allclose(door.normal, (1.0, 0.0), atol=0.02)
    assert np.allclose(door.tangent, (0.0, 1.0), atol=0.02)
    assert door.width == pytest.approx(0.8, abs=0.02)
    assert door.bar == pytest.approx([0.04, 0.34, 0.95], abs=0.01)
    assert door.hinge == pytest.approx([-0.02, -0.4, 0.0], abs=0.015)
    geometry = door.geometry(thickness=0.02)
    # Closed, the model's handle is the bar; a quarter turn outward swings the bar's offset
    # (out, along) = (lx, ly) from the hinge to (ly, -lx): out along the normal, the free edge first.
    assert geometry.handle(0.0) == pytest.approx(door.bar, abs=1e-9)
    lx, ly = (door.bar - door.hinge)[:2]
    assert geometry.handle(math.pi / 2) == pytest.approx(door.hinge + np.array([ly, -lx, door.bar[2]]), abs=1e-9)
    point, direction = hook_pose(geometry, 0.0)
    assert direction == pytest.approx([0.0, -1.0], abs=0.03)  # along the face, from beyond the free edge


def test_a_front_without_a_handle_is_refused():
    with pytest.raises(ValueError, match="handle"):
        perceive_door(_fridge(np.random.default_rng(0), handle=False), _free_grid(), viewpoint=(1.2, 1.0))


def test_obstacle_rects_are_the_blocked_cells_near_the_door():
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[2, 3] = blocked[9, 9] = True
    rects = obstacle_rects(GridMap(blocked, (0.0, 0.0), 0.1), np.array([0.2, 0.3, 0.0]), radius=0.5)
    assert rects == pytest.approx(np.array([[0.2, 0.3, 0.3, 0.4]]))


def test_hinged_doors_default_to_the_heuristic_skill_and_a_verb_choice_overrides_it():
    opener = build_registry(SkillChoice(learned=False)).get("open_object")
    assert isinstance(opener, RoutedSkill)
    assert isinstance(opener.skill_for("fridge"), OpenHingedDoorSkill)
    assert opener.skill_for("top drawer") is None and not opener.trained_for("top drawer")
    assert not any(verb == "open_object" for verb, _ in SkillChoice({"open_object": "slap"}).resolved_calls())
    calls = SkillChoice({"open_object(cabinet)": "slap"}).resolved_calls()
    assert calls[("open_object", "fridge")] == "heuristic" and calls[("open_object", "cabinet")] == "slap"
    assert calls[("place_in", "fridge")] == calls[("close_object", "cabinet")] == "heuristic"
    with pytest.raises(ValueError, match="no heuristic skill for open_object"):
        SkillChoice({"open_object(top drawer)": "heuristic"})


def test_door_angle_is_the_swing_whose_panel_holds_the_points():
    door = perceive_door(_fridge(np.random.default_rng(0)), _free_grid(), viewpoint=(1.2, 1.0)).geometry(0.02)
    rng = np.random.default_rng(1)
    a, b = door.panel(math.radians(63.0))
    t = rng.uniform(0.0, 1.0, 400)
    panel = np.column_stack([a + t[:, None] * (b - a), rng.uniform(0.3, 1.4, 400)])
    noise = np.column_stack([rng.uniform(-1, 1, (100, 2)), rng.uniform(0.3, 1.4, 100)])
    theta, support = door_angle(door, np.concatenate([panel, noise]), tolerance=0.03)
    assert math.degrees(theta) == pytest.approx(63.0, abs=1.5)
    assert support >= 400


def test_the_skills_open_and_close_the_default_apartments_fridge_from_before_its_front():
    world = make(seed=0, split="seen", render_gripper_camera=False)
    try:
        from skills.context import context_for
        from skills.looking import look_around

        fridge = next(f for f in world.apartment.furniture if f.category == "fridge")
        c, s = math.cos(fridge.pose.yaw), math.sin(fridge.pose.yaw)
        normal = (c, s)
        centre = np.array([fridge.pose.x, fridge.pose.y]) + fridge.size[0] / 2 * np.array(normal)
        world.place_robot(*(centre + 0.8 * np.array(normal)), facing_yaw(normal))
        ctx = context_for(world)
        look_around(ctx, ["fridge"])
        result = OpenHingedDoorSkill().run(ctx, "fridge")
        world.step(duration=1.0)
        assert result.success, result.reason
        # The base turned in place to the standoff's heading after the drive (which stops within 2 deg).
        assert abs(result.details["heading_error_deg"]) <= 0.6
        assert "fridge" in ctx.state.opened
        articulation = next(a for a in world.ground_truth().index.articulations.values() if a.category == "fridge")
        assert S.articulation_open(world.ground_truth(), articulation.name, 0.5)
        ctx.state.held = "bottle"
        refused = OpenHingedDoorSkill().run(ctx, "fridge")
        assert not refused.success and "gripper holds" in refused.reason
        ctx.state.held = None
        closed = CloseHingedDoorSkill().run(ctx, "fridge")
        world.step(duration=1.0)
        assert closed.success, closed.reason
        assert S.articulation_closed(world.ground_truth(), articulation.name)
        assert "fridge" not in ctx.state.opened
    finally:
        world.close()
