"""How the arm reaches a planned grasp: the gripper poses for a downward or a side grasp, their IK
from a start state (moving the base least), the pointings worth trying for a side grasp, and
the fingers' opening for a gap between the pads, all from the robot model.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from skills.motion.ik import IKConfig, StretchIK
from worlds.geometry import rot_z, rotation_about, wrap_angle
from worlds.kinematics import JointState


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
        pose[:3, :3] = rot_z(angle + flip) @ down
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
        dyaw = abs(wrap_angle(r.state.base[2] - start.base[2]))
        return dx + 0.3 * dyaw + 0.05 * abs(r.state.wrist_yaw)

    return min(good, key=base_motion)


def side_targets(ik: StretchIK, position: np.ndarray, pointing: np.ndarray, tilt: float = 0.0) -> list[np.ndarray]:
    """The two gripper poses (4x4) at ``position`` pointing along the horizontal direction
    ``pointing`` turned ``tilt`` (rad) below level, fingers closing horizontally (either way round)."""
    reference = JointState((0.0, 0.0, 0.0), 0.6, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    frames = ik.kin.frame_poses(reference, ("link_grasp_center", "link_wrist_yaw"))
    level = frames["link_grasp_center"][:3, :3]
    axis0 = frames["link_grasp_center"][:2, 3] - frames["link_wrist_yaw"][:2, 3]
    angle = math.atan2(pointing[1], pointing[0]) - math.atan2(axis0[1], axis0[0])
    out_axis = np.array([axis0[0], axis0[1], 0.0]) / max(np.linalg.norm(axis0), 1e-9)
    local = level.T @ out_axis
    roll = rotation_about(local, math.pi)
    # Tilting turns the gripper about its (horizontal) closing axis, the pointing going down.
    down = rotation_about(np.array([-pointing[1], pointing[0], 0.0]), tilt) if tilt else np.eye(3)
    targets = []
    for flip in (np.eye(3), roll):
        pose = np.eye(4)
        pose[:3, :3] = down @ rot_z(angle) @ level @ flip
        pose[:3, 3] = position
        targets.append(pose)
    return targets


def side_pointings(ik: StretchIK, start: JointState, position: np.ndarray,
                   spread: tuple[float, ...] = (0.0, 0.1, -0.1, 0.2, -0.2, 0.35, -0.35),
                   tilt: float = 0.0) -> list[np.ndarray]:
    """Horizontal gripper directions worth trying for a side grasp at ``position`` from ``start``'s
    base, the gripper ``tilt`` (rad) below level: first the one the wrist yaw needs to put the
    grasp centre there without moving the base (the arm extends along the base's arm side; the
    grasp centre swings about the wrist's yaw axis), then the arm's direction turned by each of
    ``spread`` (rad)."""
    at_zero = replace(start, arm=0.0, wrist_yaw=0.0, wrist_pitch=-tilt, wrist_roll=0.0)
    frames = ik.kin.frame_poses(at_zero, ("link_wrist_yaw", "link_grasp_center"))
    wrist = frames["link_wrist_yaw"][:2, 3]
    grasp = frames["link_grasp_center"][:2, 3]
    arm_dir = (grasp - wrist) / max(np.linalg.norm(grasp - wrist), 1e-9)
    length = float(np.linalg.norm(grasp - wrist))
    out = []
    q = np.asarray(position, dtype=float)[:2] - wrist
    along, across = float(q @ arm_dir), float(q @ np.array([-arm_dir[1], arm_dir[0]]))
    if abs(across) < length:
        extension = along - math.sqrt(length ** 2 - across ** 2)
        direction = q - extension * arm_dir
        out.append(direction / np.linalg.norm(direction))
    for a in spread:
        c, s = math.cos(a), math.sin(a)
        out.append(np.array([c * arm_dir[0] - s * arm_dir[1], s * arm_dir[0] + c * arm_dir[1]]))
    return out


def solve_side(ik: StretchIK, position: np.ndarray, pointings, start: JointState,
               config: IKConfig | None = None, tilt: float = 0.0):
    """The IK solution for a side grasp at ``position``, the gripper ``tilt`` (rad) below level,
    trying the horizontal directions ``pointings`` in order of preference (`side_pointings`); the
    first that succeeds, or the best failure. ``config`` overrides the solver's limits (e.g. how
    far the base may move)."""
    solver = ik if config is None else StretchIK(config, ik.kin)
    best = None
    for d in pointings:
        results = [solver.solve(t, start) for t in side_targets(ik, position, d, tilt)]
        good = [r for r in results if r.success]
        if good:
            return min(good, key=lambda r: abs(r.state.wrist_roll) + abs(r.state.wrist_yaw))
        candidate = min(results, key=lambda r: r.position_error)
        if best is None or candidate.position_error < best.position_error:
            best = candidate
    return best


# Each fingertip link's frame lies this far (m) outside the inner face of its pad (the Stretch 3
# SG3 fingertips): the frames' distance less twice this is the gap between the pads, which
# proprioception reports as the gripper width (33.7 mm apart closed, 30.7 mm fully open).
PAD_INSET = 0.016


def pad_gap(ik: StretchIK, opening: float) -> float:
    """The gap (m) between the fingertip pads at gripper command ``opening``, from the robot model."""
    state = JointState((0.0, 0.0, 0.0), 0.6, 0.2, 0.0, 0.0, 0.0, float(opening), 0.0, 0.0)
    f = ik.kin.frame_poses(state, ("link_gripper_fingertip_left", "link_gripper_fingertip_right"))
    frames = float(np.linalg.norm(f["link_gripper_fingertip_left"][:3, 3] - f["link_gripper_fingertip_right"][:3, 3]))
    return max(0.0, frames - 2 * PAD_INSET)


def opening_for(ik: StretchIK, width: float, margin: float = 0.02, fully_open: float = 0.45) -> float:
    """The gripper command that opens the pads ``margin`` (m) wider than ``width`` (m), no wider
    than ``fully_open``: fingers opened just enough miss clutter around the object (a cupped hand,
    a basket's walls). ``width`` 0 (unknown) opens fully."""
    if width <= 0:
        return fully_open
    values = np.linspace(0.0, fully_open, 16)
    gaps = [pad_gap(ik, g) for g in values]
    return float(np.interp(width + margin, gaps, values, right=fully_open))
