"""Build the Hello Robot Stretch 3 MuJoCo model from Hello Robot's own SE3 URDF.

Nothing here is copied from another robot description: we read the URDF that
ships in the ``hello-robot-stretch-urdf`` package and turn it into an
``mujoco.MjSpec`` with our own actuators, equalities, cameras and contact
settings.

Base: a planar base (slide x, slide y, hinge yaw) driven by velocity actuators,
not wheel torques. Why: the SLAP skills and the navigation stack only need the
base to follow (v, omega) commands faithfully, and a planar base does so
exactly and 3-4x faster to simulate than a free-floating base on wheel
contacts (which needs ramped torques and closed-loop yaw to behave). The
controller keeps the motion differential-drive (no sideways velocity, see
``worlds.control``), and the base's collision box stays active against walls,
furniture and objects with a bounded actuator force, so it stops at obstacles
rather than passing through them: base motion is collision-true.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

from worlds import contacts
from worlds.joint_limits import ARM_RANGE, LIFT_RANGE
from worlds.meshes import simplified_mesh

URDF_NAME = "stretch_description_SE3_eoa_wrist_dw3_tool_sg3.urdf"

# Joints the controllers command, in a fixed order (the proprioception order).
ARM_SEGMENTS = ("joint_arm_l3", "joint_arm_l2", "joint_arm_l1", "joint_arm_l0")
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
HEAD_CAMERA = "head_camera"
GRIPPER_CAMERA = "gripper_camera"
# s; physics step (implicitfast).
TIMESTEP = 0.002
GRASP_SITE = "grasp_center"
FINGERTIP_BODIES = ("link_gripper_fingertip_left", "link_gripper_fingertip_right")
# The fingertip pads are 17 mm thick boxes: the inner gap is the centre distance less this.
FINGERTIP_THICKNESS = 0.017


@dataclass(frozen=True)
class JointGains:
    """Position-servo gains of one actuated joint group."""

    kp: float
    damping: float
    armature: float
    force_limit: float


@dataclass(frozen=True)
class RobotPose:
    """A named robot configuration: lift (m), arm extension (m, 0..0.52), wrist (rad),
    gripper (finger angle, rad; larger is wider) and head (rad)."""

    lift: float
    arm: float
    wrist_yaw: float
    wrist_pitch: float
    wrist_roll: float
    gripper: float
    head_pan: float
    head_tilt: float


# Home: arm forward of the mast, ready to manipulate, head looking at the workspace.
HOME = RobotPose(lift=0.75, arm=0.05, wrist_yaw=0.0, wrist_pitch=0.0, wrist_roll=0.0,
                 gripper=0.0, head_pan=-1.57, head_tilt=-0.6)
# Stow: lift low, arm in, wrist tucked over the base: the pose for driving.
STOW = RobotPose(lift=0.35, arm=0.0, wrist_yaw=3.0, wrist_pitch=-0.5, wrist_roll=0.0,
                 gripper=0.0, head_pan=0.0, head_tilt=-0.5)


@dataclass(frozen=True)
class CameraSpec:
    """An RGB-D camera: image size in pixels and vertical field of view (degrees).

    MuJoCo renders square pixels, so fx == fy and the horizontal field of view
    follows from the aspect ratio."""

    width: int
    height: int
    fovy_deg: float

    def intrinsics(self) -> np.ndarray:
        """3x3 pinhole matrix K for this camera's images (pixel centres at +0.5)."""
        f = 0.5 * self.height / np.tan(np.deg2rad(self.fovy_deg) / 2)
        return np.array([[f, 0.0, self.width / 2], [0.0, f, self.height / 2], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class StretchConfig:
    """How the Stretch model is built.

    Fields:
        head_camera: D435i-like colour+depth stream at the head (424x240, ~42 deg vertical FOV,
            giving ~68 deg horizontal as the D435i colour sensor).
        gripper_camera: D405-like stream in the gripper (424x240, 58 deg vertical FOV, ~88 deg
            horizontal as the D405).
        lift, arm, wrist_*, gripper, head: servo gains; the defaults hold a 0.5 kg payload on the
            lift with < 1 mm sag (arm links are gravity-compensated, as the real lift's motor
            holds its own weight) and reach targets within `worlds.control` tolerances.
        base_linear_kv / base_angular_kv: velocity-servo gains of the planar base.
        base_force_limit: N; bounds how hard the base can push an obstacle.
        base_lateral_kv / base_lateral_force_limit: the wheels' grip across the heading, a
            velocity servo to zero along the base's y axis (N s/m; 0: none) of bounded force
            (N: about what rubber wheels hold before they skid sideways). The world-axis
            servos alone let a steady sideways force drift the base at force / kv (a 100 N pull
            with the arm: 5 cm/s, 16 cm over a fridge door's pull); a differential-drive base
            does not slide sideways at all below the wheels' friction (with 50000: < 1 cm).
            On by default; the shipped monolithic and PerAct baselines' demonstrations were
            collected with it off (``agent demos collect --wheel-grip 0``; BENCHMARKS.md, "The
            wheels' grip by default").
        gripper_force_limit: N*m on the finger joint; ~5 N squeeze per pad.
        pad_friction: sliding friction of the fingertip pads.
        pad_timeconst: s, the pads' contact stiffness (MuJoCo solref time constant; the pads'
            priority makes it the contact's). At MuJoCo's default 0.02 an apple pinched from
            above sank 1.5 mm into each pad and crept 1.6 cm out of the grip per half turn of
            the base at 1.2 rad/s, then fell; at 0.004 (twice the time step, the stiffest
            MuJoCo advises) it creeps 0.2 cm per half turn.
        gripper_range: finger joint range (rad), closed (squeezing) .. wide open.
        visual_mesh_faces: visual meshes above this many triangles are simplified (see worlds.meshes).
    """

    head_camera: CameraSpec = CameraSpec(424, 240, 42.0)
    gripper_camera: CameraSpec = CameraSpec(424, 240, 58.0)
    lift: JointGains = JointGains(kp=20000.0, damping=400.0, armature=1.0, force_limit=300.0)
    arm: JointGains = JointGains(kp=4000.0, damping=20.0, armature=0.25, force_limit=100.0)
    wrist_yaw: JointGains = JointGains(kp=50.0, damping=3.0, armature=0.02, force_limit=10.0)
    wrist_pitch: JointGains = JointGains(kp=100.0, damping=4.0, armature=0.02, force_limit=10.0)
    wrist_roll: JointGains = JointGains(kp=20.0, damping=1.0, armature=0.01, force_limit=5.0)
    gripper: JointGains = JointGains(kp=10.0, damping=0.3, armature=0.001, force_limit=2.0)
    head_pan: JointGains = JointGains(kp=20.0, damping=1.0, armature=0.01, force_limit=5.0)
    head_tilt: JointGains = JointGains(kp=20.0, damping=1.0, armature=0.01, force_limit=5.0)
    base_linear_kv: float = 2000.0
    base_angular_kv: float = 300.0
    base_force_limit: float = 400.0
    base_lateral_kv: float = 50000.0
    base_lateral_force_limit: float = 200.0
    pad_friction: float = 1.5
    pad_timeconst: float = 0.004
    gripper_range: tuple[float, float] = (-0.12, 0.6)
    visual_mesh_faces: int = 1000

    def __post_init__(self) -> None:
        for name in ("head_camera", "gripper_camera"):
            cam = getattr(self, name)
            if cam.width <= 0 or cam.height <= 0 or not 1.0 < cam.fovy_deg < 179.0:
                raise ValueError(f"{name}: need positive width/height and 1 < fovy_deg < 179, got {cam}")
        if self.base_force_limit <= 0:
            raise ValueError("base_force_limit must be positive (N)")
        if self.base_lateral_kv < 0 or self.base_lateral_force_limit <= 0:
            raise ValueError(f"base_lateral_kv must be >= 0 (N s/m; 0: no grip) and base_lateral_force_limit > 0 "
                             f"(N), got {self.base_lateral_kv}, {self.base_lateral_force_limit}")
        if self.pad_timeconst < 2 * TIMESTEP:
            raise ValueError(f"pad_timeconst must be at least twice the time step ({2 * TIMESTEP} s), "
                             f"got {self.pad_timeconst}")
        lo, hi = self.gripper_range
        if not lo < 0.0 < hi:
            raise ValueError(f"gripper_range must straddle 0 (closed..open), got {self.gripper_range}")


def stretch_urdf_dir() -> Path:
    """Folder of the SE3 URDF and meshes inside the installed ``stretch_urdf`` package."""
    import stretch_urdf

    return Path(stretch_urdf.__file__).parent / "SE3"


def urdf_path() -> Path:
    """The URDF this model is built from; pinocchio's kinematics read the same file."""
    return stretch_urdf_dir() / URDF_NAME


@cache
def _prepared_urdf_text() -> str:
    """URDF text with a MuJoCo compiler block, and the Collada camera mesh swapped for a box.

    MuJoCo has no Collada loader, and ``discardvisual`` must be set inside the
    file (setting it on the parsed spec has no effect). Fixed links are kept as
    bodies (``fusestatic=false``) so the optical frames can carry cameras.
    """
    mesh_dir = stretch_urdf_dir()
    text = urdf_path().read_text()
    compiler = (f'<mujoco><compiler meshdir="{mesh_dir}" discardvisual="false" '
                'fusestatic="false" strippath="false" balanceinertia="true"/></mujoco>')
    text = text.replace('<robot name="stretch">', '<robot name="stretch">' + compiler, 1)
    text = re.sub(r'<mesh filename="\./meshes/d435\.dae"\s*/>', '<box size="0.025 0.09 0.025"/>', text)
    text = text.replace('filename="./', 'filename="')
    # The fingers ship with range [0, 0], which MuJoCo ignores with a warning; _add_gripper sets the real one.
    finger_limit = re.compile(r'(<joint name="joint_gripper_finger_(?:left|right)".*?)<limit[^>]*/>', re.S)
    return finger_limit.sub(lambda m: m.group(1), text)


@cache
def _light_visual_mesh(file: str, max_faces: int) -> tuple[tuple[float, ...], tuple[int, ...]] | None:
    mesh = simplified_mesh(stretch_urdf_dir() / file, max_faces)
    if mesh is None:
        return None
    verts, faces = mesh
    return tuple(verts.ravel().tolist()), tuple(faces.ravel().tolist())


def _lighten_visual_meshes(spec: mujoco.MjSpec, max_faces: int) -> None:
    """Swap heavy visual STLs for clustered copies (collision meshes are boxes already)."""
    for mesh in spec.meshes:
        if "collision" in mesh.file.lower() or not mesh.file.lower().endswith(".stl"):
            continue
        light = _light_visual_mesh(mesh.file, max_faces)
        if light is None:
            continue
        mesh.file = ""
        mesh.uservert = list(light[0])
        mesh.userface = list(light[1])


def _set_gains(spec: mujoco.MjSpec, joint: str, gains: JointGains) -> None:
    """Joint damping and armature; force limits live on the actuators.

    The URDF gives every joint the same placeholder effort (100), which MuJoCo would turn
    into a joint-level force clamp; our per-actuator force ranges replace it.
    """
    j = spec.joint(joint)
    j.damping = [gains.damping, 0.0, 0.0]
    j.armature = gains.armature
    j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _add_position_actuator(spec: mujoco.MjSpec, name: str, gains: JointGains, ctrlrange,
                           joint: str | None = None, tendon: str | None = None) -> None:
    act = spec.add_actuator()
    act.name = name
    if tendon is not None:
        act.trntype = mujoco.mjtTrn.mjTRN_TENDON
        act.target = tendon
    else:
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.target = joint
    act.set_to_position(kp=gains.kp)
    act.ctrllimited = True
    act.ctrlrange = list(ctrlrange)
    act.forcelimited = True
    act.forcerange = [-gains.force_limit, gains.force_limit]


def _add_velocity_actuator(spec: mujoco.MjSpec, name: str, joint: str, kv: float, force: float) -> None:
    act = spec.add_actuator()
    act.name = name
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.target = joint
    act.set_to_velocity(kv=kv)
    act.ctrllimited = True
    act.ctrlrange = [-2.0, 2.0]
    act.forcelimited = True
    act.forcerange = [-force, force]


def _configure_geoms(spec: mujoco.MjSpec, config: StretchConfig) -> None:
    """Sort the URDF's geoms into visual (group 2, drawn) and collision (group 3, hidden).

    Robot collision geoms collide with furniture and objects but not with each
    other nor with the floor (the planar base keeps its height).
    """
    no_collision_bodies = ("wheel", "caster", "aruco")
    for geom in spec.geoms:
        body = geom.parent.name
        visual = geom.contype == 0 and geom.conaffinity == 0
        if visual:
            geom.group = 2
            continue
        geom.group = 3
        if any(tag in body for tag in no_collision_bodies):
            geom.contype = 0
            geom.conaffinity = 0
            continue
        geom.contype = contacts.ROBOT
        geom.conaffinity = contacts.ROBOT_HITS
        geom.friction = [0.8, 0.005, 0.0001]
        if body in FINGERTIP_BODIES:
            geom.friction = [config.pad_friction, 0.02, 0.001]
            geom.condim = 4
            geom.priority = 1
            geom.solref = [config.pad_timeconst, 1.0]


def _add_base_joints(spec: mujoco.MjSpec, config: StretchConfig) -> None:
    base = spec.body("base_link")
    for name, kind, axis in (("base_x", mujoco.mjtJoint.mjJNT_SLIDE, [1, 0, 0]),
                             ("base_y", mujoco.mjtJoint.mjJNT_SLIDE, [0, 1, 0]),
                             ("base_yaw", mujoco.mjtJoint.mjJNT_HINGE, [0, 0, 1])):
        j = base.add_joint()
        j.name = name
        j.type = kind
        j.axis = axis
        # No joint damping: the velocity servo is the only drag, so it tracks without offset.
        j.armature = 0.1
    _add_velocity_actuator(spec, "base_x_vel", "base_x", config.base_linear_kv, config.base_force_limit)
    _add_velocity_actuator(spec, "base_y_vel", "base_y", config.base_linear_kv, config.base_force_limit)
    _add_velocity_actuator(spec, "base_yaw_vel", "base_yaw", config.base_angular_kv,
                           config.base_force_limit / 3)
    if config.base_lateral_kv > 0:
        _add_lateral_grip(spec, base, config)


def _add_lateral_grip(spec: mujoco.MjSpec, base, config: StretchConfig) -> None:
    """A velocity servo to zero across the heading, acting through a site on the base (its
    force along the base's own y axis, whatever the heading), so the wheels' sideways grip
    holds the base against the arm's pushes and pulls. Its control stays 0: it only resists."""
    site = base.add_site()
    site.name = "base_lateral"
    site.group = 4  # not drawn: MuJoCo renders site groups 0-2 by default
    act = spec.add_actuator()
    act.name = "base_lateral_grip"
    act.trntype = mujoco.mjtTrn.mjTRN_SITE
    act.target = site.name
    act.gear = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    act.set_to_velocity(kv=config.base_lateral_kv)
    act.forcelimited = True
    act.forcerange = [-config.base_lateral_force_limit, config.base_lateral_force_limit]


def _remove_wheel_joints(spec: mujoco.MjSpec) -> None:
    """The wheels are drawn but not simulated: the planar base carries the motion."""
    for name in ("joint_right_wheel", "joint_left_wheel"):
        spec.delete(spec.joint(name))


def _add_arm(spec: mujoco.MjSpec, config: StretchConfig) -> None:
    """Telescoping arm: four prismatic segments moving together (equalities), one actuator on their sum."""
    for seg in ARM_SEGMENTS:
        _set_gains(spec, seg, config.arm)
    for follower in ARM_SEGMENTS[1:]:
        eq = spec.add_equality()
        eq.type = mujoco.mjtEq.mjEQ_JOINT
        eq.name1 = ARM_SEGMENTS[0]
        eq.name2 = follower
        eq.data[:5] = [0, 1, 0, 0, 0]
        eq.solref = [0.005, 1.0]
    tendon = spec.add_tendon()
    tendon.name = "arm_extension"
    for seg in ARM_SEGMENTS:
        tendon.wrap_joint(seg, 1.0)
    _add_position_actuator(spec, "arm", config.arm, ARM_RANGE, tendon="arm_extension")


def _add_gripper(spec: mujoco.MjSpec, config: StretchConfig) -> None:
    """Fingers get a real range (the URDF ships [0, 0]); the right finger mirrors the left."""
    for name in ("joint_gripper_finger_left", "joint_gripper_finger_right"):
        j = spec.joint(name)
        j.range = list(config.gripper_range)
        j.limited = True
        _set_gains(spec, name, config.gripper)
    eq = spec.add_equality()
    eq.type = mujoco.mjtEq.mjEQ_JOINT
    eq.name1 = "joint_gripper_finger_left"
    eq.name2 = "joint_gripper_finger_right"
    eq.data[:5] = [0, 1, 0, 0, 0]
    eq.solref = [0.005, 1.0]
    _add_position_actuator(spec, "gripper", config.gripper, config.gripper_range,
                           joint="joint_gripper_finger_left")


def _add_cameras_and_sites(spec: mujoco.MjSpec, config: StretchConfig) -> None:
    """Cameras sit on the URDF's optical frames (x right, y down, z forward).

    MuJoCo cameras look along -z with y up: a half turn about x maps one onto the other.
    """
    for cam_name, body_name, cam in ((HEAD_CAMERA, "camera_color_optical_frame", config.head_camera),
                                     (GRIPPER_CAMERA, "gripper_camera_color_optical_frame",
                                      config.gripper_camera)):
        c = spec.body(body_name).add_camera()
        c.name = cam_name
        c.quat = [0.0, 1.0, 0.0, 0.0]
        c.fovy = cam.fovy_deg
        c.resolution = [cam.width, cam.height]
    site = spec.body("link_grasp_center").add_site()
    site.name = GRASP_SITE
    site.size = [0.005, 0.005, 0.005]
    site.group = 4


def _add_gravity_compensation(spec: mujoco.MjSpec) -> None:
    """Everything carried by the lift is weight-compensated, as the lift motor holds it; so is
    the head (its servos hold their angle under gravity)."""
    stack = [spec.body("link_lift"), spec.body("link_head_pan")]
    while stack:
        body = stack.pop()
        body.gravcomp = 1.0
        stack.extend(body.bodies)


def build_stretch_spec(config: StretchConfig | None = None) -> mujoco.MjSpec:
    """A fresh Stretch 3 spec (robot only, base at the origin facing +x).

    The caller may add a scene to ``spec.worldbody`` before compiling.
    """
    config = config or StretchConfig()
    spec = mujoco.MjSpec.from_string(_prepared_urdf_text())
    spec.modelname = "stretch3_apartment"
    _lighten_visual_meshes(spec, config.visual_mesh_faces)
    _configure_geoms(spec, config)
    _remove_wheel_joints(spec)
    _add_base_joints(spec, config)
    _set_gains(spec, "joint_lift", config.lift)
    _add_position_actuator(spec, "lift", config.lift, LIFT_RANGE, joint="joint_lift")
    _add_arm(spec, config)
    for joint, gains in (("joint_wrist_yaw", config.wrist_yaw), ("joint_wrist_pitch", config.wrist_pitch),
                         ("joint_wrist_roll", config.wrist_roll), ("joint_head_pan", config.head_pan),
                         ("joint_head_tilt", config.head_tilt)):
        _set_gains(spec, joint, gains)
        actuator = joint.removeprefix("joint_")
        j = spec.joint(joint)
        _add_position_actuator(spec, actuator, gains, tuple(j.range), joint=joint)
    _add_gripper(spec, config)
    _add_cameras_and_sites(spec, config)
    _add_gravity_compensation(spec)
    _set_physics_options(spec)
    return spec


def _set_physics_options(spec: mujoco.MjSpec) -> None:
    """Solver settings under which a side grasp of a bottle holds (see ENVIRONMENT.md), and render quality."""
    opt = spec.option
    opt.timestep = TIMESTEP
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    # Without the no-slip pass a pinched lemon creeps ~3 mm/s through the soft contacts.
    opt.noslip_iterations = 3
    # Bodies at rest sleep until something touches them: a still apartment costs almost nothing,
    # which is what lets physics run > 10x real time with ~40 loose objects.
    opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    # Rendering on the CPU rasterizer: no shadows, no multisampling, coarser spheres/capsules
    # (vertex count is most of a frame's cost there).
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.quality.numslices = 16
    spec.visual.quality.numstacks = 8
    spec.visual.quality.numquads = 1
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960


@dataclass(frozen=True)
class ActuatorLayout:
    """Indices of the robot's actuators in a compiled model (looked up once by name)."""

    base_x: int
    base_y: int
    base_yaw: int
    lift: int
    arm: int
    wrist_yaw: int
    wrist_pitch: int
    wrist_roll: int
    gripper: int
    head_pan: int
    head_tilt: int
    names: tuple[str, ...] = field(default=(
        "base_x_vel", "base_y_vel", "base_yaw_vel", "lift", "arm", "wrist_yaw", "wrist_pitch",
        "wrist_roll", "gripper", "head_pan", "head_tilt"))

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ActuatorLayout:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in cls.__dataclass_fields__[
            "names"].default]
        if min(ids) < 0:
            raise ValueError("model lacks Stretch actuators; build it with build_stretch_spec()")
        return cls(*ids)


def pose_targets(pose: RobotPose) -> dict[str, float]:
    """Actuator name -> position target for a named pose."""
    return {"lift": pose.lift, "arm": pose.arm, "wrist_yaw": pose.wrist_yaw,
            "wrist_pitch": pose.wrist_pitch, "wrist_roll": pose.wrist_roll, "gripper": pose.gripper,
            "head_pan": pose.head_pan, "head_tilt": pose.head_tilt}


def pose_qpos(model: mujoco.MjModel, pose: RobotPose) -> dict[str, float]:
    """Joint name -> position realising a named pose (arm extension split over four segments)."""
    q = {"joint_lift": pose.lift, "joint_wrist_yaw": pose.wrist_yaw, "joint_wrist_pitch": pose.wrist_pitch,
         "joint_wrist_roll": pose.wrist_roll, "joint_gripper_finger_left": pose.gripper,
         "joint_gripper_finger_right": pose.gripper, "joint_head_pan": pose.head_pan,
         "joint_head_tilt": pose.head_tilt}
    for seg in ARM_SEGMENTS:
        q[seg] = pose.arm / len(ARM_SEGMENTS)
    return q
