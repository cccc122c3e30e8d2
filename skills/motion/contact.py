"""Feeling a surface with the lift: lower it in small steps until it falls behind its setpoint.

The Stretch's lift is position-controlled and stiff. A held tool commanded a few millimetres
below a surface it cannot see precisely would press tens of newtons; lowered step by step, the
first step that leaves the lift lagging its setpoint by more than its free-motion lag (plus
``lag``) is contact, at a force of a few newtons. The wiping skills (heuristic and learned) press
their tools this way, so the surface's estimated height only decides where the slow descent starts.
"""

from __future__ import annotations

from dataclasses import dataclass

from skills.motion.follower import Robot
from worlds.control import RobotCommand


@dataclass(frozen=True)
class TouchConfig:
    """step: m the lift's setpoint goes down per ``tick`` (s); lag: m past the free-motion lag
    at which the lift counts as bearing on something."""

    step: float = 0.0005
    tick: float = 0.03
    lag: float = 0.00015

    def __post_init__(self) -> None:
        if min(self.step, self.tick, self.lag) <= 0:
            raise ValueError(f"step, tick and lag must be > 0, got {self.step}, {self.tick}, {self.lag}")


def lower_until_contact(robot: Robot, lowest: float, config: TouchConfig | None = None) -> float | None:
    """Lower the lift from where it stands, at most to ``lowest`` (m, the lift's joint value),
    until contact; then hold the setpoint ``lag`` under where the lift stopped (felt one step
    late, the press could otherwise already be several times too hard). Returns the lift's
    position at contact, or None when it reached ``lowest`` without meeting anything."""
    cfg = config or TouchConfig()
    setpoint = robot.proprioception().joints.lift
    robot.step(RobotCommand(lift=setpoint), duration=0.1)
    free = robot.proprioception().joints.lift - setpoint
    while setpoint > lowest:
        setpoint -= cfg.step
        robot.step(RobotCommand(lift=setpoint), duration=cfg.tick)
        lift = robot.proprioception().joints.lift
        if lift - setpoint - free > cfg.lag:
            robot.step(RobotCommand(lift=lift - free - cfg.lag), duration=0.1)
            return lift
    return None
