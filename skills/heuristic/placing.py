"""What putting a held object down shares (place_on, place_in, hand_over, pour, wipe): checks that
it is still held, where the fingers close, the approach's obstacles, the pose it waits at before
it is lowered, and letting it go and withdrawing.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from perception.pointcloud import PointCloud, voxelize
from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.heuristic.grasp_geometry import GraspConfig
from skills.heuristic.pick_config import PickConfig
from skills.heuristic.ways_in import pre_grasp
from skills.looking import NEAR_FLOOR_POSES, observe_views
from skills.stowing import stow_arm
from worlds.control import GRIPPER_OPEN, RobotCommand
from worlds.joint_limits import LIFT_RANGE
from worlds.kinematics import JointState


def finger_closing(ctx: SkillContext) -> np.ndarray:
    """The horizontal direction the fingers close along now (unit, odometry frame)."""
    frames = ctx.ik.kin.frame_poses(ctx.robot.proprioception().joints,
                                    ("link_gripper_fingertip_left", "link_gripper_fingertip_right"))
    axis = frames["link_gripper_fingertip_left"][:2, 3] - frames["link_gripper_fingertip_right"][:2, 3]
    return axis / max(np.linalg.norm(axis), 1e-9)


def check_holding(ctx: SkillContext) -> None:
    """Fail before placing when nothing is held, or what was held has slipped out."""
    if ctx.state.held is None:
        raise SkillFailure(FailureKind.NOT_HELD, "pick something up first")
    check_still_held(ctx, "before placing")


def check_still_held(ctx: SkillContext, when: str) -> None:
    """Fail (and forget the object) when the fingers have closed on nothing: the object was lost
    on the way, and what the plan does next must start from picking it up again. Wherever the
    map saw it before, it is not there now (it was in the gripper): those sightings are dropped,
    and the floor around the base is looked at, where it most likely fell, so that a new search
    starts from there."""
    width = ctx.robot.proprioception().gripper_width
    if width < PickConfig().held_width:
        lost = ctx.state.held
        ctx.state.held = None
        ctx.state.held_side = False
        if lost is not None:
            ctx.world_model.instances.retire(lost)
            observe_views(ctx, NEAR_FLOOR_POSES, [lost])
        raise SkillFailure(FailureKind.GRASP_LOST, f"the {lost} slipped out of the gripper {when} "
                           f"(finger gap {width * 1000:.0f} mm)")


def held_over(target: JointState, height: float) -> JointState:
    """Where the held object waits before it is lowered onto ``target``: ``height`` (m) above
    it (`ways_in.pre_grasp`: the lift raised, or along the arm where the lift has no room)."""
    return pre_grasp(target, PickConfig(grasp=GraspConfig(approach_height=height)))


def let_go(ctx: SkillContext, target: JointState, back_out: bool, rise: float, retract: bool) -> str | None:
    """Open the fingers at ``target`` and withdraw: first 12 cm back along the arm when
    ``back_out`` (the gripper points along it: held from the side or tilted, a straight rise
    would drag the object), then ``rise`` (m) up, then, when ``retract`` (inside a receptacle),
    out along the arm before the wrist folds, which would sweep its sides; then stowed.
    Returns what was held."""
    ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.2)
    held = ctx.state.held
    ctx.state.held, ctx.state.held_side = None, False
    if back_out:
        ctx.arm.move_to(replace(ctx.robot.proprioception().joints, arm=max(0.0, target.arm - 0.12)), None,
                        gripper=GRIPPER_OPEN)
    ctx.arm.move_to(replace(ctx.robot.proprioception().joints, lift=min(LIFT_RANGE[1], target.lift + rise)), None,
                    gripper=GRIPPER_OPEN)
    if retract:
        ctx.arm.move_to(replace(ctx.robot.proprioception().joints, arm=0.0), None, gripper=GRIPPER_OPEN)
    stow_arm(ctx)
    return held


def sparse_points(xyz: np.ndarray, voxel: float = 0.02) -> np.ndarray:
    """``xyz`` (odometry frame) de-duplicated on a ``voxel`` (m) grid: what the arm's collision
    check needs, at a fraction of the points."""
    if not len(xyz):
        return np.zeros((0, 3))
    return voxelize(PointCloud(xyz, np.zeros_like(xyz, dtype=np.uint8), "odom"), voxel,
                    backend="numpy").xyz.astype(float)


def approach_obstacles(ctx: SkillContext, scene: np.ndarray, spot: np.ndarray, top: float | None = None
                       ) -> np.ndarray:
    """The scene at 2 cm, without the robot's own points, the held object (a column around the
    grasp centre, from the object's bottom up) and the column above the spot, up to ``top`` (m)
    when given: what hangs over the spot higher than that is in the arm's way (traced: the
    column took out the front edge of a cabinet's top over the shelf spot, the detector's eroded
    mask had left it out of the cabinet's points, and the wrist struck it on the way in)."""
    sparse = sparse_points(scene)
    joints = ctx.robot.proprioception().joints
    own = ctx.world_model.occupancy.self_mask(sparse, joints)
    grasp = ctx.ik.forward(joints)[:3, 3]
    held = ((np.linalg.norm(sparse[:, :2] - grasp[:2], axis=1) < 0.08)
            & (sparse[:, 2] > grasp[2] - ctx.state.held_drop - 0.03) & (sparse[:, 2] < grasp[2] + 0.25))
    far = np.linalg.norm(sparse[:, :2] - spot[:2], axis=1) > 0.12
    if top is not None:
        far |= sparse[:, 2] > top
    return sparse[~own & ~held & far]
