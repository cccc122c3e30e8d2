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
from skills.heuristic.common import look_at, stow_arm
from skills.heuristic.grasping import GraspConfig, GraspPlan, plan_top_down, solve_downward
from skills.motion.base_planner import BasePath, BasePlanner
from skills.motion.follower import PathFollower
from skills.motion.ik import IKConfig
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand
from worlds.kinematics import JointState

# Small base corrections only: the standoff already put the object in reach.
PICK_IK = IKConfig(base_forward_limit=0.15, base_yaw_limit=0.35)


@dataclass(frozen=True)
class PickConfig:
    """grasp: grasp geometry; lift: how far (m) to raise after closing; held_width: least finger gap
    (m) that means something is held; obstacle_voxel: resolution (m) of the collision cloud."""

    grasp: GraspConfig = GraspConfig()
    lift: float = 0.15
    held_width: float = 0.004
    obstacle_voxel: float = 0.02
    object_clearance: float = 0.07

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
    for attempt in range(3):
        obs, detections = look_at(ctx, guess + np.array([0.0, 0.0, -0.05 * attempt]), [name])
        with_depth = [d for d in detections if d.centroid is not None]
        if with_depth:
            best = min(with_depth, key=lambda d: float(np.linalg.norm(d.centroid - guess)))
            if np.linalg.norm(best.centroid[:2] - guess[:2]) < 0.5:
                break
    else:
        raise SkillFailure(f"not found: {name!r} is not visible from here")
    obj = deproject(obs.head, mask=best.mask, max_range=3.0).xyz.astype(float)
    scene = deproject(obs.head, mask=~best.mask, max_range=2.5)
    scene_xyz = voxelize(scene, 0.02, backend="numpy").xyz.astype(float)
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
    result = PathFollower(ctx.robot).follow(BasePath(waypoints))
    if not result.reached:
        raise SkillFailure(f"blocked: base adjustment failed ({result.reason})")


def grasp_from_above(ctx: SkillContext, name: str, points: np.ndarray, obstacles: np.ndarray,
                     config: PickConfig) -> dict:
    """Approach, descend, close and lift; raises SkillFailure with a reason on any failure."""
    joints = ctx.robot.proprioception().joints
    heading = np.array([math.cos(joints.base[2]), math.sin(joints.base[2])])
    grasp: GraspPlan = plan_top_down(points, np.array(joints.base[:2]), config.grasp, round_closing=heading)
    solution = solve_downward(ctx.ik, grasp.position, grasp.closing, joints, PICK_IK)
    if not solution.success:
        raise SkillFailure(f"unreachable: no arm pose reaches the grasp ({solution.reason})")
    target: JointState = solution.state
    move_base_to(ctx, target.base)
    near = np.linalg.norm(obstacles[:, :2] - grasp.position[:2], axis=1) > config.object_clearance
    approach = ctx.arm.move_to(pre_grasp(ctx, target, config), obstacles[near], gripper=GRIPPER_OPEN)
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


def pre_grasp(ctx: SkillContext, target: JointState, config: PickConfig) -> JointState:
    """Where the gripper waits before the final move: above the grasp if the lift reaches that
    high, else level with it and pulled back along the arm (near the lift's top, e.g. on a
    kitchen counter, there is no room above)."""
    pose = ctx.ik.forward(target)
    pose[2, 3] += config.grasp.approach_height
    above = ctx.ik.solve(pose, target)
    if above.success and abs(above.state.base[2] - target.base[2]) < 1e-3:
        return above.state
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
