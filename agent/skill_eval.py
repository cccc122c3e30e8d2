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
"""

from __future__ import annotations

import math
import statistics
import time
from collections import Counter
from dataclasses import asdict, dataclass

import numpy as np

from agent.errors import internal_error
from perception.detector import DetectorConfig, NoiseModel
from skills.base import SkillContext, SkillResult
from skills.context import context_for
from skills.heuristic.doors import CloseHingedDoorSkill, OpenHingedDoorSkill
from skills.heuristic.goto import GotoSkill
from skills.heuristic.pick import PickUpSkill, TakeFromHumanSkill
from skills.heuristic.place import PlaceOnSkill
from skills.heuristic.wipe import WipeSkill
from skills.motion.base_planner import BasePlanner, GridMap, PlannerConfig
from skills.motion.standoff import StandoffConfig, choose_standoff
from worlds import success as S
from worlds.apartment.generator import GRID_CELL, furniture_occupancy
from worlds.world import PhysicsFault, World, make

SKILLS = ("goto", "pick_up", "place_on", "take_from_human", "open_object", "close_object", "wipe")
# Placing and wiping need the object fetched first: a failed fetch makes the episode invalid.
FETCH_FIRST = ("place_on", "wipe")
DOOR_SKILLS = ("open_object", "close_object")
HINGED = ("fridge", "cabinet")
PICKABLE = ("bottle", "cup", "mug", "apple", "sponge", "lemon", "bowl", "cup of candies")
PLACE_SURFACES = ("table", "kitchen counter", "coffee table", "desk")


@dataclass(frozen=True)
class SkillEvalConfig:
    """skill: which skill; split: apartment split; detector_noise: the detector's noise model on;
    max_attempts: seeds tried per episode to find a valid setup (take_from_human needs an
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
    """One episode: seed, what was asked, whether the world says it succeeded, why not,
    simulated and wall seconds of the skill under test, collisions, and the skill's own view."""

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


def _record(config: SkillEvalConfig, seed: int, target: str, world: World, result: SkillResult | None,
            success: bool, valid: bool = True, reason: str | None = None) -> EpisodeRecord:
    if reason is None:
        reason = "" if success else (result.reason if result is not None and not result.success
                                     else "the world's check failed although the skill reported success")
    return EpisodeRecord(config.skill, seed, target, success, valid, reason,
                         result.sim_seconds if result else 0.0, result.wall_seconds if result else 0.0,
                         world.collision_steps > 0, bool(result and result.success))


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
            truth = world.ground_truth()
            if config.skill in DOOR_SKILLS:
                doors = sorted({a.category for a in truth.index.articulations.values()} & set(HINGED))
                if not doors:
                    continue
                target = str(rng.choice(doors))
            elif config.skill == "take_from_human":
                held = [o for o in truth.object_names(role="target") if S.object_in_hand(truth, o)]
                if not held:
                    continue
                target = held[0]
            elif config.skill == "wipe":
                if "sponge" not in truth.index.objects or S.object_in_hand(truth, "sponge"):
                    continue
                target = "sponge"
            else:
                choices = [o for o in PICKABLE if o in truth.index.objects and not S.object_in_hand(truth, o)]
                target = str(rng.choice(choices))
            if config.skill != "goto" and not _start_near(world, target, rng):
                continue
            ctx = context_for(world, detector)
            try:
                return _run_skill(config, seed, target, world, ctx, rng)
            except PhysicsFault as fault:
                return EpisodeRecord(config.skill, seed, target, False, True, f"physics fault: {fault}",
                                     0.0, 0.0, world.collision_steps > 0, False)
            except Exception as err:  # noqa: BLE001 - one episode's bug must not discard the evaluation
                return EpisodeRecord(config.skill, seed, target, False, True, internal_error(err),
                                     0.0, 0.0, world.collision_steps > 0, False)
    return EpisodeRecord(config.skill, seed, "", False, False, "no valid setup found", 0.0, 0.0, False, False)


def _run_skill(config: SkillEvalConfig, seed: int, target: str, world: World, ctx: SkillContext,
               rng: np.random.Generator) -> EpisodeRecord:
    truth = world.ground_truth()
    goto = GotoSkill().run(ctx, target)
    if config.skill in DOOR_SKILLS:
        return _run_door(config, seed, target, world, ctx, goto)
    if config.skill == "goto":
        return _record(config, seed, target, world, goto, goto.success and within_reach(world, target)
                       and world.collision_steps == 0)
    if not goto.success:
        # For place_on and wipe, reaching and picking X are preconditions, not the skill under test.
        return _record(config, seed, target, world, goto, False, valid=config.skill not in FETCH_FIRST,
                       reason=f"goto failed: {goto.reason}")
    if config.skill in ("pick_up", "take_from_human"):
        skill = PickUpSkill() if config.skill == "pick_up" else TakeFromHumanSkill()
        result = skill.run(ctx, target)
        world.step(duration=0.5)
        return _record(config, seed, target, world, result, S.object_held(truth, target))
    pick = PickUpSkill().run(ctx, target)
    if not (pick.success and S.object_held(truth, target)):
        return _record(config, seed, target, world, pick, False, valid=False, reason=f"pick failed: {pick.reason}")
    wiping = config.skill == "wipe"
    surface = str(rng.choice([s for s in PLACE_SURFACES if (truth.stains_on(s) if wiping else truth.surfaces(s))]))
    to_surface = GotoSkill().run(ctx, surface)
    if not to_surface.success:
        return _record(config, seed, f"{target} -> {surface}", world, to_surface, False,
                       reason=f"goto surface failed: {to_surface.reason}")
    result = (WipeSkill() if wiping else PlaceOnSkill()).run(ctx, surface)
    world.step(duration=1.0)
    done = (S.surface_wiped(truth, surface) and S.object_held(truth, target) if wiping
            else S.object_on_surface(truth, target, surface))
    return _record(config, seed, f"{target} -> {surface}", world, result, done)


def _run_door(config: SkillEvalConfig, seed: int, target: str, world: World, ctx: SkillContext,
              goto: SkillResult) -> EpisodeRecord:
    """open_object / close_object episodes after goto(Y) (module docstring)."""
    truth = world.ground_truth()
    door = next(a.name for a in truth.index.articulations.values() if a.category == target)
    if not goto.success:
        return _record(config, seed, target, world, goto, False, valid=config.skill == "open_object",
                       reason=f"goto failed: {goto.reason}")
    opened = OpenHingedDoorSkill().run(ctx, target)
    world.step(duration=1.0)
    is_open = S.articulation_open(truth, door, 0.5)
    if config.skill == "open_object":
        return _record(config, seed, target, world, opened, is_open)
    if not (opened.success and is_open):
        return _record(config, seed, target, world, opened, False, valid=False,
                       reason=f"open failed: {opened.reason or 'the door is not open'}")
    closed = CloseHingedDoorSkill().run(ctx, target)
    world.step(duration=1.0)
    return _record(config, seed, target, world, closed, S.articulation_closed(truth, door))


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval for a success rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarize(records: list[EpisodeRecord]) -> dict:
    valid = [r for r in records if r.valid]
    wins = sum(r.success for r in valid)
    low, high = wilson_interval(wins, len(valid))
    reasons = Counter(r.reason.split(":")[0] for r in valid if not r.success)
    return {"episodes": len(records), "valid": len(valid), "successes": wins,
            "success_rate": wins / len(valid) if valid else 0.0, "ci95": [low, high],
            "mean_sim_seconds": statistics.fmean([r.sim_seconds for r in valid]) if valid else 0.0,
            "mean_wall_seconds": statistics.fmean([r.wall_seconds for r in valid]) if valid else 0.0,
            "collisions": sum(r.collided for r in valid), "failure_reasons": dict(reasons.most_common())}


def evaluate(config: SkillEvalConfig, episodes: int, seed: int = 0, on_record=None) -> tuple[list, dict]:
    """Run ``episodes`` episodes with seeds seed..seed+episodes-1; ``on_record`` sees each as it ends."""
    records = []
    for s in range(seed, seed + episodes):
        t0 = time.perf_counter()
        record = run_episode(config, s)
        records.append(record)
        if on_record is not None:
            on_record(record, time.perf_counter() - t0)
    return records, summarize(records)


def record_dict(record: EpisodeRecord) -> dict:
    return asdict(record)
