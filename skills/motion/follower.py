"""Following a base path on a differential drive: turn in place, drive straight, turn to the goal.

Closed loop on odometry at the world's control rate. It stops and reports as
soon as the base touches something or stops making progress, so the caller can
update its map and replan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from skills.motion.base_planner import BasePath
from worlds.control import RobotCommand
from worlds.geometry import wrap_angle
from worlds.observation import Observation, Proprioception
from worlds.world import StepResult


class Robot(Protocol):
    """What skills drive: commands in, observations out (no ground truth)."""

    def step(self, command: RobotCommand | None = None, duration: float | None = None) -> StepResult: ...

    def proprioception(self) -> Proprioception: ...

    def observe(self, gripper_camera: bool | None = None) -> Observation: ...


@dataclass(frozen=True)
class FollowerConfig:
    """Gains and tolerances. Speeds in m/s and rad/s, tolerances in m and rad, times in s."""

    max_linear: float = 0.4
    max_angular: float = 1.2
    heading_gain: float = 2.5
    distance_gain: float = 1.5
    position_tolerance: float = 0.04
    heading_tolerance: float = math.radians(2.0)
    realign_heading: float = math.radians(25.0)
    stall_time: float = 3.0
    control_dt: float = 0.05

    def __post_init__(self) -> None:
        if min(self.max_linear, self.max_angular, self.position_tolerance, self.heading_tolerance) <= 0:
            raise ValueError("speeds and tolerances must be positive")


@dataclass(frozen=True)
class FollowResult:
    """reached: the final pose is within tolerance; otherwise ``reason`` says what stopped it;
    ``fault``: what stopped it was a physics fault (the episode is over, so callers must not
    re-plan around it as around an obstacle)."""

    reached: bool
    reason: str
    pose: tuple[float, float, float]
    elapsed: float
    fault: bool = False


class _Stopped(Exception):
    def __init__(self, reason: str, fault: bool = False) -> None:
        super().__init__(reason)
        self.reason = reason
        self.fault = fault


class PathFollower:
    def __init__(self, robot: Robot, config: FollowerConfig | None = None) -> None:
        self.robot = robot
        self.config = config or FollowerConfig()

    def follow(self, path: BasePath) -> FollowResult:
        if not path.ok:
            return FollowResult(False, f"no path: {path.reason}", self._pose(), 0.0)
        t0 = self.robot.proprioception().time
        try:
            for (x0, y0, _), (x1, y1, heading) in zip(path.waypoints, path.waypoints[1:], strict=False):
                self._turn_to(heading)
                if math.hypot(x1 - x0, y1 - y0) > self.config.position_tolerance:
                    self._drive_to(x1, y1)
            self._turn_to(path.waypoints[-1][2])
        except _Stopped as stop:
            if not stop.fault:
                self.robot.step(RobotCommand(), duration=0.3)
            return FollowResult(False, stop.reason, self._pose(), self.robot.proprioception().time - t0, stop.fault)
        self.robot.step(RobotCommand(), duration=0.3)
        x, y, yaw = self._pose()
        gx, gy, gyaw = path.waypoints[-1]
        reached = (math.hypot(gx - x, gy - y) <= 1.5 * self.config.position_tolerance
                   and abs(wrap_angle(gyaw - yaw)) <= 2 * self.config.heading_tolerance)
        elapsed = self.robot.proprioception().time - t0
        return FollowResult(reached, "" if reached else "ended off the goal", (x, y, yaw), elapsed)

    def _pose(self) -> tuple[float, float, float]:
        return self.robot.proprioception().base_pose

    def _step(self, linear: float, angular: float, progress: list) -> None:
        result = self.robot.step(RobotCommand(base_linear=linear, base_angular=angular),
                                 duration=self.config.control_dt)
        if result.fault:
            raise _Stopped(result.fault, fault=True)
        if result.collision_steps:
            raise _Stopped("the base touched an obstacle")
        progress[1] += self.config.control_dt
        if progress[1] > self.config.stall_time + progress[0]:
            raise _Stopped("no progress")

    def _turn_to(self, heading: float) -> None:
        c = self.config
        budget = [abs(wrap_angle(heading - self._pose()[2])) / (0.5 * c.max_angular), 0.0]
        while True:
            err = wrap_angle(heading - self._pose()[2])
            if abs(err) < c.heading_tolerance:
                return
            w = max(-c.max_angular, min(c.max_angular, c.heading_gain * err))
            if abs(w) < 0.1:
                w = math.copysign(0.1, err)
            self._step(0.0, w, budget)

    def _drive_to(self, gx: float, gy: float) -> None:
        c = self.config
        x, y, _ = self._pose()
        sx, sy = x, y
        seg = math.hypot(gx - sx, gy - sy)
        budget = [seg / (0.5 * c.max_linear), 0.0]
        ux, uy = (gx - sx) / seg, (gy - sy) / seg
        # Backwards when the body faces away from the segment (leaving a tight start or goal).
        direction = 1.0 if math.cos(math.atan2(uy, ux) - self._pose()[2]) >= 0 else -1.0
        while True:
            x, y, yaw = self._pose()
            along = (x - sx) * ux + (y - sy) * uy
            remaining = seg - along
            if remaining < c.position_tolerance:
                return
            # Aim at a point ahead on the segment: holds the line despite small heading errors.
            look = min(seg, along + 0.3)
            tx, ty = sx + look * ux, sy + look * uy
            aim = math.atan2(ty - y, tx - x) if direction > 0 else math.atan2(y - ty, x - tx)
            err = wrap_angle(aim - yaw)
            if abs(err) > c.realign_heading:
                self._turn_to(aim)
                continue
            v = direction * min(c.max_linear, c.distance_gain * remaining + 0.05)
            self._step(v, max(-c.max_angular, min(c.max_angular, c.heading_gain * err)), budget)
