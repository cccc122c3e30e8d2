"""Reach-aware grasps and standoffs: silhouette centres of round objects, side grasps, the
vectorized motion check, the standoff search, and a bottle taken from the side and put down."""

import math

import numpy as np
import pytest

from perception.detector import DetectorConfig
from skills.context import context_for
from skills.heuristic.common import PAYLOAD_SLACK, base_planner, carried_footprint
from skills.heuristic.goto import GotoSkill
from skills.heuristic.grasping import plan_side, plan_top_down, side_pointings, solve_side
from skills.heuristic.pick import PickUpSkill
from skills.heuristic.place import PlaceOnSkill
from skills.motion.base_planner import BasePlanner, GridMap, PlannerConfig, _turn
from skills.motion.ik import IKConfig, StretchIK
from skills.motion.standoff import StandoffSearchConfig, in_reach, rank_standoffs
from worlds import World, WorldConfig
from worlds import success as S
from worlds.kinematics import JointState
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
