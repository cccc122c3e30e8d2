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

import numpy as np
import pinocchio as pin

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
    limits: joint ranges of lift, arm, wrist (the URDF's, arm as total extension).
    damping: Levenberg-Marquardt damping; restarts: number of extra seeds tried.
    """

    position_tolerance: float = 0.005
    angle_tolerance: float = math.radians(3.0)
    base_forward_limit: float = 0.5
    base_yaw_limit: float = math.pi
    max_iterations: int = 150
    damping: float = 1e-3
    restarts: int = 6
    limits: dict[str, tuple[float, float]] = field(default_factory=lambda: {
        "lift": (0.0, 1.1), "arm": (0.0, 0.52), "wrist_yaw": (-1.75, 4.0), "wrist_pitch": (-1.57, 0.56),
        "wrist_roll": (-3.14, 3.14)})

    def __post_init__(self) -> None:
        if self.position_tolerance <= 0 or self.angle_tolerance <= 0:
            raise ValueError("tolerances must be positive")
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
        c = self.config
        out = x.copy()
        out[0] = np.clip(out[0], -c.base_forward_limit, c.base_forward_limit)
        out[1] = np.clip(out[1], -c.base_yaw_limit, c.base_yaw_limit)
        for i, name in enumerate(VARIABLES[2:], start=2):
            out[i] = np.clip(out[i], *c.limits[name])
        return out

    def _state(self, start: JointState, x: np.ndarray) -> JointState:
        bx, by, byaw = start.base
        return JointState((bx + x[0] * math.cos(byaw), by + x[0] * math.sin(byaw), byaw + x[1]),
                          float(x[2]), float(x[3]), float(x[4]), float(x[5]), float(x[6]), start.gripper,
                          start.head_pan, start.head_tilt)

    def _solve_from(self, target: np.ndarray, start: JointState, x: np.ndarray) -> IKResult:
        model, data = self.kin.model, self.kin.data
        c = self.config
        target_se3 = pin.SE3(target[:3, :3], target[:3, 3])
        fixed = [c.base_forward_limit == 0, c.base_yaw_limit == 0]
        pos_err = ang_err = float("inf")
        for it in range(c.max_iterations):
            state = self._state(start, x)
            q = self.kin.configuration(state)
            pin.forwardKinematics(model, data, q)
            current = pin.updateFramePlacement(model, data, self._frame)
            # Error in the world frame: position difference and rotation vector.
            dp = target_se3.translation - current.translation
            dr = pin.log3(target_se3.rotation @ current.rotation.T)
            pos_err, ang_err = float(np.linalg.norm(dp)), float(np.linalg.norm(dr))
            if pos_err < c.position_tolerance and ang_err < c.angle_tolerance:
                return IKResult(True, state, pos_err, ang_err, it)
            J6 = pin.computeFrameJacobian(model, data, q, self._frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J = np.stack([J6[:, cols].sum(axis=1) / len(ARM_SEGMENTS) if name == "arm" else J6[:, cols[0]]
                          for name, cols in self._cols.items()], axis=1)
            # Base motion is "drive along the start heading, then turn": in the current (turned)
            # base frame, the start heading is (cos x1, -sin x1).
            vx, vy = self._cols["base_forward"]
            J[:, 0] = math.cos(x[1]) * J6[:, vx] - math.sin(x[1]) * J6[:, vy]
            if fixed[0]:
                J[:, 0] = 0
            if fixed[1]:
                J[:, 1] = 0
            err = np.concatenate([dp, 0.3 * dr])
            W = np.diag([1, 1, 1, 0.3, 0.3, 0.3])
            Jw = W @ J
            dx = Jw.T @ np.linalg.solve(Jw @ Jw.T + c.damping * np.eye(6), err)
            step = np.linalg.norm(dx)
            if step > 0.2:
                dx *= 0.2 / step
            x = self._clamp(x + dx)
        return IKResult(False, self._state(start, x), pos_err, ang_err, c.max_iterations, "did not converge")
