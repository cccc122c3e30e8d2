"""A side grasp's final move: the finger opening that clears the object's neighbours (skills.heuristic.pick)."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from skills.heuristic.grasp_geometry import GraspPlan
from skills.heuristic.ways_in import side_opening
from skills.motion.arm import ArmMotion
from skills.motion.ik import StretchIK
from worlds.control import GRIPPER_OPEN
from worlds.kinematics import JointState

# Base at the origin facing +x: the arm reaches along -y, the level gripper points along it.
TARGET = JointState((0.0, 0.0, 0.0), 0.8, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
PRE = replace(TARGET, arm=0.2)


def _setup():
    ik = StretchIK()
    arm = ArmMotion(robot=None, kinematics=ik.kin)
    centre = arm.spheres(TARGET)[0][0]
    grasp = GraspPlan(centre, np.array([1.0, 0.0]), centre[2] + 0.1, centre[2] - 0.08, False, True, 0.06)
    return SimpleNamespace(ik=ik, arm=arm), grasp, centre


def _column(x: float, y: float, z0: float) -> np.ndarray:
    return np.array([[x, y, z] for z in np.arange(z0, z0 + 0.12, 0.01)])


def test_nothing_beside_the_object_lets_the_fingers_open_wide():
    ctx, grasp, centre = _setup()
    offsets = [(dx, dy) for dx in (-0.1, 0, 0.1) for dy in (-0.1, 0, 0.1)]
    support = np.array([[centre[0] + dx, centre[1] + dy, grasp.bottom] for dx, dy in offsets])
    # The object's near face, left among the scene points by an eroded mask: in the gripper's way
    # if it were an obstacle, but within the object's width of its axis.
    rim = _column(centre[0], centre[1] + 0.03, grasp.bottom + 0.03)
    assert side_opening(ctx, grasp, PRE, TARGET, np.concatenate([support, rim])) == GRIPPER_OPEN


def test_a_neighbour_where_a_wide_finger_passes_narrows_the_opening():
    ctx, grasp, centre = _setup()
    # 8 cm from the object's axis, across the arm: inside the wide-open fingers' sweep (pads about
    # 9 cm out), outside fingers opened 3-5 cm wider than the 6 cm object.
    neighbour = _column(centre[0] + 0.085, centre[1] + 0.03, grasp.bottom + 0.03)
    opening = side_opening(ctx, grasp, PRE, TARGET, neighbour)
    assert opening is not None and opening < GRIPPER_OPEN


def test_a_neighbour_in_the_fingers_path_leaves_no_opening():
    ctx, grasp, centre = _setup()
    # On the approach's axis, 6 cm before the object's: the gripper itself runs into it.
    blocker = _column(centre[0], centre[1] + 0.06, grasp.bottom + 0.03)
    assert side_opening(ctx, grasp, PRE, TARGET, blocker) is None
