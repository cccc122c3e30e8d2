"""Heuristic skills: grasp and placement geometry, standoff poses, the registry, and short
real episodes judged by the world's success checks."""

import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from perception.detector import Detection, DetectorConfig, NoiseModel
from skills.base import SkillFailure, SkillRegistry, timed_run
from skills.context import context_for
from skills.failures import FailureKind
from skills.heuristic.goto import GotoSkill
from skills.heuristic.grasp_geometry import (
    FLAT_TOP_MIN_SPAN,
    GRASP_CENTER_BEYOND_PADS,
    across_arm,
    flat_topped,
    plan_top_down,
    under_pads,
)
from skills.heuristic.pick import PickUpSkill
from skills.heuristic.pick_config import PickConfig
from skills.heuristic.place import PlaceConfig, PlaceOnSkill, free_spots, surface_levels
from skills.heuristic.ways_in import pre_grasp, pushes_ahead
from skills.looking import SEARCH_POSES, observe_views
from skills.motion.standoff import standoff_pose
from tests.helpers import sponge_seen_from
from worlds import World, WorldConfig, make
from worlds import success as S
from worlds.kinematics import GRASP_FRAME, JointState, StretchKinematics
from worlds.testbeds import tabletop


def box_points(centre, size, n=2000, seed=0):
    rng = np.random.default_rng(seed)
    return np.asarray(centre) + (rng.random((n, 3)) - 0.5) * np.asarray(size)


def test_grasp_closes_across_the_narrow_side_at_the_top():
    pts = box_points((1.0, 2.0, 0.55), (0.16, 0.05, 0.1))
    plan = plan_top_down(pts, np.array([1.0, 1.0]))
    assert abs(plan.closing[1]) > 0.99, "fingers close along y, the narrow side"
    assert plan.position[:2] == pytest.approx([1.0, 2.0], abs=0.01)
    assert plan.position[2] == pytest.approx(plan.top - 0.03 - GRASP_CENTER_BEYOND_PADS, abs=1e-9)
    assert not plan.rim


def test_a_sponge_seen_from_the_side_is_pinched_across_its_narrow_side_at_its_middle():
    viewer = np.array([0.4, 2.1])
    pts = sponge_seen_from(viewer)
    plan = plan_top_down(pts, viewer, round_closing=np.array([0.0, 1.0]))
    narrow = np.array([-np.sin(0.3), np.cos(0.3)])
    assert abs(plan.closing @ narrow) > 0.99, "not the base heading: the box has a flat top, it is not round"
    assert plan.position[:2] == pytest.approx([1.0, 2.0], abs=0.005), "the top face's middle, not toward the viewer"
    assert plan.width == pytest.approx(0.066, abs=0.01)


def test_under_a_low_lift_top_the_fingers_slide_in_across_the_arm_not_along_it():
    # A sponge (10 x 6.6 cm) turned 0.3 rad: its narrow side lies nearly along the arm of a base
    # heading +x (the arm reaches out along -y), so the grasp that slides in along the arm at
    # grasp height must close along the heading instead, across the sponge's length.
    viewer = np.array([0.4, 2.1])
    pts = sponge_seen_from(viewer)
    heading = np.array([1.0, 0.0])
    plan = plan_top_down(pts, viewer, round_closing=heading)
    across = across_arm(plan, pts, heading)
    assert across is not None and across.closing @ heading == pytest.approx(1.0)
    # Its extent along x about the centre is 0.10 cos 0.3 + 0.066 sin 0.3 = 0.115 m; the 3rd-97th
    # percentiles trim the corners, which few points reach.
    assert 0.095 < across.width <= 0.116
    assert across.position == pytest.approx(plan.position)
    # Slid in, the open fingers turn back around it to its narrow side before they close: its
    # corners lie sqrt(0.05^2 + 0.033^2) = 0.06 m from the centre.
    assert across.turn_to == pytest.approx(plan.closing) and 0.05 < across.reach_radius <= 0.061
    target = JointState((0.0, 0.0, 0.0), 1.07, 0.4, 0.0, -1.57, 0.0, 0.0, 0.0, 0.0)
    level = pre_grasp(target, PickConfig(), needed=0.033)
    assert level.lift == target.lift and level.arm < target.arm, "no room above: along the arm"
    assert pushes_ahead(plan, level, target), "the narrow side's closing runs along the arm"
    assert not pushes_ahead(across, level, target)
    above = replace(target, lift=0.6)
    assert not pushes_ahead(plan, pre_grasp(above, PickConfig()), above), "from above nothing is pushed"
    assert across_arm(plan, box_points((1.0, 2.0, 0.5), (0.2, 0.05, 0.04)), heading) is None, "20 cm: too wide"


def test_a_ball_seen_from_one_side_is_still_round():
    # What a camera 1.3 m high, 0.6 m away, sees of a 7 cm apple: the half facing it, so its
    # footprint is a crescent; few of its points lie near its top.
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    viewer = np.array([0.4, 2.0])
    centre = np.array([1.0, 2.0, 0.935])
    d = d[d @ (np.array([*viewer, 1.3]) - centre) > 0]
    pts = centre + 0.035 * d
    heading = np.array([0.0, 1.0])
    plan = plan_top_down(pts, viewer, round_closing=heading)
    assert abs(plan.closing @ heading) > 0.99, "round: the fingers close along the base's heading"
    assert plan.position[:2] == pytest.approx([1.0, 2.0], abs=0.01)
    pads = plan.position[2] + GRASP_CENTER_BEYOND_PADS
    assert centre[2] - 0.012 < pads < centre[2], "the pads close just below the middle, where they hold"


def test_a_small_ball_seen_only_at_its_top_is_round_not_a_flat_box():
    # A 4 cm lemon 1 m from the head camera, its eroded mask leaving the top 1.1 cm (the pick_up
    # evaluation's unseen seed 110): half its points lie within 4 mm of the top, as on a box's lid.
    rng = np.random.default_rng(1)
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    centre = np.array([1.0, 2.0, 0.475])
    pts = centre + 0.02 * d
    viewer = np.array([0.3, 2.0])
    pts = pts[(pts[:, 2] > centre[2] + 0.0085) & (d @ (np.array([*viewer, 1.3]) - centre) > 0)]
    assert np.ptp(pts[:, 2]) < FLAT_TOP_MIN_SPAN and not flat_topped(pts, float(np.percentile(pts[:, 2], 97)))
    plan = plan_top_down(pts, viewer, round_closing=np.array([0.0, 1.0]))
    assert plan.width == pytest.approx(0.04, abs=0.006), "the silhouette's width, not the cap's depth"
    pads = plan.position[2] + GRASP_CENTER_BEYOND_PADS
    assert pads < centre[2] + 0.005, "the pads close about its middle, not above its top"


def test_a_mugs_pads_close_beside_its_handle_not_on_it():
    """A mug's points as the head camera saw them in an unseen-split pick episode (seed 105),
    with its true pose: its footprint is longer along the line of sight (the inside's far wall
    shows through the opening) than across, so its narrow side lies along the handle, where a
    pad came down on the handle and the fingers closed beside the mug."""
    data = np.load(Path(__file__).parent / "fixtures" / "mug_cloud.npz")
    pts, base, mug = data["points"].astype(float), data["base_pose"], data["mug_pose"]
    handle = mug[:2, 0]
    heading = np.array([math.cos(base[2]), math.sin(base[2])])
    centre, top = mug[:2, 3], mug[2, 3] + 0.095
    assert under_pads(pts, centre, 0.084, top - 0.03, handle) > 5
    assert under_pads(pts, centre, 0.084, top - 0.03, np.array([-handle[1], handle[0]])) == 0
    plan = plan_top_down(pts, base[:2], round_closing=heading)
    assert abs(plan.closing @ handle) < 0.15, "the fingers close across the handle's line, not along it"
    assert plan.width == pytest.approx(0.084, abs=0.01)
    assert plan.position[:2] == pytest.approx(centre, abs=0.015)


def test_wide_objects_are_taken_by_the_rim_nearest_the_robot():
    pts = box_points((0.0, 0.0, 0.5), (0.2, 0.2, 0.06))
    plan = plan_top_down(pts, np.array([0.0, -1.0]))
    assert plan.rim
    assert plan.position[1] < -0.07, "the rim on the robot's side"
    assert abs(plan.closing[1]) > 0.99, "fingers pinch the wall radially"


def test_too_few_points_is_an_error():
    with pytest.raises(ValueError, match="too few"):
        plan_top_down(np.zeros((3, 3)), np.zeros(2))


def test_surface_levels_and_free_spots():
    rng = np.random.default_rng(1)
    low = np.column_stack([rng.uniform(0, 0.8, 3000), rng.uniform(0, 0.35, 3000), np.full(3000, 0.42)])
    high = np.column_stack([rng.uniform(0, 0.8, 3000), rng.uniform(0, 0.35, 3000), np.full(3000, 0.78)])
    levels = surface_levels(np.concatenate([low, high]))
    assert levels == pytest.approx([0.78, 0.42], abs=0.005)
    cup = box_points((0.2, 0.17, 0.83), (0.08, 0.08, 0.1))
    spots = free_spots(high, cup, 0.78, PlaceConfig())
    assert len(spots)
    assert np.all(np.linalg.norm(spots - [0.2, 0.17], axis=1) > 0.04 + PlaceConfig().footprint)
    assert spots[:, 0].min() > 0.05 and spots[:, 0].max() < 0.75, "keeps away from the edges"


class ScriptedLooks(PlaceOnSkill):
    """place_on whose looks return given surface clouds; records where each look was aimed, and
    moves the surface belief after the first look as a real look's detections would."""

    def __init__(self, clouds, looks: int) -> None:
        super().__init__(PlaceConfig(looks=looks))
        self.clouds = list(clouds)
        self.aims = []

    def _surface_points(self, ctx, surface, guess):
        self.aims.append(np.array(guess, dtype=float))
        ctx.state.target_position = [1.2, 0.0, 0.9]
        return self.clouds.pop(0), np.zeros((0, 3)), np.zeros(3)


def fridge_context():
    return SimpleNamespace(
        state=SimpleNamespace(target="fridge", target_position=[1.5, 0.0, 0.8]),
        world_model=SimpleNamespace(occupancy=SimpleNamespace(self_mask=lambda xyz, _: np.zeros(len(xyz), bool))),
        robot=SimpleNamespace(proprioception=lambda: SimpleNamespace(joints=None)))


def test_place_takes_a_second_look_where_the_surface_was_believed_before_the_first():
    """A look that saw only the fridge's door (a vertical plane: no level to stand on) is
    followed by one aimed at the fridge's first belief, not at the door the first look moved it to."""
    rng = np.random.default_rng(2)
    door = np.column_stack([np.full(3000, 1.2), rng.uniform(-0.3, 0.3, 3000), rng.uniform(0.2, 1.6, 3000)])
    shelf = np.column_stack([rng.uniform(1.3, 1.7, 3000), rng.uniform(-0.3, 0.3, 3000), np.full(3000, 0.8)])
    skill = ScriptedLooks([door, shelf], looks=2)
    spots, height, _, structure = skill._find_spots(fridge_context(), "fridge")
    assert height == pytest.approx(0.8, abs=0.005)
    assert len(structure) == 0, "on a surface, the surface is no obstacle to the arm"
    assert len(spots) and np.all((spots[:, 0] > 1.3) & (spots[:, 0] < 1.7))
    assert len(skill.aims) == 2 and np.allclose(skill.aims[1], [1.5, 0.0, 0.8])
    with pytest.raises(SkillFailure, match="no room"):
        ScriptedLooks([door], looks=1)._find_spots(fridge_context(), "fridge")


def test_standoff_puts_the_point_on_the_arm_side():
    p, v, d = (2.0, 1.0), (0.0, 1.0), 0.55
    x, y, yaw = standoff_pose(p, v, d)
    assert (x, y) == pytest.approx((2.0, 0.45))
    kin = StretchKinematics()
    reach = kin.frame_pose(JointState((x, y, yaw), 0.5, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), GRASP_FRAME)[:3, 3]
    direction = (reach[:2] - np.array([x, y])) / np.linalg.norm(reach[:2] - np.array([x, y]))
    assert direction @ np.array(v) > 0.99, "the arm extends toward p"
    with pytest.raises(ValueError):
        standoff_pose(p, (0.0, 0.0), d)


def test_registry_names_what_it_has():
    registry = SkillRegistry([GotoSkill(), PickUpSkill()])
    assert registry.verbs == ("goto", "pick_up")
    with pytest.raises(KeyError, match="goto, pick_up"):
        registry.get("juggle")


def test_skill_failures_become_results_with_reasons():
    class FakeRobot:
        def proprioception(self):
            class P:
                time = 1.0
            return P()

    class Ctx:
        robot = FakeRobot()

    def body():
        raise SkillFailure(FailureKind.NOT_FOUND, "no unicorn", tried=3)

    result = timed_run("goto", "unicorn", Ctx(), body)
    assert not result.success and result.reason == "not found: no unicorn" and result.details == {"tried": 3}
    assert result.kind == FailureKind.NOT_FOUND


def test_pick_and_place_on_a_table_bench():
    """goto, pick_up and place_on in a small room, with the detector's noise on."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(seed=3))
        truth = world.ground_truth()
        assert GotoSkill().run(ctx, "apple").success
        picked = PickUpSkill().run(ctx, "apple")
        assert picked.success, picked.reason
        assert S.object_held(truth, "apple")
        assert GotoSkill().run(ctx, "table").success
        placed = PlaceOnSkill().run(ctx, "table")
        assert placed.success, placed.reason
        world.step(duration=1.0)
        assert S.object_on_surface(truth, "apple", "table")
        assert world.collision_steps == 0


def test_goto_passes_over_a_mapped_instance_it_cannot_approach():
    """A false apple mapped outside the room (seen 20 times: the best supported) cannot be
    approached; goto goes on to the real one instead of giving up."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off()))
        ghost = Detection("apple", 0.9, np.zeros((2, 2), bool), np.array([5.0, 5.0, 0.5]), 0, 100, "head_camera")
        for t in range(20):
            ctx.world_model.instances.update([ghost], time=float(t))
        result = GotoSkill().run(ctx, "apple")
        assert result.success, result.reason
        assert np.linalg.norm(np.array(result.details["target_position"][:2]) - [0.2, -0.7]) < 0.05


def test_goto_revisits_a_rejected_instance_when_nothing_is_left_to_search():
    """The apple's instance was rejected (a closer look missed it, as the noisy detector does):
    every new sighting merges into it, so the search finds nothing else; before giving up it
    approaches the rejected instance again, and the closer look confirms it."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off()))
        seen = Detection("apple", 0.9, np.zeros((2, 2), bool), np.array([0.2, -0.7, 0.8]), 0, 100, "head_camera")
        (apple,) = ctx.world_model.instances.update([seen], time=0.0)
        ctx.world_model.reject(apple)
        result = GotoSkill().run(ctx, "apple")
        assert result.success, result.reason
        assert result.details.get("revisited_doubtful") is True
        assert np.linalg.norm(np.array(result.details["target_position"][:2]) - [0.2, -0.7]) < 0.05


@pytest.mark.slow
def test_apartment_fetch_mug_to_the_table():
    world = make(seed=1, split="seen", render_gripper_camera=False)
    with world:
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off()))
        truth = world.ground_truth()
        for verb, skill, arg in (("goto", GotoSkill(), "mug"), ("pick_up", PickUpSkill(), "mug"),
                                 ("goto", GotoSkill(), "table"), ("place_on", PlaceOnSkill(), "table")):
            result = skill.run(ctx, arg)
            assert result.success, (verb, result.reason)
        world.step(duration=1.0)
        assert S.object_on_surface(truth, "mug", "table")
        assert not math.isnan(world.time)


def test_heuristic_registry_covers_its_verbs():
    from skills.heuristic import heuristic_registry

    assert heuristic_registry().verbs == ("goto", "hand_over", "pick_up", "place_on", "pour_into", "take_from_human",
                                          "wipe")


def test_every_search_view_is_taken_where_it_was_meant():
    """A search row starts a short head turn from where the last one ended, and a view after a
    swing across the whole pan range waits until the head is there (with a 1.5 s wait the view
    meant for pan 1.4 was taken at -0.9: the robot's left was never looked at)."""
    steps = [abs(a[0] - b[0]) for a, b in zip(SEARCH_POSES, SEARCH_POSES[1:] + SEARCH_POSES[:1], strict=True)]
    assert max(steps) < 0.75, "each view is at most one pan step from the one before, around the loop too"
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7)))
    with world:
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off()))
        observe_views(ctx, [(-3.8, -0.3), (1.4, -0.3)], ["apple"])
        assert world.joint_state().head_pan == pytest.approx(1.4, abs=0.02)


class _GripperRobot:
    """A robot whose finger gap after each pick is scripted; it records the gripper commands."""

    def __init__(self, gaps):
        self.gaps, self.gap, self.commands = list(gaps), 0.0, []

    def proprioception(self):
        return SimpleNamespace(gripper_width=self.gap, time=0.0)

    def step(self, command=None, duration=0.0):
        self.commands.append(command)


def _pick_with_slips(monkeypatch, gaps):
    import skills.heuristic.pick as pick_module

    robot = _GripperRobot(gaps)
    ctx = SimpleNamespace(robot=robot, state=SimpleNamespace(held=None, held_side=False))
    picks = []

    def pick_and_stow(self, ctx, name):
        picks.append(name)
        ctx.state.held = name
        robot.gap = robot.gaps.pop(0)
        return {"grasp": [0.0, 0.0, 0.0]}

    monkeypatch.setattr(PickUpSkill, "_pick_and_stow", pick_and_stow)
    monkeypatch.setattr(pick_module, "stow_arm", lambda ctx, holding=False: None)
    return PickUpSkill().run(ctx, "bowl"), picks, ctx


def test_a_pick_that_slips_while_the_arm_comes_in_is_taken_once_more(monkeypatch):
    held = PickConfig().held_width
    result, picks, ctx = _pick_with_slips(monkeypatch, [held / 2, held + 0.02])
    assert result.success and result.details["slipped_while_stowing"] and picks == ["bowl", "bowl"]
    assert ctx.state.held == "bowl"
    result, picks, ctx = _pick_with_slips(monkeypatch, [held + 0.02])
    assert result.success and "slipped_while_stowing" not in result.details and picks == ["bowl"]
    result, picks, ctx = _pick_with_slips(monkeypatch, [held / 2, held / 2])
    assert not result.success and result.kind == FailureKind.GRASP_LOST and "twice" in result.reason
    assert ctx.state.held is None and len(picks) == 2


def test_a_second_pick_after_a_slip_that_fails_says_why_it_was_made(monkeypatch):
    held = PickConfig().held_width
    calls = []

    def pick_and_stow(self, ctx, name):
        calls.append(name)
        if len(calls) > 1:
            raise SkillFailure(FailureKind.BLOCKED, "every grasp the arm reaches has its approach blocked")
        ctx.state.held = name
        return {}

    robot = _GripperRobot([])
    robot.gap = held / 2
    monkeypatch.setattr(PickUpSkill, "_pick_and_stow", pick_and_stow)
    monkeypatch.setattr("skills.heuristic.pick.stow_arm", lambda ctx, holding=False: None)
    result = PickUpSkill().run(SimpleNamespace(robot=robot, state=SimpleNamespace(held=None, held_side=False)), "bowl")
    assert not result.success and result.kind == FailureKind.BLOCKED
    assert result.reason.startswith("blocked: every grasp")
    assert result.reason.endswith("(taken again after the bowl slipped out of the gripper while the arm came in)")


def test_goto_confirms_an_object_hidden_from_its_standoff_from_farther_out():
    """The goto evaluation's unseen seed 108: an apple 25 cm deep on a shelf's 0.43 m level,
    under the next level at 0.77 m. The head sees it from 1.3 m, not from the standoff (the
    level above hides it): the close looks are taken again from farther out on the same line,
    and the robot comes back to the standoff, within reach of the apple."""
    from agent.eval_tasks import within_reach

    world = make(seed=108000, split="unseen", render_gripper_camera=False)
    with world:
        world.step(duration=1.0)
        ctx = context_for(world, DetectorConfig(seed=108))
        result = GotoSkill().run(ctx, "apple")
        assert result.success, result.reason
        assert result.details["seen_from_farther"] is True
        assert within_reach(world, "apple")
        truth = world.ground_truth().object_position("apple")
        assert np.linalg.norm(np.array(result.details["target_position"][:2]) - truth[:2]) < 0.08


def test_an_approach_over_a_spot_counts_only_when_the_way_down_onto_it_is_clear_too():
    """Traced (place_on, unseen seed 103): the way over the first spot was clear, the gripper's
    body then came down on a basket beside it. A point where the body stands at the target,
    10 cm under where it waits, blocks only the lowering."""
    from skills.heuristic.placing import held_over
    from skills.motion.arm import ArmMotion, Payload

    arm = ArmMotion(robot=None)
    target = JointState((0.0, 0.0, 0.0), 0.6, 0.25, 0.0, -1.57, 0.0, 0.1, 0.0, 0.0)
    above = held_over(target, 0.1)
    ctx = SimpleNamespace(arm=arm, robot=SimpleNamespace(proprioception=lambda: SimpleNamespace(joints=above)))
    body = arm.spheres(target)[0][3]  # link_gripper_s3_body at the target
    payload = Payload(0.05, 0.0)
    skill = PlaceOnSkill()
    assert skill._approach_pose(ctx, target, np.zeros((0, 3)), payload) == (0.1, above)
    assert arm.first_clear_order(above, above, body[None]) is not None, "not in the way where it waits"
    assert skill._approach_pose(ctx, target, body[None], payload) is None
