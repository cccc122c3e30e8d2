"""Camera geometry: intrinsics, deprojection, and kinematic camera poses against MuJoCo's frames."""

import mujoco
import numpy as np
import pytest

from worlds import RobotCommand, make
from worlds.kinematics import GRIPPER_OPTICAL_FRAME, HEAD_OPTICAL_FRAME, JointState, StretchKinematics
from worlds.stretch import ARM_SEGMENTS, CameraSpec

# MuJoCo cameras look along -z with y up; optical frames look along +z with y down.
OPTICAL_FROM_MUJOCO = np.diag([1.0, -1.0, -1.0])


def deproject(image, rows, cols):
    """Pixels (row, col) with their depth to points in the odometry frame."""
    K, pose = image.intrinsics, image.pose
    z = image.depth[rows, cols]
    x = (cols + 0.5 - K[0, 2]) / K[0, 0] * z
    y = (rows + 0.5 - K[1, 2]) / K[1, 1] * z
    cam = np.stack([x, y, z], axis=-1)
    return cam @ pose[:3, :3].T + pose[:3, 3]


@pytest.fixture(scope="module")
def world():
    w = make(seed=4, split="seen")
    w.step(RobotCommand(head_tilt=-0.9), duration=1.5)
    yield w
    w.close()


def test_intrinsics_match_the_field_of_view():
    spec = CameraSpec(424, 240, 42.0)
    K = spec.intrinsics()
    assert K[0, 0] == pytest.approx(120 / np.tan(np.deg2rad(21.0)))
    assert K[0, 0] == K[1, 1]
    assert (K[0, 2], K[1, 2]) == (212.0, 120.0)
    # The D435i colour stream's horizontal field of view is about 69 degrees.
    assert np.rad2deg(2 * np.arctan(212 / K[0, 0])) == pytest.approx(68.3, abs=1.0)


def test_floor_pixels_deproject_onto_the_floor_plane(world):
    obs = world.observe()
    floor_id = next(i for i, (name, _) in world.ground_truth().instance_labels().items() if name == "floor")
    rows, cols = np.nonzero((obs.head.segmentation == floor_id) & (obs.head.depth > 0))
    assert len(rows) > 500
    pts = deproject(obs.head, rows, cols)
    assert np.abs(pts[:, 2]).max() < 0.01


def test_deprojected_pixels_land_where_a_ray_from_the_camera_hits(world):
    """Ground truth by ray casting from the camera through each pixel, independent of the renderer."""
    obs = world.observe()
    image = obs.head
    rng = np.random.default_rng(0)
    rows = rng.integers(0, image.shape[0], 200)
    cols = rng.integers(0, image.shape[1], 200)
    keep = image.depth[rows, cols] > 0
    rows, cols = rows[keep], cols[keep]
    pts = deproject(image, rows, cols)
    K, pose = image.intrinsics, image.pose
    origin = pose[:3, 3]
    geomgroup = np.array([1, 0, 1, 0, 0, 0], dtype=np.uint8)
    robot_body = world.model.body("base_link").id
    errors = []
    for (r, c), p in zip(zip(rows, cols, strict=True), pts, strict=True):
        d_cam = np.array([(c + 0.5 - K[0, 2]) / K[0, 0], (r + 0.5 - K[1, 2]) / K[1, 1], 1.0])
        d_world = pose[:3, :3] @ (d_cam / np.linalg.norm(d_cam))
        geom = np.zeros(1, dtype=np.int32)
        dist = mujoco.mj_ray(world.model, world.data, origin, d_world, geomgroup, 1, -1, geom)
        if dist < 0 or world.model.body_rootid[world.model.geom_bodyid[geom[0]]] == robot_body:
            continue
        errors.append(np.linalg.norm(origin + dist * d_world - p))
    assert len(errors) > 100
    assert max(errors) < 0.01


@pytest.mark.parametrize("trial", range(5))
def test_camera_poses_from_kinematics_match_mujoco_frames(world, trial):
    rng = np.random.default_rng(trial)
    m, d = world.model, world.data
    q = {"joint_lift": rng.uniform(0.1, 1.0), "joint_wrist_yaw": rng.uniform(-1.5, 3.5),
         "joint_wrist_pitch": rng.uniform(-1.4, 0.4), "joint_wrist_roll": rng.uniform(-3, 3),
         "joint_head_pan": rng.uniform(-3.5, 1.4), "joint_head_tilt": rng.uniform(-1.4, 0.7),
         "joint_gripper_finger_left": rng.uniform(-0.1, 0.5), "base_x": rng.uniform(1, 5),
         "base_y": rng.uniform(1, 4), "base_yaw": rng.uniform(-3, 3)}
    q["joint_gripper_finger_right"] = q["joint_gripper_finger_left"]
    arm = rng.uniform(0, 0.5)
    for seg in ARM_SEGMENTS:
        q[seg] = arm / 4
    saved = d.qpos.copy()
    try:
        for name, value in q.items():
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
        mujoco.mj_forward(m, d)
        obs = world.observe()
        for image, cam in ((obs.head, "head_camera"), (obs.gripper, "gripper_camera")):
            cid = m.camera(cam).id
            assert np.allclose(image.pose[:3, 3], d.cam_xpos[cid], atol=1e-9)
            assert np.allclose(image.pose[:3, :3], d.cam_xmat[cid].reshape(3, 3) @ OPTICAL_FROM_MUJOCO, atol=1e-9)
        js = obs.proprio.joints
        assert js.arm == pytest.approx(arm) and js.lift == pytest.approx(q["joint_lift"])
    finally:
        d.qpos[:] = saved
        mujoco.mj_forward(m, d)


def test_kinematics_rejects_unknown_frames():
    kin = StretchKinematics()
    state = JointState((0, 0, 0), 0.5, 0.1, 0, 0, 0, 0, 0, 0)
    poses = kin.frame_poses(state, (HEAD_OPTICAL_FRAME, GRIPPER_OPTICAL_FRAME))
    assert set(poses) == {HEAD_OPTICAL_FRAME, GRIPPER_OPTICAL_FRAME}
    with pytest.raises(ValueError, match="unknown frame"):
        kin.frame_pose(state, "no_such_frame")


def test_gripper_width_tracks_the_fingers(world):
    m, d = world.model, world.data
    saved = d.qpos.copy()
    widths = []
    try:
        for angle in (0.0, 0.2, 0.4):
            for name in ("joint_gripper_finger_left", "joint_gripper_finger_right"):
                d.qpos[m.jnt_qposadr[m.joint(name).id]] = angle
            mujoco.mj_forward(m, d)
            widths.append(world.gripper_width())
    finally:
        d.qpos[:] = saved
        mujoco.mj_forward(m, d)
    assert widths[0] < widths[1] < widths[2]
    assert 0.0 <= widths[0] < 0.02 and 0.1 < widths[2] < 0.2
