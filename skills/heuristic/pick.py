"""pick_up(X) and take_from_human(X): a top-down grasp of X, then lift and check the fingers hold it.

X is located by looking at where goto left it and detecting it; its mask and
depth give the grasp (`skills.heuristic.grasping`). The arm approaches from
above along a collision-checked motion, descends, closes and lifts; the grasp
is believed to have worked when the fingers stop short of closing (something is
between them). The world's success check judges it in evaluations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from perception.pointcloud import deproject, voxelize
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.heuristic.common import find_in_view, stow_arm
from skills.heuristic.grasping import GraspConfig, GraspPlan, plan_top_down, solve_downward
from skills.motion.base_planner import BasePath, BasePlanner
from skills.motion.follower import FollowerConfig, PathFollower
from skills.motion.ik import IKConfig
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand
from worlds.kinematics import JointState

# Base adjustments before a grasp are small and must be precise.
FINE_FOLLOWER = FollowerConfig(max_linear=0.1, max_angular=0.4, position_tolerance=0.008,
                               heading_tolerance=math.radians(0.6))
# First try to reach without moving the base; then allow small corrections.
FIXED_BASE_IK = IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0)
PICK_IK = IKConfig(base_forward_limit=0.15, base_yaw_limit=0.35)


def reach_down(ctx: SkillContext, position: np.ndarray, closing: np.ndarray) -> JointState:
    """A joint state with the gripper pointing down at ``position``, the base moved there if it
    must be (as little as possible); raises SkillFailure when neither works."""
    joints = ctx.robot.proprioception().joints
    fixed = solve_downward(ctx.ik, position, closing, joints, FIXED_BASE_IK)
    if fixed.success:
        return fixed.state
    moved = solve_downward(ctx.ik, position, closing, joints, PICK_IK)
    if not moved.success:
        raise SkillFailure(f"unreachable: no arm pose reaches there ({moved.reason})")
    move_base_to(ctx, moved.state.base)
    return moved.state


@dataclass(frozen=True)
class PickConfig:
    """grasp: grasp geometry; lift: how far (m) to raise after closing; held_width: least finger gap
    (m) that means something is held; obstacle_voxel: resolution (m) of the collision cloud.
    The approach keeps clear of everything seen, the object included; only the final move onto
    the grasp (straight down, or straight along the arm) goes unchecked."""

    grasp: GraspConfig = GraspConfig()
    lift: float = 0.15
    held_width: float = 0.004
    obstacle_voxel: float = 0.02

    def __post_init__(self) -> None:
        if self.lift <= 0 or self.held_width < 0:
            raise ValueError("lift must be > 0 and held_width >= 0")


def locate(ctx: SkillContext, name: str):
    """Look at the object's believed position; return (its points, the scene's other points)."""
    guess = ctx.state.target_position if ctx.state.target == name else None
    if guess is None:
        mapped = ctx.world_model.best_instance(name, np.array(ctx.robot.proprioception().base_pose[:2]))
        if mapped is None:
            raise SkillFailure(f"not found: {name!r} has not been seen; goto it first")
        guess = mapped.position
    obs, near = find_in_view(ctx, name, guess)
    if not near:
        raise SkillFailure(f"not found: {name!r} is not visible from here")
    best = min(near, key=lambda d: float(np.linalg.norm(d.centroid - guess)))
    obj = deproject(obs.head, mask=best.mask, max_range=3.0).xyz.astype(float)
    scene = deproject(obs.head, mask=~best.mask, max_range=2.5)
    scene_xyz = voxelize(scene, PickConfig().obstacle_voxel, backend="numpy").xyz.astype(float)
    own = ctx.world_model.occupancy.self_mask(scene_xyz, obs.proprio.joints)
    return obj, scene_xyz[~own]


def move_base_to(ctx: SkillContext, pose: tuple[float, float, float]) -> None:
    """A short base adjustment (drive along the heading, then turn), checked on the map."""
    here = ctx.robot.proprioception().base_pose
    if math.hypot(pose[0] - here[0], pose[1] - here[1]) < 0.01 and abs(
            (pose[2] - here[2] + math.pi) % (2 * math.pi) - math.pi) < math.radians(1):
        return
    planner = BasePlanner(ctx.world_model.grid(here))
    heading = planner.body_heading(here[0], here[1], here[2], pose[0], pose[1])
    waypoints = (here, (pose[0], pose[1], heading), pose)
    problem = planner.executable(waypoints)
    if problem is not None:
        raise SkillFailure(f"unreachable: the base cannot shift into position ({problem})")
    result = PathFollower(ctx.robot, FINE_FOLLOWER).follow(BasePath(waypoints))
    if not result.reached:
        raise SkillFailure(f"blocked: base adjustment failed ({result.reason})")


def grasp_from_above(ctx: SkillContext, name: str, points: np.ndarray, obstacles: np.ndarray,
                     config: PickConfig) -> dict:
    """Approach, descend, close and lift; raises SkillFailure with a reason on any failure."""
    joints = ctx.robot.proprioception().joints
    heading = np.array([math.cos(joints.base[2]), math.sin(joints.base[2])])
    grasp: GraspPlan = plan_top_down(points, np.array(joints.base[:2]), config.grasp, round_closing=heading)
    target = reach_down(ctx, grasp.position, grasp.closing)
    approach = ctx.arm.move_to(pre_grasp(target, config), np.concatenate([obstacles, points]), gripper=GRIPPER_OPEN)
    if not approach.success:
        raise SkillFailure(f"unreachable: {approach.reason}")
    descend = ctx.arm.move_to(target, None, gripper=GRIPPER_OPEN)
    if not descend.success:
        raise SkillFailure(f"blocked: could not descend to the grasp ({descend.reason})")
    ctx.robot.step(RobotCommand(gripper=GRIPPER_CLOSED), duration=1.5)
    width = ctx.robot.proprioception().gripper_width
    lifted = replace(ctx.robot.proprioception().joints, lift=min(1.1, target.lift + config.lift))
    ctx.arm.move_to(lifted, None, gripper=GRIPPER_CLOSED)
    width = ctx.robot.proprioception().gripper_width
    if width < config.held_width:
        ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.0)
        raise SkillFailure("grasp missed: the fingers closed on nothing")
    ctx.state.held = name
    ctx.state.held_drop = float(grasp.position[2] - grasp.bottom)
    return {"grasp": [float(v) for v in grasp.position], "rim": grasp.rim, "finger_gap": width}


LIFT_TOP = 1.09


def pre_grasp(target: JointState, config: PickConfig) -> JointState:
    """Where the gripper waits before the final move: above the grasp if the lift reaches that
    high, else level with it and pulled back along the arm (near the lift's top, e.g. on a
    kitchen counter, there is no room above)."""
    # The lift moves the gripper straight up, so "above" is the grasp with the lift raised.
    if target.lift + config.grasp.approach_height <= LIFT_TOP:
        return replace(target, lift=target.lift + config.grasp.approach_height)
    return replace(target, arm=max(0.0, target.arm - config.grasp.approach_height))


class PickUpSkill:
    verb = "pick_up"

    def __init__(self, config: PickConfig | None = None) -> None:
        self.config = config or PickConfig()

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._run(ctx, argument))

    def _run(self, ctx: SkillContext, name: str) -> dict:
        if ctx.state.held is not None:
            raise SkillFailure(f"hands full: already holding {ctx.state.held!r}")
        points, obstacles = locate(ctx, name)
        details = grasp_from_above(ctx, name, points, obstacles, self.config)
        stow_arm(ctx, holding=True)
        return details


class TakeFromHumanSkill(PickUpSkill):
    """The same top-down grasp, of an object resting in the person's open hand."""

    verb = "take_from_human"
