"""Bad input gets a clear error naming what is accepted; the CLI exits with code 2."""

import pytest

from agent.cli import main
from worlds import WorldConfig, make
from worlds.testbeds import tabletop


def test_unknown_split_names_the_accepted_ones():
    with pytest.raises(ValueError, match="seen, unseen"):
        make(seed=0, split="training")


@pytest.mark.parametrize("seed", [-1, 2.5, True])
def test_seed_must_be_a_non_negative_integer(seed):
    with pytest.raises(ValueError, match="non-negative integer"):
        WorldConfig(seed=seed)


def test_unknown_start_pose_and_control_period():
    with pytest.raises(ValueError, match="stow, home"):
        WorldConfig(start_pose="crouch")
    with pytest.raises(ValueError, match="control_dt"):
        WorldConfig(control_dt=0.0)


def test_unknown_object_names_the_known_ones():
    with pytest.raises(KeyError, match="bottle"):
        tabletop("unicorn", (0.0, -0.7))
    with make(seed=0, render_gripper_camera=False) as world, \
            pytest.raises(KeyError, match="this apartment has: .*bottle"):
        world.ground_truth().object("unicorn")


def test_step_rejects_bad_durations():
    with make(seed=0, render_gripper_camera=False) as world, pytest.raises(ValueError, match="duration"):
        world.step(duration=-1.0)


@pytest.mark.parametrize("argv, message", [
    (["world", "show", "--split", "training"], "invalid choice: 'training'"),
    (["world", "show", "--seed", "-3"], "non-negative integer"),
    (["world", "show", "--seed", "seven"], "non-negative integer"),
    (["bench", "world", "--seeds", "0"], "positive integer"),
    (["eval", "slap", "--wheel-grip", "-1"], "finite non-negative number"),
    (["eval", "slap", "--wheel-grip", "stiff"], "non-negative number, got 'stiff'"),
    (["demos", "collect", "--skill", "open_fridge", "--episodes", "1", "--wheel-grip", "-5"],
     "finite non-negative number"),
    (["eval", "skill", "goto", "--seeds", "10000"], "expected seeds as A:B"),
    (["eval", "e2e", "--seeds", "10100:10000"], "0 <= A < B"),
    (["eval", "slap", "--seeds", "a:b"], "expected seeds as A:B"),
    (["demos", "collect", "--skill", "open_fridge", "--seeds", "5:5"], "0 <= A < B"),
    (["eval", "skill", "goto", "--workers", "0"], "positive integer"),
])
def test_cli_rejects_bad_arguments_with_exit_code_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_refuses_an_out_path_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("x")
    assert main(["world", "show", "--out", str(target)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["planner", "train", "--out", str(target)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert target.read_text() == "x"


@pytest.mark.parametrize("argv, message", [
    (["eval", "skill", "goto", "--resume"], "--resume needs --records"),
    (["eval", "skill", "goto", "--seeds", "100:102", "--episodes", "3"], "either --seeds A:B or --seed/--episodes"),
    (["bench", "fanout", "--workers", "0,2"], "counts >= 1"),
    (["bench", "fanout", "--workers", "two"], "comma-separated counts"),
    (["bench", "fanout", "--task", "juggling"], "unknown task id"),
])
def test_evaluations_refuse_contradictory_options_with_exit_code_2(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_an_evaluation_refuses_to_append_to_another_runs_records(tmp_path, capsys):
    records = tmp_path / "r.jsonl"
    records.write_text('{"key": "goto/100", "fingerprint": "0", "success": true}\n')
    assert main(["eval", "skill", "goto", "--seeds", "100:101", "--records", str(records)]) == 2
    assert "pass --resume" in capsys.readouterr().err
    assert main(["eval", "skill", "goto", "--seeds", "100:101", "--records", str(records), "--resume"]) == 2
    assert "another configuration" in capsys.readouterr().err
    assert records.read_text().count("\n") == 1
