"""`agent run` and `run_task`: bad input never moves the robot, Ctrl-C stops it and still leaves a
valid recording, and a short real episode with a given plan is judged by the world."""

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from agent.cli import main
from agent.episode import BadTaskInput, TaskConfig, run_task
from skills.base import SkillRegistry, SkillResult
from worlds.control import RobotCommand
from worlds.testbeds import tabletop
from worlds.world import World, WorldConfig

RERUN = Path(sys.executable).with_name("rerun")


def rrd_entities(path: Path) -> set[str]:
    """Entity paths in a recording, via the rerun CLI (which also validates the file)."""
    subprocess.run([str(RERUN), "rrd", "verify", str(path)], check=True, capture_output=True)
    out = subprocess.run([str(RERUN), "rrd", "print", str(path)], check=True, capture_output=True, text=True).stdout
    return {line.split(" - ")[1].split(" ")[0] for line in out.splitlines() if line.startswith("Chunk(")}


def write_plan(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "plan.txt"
    path.write_text(text)
    return path


@pytest.mark.parametrize("plan, message", [
    ('fly_to("moon")', "unknown verb"),
    ('goto("bottle"\n', "plan is not valid skill code"),
    ('goto("teapot")\npick_up("teapot")', "this apartment has no 'teapot'"),
    ('goto("drawer")\nopen_object("drawer")', "not trained for 'drawer'"),
    ('pick_up("fridge")', "fridge"),
])
def test_bad_plans_exit_2_before_anything_moves(tmp_path, capsys, plan, message):
    out = tmp_path / "run.json"
    code = main(["run", "--plan", str(write_plan(tmp_path, plan)), "--json", str(out), "--record",
                 str(tmp_path / "r.rrd")])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "r.rrd").exists()


def test_bad_instruction_and_options_exit_2(tmp_path, capsys):
    assert main(["run", ""]) == 2
    assert "instruction is empty" in capsys.readouterr().err
    assert main(["run", "put away the bottle", "--record", str(tmp_path / "x.txt")]) == 2
    assert "--record must name a .rrd file" in capsys.readouterr().err
    assert main(["run", "--plan", str(tmp_path / "missing.txt")]) == 2
    assert "cannot read the plan file" in capsys.readouterr().err
    assert main(["run", "--plan", str(write_plan(tmp_path, 'goto("table")')), "--skill", "goto=magic"]) == 2
    assert "unknown implementation" in capsys.readouterr().err
    assert main(["run", "--plan", str(write_plan(tmp_path, 'goto("table")')), "--models", str(tmp_path)]) == 2
    assert "no trained SLAP models" in capsys.readouterr().err


def test_a_sentence_that_is_no_household_task_is_refused():
    with pytest.raises(BadTaskInput):
        TaskConfig(instruction="   ")
    from planner.llm_planner import Planner

    with pytest.raises(BadTaskInput, match="household"):
        run_task(TaskConfig(instruction="what is 2+2"), Planner())


@dataclass
class DriveThenInterrupt:
    """A test skill: drives the base forward for a second, then the user presses Ctrl-C."""

    verb: str = "goto"

    def run(self, ctx, argument: str) -> SkillResult:
        for _ in range(10):
            ctx.robot.step(RobotCommand(base_linear=0.3), 0.1)
        ctx.robot.observe()
        raise KeyboardInterrupt


def test_ctrl_c_stops_the_robot_and_leaves_a_valid_recording(tmp_path):
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7)))
    record = tmp_path / "run.rrd"
    config = TaskConfig(plan_text='goto("apple")\npick_up("apple")', record=record)
    with pytest.raises(KeyboardInterrupt) as err:
        run_task(config, world=world, registry=SkillRegistry([DriveThenInterrupt(), DriveThenInterrupt("pick_up")]))
    assert err.value.record.interrupted and not err.value.record.success
    dofs = [world.model.joint(name).dofadr[0] for name in ("base_x", "base_y")]
    base_speed = np.linalg.norm(world.data.qvel[dofs])
    assert base_speed < 0.05, base_speed
    assert world.joint_state().base[0] > 0.1
    assert {"/head/rgb", "/plan", "/world/robot/path", "/world/head_cloud"} <= rrd_entities(record)


def test_short_episode_with_a_given_plan_is_judged_by_the_world(tmp_path):
    """A real four-step episode on the table bench, through `run_task`, with recording and video."""
    world = World(WorldConfig(render_gripper_camera=False), scene=tabletop("apple", (0.2, -0.7)))
    world.step(duration=0.5)
    plan = 'goto("apple")\npick_up("apple")\ngoto("table")\nplace_on("table")'
    config = TaskConfig(plan_text=plan, record=tmp_path / "e.rrd", video=tmp_path / "e.mp4", seed=3,
                        detector_noise=False)
    seen = []
    record = run_task(config, world=world, on_outcome=seen.append)
    assert record.completed and record.success, (record.stop_reason, record.verdict)
    assert [s["call"] for s in record.steps] == plan.splitlines()
    assert record.verdict == [{"condition": "apple on the table", "satisfied": True, "reason": ""}]
    assert len(seen) == 4
    json.dumps(record.to_dict())
    import av

    with av.open(str(tmp_path / "e.mp4")) as video:
        frames = video.streams.video[0].frames
    assert frames >= 0.8 * record.sim_seconds * 5
    assert "/world/map/occupied" in rrd_entities(tmp_path / "e.rrd")


def test_a_physics_blow_up_fails_the_episode_with_its_reason(tmp_path):
    world = World(WorldConfig(seed=0))
    world.data.qvel[:] = 1e9
    record = run_task(TaskConfig(plan_text='goto("bottle")\npick_up("bottle")', record=tmp_path / "f.rrd"),
                      world=world)
    assert not record.success and not record.completed
    assert "physics fault" in record.stop_reason
    assert record.verdict[0]["condition"] == "physics stayed valid" and not record.verdict[0]["satisfied"]
    assert "/plan" in rrd_entities(tmp_path / "f.rrd")
