"""Head looks: all around, toward a point, and a masked head scan, each adding what it sees to the
robot's world model. What every skill (heuristic or learned) and the executor look with.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from perception.pointcloud import PointCloud
from perception.scan import HeadScanConfig, head_scan, mask_channel, scan_cloud, settle_head
from skills.base import SkillContext
from worlds.joint_limits import HEAD_PAN_RANGE

HEAD_HEIGHT = 1.3
# All around at two tilts, far (furniture, the person) and near (table tops, the floor); the
# second row sweeps back the way the first came, so each view is a short turn from the last.
SEARCH_PANS = np.linspace(1.4, -3.8, 8)
SEARCH_POSES = tuple((pan, tilt) for tilt, pans in ((-0.3, SEARCH_PANS), (-0.7, SEARCH_PANS[::-1])) for pan in pans)
# How long (s) a look waits for the head to arrive and stand still: a swing across the whole pan
# range (5.2 rad) takes 2.9 s, and with 1.5 s the first view of each search row was taken
# halfway there (at pan -0.9 instead of 1.4), so the robot's left was never looked at. Settling
# ends the wait as soon as the head is there.
HEAD_SETTLE_TIMEOUT = 4.0
# Steeply down, all around: the floor within a metre of the base, which the search poses miss
# (where an object the gripper lost lies).
NEAR_FLOOR_POSES = tuple((pan, -1.1) for pan in SEARCH_PANS)


def observe_views(ctx: SkillContext, poses: Sequence[tuple[float, float]], queries: Sequence[str]) -> int:
    """Point the head at each (pan, tilt), update the world model; returns detections made."""
    config = HeadScanConfig(timeout=HEAD_SETTLE_TIMEOUT)
    found = 0
    for pan, tilt in poses:
        obs, _ = settle_head(ctx.robot, float(pan), float(tilt), config)
        found += len(ctx.world_model.update(obs, queries))
    return found


def look_around(ctx: SkillContext, queries: Sequence[str]) -> int:
    """Look all around (`SEARCH_POSES`) for ``queries``; returns detections made."""
    return observe_views(ctx, SEARCH_POSES, queries)


def head_angles_to(ctx: SkillContext, point: np.ndarray) -> tuple[float, float]:
    """Pan and tilt that point the head camera at ``point`` (odometry frame), approximately."""
    x, y, yaw = ctx.robot.proprioception().base_pose
    dx, dy = point[0] - x, point[1] - y
    local_x = math.cos(-yaw) * dx - math.sin(-yaw) * dy
    local_y = math.sin(-yaw) * dx + math.cos(-yaw) * dy
    pan = math.atan2(local_y, local_x)
    if pan > HEAD_PAN_RANGE[1]:
        pan -= 2 * math.pi
    tilt = -math.atan2(HEAD_HEIGHT - point[2], math.hypot(local_x, local_y))
    return float(np.clip(pan, *HEAD_PAN_RANGE)), float(np.clip(tilt, -1.5, 0.7))


def look_at(ctx: SkillContext, point: np.ndarray, queries: Sequence[str]):
    """Observe with the head pointed at ``point``; returns the observation and detections."""
    pan, tilt = head_angles_to(ctx, point)
    obs, _ = settle_head(ctx.robot, pan, tilt, HeadScanConfig(timeout=HEAD_SETTLE_TIMEOUT))
    return obs, ctx.world_model.update(obs, queries)


def masked_scan(ctx: SkillContext, target: str, scan: HeadScanConfig) -> tuple[np.ndarray, PointCloud]:
    """Head scan (its views added to the maps): the odometry-frame points the detector marks as
    ``target`` and the whole merged cloud (odometry frame, with the "mask" channel)."""
    result = head_scan(ctx.robot, scan)
    for view in result.views:
        ctx.world_model.update(view)
    cloud = scan_cloud(result, scan, channels=mask_channel(ctx.world_model.detector, target, "mask"), frame="odom")
    return cloud.xyz[cloud.channels["mask"] >= 0.5], cloud
