"""Joint-space arm motion between keyframes, checked against the observed point cloud.

The Stretch's arm joints move independently, so a motion between two
configurations can be made in several orders: all joints together, lift first,
or arm (extension) first, with the wrist turned before or after, and as a last
resort retracted and raised 15 cm above both ends to turn the wrist up there. Each order is
sampled densely; at every sample the robot's arm, wrist and gripper are
approximated by spheres (from pinocchio forward kinematics) and tested against
the obstacle points. The first order that stays clear is executed. The SLAP
paper's motion was not collision-aware; this is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from skills.failures import FailureKind
from skills.motion.follower import Robot
from worlds.control import JOINT_TOLERANCES, ControlLimits, RobotCommand
from worlds.geometry import wrap_angles
from worlds.kinematics import JointState, StretchKinematics

ARM_JOINTS = ("lift", "arm", "wrist_yaw", "wrist_pitch", "wrist_roll")
# The highest lift (m) a motion, a pre-grasp or a raised gripper is sent to: 1 cm below the
# lift's top (`worlds.joint_limits.LIFT_RANGE`), so that no goal lies on the joint's limit.
LIFT_TOP = 1.09

# Spheres (frame, offset in that frame, radius) approximating the moving parts. The fingertips'
# ends lie 4.5 mm past the grasp centre (measured on the model; the grasp frame's -x points
# back to the wrist); the first sphere reaches 4 mm past them, no more: one centred on the grasp
# centre kept a closed gripper from passing 1 cm over a sponge's top at the lift's highest (a
# kitchen counter's pick). It keeps its 1.5 cm radius, so that samples 2 cm apart leave no gap.
_SPHERES = (
    ("link_grasp_center", (-0.0065, 0.0, 0.0), 0.015),
    ("link_gripper_fingertip_left", (0.0, 0.0, 0.0), 0.018),
    ("link_gripper_fingertip_right", (0.0, 0.0, 0.0), 0.018),
    ("link_gripper_s3_body", (0.0, 0.0, 0.05), 0.045),
    ("link_wrist_pitch", (0.0, 0.0, 0.0), 0.04),
    ("link_wrist_yaw", (0.0, 0.0, 0.0), 0.035),
    # The bracket under the wrist's yaw joint, 8 x 5.5 x 5.3 cm (measured on the model), that
    # the pitch and yaw spheres leave out: it met a kitchen counter's top from below while the
    # lift rose with the arm retracted over the counter's edge. Three spheres no wider than its
    # faces: two 3.5 cm ones stood 8 mm proud of them and blocked a gripper reaching down to a
    # bottom drawer's handle 4 cm under the top drawer's.
    ("link_wrist_yaw_bottom", (-0.044, -0.0485, -0.0295), 0.028),
    ("link_wrist_yaw_bottom", (-0.0175, -0.0485, -0.0295), 0.028),
    ("link_wrist_yaw_bottom", (0.009, -0.0485, -0.0295), 0.028),
    ("link_arm_l0", (0.0, 0.0, 0.0), 0.04),
)


# The arm's tube, from where it leaves the lift to its tip, as a chain of spheres.
_TUBE = ("link_arm_l4", "link_arm_l0")
_TUBE_RADIUS = 0.04
_TUBE_SPACING = 0.05
# The wrist turned with the gripper hanging down (pitch near its lower limit) sweeps only its
# own few centimetres instead of the gripper's 0.2 m, above this lift (m): the hanging
# fingertips then stay about 0.3 m above the floor, clear of the base's top.
FOLD_PITCH = -1.5
FOLD_LIFT = 0.45
FOLDED_TURN = "fold down, turn, unfold"
# The same, the gripper still hanging while lift and arm go to the goal, unfolded there (an open
# door beside the arm's start leaves no room to unfold there).
FOLDED_REACH = "fold down, turn, reach, unfold"


@dataclass(frozen=True)
class ArmMotionConfig:
    """step: joint-space sampling (m for lift/arm, rad for the wrist) for collision checks;
    clearance: required gap (m) between the arm's spheres and obstacle points; waypoint_spacing:
    how densely the checked path is commanded; timeout_per_unit, min_timeout: seconds allowed
    per metre/radian moved, and at least."""

    step: float = 0.02
    clearance: float = 0.005
    waypoint_spacing: float = 0.05
    timeout_per_unit: float = 6.0
    min_timeout: float = 1.5

    def __post_init__(self) -> None:
        if self.step <= 0 or self.clearance < 0:
            raise ValueError("step must be > 0 and clearance >= 0")


@dataclass(frozen=True)
class Payload:
    """A held object as the collision check sees it: a vertical column of spheres of ``radius``
    (m) through the grasp centre, from ``below`` m under it to ``above`` m over it."""

    below: float
    above: float
    radius: float = 0.035

    def __post_init__(self) -> None:
        if self.below < 0 or self.above < 0 or self.radius <= 0:
            raise ValueError(f"payload extents must be >= 0 and its radius > 0, got {self}")

    def centres(self, grasp_centre: np.ndarray) -> np.ndarray:
        n = max(2, int(math.ceil((self.below + self.above) / self.radius)) + 1)
        return grasp_centre + np.outer(np.linspace(-self.below, self.above, n), [0.0, 0.0, 1.0])


@dataclass(frozen=True)
class MotionResult:
    """success; reason (empty on success, for people); the motion order taken; ``kind``, what
    callers read: COLLISION when no order clears the obstacles, BLOCKED when the arm stopped short
    of the goal on a clear order (None on success)."""

    success: bool
    reason: str
    order: str = ""
    kind: FailureKind | None = None


def _vector(state: JointState) -> np.ndarray:
    return np.array([getattr(state, j) for j in ARM_JOINTS])


def _with(state: JointState, values: np.ndarray) -> JointState:
    return replace(state, **{j: float(v) for j, v in zip(ARM_JOINTS, values, strict=True)})


class ArmMotion:
    """Plans and runs collision-checked arm motions for one robot."""

    def __init__(self, robot: Robot, config: ArmMotionConfig | None = None,
                 kinematics: StretchKinematics | None = None, limits: ControlLimits | None = None) -> None:
        self.robot = robot
        self.config = config or ArmMotionConfig()
        self.kin = kinematics or StretchKinematics()
        self.limits = limits or ControlLimits()

    def spheres(self, state: JointState, payload: Payload | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Centres (n, 3) and radii (n,) of the arm's bounding spheres in the odometry frame:
        the gripper and wrist, the telescoping tube from the lift to the arm's tip, and the held
        ``payload`` if any."""
        names = tuple(dict.fromkeys([f for f, _, _ in _SPHERES] + list(_TUBE)))
        frames = self.kin.frame_poses(state, names)
        centres = [frames[f][:3, :3] @ np.array(o) + frames[f][:3, 3] for f, o, _ in _SPHERES]
        radii = [r for _, _, r in _SPHERES]
        a, b = (frames[f][:3, 3] for f in _TUBE)
        n = max(2, int(np.linalg.norm(b - a) / _TUBE_SPACING) + 1)
        centres += [a + t * (b - a) for t in np.linspace(0.0, 1.0, n)]
        radii += [_TUBE_RADIUS] * n
        if payload is not None:
            held = payload.centres(centres[0])
            centres += list(held)
            radii += [payload.radius] * len(held)
        return np.array(centres), np.array(radii)

    def _orders(self, start: JointState, goal: JointState) -> dict[str, list[np.ndarray]]:
        a, b = _vector(start), _vector(goal)
        lift_first = a.copy()
        lift_first[0] = b[0]
        arm_first = a.copy()
        arm_first[1] = b[1]
        wrist_first = a.copy()
        wrist_first[2:] = b[2:]
        retract_raise = a.copy()
        retract_raise[1] = 0.0
        retract_raise[0] = max(a[0], b[0])
        # Last resort: retract, rise well above both ends, turn the wrist up there, extend, lower
        # (a level gripper unfolding just above a counter would sweep its fingertips across it).
        high = retract_raise.copy()
        high[0] = min(LIFT_TOP, max(a[0], b[0]) + 0.15)
        high_turned = _raised(high, b)
        high_out = high_turned.copy()
        high_out[1] = b[1]
        fold = a.copy()
        fold[0], fold[3] = max(a[0], FOLD_LIFT), FOLD_PITCH
        fold_turned = fold.copy()
        fold_turned[2] = b[2]
        unfolded = fold_turned.copy()
        unfolded[3:] = b[3:]
        reached_folded = fold_turned.copy()
        reached_folded[:2] = b[:2]
        return {"together": [a, b], "lift first": [a, lift_first, b], "arm first": [a, arm_first, b],
                "wrist first": [a, wrist_first, b],
                "retract, raise, extend": [a, retract_raise, _raised(retract_raise, b), b],
                "retract, rise, turn, extend, lower": [a, high, high_turned, high_out, b],
                FOLDED_TURN: [a, fold, fold_turned, unfolded, b],
                FOLDED_REACH: [a, fold, fold_turned, reached_folded, b]}

    def _samples(self, corners: list[np.ndarray]) -> list[np.ndarray]:
        out = []
        for p, q in zip(corners, corners[1:], strict=False):
            n = max(2, int(np.max(np.abs(q - p)) / self.config.step) + 1)
            out.extend(p + t * (q - p) for t in np.linspace(0.0, 1.0, n))
        return out

    def first_clear_order(self, start: JointState, goal: JointState, obstacles: np.ndarray | None,
                          payload: Payload | None = None) -> tuple[str, list[np.ndarray]] | None:
        """The first motion order whose samples all keep the arm (and ``payload``) clear of
        ``obstacles`` (odometry-frame points). A held payload is never turned with the gripper
        hanging down (`FOLDED_TURN`, `FOLDED_REACH`): it would pour out or slip."""
        tree = cKDTree(obstacles) if obstacles is not None and len(obstacles) else None
        for name, corners in self._orders(start, goal).items():
            if payload is not None and name in (FOLDED_TURN, FOLDED_REACH):
                continue
            if tree is None or all(self._clear(_with(start, s), tree, payload) for s in self._samples(corners)):
                return name, corners
        return None

    def _clear(self, state: JointState, tree: cKDTree, payload: Payload | None = None) -> bool:
        centres, radii = self.spheres(state, payload)
        dist, _ = tree.query(centres)
        return bool(np.all(dist > radii + self.config.clearance))

    def move_to(self, goal: JointState, obstacles: np.ndarray | None = None, gripper: float | None = None,
                payload: Payload | None = None) -> MotionResult:
        """Move lift, arm and wrist to ``goal`` along a collision-free order (base does not move),
        the held ``payload`` included in the check."""
        start = self.robot.proprioception().joints
        choice = self.first_clear_order(start, goal, obstacles, payload)
        if choice is None:
            return MotionResult(False, "no collision-free arm motion to the target", kind=FailureKind.COLLISION)
        name, corners = choice
        # Follow the checked path: the joints' speed limits differ, so commanding only the corners
        # would let one joint run ahead of the others, off the path that was checked.
        for p, q in zip(corners, corners[1:], strict=False):
            n = max(1, int(np.max(np.abs(q - p)) / self.config.waypoint_spacing))
            for t in np.linspace(0.0, 1.0, n + 1)[1:-1]:
                self._send(p + t * (q - p), gripper)
            if not self._go(q, gripper):
                return MotionResult(False, "the arm did not reach its target (blocked or too slow)", name,
                                    FailureKind.BLOCKED)
        return MotionResult(True, "", name)

    def _send(self, target: np.ndarray, gripper: float | None) -> None:
        """Command an intermediate point and give the slowest joint time to get there."""
        now = _vector(self.robot.proprioception().joints)
        command = RobotCommand(**{j: float(v) for j, v in zip(ARM_JOINTS, target, strict=True)}, gripper=gripper)
        speeds = np.array([self.limits.joint_speed[j] for j in ARM_JOINTS])
        self.robot.step(command, duration=max(0.02, float(np.max(np.abs(target - now) / speeds))))

    def _go(self, target: np.ndarray, gripper: float | None) -> bool:
        now = _vector(self.robot.proprioception().joints)
        command = RobotCommand(**{j: float(v) for j, v in zip(ARM_JOINTS, target, strict=True)}, gripper=gripper)
        distance = float(np.max(np.abs(target - now)))
        timeout = max(self.config.min_timeout, distance * self.config.timeout_per_unit)
        tol = np.array([JOINT_TOLERANCES[j] for j in ARM_JOINTS]) * 1.5
        elapsed = 0.0
        self.robot.step(command, duration=0.1)
        while elapsed < timeout:
            now = _vector(self.robot.proprioception().joints)
            err = np.abs(target - now)
            err[2:] = np.abs(wrap_angles(target[2:] - now[2:]))
            if np.all(err < tol):
                return True
            self.robot.step(duration=0.1)
            elapsed += 0.1
        return False


def _raised(via: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The goal's wrist at the raised, retracted configuration."""
    out = via.copy()
    out[2:] = goal[2:]
    return out
