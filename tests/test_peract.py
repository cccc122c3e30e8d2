"""The PerAct baseline: voxelization, targets, rotation bins, an overfit check, checkpoints and the CLI."""

import dataclasses

import numpy as np
import pytest
import torch

from agent.cli import main
from perception.pointcloud import BASE_FRAME, PointCloud
from skills.baselines.peract import PerActConfig, PerActModel, from_patch_major, to_patch_major
from skills.baselines.peract_policy import PerActPolicy
from skills.baselines.peract_training import PerActTrainConfig, peract_example, train_peract
from skills.baselines.voxel_grid import (
    VoxelGridConfig,
    bins_to_quaternion,
    euler_to_quaternion,
    flat_index,
    heatmap_target,
    quaternion_to_bins,
    quaternion_to_euler,
    target_voxels,
    unflat_index,
    voxel_centres,
    voxelize_scene,
)
from skills.slap.datasets import (
    SceneAugmentConfig,
    augment_scene,
    interaction_example,
    monolithic_example,
    quaternion_to_matrix,
)
from skills.slap.demos import MASK_CHANNEL, DemoFile
from skills.slap.inputs import SceneInputConfig
from skills.slap.skill import SlapSkill
from skills.slap.synthetic import synthetic_demo
from skills.slap.training import FitConfig, SlapTrainConfig
from tests.slap_fakes import HashEmbedder

# a cube around the synthetic cabinet: x [0, 1.2], y [-0.6, 0.6], z [0, 1.2]; 20^3 voxels of 6 cm
SYNTH_CUBE = VoxelGridConfig(grid_size=20, side=1.2, centre=(0.6, 0.0, 0.6))
TINY = PerActConfig(grid_size=20, patch_size=5, stem_channels=8, width=32, latents=16, heads=2,
                    self_attention_layers=1, voxel_hidden=8, head_hidden=32, max_keyframes=4)


def test_voxelization_of_a_known_cloud_gives_exact_voxels_and_mean_colours():
    config = VoxelGridConfig(grid_size=4, side=1.0, centre=(0.5, 0.5, 0.5))  # 25 cm voxels from the origin
    xyz = np.array([[0.1, 0.1, 0.1], [0.2, 0.2, 0.2],  # voxel (0, 0, 0), two points
                    [0.6, 0.3, 0.9],                   # voxel (2, 1, 3)
                    [0.99, 0.99, 0.01],                # voxel (3, 3, 0)
                    [1.2, 0.5, 0.5], [-0.01, 0.5, 0.5]])  # outside: dropped
    rgb = np.array([[255, 0, 0], [0, 0, 255], [0, 255, 0], [255, 255, 255], [9, 9, 9], [9, 9, 9]], np.uint8)
    mask = np.array([1.0, 0.0, 1.0, 0.0, 1.0, 1.0])
    grid = voxelize_scene(PointCloud(xyz, rgb, BASE_FRAME, {MASK_CHANNEL: mask}), config)
    expected = sorted(flat_index(np.array(v), 4) for v in [(0, 0, 0), (2, 1, 3), (3, 3, 0)])
    assert grid.occupied.tolist() == expected and grid.points == 4
    f = grid.features
    assert f.shape == (11, 4, 4, 4) and f[7].sum() == 3  # occupancy
    np.testing.assert_allclose(f[3:6, 0, 0, 0], [0.5, 0.0, 0.5], atol=1e-6)  # mean of red and blue
    np.testing.assert_allclose(f[3:6, 2, 1, 3], [0.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(f[3:6, 3, 3, 0], [1.0, 1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(f[0:3, 0, 0, 0], [0.15, 0.15, 0.15], atol=1e-6)  # mean position, cube units
    assert f[6, 0, 0, 0] == pytest.approx(0.5) and f[6, 2, 1, 3] == 1.0 and f[6, 3, 3, 0] == 0.0
    assert f[:7, 1, 1, 1].sum() == 0  # empty voxel: only its coordinates
    np.testing.assert_allclose(f[8:11, 3, 0, 2], [1.0, 0.0, 2 / 3], atol=1e-6)
    np.testing.assert_allclose(voxel_centres(np.array([2, 1, 3]), config), [0.625, 0.375, 0.875], atol=1e-6)
    np.testing.assert_array_equal(unflat_index(grid.occupied, 4)[1], [2, 1, 3])


def test_heatmap_target_peaks_at_the_keyframe_voxel_and_sums_to_one():
    ijk, inside = target_voxels(np.array([[0.62, 0.1, 0.3], [2.0, 0.0, 0.5]]), SYNTH_CUBE)
    assert ijk[0].tolist() == [10, 11, 5] and inside.tolist() == [True, False]
    assert ijk[1].tolist() == [19, 10, 8]  # outside: clipped to the boundary voxel
    for sigma in (0.0, 1.0, 2.5):
        t = heatmap_target(ijk[0], 20, sigma)
        assert t.shape == (20, 20, 20) and t.sum() == pytest.approx(1.0, abs=1e-5)
        assert np.unravel_index(np.argmax(t), t.shape) == (10, 11, 5)
    assert heatmap_target(ijk[0], 20, 0.0).max() == 1.0
    assert heatmap_target(ijk[0], 20, 1.0)[11, 11, 5] > heatmap_target(ijk[0], 20, 1.0)[12, 11, 5] > 0
    with pytest.raises(ValueError, match="outside"):
        heatmap_target(np.array([20, 0, 0]), 20)


def test_patch_major_order_round_trips():
    grid = torch.arange(2 * 10 ** 3, dtype=torch.float32).reshape(2, 10, 10, 10)
    pm = to_patch_major(grid, 5)
    assert pm.shape == (8, 125, 2) and torch.equal(pm[0, :, 0], grid[0, :5, :5, :5].reshape(-1))
    assert torch.equal(from_patch_major(pm[..., 1].reshape(-1), 10, 5), grid[1].reshape(-1))


def _angle_deg(a, b):
    return np.rad2deg(2 * np.arccos(np.clip(np.abs((a * b).sum(-1)), 0, 1)))


def test_rotation_bins_round_trip_within_half_a_bin():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    euler = quaternion_to_euler(q)
    assert _angle_deg(euler_to_quaternion(euler), q).max() < 0.1  # exact up to float32
    bins = quaternion_to_bins(q)
    assert bins.min() >= 0 and bins.max() < 72
    back = quaternion_to_euler(bins_to_quaternion(bins))
    err = np.rad2deg(np.abs((back - euler + np.pi) % (2 * np.pi) - np.pi))
    ok = np.abs(np.rad2deg(euler[:, 1])) < 85  # away from gimbal lock each axis is recovered
    assert err[ok].max() <= 2.5 + 1e-6
    assert _angle_deg(bins_to_quaternion(bins), q).max() <= 7.5 + 1e-6  # at most 3 half bins in all
    yaw = euler_to_quaternion(np.array([[0.0, 0.0, np.deg2rad(30.0)]]))
    assert quaternion_to_bins(yaw).tolist() == [[36, 36, 42]]
    # the quaternion convention is the demos' (w, x, y, z): the matrix of yaw 30 degrees
    np.testing.assert_allclose(quaternion_to_matrix(yaw)[0, :2, :2],
                               [[np.cos(np.pi / 6), -0.5], [0.5, np.cos(np.pi / 6)]], atol=1e-6)


def _config(epochs, **kw):
    return PerActTrainConfig(seed=0, progress=False, val_fraction=0.0, voxels=SYNTH_CUBE, model=TINY,
                             scene_augment=SceneAugmentConfig(enabled=False),
                             fit=FitConfig(epochs=epochs, batch_size=1, lr=3e-3, weight_decay=0.0), **kw)


def test_overfitting_one_demo_finds_the_keyframe_voxel_and_the_gripper(tmp_path):
    torch.set_num_threads(1)
    demo = synthetic_demo(1, points=1500)
    # PerAct's one-hot translation label: the argmax settles after ~45 epochs (a 1-voxel Gaussian
    # leaves near-ties between neighbours that flip for ~100 epochs)
    result = train_peract([demo], tmp_path, _config(80, heatmap_sigma=0.0), embedder=HashEmbedder())
    first, last = result.history[0]["train"], result.history[-1]["train"]
    assert last["voxel_accuracy"] == 1.0  # every keyframe index finds its own voxel
    assert last["loss"] < 0.1 * first["loss"]
    policy = PerActPolicy(tmp_path, embedder=HashEmbedder())
    assert policy.skills == {"open_drawer": 3} and policy.instructions == {"open_drawer": ["open the drawer"]}
    pred = policy.predict(demo.cloud, demo.instruction, demo.proprio, skill="open_drawer")
    ijk, _ = target_voxels(demo.positions, SYNTH_CUBE)
    np.testing.assert_allclose(pred.positions[0], voxel_centres(ijk[0], SYNTH_CUBE), atol=1e-6)
    assert np.linalg.norm(pred.positions[0] - demo.positions[0]) < SYNTH_CUBE.voxel_size
    np.testing.assert_array_equal(pred.gripper_closed, demo.gripper >= 0.5)
    assert _angle_deg(pred.quaternions, demo.quaternions).max() < 10.0
    assert pred.interaction_point is None and pred.positions.shape == (3, 3) and pred.quaternions.shape == (3, 4)
    np.testing.assert_allclose(np.linalg.norm(pred.quaternions, axis=1), 1.0, atol=1e-5)
    assert len(pred.voxels) == len(pred.scores) > 0 and {"peract", "total"} <= set(pred.timings_ms)
    skill = SlapSkill("open_object", policy)  # the SLAP skill runs it unchanged (duck-typed policy)
    assert skill.trained_for("drawer") and skill.instruction("drawer") == "open the drawer"
    assert pred.voxels[pred.attention()].shape[1] == 3


def test_checkpoint_round_trip_gives_identical_predictions_and_keeps_the_last_epoch(tmp_path):
    demos = [synthetic_demo(s, points=800) for s in range(3)]
    config = dataclasses.replace(_config(2), val_fraction=0.34, scene_augment=SceneAugmentConfig())
    result = train_peract(demos, tmp_path / "run", config, embedder=HashEmbedder())
    assert result.last_epoch == 1 and len(result.history) == 2 and result.history[1]["val"]["loss"] > 0
    assert result.samples == 4 and result.seconds_per_sample > 0
    policy = PerActPolicy(tmp_path / "run", embedder=HashEmbedder())
    assert policy.checkpoint.meta["epoch"] == 1 and len(policy.checkpoint.meta["val_loss_per_epoch"]) == 2
    assert (tmp_path / "run" / "peract" / "train_summary.json").is_file()
    # the loaded model equals the trained one: same outputs for the same input
    ex = peract_example(demos[0], HashEmbedder().embed(demos[0].instruction), config, None,
                        np.random.default_rng(0))
    torch.manual_seed(0)
    fresh = PerActModel(TINY)  # the weights train_peract started from (seed 0)
    with torch.no_grad():
        loaded = policy.model(ex.voxels, ex.language, ex.proprio, ex.keyframes)["translation"]
        untrained = fresh.eval()(ex.voxels, ex.language, ex.proprio, ex.keyframes)["translation"]
    assert not torch.allclose(loaded, untrained)
    d = demos[1]
    a = policy.predict(d.cloud, d.instruction, d.proprio, skill="open_drawer")
    b = PerActPolicy(tmp_path / "run" / "peract", embedder=HashEmbedder()).predict(d.cloud, d.instruction,
                                                                                    d.proprio, num_keyframes=3)
    for name in ("positions", "quaternions", "gripper", "scores", "voxels"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    with pytest.raises(ValueError, match="unknown skill"):
        policy.predict(d.cloud, d.instruction, d.proprio, skill="juggle")
    with pytest.raises(ValueError, match="num_keyframes"):
        policy.predict(d.cloud, d.instruction, d.proprio, num_keyframes=9)
    with pytest.raises(ValueError, match="text embedder"):
        PerActPolicy(tmp_path / "run", embedder=type("E", (), {"name": "other", "embed": None})())


def test_peract_and_slap_scene_models_see_the_same_augmented_keyframes():
    """One augmentation path: from the same generator state, PerAct's and the monolithic
    ablation's examples of a demo carry the same moved keyframes, and pi_I's the same moved p_I."""
    demo = synthetic_demo(2, points=800)
    language = HashEmbedder().embed(demo.instruction)
    augment = SceneAugmentConfig(crop_probability=0.0).transform()
    scene = SceneInputConfig(max_points=800, max_tokens=128)
    peract = peract_example(demo, language, _config(1), augment, np.random.default_rng(3))
    mono = monolithic_example(demo, language, scene, augment, np.random.default_rng(3))
    pi_i = interaction_example(demo, language, scene, augment, np.random.default_rng(3))
    assert torch.equal(peract.positions, mono.positions) and torch.equal(peract.quaternions, mono.quaternions)
    assert not torch.allclose(mono.positions, torch.as_tensor(demo.positions))  # the draw moved them
    moved = augment_scene(demo, augment, np.random.default_rng(3))
    np.testing.assert_array_equal(pi_i.target_point.numpy(), moved.interaction_point.astype(np.float32))
    rotation = moved.sample.poses[0, :3, :3]  # the demo's orientations are identity: the scene's rotation
    np.testing.assert_allclose(moved.positions - moved.interaction_point,
                               (demo.positions - demo.interaction_point) @ rotation.T, atol=1e-6)


def test_defaults_match_slap_pi_i_data_volume_and_augmentations():
    peract, slap = PerActTrainConfig(), SlapTrainConfig()
    assert peract.fit.epochs == slap.interaction_fit.epochs
    assert peract.fit.samples_per_demo == slap.interaction_fit.samples_per_demo
    assert peract.scene_augment == slap.scene_augment and peract.val_fraction == slap.val_fraction
    assert peract.voxels.side == 1.5 and peract.model.patch_size == 5 and peract.model.bins == 72


def test_config_validation_says_what_is_accepted():
    with pytest.raises(ValueError, match="must equal model.grid_size"):
        PerActTrainConfig(voxels=VoxelGridConfig(grid_size=40))
    with pytest.raises(ValueError, match="last checkpoint"):
        PerActTrainConfig(fit=FitConfig(reset_to_best=True))
    with pytest.raises(ValueError, match="patch_size"):
        PerActConfig(grid_size=42)


def test_agent_train_peract_bad_input_exits_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["train", "peract", "--demos", str(tmp_path / "empty")]) == 2
    assert "no demo files (*.h5) found" in capsys.readouterr().err
    assert main(["train", "peract", "--demos", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "demos").mkdir()
    with DemoFile(tmp_path / "demos" / "d.h5", "a") as f:
        f.write("open_drawer/seed_00000", synthetic_demo(0, points=200))
    assert main(["train", "peract", "--demos", str(tmp_path / "demos"), "--skills", "juggle"]) == 2
    err = capsys.readouterr().err
    assert "juggle" in err and "accepted: all, or a comma-separated list of open_drawer" in err
    assert main(["train", "peract", "--demos", str(tmp_path / "demos"), "--grid-size", "42"]) == 2
    assert "multiple of 5" in capsys.readouterr().err
    assert main(["train", "peract", "--demos", str(tmp_path / "demos"), "--side", "-1"]) == 2
    assert "side must be positive" in capsys.readouterr().err


@pytest.mark.slow
def test_agent_train_peract_cli_end_to_end_with_minilm(tmp_path):
    (tmp_path / "demos").mkdir()
    with DemoFile(tmp_path / "demos" / "d.h5", "a") as f:
        for seed in range(2):
            f.write(f"open_drawer/seed_{seed:05d}", synthetic_demo(seed, points=1000))
    out = tmp_path / "run"
    assert main(["train", "peract", "--demos", str(tmp_path / "demos"), "--epochs", "1", "--out", str(out),
                 "--grid-size", "20", "--quiet"]) == 0
    policy = PerActPolicy(out)
    demo = synthetic_demo(0, points=1000)
    pred = policy.predict(demo.cloud, demo.instruction, demo.proprio, skill="open_drawer")
    assert pred.positions.shape == (3, 3) and policy.voxels.grid_size == 20
