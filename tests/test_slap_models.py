"""SLAP's models: pi_I finds the handle voxel, pi_R fits keyframes to < 1 cm, checkpoints round-trip."""

import dataclasses

import numpy as np
import pytest
import torch

from skills.slap.checkpoint import load_checkpoint, save_checkpoint
from skills.slap.datasets import (
    CropAugmentConfig,
    interaction_example,
    matrix_to_quaternion,
    monolithic_example,
    quaternion_to_matrix,
    relative_example,
)
from skills.slap.fit_tasks import relative_step
from skills.slap.inputs import CropInputConfig, SceneInputConfig
from skills.slap.interaction import InteractionConfig, InteractionPredictor, SceneEncoderConfig
from skills.slap.losses import InteractionLossConfig, LossWeights, action_loss, interaction_loss
from skills.slap.monolithic import MonolithicConfig, MonolithicPolicy
from skills.slap.relative_action import RelativeActionConfig, RelativeActionPredictor
from skills.slap.synthetic import synthetic_demo
from skills.slap.training import SlapTrainConfig
from tests.slap_fakes import HashEmbedder

SMALL_ENCODER = SceneEncoderConfig(width=64, latents=32, self_attention_layers=1)
SMALL_SCENE = SceneInputConfig(max_points=3000, max_tokens=512)


@pytest.fixture(scope="module")
def demo():
    return synthetic_demo(0, points=3000)


@pytest.fixture(scope="module")
def language(demo):
    return HashEmbedder().embed(demo.instruction)


def test_interaction_predictor_overfits_one_demo_to_the_handle_voxel(demo, language):
    torch.manual_seed(0)
    ex = interaction_example(demo, language, SMALL_SCENE, None, np.random.default_rng(0))
    assert torch.linalg.norm(ex.target_point - torch.as_tensor(demo.interaction_point)) < 1e-6
    model = InteractionPredictor(InteractionConfig(SMALL_ENCODER))
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    s = ex.scene
    for _ in range(40):
        scores = model(s.xyz, s.features, s.centres, ex.language, ex.proprio)
        loss, _ = interaction_loss(scores, s.centres, ex.target_index, ex.target_point, InteractionLossConfig())
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        scores = model(s.xyz, s.features, s.centres, ex.language, ex.proprio)
    assert scores.shape == (len(s.centres),)
    assert int(torch.argmax(scores)) == ex.target_index
    assert torch.linalg.norm(s.centres[ex.target_index] - ex.target_point) <= s.voxel_size


@pytest.mark.parametrize("cell", ["lstm", "gru"])
def test_relative_action_predictor_overfits_one_demo_below_1cm(demo, language, cell):
    torch.manual_seed(0)
    ex = relative_example(demo, language, CropInputConfig(), CropAugmentConfig(enabled=False),
                          np.random.default_rng(0))
    model = RelativeActionPredictor(RelativeActionConfig(decoder={"hidden": 64, "cell": cell}))
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    for _ in range(150):
        pos, q, g = model(ex.crop, ex.language, ex.proprio, ex.num_keyframes)
        loss, _ = action_loss(pos, q, g, ex.positions, ex.quaternions, ex.gripper, LossWeights(1.0, 0.01, 0.01))
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pos, q, g = model(ex.crop, ex.language, ex.proprio, ex.num_keyframes)
    assert float(torch.linalg.norm(pos - ex.positions, dim=1).max()) < 0.01
    assert float((q * ex.quaternions).sum(-1).abs().min()) > 0.99
    np.testing.assert_allclose(torch.linalg.norm(q, dim=1).numpy(), 1.0, atol=1e-5)
    # variable keyframe counts from one network
    assert model(ex.crop, ex.language, ex.proprio, 4)[0].shape == (4, 3)
    with pytest.raises(ValueError, match="num_keyframes"):
        model(ex.crop, ex.language, ex.proprio, 99)


def test_crop_shift_moves_targets_with_the_crop_centre(demo, language):
    ex = relative_example(demo, language, CropInputConfig(), CropAugmentConfig(centre_sigma=0.02, max_shift=0.025),
                          np.random.default_rng(3))
    shift = demo.positions - ex.positions.numpy() - demo.interaction_point  # = the centre's offset from p_I
    assert np.allclose(shift, shift[0], atol=1e-6)
    assert 0 < np.abs(shift[0]).max() <= 0.025 + 1e-6
    assert float(torch.linalg.norm(ex.crop.xyz, dim=1).max()) <= 0.1 + 1e-5


def test_rotation_augmentation_moves_keyframes_with_the_scene(demo, language):
    from perception.augment import RotateZ

    angle = 0.6

    def rotate(sample, rng):
        return sample.transformed(RotateZ(centre="origin").matrix(sample, angle))

    ex = monolithic_example(demo, language, SMALL_SCENE, rotate, np.random.default_rng(1))
    c, s = np.cos(angle), np.sin(angle)
    expected = demo.positions @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    np.testing.assert_allclose(ex.positions.numpy(), expected, atol=1e-5)
    # the demo's gripper points along +x (identity); rotated by `angle` about z
    np.testing.assert_allclose(ex.quaternions.numpy(), np.tile([np.cos(angle / 2), 0, 0, np.sin(angle / 2)], (3, 1)),
                               atol=1e-6)


def test_quaternion_matrix_round_trip():
    q = np.random.default_rng(0).normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    back = matrix_to_quaternion(quaternion_to_matrix(q))
    np.testing.assert_allclose(back, q, atol=1e-6)


def test_training_step_uses_each_skills_loss_weights(demo, language):
    ex = relative_example(demo, language, CropInputConfig(), CropAugmentConfig(enabled=False),
                          np.random.default_rng(0))
    torch.manual_seed(0)
    model = RelativeActionPredictor(RelativeActionConfig(decoder={"hidden": 32}))
    config = SlapTrainConfig()
    tight, parts = relative_step(model, ex, config)
    loose, _ = relative_step(model, dataclasses.replace(ex, skill="pour_into"), config)
    w_t, w_l = config.action_loss.weights_for("open_drawer"), config.action_loss.weights_for("pour_into")
    assert w_t != w_l
    expected = [w.position * parts["position"] + w.orientation * parts["orientation"] + w.gripper * parts["gripper"]
                for w in (w_t, w_l)]
    assert tight.item() == pytest.approx(expected[0], rel=1e-5)
    assert loose.item() == pytest.approx(expected[1], rel=1e-5)


def test_checkpoint_round_trip_gives_identical_predictions(tmp_path, demo, language):
    torch.manual_seed(0)
    scene = interaction_example(demo, language, SMALL_SCENE, None, np.random.default_rng(0))
    crop = relative_example(demo, language, CropInputConfig(), CropAugmentConfig(enabled=False),
                            np.random.default_rng(0))
    models = {
        "interaction": (InteractionPredictor(InteractionConfig(SMALL_ENCODER)), SMALL_SCENE,
                        lambda m: (m(scene.scene.xyz, scene.scene.features, scene.scene.centres, scene.language,
                                     scene.proprio),)),
        "relative_action": (RelativeActionPredictor(RelativeActionConfig(decoder={"cell": "gru", "hidden": 32})),
                            CropInputConfig(crop_radius=0.1), lambda m: m(crop.crop, crop.language, crop.proprio, 3)),
        "monolithic": (MonolithicPolicy(MonolithicConfig(SMALL_ENCODER)), SMALL_SCENE,
                       lambda m: m(scene.scene.xyz, scene.scene.features, scene.scene.centres, scene.language,
                                   scene.proprio, 3)),
    }
    for kind, (model, inputs, run) in models.items():
        model.eval()
        with torch.no_grad():
            before = run(model)
        save_checkpoint(tmp_path / kind, model, inputs, {"skills": {"open_drawer": 3}})
        loaded = load_checkpoint(tmp_path / kind, expect=kind)
        assert loaded.inputs == inputs and loaded.meta["skills"] == {"open_drawer": 3}
        assert loaded.model.config == model.config
        with torch.no_grad():
            after = run(loaded.model)
        for a, b in zip(before, after, strict=True):
            assert torch.equal(a, b)
    with pytest.raises(ValueError, match="expected 'interaction'"):
        load_checkpoint(tmp_path / "monolithic", expect="interaction")
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing")


@pytest.mark.slow
def test_relative_action_predictor_learns_to_correct_a_shifted_interaction_point():
    """Trained with the centre-shift augmentation, pi_R's keyframes stay within ~1 cm of the expert's
    when the crop is centred up to 2.5 cm off the true interaction point (fresh shifts on its
    training scenes: this checks the correction, not generalization to new scenes)."""
    from skills.slap.training import FitConfig, train_slap
    from tests.slap_fakes import HashEmbedder

    demos = [synthetic_demo(s, points=4000) for s in range(12)]
    config = SlapTrainConfig(models=("relative_action",), progress=False, val_fraction=0.0,
                             relative_fit=FitConfig(epochs=80, batch_size=4))
    import tempfile

    with tempfile.TemporaryDirectory() as out:
        train_slap(demos, out, config, embedder=HashEmbedder())
        from skills.slap.checkpoint import load_checkpoint

        model = load_checkpoint(f"{out}/relative_action").model
    rng = np.random.default_rng(5)
    errors = []
    language = HashEmbedder().embed(demos[0].instruction)
    with torch.no_grad():
        for demo in demos[:6]:
            ex = relative_example(demo, language, CropInputConfig(), CropAugmentConfig(), rng)
            pos, _, _ = model(ex.crop, ex.language, ex.proprio, ex.num_keyframes)
            errors.append(float(torch.linalg.norm(pos - ex.positions, dim=1).mean()))
    assert np.mean(errors) < 0.012, errors
