"""Ensembles in `SlapPolicy`: a pi_I ensemble (``interaction_*`` folders) scores voxels with the
mean of its members' log-softmax scores over one voxel set, and members with other inputs are
refused; a pi_R ensemble (``relative_action_*``) averages its members' keyframes, and members
knowing other skills are refused."""

import json
import shutil

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from skills.slap.policy import SlapPolicy, average_quaternions
from tests.slap_fakes import HashEmbedder, train_tiny_open_fridge


def _perturbed_copy(src, dst, scale: float = 0.05) -> None:
    shutil.copytree(src, dst)
    weights = load_file(dst / "model.safetensors")
    gen = torch.Generator().manual_seed(0)
    save_file({k: v + scale * torch.randn(v.shape, generator=gen) for k, v in weights.items()},
              dst / "model.safetensors")


def _member_runs(tmp_path, model: str, scale: float):
    """A tiny trained run ("a"), a copy whose ``model`` has its weights perturbed ("b"), and "a"
    with b's ``model`` beside its own as ``<model>_b`` ("ab"); and a demo to predict on."""
    run, demos = train_tiny_open_fridge(tmp_path)
    other = tmp_path / "other"
    shutil.copytree(run, other, ignore=shutil.ignore_patterns(model))
    _perturbed_copy(run / model, other / model, scale=scale)
    ensemble = tmp_path / "ensemble"
    shutil.copytree(run, ensemble)
    shutil.copytree(other / model, ensemble / f"{model}_b")
    return {"a": run, "b": other, "ab": ensemble}, demos[0]


def _log_softmax(x: np.ndarray) -> np.ndarray:
    x = x - x.max()
    return x - np.log(np.exp(x).sum())


def test_ensemble_scores_are_the_mean_of_the_members_log_softmax(tmp_path):
    runs, demo = _member_runs(tmp_path, "interaction", 0.05)
    outputs = {}
    for name, folder in runs.items():
        policy = SlapPolicy(folder, embedder=HashEmbedder())
        language = policy.embedder.embed(demo.instruction)
        outputs[name] = policy.predict_interaction(demo.cloud, language, demo.proprio, seed=3)
    (_, voxels_a, a), (_, voxels_b, b), (point, voxels, ab) = outputs["a"], outputs["b"], outputs["ab"]
    assert np.array_equal(voxels_a, voxels) and np.array_equal(voxels_b, voxels)
    assert not np.allclose(a, b), "the perturbed member scores differently"
    expected = (_log_softmax(a.astype(np.float64)) + _log_softmax(b.astype(np.float64))) / 2
    np.testing.assert_allclose(ab, expected, atol=1e-5)
    assert np.array_equal(point, voxels[int(np.argmax(expected))])


def test_a_member_with_other_scene_inputs_is_refused(tmp_path):
    run, _ = train_tiny_open_fridge(tmp_path)
    shutil.copytree(run / "interaction", run / "interaction_b")
    config_path = run / "interaction_b" / "config.json"
    config = json.loads(config_path.read_text())
    config["inputs"]["voxel_size"] = 0.02
    config_path.write_text(json.dumps(config))
    with pytest.raises(ValueError, match="different scene inputs"):
        SlapPolicy(run, embedder=HashEmbedder())


def test_relative_action_ensemble_averages_its_members_keyframes(tmp_path):
    runs, demo = _member_runs(tmp_path, "relative_action", 0.2)
    outputs = {}
    for name, folder in runs.items():
        policy = SlapPolicy(folder, embedder=HashEmbedder())
        language = policy.embedder.embed(demo.instruction)
        outputs[name] = policy.predict_keyframes(demo.cloud, demo.interaction_point, language, demo.proprio, 3,
                                                 seed=3)
    (pa, qa, ga, _, _), (pb, qb, gb, _, _), (pab, qab, gab, _, _) = outputs["a"], outputs["b"], outputs["ab"]
    assert not np.allclose(pa, pb, atol=1e-3), "the perturbed member predicts differently"
    np.testing.assert_allclose(pab, (pa + pb) / 2, atol=1e-5)
    np.testing.assert_allclose(gab, (ga + gb) / 2, atol=1e-6)
    np.testing.assert_allclose(qab, average_quaternions(np.stack([qa, qb])), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(qab, axis=-1), 1.0, atol=1e-5)


def test_quaternion_average_matches_signs_and_lies_between():
    half = np.sin(np.radians(10.0) / 2), np.cos(np.radians(10.0) / 2)
    a = np.array([[1.0, 0.0, 0.0, 0.0]])  # identity (w, x, y, z)
    b = np.array([[half[1], 0.0, 0.0, half[0]]])  # 10 degrees about z
    mean = average_quaternions(np.stack([a, -b]))  # -b is the same rotation as b
    assert mean[0, 0] > 0.99 and mean[0, 3] > 0
    angle = 2 * np.degrees(np.arccos(min(1.0, abs(float(mean[0] @ a[0])))))
    assert angle == pytest.approx(5.0, abs=0.05), "halfway between 0 and 10 degrees"


def test_a_relative_action_member_with_other_skills_is_refused(tmp_path):
    run, _ = train_tiny_open_fridge(tmp_path)
    shutil.copytree(run / "relative_action", run / "relative_action_b")
    config_path = run / "relative_action_b" / "config.json"
    config = json.loads(config_path.read_text())
    config["meta"]["skills"] = {**config["meta"]["skills"], "close_fridge": 4}
    config_path.write_text(json.dumps(config))
    with pytest.raises(ValueError, match="different skills"):
        SlapPolicy(run, embedder=HashEmbedder())
