"""SLAP skill evaluation: the learned skills (and the monolithic baseline) from the experts' start
states, judged by the experts' success checks.

An episode is a function of (config, skill, seed): build the apartment for the seed and split,
let the skill's expert construct the start state (the robot at a standoff before the
receptacle, a door ajar or a drawer open, the object in the gripper for place skills), then run
the learned skill on what the robot observes and judge it with the expert's success check after
physics settles; set-up, validity and check are the ``slap/*`` tasks of `agent.eval_tasks`.
Ground truth is used for the set-up, the verdict and one measurement: the interaction
predictor's error, the distance from its p_I (from the start pose, before any approach drive) to
the expert's interaction point in the same frame.
An episode whose set-up cannot be constructed is invalid and left out of the rates.
"""

from __future__ import annotations

import statistics
import time
import zlib
from collections import Counter
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from agent.errors import error_summary, internal_error
from agent.eval_tasks import SLAP_TASKS, Invalid
from agent.fanout import Job, error_line
from agent.skill_eval import wilson_interval
from perception.detector import DetectorConfig, NoiseModel
from skills.base import SkillResult
from skills.context import context_for
from skills.failures import FailureKind, describe
from skills.slap.skill import RECEIVER, SlapSkill
from worlds import make
from worlds.stretch import StretchConfig
from worlds.world import PhysicsFault, World

MODELS = ("slap", "monolithic", "peract")


@dataclass(frozen=True)
class SlapEvalConfig:
    """Fields: split ("unseen" for the reported figures); detector_noise (on for them);
    settle_seconds of physics before the success check; robot: the simulated robot (its
    physics settings, such as the wheels' sideways grip)."""

    split: str = "unseen"
    detector_noise: bool = True
    settle_seconds: float = 1.5
    robot: StretchConfig = field(default_factory=StretchConfig)

    def __post_init__(self) -> None:
        if self.split not in ("seen", "unseen"):
            raise ValueError(f"split must be 'seen' or 'unseen', got {self.split!r}")


@dataclass
class SlapEpisode:
    """One evaluation episode; ``execution_note`` is the executor's account of what it adapted
    (retries, presses, letting go), for reading failures without rerunning them."""

    skill: str
    model: str
    seed: int
    valid: bool
    success: bool
    reason: str
    ipm_error_cm: float | None = None
    latency_ms: dict = field(default_factory=dict)
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    execution_note: str = ""
    kind: str = ""
    traceback: str = ""

    @property
    def key(self) -> str:
        return episode_key(self.skill, self.model, self.seed)


def episode_key(skill: str, model: str, seed: int) -> str:
    return f"{skill}/{model}/{seed}"


def call_argument(runner: SlapSkill, skill: str, target: str, held: str | None = None) -> str | None:
    """The skill-code argument whose call runs ``skill``: the expert's detector target ("fridge")
    or, where that names a family ("drawer" for open_top_drawer), the skill's own receptacle
    ("top drawer"), as a plan would name it; for a verb whose argument is the held object
    (hand_over), ``held``."""
    first = (held,) if held is not None and runner.verb in RECEIVER else ()
    for argument in (*first, target, skill.split("_", 1)[1].replace("_", " ") if "_" in skill else target):
        if runner.resolve(argument) == skill:
            return argument
    return None


def run_episode(config: SlapEvalConfig, skill: str, seed: int, policy, model: str = "slap") -> SlapEpisode:
    """One evaluation episode of ``skill`` with ``policy`` (a SlapPolicy or MonolithicBaselinePolicy)."""
    wall0 = time.perf_counter()
    task = SLAP_TASKS[skill]
    expert = task.expert
    rng = np.random.default_rng([seed, zlib.crc32(skill.encode()), 1])
    try:
        world = make(seed=seed, split=config.split, render_gripper_camera=False, robot=config.robot)
    except RuntimeError as err:
        return SlapEpisode(skill, model, seed, False, False, f"apartment: {err}",
                           wall_seconds=time.perf_counter() - wall0)

    def episode(valid: bool, success: bool, reason: str, **kw) -> SlapEpisode:
        world.close()
        return SlapEpisode(skill, model, seed, valid, success, reason, sim_seconds=world.time,
                           wall_seconds=time.perf_counter() - wall0, **kw)

    runner = SlapSkill(expert.verb, policy)
    argument = call_argument(runner, skill, expert.target, expert.holds)
    if argument is None:
        return episode(False, False, f"the model has no skill {skill!r}")
    try:
        setup = task.set_up(world, rng)
        if isinstance(setup, Invalid):
            return episode(False, False, setup.reason)
        noise = NoiseModel() if config.detector_noise else NoiseModel.off()
        ctx = context_for(world, replace(DetectorConfig(noise=noise), seed=seed))
        if expert.holds is not None:
            ctx.state.held = expert.holds
        result = runner.run(ctx, argument)
        if world.fault is None:
            world.step(duration=config.settle_seconds)
        success = task.succeeded(world, setup)
        prediction = getattr(runner, "start_prediction", None) or runner.last_prediction
        error = None
        if prediction is not None and prediction.interaction_point is not None:
            error = float(np.linalg.norm(prediction.interaction_point - setup.truth_point) * 100.0)
        kind, reason = _failure(success, result, world)
        return episode(True, success, reason, kind=kind.value if kind is not None else "", ipm_error_cm=error,
                       latency_ms=dict(prediction.timings_ms) if prediction is not None else {},
                       execution_note=str(result.details.get("execution_note") or ""))
    except PhysicsFault as fault:
        return episode(True, False, describe(FailureKind.PHYSICS_FAULT, str(fault)),
                       kind=FailureKind.PHYSICS_FAULT.value)
    except Exception as err:  # noqa: BLE001 - one episode's bug must not discard the evaluation
        return episode(True, False, describe(FailureKind.INTERNAL_ERROR, error_summary(err)),
                       kind=FailureKind.INTERNAL_ERROR.value, traceback=internal_error(err))


def _failure(success: bool, result: SkillResult, world: World) -> tuple[FailureKind | None, str]:
    """What failed an episode: the skill's own failure, a physics fault, or the world's check
    refusing what the skill reported as done; (None, "") on success."""
    if success:
        return None, ""
    if not result.success:
        return result.kind or FailureKind.INTERNAL_ERROR, result.reason
    if world.fault is not None:
        return FailureKind.PHYSICS_FAULT, describe(FailureKind.PHYSICS_FAULT, str(world.fault))
    disagrees = FailureKind.WORLD_DISAGREES
    return disagrees, describe(disagrees, "the success check failed after execution")


def summarize(episodes: list[SlapEpisode]) -> dict:
    """Per (skill, model): success with a 95% Wilson interval, mean IPM error, median latency and
    the failures by kind; per model the mean over skills and the failures by kind."""
    table: dict[str, dict[str, dict]] = {}
    for (skill, model) in sorted({(e.skill, e.model) for e in episodes}):
        rows = [e for e in episodes if e.skill == skill and e.model == model and e.valid]
        wins = sum(e.success for e in rows)
        low, high = wilson_interval(wins, len(rows))
        errors = [e.ipm_error_cm for e in rows if e.ipm_error_cm is not None]
        latency = [e.latency_ms.get("interaction", e.latency_ms.get("monolithic", e.latency_ms.get("peract")))
                   for e in rows if e.latency_ms]
        table.setdefault(skill, {})[model] = {
            "valid": len(rows), "successes": wins, "success_rate": wins / len(rows) if rows else 0.0,
            "ci95": [low, high], "ipm_error_cm": statistics.fmean(errors) if errors else None,
            "median_latency_ms": statistics.median(latency) if latency else None,
            "failures_by_kind": dict(Counter(e.kind for e in rows if not e.success).most_common())}
    overall = {}
    for model in dict.fromkeys(e.model for e in episodes):
        rates = [t[model]["success_rate"] for t in table.values() if model in t and t[model]["valid"]]
        if rates:
            kinds = Counter(e.kind for e in episodes if e.model == model and e.valid and not e.success)
            overall[model] = {"mean_success_rate": statistics.fmean(rates), "skills": len(rates),
                              "valid": sum(t[model]["valid"] for t in table.values() if model in t),
                              "failures_by_kind": dict(kinds.most_common())}
    return {"by_skill": table, "overall": overall}


def episode_dict(e: SlapEpisode) -> dict:
    return {"key": e.key, **asdict(e)}


def episode_from_dict(row: dict) -> SlapEpisode:
    fields = SlapEpisode.__dataclass_fields__
    return SlapEpisode(**{k: v for k, v in row.items() if k in fields})


def load_policies(models: Path, names: list[str], threads: int = 1) -> dict:
    """The keyframe policies by name ("slap", "monolithic", "peract") from an `agent train` folder."""
    from skills.slap.policy import MonolithicBaselinePolicy, SlapPolicy

    policies = {}
    for name in dict.fromkeys(names):
        if name == "peract":
            from skills.baselines.peract_policy import PerActPolicy

            policies[name] = PerActPolicy(models, threads=threads)
        else:
            policies[name] = {"slap": SlapPolicy, "monolithic": MonolithicBaselinePolicy}[name](models,
                                                                                           threads=threads)
    return policies


class SlapEpisodes:
    """The `agent.fanout` runner of the SLAP evaluation: a job is a (skill, policy, seed); the
    policies load once per process, in `start` (``policies``: already loaded in this one; they
    are not sent to other processes, which load their own)."""

    def __init__(self, config: SlapEvalConfig, models: Path, names: list[str], threads: int = 1,
                 policies: dict | None = None) -> None:
        self.config = config
        self.models = Path(models)
        self.names = list(names)
        self.threads = threads
        self._policies = policies

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_policies": None}

    def jobs(self, skills: list[str], seeds: range) -> list[Job]:
        return [Job(episode_key(skill, model, seed), (skill, model, seed))
                for skill in skills for seed in seeds for model in self.names]

    def start(self) -> None:
        if self._policies is None:
            self._policies = load_policies(self.models, self.names, self.threads)

    def run(self, job: Job) -> dict:
        skill, model, seed = job.args
        assert self._policies is not None, "start() loads the policies"
        return episode_dict(run_episode(self.config, skill, seed, self._policies[model], model))

    def failed(self, job: Job, error: str) -> dict:
        skill, model, seed = job.args
        reason = describe(FailureKind.INTERNAL_ERROR, error_line(error))
        return episode_dict(SlapEpisode(skill, model, seed, True, False, reason, kind=FailureKind.INTERNAL_ERROR.value,
                                        traceback=error))
