"""Forward kinematics of the Stretch from its joint states, with pinocchio and the same SE3 URDF.

Policies must locate their cameras the way a real robot does: from odometry and
joint encoders through the robot model, never from the simulator's camera
frames. The world uses this class to fill `Observation` camera poses, and
tests check it against MuJoCo's frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from worlds.stretch import ARM_SEGMENTS, urdf_path

HEAD_OPTICAL_FRAME = "camera_color_optical_frame"
GRIPPER_OPTICAL_FRAME = "gripper_camera_color_optical_frame"
GRASP_FRAME = "link_grasp_center"


@dataclass(frozen=True)
class JointState:
    """Robot configuration as proprioception reports it.

    base: (x, y, yaw) odometry pose; lift, arm (total extension of the four segments) in m;
    wrist yaw/pitch/roll, gripper finger angle, head pan/tilt in rad.
    """

    base: tuple[float, float, float]
    lift: float
    arm: float
    wrist_yaw: float
    wrist_pitch: float
    wrist_roll: float
    gripper: float
    head_pan: float
    head_tilt: float


class StretchKinematics:
    """Pinocchio model of the Stretch with a planar root joint for the mobile base."""

    def __init__(self) -> None:
        self.model = pin.buildModelFromUrdf(str(urdf_path()), pin.JointModelPlanar())
        self.data = self.model.createData()

    @cached_property
    def _q_index(self) -> dict[str, int]:
        return {self.model.names[j]: self.model.joints[j].idx_q for j in range(1, self.model.njoints)}

    def configuration(self, state: JointState) -> np.ndarray:
        """Pinocchio q for a joint state (wheels at zero; continuous joints as cos/sin)."""
        q = pin.neutral(self.model)
        x, y, yaw = state.base
        i = self._q_index["root_joint"]
        q[i:i + 4] = [x, y, np.cos(yaw), np.sin(yaw)]
        values = {"joint_lift": state.lift, "joint_wrist_yaw": state.wrist_yaw,
                  "joint_wrist_pitch": state.wrist_pitch, "joint_wrist_roll": state.wrist_roll,
                  "joint_gripper_finger_left": state.gripper, "joint_gripper_finger_right": state.gripper,
                  "joint_head_pan": state.head_pan, "joint_head_tilt": state.head_tilt}
        for seg in ARM_SEGMENTS:
            values[seg] = state.arm / len(ARM_SEGMENTS)
        for name, value in values.items():
            q[self._q_index[name]] = value
        return q

    def frame_pose(self, state: JointState, frame: str) -> np.ndarray:
        """4x4 pose of a URDF frame in the odometry (world) frame."""
        if not self.model.existFrame(frame):
            raise ValueError(f"unknown frame {frame!r}")
        q = self.configuration(state)
        pin.forwardKinematics(self.model, self.data, q)
        fid = self.model.getFrameId(frame)
        placement = pin.updateFramePlacement(self.model, self.data, fid)
        return np.asarray(placement.homogeneous).copy()

    def frame_poses(self, state: JointState, frames: tuple[str, ...]) -> dict[str, np.ndarray]:
        """Several frames from one forward-kinematics pass."""
        q = self.configuration(state)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return {f: np.asarray(self.data.oMf[self.model.getFrameId(f)].homogeneous).copy() for f in frames}
