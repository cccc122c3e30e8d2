"""The approach step: the face estimator, the demos' start-pose statistics, the approach pose, the
statistics in the checkpoint and SlapSkill's decision to drive (with the robot faked)."""

import json
import math

import numpy as np
import pytest

from perception.pointcloud import BASE_FRAME, PointCloud
from skills.base import SkillFailure
from skills.failures import FailureKind
from skills.slap import skill as skill_module
from skills.slap.approach import (
    ApproachTable,
    FaceConfig,
    FaceFitError,
    FaceFrame,
    StartPoseStats,
    approach_pose,
    face_frame,
    start_pose_statistics,
)
from skills.slap.demos import MASK_CHANNEL, Demo
from skills.slap.policy import SlapPolicy, SlapPrediction
from skills.slap.skill import SlapObservation, SlapSkill


def _face(rng, n, centre, normal, width=0.8, height=0.8, noise=0.002):
    """n points on a vertical rectangle centred at ``centre`` with horizontal unit ``normal``."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    tangent = np.array([-normal[1], normal[0], 0.0])
    a, b = rng.uniform(-0.5, 0.5, size=(2, n, 1))
    pts = np.asarray(centre, float) + a * width * tangent + b * height * np.array([0, 0, 1.0])
    return pts + rng.normal(0, noise, size=pts.shape) * np.r_[normal, 0.0]


def _cloud(points, mask):
    return PointCloud(points.astype(np.float32), np.zeros((len(points), 3), np.uint8), BASE_FRAME,
                      {MASK_CHANNEL: np.asarray(mask, np.float32)})


def _scene(rng, front=(0.6, 0.0), angle_deg=200.0, outliers=600):
    """A face whose outward normal points at angle_deg (toward the robot at the origin), a handle
    bar 5 cm in front of it, masked random outliers and unmasked clutter. Returns (cloud, p, normal)."""
    a = math.radians(angle_deg)
    normal = np.array([math.cos(a), math.sin(a)])
    centre = np.array([front[0], front[1], 0.9])
    face = _face(rng, 3000, centre, normal)
    p = centre + np.r_[0.05 * normal, 0.0] + np.array([0, 0, 0.05])
    bar = p + rng.normal(0, 0.006, size=(150, 3)) * np.array([1, 1, 0]) + np.c_[np.zeros((150, 2)),
                                                                                  rng.uniform(-0.1, 0.1, 150)]
    junk = centre + rng.uniform(-0.3, 0.3, size=(outliers, 3))
    clutter = rng.uniform(-1, 1, size=(2000, 3))
    pts = np.concatenate([face, bar, junk, clutter])
    mask = np.r_[np.ones(len(face) + len(bar) + len(junk)), np.zeros(len(clutter))]
    return _cloud(pts, mask), p, normal


@pytest.mark.parametrize("angle_deg", [180.0, 200.0, 235.0, 150.0])
def test_the_face_normal_is_found_within_two_degrees_despite_outliers(angle_deg):
    cloud, p, normal = _scene(np.random.default_rng(int(angle_deg)), angle_deg=angle_deg)
    frame = face_frame(cloud, p)
    err = math.degrees(math.acos(np.clip(frame.normal @ normal, -1, 1)))
    assert err < 2.0, err
    # outward = toward the robot at the origin; tangent = normal turned +90 degrees; the origin is p
    # projected onto the face (5 cm behind the handle)
    assert frame.normal @ (-frame.origin) > 0
    assert np.allclose(frame.tangent, [-frame.normal[1], frame.normal[0]])
    assert np.linalg.norm(frame.origin - (p[:2] - 0.05 * normal)) < 0.01


def test_the_side_face_of_a_box_is_not_taken_for_its_front():
    """Near a handle by the edge, a side face with more points must lose: the handle is behind it."""
    rng = np.random.default_rng(3)
    # a box from x = 0.6 to 1.2 and y = 0.2 to 0.8; the robot at the origin sees its front and its side
    front = _face(rng, 1500, (0.6, 0.5, 0.9), (-1, 0), width=0.6)
    side = _face(rng, 3000, (0.9, 0.2, 0.9), (0, -1), width=0.6)
    p = np.array([0.55, 0.26, 0.9])  # the handle: 5 cm out of the front, 6 cm in from the side's edge
    pts = np.concatenate([front, side])
    frame = face_frame(_cloud(pts, np.ones(len(pts))), p)
    assert frame.normal @ np.array([-1.0, 0.0]) > math.cos(math.radians(2))


def test_clear_failures():
    rng = np.random.default_rng(0)
    cloud, p, _ = _scene(rng)
    with pytest.raises(FaceFitError, match="too few mask points"):
        face_frame(cloud, p + np.array([0, 0, 3.0]))
    with pytest.raises(FaceFitError, match="too few mask points"):
        face_frame(cloud, p, mask=np.zeros(len(cloud), bool))
    top = np.c_[rng.uniform(0.4, 1.0, (3000, 2)) - [0, 0.3], np.full(3000, 0.7)]  # a horizontal table top
    with pytest.raises(FaceFitError, match="degenerate"):
        face_frame(_cloud(top, np.ones(len(top))), np.array([0.7, 0.0, 0.7]))
    with pytest.raises(ValueError, match="radius"):
        FaceConfig(radius=0.0)


def _plane_demo(distance=0.6, lateral=0.0, yaw=0.0, seed=0, skill="open_cabinet"):
    """A demo whose base sits ``distance`` in front of a face (normal along -x at yaw 0), the
    handle ``lateral`` to the side, the base rotated by ``yaw`` (the cloud is in the base frame)."""
    rng = np.random.default_rng(seed)
    face = _face(rng, 2500, (distance, lateral, 0.8), (-1, 0))
    p = np.array([distance - 0.05, lateral, 0.8])
    c, s = math.cos(-yaw), math.sin(-yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    cloud = _cloud(face @ rot.T, np.ones(len(face)))
    k = np.array([p @ rot.T])
    return Demo(skill, "open the cabinet", cloud, np.zeros(8), p @ rot.T, k, [[1, 0, 0, 0]], [1.0], seed=seed)


def test_statistics_recover_a_base_60_cm_in_front_of_a_face():
    table = start_pose_statistics([_plane_demo(0.6, 0.0, 0.0, seed=s) for s in range(3)])
    st = table.skills["open_cabinet"]
    assert st.distance == pytest.approx(0.6, abs=0.005)
    assert st.lateral == pytest.approx(0.0, abs=0.005)
    assert math.degrees(st.heading) == pytest.approx(0.0, abs=1.0)
    assert (st.demos, st.failed) == (3, 0)
    # the handle 0.2 m to one side and the base turned by 30 degrees: the frame follows
    st = start_pose_statistics([_plane_demo(0.5, 0.2, math.radians(30))]).skills["open_cabinet"]
    assert st.distance == pytest.approx(0.5, abs=0.005)
    assert st.lateral == pytest.approx(0.2, abs=0.005)  # t = (0, -1) for n = (-1, 0), the base 0.2 m along it
    assert math.degrees(st.heading) == pytest.approx(30.0, abs=1.0)


def test_statistics_count_refusals_and_keep_the_median():
    demos = [_plane_demo(d, seed=i) for i, d in enumerate((0.5, 0.6, 0.9))]
    bad = _plane_demo(0.6, seed=9)
    bad = Demo(bad.skill, bad.instruction, _cloud(bad.cloud.xyz, np.zeros(len(bad.cloud))), bad.proprio,
               bad.interaction_point, bad.positions, bad.quaternions, bad.gripper)
    only_bad = Demo("close_cabinet", bad.instruction, bad.cloud, bad.proprio, bad.interaction_point,
                    bad.positions, bad.quaternions, bad.gripper)
    table = start_pose_statistics([*demos, bad, only_bad])
    st = table.skills["open_cabinet"]
    assert st.distance == pytest.approx(0.6, abs=0.005) and (st.demos, st.failed) == (3, 1)
    assert 0.5 < st.distance_range[0] < 0.6 < st.distance_range[1] < 0.9
    assert "close_cabinet" not in table.skills and "too few mask points" in table.refused["close_cabinet"]
    again = ApproachTable.from_meta(json.loads(json.dumps(table.to_meta())))
    assert again == table and ApproachTable.from_meta(None) is None


def test_the_approach_pose_against_a_hand_computed_one():
    # a face at (2, 1) whose outward normal points along +y; tangent = normal turned +90 = -x
    frame = FaceFrame(np.array([2.0, 1.0]), np.array([0.0, 1.0]), np.array([-1.0, 0.0]))
    stats = StartPoseStats(0.5, 0.3, math.radians(90), (0.4, 0.6), (0.2, 0.4), (-0.1, 0.1), 5)
    x, y, yaw = approach_pose(stats, frame)
    # 0.5 out along +y, 0.3 along -x; facing the face is -90 deg, plus 90 deg: yaw 0 (the arm, -y, at the face)
    assert (x, y) == pytest.approx((1.7, 1.5)) and yaw == pytest.approx(0.0, abs=1e-9)
    assert frame.pose_in_frame((x, y, yaw)) == pytest.approx((0.5, 0.3, math.radians(90)))
    # the same frame given in a base frame at (1, 0, 90 deg) lies at ...
    moved = frame.transformed((1.0, 0.0, math.pi / 2))
    assert moved.origin == pytest.approx([0.0, 2.0]) and moved.normal == pytest.approx([-1.0, 0.0])
    assert approach_pose(stats, moved) == pytest.approx((-0.5, 1.7, math.pi / 2))
    assert stats.covers(0.5, 0.3, math.radians(95)) and not stats.covers(0.8, 0.3, math.radians(90))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from tests.slap_fakes import HashEmbedder, train_tiny_open_fridge

    folder, demos = train_tiny_open_fridge(tmp_path_factory.mktemp("slap-approach"))
    return folder, demos, HashEmbedder


def test_the_checkpoint_carries_the_statistics(tiny_run):
    folder, demos, embedder = tiny_run
    policy = SlapPolicy(folder, embedder=embedder())
    st = policy.approach.skills["open_fridge"]
    # the synthetic cabinet front stands 0.7-0.9 m ahead of the base, facing it, the handle within 0.2 m
    assert 0.68 < st.distance < 0.92 and abs(st.lateral) < 0.22 and abs(math.degrees(st.heading)) < 3.0
    assert st.demos + st.failed == policy.relative.meta["train_demos"] == 3
    assert policy.approach.face == FaceConfig()
    # a checkpoint from before the approach step loads without statistics
    for kind in ("interaction", "relative_action"):
        path = folder / kind / "config.json"
        record = json.loads(path.read_text())
        record["meta"].pop("approach")
        path.write_text(json.dumps(record))
    old = SlapPolicy(folder, embedder=embedder())
    assert old.approach is None and old.skills == policy.skills


# ---- SlapSkill's approach decision, the robot faked -------------------------------------------


class _Policy:
    """Predicts p_I at the handle of the synthetic scene the fake observation holds."""

    skills = {"open_fridge": 3}
    instructions = {"open_fridge": ["open the fridge"]}

    def __init__(self, stats: StartPoseStats | None) -> None:
        self.approach = ApproachTable(FaceConfig(), {"open_fridge": stats} if stats else {})
        self.point = None

    def predict(self, cloud, instruction, proprio, skill=None, num_keyframes=None, seed=0):
        p = np.asarray(self.point, np.float32)
        return SlapPrediction(p, p[None], np.zeros(1, np.float32), p[None] + np.zeros((3, 3), np.float32),
                              np.tile([1.0, 0, 0, 0], (3, 1)).astype(np.float32), np.zeros(3, np.float32))


class _Stop(Exception):
    pass


@pytest.fixture
def fake_robot(monkeypatch):
    """A robot standing 0.8 m before a face (normal -x in its frame), odometry pose ``state["pose"]``;
    drive_to teleports it (unless told to fail) and records the goals."""
    demo = _plane_demo(0.8, 0.1, 0.0, seed=5)
    state = {"pose": (1.0, 2.0, 0.0), "goals": [], "drive_error": None, "observed": 0, "p_shift": []}

    def observe(ctx, target, scan=None, update_map=False):
        state["observed"] += 1
        x, y, yaw = state["pose"]
        # the world face stays put: at x = 1.8 (odometry) with the handle at y = 2.1; express it in the base frame
        c, s = math.cos(yaw), math.sin(yaw)
        world = demo.cloud.xyz + np.array([1.0, 2.0, 0.0])
        local = np.c_[c * (world[:, 0] - x) + s * (world[:, 1] - y), -s * (world[:, 0] - x) + c * (world[:, 1] - y),
                      world[:, 2]]
        hw = demo.interaction_point + np.array([1.0, 2.0, 0.0])
        if state["p_shift"]:  # pi_I misses along the face on this view
            hw = hw + np.array([0.0, state["p_shift"].pop(0), 0.0])
        policy.point = [c * (hw[0] - x) + s * (hw[1] - y), -s * (hw[0] - x) + c * (hw[1] - y), hw[2]]
        cloud = _cloud(local, np.ones(len(local)))
        return SlapObservation(cloud, cloud, state["pose"], np.zeros(8, np.float32))

    def drive(ctx, goal, config=None, queries=()):
        state["goals"].append(goal)
        if state["drive_error"]:
            raise SkillFailure(*state["drive_error"])
        state["pose"] = goal

    def execute(*args, **kw):
        raise _Stop

    monkeypatch.setattr(skill_module, "observe_for_slap", observe)
    monkeypatch.setattr(skill_module, "drive_to", drive)
    monkeypatch.setattr(skill_module, "stow_arm", lambda ctx, holding=False: None)
    monkeypatch.setattr(skill_module, "look_around", lambda ctx, queries: 0)
    monkeypatch.setattr(skill_module, "arm_obstacles", lambda *a, **k: np.zeros((0, 3)))
    monkeypatch.setattr(skill_module, "execute_keyframes", execute)

    class Planner:  # the map: free everywhere but where state["blocked"] says
        def valid(self, x, y, yaw):
            return not state["blocked"](x, y, yaw)

    monkeypatch.setattr(skill_module, "base_planner", lambda ctx, config, here=None: Planner())
    state["blocked"] = lambda x, y, yaw: False
    policy = _Policy(None)
    state["policy"] = policy
    return state


def _ctx():
    from skills.base import ExecutionState

    world_model = type("WM", (), {"grid": lambda self, pose=None: None})()
    return type("Ctx", (), {"state": ExecutionState(), "robot": None, "ik": None, "arm": None,
                            "world_model": world_model})()


def test_the_skill_drives_to_the_demo_like_pose_then_predicts_again(fake_robot):
    # demos stood 0.5 m out, 0.3 m along t (here (0, -1)), turned +90 deg from facing it (the arm at it)
    stats = StartPoseStats(0.5, 0.3, math.radians(90), (0.45, 0.55), (0.25, 0.35), (-0.1, 0.1), 8)
    fake_robot["policy"].approach = ApproachTable(FaceConfig(), {"open_fridge": stats})
    skill = SlapSkill("open_object", fake_robot["policy"])
    with pytest.raises(_Stop):
        skill._body(_ctx(), "fridge")
    # the face: origin (1.8, 2.1) in odometry, outward normal -x, tangent (0, -1)
    assert len(fake_robot["goals"]) == 1
    assert fake_robot["goals"][0] == pytest.approx((1.3, 1.8, math.pi / 2), abs=0.01)
    assert fake_robot["observed"] == 2
    # the prediction acted on is the second scan's; the first is kept (p_I in the start's base frame)
    assert skill.start_prediction.interaction_point == pytest.approx([0.75, 0.1, 0.8], abs=1e-5)
    assert skill.last_prediction.interaction_point == pytest.approx([0.3, -0.45, 0.8], abs=0.01)  # on the arm side
    # from there it stays
    fake_robot["goals"].clear()
    with pytest.raises(_Stop):
        skill._body(_ctx(), "fridge")
    assert fake_robot["goals"] == []
    # and with the approach off it never drives
    fake_robot["pose"] = (1.0, 2.0, 0.0)
    with pytest.raises(_Stop):
        SlapSkill("open_object", fake_robot["policy"], approach=False)._body(_ctx(), "fridge")
    assert fake_robot["goals"] == []


def test_a_pose_within_the_demos_range_is_kept(fake_robot):
    # the robot already stands 0.8 m out, facing the face: within the demos' ranges
    stats = StartPoseStats(0.6, 0.0, 0.0, (0.5, 0.85), (-0.15, 0.15), (-0.2, 0.2), 8)
    fake_robot["policy"].approach = ApproachTable(FaceConfig(), {"open_fridge": stats})
    with pytest.raises(_Stop):
        SlapSkill("open_object", fake_robot["policy"])._body(_ctx(), "fridge")
    assert fake_robot["goals"] == []
    with pytest.raises(_Stop):
        SlapSkill("open_object", fake_robot["policy"], accept_demo_range=False)._body(_ctx(), "fridge")
    assert fake_robot["goals"][0] == pytest.approx((1.2, 2.1, 0.0), abs=0.01)


def test_approach_failures_are_reported(fake_robot):
    stats = StartPoseStats(0.5, 0.3, math.radians(90), (0.45, 0.55), (0.25, 0.35), (-0.1, 0.1), 8)
    fake_robot["policy"].approach = ApproachTable(FaceConfig(), {"open_fridge": stats})
    fake_robot["drive_error"] = (FailureKind.UNREACHABLE, "no path")
    skill = SlapSkill("open_object", fake_robot["policy"])
    with pytest.raises(SkillFailure, match="unreachable: no path \\(the approach pose\\)") as failure:
        skill._body(_ctx(), "fridge")
    assert failure.value.details["skill"] == "open_fridge" and len(fake_robot["goals"]) == 2  # re-tried once
    assert failure.value.kind == FailureKind.UNREACHABLE
    fake_robot["drive_error"] = None
    fake_robot["policy"].approach = ApproachTable(FaceConfig(radius=0.02), {"open_fridge": stats})
    # no face to fit (too few mask points near p_I): act from where it stands, without driving
    with pytest.raises(_Stop):
        skill._body(_ctx(), "fridge")
    assert len(fake_robot["goals"]) == 2
    # no statistics for the skill: act from where it stands, and say so
    fake_robot["policy"].approach = None
    with pytest.raises(_Stop):
        skill._body(_ctx(), "fridge")
    assert len(fake_robot["goals"]) == 2


@pytest.mark.parametrize("drives", [1, 2])
def test_a_second_drive_corrects_a_goal_from_a_poor_first_view(fake_robot, drives):
    stats = StartPoseStats(0.5, 0.3, math.radians(90), (0.45, 0.55), (0.25, 0.35), (-0.1, 0.1), 8)
    fake_robot["policy"].approach = ApproachTable(FaceConfig(), {"open_fridge": stats})
    fake_robot["p_shift"] = [0.3]  # the first p_I lies 0.3 m off along the face, later ones are right
    with pytest.raises(_Stop):
        SlapSkill("open_object", fake_robot["policy"], approach_drives=drives)._body(_ctx(), "fridge")
    goals = fake_robot["goals"]
    assert len(goals) == drives and goals[0] == pytest.approx((1.3, 2.1, math.pi / 2), abs=0.01)
    if drives == 2:
        assert goals[1] == pytest.approx((1.3, 1.8, math.pi / 2), abs=0.01)


def test_a_blocked_median_pose_gives_way_to_a_free_demo_like_one(fake_robot):
    stats = StartPoseStats(0.5, 0.3, math.radians(90), (0.4, 0.6), (0.2, 0.4), (-0.2, 0.2), 8)
    fake_robot["policy"].approach = ApproachTable(FaceConfig(), {"open_fridge": stats})
    fake_robot["blocked"] = lambda x, y, yaw: x > 1.25  # the median goal (1.3, 1.8) is too close to the face
    with pytest.raises(_Stop):
        SlapSkill("open_object", fake_robot["policy"])._body(_ctx(), "fridge")
    x, y, yaw = fake_robot["goals"][0]
    assert x <= 1.25 and x == pytest.approx(1.25, abs=0.03)  # the nearest free distance from the face (0.55 m)
    assert y == pytest.approx(1.8, abs=0.01) and yaw == pytest.approx(math.pi / 2, abs=0.01)
