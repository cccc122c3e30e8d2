"""Top-down grasps from a detector mask and depth, as the SLAP paper's heuristic pick does.

The object's points (its mask, deprojected) give its centre, top and extent.
The gripper comes straight down over the centre, fingers closing across the
object's narrow side (the minor axis of its footprint). Objects wider than the
open gripper are taken by the rim nearest the robot, fingers across the wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skills.motion.ik import IKConfig, StretchIK
from worlds.kinematics import JointState

# link_grasp_center sits 13 mm beyond the fingertip pads' centres along the gripper's axis.
GRASP_CENTER_BEYOND_PADS = 0.013


@dataclass(frozen=True)
class GraspConfig:
    """max_width: widest object (m) the open fingers take whole; pinch_depth: how far below the
    top (m) the pads close; min_height: least height (m) of the pads above the support."""

    max_width: float = 0.13
    pinch_depth: float = 0.03
    min_height: float = 0.022
    approach_height: float = 0.12

    def __post_init__(self) -> None:
        if self.max_width <= 0 or self.pinch_depth <= 0 or self.approach_height <= 0:
            raise ValueError("grasp sizes must be positive")


@dataclass(frozen=True)
class GraspPlan:
    """Where the grasp centre goes (odometry frame), the horizontal closing direction of the
    fingers, the object's top and bottom heights, and whether it is a rim grasp."""

    position: np.ndarray
    closing: np.ndarray
    top: float
    bottom: float
    rim: bool


def plan_top_down(points: np.ndarray, robot_xy: np.ndarray, config: GraspConfig | None = None,
                  round_closing: np.ndarray | None = None) -> GraspPlan:
    """A top-down grasp for an object seen as ``points`` (N x 3, odometry frame).

    Elongated objects are pinched across their narrow side; round ones (footprint axes within
    a factor 1.5) along ``round_closing`` when given (the base's heading, so the open fingers
    can also slide in sideways, across the arm).
    """
    config = config or GraspConfig()
    if len(points) < 10:
        raise ValueError(f"too few object points ({len(points)}) to plan a grasp")
    top = float(np.percentile(points[:, 2], 97))
    bottom = float(np.percentile(points[:, 2], 1))
    upper = points[points[:, 2] > bottom + 0.3 * (top - bottom)]
    xy = (upper if len(upper) >= 10 else points)[:, :2]
    centre = np.median(xy, axis=0)
    cov = np.cov((xy - centre).T) if len(xy) > 2 else np.eye(2)
    evals, evecs = np.linalg.eigh(cov)
    minor = evecs[:, 0]
    if round_closing is not None and evals[1] < 1.5 ** 2 * max(evals[0], 1e-12):
        minor = np.asarray(round_closing, dtype=float) / np.linalg.norm(round_closing)
    extent = np.percentile((xy - centre) @ minor, [3, 97])
    width = float(extent[1] - extent[0])
    pinch = max(bottom + config.min_height, top - config.pinch_depth)
    if width <= config.max_width:
        return GraspPlan(np.array([*centre, pinch - GRASP_CENTER_BEYOND_PADS]), minor, top, bottom, False)
    toward = np.asarray(robot_xy) - centre
    toward /= max(np.linalg.norm(toward), 1e-9)
    radial = (xy - centre) @ toward
    rim_distance = float(np.percentile(radial, 97)) - 0.012
    rim = centre + rim_distance * toward
    rim_pinch = top - 0.02
    return GraspPlan(np.array([*rim, rim_pinch - GRASP_CENTER_BEYOND_PADS]), toward, top, bottom, True)


def _rotation_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def downward_targets(ik: StretchIK, position: np.ndarray, closing: np.ndarray) -> list[np.ndarray]:
    """The two gripper poses (4x4) pointing straight down at ``position`` with the fingers closing
    along ``closing`` (either way round: the gripper is symmetric)."""
    reference = JointState((0.0, 0.0, 0.0), 0.6, 0.2, 0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0)
    frames = ik.kin.frame_poses(reference, ("link_grasp_center", "link_gripper_fingertip_left",
                                            "link_gripper_fingertip_right"))
    down = frames["link_grasp_center"][:3, :3]
    axis0 = frames["link_gripper_fingertip_left"][:2, 3] - frames["link_gripper_fingertip_right"][:2, 3]
    angle = math.atan2(closing[1], closing[0]) - math.atan2(axis0[1], axis0[0])
    targets = []
    for flip in (0.0, math.pi):
        pose = np.eye(4)
        pose[:3, :3] = _rotation_z(angle + flip) @ down
        pose[:3, 3] = position
        targets.append(pose)
    return targets


def solve_downward(ik: StretchIK, position: np.ndarray, closing: np.ndarray, start: JointState,
                   config: IKConfig | None = None):
    """The IK solution for a downward grasp that moves the base least, or the best failure.
    ``config`` overrides the solver's limits (e.g. how far the base may move)."""
    solver = ik if config is None else StretchIK(config, ik.kin)
    results = [solver.solve(t, start) for t in downward_targets(ik, position, closing)]
    good = [r for r in results if r.success]
    if not good:
        return min(results, key=lambda r: r.position_error)

    def base_motion(r) -> float:
        dx = math.hypot(r.state.base[0] - start.base[0], r.state.base[1] - start.base[1])
        dyaw = abs((r.state.base[2] - start.base[2] + math.pi) % (2 * math.pi) - math.pi)
        return dx + 0.3 * dyaw + 0.05 * abs(r.state.wrist_yaw)

    return min(good, key=base_motion)
