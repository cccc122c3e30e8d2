"""Inverse kinematics for the Stretch's gripper with pinocchio.

The Stretch reaches with seven joints: base forward motion and yaw (a
differential drive cannot slide sideways), lift, arm extension (four coupled
segments), wrist yaw, pitch and roll. IK here solves for a gripper pose
(`link_grasp_center`) in the odometry frame by damped least squares on the
frame Jacobian reduced to those seven variables, clamping to joint limits after
every step and restarting from spread-out seeds. A target it cannot reach within
tolerance is refused (returns a failure), never silently approximated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from worlds.joint_limits import arm_joint_limits
from worlds.kinematics import GRASP_FRAME, JointState, StretchKinematics
from worlds.stretch import ARM_SEGMENTS

# Variable order of the reduced problem.
VARIABLES = ("base_forward", "base_yaw", "lift", "arm", "wrist_yaw", "wrist_pitch", "wrist_roll")


@dataclass(frozen=True)
class IKConfig:
    """Solver settings.

    position_tolerance (m) and angle_tolerance (rad): success thresholds.
    base_forward_limit: how far (m) the base may drive along its heading; 0 fixes the base.
    base_yaw_limit: how far (rad) it may turn; 0 fixes the heading.
    limits: joint ranges of lift, arm, wrist (default: `worlds.joint_limits`, the URDF's).
    damping: Levenberg-Marquardt damping; restarts: number of extra seeds tried.
    stall_step: a seed is given up when no variable moves more than this (m or rad) in one
    iteration: damped steps that small mean a joint limit or a local minimum away from the
    target. Most candidate poses a skill tries are unreachable, and they used every iteration
    of every seed; on the 555 IK calls of the main job this decides the same successes 4x faster
    than running out the iterations.
    """

    position_tolerance: float = 0.005
    angle_tolerance: float = math.radians(3.0)
    base_forward_limit: float = 0.5
    base_yaw_limit: float = math.pi
    max_iterations: int = 150
    damping: float = 1e-3
    restarts: int = 6
    stall_step: float = 1e-6
    limits: dict[str, tuple[float, float]] = field(default_factory=arm_joint_limits)

    def __post_init__(self) -> None:
        if self.position_tolerance <= 0 or self.angle_tolerance <= 0:
            raise ValueError("tolerances must be positive")
        if self.stall_step < 0:
            raise ValueError(f"stall_step must be >= 0 (0 never gives up early), got {self.stall_step}")
        if self.base_forward_limit < 0 or self.base_yaw_limit < 0:
            raise ValueError("base limits must be >= 0 (0 fixes that base motion)")
        missing = {"lift", "arm", "wrist_yaw", "wrist_pitch", "wrist_roll"} - set(self.limits)
        if missing:
            raise ValueError(f"limits lacks {sorted(missing)}")


@dataclass(frozen=True)
class IKResult:
    """The joint state reaching the target (if ``success``), and the residual errors."""

    success: bool
    state: JointState
    position_error: float
    angle_error: float
    iterations: int
    reason: str = ""


class StretchIK:
    """Gripper-pose IK over base forward/yaw, lift, arm and wrist."""

    def __init__(self, config: IKConfig | None = None, kinematics: StretchKinematics | None = None) -> None:
        self.config = config or IKConfig()
        self.kin = kinematics or StretchKinematics()
        model = self.kin.model
        self._frame = model.getFrameId(GRASP_FRAME)
        idx_v = {model.names[j]: model.joints[j].idx_v for j in range(1, model.njoints)}
        root = idx_v["root_joint"]
        self._cols = {
            "base_forward": [root, root + 1], "base_yaw": [root + 2], "lift": [idx_v["joint_lift"]],
            "arm": [idx_v[s] for s in ARM_SEGMENTS], "wrist_yaw": [idx_v["joint_wrist_yaw"]],
            "wrist_pitch": [idx_v["joint_wrist_pitch"]], "wrist_roll": [idx_v["joint_wrist_roll"]]}

    def forward(self, state: JointState) -> np.ndarray:
        """4x4 gripper pose for a joint state."""
        return self.kin.frame_pose(state, GRASP_FRAME)

    def solve(self, target: np.ndarray, start: JointState) -> IKResult:
        """Joint state whose gripper pose matches ``target`` (4x4, odometry frame).

        Base motion is measured from ``start``'s base pose; the gripper finger angle and the
        head keep their ``start`` values.
        """
        target = np.asarray(target, dtype=float)
        if target.shape != (4, 4) or not np.allclose(target[:3, :3] @ target[:3, :3].T, np.eye(3), atol=1e-6):
            raise ValueError("target must be a 4x4 rigid transform")
        best: IKResult | None = None
        for seed in self._seeds(start):
            result = self._solve_from(target, start, seed)
            if result.success:
                return result
            if best is None or result.position_error + result.angle_error < best.position_error + best.angle_error:
                best = result
        assert best is not None
        reason = (f"unreachable: best attempt misses by {best.position_error * 1000:.1f} mm and "
                  f"{math.degrees(best.angle_error):.1f} deg")
        return IKResult(False, best.state, best.position_error, best.angle_error, best.iterations, reason)

    def _seeds(self, start: JointState) -> list[np.ndarray]:
        lim = self.config.limits
        first = np.array([0.0, 0.0, start.lift, start.arm, start.wrist_yaw, start.wrist_pitch, start.wrist_roll])
        seeds = [self._clamp(first)]
        rng = np.random.default_rng(0)
        for _ in range(self.config.restarts):
            seeds.append(np.array([
                0.0, rng.uniform(-1, 1) * min(self.config.base_yaw_limit, 1.0), rng.uniform(*lim["lift"]),
                rng.uniform(*lim["arm"]), rng.uniform(-0.5, 0.5), rng.uniform(-1.2, 0.3), rng.uniform(-0.5, 0.5)]))
        return seeds

    def _clamp(self, x: np.ndarray) -> np.ndarray:
        lo, hi = self._bounds
        return np.minimum(np.maximum(x, lo), hi)

    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the reduced variables, in VARIABLES order."""
        c = self.config
        ranges = [(-c.base_forward_limit, c.base_forward_limit), (-c.base_yaw_limit, c.base_yaw_limit)]
        ranges += [c.limits[name] for name in VARIABLES[2:]]
        return np.array([r[0] for r in ranges], dtype=float), np.array([r[1] for r in ranges], dtype=float)

    def _state(self, start: JointState, x: np.ndarray) -> JointState:
        bx, by, byaw = start.base
        return JointState((bx + x[0] * math.cos(byaw), by + x[0] * math.sin(byaw), byaw + x[1]),
                          float(x[2]), float(x[3]), float(x[4]), float(x[5]), float(x[6]), start.gripper,
                          start.head_pan, start.head_tilt)

    def _solve_from(self, target: np.ndarray, start: JointState, x: np.ndarray) -> IKResult:
        """Damped least squares from the seed ``x``. The loop runs hundreds of thousands of times
        in an episode (unreachable candidates use every iteration), so it works on arrays
        prepared once: a configuration vector updated in place, column indices of the Jacobian."""
        model, data = self.kin.model, self.kin.data
        c = self.config
        target_se3 = pin.SE3(target[:3, :3], target[:3, 3])
        target_p, target_r = target_se3.translation, target_se3.rotation
        q = self.kin.configuration(self._state(start, x))
        layout = self._layout
        bx, by, byaw = start.base
        vx, vy = self._cols["base_forward"]
        fixed_forward, fixed_yaw = c.base_forward_limit == 0, c.base_yaw_limit == 0
        weights = np.array([1.0, 1.0, 1.0, 0.3, 0.3, 0.3])
        damping = c.damping * np.eye(6)
        pos_err = ang_err = float("inf")
        for it in range(c.max_iterations):
            yaw = byaw + x[1]
            q[layout.root:layout.root + 4] = (bx + x[0] * math.cos(byaw), by + x[0] * math.sin(byaw),
                                              np.cos(yaw), np.sin(yaw))
            q[layout.lift] = x[2]
            q[layout.arm] = x[3] / len(ARM_SEGMENTS)
            q[layout.wrist] = x[4:7]
            pin.forwardKinematics(model, data, q)
            current = pin.updateFramePlacement(model, data, self._frame)
            # Error in the world frame: position difference and rotation vector.
            dp = target_p - current.translation
            dr = pin.log3(target_r @ current.rotation.T)
            pos_err, ang_err = math.sqrt(dp @ dp), math.sqrt(dr @ dr)
            if pos_err < c.position_tolerance and ang_err < c.angle_tolerance:
                return IKResult(True, self._state(start, x), pos_err, ang_err, it)
            J6 = pin.computeFrameJacobian(model, data, q, self._frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J = J6[:, layout.columns]
            J[:, 3] = J6[:, layout.arm_columns].sum(axis=1) / len(ARM_SEGMENTS)
            # Base motion is "drive along the start heading, then turn": in the current (turned)
            # base frame, the start heading is (cos x1, -sin x1).
            J[:, 0] = 0.0 if fixed_forward else math.cos(x[1]) * J6[:, vx] - math.sin(x[1]) * J6[:, vy]
            if fixed_yaw:
                J[:, 1] = 0.0
            err = np.concatenate([dp, 0.3 * dr])
            Jw = J * weights[:, None]
            dx = Jw.T @ np.linalg.solve(Jw @ Jw.T + damping, err)
            step = math.sqrt(dx @ dx)
            if step > 0.2:
                dx *= 0.2 / step
            moved = self._clamp(x + dx)
            if np.abs(moved - x).max() < c.stall_step:
                return IKResult(False, self._state(start, moved), pos_err, ang_err, it + 1,
                                "stalled at a joint limit or a local minimum")
            x = moved
        return IKResult(False, self._state(start, x), pos_err, ang_err, c.max_iterations, "did not converge")

    @cached_property
    def _layout(self) -> _Layout:
        model = self.kin.model
        idx_q = {model.names[j]: model.joints[j].idx_q for j in range(1, model.njoints)}
        cols = self._cols
        return _Layout(
            root=idx_q["root_joint"], lift=idx_q["joint_lift"], arm=[idx_q[s] for s in ARM_SEGMENTS],
            wrist=[idx_q[f"joint_wrist_{name}"] for name in ("yaw", "pitch", "roll")],
            columns=[cols[name][0] for name in VARIABLES],
            arm_columns=cols["arm"])


@dataclass(frozen=True)
class _Layout:
    """Where the reduced variables sit in pinocchio's configuration vector (``root``: x, y, cos, sin
    of the planar base) and which Jacobian columns belong to each."""

    root: int
    lift: int
    arm: list[int]
    wrist: list[int]
    columns: list[int]
    arm_columns: list[int]
