"""Depth to point clouds: a known box lands where it is, frames agree with the robot model,
merging views removes duplicates and nothing else, and the head scan settles and aggregates."""

import math

import numpy as np
import pytest

from perception.pointcloud import (
    BASE_FRAME,
    DEDUP_VOXEL,
    ODOM_FRAME,
    SLAP_VOXEL,
    PointCloud,
    base_pose_matrix,
    concatenate,
    deproject,
    merge_views,
    observation_cloud,
    project,
    to_base,
    to_odom,
    voxelize,
)
from perception.scan import HeadScanConfig, head_scan, scan_cloud
from worlds import RobotCommand, World, WorldConfig, make
from worlds.kinematics import StretchKinematics
from worlds.testbeds import tabletop


def instance_id(world, name):
    return next(i for i, (n, _) in world.ground_truth().instance_labels().items() if n == name)


def cells(cloud, size):
    return {tuple(c) for c in np.floor(cloud.xyz / np.float32(size)).astype(np.int64)}


@pytest.fixture(scope="module")
def sponge_world():
    """A 10 x 6.6 x 3.8 cm sponge on a table, the head looking down at it."""
    w = World(WorldConfig(start_pose="home", render_gripper_camera=False), scene=tabletop("sponge", (0.3, -0.65)))
    w.step(RobotCommand(head_pan=-1.57, head_tilt=-0.8), 1.5)
    yield w
    w.close()


@pytest.fixture(scope="module")
def apartment():
    w = make(seed=2, render_gripper_camera=False)
    w.step(RobotCommand(head_pan=0.0, head_tilt=-0.7), 1.5)
    yield w
    w.close()


def test_a_known_box_deprojects_to_its_true_position_within_1cm(sponge_world):
    w = sponge_world
    obs = w.observe()
    cloud = deproject(obs.head, mask=obs.head.segmentation == instance_id(w, "sponge"))
    assert cloud.frame == ODOM_FRAME and len(cloud) > 300
    # The sponge's true box, from the simulator (tests may look; perception may not).
    m = w.model
    half = np.zeros(3)
    top = 0.0
    for g in ("sponge/foam", "sponge/scrub"):
        size, pos = m.geom(g).size, m.geom_pos[m.geom(g).id]
        half[:2] = np.maximum(half[:2], size[:2])
        top = max(top, pos[2] + size[2])
    pose = w.ground_truth().object_pose("sponge")
    local = (cloud.xyz - pose[:3, 3]) @ pose[:3, :3]
    centre = np.array([0.0, 0.0, top / 2])
    q = np.abs(local - centre) - np.array([half[0], half[1], top / 2])
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    assert np.abs(outside + inside).max() < 0.01, "every point lies on the box's surface"
    top_face = local[local[:, 2] > top - 0.004]
    assert len(top_face) > 200
    assert np.linalg.norm(top_face[:, :2].mean(axis=0)) < 0.01, "the seen top face is centred on the box"
    assert abs(top_face[:, 2].mean() - top) < 0.01
    assert np.abs(local[:, :2]).max(axis=0) == pytest.approx(half[:2], abs=0.01), "the whole top is seen"


def test_projecting_deprojected_pixels_lands_on_their_centres(sponge_world):
    obs = sponge_world.observe()
    mask = obs.head.segmentation == instance_id(sponge_world, "sponge")
    cloud = deproject(obs.head, mask=mask)
    uv, z = project(obs.head, cloud.xyz)
    rows, cols = np.nonzero(mask & (obs.head.depth > 0.1) & (obs.head.depth <= 4.0))
    assert np.allclose(uv, np.stack([cols + 0.5, rows + 0.5], axis=1), atol=1e-3)
    assert np.allclose(z, obs.head.depth[rows, cols], atol=1e-4)
    behind = obs.head.pose[:3, 3] - obs.head.pose[:3, 2]  # 1 m behind the camera
    assert project(obs.head, behind)[1][0] == pytest.approx(-1.0)


def test_base_frame_matches_the_robot_model(apartment):
    obs = apartment.observe()
    odom = deproject(obs.head)
    base = to_base(odom, obs.proprio.base_pose)
    assert base.frame == BASE_FRAME
    base_link = StretchKinematics().frame_pose(obs.proprio.joints, "base_link")
    assert np.allclose(base_pose_matrix(obs.proprio.base_pose), base_link, atol=1e-9)
    expected = (odom.xyz.astype(np.float64) - base_link[:3, 3]) @ base_link[:3, :3]
    assert np.allclose(base.xyz, expected, atol=1e-5)
    assert np.allclose(to_odom(base, obs.proprio.base_pose).xyz, odom.xyz, atol=1e-5)
    assert np.array_equal(observation_cloud(obs).xyz, base.xyz)
    assert np.array_equal(observation_cloud(obs, frame=ODOM_FRAME).xyz, odom.xyz)
    with pytest.raises(ValueError, match="needs an 'odom' cloud"):
        to_base(base, obs.proprio.base_pose)
    with pytest.raises(ValueError, match="no gripper image"):
        observation_cloud(obs, camera="gripper")
    floor = deproject(obs.head, mask=obs.head.segmentation == instance_id(apartment, "floor"))
    floor_base = to_base(floor, obs.proprio.base_pose)
    assert len(floor_base) > 10000 and np.abs(floor_base.xyz[:, 2]).max() < 0.01
    # The head looks straight ahead (pan 0): the floor it sees is in front of the base.
    assert np.median(floor_base.xyz[:, 0]) > 0.5 and abs(np.median(floor_base.xyz[:, 1])) < 0.5


def test_invalid_and_far_depth_is_dropped(apartment):
    image = apartment.observe().head
    near = deproject(image, max_range=1.5)
    all_valid = deproject(image, max_range=100.0)
    assert len(near) < len(all_valid) == int((image.depth > 0.1).sum())
    along_axis = (near.xyz - image.pose[:3, 3]) @ image.pose[:3, 2]
    assert along_axis.max() <= 1.5 + 1e-4 and along_axis.min() > 0.1 - 1e-4
    assert near.rgb.dtype == np.uint8 and near.xyz.dtype == np.float32


def test_the_same_view_twice_merges_to_the_same_points(apartment):
    cloud = deproject(apartment.observe().head, max_range=3.0)
    single = voxelize(cloud, DEDUP_VOXEL)
    twice = merge_views([cloud, cloud])
    assert len(twice) == len(single)
    assert cells(twice, DEDUP_VOXEL) == cells(single, DEDUP_VOXEL)
    # At 1 mm hardly any two pixels of one frame share a voxel: de-duplication removes duplicates only.
    assert len(single) > 0.99 * len(cloud)


def test_merging_two_overlapping_views_loses_no_distinct_points(apartment):
    w = apartment
    a = deproject(w.observe().head, max_range=3.0)
    w.step(RobotCommand(head_pan=0.3, head_tilt=-0.7), 1.0)
    b = deproject(w.observe().head, max_range=3.0)
    w.step(RobotCommand(head_pan=0.0, head_tilt=-0.7), 1.0)
    va, vb = voxelize(a, DEDUP_VOXEL), voxelize(b, DEDUP_VOXEL)
    merged = merge_views([a, b])
    ca, cb = cells(va, DEDUP_VOXEL), cells(vb, DEDUP_VOXEL)
    assert cells(merged, DEDUP_VOXEL) == ca | cb
    assert len(merged) == len(ca | cb)
    # The views overlap (they share many 5 cm cells of surface), yet different pixels rarely
    # hit the same millimetre: the merge keeps nearly everything of both.
    coarse_a, coarse_b = cells(a, 0.05), cells(b, 0.05)
    assert len(coarse_a & coarse_b) > 0.3 * len(coarse_b)
    assert len(merged) > 0.95 * (len(va) + len(vb))
    assert len(merged) > max(len(va), len(vb))


def test_voxel_backends_agree_and_carry_channels(apartment):
    image = apartment.observe().head
    semantic = image.segmentation == instance_id(apartment, "floor")
    cloud = deproject(image, channels={"semantic": semantic}, max_range=3.0)
    assert set(np.unique(cloud.channels["semantic"])) == {0.0, 1.0}
    a, b = voxelize(cloud, SLAP_VOXEL), voxelize(cloud, SLAP_VOXEL, backend="numpy")
    assert len(a) == len(b) < len(cloud)
    # Same voxels in the same (sorted) order, so runs are repeatable whichever backend.
    assert np.array_equal(np.floor(a.xyz / np.float32(SLAP_VOXEL)), np.floor(b.xyz / np.float32(SLAP_VOXEL)))
    assert np.allclose(a.xyz, b.xyz, atol=1e-5)
    assert np.abs(a.rgb.astype(int) - b.rgb).max() <= 1
    assert np.allclose(a.channels["semantic"], b.channels["semantic"], atol=1e-5)
    assert np.array_equal(voxelize(cloud, SLAP_VOXEL).xyz, a.xyz)
    # The semantic channel survives: voxels that are mostly floor lie on the floor.
    on = a.binary("semantic")
    assert on.sum() > 1000 and np.abs(a.xyz[on, 2]).max() < 0.01
    with pytest.raises(ValueError, match="backend"):
        voxelize(cloud, SLAP_VOXEL, backend="pcl")


def test_point_cloud_validates_and_stays_immutable():
    cloud = PointCloud(np.zeros((2, 3)), np.zeros((2, 3), np.uint8), ODOM_FRAME, {"semantic": [1, 0]})
    assert not cloud.xyz.flags.writeable and not cloud.channels["semantic"].flags.writeable
    assert PointCloud(np.zeros((1, 3)), np.ones((1, 3)), ODOM_FRAME).rgb.tolist() == [[255, 255, 255]]
    with pytest.raises(ValueError, match="frame"):
        PointCloud(np.zeros((1, 3)), np.zeros((1, 3), np.uint8), "map")
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        PointCloud(np.zeros((1, 2)), np.zeros((1, 3), np.uint8), ODOM_FRAME)
    with pytest.raises(ValueError, match="channel"):
        PointCloud(np.zeros((2, 3)), np.zeros((2, 3), np.uint8), ODOM_FRAME, {"semantic": [1]})
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        PointCloud(np.zeros((1, 3)), np.full((1, 3), 200.0), ODOM_FRAME)
    with pytest.raises(ValueError, match="different frames"):
        concatenate([cloud, to_base(cloud, (1.0, 0.0, 0.0))])
    with pytest.raises(ValueError, match="voxel_size"):
        voxelize(cloud, 0.0)


def test_head_scan_settles_each_pose_and_merges_in_the_base_frame():
    w = make(seed=2, render_gripper_camera=False)
    try:
        start = w.proprioception().base_pose
        config = HeadScanConfig(poses=((-0.4, -0.6), (0.0, -0.6), (0.4, -0.6)), max_range=3.0)
        scan = head_scan(w, config)
        assert scan.settled == (True, True, True)
        for (pan, tilt), view in zip(config.poses, scan.views, strict=True):
            j = view.proprio.joints
            assert abs(j.head_pan - pan) < 0.02 and abs(j.head_tilt - tilt) < 0.02
            assert view.gripper is None
        assert np.allclose(scan.base_pose, start, atol=1e-3), "the base stays put"
        floor = instance_id(w, "floor")
        cloud = scan_cloud(scan, config, channels=lambda obs: {"semantic": obs.head.segmentation == floor})
        assert cloud.frame == BASE_FRAME
        per_view = [len(deproject(v.head, max_range=3.0)) for v in scan.views]
        assert max(per_view) < len(cloud) <= sum(per_view)
        on_floor = cloud.binary("semantic")
        assert np.abs(cloud.xyz[on_floor, 2]).max() < 0.01
        bearing = np.arctan2(cloud.xyz[on_floor, 1], cloud.xyz[on_floor, 0])
        assert bearing.max() - bearing.min() > math.radians(60), "three pans see a wider arc than one"
        odom = scan_cloud(scan, config, frame=ODOM_FRAME)
        assert np.allclose(to_base(odom, scan.base_pose).xyz, scan_cloud(scan, config).xyz, atol=1e-5)
    finally:
        w.close()


def test_a_view_taken_before_the_head_arrives_is_flagged():
    w = make(seed=2, render_gripper_camera=False)
    try:
        config = HeadScanConfig(poses=((-2.5, -0.6),), check_interval=0.1, timeout=0.3)
        scan = head_scan(w, config)
        assert scan.settled == (False,)
        assert abs(scan.views[0].proprio.joints.head_pan + 2.5) > 0.1
    finally:
        w.close()


def test_head_scan_config_rejects_bad_values():
    with pytest.raises(ValueError, match="at least one"):
        HeadScanConfig(poses=())
    with pytest.raises(ValueError, match="pair"):
        HeadScanConfig(poses=((0.0,),))
    with pytest.raises(ValueError, match="min_range"):
        HeadScanConfig(min_range=2.0, max_range=1.0)
    with pytest.raises(ValueError, match="voxel_backend"):
        HeadScanConfig(voxel_backend="pcl")
