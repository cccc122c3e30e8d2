"""Training records where its demonstrations came from and refuses the unseen split."""

import dataclasses
import hashlib
import json

import pytest

from agent.cli import main
from agent.commands.train import _file_records
from skills.slap.demos import DemoFile
from skills.slap.synthetic import synthetic_demo
from skills.slap.training_demos import prepare_demos, provenance
from tests.slap_fakes import HashEmbedder, train_tiny_open_fridge


def test_demos_of_the_unseen_split_are_refused_naming_them():
    demos = [synthetic_demo(s, "open_fridge", "open the fridge", points=200) for s in range(3)]
    demos[1] = dataclasses.replace(demos[1], split="unseen", seed=10003)
    with pytest.raises(ValueError, match=r"1 demo\(s\) are not of the seen split: open_fridge seed 10003 \(unseen\)"):
        prepare_demos(demos, 0.25, 0, HashEmbedder())


def test_agent_train_refuses_unseen_demos_with_exit_2_and_writes_nothing(tmp_path, capsys):
    folder = tmp_path / "demos"
    folder.mkdir()
    with DemoFile(folder / "mixed.h5", "a") as f:
        for seed in range(2):
            f.write(f"open_fridge/seed_{seed:05d}", synthetic_demo(seed, "open_fridge", "open the fridge", points=200))
        f.write("open_fridge/seed_10001", dataclasses.replace(
            synthetic_demo(2, "open_fridge", "open the fridge", points=200), split="unseen", seed=10001))
    for command in (["train", "slap"], ["train", "peract"]):
        out = tmp_path / "run"
        assert main([*command, "--demos", str(folder), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "not of the seen split" in err and "seed 10001" in err
        assert not out.exists()


def test_every_checkpoint_records_the_demos_split_seeds_and_files(tmp_path):
    run, demos = train_tiny_open_fridge(tmp_path)
    for model in ("interaction", "relative_action"):
        meta = json.loads((run / model / "config.json").read_text())["meta"]
        assert meta["demos"]["split"] == ["seen"]
        assert meta["demos"]["seeds"] == {"open_fridge": [d.seed for d in demos]}
    # The CLI adds each file's path, size and sha256.
    files = _file_records([tmp_path / "demos.h5"])
    data = (tmp_path / "demos.h5").read_bytes()
    assert files == [{"file": str(tmp_path / "demos.h5"), "bytes": len(data),
                      "sha256": hashlib.sha256(data).hexdigest()}]
    assert provenance(demos, files)["files"] == files
