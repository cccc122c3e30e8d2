"""Episode recording: a robot proxy that tells sinks what happens, a rerun sink and an MP4 sink.

The proxy stands between the skills and the world. Skills drive it exactly like the world
(`skills.motion.follower.Robot`); each `step` and `observe` is forwarded and then reported to
the sinks, so recording needs no change in any skill. The executor reports plans and step
outcomes; a SLAP skill's result carries its attention and keyframes in the odometry frame, which
the rerun sink draws.

Timelines: everything is stamped with the simulation time ``sim_time`` (seconds).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Protocol

import numpy as np
import rerun as rr

from agent.executor import StepOutcome
from perception.pointcloud import deproject
from planner.grammar import Plan
from skills.world_model import WorldModel
from worlds.control import RobotCommand
from worlds.observation import Observation, Proprioception
from worlds.world import StepResult, World


class Sink(Protocol):
    """Something that wants to hear about an episode; every method may be a no-op."""

    def on_step(self, proprio: Proprioception, result: StepResult) -> None: ...

    def on_observation(self, obs: Observation) -> None: ...

    def on_plan(self, plan: Plan, round_: int) -> None: ...

    def on_outcome(self, outcome: StepOutcome, world_model: WorldModel | None) -> None: ...

    def close(self) -> None: ...


class RecordingRobot:
    """The world as skills see it, with every step and observation reported to ``sinks``.

    ``max_step`` (s) splits longer steps into pieces so that sinks sampling in time (the video)
    see the motion inside them; the command is applied once, then held, exactly as one long
    step would do, with the same number of physics steps, so the physics is the same.
    """

    def __init__(self, world: World, sinks: list[Sink], max_step: float | None = None) -> None:
        self.world = world
        self.sinks = sinks
        self.max_step = max_step

    def step(self, command: RobotCommand | None = None, duration: float | None = None) -> StepResult:
        duration = self.world.config.control_dt if duration is None else duration
        if self.max_step is None or duration <= self.max_step:
            return self._forward(command, duration)
        dt = self.world.model.opt.timestep
        total = max(1, round(duration / dt))
        per_piece = max(1, round(self.max_step / dt))
        collisions, done, first = 0, 0, True
        while done < total:
            n = min(per_piece, total - done)
            result = self._forward(command if first else None, n * dt)
            collisions += result.collision_steps
            done, first = done + n, False
            if result.fault is not None:
                break
        return replace(result, collision_steps=collisions)

    def _forward(self, command: RobotCommand | None, duration: float) -> StepResult:
        result = self.world.step(command, duration)
        proprio = self.world.proprioception()
        for sink in self.sinks:
            sink.on_step(proprio, result)
        return result

    def proprioception(self) -> Proprioception:
        return self.world.proprioception()

    def observe(self, gripper_camera: bool | None = None) -> Observation:
        obs = self.world.observe(gripper_camera)
        for sink in self.sinks:
            sink.on_observation(obs)
        return obs


STATUS_MARK = {True: "done", False: "FAILED"}


class RerunSink:
    """Writes a `.rrd` recording: head images, head point clouds, the base path over the occupancy
    map, the plan with each step's status, and a SLAP skill's attention (its top 5% voxels) and predicted
    keyframes, taken from the step's result details.

    The file is streamed as the episode runs and flushed on `close`, so an interrupted episode still
    leaves a valid recording of what happened up to the interruption.
    """

    def __init__(self, path: Path, application: str = "slap-stretch", cloud_stride: int = 8,
                 path_every: float = 0.2) -> None:
        self.path = Path(path)
        self._rec = rr.RecordingStream(application)
        self._rec.save(str(self.path))
        self._stride = max(1, cloud_stride)
        self._path_every = path_every
        self._path: list[tuple[float, float]] = []
        self._last_path_time = -np.inf
        self._plan_lines: list[str] = []
        self._status: list[str] = []

    def _at(self, t: float) -> None:
        self._rec.set_time("sim_time", duration=float(t))

    def on_step(self, proprio: Proprioception, result: StepResult) -> None:
        if proprio.time - self._last_path_time < self._path_every:
            return
        self._last_path_time = proprio.time
        x, y, _ = proprio.base_pose
        self._path.append((x, y))
        self._at(proprio.time)
        self._rec.log("world/robot/path", rr.LineStrips3D([[(px, py, 0.02) for px, py in self._path]],
                                                         colors=[(255, 140, 0)]))
        if result.fault:
            self._rec.log("log", rr.TextLog(f"physics fault: {result.fault}", level=rr.TextLogLevel.ERROR))

    def on_observation(self, obs: Observation) -> None:
        self._at(obs.proprio.time)
        head = obs.head
        self._rec.log("head/rgb", rr.Image(head.rgb).compress(jpeg_quality=80))
        millimetres = np.clip(np.rint(head.depth * 1000.0), 0, 65535).astype(np.uint16)
        self._rec.log("head/depth", rr.DepthImage(millimetres, meter=1000.0))
        cloud = deproject(head)
        keep = slice(None, None, self._stride)
        self._rec.log("world/head_cloud", rr.Points3D(cloud.xyz[keep], colors=cloud.rgb[keep], radii=0.01))

    def on_plan(self, plan: Plan, round_: int) -> None:
        self._plan_lines = plan.lines()
        self._status = ["pending"] * len(plan)
        self._rec.log("log", rr.TextLog(f"plan {round_}:\n" + "\n".join(self._plan_lines)))
        self._log_plan()

    def on_outcome(self, outcome: StepOutcome, world_model: WorldModel | None) -> None:
        if outcome.index < len(self._status):
            self._status[outcome.index] = STATUS_MARK[outcome.result.success]
        level = rr.TextLogLevel.INFO if outcome.result.success else rr.TextLogLevel.WARN
        text = f"{outcome.call}: {'ok' if outcome.result.success else outcome.result.reason}"
        self._rec.log("log", rr.TextLog(text, level=level))
        self._log_plan()
        details = outcome.result.details
        if details.get("attention_odom"):
            self._log_points("world/slap/attention", np.asarray(details["attention_odom"]), (255, 0, 0))
        if details.get("keyframes_odom"):
            self._rec.log("world/slap/keyframes", rr.LineStrips3D([np.asarray(details["keyframes_odom"])],
                                                                  colors=[(0, 200, 255)]))
        if world_model is not None:
            occ = world_model.occupancy
            ix, iy = np.nonzero(occ.occupied)
            centres = np.stack([occ.cell_centre(i, j) for i, j in zip(ix, iy, strict=True)]) if len(ix) else \
                np.zeros((0, 2))
            self._rec.log("world/map/occupied", rr.Points3D(np.c_[centres, np.zeros(len(centres))],
                                                            colors=[(90, 90, 90)], radii=0.025))

    def _log_plan(self) -> None:
        rows = [f"{i + 1}. {line}  [{status}]" for i, (line, status) in
                enumerate(zip(self._plan_lines, self._status, strict=True))]
        self._rec.log("plan", rr.TextDocument("\n".join(rows)))

    def _log_points(self, path: str, points: np.ndarray, colour: tuple[int, int, int]) -> None:
        self._rec.log(path, rr.Points3D(points, colors=[colour], radii=0.015))

    def close(self) -> None:
        self._rec.flush()
        self._rec.disconnect()


class VideoSink:
    """Writes an MP4 (H.264) of a third-person view that follows the robot, one frame every
    ``1/fps`` simulated seconds."""

    def __init__(self, path: Path, world: World, fps: int = 5) -> None:
        import av

        from worlds.visualize import ChaseCamera

        self.path = Path(path)
        self._camera = ChaseCamera(world)
        self._container = av.open(str(self.path), "w")
        self._stream = self._container.add_stream("libx264", rate=fps)
        self._stream.width, self._stream.height = 640, 360
        self._stream.pix_fmt = "yuv420p"
        self._period = 1.0 / fps
        self._next = 0.0
        self.frames = 0

    def on_step(self, proprio: Proprioception, result: StepResult) -> None:
        import av

        if proprio.time < self._next:
            return
        self._next = proprio.time + self._period
        frame = av.VideoFrame.from_ndarray(self._camera.render(), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def on_observation(self, obs: Observation) -> None:
        return None

    def on_plan(self, plan: Plan, round_: int) -> None:
        return None

    def on_outcome(self, outcome: StepOutcome, world_model: WorldModel | None) -> None:
        return None

    def close(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()
        self._camera.close()
