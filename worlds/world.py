"""The world: a seeded apartment with a Stretch in it, stepped by controller commands.

    world = make(seed=3, split="unseen")
    obs = world.reset()
    world.step(RobotCommand(base_linear=0.3), duration=1.0)
    obs = world.observe()

Skills and policies use `step` and `observe` only. `ground_truth()` is for
success checks, scripted experts and the detector's sensor model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from worlds.apartment.generator import SPLITS, ApartmentInfo, SplitRanges
from worlds.control import JOINT_NAMES, ControlLimits, JointController, RobotCommand, base_world_velocity
from worlds.geometry import wrap_angle
from worlds.ground_truth import GroundTruth
from worlds.kinematics import GRIPPER_OPTICAL_FRAME, HEAD_OPTICAL_FRAME, JointState, StretchKinematics
from worlds.observation import CameraImage, Observation, Proprioception, frozen_array
from worlds.scene import Scene, build_scene
from worlds.scene_index import SceneIndex
from worlds.sensors import CameraRenderer
from worlds.stretch import (
    ARM_SEGMENTS,
    FINGERTIP_BODIES,
    FINGERTIP_THICKNESS,
    GRIPPER_CAMERA,
    HEAD_CAMERA,
    StretchConfig,
)
from worlds.wiping import WipeTracker

START_POSES = ("stow", "home")
# Speeds beyond these mean the physics blew up: m/s for sliding and free-body translation,
# rad/s for rotation (a rolling 8 mm candy at 0.5 m/s already spins at 60 rad/s).
MAX_SPEED = 50.0
MAX_SPIN = 1000.0
BASE_HOLD_GAIN = 10.0


@dataclass(frozen=True)
class WorldConfig:
    """How a world is made and run.

    Fields:
        seed: non-negative integer; the same seed and split give the same world.
        split: "seen" (training ranges, seen distractors) or "unseen" (outside them, unseen distractors).
        control_dt: seconds of physics per `step` call when no duration is given.
        start_pose: robot pose at reset, "stow" (arm in, for driving) or "home".
        render_gripper_camera: also render the D405-like gripper camera in `observe`.
        robot, limits, ranges: the robot model, controller limits and split ranges.
    """

    seed: int = 0
    split: str = "seen"
    control_dt: float = 0.05
    start_pose: str = "stow"
    render_gripper_camera: bool = True
    robot: StretchConfig = field(default_factory=StretchConfig)
    limits: ControlLimits = field(default_factory=ControlLimits)
    ranges: SplitRanges = field(default_factory=SplitRanges)

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.split not in SPLITS:
            raise ValueError(f"unknown split {self.split!r}; accepted: {', '.join(SPLITS)}")
        if self.start_pose not in START_POSES:
            raise ValueError(f"unknown start_pose {self.start_pose!r}; accepted: {', '.join(START_POSES)}")
        if not 0.002 <= self.control_dt <= 1.0:
            raise ValueError(f"control_dt must be in [0.002, 1] s, got {self.control_dt}")


@dataclass(frozen=True)
class StepResult:
    """What happened during one `step`: sim time after it, robot-furniture collisions seen
    (count of physics steps with one), and a fault message if physics failed (the episode is over)."""

    time: float
    collision_steps: int
    fault: str | None = None


class PhysicsFault(RuntimeError):
    """The simulation became invalid (NaN or exploding velocities); reset the world."""


class World:
    """A Stretch in a procedurally generated apartment."""

    def __init__(self, config: WorldConfig, scene: Scene | None = None) -> None:
        """Build the seeded apartment, or run a prebuilt ``scene`` (e.g. a test bench)."""
        self.config = config
        self.scene: Scene = scene or build_scene(config.seed, config.split, config.robot, config.ranges)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self._index = SceneIndex(self.scene)
        self._truth = GroundTruth(self._index, self.data)
        self._wiping = WipeTracker(self.model, self._index)
        self._kinematics = StretchKinematics()
        self._renderers: dict[str, CameraRenderer] = {}
        self._act = self.scene.actuators
        self._joint_qpos = {name: self.model.jnt_qposadr[self.model.joint(name).id] for name in (
            "base_x", "base_y", "base_yaw", "joint_lift", "joint_wrist_yaw", "joint_wrist_pitch",
            "joint_wrist_roll", "joint_gripper_finger_left", "joint_head_pan", "joint_head_tilt", *ARM_SEGMENTS)}
        self._fingertip_pads = [next(g for g in range(self.model.ngeom)
                                     if self.model.geom_bodyid[g] == self.model.body(b).id
                                     and self.model.geom_contype[g]) for b in FINGERTIP_BODIES]
        self._joint_act = np.array([getattr(self._act, name) for name in JOINT_NAMES])
        ranges = self.model.actuator_ctrlrange[self._joint_act]
        self._controller = JointController(config.limits, ranges[:, 0].copy(), ranges[:, 1].copy())
        self._base_adr = np.array([self._joint_qpos[j] for j in ("base_x", "base_y", "base_yaw")])
        self._base_hold: np.ndarray | None = None
        self._base_act = np.array([self._act.base_x, self._act.base_y, self._act.base_yaw])
        self._fault: str | None = None
        self._spin_dof = _rotational_dofs(self.model)
        self.collision_steps = 0
        self.reset()

    # ---- episode -------------------------------------------------------------------------------
    @property
    def apartment(self) -> ApartmentInfo:
        return self.scene.apartment

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def fault(self) -> str | None:
        """Why the physics failed, or None while the simulation is valid."""
        return self._fault

    def reset(self) -> Observation:
        """Back to the seeded start: robot at its start pose, everything where the seed put it."""
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, self.config.start_pose)
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        self._wiping.reset(self.data)
        mujoco.mj_forward(self.model, self.data)
        self._controller.hold(self.data.ctrl[self._joint_act])
        self._fault = None
        self._base_hold = None
        self.collision_steps = 0
        return self.observe()

    def place_robot(self, x: float, y: float, yaw: float) -> None:
        """Put the base at a pose (an evaluation or test set-up, not a robot action): the
        stand-still hold restarts there."""
        for joint, value in (("base_x", x), ("base_y", y), ("base_yaw", yaw)):
            self.data.qpos[self._joint_qpos[joint]] = value
            self.data.qvel[self.model.jnt_dofadr[self.model.joint(joint).id]] = 0.0
        self._base_hold = None
        mujoco.mj_forward(self.model, self.data)

    def step(self, command: RobotCommand | None = None, duration: float | None = None) -> StepResult:
        """Apply a command and simulate ``duration`` seconds (default ``control_dt``).

        A physics failure ends the episode: the result carries the reason and later calls
        raise `PhysicsFault` until `reset`. (MuJoCo flags a diverging step and resets the state
        itself; the flag and the velocities are checked once per call.)
        """
        if self._fault is not None:
            raise PhysicsFault(f"world must be reset after a physics fault: {self._fault}")
        if command is not None:
            self._controller.command(command)
        duration = self.config.control_dt if duration is None else duration
        if not 0.0 < duration <= 60.0:
            raise ValueError(f"duration must be in (0, 60] s, got {duration}")
        dt = self.model.opt.timestep
        collisions = 0
        for _ in range(max(1, round(duration / dt))):
            self._apply_controls(dt)
            mujoco.mj_step(self.model, self.data)
            if self.data.ncon and self._robot_hits_furniture():
                collisions += 1
            self._wiping.update(self.data)
        fault = self._check_physics()
        if fault is not None:
            self._fault = fault
            self._controller.hold(self._controller.setpoint)
        self.collision_steps += collisions
        return StepResult(self.time, collisions, self._fault)

    def _apply_controls(self, dt: float) -> None:
        c = self._controller
        c.advance(dt)
        self.data.ctrl[self._joint_act] = c.setpoint
        pose = self.data.qpos[self._base_adr]
        if c.base_velocity.any() or c.base_goal.any():
            self._base_hold = None
            self.data.ctrl[self._base_act] = base_world_velocity(float(c.base_velocity[0]),
                                                                 float(c.base_velocity[1]), float(pose[2]))
            return
        # Standing still: the wheels hold the base where it stopped. Without this, the reaction to a
        # fast arm motion would nudge the velocity-servoed planar base by centimetres.
        if self._base_hold is None:
            self._base_hold = pose.copy()
        error = self._base_hold - pose
        error[2] = wrap_angle(error[2])
        self.data.ctrl[self._base_act] = np.minimum(np.maximum(BASE_HOLD_GAIN * error, -0.05), 0.05)

    def _robot_hits_furniture(self) -> bool:
        geoms = self.data.contact.geom[: self.data.ncon]
        rg, fg = self._index.robot_geom, self._index.static_furniture_geom
        return bool(np.any((rg[geoms[:, 0]] & fg[geoms[:, 1]]) | (rg[geoms[:, 1]] & fg[geoms[:, 0]])))

    def _check_physics(self) -> str | None:
        bad_qacc = self.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number
        if bad_qacc > 0:
            return "physics diverged (MuJoCo reported bad accelerations and reset the state)"
        if not np.all(np.isfinite(self.data.qvel)):
            return "physics diverged (non-finite velocities)"
        speed = np.abs(self.data.qvel)
        if np.any(speed[~self._spin_dof] > MAX_SPEED):
            return f"physics diverged (a body moved faster than {MAX_SPEED} m/s)"
        if np.any(speed[self._spin_dof] > MAX_SPIN):
            return f"physics diverged (a body spun faster than {MAX_SPIN} rad/s)"
        return None

    # ---- sensing -------------------------------------------------------------------------------
    def joint_state(self) -> JointState:
        q = self.data.qpos
        j = self._joint_qpos
        return JointState(
            base=(float(q[j["base_x"]]), float(q[j["base_y"]]), float(wrap_angle(q[j["base_yaw"]]))),
            lift=float(q[j["joint_lift"]]), arm=float(sum(q[j[s]] for s in ARM_SEGMENTS)),
            wrist_yaw=float(q[j["joint_wrist_yaw"]]), wrist_pitch=float(q[j["joint_wrist_pitch"]]),
            wrist_roll=float(q[j["joint_wrist_roll"]]), gripper=float(q[j["joint_gripper_finger_left"]]),
            head_pan=float(q[j["joint_head_pan"]]), head_tilt=float(q[j["joint_head_tilt"]]))

    def gripper_width(self) -> float:
        """Gap between the fingertip pads (m), from the finger encoders through the robot model."""
        a, b = (self.data.geom_xpos[g] for g in self._fingertip_pads)
        return max(0.0, float(np.linalg.norm(a - b)) - FINGERTIP_THICKNESS)

    def proprioception(self) -> Proprioception:
        """Odometry and joint encoders only: cheap enough to read every control step."""
        return Proprioception(self.joint_state(), self.gripper_width(), self.time)

    def observe(self, gripper_camera: bool | None = None) -> Observation:
        """Render the cameras and read proprioception. Camera poses come from pinocchio FK."""
        proprio = self.proprioception()
        state = proprio.joints
        want_gripper = self.config.render_gripper_camera if gripper_camera is None else gripper_camera
        frames = (HEAD_OPTICAL_FRAME, GRIPPER_OPTICAL_FRAME) if want_gripper else (HEAD_OPTICAL_FRAME,)
        poses = self._kinematics.frame_poses(state, frames)
        head = self._image(HEAD_CAMERA, self.config.robot.head_camera, poses[HEAD_OPTICAL_FRAME])
        grip = (self._image(GRIPPER_CAMERA, self.config.robot.gripper_camera, poses[GRIPPER_OPTICAL_FRAME])
                if want_gripper else None)
        return Observation(head, grip, proprio)

    def _image(self, camera: str, spec, pose: np.ndarray) -> CameraImage:
        if camera not in self._renderers:
            self._renderers[camera] = CameraRenderer(self.model, camera, spec, self._index.geom_instance)
        rgb, depth, seg = self._renderers[camera].render(self.data)
        return CameraImage(camera, frozen_array(rgb), frozen_array(depth, np.float32), frozen_array(seg, np.int32),
                           frozen_array(spec.intrinsics()), frozen_array(pose))

    def ground_truth(self) -> GroundTruth:
        """The simulator's state, by name: for success checks, scripted experts and sensor models only."""
        return self._truth

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _rotational_dofs(model: mujoco.MjModel) -> np.ndarray:
    """Which velocity entries are rotations: hinge and ball joints, and a free joint's last three."""
    spin = np.zeros(model.nv, dtype=bool)
    for j in range(model.njnt):
        kind, adr = model.jnt_type[j], model.jnt_dofadr[j]
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            spin[adr + 3:adr + 6] = True
        elif kind == mujoco.mjtJoint.mjJNT_BALL:
            spin[adr:adr + 3] = True
        elif kind == mujoco.mjtJoint.mjJNT_HINGE:
            spin[adr] = True
    return spin


def make(seed: int = 0, split: str = "seen", **overrides) -> World:
    """A world for ``seed`` and ``split`` ("seen" or "unseen"); other `WorldConfig` fields by keyword."""
    return World(WorldConfig(seed=seed, split=split, **overrides))
