"""The ways in to a grasp under what stands above it, and the map's furniture tops in the arm's
collision cloud (skills.heuristic.pick; the pick_up evaluation's unseen seeds 108 and 122)."""

import math

import mujoco
import numpy as np
import pytest

from perception.maps import OccupancyConfig, OccupancyMap
from skills.heuristic.pick_config import PickConfig
from skills.heuristic.ways_in import (
    LOWER_APPROACH,
    SHALLOW_RISE,
    back_along_axis,
    lower_pre_grasps,
    pre_grasp,
    side_pre_grasps,
)
from skills.motion.arm import ArmMotion
from worlds import make
from worlds.kinematics import JointState

# A downward grasp on a shelf level (seed 108's apple): the lift at 0.578 m.
DOWN = JointState((0.0, 0.0, 0.0), 0.578, 0.444, 0.0, -1.57, 0.0, 0.0, 0.0, 0.0)


def test_a_downward_grasp_also_waits_lower_but_never_below_what_it_needs():
    first = pre_grasp(DOWN, PickConfig())
    assert first.lift == pytest.approx(0.578 + 0.12)
    lower = lower_pre_grasps(DOWN, first, needed=0.065)
    assert [p.lift for p in lower] == pytest.approx([0.578 + LOWER_APPROACH, 0.578 + 0.065])
    assert all(p.arm == DOWN.arm and p.wrist_pitch == DOWN.wrist_pitch for p in lower), "straight above"
    # An object taller than the lower approach leaves only the least height it needs.
    assert [p.lift for p in lower_pre_grasps(DOWN, first, needed=0.1)] == pytest.approx([0.678])
    # A pre-grasp already level with the grasp (no room above, e.g. a kitchen counter) has nothing lower.
    level = pre_grasp(DOWN, PickConfig(), needed=0.2)
    assert level.lift < 0.9 and lower_pre_grasps(DOWN, level, needed=0.2) == []


def test_a_tilted_side_grasp_also_waits_as_far_back_but_only_a_little_higher():
    target = JointState((0.0, 0.0, 0.0), 0.506, 0.443, 0.0, -0.7, 0.0, 0.0, 0.0, 0.0)
    full, shallow = side_pre_grasps(target, PickConfig(), tilt=0.7)
    # Back 12 cm along an axis 0.7 rad below level: 12 cos 0.7 = 9.18 cm along the arm, 12 sin 0.7 = 7.73 cm up.
    assert full.arm == pytest.approx(0.443 - 0.12 * math.cos(0.7))
    assert full.lift == pytest.approx(0.506 + 0.12 * math.sin(0.7))
    assert shallow.arm == pytest.approx(full.arm) and shallow.lift == pytest.approx(0.506 + SHALLOW_RISE)
    level = replace_pitch(target, 0.0)
    assert side_pre_grasps(level, PickConfig(), tilt=0.0) == [back_along_axis(level, 0.12, 0.0)], "a level one: one"


def replace_pitch(state: JointState, pitch: float) -> JointState:
    return JointState(state.base, state.lift, state.arm, state.wrist_yaw, pitch, state.wrist_roll,
                      state.gripper, state.head_pan, state.head_tilt)


def test_the_map_gives_each_occupied_cell_its_top_and_a_point_a_slab_below():
    occ = OccupancyMap(OccupancyConfig(bounds=(0.0, 0.0, 4.0, 4.0)))
    ix, iy = occ.cells(np.array([[1.02, 1.02], [1.52, 1.02], [3.52, 3.52]]))[:2]
    occ.log_odds[ix, iy] = 1.0
    occ.top[ix, iy] = [0.92, 0.75, 0.92]
    occ.top[occ.cells(np.array([[1.02, 1.52]]))[:2]] = 0.5  # seen once, not occupied: left out
    points = occ.top_points(np.array([1.0, 1.0]), radius=1.0, depth=0.04)
    assert len(points) == 4, "two occupied cells within 1 m, two points each"
    by_cell = {(round(x, 3), round(y, 3)): sorted(p[2] for p in points if (p[0], p[1]) == (x, y))
               for x, y in {(p[0], p[1]) for p in points}}
    assert by_cell == {(1.025, 1.025): pytest.approx([0.88, 0.92]), (1.525, 1.025): pytest.approx([0.71, 0.75])}


def _pose_arm(m: mujoco.MjModel, d: mujoco.MjData, state: JointState) -> None:
    """Put the model's lift, arm (four equal segments) and wrist at ``state`` (kinematics only)."""
    values = {"joint_lift": state.lift, "joint_wrist_yaw": state.wrist_yaw, "joint_wrist_pitch": state.wrist_pitch,
              "joint_wrist_roll": state.wrist_roll, **{f"joint_arm_l{k}": state.arm / 4 for k in range(4)}}
    for name, value in values.items():
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    mujoco.mj_forward(m, d)


def test_the_arm_spheres_cover_the_bracket_under_the_wrist():
    world = make(seed=0, render_gripper_camera=False)
    m, d = world.model, world.data
    arm = ArmMotion(robot=None)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link_wrist_yaw_bottom")
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
             and m.geom_contype[g] + m.geom_conaffinity[g] > 0]
    assert geoms, "the model has the bracket's collision mesh"
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(5):
        state = JointState(world.joint_state().base, float(rng.uniform(0.3, 1.0)), float(rng.uniform(0.0, 0.5)),
                           float(rng.uniform(-1.5, 3.0)), float(rng.uniform(-1.5, 0.0)), 0.0, 0.0, 0.0, 0.0)
        _pose_arm(m, d, state)
        centres, radii = arm.spheres(state)
        for g in geoms:
            adr, n = m.mesh_vertadr[m.geom_dataid[g]], m.mesh_vertnum[m.geom_dataid[g]]
            verts = d.geom_xpos[g] + m.mesh_vert[adr:adr + n] @ d.geom_xmat[g].reshape(3, 3).T
            gap = np.min(np.linalg.norm(verts[:, None] - centres[None], axis=2) - radii[None], axis=1)
            worst = max(worst, float(gap.max()))
    world.close()
    # The corners of its 8 x 5.5 x 5.3 cm box stick out of the two 3.5 cm spheres by under 1.5 cm
    # (before they were added, by 2.5 cm beyond the wrist's other spheres).
    assert worst < 0.015


def test_only_the_unseen_furniture_tops_near_the_base_join_the_collision_cloud():
    from types import SimpleNamespace

    from skills.heuristic.locating import MAPPED_TOPS_RADIUS, mapped_tops

    occ = OccupancyMap(OccupancyConfig(bounds=(0.0, 0.0, 4.0, 4.0)))
    # The base at (1, 1) facing +x (the arm reaches toward -y). Occupied, 0.9 m tops: a counter edge
    # 0.3 m to the arm's side (out of view), one the camera sees now, one beyond the radius, the object's.
    cells = np.array([[1.02, 0.72], [1.22, 0.72], [1.02, 1.0 - MAPPED_TOPS_RADIUS - 0.1], [0.82, 0.72]])
    ix, iy = occ.cells(cells)[:2]
    occ.log_odds[ix, iy] = 1.0
    occ.top[ix, iy] = 0.9
    ctx = SimpleNamespace(world_model=SimpleNamespace(occupancy=occ))
    joints = JointState((1.0, 1.0, 0.0), 0.5, 0.0, 3.0, -0.5, 0.0, 0.0, 0.0, 0.0)
    scene = np.array([[1.21, 0.71, 0.9]])
    obj = np.array([[0.82, 0.73, 0.95], [0.83, 0.71, 0.93]])
    tops = mapped_tops(ctx, obj, scene, joints)
    assert len(tops) == 2 and np.allclose(tops[:, :2], [1.025, 0.725]), "only the unseen edge beside the base"
    assert sorted(tops[:, 2]) == pytest.approx([0.86, 0.9])


class _Held:
    """A robot stand-in that reports fixed joints, and an arm that checks with the real spheres
    and records where it is sent."""

    def __init__(self, joints: JointState) -> None:
        self.joints = joints
        self.sent: list[JointState] = []
        self.motion = ArmMotion(robot=None)

    def proprioception(self):
        from types import SimpleNamespace
        return SimpleNamespace(joints=self.joints)

    def first_clear_order(self, start, goal, obstacles, payload=None):
        return self.motion.first_clear_order(start, goal, obstacles, payload)

    def move_to(self, goal, obstacles=None, gripper=None, payload=None):
        self.sent.append(goal)


def _board(z: float) -> np.ndarray:
    """A shelf board's underside at height z over the arm's side (the arm reaches toward -y), 2 cm points."""
    x, y = np.meshgrid(np.arange(-0.4, 0.4, 0.02), np.arange(-0.9, -0.35, 0.02))
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])


def test_the_lift_after_a_grasp_stops_short_of_a_board_above_and_the_arm_comes_in_under_it():
    from types import SimpleNamespace

    from skills.heuristic.lifting import LIFT_FRACTIONS, in_from_under, lift_clear

    # A tilted side grasp on a shelf level (seed 108): lift 0.507, arm 0.28; the arm's tube rides
    # 0.195 m above the lift with a 4 cm radius, so a board at 0.79 leaves about 5 cm to rise.
    grasped = JointState((0.0, 0.0, 0.0), 0.507, 0.28, 0.0, -0.7, 0.0, 0.0, 0.0, 0.0)
    held = _Held(grasped)
    ctx = SimpleNamespace(robot=held, arm=held)
    assert lift_clear(ctx, grasped, np.zeros((0, 3)), 0.15).lift == pytest.approx(0.657), "nothing above: all of it"
    under = lift_clear(ctx, grasped, _board(0.79), 0.15)
    assert under.lift == pytest.approx(0.507 + LIFT_FRACTIONS[2] * 0.15), "a quarter of it fits under the board"
    held.joints = under
    in_from_under(ctx, _board(0.79))
    assert len(held.sent) == 1 and held.sent[0].arm == 0.0 and held.sent[0].lift == pytest.approx(under.lift)
    held.sent.clear()
    in_from_under(ctx, np.zeros((0, 3)))
    assert held.sent == [], "nothing above: the stow raises it first"


def test_the_held_objects_own_leftover_points_are_not_in_the_way_of_its_lift():
    from skills.heuristic.lifting import OWN_MARGIN, away_from

    points = np.array([
        [1.00, 2.03, 0.95],   # the cup's rim, 3 cm from the grasp centre: its own
        [1.00, 2.03, 1.20],   # above the cup's top: kept
        [1.10, 2.00, 0.95],   # a neighbour 10 cm away: kept
        [1.00, 2.00, 0.85],   # the counter under it, below its bottom: kept
    ])
    kept = away_from(points, np.array([1.0, 2.0, 0.96]), radius=0.04, bottom=0.9, top=1.0)
    assert kept.tolist() == points[1:].tolist()
    wider = away_from(points, np.array([1.0, 2.0, 0.96]), 0.1 - OWN_MARGIN + 0.001, 0.9, 1.0)
    assert len(wider) == 2, "wider: the neighbour too"
