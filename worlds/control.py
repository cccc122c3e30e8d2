"""Controllers: what a skill may command, and how it becomes actuator set-points.

A `RobotCommand` carries a differential-drive base velocity (forward speed and
yaw rate; the base cannot slide sideways) and position targets for the joints.
`JointController` turns targets into set-points that move no faster than each
joint's speed limit (as the real Stretch's trajectory limits do): a step change
in a target would otherwise slam the telescoping arm into whatever it touches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

JOINT_NAMES = ("lift", "arm", "wrist_yaw", "wrist_pitch", "wrist_roll", "gripper", "head_pan", "head_tilt")


@dataclass(frozen=True)
class RobotCommand:
    """One control command. ``None`` keeps the previous target of that joint.

    Units: base_linear m/s (forward, +x of the base), base_angular rad/s (counter-clockwise),
    lift and arm metres, wrist/head radians, gripper the finger angle in radians
    (``GRIPPER_CLOSED`` squeezes, ``GRIPPER_OPEN`` is wide open).
    """

    base_linear: float = 0.0
    base_angular: float = 0.0
    lift: float | None = None
    arm: float | None = None
    wrist_yaw: float | None = None
    wrist_pitch: float | None = None
    wrist_roll: float | None = None
    gripper: float | None = None
    head_pan: float | None = None
    head_tilt: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"RobotCommand.{f.name} must be finite, got {value}")

    def joint_targets(self) -> dict[str, float]:
        """The joints this command sets, by actuator name."""
        return {name: getattr(self, name) for name in JOINT_NAMES if getattr(self, name) is not None}


GRIPPER_CLOSED = -0.12
GRIPPER_OPEN = 0.45


@dataclass(frozen=True)
class ControlLimits:
    """Speed limits of the set-point generator and the base.

    Fields: per-joint speed (m/s or rad/s); base speed and acceleration limits,
    close to the real Stretch's defaults for navigation.
    """

    joint_speed: dict[str, float] = field(default_factory=lambda: {
        "lift": 0.25, "arm": 0.25, "wrist_yaw": 1.5, "wrist_pitch": 1.5, "wrist_roll": 1.5,
        "gripper": 1.0, "head_pan": 2.0, "head_tilt": 2.0})
    base_max_linear: float = 0.6
    base_max_angular: float = 1.5
    base_linear_accel: float = 1.0
    base_angular_accel: float = 3.0

    def __post_init__(self) -> None:
        missing = set(JOINT_NAMES) - set(self.joint_speed)
        if missing:
            raise ValueError(f"joint_speed lacks {sorted(missing)}; needs all of {JOINT_NAMES}")
        if min(self.joint_speed.values()) <= 0:
            raise ValueError("joint speeds must be positive")


# How close a joint must come to its target for it to count as reached (free motion, no load).
JOINT_TOLERANCES = {"lift": 0.005, "arm": 0.005, "wrist_yaw": 0.03, "wrist_pitch": 0.03,
                    "wrist_roll": 0.03, "gripper": 0.03, "head_pan": 0.02, "head_tilt": 0.02}


@dataclass
class JointController:
    """Rate-limited set-points toward the latest targets.

    State, as arrays ordered like `JOINT_NAMES`: ``setpoint`` (what the servos are told now)
    and ``target`` (where the last command asked to go); plus the base's commanded velocity
    (forward, yaw rate), whose changes are acceleration-limited.
    """

    limits: ControlLimits
    lower: np.ndarray
    upper: np.ndarray
    setpoint: np.ndarray = field(default_factory=lambda: np.zeros(len(JOINT_NAMES)))
    target: np.ndarray = field(default_factory=lambda: np.zeros(len(JOINT_NAMES)))
    base_velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    base_goal: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        self._speed = np.array([self.limits.joint_speed[n] for n in JOINT_NAMES])
        self._base_accel = np.array([self.limits.base_linear_accel, self.limits.base_angular_accel])

    def command(self, cmd: RobotCommand) -> None:
        for name, value in cmd.joint_targets().items():
            i = JOINT_NAMES.index(name)
            self.target[i] = float(np.clip(value, self.lower[i], self.upper[i]))
        self.base_goal = np.array([
            np.clip(cmd.base_linear, -self.limits.base_max_linear, self.limits.base_max_linear),
            np.clip(cmd.base_angular, -self.limits.base_max_angular, self.limits.base_max_angular)])

    def advance(self, dt: float) -> None:
        """Move set-points and base velocity one physics step toward their goals."""
        # Called every physics step: np.minimum/np.maximum give np.clip's values at a fraction of its cost.
        step = self._speed * dt
        self.setpoint = self.setpoint + np.minimum(np.maximum(self.target - self.setpoint, -step), step)
        accel = self._base_accel * dt
        self.base_velocity = self.base_velocity + np.minimum(np.maximum(self.base_goal - self.base_velocity, -accel),
                                                             accel)

    def hold(self, positions: np.ndarray) -> None:
        """Stop where the joints are now (used at reset and after a fault)."""
        self.setpoint = np.array(positions, dtype=float)
        self.target = self.setpoint.copy()
        self.base_velocity = np.zeros(2)
        self.base_goal = np.zeros(2)


def base_world_velocity(linear: float, angular: float, yaw: float) -> tuple[float, float, float]:
    """Differential drive: forward speed along the heading, no sideways slip."""
    return linear * math.cos(yaw), linear * math.sin(yaw), angular
