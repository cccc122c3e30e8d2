"""A top-down grasp's final move against what stands beside the object, and the quarter-turned
grasp tried when it is blocked (skills.heuristic.ways_in, skills.heuristic.grasp_choice.plan_grasps)."""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from skills.heuristic.grasp_choice import plan_grasps
from skills.heuristic.grasp_geometry import GraspConfig, GraspPlan
from skills.heuristic.ways_in import FINGERTIP_SHORTFALL, descent_clear, descent_opening, final_move_clear
from skills.motion.arm import ArmMotion
from skills.motion.ik import StretchIK
from worlds.kinematics import JointState

# Base at the origin facing +x: the arm reaches along -y; the gripper points straight down.
TARGET = JointState((0.0, 0.0, 0.0), 0.8, 0.3, 0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0)
PRE = replace(TARGET, lift=TARGET.lift + 0.12)


def _setup(rim: bool = False):
    ik = StretchIK()
    arm = ArmMotion(robot=None, kinematics=ik.kin)
    centre = arm.spheres(TARGET)[0][0]
    grasp = GraspPlan(centre, np.array([1.0, 0.0]), centre[2] + 0.03, centre[2] - 0.01, rim, width=0.06)
    ctx = SimpleNamespace(ik=ik, arm=arm)
    opening = descent_opening(ctx, grasp, PRE, TARGET)
    centres, radii = arm.spheres(replace(TARGET, gripper=opening))
    return ctx, grasp, centres[1:3], radii[1]


def _column_outside(tip: np.ndarray, other_tip: np.ndarray, distance: float, bottom: float) -> np.ndarray:
    """Points ``distance`` (m) outward of a fingertip's sphere centre, from 2.5 cm above the
    object's bottom up: a forearm's end beside a sponge in a palm."""
    outward = (tip - other_tip) / np.linalg.norm(tip - other_tip)
    x, y, _ = tip + distance * outward
    return np.array([[x, y, z] for z in np.arange(bottom + 0.025, bottom + 0.07, 0.005)])


def test_nothing_beside_the_object_leaves_the_descent_clear():
    ctx, grasp, _, _ = _setup()
    support = np.array([[grasp.position[0] + dx, grasp.position[1] + dy, grasp.bottom]
                        for dx in (-0.1, 0.0, 0.1) for dy in (-0.1, 0.0, 0.1)])
    assert descent_clear(ctx, grasp, PRE, TARGET, support)


def test_what_the_fingertips_rubber_reaches_blocks_the_descent_the_bare_spheres_miss():
    ctx, grasp, (left, right), radius = _setup()
    # Beyond the fingertip's sphere but within its rubber tip (FINGERTIP_SHORTFALL more).
    between = radius + FINGERTIP_SHORTFALL / 2
    blocker = _column_outside(left, right, between, grasp.bottom)
    opening = descent_opening(ctx, grasp, PRE, TARGET)
    assert final_move_clear(ctx, PRE, TARGET, opening, blocker), "the bare spheres do not reach it"
    assert not descent_clear(ctx, grasp, PRE, TARGET, blocker)
    # Farther out than the rubber reaches: clear again.
    far = _column_outside(left, right, radius + FINGERTIP_SHORTFALL + 0.01, grasp.bottom)
    assert descent_clear(ctx, grasp, PRE, TARGET, far)


def test_what_stands_lower_than_two_centimetres_above_the_bottom_is_support_not_a_neighbour():
    ctx, grasp, (left, right), radius = _setup()
    low = _column_outside(left, right, radius, grasp.bottom - 0.01)
    low = low[low[:, 2] <= grasp.bottom + 0.02]
    assert len(low) > 0 and descent_clear(ctx, grasp, PRE, TARGET, low)


def test_a_rim_grasp_and_a_level_approach_are_not_checked():
    ctx, grasp, (left, right), radius = _setup(rim=True)
    blocker = _column_outside(left, right, radius, grasp.bottom)
    assert descent_clear(ctx, grasp, PRE, TARGET, blocker)
    ctx, grasp, (left, right), radius = _setup()
    level = replace(TARGET, arm=TARGET.arm - 0.12)
    assert not descent_clear(ctx, grasp, PRE, TARGET, blocker)
    assert descent_clear(ctx, grasp, level, TARGET, blocker)


def _sponge_points(length: float = 0.10, width: float = 0.066, height: float = 0.03) -> np.ndarray:
    """A box's top and sides as the camera sees them, its length along x, centred at (0.5, -0.6)."""
    xs, ys = np.meshgrid(np.arange(-length / 2, length / 2, 0.004), np.arange(-width / 2, width / 2, 0.004))
    top = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.8 + height)], 1)
    sides = [np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.8 + h)], 1)[
        (np.abs(xs.ravel()) > length / 2 - 0.005) | (np.abs(ys.ravel()) > width / 2 - 0.005)]
        for h in np.arange(0.0, height, 0.01)]
    return np.concatenate([top, *sides]) + np.array([0.5, -0.6, 0.0])


def _joints(yaw: float) -> JointState:
    return JointState((0.0, 0.0, yaw), 0.8, 0.3, 0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0)


def test_a_quarter_turned_grasp_follows_the_narrow_one_unless_across_the_arm_is_the_same():
    config = GraspConfig(tilted=False)
    points = _sponge_points()
    # Base heading 45 degrees off the sponge's length: across the arm is a third closing.
    plans = plan_grasps(points, _joints(math.pi / 4), config)
    narrow, quarter, across = plans[:3]
    assert abs(narrow.closing[1]) > 0.99, "across the 6.6 cm side first"
    assert abs(quarter.closing[0]) > 0.99 and quarter.turn_to is None
    assert 0.09 < quarter.width < 0.11
    assert abs(abs(across.closing @ np.array([1.0, 1.0]) / math.sqrt(2)) - 1.0) < 1e-6
    # Heading along the sponge's length: across the arm is the quarter turn, kept with its turn back.
    plans = plan_grasps(points, _joints(0.0), config)
    assert abs(plans[1].closing[0]) > 0.99 and plans[1].turn_to is not None
    assert len([p for p in plans if not p.side and abs(p.closing[0]) > 0.99]) == 1


def test_a_sponge_lying_across_a_palm_is_taken_from_the_hand():
    """take_from_human's unseen seed 105: the sponge lies across the person's palm, its narrow
    side along the hand, so fingers closing across it come down onto the forearm's end (the
    descent stopped 54 mm short); closing across its length, they clear it and it is taken."""
    from agent.skill_eval import SkillEvalConfig, run_episode

    record = run_episode(SkillEvalConfig(skill="take_from_human", split="unseen"), 105)
    assert record.valid and record.target == "sponge"
    assert record.success, record.reason


def test_a_round_object_gets_no_quarter_turned_grasp():
    """An apple's first closing is the base's heading, not a narrow side: turned a quarter it is
    the same grasp, and tried before the side grasp it changed what followed."""
    angles = np.linspace(0.0, 2 * math.pi, 60, endpoint=False)
    ring = [np.stack([0.5 + r * np.cos(angles), -0.6 + r * np.sin(angles), np.full(60, z)], 1)
            for z, r in ((0.80, 0.02), (0.815, 0.03), (0.83, 0.035), (0.845, 0.03), (0.86, 0.02))]
    plans = plan_grasps(np.concatenate(ring), _joints(math.pi / 4), GraspConfig(tilted=False))
    top_down = [p for p in plans if not p.side]
    assert all(abs(abs(float(p.closing @ top_down[0].closing)) - 1.0) < 1e-6 for p in top_down)


def test_the_fingertips_rubber_reaches_no_farther_than_its_allowance_beyond_the_spheres():
    """FINGERTIP_SHORTFALL is measured on the model: every corner of each fingertip's collision
    mesh lies within its sphere grown by it, and some corner needs most of it."""
    import mujoco

    from tests.test_pick_ways_in import _pose_arm
    from worlds import make

    world = make(seed=0, render_gripper_camera=False)
    m, d = world.model, world.data
    arm = ArmMotion(robot=None)
    worst = 0.0
    for side, index in (("left", 1), ("right", 2)):
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"link_gripper_fingertip_{side}")
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
                 and m.geom_contype[g] + m.geom_conaffinity[g] > 0]
        assert geoms, "the model has the fingertip's collision mesh"
        for yaw, pitch in ((0.0, -math.pi / 2), (1.5, -0.8), (3.0, 0.0)):
            state = JointState(world.joint_state().base, 0.8, 0.3, yaw, pitch, 0.0, 0.0, 0.0, 0.0)
            _pose_arm(m, d, state)
            centres, radii = arm.spheres(state)
            for g in geoms:
                adr, n = m.mesh_vertadr[m.geom_dataid[g]], m.mesh_vertnum[m.geom_dataid[g]]
                verts = d.geom_xpos[g] + m.mesh_vert[adr:adr + n] @ d.geom_xmat[g].reshape(3, 3).T
                worst = max(worst, float(np.max(np.linalg.norm(verts - centres[index], axis=1)) - radii[index]))
    world.close()
    assert FINGERTIP_SHORTFALL - 0.005 < worst <= FINGERTIP_SHORTFALL + 1e-3
