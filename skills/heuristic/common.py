"""Building blocks the heuristic skills share: looking around, looking at a point, driving
to a pose with re-planning, stowing the arm."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.pointcloud import PointCloud
from perception.scan import HeadScanConfig, head_scan, mask_channel, scan_cloud, settle_head
from skills.base import SkillContext, SkillFailure
from skills.motion.base_planner import BasePath, BasePlanner, PlannerConfig
from skills.motion.follower import PathFollower
from worlds.control import RobotCommand

HEAD_HEIGHT = 1.3
# All around at two tilts: far (furniture, the person) and near (table tops, the floor).
SEARCH_POSES = tuple((pan, tilt) for tilt in (-0.3, -0.7) for pan in np.linspace(1.4, -3.8, 8))
STOW_ARM = {"arm": 0.0, "wrist_yaw": 3.0, "wrist_pitch": -0.5, "wrist_roll": 0.0}


@dataclass(frozen=True)
class NavigationConfig:
    """replans: how often a blocked drive is re-planned after looking around again."""

    replans: int = 3
    planner: PlannerConfig = PlannerConfig()

    def __post_init__(self) -> None:
        if self.replans < 0:
            raise ValueError("replans must be >= 0")


def observe_views(ctx: SkillContext, poses: Sequence[tuple[float, float]], queries: Sequence[str]) -> int:
    """Point the head at each (pan, tilt), update the world model; returns detections made."""
    config = HeadScanConfig(timeout=1.5)
    found = 0
    for pan, tilt in poses:
        obs, _ = settle_head(ctx.robot, float(pan), float(tilt), config)
        found += len(ctx.world_model.update(obs, queries))
    return found


def look_around(ctx: SkillContext, queries: Sequence[str]) -> int:
    return observe_views(ctx, SEARCH_POSES, queries)


def head_angles_to(ctx: SkillContext, point: np.ndarray) -> tuple[float, float]:
    """Pan and tilt that point the head camera at ``point`` (odometry frame), approximately."""
    x, y, yaw = ctx.robot.proprioception().base_pose
    dx, dy = point[0] - x, point[1] - y
    local_x = math.cos(-yaw) * dx - math.sin(-yaw) * dy
    local_y = math.sin(-yaw) * dx + math.cos(-yaw) * dy
    pan = math.atan2(local_y, local_x)
    if pan > 1.5:
        pan -= 2 * math.pi
    tilt = -math.atan2(HEAD_HEIGHT - point[2], math.hypot(local_x, local_y))
    return float(np.clip(pan, -3.9, 1.5)), float(np.clip(tilt, -1.5, 0.7))


def look_at(ctx: SkillContext, point: np.ndarray, queries: Sequence[str]):
    """Observe with the head pointed at ``point``; returns the observation and detections."""
    pan, tilt = head_angles_to(ctx, point)
    obs, _ = settle_head(ctx.robot, pan, tilt, HeadScanConfig(timeout=1.5))
    return obs, ctx.world_model.update(obs, queries)


def find_in_view(ctx: SkillContext, name: str, guess: np.ndarray, radius: float = 0.5, tries: int = 3):
    """Look toward ``guess`` (a little lower and higher on retries) until ``name`` is detected within
    ``radius`` of it; returns the observation and those detections (empty if never seen)."""
    obs = None
    for dz in (0.0, -0.1, 0.1)[:tries]:
        obs, detections = look_at(ctx, np.asarray(guess) + np.array([0.0, 0.0, dz]), [name])
        near = [d for d in detections
                if d.centroid is not None and np.linalg.norm(d.centroid[:2] - np.asarray(guess)[:2]) < radius]
        if near:
            return obs, near
    return obs, []


def stow_arm(ctx: SkillContext, holding: bool = False) -> None:
    """Arm in for driving. Empty-handed the wrist folds over the base; holding something, the
    wrist stays as it is (the object hangs clear beside the base) and the lift goes high enough
    for the object to pass over furniture."""
    joints = ctx.robot.proprioception().joints
    lift = max(joints.lift, 0.9) if holding else max(joints.lift, 0.35)
    ctx.robot.step(RobotCommand(lift=lift), duration=0.1)
    _wait(ctx, lambda j: abs(j.lift - lift) < 0.01, 6.0)
    if holding:
        ctx.robot.step(RobotCommand(arm=0.0), duration=0.1)
        _wait(ctx, lambda j: j.arm < 0.01, 6.0)
        return
    ctx.robot.step(RobotCommand(**STOW_ARM), duration=0.1)
    _wait(ctx, lambda j: j.arm < 0.01 and abs(j.wrist_yaw - STOW_ARM["wrist_yaw"]) < 0.05, 6.0)


def _wait(ctx: SkillContext, done, timeout: float) -> bool:
    t = 0.0
    while t < timeout:
        if done(ctx.robot.proprioception().joints):
            return True
        ctx.robot.step(duration=0.1)
        t += 0.1
    return False


def drive_to(ctx: SkillContext, goal: tuple[float, float, float], config: NavigationConfig | None = None,
             queries: Sequence[str] = ()) -> BasePath:
    """Plan on the robot's map and drive to ``goal``; look around and re-plan when blocked."""
    config = config or NavigationConfig()
    reason = ""
    for _ in range(config.replans + 1):
        planner = BasePlanner(ctx.world_model.grid(ctx.robot.proprioception().base_pose), config=config.planner)
        start = ctx.robot.proprioception().base_pose
        path = planner.plan(start, goal)
        if not path.ok:
            raise SkillFailure(f"unreachable: {path.reason}")
        result = PathFollower(ctx.robot).follow(path)
        if result.reached:
            return path
        reason = result.reason
        if "physics" in reason:
            raise SkillFailure(f"physics fault: {reason}")
        look_around(ctx, queries)
    raise SkillFailure(f"blocked: {reason} (after {config.replans} re-plans)")


def masked_scan(ctx: SkillContext, target: str, scan: HeadScanConfig) -> tuple[np.ndarray, PointCloud]:
    """Head scan (its views added to the maps): the odometry-frame points the detector marks as
    ``target`` and the whole merged cloud (odometry frame, with the "mask" channel)."""
    result = head_scan(ctx.robot, scan)
    for view in result.views:
        ctx.world_model.update(view)
    cloud = scan_cloud(result, scan, channels=mask_channel(ctx.world_model.detector, target, "mask"), frame="odom")
    return cloud.xyz[cloud.channels["mask"] >= 0.5], cloud
