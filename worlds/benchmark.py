"""Simulator benchmark: world build time, physics real-time factor, head-camera frame rate.

Medians over several apartments. Physics is measured with the robot moving
(base turning in place, lift, head and wrist sweeping), so contacts, sleeping
objects and controllers are all in the loop.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import time
from dataclasses import asdict, dataclass

from worlds.control import RobotCommand
from worlds.world import make


@dataclass(frozen=True)
class WorldBenchConfig:
    """seeds: apartments measured (seeds 0..n-1); sim_seconds: simulated time per physics run;
    frames: head RGB-D+segmentation frames per render run."""

    seeds: int = 3
    split: str = "seen"
    sim_seconds: float = 10.0
    frames: int = 60

    def __post_init__(self) -> None:
        if self.seeds < 1 or self.frames < 1 or self.sim_seconds <= 0:
            raise ValueError("seeds and frames must be >= 1 and sim_seconds > 0")


@dataclass(frozen=True)
class WorldBenchResult:
    build_seconds: list[float]
    real_time_factor: list[float]
    idle_real_time_factor: list[float]
    head_fps: list[float]
    config: WorldBenchConfig
    machine: str

    def as_dict(self) -> dict:
        return {"build_s_median": statistics.median(self.build_seconds),
                "first_build_s": self.build_seconds[0],
                "real_time_factor_median": statistics.median(self.real_time_factor),
                "idle_real_time_factor_median": statistics.median(self.idle_real_time_factor),
                "head_rgbd_seg_fps_median": statistics.median(self.head_fps),
                "per_seed": {"build_s": self.build_seconds, "real_time_factor": self.real_time_factor,
                             "idle_real_time_factor": self.idle_real_time_factor, "head_fps": self.head_fps},
                "config": asdict(self.config), "machine": self.machine}

    def report_lines(self) -> list[str]:
        d = self.as_dict()
        return [f"world benchmark ({self.config.seeds} apartments, split {self.config.split}; {self.machine})",
                f"  build time          median {d['build_s_median']:.2f} s, first in process "
                f"{d['first_build_s']:.2f} s   (target < 3 s)",
                f"  physics, robot busy median {d['real_time_factor_median']:.1f}x real time   (target >= 10x)",
                f"  physics, robot idle median {d['idle_real_time_factor_median']:.1f}x real time",
                f"  head RGB+depth+seg  median {d['head_rgbd_seg_fps_median']:.1f}"
                " frames/s at 424x240   (target >= 60)"]


def _busy_command(t: float) -> RobotCommand:
    return RobotCommand(base_angular=0.6 * math.sin(0.5 * t), lift=0.5 + 0.2 * math.sin(t),
                        head_pan=-1.5 + 1.0 * math.sin(0.7 * t), head_tilt=-0.6 + 0.2 * math.sin(1.3 * t),
                        wrist_yaw=2.5 + 0.5 * math.sin(t))


def run_world_benchmark(config: WorldBenchConfig) -> WorldBenchResult:
    builds, busy, idle, fps = [], [], [], []
    for seed in range(config.seeds):
        t0 = time.perf_counter()
        world = make(seed=seed, split=config.split, render_gripper_camera=False)
        builds.append(time.perf_counter() - t0)
        with world:
            world.step(duration=1.0)
            steps = round(config.sim_seconds / world.config.control_dt)
            t0 = time.perf_counter()
            for _ in range(steps):
                world.step()
            idle.append(config.sim_seconds / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            for _ in range(steps):
                world.step(_busy_command(world.time))
            busy.append(config.sim_seconds / (time.perf_counter() - t0))
            world.observe()
            t0 = time.perf_counter()
            for _ in range(config.frames):
                world.observe()
            fps.append(config.frames / (time.perf_counter() - t0))
    machine = f"{platform.machine()}, {os.cpu_count()} CPUs, MUJOCO_GL={os.environ.get('MUJOCO_GL', 'egl')}"
    return WorldBenchResult(builds, busy, idle, fps, config, machine)
