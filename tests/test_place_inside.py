"""place_in uses a receptacle's inner levels, never its top, and brings the object in under
what is above them."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from skills.heuristic.pick_config import PickConfig
from skills.heuristic.place import PlaceOnSkill
from skills.heuristic.place_in import INNER_CLEARANCE, TILTED_RAISE, PlaceInSkill
from skills.heuristic.ways_in import pre_grasp
from skills.motion.arm import ArmMotion, Payload
from skills.motion.ik import StretchIK
from worlds.kinematics import JointState, StretchKinematics


def _plane(x, y, z, step=0.01):
    xs, ys = np.meshgrid(np.arange(*x, step), np.arange(*y, step), indexing="ij")
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])


def _cabinet(with_floor: bool = True) -> np.ndarray:
    """A 0.4 x 0.6 m cabinet seen through its open door: its top at 0.86 m, its inner floor at
    0.45 m, and the open door standing beside it (x < 0)."""
    parts = [_plane((0.0, 0.4), (0.0, 0.6), 0.86)]
    if with_floor:
        parts.append(_plane((0.02, 0.38), (0.02, 0.58), 0.45))
    zs, ys = np.meshgrid(np.arange(0.05, 0.86, 0.01), np.arange(-0.6, 0.0, 0.01), indexing="ij")
    parts.append(np.column_stack([np.full(zs.size, -0.3), ys.ravel(), zs.ravel()]))  # the door, open
    return np.concatenate(parts)


def test_place_in_takes_the_inner_floor_and_place_on_the_top():
    points = _cabinet()
    on = PlaceOnSkill()._level_spots(points, points)
    inside = PlaceInSkill()._level_spots(points, points)
    assert on is not None and abs(on[1] - 0.86) < 0.01, "on the cabinet: its top"
    assert inside is not None and abs(inside[1] - 0.45) < 0.01, "in the cabinet: its floor"
    spots = inside[0]
    assert np.all((spots[:, 0] > 0.0) & (spots[:, 0] < 0.4) & (spots[:, 1] > 0.0) & (spots[:, 1] < 0.6))


def test_with_no_inner_level_in_view_there_is_no_spot_inside():
    points = _cabinet(with_floor=False)
    assert PlaceOnSkill()._level_spots(points, points) is not None
    assert PlaceInSkill()._level_spots(points, points) is None, "the top is not inside, the door beside it no roof"


def test_the_receptacle_above_the_level_is_an_obstacle_and_the_object_comes_in_under_it():
    points = _cabinet()
    structure = PlaceInSkill()._structure(points, 0.45)
    assert len(structure) and structure[:, 2].min() > 0.45 + INNER_CLEARANCE, "not the floor it is set on"
    assert np.any(np.abs(structure[:, 2] - 0.86) < 0.02), "the top over it"
    assert len(PlaceOnSkill()._structure(points, 0.86)) == 0

    # A downward gripper over a spot, and a ceiling 5.5 cm above its highest sphere: the usual
    # 10 cm approach (and 7 cm) would strike it, 4.5 cm passes under.
    kin = StretchKinematics()
    target = JointState((0.0, 0.0, 0.0), 0.6, 0.4, 0.0, -1.57, 0.0, 0.0, 0.0, 0.0)
    start = replace(target, lift=0.645, arm=0.05)
    arm = ArmMotion(SimpleNamespace(proprioception=lambda: SimpleNamespace(joints=start)), kinematics=kin)
    centres, radii = arm.spheres(target)
    top = float(np.max(centres[:, 2] + radii))
    grasp = kin.frame_pose(target, "link_grasp_center")[:3, 3]
    xs, ys = np.meshgrid(np.arange(grasp[0] - 0.25, grasp[0] + 0.25, 0.02),
                         np.arange(grasp[1] - 0.2, grasp[1] + 0.1, 0.02))
    ceiling = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, top + 0.055)])
    payload = Payload(0.03, 0.0)
    ctx = SimpleNamespace(robot=arm.robot, arm=arm)
    height, above = PlaceInSkill()._approach_pose(ctx, target, ceiling, payload)
    assert height == 0.045 and above.lift == 0.645 and above.arm == target.arm
    tall = pre_grasp(target, PickConfig())
    assert arm.first_clear_order(start, replace(tall, lift=target.lift + 0.1), ceiling, payload) is None
    assert PlaceOnSkill()._approach_pose(ctx, target, ceiling, payload) is None
    fallback = PlaceOnSkill()._lowered(ctx, grasp, target, ceiling, payload)
    assert fallback[1][0] == 0.1 and not fallback[2], "on a surface: the 10 cm approach, whose move reports it blocked"

    # 2 cm over the downward arm's top no approach is clear: the gripper turns toward level
    # (pointing along the arm) and the object comes in under the ceiling.
    low = ceiling - np.array([0.0, 0.0, 0.035])
    start = replace(target, lift=0.5, arm=0.05)
    arm = ArmMotion(SimpleNamespace(proprioception=lambda: SimpleNamespace(joints=start)), kinematics=kin)
    ctx = SimpleNamespace(robot=arm.robot, arm=arm, ik=StretchIK(kinematics=kin))
    inside = PlaceInSkill()
    assert inside._approach_pose(ctx, target, low, payload) is None
    tilted, (height, above), turned = inside._lowered(ctx, grasp, target, low, payload)
    assert turned and tilted.wrist_pitch > -1.2, "pointing out along the arm, not down"
    assert arm.first_clear_order(start, above, low, payload) is not None
    reached = kin.frame_pose(tilted, "link_grasp_center")[:3, 3]
    assert reached == pytest.approx(grasp + [0.0, 0.0, TILTED_RAISE], abs=0.01)


def test_the_roof_over_a_spot_inside_comes_from_the_map():
    """Where the held object hides part of a cabinet's top from the look, the map's tops stand in:
    occupied cells near the spots, higher than the level by more than INNER_CLEARANCE."""
    from skills.heuristic.place_in import ROOF_RADIUS
    from skills.world_model import WorldModel

    model = WorldModel(detector=None)
    occ = model.occupancy

    def mark(x, y, top):
        ix, iy, _ = occ.cells(np.array([[x, y]]))
        occ.log_odds[ix[0], iy[0]] = 2.0
        occ.top[ix[0], iy[0]] = top

    mark(1.025, 2.025, 0.86)   # the cabinet's top over the spot
    mark(1.125, 2.025, 0.86)   # and 10 cm along
    mark(1.025, 2.125, 0.50)   # the shelf's own edge: not above the level
    mark(1.025, 2.025 + ROOF_RADIUS + 0.1, 2.0)  # a wall beyond the radius
    roof = PlaceInSkill._roof(SimpleNamespace(world_model=model), np.array([[1.02, 2.02]]), 0.48)
    assert len(roof) == 4, "two cells, two layers each"
    assert set(np.round(roof[:, 2], 3)) == {0.86, 0.84}
    assert np.all(np.abs(roof[:, 1] - 2.025) < 1e-6)
