"""End-to-end evaluation: multi-step instructions in seeded apartments, judged by the world.

Task set: `agent/data/e2e_tasks.jsonl`, one task a line with an id, an instruction and its
ground-truth plan (skill code lines). ``{in_hand}`` in a task stands for the object the person
holds in that apartment; such a task is valid only where the person holds something, and a task
that hands something over is valid only where the person's hand is empty (one hand, one object).

Episode validity (invalid episodes are reported and left out of the rates, as in the skill
evaluation): every noun of the ground-truth plan exists in the apartment, placeholders resolve,
and the goal does not already hold at the start (e.g. "put the apple on the coffee table" where
it already lies there).

Success is always judged on the ground-truth plan's goal, so with ``plans="inferred"`` a wrong
plan from the planner fails the episode even if it executes well. A plan that needs a verb with no
available skill (heuristic-only runs have no learned skills) fails with that reason; it is not
invalid, which is how the paper's end-to-end table compares heuristic-only and SLAP skills.

An exception other than the skills' reported failures (a bug) fails its episode with the
reason ``internal error: <type>: <message>`` and its traceback on stderr; the evaluation goes
on, so one episode cannot discard hours of others.
"""

from __future__ import annotations

import json
import statistics
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

from agent.episode import BadTaskInput, TaskConfig, run_task
from agent.errors import internal_error
from agent.executor import ExecutorConfig, load_plan
from agent.goals import ApartmentNouns, goal_conditions, judge
from agent.skill_choice import SkillChoice
from agent.skill_eval import wilson_interval
from planner.grammar import SkillCodeError
from worlds.world import World, make

PLAN_SOURCES = ("gt", "inferred")
IN_HAND = "{in_hand}"


@dataclass(frozen=True)
class E2ETask:
    """One instruction of the task set with its ground-truth plan."""

    id: str
    instruction: str
    plan: tuple[str, ...]

    @property
    def verbs(self) -> tuple[str, ...]:
        return tuple(line.split("(", 1)[0] for line in self.plan)


def load_tasks(path: Path | None = None) -> list[E2ETask]:
    """The task set (default: the shipped one); a malformed line is a ValueError naming it."""
    text = path.read_text() if path is not None else \
        resources.files("agent").joinpath("data/e2e_tasks.jsonl").read_text()
    tasks = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            task = E2ETask(str(row["id"]), str(row["instruction"]), tuple(row["plan"]))
            load_plan("\n".join(task.plan).replace(IN_HAND, "cup"))
        except (json.JSONDecodeError, KeyError, TypeError, SkillCodeError) as err:
            raise ValueError(f"task file line {n}: {err}; expected {{\"id\", \"instruction\", \"plan\": [calls]}}") \
                from None
        tasks.append(task)
    if not tasks:
        raise ValueError("the task file has no tasks")
    return tasks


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


def _person_holds(world: World) -> str | None:
    truth = world.ground_truth()
    nouns = ApartmentNouns(truth)
    from worlds import success

    for category, name in nouns.objects.items():
        if success.object_in_hand(truth, name):
            return category
    return None


def _instantiate(task: E2ETask, world: World) -> tuple[str, str] | str:
    """(instruction, plan text) for this apartment, or the reason the episode is invalid."""
    instruction, plan = task.instruction, "\n".join(task.plan)
    if IN_HAND in instruction or IN_HAND in plan:
        held = _person_holds(world)
        if held is None:
            return "the person holds nothing here"
        instruction, plan = instruction.replace(IN_HAND, held), plan.replace(IN_HAND, held)
    elif any(c.verb == "hand_over" for c in load_plan(plan)) and (held := _person_holds(world)) is not None:
        return f"the person's hand is full (it holds the {held})"
    nouns = ApartmentNouns(world.ground_truth())
    missing = sorted({c.arg for c in load_plan(plan) if not nouns.has(c.arg)})
    if missing:
        return f"the apartment has no {', '.join(missing)}"
    if judge(world.ground_truth(), goal_conditions(load_plan(plan))).success:
        return "the goal already holds at the start"
    return instruction, plan


def run_episode(config: E2EConfig, task: E2ETask, seed: int, planner=None) -> E2ERecord:
    """One (task, seed) episode; no state is shared between episodes."""
    t0 = time.perf_counter()
    try:
        world = make(seed=seed, split=config.split)
    except RuntimeError as err:
        return E2ERecord(task.id, task.instruction, seed, False, False, f"apartment: {err}", [], {}, 0.0,
                         time.perf_counter() - t0)
    with world:
        try:
            return _episode_in(world, config, task, seed, planner, t0)
        except Exception as err:  # noqa: BLE001 - one episode's bug must not discard the evaluation
            return E2ERecord(task.id, task.instruction, seed, True, False, internal_error(err), [], {}, 0.0,
                             time.perf_counter() - t0)


def _episode_in(world: World, config: E2EConfig, task: E2ETask, seed: int, planner, t0: float) -> E2ERecord:
    world.step(duration=0.5)
    setup = _instantiate(task, world)
    if isinstance(setup, str):
        return E2ERecord(task.id, task.instruction, seed, False, False, setup, [], {}, 0.0,
                         time.perf_counter() - t0)
    instruction, plan = setup
    task_config = TaskConfig(instruction=instruction, seed=seed, split=config.split,
                             plan_text=plan if config.plans == "gt" else None, gold_plan=plan,
                             detector_noise=config.detector_noise, executor=config.executor, skills=config.skills)
    try:
        record = run_task(task_config, planner if config.plans == "inferred" else None, world=world)
    except BadTaskInput as err:
        return E2ERecord(task.id, instruction, seed, True, False, f"rejected: {err}", [], {}, 0.0,
                         time.perf_counter() - t0)
    unmet = [c["condition"] for c in record.verdict if not c["satisfied"]]
    reason = "" if record.success else (record.stop_reason or "the goal does not hold at the end"
                                        + (f" (not: {', '.join(unmet)})" if unmet else ""))
    return E2ERecord(task.id, instruction, seed, True, record.success, reason, record.steps,
                     record.failures_by_verb, record.sim_seconds, time.perf_counter() - t0)


def _rate(records: list[E2ERecord]) -> dict:
    valid = [r for r in records if r.valid]
    wins = sum(r.success for r in valid)
    low, high = wilson_interval(wins, len(valid))
    return {"episodes": len(records), "valid": len(valid), "successes": wins,
            "success_rate": wins / len(valid) if valid else 0.0, "ci95": [low, high]}


def summarize(records: list[E2ERecord]) -> dict:
    """Overall and per-task success with 95% Wilson intervals, plus failure counts per verb."""
    by_task: dict[str, list[E2ERecord]] = {}
    for r in records:
        by_task.setdefault(r.task, []).append(r)
    failures: Counter[str] = Counter()
    for r in records:
        failures.update(r.failures_by_verb)
    walls = [r.wall_seconds for r in records if r.valid]
    return {"overall": _rate(records), "by_task": {t: _rate(rs) for t, rs in by_task.items()},
            "failures_by_verb": dict(failures.most_common()),
            "median_wall_seconds": statistics.median(walls) if walls else 0.0}


def record_dict(record: E2ERecord) -> dict:
    return asdict(record)
