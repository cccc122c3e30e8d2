"""The search's inspection of furniture tops seen only from afar: how closely each cell was
seen, which surfaces are left to inspect, and where the robot looks at one from."""

import math

import numpy as np
import pytest

from perception.maps import OccupancyConfig, OccupancyMap
from skills.heuristic.inspection import InspectionConfig, in_sight, viewing_pose
from skills.motion.base_planner import BasePlanner, GridMap
from skills.world_model import WorldModel
from tests.test_perception_maps import FAR_AWAY, looking_down


def test_a_cell_remembers_the_nearest_distance_it_was_seen_from():
    grid = OccupancyMap()
    cell = np.array([[1.0, 1.0]])
    assert np.isinf(grid.value_at(grid.nearest_view, cell)[0]), "never seen"
    grid.update(looking_down(1.5), FAR_AWAY)  # camera at 2.0 m, a surface at 0.5 m below it
    # The cell below the camera spans 5 cm: its points lie 1.5 m down and at most 3.5 cm aside.
    assert 1.5 - 1e-3 <= grid.value_at(grid.nearest_view, cell)[0] <= math.hypot(1.5, 0.036)
    grid.update(looking_down(1.0), FAR_AWAY)  # nearer: a surface at 1.0 m height
    assert grid.value_at(grid.nearest_view, cell)[0] == pytest.approx(1.0, abs=2e-3)
    grid.update(looking_down(1.8), FAR_AWAY)  # farther again: the nearest look is kept
    assert grid.value_at(grid.nearest_view, cell)[0] == pytest.approx(1.0, abs=2e-3)
    assert np.all(np.isinf(grid.nearest_view[~grid.occupied])), "floor and unseen cells have no view range"


def mark(grid: OccupancyMap, x0: float, y0: float, cells: tuple[int, int], top: float, seen_from: float) -> None:
    """Put an obstacle block of ``cells`` with its corner at (x0, y0) into the map."""
    ix, iy, _ = grid.cells(np.array([[x0, y0]]))
    sl = (slice(ix[0], ix[0] + cells[0]), slice(iy[0], iy[0] + cells[1]))
    grid.log_odds[sl] = 2.0
    grid.explored[sl] = True
    grid.top[sl] = top
    grid.nearest_view[sl] = seen_from


def test_surfaces_left_to_inspect_are_far_seen_furniture_tops():
    model = WorldModel(detector=None)  # the occupancy map only
    grid = model.occupancy
    mark(grid, 1.0, 1.0, (12, 6), 0.76, 2.5)  # a desk seen from 2.5 m: to inspect
    mark(grid, 3.0, 1.0, (4, 4), 0.45, 3.0)  # a coffee table, smaller
    mark(grid, 5.0, 1.0, (8, 8), 0.9, 1.2)  # a counter already seen from 1.2 m
    mark(grid, 1.0, 4.0, (20, 1), 1.6, 3.0)  # a wall: too high for a furniture top
    mark(grid, 7.0, 4.0, (1, 2), 0.7, 3.0)  # two cells: too small
    found = model.surfaces_to_inspect(1.6, (0.3, 1.25))
    assert len(found) == 2
    (desk_xy, desk_h), (table_xy, table_h) = found
    assert desk_h == pytest.approx(0.76) and table_h == pytest.approx(0.45)
    assert 1.0 <= desk_xy[0] <= 1.6 and 1.0 <= desk_xy[1] <= 1.3, "a cell of the desk, near its middle"
    assert np.allclose(desk_xy, [1.325, 1.175], atol=0.051)
    assert 3.0 <= table_xy[0] <= 3.2 and 1.0 <= table_xy[1] <= 1.2
    nearer = model.surfaces_to_inspect(1.0, (0.3, 1.25))
    assert [h for _, h in nearer] == pytest.approx([0.76, 0.9, 0.45]), "a stricter range adds the counter"
    assert model.surfaces_to_inspect(3.5, (0.3, 1.25)) == [], "all were seen from within 3.5 m"


def room(size: float = 6.0, res: float = 0.05) -> GridMap:
    """Free floor walled at the border, with a 0.6 m table block in the middle."""
    n = int(size / res)
    blocked = np.zeros((n, n), bool)
    blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
    blocked[54:66, 54:66] = True
    return GridMap(blocked, (0.0, 0.0), res)


def test_the_viewing_pose_is_free_within_the_distances_and_faces_the_surface():
    planner = BasePlanner(room())
    here = (1.0, 1.0, 0.0)
    region = planner.region(here)
    point = np.array([3.0, 3.0, 0.75])
    pose = viewing_pose(planner, region, point, here, InspectionConfig())
    assert pose is not None and planner.valid(*pose)
    d = math.hypot(point[0] - pose[0], point[1] - pose[1])
    assert 0.7 - 0.04 <= d <= 1.3 + 0.04
    assert math.atan2(point[1] - pose[1], point[0] - pose[0]) == pytest.approx(pose[2], abs=1e-9)
    # The nearest such pose to the robot: on the robot's side of the table.
    assert pose[0] < 3.0 and pose[1] < 3.0
    near = InspectionConfig(distances=(0.01, 0.2))
    assert viewing_pose(planner, region, point, here, near) is None, "no free pose so near the table's middle"


def test_a_wall_between_hides_the_surface_and_a_low_table_does_not():
    occ = OccupancyMap(OccupancyConfig(bounds=(0.0, 0.0, 6.0, 6.0)))
    mark(occ, 2.0, 0.0, (1, 120), 1.6, 1.0)  # a wall across x = 2.0-2.05, 1.6 m high
    mark(occ, 4.0, 0.0, (2, 120), 0.45, 1.0)  # a coffee table's edge at x = 4.0-4.1
    desk = np.array([2.8, 3.0, 0.76])
    assert not in_sight(occ, np.array([1.5, 3.0, 1.3]), desk), "the wall stands between"
    assert in_sight(occ, np.array([2.3, 3.0, 1.3]), desk), "on the desk's side of the wall"
    counter = np.array([5.0, 3.0, 0.9])
    assert in_sight(occ, np.array([3.0, 3.0, 1.3]), counter), "the line passes 1.1 m above the 0.45 m table"
    floor = np.array([4.4, 3.0, 0.0])
    # From 1.3 m over 1.4 m down to the floor, the line is 0.37 m high at the table's edge
    # (x = 4.0), lower than its 0.45 m top: hidden. To the floor 2 m out it would clear it (0.65 m).
    assert not in_sight(occ, np.array([3.0, 3.0, 1.3]), floor)
    assert in_sight(occ, np.array([3.0, 3.0, 1.3]), np.array([5.0, 3.0, 0.0]))
    # The robot's own room is walled off from the desk: no viewing pose beyond the wall is taken.
    walls = np.zeros((120, 120), bool)
    walls[40, :] = True
    planner = BasePlanner(GridMap(walls, (0.0, 0.0), 0.05))
    here = (1.0, 3.0, 0.0)
    assert viewing_pose(planner, planner.region(here), desk, here, InspectionConfig(), occ) is None
    assert viewing_pose(planner, planner.region(here), desk, here, InspectionConfig()) is not None, \
        "without the map's heights the pose behind the wall would be taken"


def test_inspection_config_validation():
    with pytest.raises(ValueError, match="close_range"):
        InspectionConfig(distances=(0.7, 2.0))
    with pytest.raises(ValueError, match="max_inspections"):
        InspectionConfig(max_inspections=-1)
    with pytest.raises(ValueError, match="heights"):
        InspectionConfig(heights=(1.0, 0.5))
