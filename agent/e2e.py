"""End-to-end evaluation: multi-step instructions in seeded apartments, judged by the world.

Task set: `agent/data/e2e_tasks.jsonl`, one task a line with an id, an instruction and its
ground-truth plan; the tasks, their validity rules and their goal are the ``e2e/*`` tasks of
`agent.eval_tasks` (invalid episodes are reported and left out of the rates).

Success is always judged on the ground-truth plan's goal, so with ``plans="inferred"`` a wrong
plan from the planner fails the episode even if it executes well. A plan that needs a verb with no
available skill (heuristic-only runs have no learned skills) fails with that reason; it is not
invalid, which is how the paper's end-to-end table compares heuristic-only and SLAP skills.

An exception other than the skills' reported failures (a bug) fails its episode with the
reason ``internal error: <type>: <message>`` and its traceback on stderr; the evaluation goes
on, so one episode cannot discard hours of others.
"""

from __future__ import annotations

import statistics
import time
from collections import Counter
from dataclasses import asdict, dataclass, field

from agent.episode import BadTaskInput, TaskConfig, TaskRecord, run_task
from agent.errors import error_summary, internal_error
from agent.eval_tasks import Invalid, PlanTask
from agent.executor import ExecutorConfig
from agent.fanout import Job, error_line
from agent.skill_choice import SkillChoice, build_registry, load_policy
from agent.skill_eval import failure_label, wilson_interval
from skills.base import SkillRegistry
from skills.failures import FailureKind, describe
from worlds.world import World, make

PLAN_SOURCES = ("gt", "inferred")
@dataclass(frozen=True)
class E2EConfig:
    """Fields:
        plans: "gt" executes the ground-truth plan; "inferred" asks the planner.
        split: apartment split ("unseen" for the reported figures).
        detector_noise: the detector's noise model (on for the reported figures).
        skills: which implementation runs each verb.
        executor: retries and replanning.
    """

    plans: str = "gt"
    split: str = "unseen"
    detector_noise: bool = True
    skills: SkillChoice = field(default_factory=lambda: SkillChoice(learned=False))
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)

    def __post_init__(self) -> None:
        if self.plans not in PLAN_SOURCES:
            raise ValueError(f"plans must be one of {', '.join(PLAN_SOURCES)}, got {self.plans!r}")


@dataclass
class E2ERecord:
    """One (task, seed) episode. ``kind`` and ``failed_step`` say what ended a failed episode:
    the kind of the last failed call and its verb, or an evaluation kind (the goal unmet after
    every call ran, the plan rejected, the step limit, an internal error with its traceback)."""

    task: str
    instruction: str
    seed: int
    valid: bool
    success: bool
    reason: str
    steps: list[dict]
    failures_by_verb: dict[str, int]
    sim_seconds: float
    wall_seconds: float
    kind: str = ""
    failed_step: str = ""
    traceback: str = ""

    @property
    def key(self) -> str:
        return episode_key(self.task, self.seed)


def episode_key(task: str, seed: int) -> str:
    return f"{task}/{seed}"


def run_episode(config: E2EConfig, task: PlanTask, seed: int, planner=None, registry: SkillRegistry | None = None
                ) -> E2ERecord:
    """One (task, seed) episode; no state is shared between episodes. ``registry`` (default: built
    from ``config.skills``) is made fresh for each episode by the caller that passes it."""
    t0 = time.perf_counter()
    try:
        world = make(seed=seed, split=config.split)
    except RuntimeError as err:
        return E2ERecord(task.id, task.instruction, seed, False, False, f"apartment: {err}", [], {}, 0.0,
                         time.perf_counter() - t0)
    with world:
        try:
            return _episode_in(world, config, task, seed, planner, t0, registry)
        except Exception as err:  # noqa: BLE001 - one episode's bug must not discard the evaluation
            return E2ERecord(task.id, task.instruction, seed, True, False,
                             describe(FailureKind.INTERNAL_ERROR, error_summary(err)), [], {}, 0.0,
                             time.perf_counter() - t0, FailureKind.INTERNAL_ERROR.value, traceback=internal_error(err))


def _ending(record: TaskRecord, max_steps: int) -> tuple[FailureKind, str]:
    """What ended a failed episode: (kind, verb of the failed call or "")."""
    if record.completed:
        return FailureKind.GOAL_UNMET, ""
    failed = [s for s in record.steps if not s["success"]]
    if len(record.steps) >= max_steps and (not failed or failed[-1] is not record.steps[-1]):
        return FailureKind.STEP_LIMIT, ""
    if not failed:
        return FailureKind.GOAL_UNMET, ""
    last = failed[-1]
    return FailureKind(last["kind"]) if last["kind"] else FailureKind.INTERNAL_ERROR, last["verb"]


def _episode_in(world: World, config: E2EConfig, task: PlanTask, seed: int, planner, t0: float,
                registry: SkillRegistry | None = None) -> E2ERecord:
    world.step(duration=0.5)
    setup = task.set_up(world)
    if isinstance(setup, Invalid):
        return E2ERecord(task.id, task.instruction, seed, False, False, setup.reason, [], {}, 0.0,
                         time.perf_counter() - t0)
    instruction, plan = setup.instruction, setup.plan
    task_config = TaskConfig(instruction=instruction, seed=seed, split=config.split,
                             plan_text=plan if config.plans == "gt" else None, gold_plan=plan,
                             detector_noise=config.detector_noise, executor=config.executor, skills=config.skills)
    try:
        record = run_task(task_config, planner if config.plans == "inferred" else None, world=world,
                          registry=registry)
    except BadTaskInput as err:
        return E2ERecord(task.id, instruction, seed, True, False, describe(FailureKind.REJECTED, str(err)), [], {},
                         0.0, time.perf_counter() - t0, FailureKind.REJECTED.value)
    if record.success:
        return E2ERecord(task.id, instruction, seed, True, True, "", record.steps, record.failures_by_verb,
                         record.sim_seconds, time.perf_counter() - t0)
    unmet = [c["condition"] for c in record.verdict if not c["satisfied"]]
    kind, step = _ending(record, config.executor.max_steps)
    reason = record.stop_reason or "the goal does not hold at the end" + (f" (not: {', '.join(unmet)})" if unmet
                                                                          else "")
    return E2ERecord(task.id, instruction, seed, True, False, reason, record.steps, record.failures_by_verb,
                     record.sim_seconds, time.perf_counter() - t0, kind.value, step)


def _rate(records: list[E2ERecord]) -> dict:
    valid = [r for r in records if r.valid]
    wins = sum(r.success for r in valid)
    low, high = wilson_interval(wins, len(valid))
    return {"episodes": len(records), "valid": len(valid), "successes": wins,
            "success_rate": wins / len(valid) if valid else 0.0, "ci95": [low, high]}


def summarize(records: list[E2ERecord]) -> dict:
    """Overall and per-task success with 95% Wilson intervals; failed episodes counted by what
    ended them (the failed call's verb and kind, or the evaluation's kind); every failed attempt
    (retries included) counted by verb and kind, and by verb alone."""
    by_task: dict[str, list[E2ERecord]] = {}
    for r in records:
        by_task.setdefault(r.task, []).append(r)
    failures: Counter[str] = Counter()
    attempts: Counter[str] = Counter()
    for r in records:
        failures.update(r.failures_by_verb)
        attempts.update(failure_label(s["verb"], s["kind"] or "unknown")
                        for s in r.steps if not s["success"])
    endings = Counter(failure_label(r.failed_step, r.kind) for r in records if r.valid and not r.success)
    walls = [r.wall_seconds for r in records if r.valid]
    return {"overall": _rate(records), "by_task": {t: _rate(rs) for t, rs in by_task.items()},
            "failures_by_kind": dict(endings.most_common()),
            "failed_attempts_by_kind": dict(attempts.most_common()),
            "failures_by_verb": dict(failures.most_common()),
            "invalid": dict(Counter(r.reason for r in records if not r.valid).most_common()),
            "median_wall_seconds": statistics.median(walls) if walls else 0.0}


def record_dict(record: E2ERecord) -> dict:
    return {"key": record.key, **asdict(record)}


def record_from_dict(row: dict) -> E2ERecord:
    fields = E2ERecord.__dataclass_fields__
    return E2ERecord(**{k: v for k, v in row.items() if k in fields})


class E2EEpisodes:
    """The `agent.fanout` runner of the end-to-end evaluation: a job is a (task, seed). The
    planner (inferred plans) and the SLAP policy load once per process, in `start`; each episode
    gets a fresh skill registry around that policy."""

    def __init__(self, config: E2EConfig, tasks: list[PlanTask]) -> None:
        self.config = config
        self.tasks = {t.id: t for t in tasks}
        self._planner = None
        self._policy = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_planner": None, "_policy": None}

    def jobs(self, seeds: range) -> list[Job]:
        return [Job(episode_key(t, s), (t, s)) for t in self.tasks for s in seeds]

    def start(self) -> None:
        if self.config.plans == "inferred" and self._planner is None:
            from planner.llm_planner import Planner

            self._planner = Planner()
        if self._policy is None:
            self._policy = load_policy(self.config.skills)

    def run(self, job: Job) -> dict:
        task_id, seed = job.args
        registry = build_registry(self.config.skills, self._policy)
        return record_dict(run_episode(self.config, self.tasks[task_id], seed, self._planner, registry))

    def failed(self, job: Job, error: str) -> dict:
        task_id, seed = job.args
        return record_dict(E2ERecord(task_id, self.tasks[task_id].instruction, seed, True, False,
                                     describe(FailureKind.INTERNAL_ERROR, error_line(error)), [], {}, 0.0, 0.0,
                                     FailureKind.INTERNAL_ERROR.value, traceback=error))
