"""Demonstration collection: one episode of a scripted expert, as a function of (config, seed).

    result = collect_episode(CollectionConfig(skill="open_fridge"), seed=3)
    if result.demo is not None: DemoFile(path, "a").write(result.name, result.demo)

An episode builds the apartment for the seed, lets the skill's expert construct its start state
(a door ajar, a drawer open, the robot at a standoff in front of the receptacle; for place skills
the robot first grasps the object physically, top-down, from the floor beside it), takes SLAP's
head scan and turns it into a base-frame cloud carrying the detector's binary mask of the target
("semantic", with the detector's noise model), records the proprioception, then runs the expert's
keyframe plan through `skills.slap.execution` and keeps the demo only if the world's success
check passes after physics settles. No state is shared between episodes (docs/DESIGN.md), so episodes
can run in any order or in parallel.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from agent.fanout import Job, error_line
from perception.detector import DetectorConfig, SegmentationDetector
from perception.scan import HeadScanConfig
from perception.text import TextEncoder
from skills.failures import FailureKind, describe
from skills.heuristic.grasp_kinematics import solve_downward
from skills.motion.arm import LIFT_TOP, ArmMotion
from skills.motion.ik import IKConfig, StretchIK
from skills.slap.demos import Demo
from skills.slap.execution import ExecutionConfig, execute_keyframes
from skills.slap.skill import arm_obstacles, scan_for_slap
from worlds import make
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand
from worlds.experts import EXPERTS, expert_for
from worlds.experts.base import after_setup_grasp
from worlds.experts.feasibility import setup_rng
from worlds.kinematics import StretchKinematics
from worlds.stretch import StretchConfig
from worlds.success import object_held
from worlds.world import PhysicsFault


@dataclass(frozen=True)
class CollectionConfig:
    """One skill's demonstration episodes.

    Fields:
        skill: an expert's skill name (see `worlds.experts.EXPERTS`).
        split: "seen" (training) or "unseen".
        detector: the simulated detector (its noise model on by default, as at test time).
        scan: the head scan SLAP observes with.
        execution: how keyframes are connected.
        settle_seconds: physics time after the plan before the success check.
        obstacle_voxel: m; resolution of the collision cloud for the first arm motion.
        robot: the simulated robot (``StretchConfig(base_lateral_kv=0)``: the world before the
            wheels' sideways grip, in which the shipped baselines' demonstrations were collected).
    """

    skill: str
    split: str = "seen"
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    scan: HeadScanConfig = field(default_factory=HeadScanConfig)
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)
    settle_seconds: float = 1.5
    obstacle_voxel: float = 0.02
    robot: StretchConfig = field(default_factory=StretchConfig)

    def __post_init__(self) -> None:
        if self.skill not in EXPERTS:
            raise ValueError(f"unknown skill {self.skill!r}; accepted: {', '.join(EXPERTS)}")
        if self.split not in ("seen", "unseen"):
            raise ValueError(f"split must be 'seen' or 'unseen', got {self.split!r}")
        if self.settle_seconds < 0 or self.obstacle_voxel <= 0:
            raise ValueError("settle_seconds must be >= 0 and obstacle_voxel > 0")


@dataclass(frozen=True)
class EpisodeResult:
    """What one episode produced: success, why not, the demo (only on success) and timings."""

    skill: str
    seed: int
    success: bool
    reason: str
    demo: Demo | None
    sim_seconds: float
    wall_seconds: float
    details: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return episode_name(self.skill, self.seed)


@lru_cache(maxsize=1)
def _text_model() -> TextEncoder:
    """The detector's text model, loaded once per process; each episode takes a `fresh` cache."""
    return TextEncoder()


def episode_name(skill: str, seed: int) -> str:
    return f"{skill}/seed_{seed:05d}"


@dataclass(frozen=True)
class DemoEpisodes:
    """The `agent.fanout` runner of demonstration collection: a job is one seed; its record is
    the attempt's summary with the demo itself (None when the episode failed) under "demo"."""

    config: CollectionConfig

    def jobs(self, seeds) -> list[Job]:
        return [Job(episode_name(self.config.skill, s), (s,)) for s in seeds]

    def start(self) -> None:
        """Nothing to load ahead: the text model loads with the first episode."""

    def run(self, job: Job) -> dict:
        result = collect_episode(self.config, job.args[0])
        return self._record(job, result.success, result.reason, result.demo, result.wall_seconds,
                            result.sim_seconds)

    def failed(self, job: Job, error: str) -> dict:
        return self._record(job, False, describe(FailureKind.INTERNAL_ERROR, error_line(error)), None, 0.0, 0.0)

    def _record(self, job: Job, success: bool, reason: str, demo: Demo | None, wall: float, sim: float) -> dict:
        return {"key": job.key, "skill": self.config.skill, "seed": job.args[0], "split": self.config.split,
                "success": success, "reason": reason, "wall_seconds": round(wall, 2), "sim_seconds": round(sim, 2),
                "wheel_grip": self.config.robot.base_lateral_kv, "demo": demo}


def collect_episode(config: CollectionConfig, seed: int) -> EpisodeResult:
    """Run one demonstration episode (see the module docstring); never raises for a failed episode."""
    wall0 = time.perf_counter()
    expert = expert_for(config.skill)
    rng = setup_rng(config.skill, seed)
    world = make(seed=seed, split=config.split, render_gripper_camera=False, robot=config.robot)

    def done(success: bool, reason: str, demo: Demo | None = None, **details) -> EpisodeResult:
        world.close()
        return EpisodeResult(config.skill, seed, success, reason, demo, world.time,
                             time.perf_counter() - wall0, details)

    try:
        try:
            setup = expert.setup(world, rng)
        except RuntimeError as err:
            return done(False, f"setup: {err}")
        kin = StretchKinematics()
        ik = StretchIK(kinematics=kin)
        arm = ArmMotion(world, kinematics=kin)
        world.step(duration=0.5)
        if expert.holds is not None:
            problem = grasp_for_setup(world, ik, arm, expert.holds)
            if problem:
                return done(False, f"setup: {problem}")
            after_setup_grasp(expert, world, rng, setup)
        detector = SegmentationDetector.for_world(world, replace(config.detector, seed=seed), _text_model().fresh())
        seen = scan_for_slap(world, detector, expert.target, config.scan)
        cloud, proprio, joints = seen.cloud, seen.proprio, seen.joints
        try:
            plan = expert.plan(world, rng, setup)
        except RuntimeError as err:
            return done(False, f"plan: {err}")
        start = world.proprioception().base_pose
        obstacles = arm_obstacles(seen.odom_cloud, joints, plan.positions[0], start, config.obstacle_voxel)
        result = execute_keyframes(world, ik, arm, plan.positions, plan.quaternions, plan.gripper, start,
                                   obstacles, config.execution)
        if not result.success:
            return done(False, f"execution: {result.reason}", reached=result.reached)
        world.step(duration=max(config.settle_seconds, 0.01))
        if not expert.success(world):
            return done(False, "the success check failed after execution", **_state(world, expert, setup))
        instruction = expert.instructions[int(rng.integers(len(expert.instructions)))]
        meta = {**plan.meta, **_state(world, expert, setup), "standoff": list(start),
                "max_tracking_error": result.max_error}
        demo = Demo(config.skill, instruction, cloud, proprio, plan.interaction_point, plan.positions,
                    plan.quaternions, plan.gripper, seed=seed, split=config.split, meta=_jsonable(meta))
        return done(True, "", demo)
    except PhysicsFault as fault:
        return done(False, f"physics fault: {fault}")


def _state(world, expert, setup) -> dict:
    truth = world.ground_truth()
    name = setup.get("articulation")
    out = {}
    if name and name in truth.index.articulations:
        out["open_fraction"] = truth.open_fraction(name)
    if expert.holds is not None:
        out["object_position"] = [round(float(v), 4) for v in truth.object_position(expert.holds)]
        out["object_at_rest"] = bool(truth.at_rest(expert.holds))
    return out


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


SETUP_BACK = 0.35
SETUP_GRASP_DEPTH = 0.10
SETUP_REACH = 0.45


def grasp_for_setup(world, ik: StretchIK, arm: ArmMotion, name: str) -> str:
    """Set-up for place skills: the robot ends at its standoff holding ``name`` from above, as the
    heuristic pick leaves it. Done as a constructed start state: the robot backs off 35 cm from
    the standoff (away from the receptacle), ``name`` is stood on the floor 45 cm out on its arm
    side and grasped physically from above, 10 cm below its top (at its middle if it is shorter than
    20 cm), and lifted; then robot and object are moved together,
    rigidly, to the standoff. Drawers are shut during the grasp and reopened after it. Returns a
    problem description, or ''."""
    from worlds.experts.base import furniture_rects, set_joint, set_object, wall_rects
    from worlds.moving_standoff import BASE_RADIUS
    from worlds.planar import rect_distance

    truth = world.ground_truth()
    # Open drawers would hang over the floor where the object is grasped: shut them meanwhile.
    slides = {a.joint: truth.joint_position(a.name) for a in truth.index.articulations.values() if a.kind == "slide"}
    for joint in slides:
        set_joint(world, joint, 0.0)
    sx, sy, yaw = world.proprioception().base_pose
    out = np.array([math.sin(yaw), -math.cos(yaw)])
    bx, by = np.array([sx, sy]) - SETUP_BACK * out
    rects = np.concatenate([furniture_rects(world), wall_rects(world)])
    if rect_distance(np.array([[bx, by]]), rects)[0] < BASE_RADIUS:
        bx, by = sx, sy
    world.place_robot(float(bx), float(by), yaw)
    spot = np.array([bx, by]) + SETUP_REACH * out
    set_object(world, name, (float(spot[0]), float(spot[1]), 0.002), yaw)
    world.step(duration=0.5)
    height = truth.object(name).height
    pos = truth.object_position(name)
    # Well below the top (10 cm, at most half the height, the middle of a lemon or an apple): the
    # fridge shelf is near the top of the lift's range, so a tall object held by its top could not
    # be lowered onto it.
    grasp = np.array([pos[0], pos[1], pos[2] + height - min(SETUP_GRASP_DEPTH, 0.5 * height)])
    c, s = math.cos(yaw), math.sin(yaw)
    result = solve_downward(ik, grasp, np.array([c, s]), world.joint_state(),
                            IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0))
    if not result.success:
        return f"cannot reach the {name} on the floor ({result.reason})"
    target = result.state
    # Up first, turn the wrist high above everything, reach out, then down: near the floor the
    # wrist would otherwise sweep into the robot's own base.
    high = replace(world.joint_state(), lift=0.95)
    turned = replace(high, wrist_yaw=target.wrist_yaw, wrist_pitch=target.wrist_pitch, wrist_roll=target.wrist_roll)
    reach = replace(turned, arm=target.arm)
    above = replace(target, lift=min(LIFT_TOP, target.lift + 0.15))
    for step, goal in (("raise the lift", high), ("turn the wrist", turned), ("reach out", reach),
                       ("move above the object", above), ("descend to the object", target)):
        if not arm.move_to(goal, None, gripper=GRIPPER_OPEN).success:
            return f"could not {step} for the setup grasp"
    world.step(RobotCommand(gripper=GRIPPER_CLOSED), duration=1.5)
    arm.move_to(replace(world.joint_state(), lift=min(1.05, target.lift + 0.5)), None, gripper=GRIPPER_CLOSED)
    arm.move_to(replace(world.joint_state(), arm=0.05), None, gripper=GRIPPER_CLOSED)
    world.step(duration=0.5)
    if not object_held(truth, name):
        return f"the setup grasp of the {name} failed"
    # Carry robot and object rigidly to the standoff (a set-up move, before the episode).
    shift = np.array([sx - bx, sy - by])
    body = truth.object_pose(name)
    quat = np.zeros(4)
    import mujoco

    mujoco.mju_mat2Quat(quat, body[:3, :3].reshape(-1))
    world.place_robot(sx, sy, yaw)
    _set_pose(world, name, body[:3, 3] + np.r_[shift, 0.0], quat)
    for joint, value in slides.items():
        set_joint(world, joint, value)
    world.step(RobotCommand(gripper=GRIPPER_CLOSED), duration=0.5)
    if not object_held(truth, name):
        return f"the {name} slipped when the setup moved the robot to its standoff"
    return ""


def _set_pose(world, name: str, position: np.ndarray, quat: np.ndarray) -> None:
    import mujoco

    m, d = world.model, world.data
    body = m.body(world.ground_truth().object(name).body).id
    adr, dof = m.jnt_qposadr[m.body_jntadr[body]], m.jnt_dofadr[m.body_jntadr[body]]
    d.qpos[adr:adr + 3] = position
    d.qpos[adr + 3:adr + 7] = quat
    d.qvel[dof:dof + 6] = 0.0
    mujoco.mj_forward(m, d)
