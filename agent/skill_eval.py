"""Evaluating the heuristic skills one at a time, judged by the world's success checks.

The episodes' set-up, validity and success are the ``skill/*`` tasks of `agent.eval_tasks`;
this module runs them with the heuristic skills and records what happened.

Each episode is a function of (config, seed) -> record with no shared state, so
episodes can fan out over processes. The evaluator may use ground truth to set
an episode up (choose the object, put the robot near it) and to judge it; the
skills under test never see it.

Episodes, per skill (X is drawn from the seed among the apartment's task objects):
  goto:            from the seeded start, goto(X). Success: X within the arm's reach of the
                   final base pose and no collision with furniture.
  pick_up:         from a standoff near X, goto(X) then pick_up(X). Success: X held.
  place_on:        from a standoff near X, goto(X), pick_up(X), goto(Y), place_on(Y) for a
                   surface Y; judged only when goto(X) and the pick succeeded (preconditions).
                   Success: X on Y (so it covers driving there with X as well as placing).
  take_from_human: in apartments where the person holds an object X, from a standoff near
                   the person, goto(X) then take_from_human(X). Success: X held.
  open_object:     Y a fridge or cabinet (drawn from the seed among those the apartment has),
                   from about 1.2 m from it, goto(Y) then open_object(Y) (the heuristic door
                   skill). Success: the door open at least half its travel.
  close_object:    as open_object, then close_object(Y); judged only when the opening
                   succeeded. Success: the door closed (within 10% of its travel).
  wipe:            X the sponge (apartments where the person holds it are skipped), as
                   place_on but wipe(Y) for a wipe target Y with a stain. Success: Y wiped (70%
                   of its stain) and the sponge still held.
  pour_into:       X the cup of candies (where the person does not hold it), as place_on but
                   pour_into(Z) for a pour target Z the apartment has (bowl, sink, pot).
                   Success: half the candies inside Z.
  hand_over:       X drawn as for pick_up, in apartments where the person's hand is empty; as
                   place_on but goto("human") and hand_over(X). Success: X at rest in the
                   person's hand, the robot letting go.

An episode's seed s builds the apartment s * 1000 + k for the first k (from 0) whose set-up can
be made (take_from_human needs an apartment where the person holds something); the record keeps
it as ``apartment``, which `agent run --seed` rebuilds. A failed episode records which step
failed (``failed_step``: the skill under test or the fetch before it) and the failure's kind.
"""

from __future__ import annotations

import math
import statistics
from collections import Counter
from dataclasses import asdict, dataclass, replace

import numpy as np

from agent.errors import error_summary, internal_error
from agent.eval_tasks import SKILL_TASKS, Invalid, SkillSetup, SkillTask
from agent.fanout import Job, error_line
from perception.detector import DetectorConfig, NoiseModel
from skills.base import SkillContext, SkillResult
from skills.context import context_for
from skills.failures import FailureKind, describe
from skills.heuristic.doors import CloseHingedDoorSkill, OpenHingedDoorSkill
from skills.heuristic.goto import GotoSkill
from skills.heuristic.handover import HandOverSkill
from skills.heuristic.pick import PickUpSkill, TakeFromHumanSkill
from skills.heuristic.place import PlaceOnSkill
from skills.heuristic.pour import PourIntoSkill
from skills.heuristic.wipe import WipeSkill
from worlds.world import PhysicsFault, World, make

SKILLS = tuple(SKILL_TASKS)
# The heuristic skill that runs each verb of a skill episode; a fresh one for every call.
HEURISTIC = {"goto": GotoSkill, "pick_up": PickUpSkill, "take_from_human": TakeFromHumanSkill,
             "place_on": PlaceOnSkill, "wipe": WipeSkill, "pour_into": PourIntoSkill, "hand_over": HandOverSkill,
             "open_object": OpenHingedDoorSkill, "close_object": CloseHingedDoorSkill}


@dataclass(frozen=True)
class SkillEvalConfig:
    """skill: which skill; split: apartment split; detector_noise: the detector's noise model on;
    max_attempts: apartments tried per episode to find a valid setup (take_from_human needs an
    apartment where the person holds something)."""

    skill: str
    split: str = "unseen"
    detector_noise: bool = True
    max_attempts: int = 20

    def __post_init__(self) -> None:
        if self.skill not in SKILLS:
            raise ValueError(f"unknown skill {self.skill!r}; accepted: {', '.join(SKILLS)}")
        if self.split not in ("seen", "unseen"):
            raise ValueError(f"unknown split {self.split!r}; accepted: seen, unseen")


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode: seed, what was asked, whether the world says it succeeded, why not (the
    failure's kind, the step that failed and the reason in words), simulated and wall seconds
    of the skill under test, collisions, the skill's own view, the apartment built, and for an
    internal error its traceback."""

    skill: str
    seed: int
    target: str
    success: bool
    valid: bool
    reason: str
    sim_seconds: float
    wall_seconds: float
    collided: bool
    believed_success: bool
    kind: str = ""
    failed_step: str = ""
    apartment: int = -1
    traceback: str = ""

    @property
    def key(self) -> str:
        return episode_key(self.skill, self.seed)


def episode_key(skill: str, seed: int) -> str:
    return f"{skill}/{seed}"


@dataclass(frozen=True)
class _Episode:
    """What one episode is running: its config and seed, the apartment and the target."""

    config: SkillEvalConfig
    seed: int
    apartment: int
    target: str
    world: World

    def record(self, result: SkillResult | None, success: bool, valid: bool = True, step: str | None = None,
               kind: FailureKind | None = None, detail: str = "") -> EpisodeRecord:
        """The record; a failure's kind and step come from ``result`` (the failed skill's) unless
        given, and a skill that reported success where the world says otherwise is WORLD_DISAGREES."""
        reason = ""
        if not success:
            if kind is None and result is not None and not result.success:
                kind, reason = result.kind or FailureKind.INTERNAL_ERROR, result.reason
            else:
                if kind is None:
                    kind = FailureKind.WORLD_DISAGREES
                    detail = "the world's check failed although the skill reported success"
                reason = describe(kind, detail)
            step = step or (result.verb if result is not None else self.config.skill)
        return EpisodeRecord(self.config.skill, self.seed, self.target, success, valid, reason,
                             result.sim_seconds if result else 0.0, result.wall_seconds if result else 0.0,
                             self.world.collision_steps > 0, bool(result and result.success),
                             kind.value if kind is not None else "", step or "", self.apartment)


def run_episode(config: SkillEvalConfig, seed: int) -> EpisodeRecord:
    """One evaluation episode; never raises for a skill failure (it is recorded), nor for a bug in
    the episode (recorded as an internal error)."""
    task = SKILL_TASKS[config.skill]
    detector = DetectorConfig(seed=seed) if config.detector_noise else DetectorConfig(noise=NoiseModel.off(), seed=seed)
    for attempt in range(config.max_attempts):
        world_seed = seed * 1000 + attempt
        world = make(seed=world_seed, split=config.split, render_gripper_camera=False)
        with world:
            world.step(duration=1.0)
            rng = np.random.default_rng(world_seed)
            setup = task.set_up(world, rng)
            if isinstance(setup, Invalid):
                continue
            episode = _Episode(config, seed, world_seed, setup.target, world)
            ctx = context_for(world, detector)
            try:
                return _run_steps(task, setup, episode, ctx)
            except PhysicsFault as fault:
                return episode.record(None, False, kind=FailureKind.PHYSICS_FAULT, detail=str(fault))
            except Exception as err:  # noqa: BLE001 - one episode's bug must not discard the evaluation
                record = episode.record(None, False, kind=FailureKind.INTERNAL_ERROR, detail=error_summary(err))
                return replace(record, traceback=internal_error(err))
    return EpisodeRecord(config.skill, seed, "", False, False, "no valid setup found", 0.0, 0.0, False, False)


def _run_steps(task: SkillTask, setup: SkillSetup, e: _Episode, ctx: SkillContext) -> EpisodeRecord:
    """The episode's calls in order: a failed precondition makes it invalid, any other failed
    call before the last ends it as that call's failure, the last is judged by the task."""
    world = e.world
    result: SkillResult | None = None
    for k, step in enumerate(setup.steps):
        if step.label is not None:
            e = replace(e, target=step.label)
        result = HEURISTIC[step.verb]().run(ctx, step.argument)
        if step.settle:
            world.step(duration=step.settle)
        if k == len(setup.steps) - 1:
            break
        if step.precondition and not (result.success and (step.check is None or step.check(world))):
            return e.record(result, False, valid=False)
        if not result.success:
            return e.record(result, False, step=step.verb)
    assert result is not None
    success, disagreement = task.verdict(world, setup, result)
    if disagreement is not None:
        return e.record(result, False, kind=FailureKind.WORLD_DISAGREES, detail=disagreement)
    return e.record(result, success)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval for a success rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def failure_label(step: str, kind: str) -> str:
    """The row of a failure table: the step that failed and the kind, "place_on: no room"."""
    return f"{step}: {kind}" if step else kind


def summarize(records: list[EpisodeRecord]) -> dict:
    """Success with a 95% Wilson interval over the valid episodes, mean times, collisions, and
    failures counted by step and kind (valid episodes) and the reasons episodes were invalid."""
    valid = [r for r in records if r.valid]
    wins = sum(r.success for r in valid)
    low, high = wilson_interval(wins, len(valid))
    failures = Counter(failure_label(r.failed_step, r.kind) for r in valid if not r.success)
    invalid = Counter(failure_label(r.failed_step, r.kind) if r.kind else r.reason for r in records if not r.valid)
    return {"episodes": len(records), "valid": len(valid), "successes": wins,
            "success_rate": wins / len(valid) if valid else 0.0, "ci95": [low, high],
            "mean_sim_seconds": statistics.fmean([r.sim_seconds for r in valid]) if valid else 0.0,
            "mean_wall_seconds": statistics.fmean([r.wall_seconds for r in valid]) if valid else 0.0,
            "collisions": sum(r.collided for r in valid), "failures_by_kind": dict(failures.most_common()),
            "invalid_by_kind": dict(invalid.most_common())}


def record_dict(record: EpisodeRecord) -> dict:
    return {"key": record.key, **asdict(record)}


def record_from_dict(row: dict) -> EpisodeRecord:
    fields = EpisodeRecord.__dataclass_fields__
    return EpisodeRecord(**{k: v for k, v in row.items() if k in fields})


@dataclass(frozen=True)
class SkillEpisodes:
    """The `agent.fanout` runner of a skill evaluation: a job is one seed."""

    config: SkillEvalConfig

    def jobs(self, seeds: range) -> list[Job]:
        return [Job(episode_key(self.config.skill, s), (s,)) for s in seeds]

    def start(self) -> None:
        """Nothing to load: every episode builds its own detector and skills."""

    def run(self, job: Job) -> dict:
        return record_dict(run_episode(self.config, job.args[0]))

    def failed(self, job: Job, error: str) -> dict:
        reason = describe(FailureKind.INTERNAL_ERROR, error_line(error))
        return record_dict(EpisodeRecord(self.config.skill, job.args[0], "", False, True, reason, 0.0, 0.0, False,
                                         False, FailureKind.INTERNAL_ERROR.value, self.config.skill, traceback=error))

