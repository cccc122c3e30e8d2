"""Maps from depth and detections: occupancy agrees with what the camera saw, explored area grows
as the robot looks around, evidence can change, the robot does not map itself, and detections
fuse by category and distance (the end-to-end sweep with the detector is in test_perception_detector)."""

import numpy as np
import pytest

from perception.detector import Detection
from perception.maps import InstanceMap, InstanceMapConfig, OccupancyConfig, OccupancyMap, hidden_at
from perception.pointcloud import deproject
from skills.world_model import WorldModel
from worlds import RobotCommand, World, WorldConfig, make
from worlds.kinematics import JointState
from worlds.observation import CameraImage, frozen_array
from worlds.testbeds import tabletop


def seg_ids(world, *, names=(), kinds=()):
    index = world.ground_truth().index
    return [i.id for i in index.instances if i.name in names or i.kind in kinds]


@pytest.fixture(scope="module")
def apartment():
    w = make(seed=7, render_gripper_camera=False)
    w.step(RobotCommand(head_pan=0.0, head_tilt=-0.7), 1.5)
    yield w
    w.close()


def test_occupancy_marks_seen_floor_free_and_furniture_occupied(apartment):
    w = apartment
    obs = w.observe()
    grid = OccupancyMap()
    grid.update_observation(obs)
    image = obs.head
    floor = deproject(image, mask=np.isin(image.segmentation, seg_ids(w, names=("floor",))), max_range=3.5)
    furniture = deproject(image, mask=np.isin(image.segmentation, seg_ids(w, kinds=("furniture",))), max_range=3.5)
    furniture = furniture.select((furniture.xyz[:, 2] > 0.1) & (furniture.xyz[:, 2] < 1.5))
    assert len(floor) > 10000 and len(furniture) > 5000
    assert grid.value_at(grid.free, floor.xyz[:, :2]).mean() > 0.9
    assert grid.value_at(grid.occupied, furniture.xyz[:, :2]).mean() > 0.9
    x, y, yaw = obs.proprio.base_pose
    assert grid.value_at(grid.free, np.array([[x, y]]))[0], "the robot stands on free space"
    behind = np.array([[x - 1.5 * np.cos(yaw), y - 1.5 * np.sin(yaw)]])
    assert not grid.value_at(grid.explored, behind)[0], "the head looked forward only"
    assert grid.explored.sum() == (grid.free | grid.occupied).sum()


def test_occupancy_keeps_the_highest_obstacle_point_of_each_cell(apartment):
    obs = apartment.observe()
    grid = OccupancyMap()
    grid.update_observation(obs)
    image = obs.head
    furniture = deproject(image, mask=np.isin(image.segmentation, seg_ids(apartment, kinds=("furniture",))),
                          max_range=3.5)
    furniture = furniture.select((furniture.xyz[:, 2] > 0.1) & (furniture.xyz[:, 2] < 1.5))
    tops = grid.value_at(grid.top, furniture.xyz[:, :2])
    assert np.all(tops >= furniture.xyz[:, 2] - 1e-4), "a cell's top is the highest point seen in it"
    cfg = grid.config
    occupied_tops = grid.top[grid.occupied]
    assert np.all((occupied_tops >= cfg.obstacle_min_height) & (occupied_tops <= cfg.obstacle_max_height))
    high, low = grid.occupied_above(1.0), grid.occupied_above(0.3)
    assert not np.any(high & ~low) and not np.any(low & ~grid.occupied)
    assert 0 < high.sum() < low.sum()


def test_explored_area_grows_as_the_head_looks_around():
    w = make(seed=2, render_gripper_camera=False)
    try:
        grid = OccupancyMap()
        sizes = []
        for pan in (0.0, -1.2, -2.4, 1.2):
            w.step(RobotCommand(head_pan=pan, head_tilt=-0.7), 1.5)
            grid.update_observation(w.observe())
            sizes.append(int(grid.explored.sum()))
        assert all(b > a for a, b in zip(sizes, sizes[1:], strict=False))
        assert sizes[-1] > 1.5 * sizes[0], sizes
        assert grid.frames == 4
    finally:
        w.close()


def looking_down(height: float, at=(1.0, 1.0), size=(80, 80)) -> CameraImage:
    """A synthetic frame: a camera ``height`` m above ``at`` looking straight down at a flat surface."""
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = [at[0], at[1], 2.0]
    h, w = size
    k = np.array([[80.0, 0, w / 2], [0, 80.0, h / 2], [0, 0, 1]])
    return CameraImage("test", frozen_array(np.zeros((h, w, 3), np.uint8)),
                       frozen_array(np.full(size, height, np.float32)), frozen_array(np.zeros(size, np.int32)),
                       frozen_array(k), frozen_array(pose))


FAR_AWAY = JointState((-4.0, -4.0, 0.0), 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_evidence_accumulates_and_can_change_its_mind():
    grid = OccupancyMap()
    cell = np.array([[1.0, 1.0]])
    grid.update(looking_down(1.5), FAR_AWAY)  # a surface 0.5 m above the floor: an obstacle
    assert grid.value_at(grid.occupied, cell)[0]
    grid.update(looking_down(2.0), FAR_AWAY)  # now the floor: the obstacle has moved away
    assert grid.value_at(grid.occupied, cell)[0], "one look at the floor does not erase a hit"
    for _ in range(2):
        grid.update(looking_down(2.0), FAR_AWAY)
    assert grid.value_at(grid.free, cell)[0] and grid.value_at(grid.explored, cell)[0]
    assert grid.log_odds.min() >= -grid.config.clamp
    high = OccupancyMap()
    high.update(looking_down(0.2), FAR_AWAY)  # 1.8 m up: above the robot, not an obstacle
    assert not high.occupied.any() and not high.value_at(high.explored, cell)[0]


def test_grid_geometry_and_config_validation():
    grid = OccupancyMap(OccupancyConfig(cell_size=0.05, bounds=(0.0, 0.0, 1.0, 2.0)))
    assert grid.log_odds.shape == (20, 40)
    ix, iy, inside = grid.cells(np.array([[0.07, 0.12], [1.5, 0.0], [-0.01, 0.5]]))
    assert (ix[0], iy[0]) == (1, 2) and inside.tolist() == [True, False, False]
    assert np.allclose(grid.cell_centre(1, 2), [0.075, 0.125])
    with pytest.raises(ValueError, match="bounds"):
        OccupancyConfig(bounds=(1.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="obstacle_min_height"):
        OccupancyConfig(obstacle_min_height=2.0)
    with pytest.raises(ValueError, match="merge_distance"):
        InstanceMapConfig(merge_distance=0.0)


def test_the_robot_does_not_map_its_own_arm():
    w = World(WorldConfig(start_pose="home", render_gripper_camera=False), scene=tabletop("sponge", (0.3, -0.65)))
    try:
        w.step(RobotCommand(head_pan=-1.57, head_tilt=-0.8), 1.5)
        obs = w.observe()
        robot = deproject(obs.head, mask=np.isin(obs.head.segmentation, seg_ids(w, kinds=("robot",))))
        assert len(robot) > 3000
        grid = OccupancyMap()
        assert grid.self_mask(robot.xyz.astype(np.float64), obs.proprio.joints).mean() > 0.97
        table = deproject(obs.head, mask=np.isin(obs.head.segmentation, seg_ids(w, names=("table",))))
        assert grid.self_mask(table.xyz.astype(np.float64), obs.proprio.joints).mean() < 0.3
    finally:
        w.close()


def detection(category, centroid, score=0.9):
    return Detection(category, score, np.zeros((2, 2), bool), np.asarray(centroid, float), 0, 10, "head_camera")


def test_instance_map_fuses_by_category_and_distance():
    imap = InstanceMap()
    imap.update([detection("bottle", [1.0, 1.0, 0.1]), detection("cup", [1.05, 1.0, 0.1])], time=0.0)
    imap.update([detection("bottle", [1.1, 1.0, 0.1], 0.95), detection("bottle", [3.0, 1.0, 0.1])], time=1.0)
    assert len(imap) == 3, "the near bottle fused, the far one is new, the cup stays a cup"
    best = imap.instances("bottle")[0]
    assert best.observations == 2 and best.score == 0.95 and best.last_seen == 1.0
    assert np.allclose(best.position, [1.05, 1.0, 0.1])
    assert [i.category for i in imap.instances("cup")] == ["cup"]
    assert imap.instances("bottle", min_observations=2) == [best]
    assert imap.nearest("bottle", np.array([2.9, 1.0])).observations == 1
    assert imap.nearest("sofa", np.zeros(2)) is None
    # Two bottles side by side in one frame stay two, even within the merge distance.
    pair = InstanceMap(InstanceMapConfig(merge_distance=0.3))
    ids = pair.update([detection("bottle", [0.0, 0.0, 0.1]), detection("bottle", [0.1, 0.0, 0.1])], time=0.0)
    assert len(set(ids)) == 2
    ids = pair.update([detection("bottle", [0.02, 0.0, 0.1]), detection("bottle", [0.12, 0.0, 0.1])], time=1.0)
    assert sorted(ids) == [0, 1] and all(i.observations == 2 for i in pair.instances())
    none = Detection("bottle", 0.9, np.zeros((2, 2), bool), None, 0, 0, "head_camera")
    assert InstanceMap().update([none], time=0.0) == []


def test_a_retired_category_is_forgotten_and_seen_afresh():
    """An object that was in the gripper is no longer where it was mapped: a sighting where it
    fell, even next to the old place, starts a new instance, and only that one is listed."""
    imap = InstanceMap()
    for t in range(5):
        imap.update([detection("bottle", [1.0, 2.0, 0.9]), detection("cup", [3.0, 0.0, 0.8])], time=float(t))
    imap.retire("bottle")
    assert imap.instances("bottle") == [] and imap.nearest("bottle", np.zeros(2)) is None
    assert len(imap.instances("cup")) == 1, "other categories stay"
    (new,) = imap.update([detection("bottle", [1.05, 2.0, 0.05])], time=6.0)
    (listed,) = imap.instances("bottle")
    assert listed.id == new and listed.observations == 1 and listed.position[2] == 0.05


def sighting(category, centroid, pixels):
    return Detection(category, 0.9, np.zeros((2, 2), bool), np.asarray(centroid, float), 0, pixels, "head_camera")


def test_frames_that_show_an_instance_without_detecting_it_count_misses():
    """The camera 1.5 m above a surface at z = 0.5 (`looking_down`): a bottle mapped from a
    100-pixel mask (225 px at 1 m, 100 px here) is in plain view at the image centre."""
    imap = InstanceMap()
    frame = looking_down(1.5)
    (bottle,) = imap.update([sighting("bottle", [1.0, 1.0, 0.5], 100)], 0.0, frame, ["bottle"])
    inst = imap.instances("bottle")[0]
    assert inst.apparent_area == pytest.approx(225.0) and inst.misses == 0
    imap.update([], 1.0, frame, ["cup"])
    assert inst.misses == 0, "a frame searched for cups says nothing about bottles"
    for t in range(3):
        imap.update([], 2.0 + t, frame, ["bottle"])
    assert inst.misses == 3 and inst.support == -2 and imap.doubtful(inst), "3 misses > 2 per sighting"
    imap.update([sighting("bottle", [1.0, 1.0, 0.5], 100)], 6.0, frame, ["bottle"])
    assert inst.observations == 2 and inst.misses == 3 and not imap.doubtful(inst)


def test_hidden_small_or_cut_off_instances_are_not_missed():
    imap = InstanceMap()
    imap.update([sighting("bottle", [1.0, 1.0, 0.5], 100)], 0.0, looking_down(1.5), ["bottle"])
    inst = imap.instances("bottle")[0]
    imap.update([], 1.0, looking_down(1.2), ["bottle"])  # a surface 0.3 m above it: hidden
    imap.update([], 2.0, looking_down(1.5, at=(1.8, 1.0)), ["bottle"])  # column -2.7: outside the image
    imap.update([], 3.0, looking_down(1.5, at=(1.71, 1.0)), ["bottle"])  # column 2.1: within the border
    small = InstanceMap()
    small.update([sighting("bottle", [1.0, 1.0, 0.5], 30)], 0.0, looking_down(1.5), ["bottle"])
    small.update([], 1.0, looking_down(1.5), ["bottle"])  # 30 px: below the 80 px it takes to count
    assert inst.misses == 0 and small.instances("bottle")[0].misses == 0
    imap.update([], 4.0, looking_down(1.45), ["bottle"])  # 5 cm in front: its own surface, not a cover
    assert inst.misses == 1


def test_a_point_is_hidden_where_the_depth_at_its_pixel_lies_in_front_of_it():
    """`hidden_at` with the camera 2 m up (`looking_down`) and a point 1.5 m below it."""
    point = np.array([1.0, 1.0, 0.5])
    assert hidden_at(looking_down(1.2), point, 0.1) is True, "a surface 0.3 m above it covers it"
    assert hidden_at(looking_down(1.45), point, 0.1) is False, "5 cm in front: the point's own surface"
    assert hidden_at(looking_down(1.5), point, 0.1) is False
    assert hidden_at(looking_down(1.5, at=(1.8, 1.0)), point, 0.1) is None, "outside the image"
    assert hidden_at(looking_down(1.5, at=(1.71, 1.0)), point, 0.1, border_px=4) is None, "within the border"
    assert hidden_at(looking_down(1.5), np.array([1.0, 1.0, 2.5]), 0.1) is None, "behind the camera"
    blind = looking_down(float("nan"))
    assert hidden_at(blind, point, 0.1) is None, "no depth there"


def test_the_best_instance_is_the_best_supported_and_never_a_doubtful_one():
    from skills.world_model import WorldModel

    model = WorldModel(detector=None)  # ranking reads the instance map only
    frame = looking_down(1.5)
    seen_twice = [sighting("apple", [1.0, 1.0, 0.5], 100), sighting("apple", [1.3, 1.0, 0.5], 100)]
    model.instances.update(seen_twice, 0.0, frame, ["apple"])
    model.instances.update(seen_twice, 1.0, frame, ["apple"])
    model.instances.update([sighting("apple", [1.3, 1.0, 0.5], 100)], 2.0, frame, ["apple"])
    centre, side = model.instances.instances("apple")[1], model.instances.instances("apple")[0]
    assert (centre.support, side.support) == (1, 3) and model.best_instance("apple").id == side.id
    far = model.instances.update([sighting("apple", [4.0, 1.0, 0.5], 100)], 3.0)
    assert model.best_instance("apple", near=np.array([4.0, 1.0])).id == side.id, "support before nearness"
    for t in range(4):
        model.instances.update([sighting("apple", [1.3, 1.0, 0.5], 100)], 4.0 + t, frame, ["apple"])
    assert model.instances.doubtful(centre) and centre.support == -3
    model.reject(side.id)
    assert model.best_instance("apple").id == far[0], "the doubtful one is never chosen"
    # A search's last resort takes doubted and rejected ones too, best supported first.
    assert model.best_instance("apple", doubted=True).id == side.id
    assert model.best_instance("apple", skip=[side.id, far[0]], doubted=True).id == centre.id


def test_height_bands_tell_a_wall_from_a_counter_under_wall_cupboards():
    grid = OccupancyMap(OccupancyConfig(bounds=(0.0, 0.0, 4.0, 4.0)))
    assert grid.layers.shape == (16, 80, 80), "1.55 m of obstacle heights in 10 cm bands"
    grid.update(looking_down(1.5), FAR_AWAY)  # a surface at 0.5 m: the band 0.45-0.55 m
    cell = np.array([[1.0, 1.0]])
    assert grid.value_at(grid.occupied_between(0.4, 0.5), cell)[0]
    assert not grid.value_at(grid.occupied_between(0.6, 1.0), cell)[0]
    assert not grid.occupied_between(1.0, 0.6).any() and not grid.occupied_between(2.0, 3.0).any()
    assert np.array_equal(grid.occupied_between(0.0, 2.0), grid.occupied), "every band: every obstacle"
    model = WorldModel(detector=None)
    model.occupancy = grid
    wall, counter = (slice(10, 12), slice(0, 80)), (slice(40, 52), slice(0, 80))
    for region, bands in ((wall, range(16)), (counter, [*range(9), 14, 15])):  # cupboards 1.45-1.6 m
        grid.log_odds[region] = 2.0
        grid.top[region] = 1.6
        for b in bands:
            grid.layers[b][region] = True
    walls = model.walls(1.3, (0.97, 1.17)).blocked  # the arm over an apple on a 0.9 m counter
    assert walls[wall].all() and not walls[counter].any()
    assert model.walls(1.3, (0.5, 0.7)).blocked[counter].all(), "the counter's body blocks lower down"
