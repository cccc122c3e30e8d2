"""A pi_I ensemble (`SlapPolicy` with ``interaction_*`` folders): its voxel scores are the mean of
its members' log-softmax scores over one voxel set, and members with other inputs are refused."""

import json
import shutil

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from skills.slap.policy import SlapPolicy
from tests.slap_fakes import HashEmbedder, train_tiny_open_fridge


def _log_softmax(x: np.ndarray) -> np.ndarray:
    x = x - x.max()
    return x - np.log(np.exp(x).sum())


def test_ensemble_scores_are_the_mean_of_the_members_log_softmax(tmp_path):
    run, demos = train_tiny_open_fridge(tmp_path)
    # A second member: the same network with its weights perturbed, in a run of its own too.
    other = tmp_path / "other"
    shutil.copytree(run, other)
    weights = load_file(other / "interaction" / "model.safetensors")
    gen = torch.Generator().manual_seed(0)
    save_file({k: v + 0.05 * torch.randn(v.shape, generator=gen) for k, v in weights.items()},
              other / "interaction" / "model.safetensors")
    ensemble = tmp_path / "ensemble"
    shutil.copytree(run, ensemble)
    shutil.copytree(other / "interaction", ensemble / "interaction_b")

    demo = demos[0]
    outputs = {}
    for name, folder in (("a", run), ("b", other), ("ab", ensemble)):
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
