"""Evaluating the heuristic skills one at a time, judged by the world's success checks.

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
from agent.fanout import Job, error_line
from agent.goals import ApartmentNouns
from perception.detector import DetectorConfig, NoiseModel
from planner.verbs import spec_of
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
from skills.motion.base_planner import BasePlanner, GridMap, PlannerConfig
from skills.motion.standoff import StandoffConfig, choose_standoff
from worlds import success as S
from worlds.apartment.generator import GRID_CELL, furniture_occupancy
from worlds.world import PhysicsFault, World, make

SKILLS = ("goto", "pick_up", "place_on", "take_from_human", "open_object", "close_object", "wipe", "pour_into",
          "hand_over")
# These need the object fetched first (they need it held, `planner.verbs`): a failed fetch makes
# the episode invalid.
FETCH_FIRST = tuple(verb for verb in SKILLS if spec_of(verb).needs_held)
DOOR_SKILLS = ("open_object", "close_object")
HINGED = ("fridge", "cabinet")
PICKABLE = ("bottle", "cup", "mug", "apple", "sponge", "lemon", "bowl", "cup of candies")
PLACE_SURFACES = ("table", "kitchen counter", "coffee table", "desk")
POUR_TARGETS = ("bowl", "sink", "pot")
SPILLABLE = "cup of candies"
PERSON = "human"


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


def within_reach(world: World, obj: str) -> bool:
    """X's true position lies in the arm's workspace from the base's true pose: on the arm side
    between 0.1 and 0.95 m out, within 0.35 m along the heading, below 1.25 m."""
    truth = world.ground_truth()
    p = truth.object_position(obj)
    x, y, yaw = world.joint_state().base
    d = p[:2] - np.array([x, y])
    along = d @ np.array([math.cos(yaw), math.sin(yaw)])
    out = d @ np.array([math.sin(yaw), -math.cos(yaw)])
    return bool(0.1 <= out <= 0.95 and abs(along) <= 0.35 and p[2] < 1.25)


def _ground_truth_grid(world: World) -> GridMap:
    b = world.apartment.layout.bounds
    return GridMap(furniture_occupancy(world.apartment, GRID_CELL), (b.x0, b.y0), GRID_CELL)


def _start_near(world: World, obj: str, rng: np.random.Generator) -> bool:
    """Set up: put the robot (stowed) about 1.2 m from X (an object, or a piece of furniture by
    category), on free floor, facing a random way."""
    # A generous margin: the episode tests the skill, not squeezing out of a corner.
    planner = BasePlanner(_ground_truth_grid(world), config=PlannerConfig(margin=0.2))
    truth = world.ground_truth()
    if obj in truth.index.objects:
        p = truth.object_position(obj)
    else:
        piece = next(f for f in world.apartment.furniture if f.category == obj)
        p = (piece.pose.x, piece.pose.y)
    start = world.joint_state().base
    choice = choose_standoff(planner, (float(p[0]), float(p[1])), start, StandoffConfig(distance=1.2))
    if choice is None:
        return False
    pose, _ = choice
    yaw = float(rng.uniform(-math.pi, math.pi))
    if not planner.valid(pose[0], pose[1], yaw):
        yaw = pose[2]
    world.place_robot(pose[0], pose[1], yaw)
    world.step(duration=0.5)
    return True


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


def _choose_target(skill: str, world: World, rng: np.random.Generator) -> str | None:
    """The episode's X (or Y for the door skills) in this apartment, None where it has none."""
    truth = world.ground_truth()
    if skill in DOOR_SKILLS:
        doors = sorted({a.category for a in truth.index.articulations.values()} & set(HINGED))
        return str(rng.choice(doors)) if doors else None
    if skill == "take_from_human":
        held = [o for o in truth.object_names(role="target") if S.object_in_hand(truth, o)]
        return held[0] if held else None
    if skill == "wipe":
        return "sponge" if "sponge" in truth.index.objects and not S.object_in_hand(truth, "sponge") else None
    if skill == "pour_into":
        nouns = ApartmentNouns(truth)
        if SPILLABLE not in truth.index.objects or S.object_in_hand(truth, SPILLABLE) or not any(
                t in nouns.volumes for t in POUR_TARGETS):
            return None
        return SPILLABLE
    if skill == "hand_over" and any(S.object_in_hand(truth, o) for o in truth.object_names(role="target")):
        return None
    choices = [o for o in PICKABLE if o in truth.index.objects and not S.object_in_hand(truth, o)]
    return str(rng.choice(choices)) if choices else None


def run_episode(config: SkillEvalConfig, seed: int) -> EpisodeRecord:
    """One evaluation episode; never raises for a skill failure (it is recorded), nor for a bug in
    the episode (recorded as an internal error)."""
    detector = DetectorConfig(seed=seed) if config.detector_noise else DetectorConfig(noise=NoiseModel.off(), seed=seed)
    for attempt in range(config.max_attempts):
        world_seed = seed * 1000 + attempt
        world = make(seed=world_seed, split=config.split, render_gripper_camera=False)
        with world:
            world.step(duration=1.0)
            rng = np.random.default_rng(world_seed)
            target = _choose_target(config.skill, world, rng)
            if target is None:
                continue
            if config.skill != "goto" and not _start_near(world, target, rng):
                continue
            episode = _Episode(config, seed, world_seed, target, world)
            ctx = context_for(world, detector)
            try:
                return _run_skill(episode, ctx, rng)
            except PhysicsFault as fault:
                return episode.record(None, False, kind=FailureKind.PHYSICS_FAULT, detail=str(fault))
            except Exception as err:  # noqa: BLE001 - one episode's bug must not discard the evaluation
                record = episode.record(None, False, kind=FailureKind.INTERNAL_ERROR, detail=error_summary(err))
                return replace(record, traceback=internal_error(err))
    return EpisodeRecord(config.skill, seed, "", False, False, "no valid setup found", 0.0, 0.0, False, False)


def _run_skill(e: _Episode, ctx: SkillContext, rng: np.random.Generator) -> EpisodeRecord:
    config, world, target = e.config, e.world, e.target
    truth = world.ground_truth()
    goto = GotoSkill().run(ctx, target)
    if config.skill in DOOR_SKILLS:
        return _run_door(e, ctx, goto)
    if config.skill == "goto":
        if goto.success and not within_reach(world, target):
            return e.record(goto, False, kind=FailureKind.WORLD_DISAGREES,
                            detail=f"goto stopped with the {target} out of the arm's reach")
        if goto.success and world.collision_steps > 0:
            return e.record(goto, False, kind=FailureKind.WORLD_DISAGREES,
                            detail="goto reached the target but the base struck furniture on the way")
        return e.record(goto, goto.success)
    if not goto.success:
        # For the skills that need X fetched first, reaching and picking it are preconditions.
        return e.record(goto, False, valid=config.skill not in FETCH_FIRST)
    if config.skill in ("pick_up", "take_from_human"):
        skill = PickUpSkill() if config.skill == "pick_up" else TakeFromHumanSkill()
        result = skill.run(ctx, target)
        world.step(duration=0.5)
        return e.record(result, S.object_held(truth, target))
    pick = PickUpSkill().run(ctx, target)
    if not (pick.success and S.object_held(truth, target)):
        return e.record(pick, False, valid=False)
    return _deliver(e, ctx, rng)


def _deliver(e: _Episode, ctx: SkillContext, rng: np.random.Generator) -> EpisodeRecord:
    """The skill under test with X held: go to where it acts, act, judge."""
    config, world, target = e.config, e.world, e.target
    truth = world.ground_truth()
    nouns = ApartmentNouns(truth)
    if config.skill == "hand_over":
        place, skill = PERSON, HandOverSkill()
    elif config.skill == "pour_into":
        place, skill = str(rng.choice([t for t in POUR_TARGETS if t in nouns.volumes])), PourIntoSkill()
    else:
        wiping = config.skill == "wipe"
        place = str(rng.choice([s for s in PLACE_SURFACES if (truth.stains_on(s) if wiping else truth.surfaces(s))]))
        skill = WipeSkill() if wiping else PlaceOnSkill()
    e = _Episode(config, e.seed, e.apartment, f"{target} -> {place}", world)
    to_place = GotoSkill().run(ctx, place)
    if not to_place.success:
        return e.record(to_place, False, step="goto")
    result = skill.run(ctx, target if config.skill == "hand_over" else place)
    world.step(duration=1.0)
    if config.skill == "hand_over":
        done = S.object_in_hand(truth, target)
    elif config.skill == "pour_into":
        done = any(S.candies_in(truth, v) for v in nouns.volumes[place])
    elif config.skill == "wipe":
        done = S.surface_wiped(truth, place) and S.object_held(truth, target)
    else:
        done = S.object_on_surface(truth, target, place)
    return e.record(result, done)


def _run_door(e: _Episode, ctx: SkillContext, goto: SkillResult) -> EpisodeRecord:
    """open_object / close_object episodes after goto(Y) (module docstring)."""
    config, world, target = e.config, e.world, e.target
    truth = world.ground_truth()
    door = next(a.name for a in truth.index.articulations.values() if a.category == target)
    if not goto.success:
        return e.record(goto, False, valid=config.skill == "open_object")
    opened = OpenHingedDoorSkill().run(ctx, target)
    world.step(duration=1.0)
    is_open = S.articulation_open(truth, door, 0.5)
    if config.skill == "open_object":
        return e.record(opened, is_open)
    if not (opened.success and is_open):
        return e.record(opened, False, valid=False)
    closed = CloseHingedDoorSkill().run(ctx, target)
    world.step(duration=1.0)
    return e.record(closed, S.articulation_closed(truth, door))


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

