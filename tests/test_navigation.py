"""OMPL base planning around walls, clean failure when the goal is enclosed, and driving a plan."""

import math

import numpy as np
import pytest
from helpers import ground_truth_grid

from skills.motion.base_planner import BasePlanner, Footprint, GridMap, PlannerConfig, _solve_ompl, iteration_budget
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


def test_a_plan_depends_on_its_problem_not_on_the_plans_made_before_it():
    """Replaying one episode of an evaluation alone must give the same paths."""
    planner = BasePlanner(room_with_wall())
    first = planner.plan((1.0, 1.0, 0.0), (3.0, 1.0, math.pi))
    others = [planner.plan((1.0, 0.5 + 0.2 * k, 0.0), (3.0, 2.0, 0.0)) for k in range(3)]
    again = planner.plan((1.0, 1.0, 0.0), (3.0, 1.0, math.pi))
    assert first.ok and all(p.ok for p in others)
    assert again.waypoints == first.waypoints
    assert len({p.waypoints for p in others}) == 3, "different problems get different paths"


def test_fails_cleanly_when_the_goal_is_enclosed():
    grid = room_with_wall()
    blocked = grid.blocked.copy()
    blocked[50:70, 10] = blocked[50:70, 30] = True
    blocked[50, 10:31] = blocked[70, 10:31] = True
    planner = BasePlanner(GridMap(blocked, grid.origin, grid.resolution), config=PlannerConfig(solve_iterations=3_000))
    path = planner.plan((1.0, 1.0, 0.0), (3.0, 1.0, 0.0))
    assert not path.ok and "enclosed" in path.reason


def test_the_budget_ends_a_solve_after_its_count_of_checks():
    budget = iteration_budget(3)
    assert [bool(budget()) for _ in range(5)] == [False, False, False, True, True]


class CountingPlanner(BasePlanner):
    """Counts the state checks OMPL asks for."""

    checks = 0

    def valid(self, x: float, y: float, yaw: float) -> bool:
        self.checks += 1
        return super().valid(x, y, yaw)


def test_a_failed_solve_does_the_same_work_however_long_it_takes():
    """Counted, not timed: a solve that finds nothing stops after the same states were checked,
    so whether a plan is found cannot depend on how busy the machine is."""
    grid = room_with_wall()
    blocked = grid.blocked.copy()
    blocked[38:42, :] = True
    counts = []
    for iterations in (400, 400, 800):
        planner = CountingPlanner(GridMap(blocked, grid.origin, grid.resolution),
                                  config=PlannerConfig(solve_iterations=iterations))
        assert _solve_ompl(planner, (1.0, 1.0, 0.0), (3.0, 1.0, 0.0)) is None
        counts.append(planner.checks)
    assert counts[0] == counts[1] > 0
    assert counts[2] > counts[0], "a larger budget checks more states"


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


def fridge_and_table():
    """A 4 x 4 m room with a fridge (tall) at x 2.0-2.6, y 1.0-1.6 and a table (low) at x 2.0-2.6,
    y 2.6-3.2: the base's map blocks both, a payload carried above the table blocks only the fridge."""
    room = np.zeros((80, 80), dtype=bool)
    room[0, :] = room[-1, :] = room[:, 0] = room[:, -1] = True
    tall = room.copy()
    tall[40:52, 20:32] = True
    base = tall.copy()
    base[40:52, 52:64] = True
    return GridMap(base, (0.0, 0.0), 0.05), GridMap(tall, (0.0, 0.0), 0.05)


def test_a_carried_object_is_kept_off_tall_furniture_and_passes_over_low():
    base, tall = fridge_and_table()
    # Facing +y, the arm side (-y of the base) is +x: the payload 0.45 m out lies at x + 0.45.
    carrying = BasePlanner(base, Footprint(payload=(-0.1, -0.45, 0.05)), payload_grid=tall)
    empty = BasePlanner(base)
    beside_fridge = (1.5, 1.3, math.pi / 2)  # payload disc at (1.95, 1.2), r 0.05: touches x = 2.0
    beside_table = (1.5, 2.9, math.pi / 2)
    assert empty.valid(*beside_fridge) and empty.valid(*beside_table), "the base alone keeps 0.33 m"
    assert not carrying.valid(*beside_fridge)
    assert carrying.valid(*beside_table), "the payload is carried above the table"
    back = (1.2, 1.3, math.pi / 2)  # payload at (1.65, 1.2): 0.30 m from the fridge
    assert carrying.valid(*back)
    assert carrying.segment_problem(back, (1.2, 1.3, 0.0)) is None, "turning away swings it off the fridge"
    # Moving 0.3 m toward the fridge and turning the arm side back to it brings the payload in.
    assert "(1.50, 1.30) would collide" in carrying.segment_problem(back, beside_fridge)
    assert empty.segment_problem(back, beside_fridge) is None


def test_a_payload_needs_a_positive_radius():
    with pytest.raises(ValueError, match="radius"):
        Footprint(payload=(0.0, -0.4, 0.0))


def test_a_start_within_the_margin_of_a_table_is_stepped_off_before_planning():
    from perception.detector import DetectorConfig
    from skills.base_planning import base_planner
    from skills.context import context_for
    from skills.looking import look_around
    from skills.navigation import NavigationConfig, drive_to
    from worlds import World, WorldConfig
    from worlds.testbeds import tabletop

    with World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7))) as world:
        # The table is mapped from 1.3 m away; then the robot stands facing +y with the base's
        # back 4 cm from its near edge (y = -0.45): nothing touches, but the planner keeps 5 cm,
        # so a plan from here would start "in collision".
        world.place_robot(0.0, 0.85, -math.pi / 2)
        world.step(duration=0.5)
        ctx = context_for(world, DetectorConfig(seed=0))
        look_around(ctx, [])
        world.place_robot(0.0, -0.12, math.pi / 2)
        world.step(duration=0.5)
        config = NavigationConfig()
        assert not base_planner(ctx, config.planner).valid(*world.proprioception().base_pose)
        drive_to(ctx, (-1.0, 0.85, 0.0), config)
        x, y, yaw = world.proprioception().base_pose
        assert math.hypot(x + 1.0, y - 0.85) < 0.1
        assert world.collision_steps == 0
