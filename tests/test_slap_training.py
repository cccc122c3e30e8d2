"""SLAP training end to end on synthetic demos in DemoFiles, the policy that loads it, and `agent train slap`."""

import json

import numpy as np
import pytest

from agent.cli import main
from skills.slap.demos import DemoFile, load_demos
from skills.slap.inputs import SceneInputConfig
from skills.slap.interaction import InteractionConfig, SceneEncoderConfig
from skills.slap.monolithic import MonolithicConfig
from skills.slap.policy import MonolithicBaselinePolicy, SlapPolicy
from skills.slap.relative_action import RelativeActionConfig
from skills.slap.synthetic import synthetic_demo
from skills.slap.training import FitConfig, SlapTrainConfig, train_slap
from tests.slap_fakes import HashEmbedder

TINY_ENCODER = SceneEncoderConfig(width=32, latents=16, heads=2, self_attention_layers=1)


def write_demos(folder, seeds=range(4), points=1500):
    folder.mkdir(parents=True, exist_ok=True)
    with DemoFile(folder / "demos.h5", "a") as f:
        for seed in seeds:
            f.write(f"open_drawer/seed_{seed:05d}", synthetic_demo(seed, points=points))
            f.write(f"pour_into/seed_{seed:05d}", synthetic_demo(seed, "pour_into", "pour it into the bowl",
                                                                 points=points, keyframes=4))


def test_tiny_training_run_writes_checkpoints_that_the_policy_loads(tmp_path):
    write_demos(tmp_path / "demos")
    demos = load_demos(tmp_path / "demos")
    assert len(demos) == 8
    config = SlapTrainConfig(
        models=("interaction", "relative_action", "monolithic"), seed=1, progress=False, val_fraction=0.25,
        scene_inputs=SceneInputConfig(max_points=1500, max_tokens=256),
        interaction=InteractionConfig(TINY_ENCODER, score_hidden=16),
        relative_action=RelativeActionConfig(sa1_hidden=(16, 16), sa2_hidden=(16, 32), global_hidden=(32, 32),
                                             decoder={"hidden": 32}),
        monolithic=MonolithicConfig(TINY_ENCODER, decoder={"hidden": 32}),
        interaction_fit=FitConfig(epochs=2, batch_size=2), relative_fit=FitConfig(epochs=2, batch_size=2),
        monolithic_fit=FitConfig(epochs=1, batch_size=2))
    results = train_slap(demos, tmp_path / "run", config, embedder=HashEmbedder())
    assert set(results) == {"interaction", "relative_action", "monolithic"}
    for r in results.values():
        assert 0 <= r.best_epoch < len(r.history) and (tmp_path / "run" / r.model / "model.safetensors").is_file()
        assert r.history[0]["val"]  # 2 skills x 4 demos -> one validation demo each
    summary = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    assert summary["config"]["seed"] == 1 and set(summary["results"]) == set(results)

    policy = SlapPolicy(tmp_path / "run", embedder=HashEmbedder())
    assert policy.skills == {"open_drawer": 3, "pour_into": 4}
    demo = demos[0]
    pred = policy.predict(demo.cloud, demo.instruction, demo.proprio, skill="pour_into")
    assert pred.positions.shape == (4, 3) and pred.quaternions.shape == (4, 4) and pred.gripper.shape == (4,)
    np.testing.assert_allclose(np.linalg.norm(pred.quaternions, axis=1), 1.0, atol=1e-5)
    assert len(pred.voxels) == len(pred.scores) <= 256
    assert any(np.allclose(pred.interaction_point, v) for v in pred.voxels)
    top = pred.attention()
    assert len(top) == int(np.ceil(0.05 * len(pred.scores))) and pred.scores[top[0]] == pred.scores.max()
    assert set(pred.timings_ms) == {"embed", "interaction", "relative_action", "total"}
    again = policy.predict(demo.cloud, demo.instruction, demo.proprio, skill="pour_into")
    np.testing.assert_array_equal(again.positions, pred.positions)  # seeded preprocessing: repeatable
    with pytest.raises(ValueError, match="unknown skill"):
        policy.predict(demo.cloud, demo.instruction, demo.proprio, skill="juggle")
    with pytest.raises(ValueError, match="text embedder"):
        SlapPolicy(tmp_path / "run", embedder=type("E", (), {"name": "other", "embed": None})())

    baseline = MonolithicBaselinePolicy(tmp_path / "run", embedder=HashEmbedder())
    base = baseline.predict(demo.cloud, demo.instruction, demo.proprio, skill="open_drawer")
    assert base.interaction_point is None and base.positions.shape == (3, 3)


def test_agent_train_slap_without_demos_exits_2_with_what_is_accepted(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["train", "slap", "--demos", str(tmp_path / "empty")]) == 2
    assert "no demo files (*.h5) found" in capsys.readouterr().err
    assert main(["train", "slap", "--demos", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_agent_train_slap_unknown_skill_exits_2_listing_the_skills(tmp_path, capsys):
    write_demos(tmp_path / "demos", seeds=[0], points=300)
    assert main(["train", "slap", "--demos", str(tmp_path / "demos"), "--skills", "open_drawer,juggle"]) == 2
    err = capsys.readouterr().err
    assert "juggle" in err and "open_drawer, pour_into" in err
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "slap", "--demos", str(tmp_path / "demos"), "--models", "interaction,bogus"])
    assert exit_info.value.code == 2


@pytest.mark.slow
def test_agent_train_slap_cli_end_to_end_with_minilm(tmp_path):
    write_demos(tmp_path / "demos", seeds=range(3), points=2000)
    out = tmp_path / "run"
    assert main(["train", "slap", "--demos", str(tmp_path / "demos"), "--skills", "open_drawer", "--epochs", "1",
                 "--out", str(out), "--quiet"]) == 0
    policy = SlapPolicy(out)
    demo = load_demos(tmp_path / "demos", skills={"open_drawer"})[0]
    pred = policy.predict(demo.cloud, demo.instruction, demo.proprio, skill="open_drawer")
    assert pred.positions.shape == (3, 3)


def test_agent_train_slap_refuses_a_bad_config_file(tmp_path, capsys):
    write_demos(tmp_path / "demos", seeds=[0], points=300)
    bad = tmp_path / "bad.yaml"
    bad.write_text("interaction_fit: {epochs: 0}\n")
    assert main(["train", "slap", "--demos", str(tmp_path / "demos"), "--config", str(bad)]) == 2
    assert "epochs must be >= 1" in capsys.readouterr().err
    bad.write_text("learning_rate: 3\n")
    assert main(["train", "slap", "--demos", str(tmp_path / "demos"), "--config", str(bad)]) == 2
    assert "unknown field(s) ['learning_rate']" in capsys.readouterr().err


def test_prepared_demos_are_split_per_skill_and_capped_reproducibly():
    from skills.slap.training_demos import prepare_demos

    demos = [synthetic_demo(s, points=900) for s in range(3)] + [
        synthetic_demo(s, "pour_into", "pour it into the bowl", points=900, keyframes=4) for s in range(3)]
    run = prepare_demos(demos, 0.34, seed=4, embedder=HashEmbedder())
    assert sorted(d.skill for d in run.val) == ["open_drawer", "pour_into"] and len(run.train) == 4
    assert run.meta["skills"] == {"open_drawer": 3, "pour_into": 4} and run.meta["embedder"] == "test-hash"
    assert set(run.embeddings) == {"open the drawer", "pour it into the bowl"}
    train, val = run.capped(500, seed=4)
    assert all(len(d.cloud) == 500 for d in train + val)
    again, _ = run.capped(500, seed=4)
    assert all(np.array_equal(a.cloud.xyz, b.cloud.xyz) for a, b in zip(train, again, strict=True))
    with pytest.raises(ValueError, match="no demos"):
        prepare_demos([], 0.2, seed=0, embedder=HashEmbedder())


def test_every_slap_model_kind_is_registered_in_seed_order():
    from skills.slap.fit_tasks import MODEL_KINDS
    from skills.slap.training import MODELS

    assert tuple(MODEL_KINDS) == MODELS  # MODELS' order fixes each model's seed
    assert [k for k, kind in MODEL_KINDS.items() if kind.local] == ["relative_action"]
