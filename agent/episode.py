"""One task episode: instruction (or plan) in, the world's verdict out.

`run_task` is a function of (config, planner) -> `TaskRecord` with no shared state, so `agent run`
and the end-to-end evaluation use the same code and episodes can fan out over processes.

Order of work, chosen so that bad input never moves the robot: plan (a planner refusal or a
malformed plan file is `BadTaskInput`), build the apartment, check the plan against the skill
registry, the vocabulary and the apartment's inventory (`BadTaskInput` again), and only then
execute. After the last step the physics settles and the goal conditions of the judged plan
(`agent.goals`) are evaluated by the world's success checks.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from agent.executor import (
    ExecutionReport,
    Executor,
    ExecutorConfig,
    PlannerReplanner,
    PlanRejected,
    ResumeReplanner,
    StepOutcome,
    load_plan,
)
from agent.goals import ApartmentNouns, goal_conditions, judge
from agent.recording import RecordingRobot, RerunSink, Sink, VideoSink
from agent.skill_choice import SkillChoice, build_registry
from perception.detector import DetectorConfig, NoiseModel
from planner.gate import PlannerInputError
from planner.grammar import Plan, SkillCodeError
from skills.base import SkillRegistry
from skills.context import context_for
from worlds.control import RobotCommand
from worlds.world import World, make

SPLITS = ("seen", "unseen")
VIDEO_FPS = 5
VIDEO_PERIOD = 1.0 / VIDEO_FPS


class BadTaskInput(ValueError):
    """The instruction or plan cannot be run; nothing has moved."""


@dataclass(frozen=True)
class TaskConfig:
    """One episode.

    Fields:
        instruction: what the user said; may be empty only when ``plan_text`` is given.
        seed, split: which apartment ("seen" or "unseen" ranges and distractors).
        plan_text: skill code to run instead of asking the planner (a plan file's contents).
        gold_plan: skill code whose goal the verdict judges (the end-to-end evaluation's ground
            truth); None judges the executed plan's own goal.
        detector_noise: the detector's noise model on (the default, as the issue asks) or off.
        executor: retries and replanning limits.
        skills: which implementation runs each verb.
        record, video: optional `.rrd` and `.mp4` outputs.
        settle_seconds: simulated time the physics settles before the verdict.
    """

    instruction: str = ""
    seed: int = 0
    split: str = "seen"
    plan_text: str | None = None
    gold_plan: str | None = None
    detector_noise: bool = True
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    skills: SkillChoice = field(default_factory=SkillChoice)
    record: Path | None = None
    video: Path | None = None
    settle_seconds: float = 1.0

    def __post_init__(self) -> None:
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if self.plan_text is None and not self.instruction.strip():
            raise BadTaskInput("the instruction is empty: say what to do, e.g. \"put away the bottle\"")
        if self.settle_seconds <= 0:
            raise ValueError(f"settle_seconds must be positive, got {self.settle_seconds}")


@dataclass
class TaskRecord:
    """What happened in one episode, JSON-ready through `to_dict`. ``plans``: as run (in the
    executor's hands-free order); ``planned``: as the planner or the plan file gave them."""

    instruction: str
    seed: int
    split: str
    plans: list[list[str]]
    steps: list[dict]
    completed: bool
    stop_reason: str
    verdict: list[dict]
    success: bool
    planning_seconds: float
    sim_seconds: float
    wall_seconds: float
    interrupted: bool = False
    failures_by_verb: dict[str, int] = field(default_factory=dict)
    planned: list[list[str]] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def json_safe(value, max_items: int = 64):
    """``value`` with numpy arrays and scalars as plain lists and numbers, so a skill's details can
    go into the run's JSON; arrays longer than ``max_items`` (clouds, score maps) become a
    "<array shape>" note: the JSON is a log to read, the recording holds the data."""
    if isinstance(value, dict):
        return {str(k): json_safe(v, max_items) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        if len(value) > max_items:
            return f"<{len(value)} items>"
        return [json_safe(v, max_items) for v in value]
    if isinstance(value, np.ndarray):
        if value.size > max_items:
            return f"<array {tuple(value.shape)}>"
        return json_safe(value.tolist(), max_items)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def outcome_dict(o: StepOutcome) -> dict:
    r = o.result
    return {"plan": o.plan_round, "step": o.index + 1, "attempt": o.attempt + 1, "call": str(o.call),
            "verb": str(o.call.verb),
            "success": r.success, "kind": r.kind.value if r.kind is not None else "", "reason": r.reason,
            "sim_seconds": round(r.sim_seconds, 3),
            "wall_seconds": round(r.wall_seconds, 3), "details": json_safe(r.details)}


def plan_for(config: TaskConfig, planner) -> tuple[Plan, float]:
    """The plan to execute and the seconds it took to get it; `BadTaskInput` when there is none."""
    started = time.perf_counter()
    if config.plan_text is not None:
        try:
            return load_plan(config.plan_text), time.perf_counter() - started
        except SkillCodeError as err:
            raise BadTaskInput(f"the plan is not valid skill code: {err}") from None
    if planner is None:
        raise ValueError("no plan given and no planner to make one")
    try:
        plan = planner.plan(config.instruction)
    except PlannerInputError as err:
        raise BadTaskInput(str(err)) from None
    return plan, time.perf_counter() - started


def stop_robot(world: World, seconds: float = 0.5) -> None:
    """Zero the base velocity and hold every joint where it is now, for long enough that the
    acceleration-limited base (1 m/s^2 from at most 0.4 m/s) comes to rest."""
    if world.fault is not None:
        return
    js = world.joint_state()
    world.step(RobotCommand(0.0, 0.0, lift=js.lift, arm=js.arm, wrist_yaw=js.wrist_yaw, wrist_pitch=js.wrist_pitch,
                            wrist_roll=js.wrist_roll, gripper=js.gripper, head_pan=js.head_pan,
                            head_tilt=js.head_tilt), seconds)


def _sinks(config: TaskConfig, world: World) -> list[Sink]:
    sinks: list[Sink] = []
    if config.record is not None:
        sinks.append(RerunSink(config.record))
    if config.video is not None:
        sinks.append(VideoSink(config.video, world, fps=VIDEO_FPS))
    return sinks


def run_task(config: TaskConfig, planner=None, on_plan: Callable[[Plan, int], None] | None = None,
             on_outcome: Callable[[StepOutcome], None] | None = None, *, world: World | None = None,
             registry: SkillRegistry | None = None) -> TaskRecord:
    """Plan, check, execute and judge one episode. `BadTaskInput` means the robot never moved.

    ``world`` (default: the apartment of ``config.seed`` and ``config.split``) and ``registry``
    (default: built from ``config.skills``) can be given for experiments and tests.

    On Ctrl-C the robot is stopped, the recordings are closed (still valid) and the
    KeyboardInterrupt propagates with the partial record attached as ``record``.
    """
    wall0 = time.perf_counter()
    plan, planning_seconds = plan_for(config, planner)
    owned = world is None
    world = world or make(seed=config.seed, split=config.split)
    try:
        return _run_in(world, plan, planning_seconds, wall0, config, planner, on_plan, on_outcome, registry)
    finally:
        if owned:
            world.close()


def _checked_executor(plan: Plan, config: TaskConfig, planner, registry: SkillRegistry | None,
                      inventory: set[str]) -> tuple[Executor, Plan]:
    """The executor for ``plan`` and the plan whose goal is judged, once the plan has passed the
    checks against the skills and the apartment (`BadTaskInput` otherwise: nothing moved)."""
    try:
        registry = registry or build_registry(config.skills)
    except ValueError as err:
        raise BadTaskInput(str(err)) from None
    replanner = (ResumeReplanner(plan) if config.plan_text is not None
                 else PlannerReplanner(planner) if planner is not None else None)
    executor = Executor(registry, config.executor, replanner=replanner)
    try:
        executor.check(plan, inventory)
        return executor, load_plan(config.gold_plan) if config.gold_plan else plan
    except (PlanRejected, SkillCodeError) as err:
        raise BadTaskInput(str(err)) from None


def _run_in(world: World, plan: Plan, planning_seconds: float, wall0: float, config: TaskConfig, planner,
            on_plan, on_outcome, registry: SkillRegistry | None) -> TaskRecord:
    nouns = ApartmentNouns(world.ground_truth())
    executor, judged = _checked_executor(plan, config, planner, registry, nouns.all())
    sinks = _sinks(config, world)
    robot = RecordingRobot(world, sinks, max_step=VIDEO_PERIOD if config.video is not None else None)
    noise = NoiseModel() if config.detector_noise else NoiseModel.off()
    ctx = context_for(world, DetectorConfig(noise=noise, seed=config.seed), robot=robot)

    def plan_started(p: Plan, round_: int) -> None:
        for s in sinks:
            s.on_plan(p, round_)
        if on_plan is not None:
            on_plan(p, round_)

    def outcome(o: StepOutcome) -> None:
        for s in sinks:
            s.on_outcome(o, ctx.world_model)
        if on_outcome is not None:
            on_outcome(o)

    sim0 = world.time
    try:
        report = executor.run(plan, ctx, config.instruction, on_outcome=outcome, on_plan=plan_started,
                              inventory=nouns.all())
    except KeyboardInterrupt as interrupt:
        stop_robot(world)
        for s in sinks:
            s.close()
        partial: ExecutionReport = getattr(interrupt, "report", ExecutionReport(plans=[plan], interrupted=True))
        interrupt.record = _record(config, partial, [], False, planning_seconds, world.time - sim0, wall0)
        raise
    if world.fault is None:
        world.step(RobotCommand(), config.settle_seconds)
    for s in sinks:
        s.close()
    if world.fault is not None:
        verdict, ok = [{"condition": "physics stayed valid", "satisfied": False, "reason": world.fault}], False
    else:
        v = judge(world.ground_truth(), goal_conditions(judged))
        verdict = [{"condition": str(r.condition), "satisfied": r.satisfied, "reason": r.reason} for r in v.results]
        ok = v.success
    return _record(config, report, verdict, ok, planning_seconds, world.time - sim0, wall0)


def _record(config: TaskConfig, report: ExecutionReport, verdict: list[dict], success: bool,
            planning_seconds: float, sim_seconds: float, wall0: float) -> TaskRecord:
    return TaskRecord(config.instruction, config.seed, config.split, [p.lines() for p in report.plans],
                      [outcome_dict(o) for o in report.outcomes], report.completed, report.stop_reason, verdict,
                      success, round(planning_seconds, 3), round(sim_seconds, 3),
                      round(time.perf_counter() - wall0, 3), report.interrupted, report.failures_by_verb,
                      [p.lines() for p in report.planned])
