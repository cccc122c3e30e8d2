"""Reach-aware grasps and standoffs: silhouette centres of round objects, side and tilted grasps,
the vectorized motion check, the standoff search, a bottle taken from the side and put down, and
objects beyond a downward gripper's reach taken tilted, set down nearer and taken again."""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from perception.detector import DetectorConfig, NoiseModel
from skills.base_planning import PAYLOAD_SLACK, base_planner, carried_footprint
from skills.context import context_for
from skills.heuristic.goto import GotoSkill
from skills.heuristic.grasp_choice import gripper_pointing, solve_grasp, solve_where_stopped
from skills.heuristic.grasp_geometry import (
    GRASP_CENTER_BEYOND_PADS,
    SIDE_MIN_HEIGHT,
    TILT_MIN_HEIGHT,
    GraspConfig,
    plan_side,
    plan_tilted,
    plan_top_down,
)
from skills.heuristic.grasp_kinematics import side_pointings, solve_downward, solve_side
from skills.heuristic.pick import SPILLABLE_SIDE_MIN_HEIGHT, PickUpSkill, support_height
from skills.heuristic.place import PlaceOnSkill
from skills.heuristic.reaching import FIXED_BASE_IK
from skills.motion.arm import _SPHERES
from skills.motion.base_planner import BasePlanner, GridMap, PlannerConfig, _turn
from skills.motion.ik import IKConfig, StretchIK
from skills.motion.standoff import StandoffSearchConfig, arm_path_blocked, in_reach, rank_standoffs
from tests.helpers import sponge_seen_from
from worlds import World, WorldConfig
from worlds import success as S
from worlds.kinematics import JointState, StretchKinematics
from worlds.testbeds import tabletop


def visible_cylinder(centre, radius, z0, z1, viewpoint, n=3000, seed=0):
    """Points on the half of a vertical cylinder's side that faces ``viewpoint`` (x, y)."""
    rng = np.random.default_rng(seed)
    toward = math.atan2(viewpoint[1] - centre[1], viewpoint[0] - centre[0])
    a = toward + rng.uniform(-math.pi / 2, math.pi / 2, n)
    return np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), rng.uniform(z0, z1, n)])


def test_round_objects_are_grasped_at_their_centre_not_their_visible_side():
    centre, robot = np.array([1.0, 0.0]), np.array([0.0, 0.0])
    # A cup seen from the head: the near half of its wall and, from above, its whole rim.
    rim = np.random.default_rng(1).uniform(-math.pi, math.pi, 1500)
    pts = np.concatenate([visible_cylinder(centre, 0.04, 0.75, 0.85, robot),
                          np.column_stack([1.0 + 0.04 * np.cos(rim), 0.04 * np.sin(rim), np.full(1500, 0.85)])])
    assert np.linalg.norm(np.median(pts[:, :2], axis=0) - centre) > 0.02, "the visible side is biased"
    plan = plan_top_down(pts, robot, round_closing=np.array([0.0, 1.0]))
    assert plan.position[:2] == pytest.approx(centre, abs=0.006)
    assert not plan.rim and not plan.side


def test_side_grasp_plan_is_level_just_past_the_axis_and_low():
    centre, robot = np.array([0.3, -0.7]), np.array([0.0, 0.0])
    pts = visible_cylinder(centre, 0.03, 0.9, 1.14, robot)
    plan = plan_side(pts, robot)
    toward = (centre - robot) / np.linalg.norm(centre - robot)
    assert plan.side and plan.position[:2] == pytest.approx(centre + 0.02 * toward, abs=0.006)
    assert plan.position[2] == pytest.approx(0.9 + 0.08, abs=0.01)
    assert abs(plan.closing @ toward) < 0.01, "fingers close across the line from the robot"
    with pytest.raises(ValueError, match="too short"):
        plan_side(visible_cylinder(centre, 0.03, 0.9, 0.95, robot), robot)
    with pytest.raises(ValueError, match="too wide"):
        plan_side(visible_cylinder(centre, 0.08, 0.9, 1.1, robot), robot)


def test_a_short_container_can_be_taken_from_the_side_when_asked_for():
    # The cup of candies' points show 7.7 cm of its 9 cm: too short for the usual side grasp,
    # tall enough for the one pick_up asks for on what is poured from.
    centre, robot = np.array([1.0, 0.2]), np.array([0.0, 0.0])
    pts = visible_cylinder(centre, 0.04, 0.744, 0.821, robot)
    with pytest.raises(ValueError, match="tall: too short"):
        plan_side(pts, robot)
    plan = plan_side(pts, robot, GraspConfig(side_min_object_height=SPILLABLE_SIDE_MIN_HEIGHT))
    assert plan.side and plan.position[2] == pytest.approx(plan.bottom + SIDE_MIN_HEIGHT, abs=1e-6)
    assert plan.top - plan.position[2] >= 0.015, "the fingers close below the rim"
    with pytest.raises(ValueError, match="shortest object taken from the side"):
        GraspConfig(side_min_object_height=0.04)


def test_side_grasp_reaches_above_the_downward_grippers_limit_without_moving_the_base():
    ik = StretchIK()
    start = JointState((1.0, 2.0, 0.5), 0.5, 0.0, 3.0, -0.5, 0.0, 0.0, 0.0, 0.0)
    c, s = math.cos(0.5), math.sin(0.5)
    for bx, by, z in ((0.0, -0.7, 1.05), (0.05, -0.6, 1.15), (-0.08, -0.8, 0.9)):
        p = np.array([1.0 + c * bx - s * by, 2.0 + s * bx + c * by, z])
        result = solve_side(ik, p, side_pointings(ik, start, p), start, IKConfig(base_forward_limit=0.0,
                                                                                 base_yaw_limit=0.0))
        assert result.success, (bx, by, z, result.reason)
        pose = ik.forward(result.state)
        assert np.linalg.norm(pose[:3, 3] - p) < 0.005
        assert result.state.base == start.base
        assert abs(result.state.wrist_pitch) < 0.06, "the gripper is level"


def visible_ball(centre, radius, viewpoint, n=4000, seed=0):
    """Points on the part of a sphere seen from ``viewpoint`` (x, y) at the head camera's height."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    toward = np.array([viewpoint[0], viewpoint[1], 1.3]) - np.asarray(centre)
    return np.asarray(centre) + radius * d[d @ toward > 0]


def test_tilted_grasp_of_a_ball_closes_across_the_line_at_its_middle_past_its_axis():
    centre, robot = np.array([0.05, -0.8, 0.945]), np.array([0.0, 0.0])
    plan = plan_tilted(visible_ball(centre, 0.045, robot), robot)
    toward = (centre[:2] - robot) / np.linalg.norm(centre[:2] - robot)
    assert plan.side and plan.tilt == pytest.approx(0.7) and plan.pointing is None
    assert plan.position[:2] == pytest.approx(centre[:2] + 0.02 * toward, abs=0.008)
    # The pads (13 mm back along the axis, tilted 0.7 rad) 5 mm below the middle.
    assert plan.position[2] == pytest.approx(0.945 - 0.005 - GRASP_CENTER_BEYOND_PADS * math.sin(0.7), abs=0.004)
    assert abs(plan.closing @ toward) < 0.01
    # A smaller ball: the grasp centre keeps its height above the support instead (its hidden
    # bottom, estimated from the silhouette's padded width, a few millimetres low)...
    low = plan_tilted(visible_ball((0.05, -0.8, 0.93), 0.03, robot), robot)
    assert 0.9 + TILT_MIN_HEIGHT - 0.008 < low.position[2] < 0.9 + TILT_MIN_HEIGHT + 0.002
    # ...and a lemon's pads would close above its middle, where it is squeezed out.
    with pytest.raises(ValueError, match="too small"):
        plan_tilted(visible_ball((0.05, -0.8, 0.92), 0.02, robot), robot)


def test_tilted_grasp_of_a_sponge_points_along_it_when_it_can_else_closes_across_the_line():
    robot = np.array([1.0, 1.2])  # the sponge lies at (1, 2), 0.8 m out along +y
    along = plan_tilted(sponge_seen_from(robot, yaw=math.pi / 2 + 0.3), robot)
    assert along.pointing is not None
    assert abs(along.pointing @ np.array([math.cos(math.pi / 2 + 0.3), math.sin(math.pi / 2 + 0.3)])) > 0.99
    assert along.pointing @ np.array([0.0, 1.0]) > 0, "pointing away from the robot"
    assert 0.066 <= along.width <= 0.08, "closing across the narrow side"
    across = plan_tilted(sponge_seen_from(robot, yaw=0.2), robot)
    assert across.pointing is None and abs(across.closing[0]) > 0.99
    assert 0.1 <= across.width <= 0.13
    with pytest.raises(ValueError, match="too wide"):
        plan_tilted(box_seen((1.0, 2.0), (0.2, 0.066), robot), robot)


def box_seen(centre, size, viewpoint, spacing=0.004):
    """The top face (at z = 0.94) of an axis-aligned box on a surface at z = 0.9."""
    u, v = np.meshgrid(np.arange(-size[0] / 2, size[0] / 2, spacing), np.arange(-size[1] / 2, size[1] / 2, spacing))
    return np.column_stack([centre[0] + u.ravel(), centre[1] + v.ravel(), np.full(u.size, 0.94)])


def test_tilted_gripper_reaches_past_the_downward_limit_with_its_housing_above_the_fingertips():
    ik, kin = StretchIK(), StretchKinematics()
    start = JointState((0.0, 0.0, 0.0), 0.9, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    fixed = IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0)
    for out, z in ((0.75, 0.93), (0.82, 0.5)):
        p = np.array([0.0, -out, z])
        assert not solve_downward(ik, p, np.array([1.0, 0.0]), start, fixed).success
        result = solve_side(ik, p, side_pointings(ik, start, p, tilt=0.7), start, fixed, tilt=0.7)
        assert result.success, (out, z, result.reason)
        pose = ik.forward(result.state)
        assert np.linalg.norm(pose[:3, 3] - p) < 0.005
        assert math.asin(-pose[2, 0]) == pytest.approx(0.7, abs=math.radians(3)), "the axis points 0.7 rad down"
        frames = kin.frame_poses(result.state, tuple({f for f, _, _ in _SPHERES}))
        for frame, offset, radius in _SPHERES:
            if "fingertip" in frame or frame == "link_grasp_center":
                continue
            centre = frames[frame][:3, :3] @ np.array(offset) + frames[frame][:3, 3]
            assert centre[2] - radius > p[2], f"{frame} hangs below the grasp centre"


def test_support_height_is_the_surface_under_an_object_whose_bottom_was_estimated_high():
    rng = np.random.default_rng(0)
    table = np.column_stack([rng.uniform(-0.3, 0.3, (3000, 2)), np.full(3000, 0.5)])
    wall = np.column_stack([np.full(200, 0.1), rng.uniform(-0.3, 0.3, 200), rng.uniform(0.5, 1.0, 200)])
    scene = np.concatenate([table, wall])
    assert support_height(scene, np.array([0.0, 0.0]), bottom=0.53) == pytest.approx(0.5, abs=1e-6)
    assert support_height(scene, np.array([0.0, 0.0]), bottom=0.7) is None, "nothing 8 cm below"


@pytest.mark.parametrize("category", ["apple", "sponge"])
def test_objects_beyond_a_downward_reach_are_taken_tilted_set_down_nearer_and_taken_again(category):
    """The table's far side lies 0.75 m out from the arm's side, beyond a downward gripper's reach
    (about 0.69 m) and with the base where it stands (the table's ends leave no room beside it)."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop(category, (0.0, -0.9)))
    with world:
        world.place_robot(0.0, -0.15, 0.0)
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(seed=3))
        truth = world.ground_truth()
        # Where a goto would have left its belief: a few centimetres off.
        ctx.state.target, ctx.state.target_position = category, truth.object_position(category) + [0.01, 0.01, 0.03]
        picked = PickUpSkill().run(ctx, category)
        assert picked.success, picked.reason
        assert picked.details["regrasped"] and picked.details["tilt"] == 0.0, "held from above in the end"
        assert S.object_held(truth, category)
        assert world.collision_steps == 0


def _scalar_segment_problem(planner, a, b):
    """The motion check point by point (the reference for the vectorized one)."""
    step = planner.config.check_step
    (x0, y0, yaw0), (x1, y1, yaw1) = a, b
    dist = math.hypot(x1 - x0, y1 - y0)
    heading = planner.body_heading(x0, y0, yaw0, x1, y1) if dist > 1e-6 else yaw1
    ok = [planner.valid(x0, y0, y) for y in _turn(yaw0, heading, step)]
    ok += [planner.valid(x0 + t * (x1 - x0), y0 + t * (y1 - y0), heading)
           for t in np.linspace(0.0, 1.0, max(2, int(dist / step) + 1))]
    ok += [planner.valid(x1, y1, y) for y in _turn(heading, yaw1, step)]
    return all(ok)


def test_vectorized_motion_check_agrees_with_the_pointwise_one():
    g = np.zeros((80, 80), dtype=bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    g[38:42, :60] = True
    planner = BasePlanner(GridMap(g, (0.0, 0.0), 0.05))
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = (rng.uniform(0.3, 3.7), rng.uniform(0.3, 3.7), rng.uniform(-3, 3))
        b = (rng.uniform(0.3, 3.7), rng.uniform(0.3, 3.7), rng.uniform(-3, 3))
        assert (planner.segment_problem(a, b) is None) == _scalar_segment_problem(planner, a, b)
    poses = rng.uniform([0, 0, -3], [4, 4, 3], (100, 3))
    assert list(planner.valid_many(poses)) == [planner.valid(*p) for p in poses]


def test_standoff_search_finds_free_reachable_poses_and_backs_off_for_high_points():
    g = np.zeros((80, 80), dtype=bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    g[30:50, 30:50] = True  # a 1 x 1 m table, x and y from 1.5 to 2.5 m
    g[20:30, 20:60] = True  # something along its near side: only the far sides are free
    planner = BasePlanner(GridMap(g, (0.0, 0.0), 0.05))
    p = (2.0, 2.35)
    low = rank_standoffs(planner, p, (0.5, 3.5, 0.0), height=0.8)
    assert low
    for c in low[:10]:
        assert planner.can_reach((0.5, 3.5, 0.0), c.pose)
        assert in_reach(c.pose, p, out_range=(0.3, 0.8), along_limit=0.35)
    high = rank_standoffs(planner, p, (0.5, 3.5, 0.0), height=1.0)
    out = [math.hypot(c.pose[0] - p[0], c.pose[1] - p[1]) for c in (low[0], high[0])]
    assert out[1] >= out[0], "high points are taken from the side, from farther out"
    with pytest.raises(ValueError):
        StandoffSearchConfig(distances=())


def test_standoffs_the_arm_can_reach_from_come_before_all_others():
    g = np.zeros((80, 80), dtype=bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    g[30:50, 30:50] = True  # a 1 x 1 m table, x and y from 1.5 to 2.5 m
    planner = BasePlanner(GridMap(g, (0.0, 0.0), 0.05))
    config = StandoffSearchConfig()
    assert config.reach_band(0.8) == (0.0, config.top_reach) == config.reach_band(None)
    assert config.reach_band(1.0) == config.side_reach
    start = (0.5, 3.5, 0.0)
    # 30 cm in from the table's edge: poses within the downward reach exist on every side.
    ranked = rank_standoffs(planner, (2.0, 2.2), start, config, height=0.8, grasp=True)
    reach = [in_reach(c.pose, (2.0, 2.2), (-math.inf, config.top_reach + 1e-9), math.inf) for c in ranked]
    assert reach[0] and any(not r for r in reach)
    assert reach == sorted(reach, reverse=True), "every reachable standoff is ranked before every other"
    # A surface's point is not grasped: the same candidates, ranked by the preferred distance alone.
    surface = rank_standoffs(planner, (2.0, 2.2), start, config, height=0.8)
    assert sorted(c.pose for c in surface) == sorted(c.pose for c in ranked)
    # The table's centre is 0.5 m from every edge: no pose reaches it, the nearest are still offered.
    centre = rank_standoffs(planner, (2.0, 2.0), start, config, height=0.8, grasp=True)
    assert centre and not any(in_reach(c.pose, (2.0, 2.0), (-math.inf, config.top_reach), math.inf) for c in centre)


def test_standoffs_behind_a_wall_are_left_out_when_the_walls_are_known():
    g = np.zeros((80, 80), dtype=bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    g[30:50, 34:46] = True  # a 1 x 0.6 m table, x from 1.5 to 2.5 m, y from 1.7 to 2.3 m
    g[28:29, 1:58] = True  # a wall along x = 1.40-1.45 m, by the table's -x edge, a door at y > 2.9 m
    planner = BasePlanner(GridMap(g, (0.0, 0.0), 0.05))
    walls = np.zeros_like(g)
    walls[28:29, 1:58] = True
    p, start = (1.6, 2.0), (1.0, 2.0, 0.0)  # 10 cm in from the table's edge by the wall
    ranked = rank_standoffs(planner, p, start, height=0.8, grasp=True)
    walled = rank_standoffs(planner, p, start, height=0.8, grasp=True, walls=GridMap(walls, (0.0, 0.0), 0.05))
    behind = [c for c in ranked if c.pose[0] < 1.4]
    assert behind, "without the walls the floor behind the wall, within reach across it, is offered"
    assert walled and all(c.pose[0] > 1.45 for c in walled), "only from the table's side of the wall"
    assert {c.pose for c in walled} <= {c.pose for c in ranked}
    roots = np.array([[1.2, 2.0], [1.6, 1.4], [1.6, 2.6], [1.2, 3.2]])  # the last crosses x = 1.4 m at y = 2.6 m
    assert arm_path_blocked(GridMap(walls, (0.0, 0.0), 0.05), roots, p, 0.1).tolist() == [True, False, False, True]


def test_a_side_grasp_solved_again_where_the_base_stopped_keeps_the_checked_pointing():
    """After a reposition the base stops a few millimetres off the pose whose approach was
    checked; the grasp solved again from there points the gripper where the checked one did
    (solved afresh it turns by about 2 degrees), and nothing is returned, nor the base moved,
    when the approach from there is not clear."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("bottle", (0.2, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(noise=NoiseModel.off()))
        bottle = world.ground_truth().object_position("bottle")
        now = ctx.robot.proprioception().joints
        grasp = plan_side(visible_cylinder(bottle[:2], 0.033, bottle[2], bottle[2] + 0.25, now.base[:2]),
                          np.array(now.base[:2]))
        x, y, yaw = now.base
        checked = solve_grasp(ctx, grasp, replace(now, base=(x + 0.002, y - 0.001, yaw + 0.005)), FIXED_BASE_IK)
        fresh = solve_grasp(ctx, grasp, now, FIXED_BASE_IK)
        assert checked.success and fresh.success

        def degrees_between(a, b):
            return math.degrees(math.acos(min(1.0, float(a @ b))))

        pointing = gripper_pointing(ctx, checked.state)
        assert degrees_between(gripper_pointing(ctx, fresh.state), pointing) > 1.0
        seen = []
        settled = solve_where_stopped(ctx, grasp, checked.state, lambda g, t: seen.append(t) or True)
        assert settled is not None and seen == [settled]
        assert degrees_between(gripper_pointing(ctx, settled), pointing) < 0.5
        assert np.allclose(settled.base, now.base, atol=1e-6)
        assert solve_where_stopped(ctx, grasp, checked.state, lambda g, t: False) is None
        assert np.allclose(ctx.robot.proprioception().base_pose, now.base, atol=1e-3)


def test_gripper_pointing_follows_the_wrist():
    """At wrist yaw 0 a level gripper points along the arm (the base's right, -y at heading 0);
    a quarter turn of the wrist points it ahead."""
    ctx = SimpleNamespace(ik=StretchIK())
    state = JointState((0.0, 0.0, 0.0), 0.6, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert gripper_pointing(ctx, state) == pytest.approx([0.0, -1.0], abs=1e-3)
    assert gripper_pointing(ctx, replace(state, wrist_yaw=math.pi / 2)) == pytest.approx([1.0, 0.0], abs=1e-3)


def test_bottle_is_taken_from_the_side_and_put_down_upright():
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("bottle", (0.2, -0.7)))
    with world:
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(seed=3))
        truth = world.ground_truth()
        assert GotoSkill().run(ctx, "bottle").success
        picked = PickUpSkill().run(ctx, "bottle")
        assert picked.success, picked.reason
        assert picked.details["side"] and S.object_held(truth, "bottle")
        # The planners see the bottle where it hangs, about its true axis, as wide as it is.
        footprint, bottom = carried_footprint(ctx)
        x, y, yaw = world.proprioception().base_pose
        px, py, r = footprint.payload
        bottle = truth.object_position("bottle")
        seen = (x + math.cos(yaw) * px - math.sin(yaw) * py, y + math.sin(yaw) * px + math.cos(yaw) * py)
        assert math.dist(seen, bottle[:2]) < 0.03
        assert py < -0.2, "the arm side is the base's -y"
        assert 0.03 < r - PAYLOAD_SLACK < 0.06 and bottom < bottle[2]
        assert base_planner(ctx, PlannerConfig()).valid(x, y, yaw), "where it is now is free"
        assert GotoSkill().run(ctx, "table").success
        placed = PlaceOnSkill().run(ctx, "table")
        assert placed.success, placed.reason
        world.step(duration=1.0)
        assert S.object_on_surface(truth, "bottle", "table")
        assert truth.object_pose("bottle")[2, 2] > 0.98, "upright"
        assert world.collision_steps == 0
