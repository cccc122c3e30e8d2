"""The pour, wipe and hand-over experts' geometry (worlds.experts.pour, .wipe, .handover) and how
learned calls of their verbs are named and masked. Their physical episodes are in
test_experts.py's slow set."""

import math

import numpy as np
import pytest

from agent.demo_collection import setup_rng
from agent.slap_eval import call_argument
from skills.slap.skill import SlapSkill, mask_target, skill_candidates
from worlds import make
from worlds.experts.base import set_object
from worlds.experts.handover import HandOver
from worlds.experts.pour import CUP, TIPPED_CLEARANCE, UPRIGHT_CLEARANCE, PourIntoBowl, _cup_points, refill_cup
from worlds.experts.wipe import WipeTable
from worlds.joint_limits import WRIST_YAW_RANGE
from worlds.kinematics import GRASP_FRAME, JointState
from worlds.reach import kinematics as _kinematics
from worlds.success import candies_in


def _held_down() -> JointState:
    return JointState((0.0, 0.0, 0.0), 0.7, 0.05, 0.0, -math.pi / 2, 0.0, 0.2, 0.0, 0.0)


def test_pour_keyframes_bring_the_tipped_mouth_over_the_aim_above_the_rim():
    kin = _kinematics()
    joints = _held_down()
    # The cup's base hangs 4.5 cm below the grasp centre along the gripper's axis, upright.
    grasp = kin.frame_pose(joints, GRASP_FRAME)
    cup_world = np.eye(4)
    cup_world[:3, 3] = grasp[:3, 3] - [0.0, 0.0, 0.045]
    cup_in_grasp = np.linalg.inv(grasp) @ cup_world
    cup = _cup_points(0.04, 0.09)
    aim, rim = np.array([0.02, -0.55]), 0.80
    reaches = PourIntoBowl._reaches(kin, cup, cup_in_grasp, aim, rim, 1.9, 0.0, joints)
    assert len(reaches) == 5 and reaches[0] == reaches[-1]
    rims, mouth = cup
    for k, reach in enumerate(reaches):
        T = kin.frame_pose(reach.state(), GRASP_FRAME) @ cup_in_grasp
        points = rims @ T[:3, :3].T + T[:3, 3]
        lowest = points[:, 2].min()
        if k in (1, 2, 3):
            mouth_at = T[:3, :3] @ mouth + T[:3, 3]
            assert np.linalg.norm(mouth_at[:2] - aim) < 0.005, k
            assert lowest == pytest.approx(rim + TIPPED_CLEARANCE, abs=0.002), k
            # Tipped past level: the mouth is below the cup's bottom.
            bottom = T[:3, 3]
            assert mouth_at[2] < bottom[2] or k == 1
        else:
            assert lowest == pytest.approx(rim + UPRIGHT_CLEARANCE, abs=0.002)
    # The pitch rises monotonically to the full tip and comes back upright at the end.
    pitches = [r.pitch for r in reaches]
    assert pitches[0] == pytest.approx(-math.pi / 2) and pitches[1] < pitches[2] <= pitches[3]


def test_pour_keyframes_out_of_reach_raise():
    kin = _kinematics()
    joints = _held_down()
    grasp = kin.frame_pose(joints, GRASP_FRAME)
    cup_in_grasp = np.linalg.inv(grasp) @ np.eye(4)
    with pytest.raises(RuntimeError, match="out of reach"):
        PourIntoBowl._reaches(kin, _cup_points(0.04, 0.09), cup_in_grasp, np.array([0.0, -1.5]), 0.8, 1.9, 0.0,
                              joints)


def test_wipe_turns_the_sponge_long_side_along_the_arm():
    kin = _kinematics()
    for held_yaw, tool_yaw in ((0.0, 0.0), (0.3, 1.1), (-1.0, 2.5)):
        joints = JointState((0.0, 0.0, 0.0), 0.7, 0.2, held_yaw, -math.pi / 2, 0.0, 0.2, 0.0, 0.0)
        tool = np.eye(4)
        c, s = math.cos(tool_yaw), math.sin(tool_yaw)
        tool[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        grasp = kin.frame_pose(joints, GRASP_FRAME)
        yaw = WipeTable._wrist_yaw(kin, joints, np.linalg.inv(grasp) @ tool)
        long_in_grasp = grasp[:3, :3].T @ tool[:3, 0]
        turned = kin.frame_pose(JointState((0.0, 0.0, 0.0), 0.7, 0.2, yaw, -math.pi / 2, 0.0, 0.2, 0.0, 0.0),
                                GRASP_FRAME)
        assert abs((turned[:3, :3] @ long_in_grasp)[1]) > 0.99
        # Of the two aligned yaws half a turn apart, the one away from the wrist's limits: in a
        # 5.75 rad range the better of the two keeps at least (5.75 - pi) / 2 = 1.3 rad.
        assert min(yaw - WRIST_YAW_RANGE[0], WRIST_YAW_RANGE[1] - yaw) > 1.2, yaw


def test_refilled_cup_holds_every_candy():
    world = make(seed=0, split="seen", render_gripper_camera=False)
    try:
        truth = world.ground_truth()
        start = truth.object_position(CUP)
        set_object(world, CUP, (start[0], start[1], start[2] + 0.002), 0.7)
        world.step(duration=0.3)
        for name in truth.object_names(role="candy"):
            set_object(world, name, (start[0] + 0.3, start[1], start[2] + 0.3))
        world.step(duration=0.2)
        assert not candies_in(truth, CUP, 0.1)
        refill_cup(world, np.random.default_rng(0))
        assert candies_in(truth, CUP, 1.0)
    finally:
        world.close()


def test_hand_over_runs_the_generic_skill_masking_the_person():
    assert skill_candidates("hand_over", "lemon") == ["hand_over_lemon", "hand_over"]
    assert skill_candidates("hand_over", "cup of candies")[-1] == "hand_over"
    assert mask_target("hand_over", "lemon") == "human" and mask_target("wipe", "table") == "table"
    assert skill_candidates("wipe", "coffee table") == ["wipe_coffee_table", "wipe_table"]

    class Trained:
        skills = {"hand_over": 4, "wipe_table": 6, "pour_into_bowl": 5}
        instructions: dict = {}

    assert call_argument(SlapSkill("hand_over", Trained()), "hand_over", "human", "lemon") == "lemon"
    assert call_argument(SlapSkill("wipe", Trained()), "wipe_table", "table", "sponge") == "table"
    assert call_argument(SlapSkill("pour_into", Trained()), "pour_into_bowl", "bowl", CUP) == "bowl"


def test_hand_over_setup_finds_what_already_lies_in_the_hand():
    # Seen seed 8: the apartment puts the sponge (a target) on the person's palm. The set-up looks
    # before physics has run, when contacts are unknown, so it must find the sponge by position;
    # left there, the lemon lands on the sponge and the hand-over fails its success check.
    world = make(seed=8, split="seen", render_gripper_camera=False)
    try:
        setup = HandOver().setup(world, setup_rng("hand_over", 8))
    finally:
        world.close()
    assert setup["in_hand"] == ["sponge"]
