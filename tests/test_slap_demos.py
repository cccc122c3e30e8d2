"""The demo record and its HDF5 file: validation, a lossless round trip, atomic resumable writes."""

import numpy as np
import pytest

from perception.pointcloud import BASE_FRAME, PointCloud
from skills.slap.demos import MASK_CHANNEL, Demo, DemoFile, load_demos, proprio_vector
from worlds.kinematics import JointState


def make_demo(seed: int = 0, keyframes: int = 3, points: int = 50) -> Demo:
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-1, 1, size=(points, 3)).astype(np.float32)
    rgb = rng.integers(0, 256, size=(points, 3), dtype=np.uint8)
    mask = (rng.uniform(size=points) > 0.8).astype(np.float32)
    cloud = PointCloud(xyz, rgb, BASE_FRAME, {MASK_CHANNEL: mask})
    q = rng.normal(size=(keyframes, 4))
    return Demo("open_top_drawer", "open the top drawer", cloud, rng.normal(size=8), xyz[0],
                rng.normal(size=(keyframes, 3)), q, (np.arange(keyframes) % 2).astype(float), seed=seed,
                meta={"furniture": "chest_of_drawers_0"})


def test_round_trip_is_lossless(tmp_path):
    demo = make_demo(3)
    with DemoFile(tmp_path / "d.h5", "a") as f:
        f.write("open_top_drawer/seed_00003", demo)
    with DemoFile(tmp_path / "d.h5") as f:
        assert f.names() == ["open_top_drawer/seed_00003"]
        back = f.read("open_top_drawer/seed_00003")
    np.testing.assert_array_equal(back.cloud.xyz, demo.cloud.xyz)
    np.testing.assert_array_equal(back.cloud.rgb, demo.cloud.rgb)
    np.testing.assert_array_equal(back.mask, demo.mask)
    for name in ("proprio", "interaction_point", "positions", "quaternions", "gripper"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demo, name))
    assert (back.skill, back.instruction, back.seed, back.split, back.meta) == \
        (demo.skill, demo.instruction, 3, "seen", {"furniture": "chest_of_drawers_0"})


def test_quaternions_are_normalized_to_the_upper_hemisphere():
    demo = make_demo(1)
    np.testing.assert_allclose(np.linalg.norm(demo.quaternions, axis=1), 1.0, atol=1e-6)
    assert np.all(demo.quaternions[:, 0] >= 0)


def test_appending_resumes_and_refuses_duplicates(tmp_path):
    path = tmp_path / "d.h5"
    with DemoFile(path, "a") as f:
        f.write("a/seed_0", make_demo(0))
    with DemoFile(path, "a") as f:
        assert "a/seed_0" in f and "a/seed_1" not in f
        f.write("a/seed_1", make_demo(1))
        with pytest.raises(ValueError, match="already has"):
            f.write("a/seed_1", make_demo(1))
    assert [d.seed for d in load_demos(tmp_path)] == [0, 1]
    assert load_demos(path, skills={"pour"}) == []


def test_bad_records_are_refused_with_what_is_expected():
    demo = make_demo()
    with pytest.raises(ValueError, match="quaternions must be"):
        Demo(demo.skill, demo.instruction, demo.cloud, demo.proprio, demo.interaction_point,
             demo.positions, demo.quaternions[:2], demo.gripper)
    with pytest.raises(ValueError, match="mask channel"):
        Demo(demo.skill, demo.instruction, PointCloud(demo.cloud.xyz, demo.cloud.rgb, BASE_FRAME),
             demo.proprio, demo.interaction_point, demo.positions, demo.quaternions, demo.gripper)
    with pytest.raises(FileNotFoundError):
        DemoFile("/nonexistent/demos.h5")


def test_proprio_vector_order():
    joints = JointState((1.0, 2.0, 0.3), 0.5, 0.2, 0.1, -0.4, 0.05, 0.3, -0.2, -0.6)
    np.testing.assert_allclose(proprio_vector(joints), [0.5, 0.2, 0.1, -0.4, 0.05, 0.3, -0.2, -0.6], rtol=1e-6)
