"""Scripted experts, the keyframe executor and demonstration collection.

Fast by default: kinematics and interpolation checks, the executor on free-space and unreachable
targets, one real expert episode (the top drawer), the CLI's bad input and a collect -> file ->
show round trip. The per-skill episodes over several seeds are marked slow.
"""

import json
import math

import numpy as np
import pytest

from agent.cli import main
from agent.demo_collection import CollectionConfig, collect_episode, episode_name
from skills.failures import FailureKind
from skills.motion.arm import ArmMotion
from skills.motion.ik import StretchIK
from skills.slap.demos import DemoFile
from skills.slap.execution import ExecutionConfig, execute_keyframes
from skills.slap.keyframe_paths import arc_points, circle_through
from tests.helpers import face_open_floor
from worlds import make
from worlds.experts import EXPERTS, expert_for
from worlds.geometry import base_transform, matrix_quaternion, pose_matrix
from worlds.kinematics import GRASP_FRAME, JointState, StretchKinematics
from worlds.reach import DOWNWARD, HORIZONTAL, Reach, solve_moving, table


def test_every_expert_names_its_randomization_and_success_and_three_phrasings():
    for skill, expert in EXPERTS.items():
        doc = type(expert).__doc__
        assert "Randomization" in doc and "Success" in doc, skill
        assert len(expert.instructions) == 3 and len(set(expert.instructions)) == 3, skill
    with pytest.raises(KeyError, match="accepted"):
        expert_for("juggle")


@pytest.mark.parametrize("pitch_roll", [HORIZONTAL, DOWNWARD])
def test_reach_solutions_put_the_grasp_centre_on_the_point(pitch_roll):
    kin = StretchKinematics()
    tb = table(*pitch_roll)
    rng = np.random.default_rng(0)
    for _ in range(5):
        truth = Reach(float(rng.uniform(0.2, 1.0)), float(rng.uniform(0.05, 0.45)), float(rng.uniform(-1.2, 1.2)),
                      *pitch_roll)
        pose = kin.frame_pose(truth.state(), GRASP_FRAME)
        solved = tb.solve(pose[:3, 3], yaw=truth.yaw) if tb.yaw_free else tb.solve(pose[:3, 3])
        assert solved is not None
        got = kin.frame_pose(solved.state(), GRASP_FRAME)[:3, 3]
        assert got == pytest.approx(pose[:3, 3], abs=2e-3)
    assert tb.solve(np.array([0.0, -3.0, 0.5])) is None, "3 m out is beyond the arm"


def test_moving_reach_drives_the_base_to_keep_the_orientation():
    kin = StretchKinematics()
    tb = table(*HORIZONTAL)
    state = JointState((0.3, 0.0, 0.0), 0.6, 0.2, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    pose = kin.frame_pose(state, GRASP_FRAME)
    found = solve_moving(tb, pose[:3, 3], pose[:3, 0])
    assert found is not None
    reach, forward = found
    assert forward == pytest.approx(0.3, abs=0.01)
    assert reach.yaw == pytest.approx(0.5, abs=0.01) and reach.arm == pytest.approx(0.2, abs=0.01)


def test_arc_interpolation_stays_on_the_circle_and_lines_have_none():
    centre, r = np.array([1.0, 2.0, 0.9]), 0.65
    pts = [centre + r * np.array([math.cos(a), math.sin(a), 0.0]) for a in (0.0, 0.6, 1.2)]
    circle = circle_through(*pts)
    assert circle is not None and circle[1] == pytest.approx(r)
    path = arc_points(pts[0], pts[2], circle, 20)
    assert np.allclose([np.linalg.norm(p - centre) for p in path], r, atol=1e-9)
    assert path[-1] == pytest.approx(pts[2])
    chord_mid = 0.5 * (pts[0] + pts[2])
    assert r - np.linalg.norm(chord_mid - centre) > 0.05, "the chord would cut 5+ cm inside the arc"
    assert circle_through(np.zeros(3), np.ones(3), 2 * np.ones(3)) is None


def test_quaternion_round_trip():
    R = pose_matrix(np.zeros(3), np.array([0.9, 0.1, -0.3, 0.2]))[:3, :3]
    assert pose_matrix(np.zeros(3), matrix_quaternion(R))[:3, :3] == pytest.approx(R, abs=1e-9)


@pytest.fixture()
def open_floor_world():
    world = make(seed=0, render_gripper_camera=False)
    face_open_floor(world)
    world.step(duration=0.3)
    yield world
    world.close()


def test_executor_reaches_a_commanded_pose_and_sets_the_gripper(open_floor_world):
    world = open_floor_world
    kin = StretchKinematics()
    start = world.proprioception().base_pose
    targets = [JointState((0.0, 0.0, 0.0), 0.7, 0.25, 0.2, -0.3, 0.0, 0.0, 0.0, 0.0),
               JointState((0.0, 0.0, 0.0), 0.6, 0.35, 0.0, -0.3, 0.0, 0.0, 0.0, 0.0)]
    poses = [kin.frame_pose(t, GRASP_FRAME) for t in targets]
    positions = np.array([p[:3, 3] for p in poses])
    quats = np.array([matrix_quaternion(p) for p in poses])
    result = execute_keyframes(world, StretchIK(kinematics=kin), ArmMotion(world, kinematics=kin), positions, quats,
                               np.array([0.0, 1.0]), start)
    assert result.success, result.reason
    assert result.reached == 2
    reached = kin.frame_pose(world.joint_state(), GRASP_FRAME)[:3, 3]
    goal = (base_transform(start) @ poses[1])[:3, 3]
    assert np.linalg.norm(reached - goal) < 0.015
    assert world.gripper_width() < 0.01, "the last keyframe closes the gripper"


def test_executor_reports_an_unreachable_keyframe_instead_of_raising(open_floor_world):
    world = open_floor_world
    kin = StretchKinematics()
    result = execute_keyframes(world, StretchIK(kinematics=kin), ArmMotion(world, kinematics=kin),
                               np.array([[0.0, -3.0, 0.8]]), np.array([[1.0, 0.0, 0.0, 0.0]]), np.array([0.0]),
                               world.proprioception().base_pose, config=ExecutionConfig())
    assert not result.success and result.kind == FailureKind.UNREACHABLE
    assert result.reached == 0


def test_collection_config_rejects_unknown_skills():
    with pytest.raises(ValueError, match="accepted"):
        CollectionConfig(skill="juggle")


def test_cli_bad_input_exits_2(tmp_path, capsys):
    assert main(["demos", "collect", "--skill", "juggle", "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert "open_fridge" in capsys.readouterr().err, "the error lists the accepted skills"
    with pytest.raises(SystemExit) as exc:
        main(["demos", "collect", "--skill", "open_fridge", "--episodes", "0", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "expected a positive integer" in capsys.readouterr().err
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert main(["demos", "show", str(bad)]) == 2
    assert main(["demos", "show", str(tmp_path / "missing.h5")]) == 2


def test_top_drawer_episode_collects_a_demo_through_the_cli_and_shows_it(tmp_path, capsys):
    """One real expert episode: the top drawer opened past half its travel, physically."""
    out = tmp_path / "demos"
    assert main(["demos", "collect", "--skill", "open_top_drawer", "--episodes", "1", "--seed", "1",
                 "--out", str(out), "--quiet", "--json", str(tmp_path / "summary.json")]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())["open_top_drawer"]
    assert summary["successes"] == 1, capsys.readouterr().out
    with DemoFile(out / "open_top_drawer.h5") as f:
        demo = f.read(episode_name("open_top_drawer", 1))
    assert demo.instruction in expert_for("open_top_drawer").instructions
    assert demo.num_keyframes == 5 and list(demo.gripper) == [0.0, 1.0, 1.0, 1.0, 0.0]
    assert demo.mask.sum() > 50, "the detector marked the drawer in the cloud"
    assert demo.meta["open_fraction"] >= 0.5
    # Keyframes are near the interaction point (the handle), in the base frame.
    assert np.linalg.norm(demo.positions[1] - demo.interaction_point) < 0.12
    # Resuming skips the seed already attempted.
    assert main(["demos", "collect", "--skill", "open_top_drawer", "--episodes", "1", "--seed", "1",
                 "--out", str(out), "--quiet"]) == 0
    assert len((out / "open_top_drawer.attempts.jsonl").read_text().splitlines()) == 1
    png = tmp_path / "demo.png"
    assert main(["demos", "show", str(out / "open_top_drawer.h5"), "--out", str(png)]) == 0
    assert png.stat().st_size > 5000


@pytest.mark.slow
@pytest.mark.parametrize("skill,seed", [("open_fridge", 2), ("close_fridge", 2), ("place_in_fridge", 1),
                                        ("open_bottom_drawer", 1), ("close_drawer", 1), ("place_in_drawer", 1),
                                        ("open_cabinet", 0), ("close_cabinet", 1), ("take_bottle", 0),
                                        ("take_lemon", 1), ("place_in_bowl", 0), ("place_in_basket", 1),
                                        ("pour_into_bowl", 0), ("hand_over", 4), ("wipe_table", 1)])
def test_expert_episode_passes_its_success_check(skill, seed):
    result = collect_episode(CollectionConfig(skill=skill), seed)
    assert result.success, result.reason
    assert result.demo is not None and result.demo.skill == skill
