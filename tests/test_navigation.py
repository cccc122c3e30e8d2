"""OMPL base planning around walls, clean failure when the goal is enclosed, and driving a plan."""

import math

import numpy as np
import pytest
from helpers import ground_truth_grid

from skills.motion.base_planner import BasePlanner, GridMap, PlannerConfig
from skills.motion.follower import PathFollower
from worlds import make


def room_with_wall():
    g = np.zeros((80, 80), dtype=bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    g[38:42, :60] = True  # a wall at x = 2 m from y = 0 to 3 m; the gap is at the top
    return GridMap(g, (0.0, 0.0), 0.05)


def test_plans_around_a_wall_and_every_waypoint_is_clear():
    planner = BasePlanner(room_with_wall())
    path = planner.plan((1.0, 1.0, 0.0), (3.0, 1.0, math.pi))
    assert path.ok, path.reason
    assert path.waypoints[0] == (1.0, 1.0, 0.0) and path.waypoints[-1] == (3.0, 1.0, math.pi)
    assert max(y for _, y, _ in path.waypoints) > 3.0, "the only way round is through the gap"
    assert planner.executable(path.waypoints) is None
    assert path.length > 4.0


def test_fails_cleanly_when_the_goal_is_enclosed():
    grid = room_with_wall()
    blocked = grid.blocked.copy()
    blocked[50:70, 10] = blocked[50:70, 30] = True
    blocked[50, 10:31] = blocked[70, 10:31] = True
    planner = BasePlanner(GridMap(blocked, grid.origin, grid.resolution), config=PlannerConfig(solve_time=0.5))
    path = planner.plan((1.0, 1.0, 0.0), (3.0, 1.0, 0.0))
    assert not path.ok and "enclosed" in path.reason


def test_start_or_goal_in_collision_is_reported():
    planner = BasePlanner(room_with_wall())
    assert "start" in planner.plan((2.0, 1.0, 0.0), (3.0, 1.0, 0.0)).reason
    assert "goal" in planner.plan((1.0, 1.0, 0.0), (0.05, 1.0, 0.0)).reason


@pytest.mark.parametrize("seed", [0, 5])
def test_robot_drives_a_planned_path_across_the_apartment_without_touching_anything(seed):
    with make(seed=seed, split="seen", render_gripper_camera=False) as world:
        grid = ground_truth_grid(world)
        planner = BasePlanner(grid)
        start = world.proprioception().base_pose
        chest = next(f for f in world.apartment.furniture if f.category == "chest of drawers")
        gx, gy = chest.pose.transform(chest.size[0] / 2 + 0.6, 0.0)
        goal = (gx, gy, chest.pose.yaw + math.pi / 2)
        path = planner.plan(start, goal)
        assert path.ok, path.reason
        result = PathFollower(world).follow(path)
        assert result.reached, result.reason
        x, y, yaw = result.pose
        assert math.hypot(x - gx, y - gy) < 0.06
        assert abs((yaw - goal[2] + math.pi) % (2 * math.pi) - math.pi) < math.radians(5)
        assert world.collision_steps == 0
