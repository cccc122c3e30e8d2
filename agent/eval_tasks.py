"""Evaluation tasks: for every episode an evaluation runs, how it is set up, when it is valid and
when it succeeded. One registry for the three evaluations:

- ``skill/<verb>``: a heuristic skill from a constructed start (`SkillTask`: the calls it runs,
  which of them are preconditions, the world's check of the last);
- ``slap/<skill>``: a learned skill from its scripted expert's start state (`ExpertTask`; the
  expert's own success check);
- ``e2e/<id>``: an instruction of the end-to-end task set (`PlanTask`; its ground-truth plan's
  goal conditions).

Every task has ``set_up(world, rng)``, which returns the episode's set-up or an `Invalid` saying
why this apartment cannot hold the episode, and ``succeeded(world, setup)``, the world's verdict
after physics settles. Which implementation runs the calls is the evaluation's business
(`agent.skill_eval`, `agent.slap_eval`, `agent.e2e`), not the task's. The objects a task draws
from are fields of its spec, not names in the evaluation's logic.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Protocol

import numpy as np

from agent.goals import ApartmentNouns, goal_conditions, judge
from planner.grammar import SkillCodeError
from planner.verbs import spec_of
from skills.base import SkillResult
from skills.motion.base_planner import BasePlanner, GridMap, PlannerConfig
from skills.motion.standoff import StandoffConfig, choose_standoff
from worlds import success as S
from worlds.apartment.generator import GRID_CELL, furniture_occupancy
from worlds.experts import EXPERTS, Expert
from worlds.world import World

# ---- the shared shape -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Invalid:
    """This apartment cannot hold the episode: why (the episode is left out of the rates)."""

    reason: str


class EvalTask(Protocol):
    """What every evaluation task gives (module docstring)."""

    name: str

    def set_up(self, world: World, rng: np.random.Generator): ...

    def succeeded(self, world: World, setup) -> bool: ...


# ---- heuristic skills from a constructed start ------------------------------------------------------

PICKABLE = ("bottle", "cup", "mug", "apple", "sponge", "lemon", "bowl", "cup of candies")
PLACE_SURFACES = ("table", "kitchen counter", "coffee table", "desk")
POUR_TARGETS = ("bowl", "sink", "pot")
HINGED = ("fridge", "cabinet")
PERSON = "human"


@dataclass(frozen=True)
class Step:
    """One skill call of a skill episode.

    Fields:
        verb, argument: the call.
        precondition: a failure here (the skill's, or ``check`` false) makes the episode
            invalid: it is a set-up step, not the skill under test.
        check: what the world must show after a precondition step (e.g. the object held).
        settle: simulated seconds of physics after the call, before anything is judged.
        label: what the episode's record names as its target from this step on.
    """

    verb: str
    argument: str
    precondition: bool = False
    check: Callable[[World], bool] | None = None
    settle: float = 0.0
    label: str | None = None


@dataclass(frozen=True)
class SkillSetup:
    """A skill episode set up in one apartment: its target and the calls it runs; the last is
    the skill under test."""

    target: str
    steps: tuple[Step, ...]


def ground_truth_grid(world: World) -> GridMap:
    b = world.apartment.layout.bounds
    return GridMap(furniture_occupancy(world.apartment, GRID_CELL), (b.x0, b.y0), GRID_CELL)


def start_near(world: World, obj: str, rng: np.random.Generator, distance: float = 1.2) -> bool:
    """Set-up: put the robot (stowed) about ``distance`` m from ``obj`` (an object, or a piece of
    furniture by category), on free floor, facing a random way."""
    # A generous margin: the episode tests the skill, not squeezing out of a corner.
    planner = BasePlanner(ground_truth_grid(world), config=PlannerConfig(margin=0.2))
    truth = world.ground_truth()
    if obj in truth.index.objects:
        p = truth.object_position(obj)
    else:
        piece = next(f for f in world.apartment.furniture if f.category == obj)
        p = (piece.pose.x, piece.pose.y)
    start = world.joint_state().base
    choice = choose_standoff(planner, (float(p[0]), float(p[1])), start, StandoffConfig(distance=distance))
    if choice is None:
        return False
    pose, _ = choice
    yaw = float(rng.uniform(-math.pi, math.pi))
    if not planner.valid(pose[0], pose[1], yaw):
        yaw = pose[2]
    world.place_robot(pose[0], pose[1], yaw)
    world.step(duration=0.5)
    return True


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


class _JudgedByTheWorld:
    """Skill tasks whose verdict is the world's check alone, whatever the skill reported."""

    def verdict(self, world: World, setup: SkillSetup, result: SkillResult) -> tuple[bool, str | None]:
        """(success, None): the world decides (a skill may report failure and still succeed)."""
        return self.succeeded(world, setup), None


def _held(obj: str) -> Callable[[World], bool]:
    return lambda world: S.object_held(world.ground_truth(), obj)


def _free_objects(world: World, objects: tuple[str, ...]) -> list[str]:
    truth = world.ground_truth()
    return [o for o in objects if o in truth.index.objects and not S.object_in_hand(truth, o)]


def _person_holds_something(world: World) -> bool:
    truth = world.ground_truth()
    return any(S.object_in_hand(truth, o) for o in truth.object_names(role="target"))


@dataclass(frozen=True)
class GotoTask:
    """goto(X) from the apartment's start pose, X drawn from ``objects``.
    Success: goto reported success, X lies within the arm's reach of the final base pose
    (`within_reach`) and the base never struck furniture."""

    name: str = "goto"
    objects: tuple[str, ...] = PICKABLE
    start_near: bool = False

    def set_up(self, world: World, rng: np.random.Generator) -> SkillSetup | Invalid:
        choices = _free_objects(world, self.objects)
        if not choices:
            return Invalid("no object to go to")
        target = str(rng.choice(choices))
        return SkillSetup(target, (Step("goto", target),))

    def verdict(self, world: World, setup: SkillSetup, result: SkillResult) -> tuple[bool, str | None]:
        """(success, why the world disagrees with a reported success, or None)."""
        if result.success and not within_reach(world, setup.target):
            return False, f"goto stopped with the {setup.target} out of the arm's reach"
        if result.success and world.collision_steps > 0:
            return False, "goto reached the target but the base struck furniture on the way"
        return result.success, None

    def succeeded(self, world: World, setup: SkillSetup) -> bool:
        return within_reach(world, setup.target) and world.collision_steps == 0


@dataclass(frozen=True)
class FetchTask(_JudgedByTheWorld):
    """goto(X) then ``name``(X) (pick_up or take_from_human) from about 1.2 m from X; for
    take_from_human X is what the person holds (apartments where they hold nothing are
    invalid), else X is drawn from ``objects``. Success: X held."""

    name: str
    objects: tuple[str, ...] = PICKABLE
    from_person: bool = False
    start_near: bool = True

    def set_up(self, world: World, rng: np.random.Generator) -> SkillSetup | Invalid:
        truth = world.ground_truth()
        if self.from_person:
            held = [o for o in truth.object_names(role="target") if S.object_in_hand(truth, o)]
            if not held:
                return Invalid("the person holds nothing here")
            target = held[0]
        else:
            choices = _free_objects(world, self.objects)
            if not choices:
                return Invalid("no object to fetch")
            target = str(rng.choice(choices))
        if not start_near(world, target, rng):
            return Invalid(f"no free floor near the {target}")
        return SkillSetup(target, (Step("goto", target), Step(self.name, target, settle=0.5)))

    def succeeded(self, world: World, setup: SkillSetup) -> bool:
        return S.object_held(world.ground_truth(), setup.target)


@dataclass(frozen=True)
class DeliverTask(_JudgedByTheWorld):
    """From about 1.2 m from X: goto(X) and pick_up(X) as preconditions (their failure makes the
    episode invalid), then goto(Y) and the skill under test, judged after 1 s of physics.

    ``name`` and what Y is:
      place_on:  X drawn from ``objects``; Y drawn from ``surfaces`` the apartment has.
                 Success: X on Y.
      wipe:      X = ``tool`` (where the person does not hold it); Y drawn from ``surfaces``
                 with a stain. Success: Y wiped (70% of its stain) and X still held.
      pour_into: X = ``container`` (where the person does not hold it); Y drawn from
                 ``pour_targets`` the apartment has. Success: half the candies inside Y.
      hand_over: X drawn from ``objects``, in apartments where the person's hand is empty;
                 Y the person. Success: X at rest in the person's hand, the robot letting go.
    """

    name: str
    objects: tuple[str, ...] = PICKABLE
    surfaces: tuple[str, ...] = PLACE_SURFACES
    pour_targets: tuple[str, ...] = POUR_TARGETS
    tool: str = "sponge"
    container: str = "cup of candies"
    start_near: bool = True

    def __post_init__(self) -> None:
        if self.name not in ("place_on", "wipe", "pour_into", "hand_over") or not spec_of(self.name).needs_held:
            raise ValueError(f"a delivery is place_on, wipe, pour_into or hand_over, not {self.name!r}")

    def _object(self, world: World, rng: np.random.Generator) -> str | Invalid:
        truth = world.ground_truth()
        if self.name == "wipe":
            free = self.tool in truth.index.objects and not S.object_in_hand(truth, self.tool)
            return self.tool if free else Invalid(f"no {self.tool} to wipe with")
        if self.name == "pour_into":
            nouns = ApartmentNouns(truth)
            if self.container not in truth.index.objects or S.object_in_hand(truth, self.container) or not any(
                    t in nouns.volumes for t in self.pour_targets):
                return Invalid(f"no {self.container} and somewhere to pour it")
            return self.container
        if self.name == "hand_over" and _person_holds_something(world):
            return Invalid("the person's hand is full")
        choices = _free_objects(world, self.objects)
        return str(rng.choice(choices)) if choices else Invalid("no object to deliver")

    def _place(self, world: World, rng: np.random.Generator) -> str:
        truth = world.ground_truth()
        if self.name == "hand_over":
            return PERSON
        if self.name == "pour_into":
            volumes = ApartmentNouns(truth).volumes
            return str(rng.choice([t for t in self.pour_targets if t in volumes]))
        wiping = self.name == "wipe"
        return str(rng.choice([s for s in self.surfaces if (truth.stains_on(s) if wiping else truth.surfaces(s))]))

    def set_up(self, world: World, rng: np.random.Generator) -> SkillSetup | Invalid:
        target = self._object(world, rng)
        if isinstance(target, Invalid):
            return target
        if not start_near(world, target, rng):
            return Invalid(f"no free floor near the {target}")
        place = self._place(world, rng)
        label = f"{target} -> {place}"
        act = Step(self.name, target if self.name == "hand_over" else place, settle=1.0)
        return SkillSetup(target, (Step("goto", target, precondition=True),
                                   Step("pick_up", target, precondition=True, check=_held(target)),
                                   Step("goto", place, label=label), act))

    def succeeded(self, world: World, setup: SkillSetup) -> bool:
        truth = world.ground_truth()
        obj, place = setup.target, setup.steps[2].argument
        if self.name == "hand_over":
            return S.object_in_hand(truth, obj)
        if self.name == "pour_into":
            return any(S.candies_in(truth, v) for v in ApartmentNouns(truth).volumes[place])
        if self.name == "wipe":
            return S.surface_wiped(truth, place) and S.object_held(truth, obj)
        return S.object_on_surface(truth, obj, place)


@dataclass(frozen=True)
class DoorTask(_JudgedByTheWorld):
    """Y a hinged-door receptacle drawn from ``doors`` the apartment has, from about 1.2 m from
    it: goto(Y), then open_object(Y) (the heuristic door skill); for close_object, goto and the
    opening are preconditions and close_object(Y) follows. Success: the door open at least half
    its travel, or closed (within 10% of its travel)."""

    name: str
    doors: tuple[str, ...] = HINGED
    start_near: bool = True

    def set_up(self, world: World, rng: np.random.Generator) -> SkillSetup | Invalid:
        truth = world.ground_truth()
        here = sorted({a.category for a in truth.index.articulations.values()} & set(self.doors))
        if not here:
            return Invalid("no hinged door here")
        target = str(rng.choice(here))
        if not start_near(world, target, rng):
            return Invalid(f"no free floor near the {target}")
        closing = self.name == "close_object"
        opening = Step("open_object", target, precondition=closing, settle=1.0,
                       check=lambda w: S.articulation_open(w.ground_truth(), self.door(w, target), 0.5))
        steps = (Step("goto", target, precondition=closing), opening)
        return SkillSetup(target, steps + ((Step("close_object", target, settle=1.0),) if closing else ()))

    @staticmethod
    def door(world: World, category: str) -> str:
        truth = world.ground_truth()
        return next(a.name for a in truth.index.articulations.values() if a.category == category)

    def succeeded(self, world: World, setup: SkillSetup) -> bool:
        truth, door = world.ground_truth(), self.door(world, setup.target)
        if self.name == "open_object":
            return S.articulation_open(truth, door, 0.5)
        return S.articulation_closed(truth, door)


SkillTask = GotoTask | FetchTask | DeliverTask | DoorTask

SKILL_TASKS: Mapping[str, SkillTask] = {t.name: t for t in (
    GotoTask(), FetchTask("pick_up"), DeliverTask("place_on"), FetchTask("take_from_human", from_person=True),
    DoorTask("open_object"), DoorTask("close_object"), DeliverTask("wipe"), DeliverTask("pour_into"),
    DeliverTask("hand_over"),
)}


# ---- learned skills from their experts' start states ------------------------------------------------


@dataclass(frozen=True)
class ExpertSetup:
    """An expert's start state: what its set-up returned and where its plan's interaction point
    is (the measure of the interaction predictor's error)."""

    info: dict
    truth_point: np.ndarray


@dataclass(frozen=True)
class ExpertTask:
    """A learned skill's episode: its scripted expert constructs the start state (the robot at a
    standoff before the receptacle; for place skills the object grasped physically first), and
    the expert's success check judges it."""

    expert: Expert

    @property
    def name(self) -> str:
        return self.expert.skill

    def set_up(self, world: World, rng: np.random.Generator) -> ExpertSetup | Invalid:
        from agent.demo_collection import grasp_for_setup
        from skills.context import context_for
        from worlds.experts.base import after_setup_grasp

        expert = self.expert
        try:
            info = expert.setup(world, rng)
        except RuntimeError as err:
            return Invalid(f"setup: {err}")
        world.step(duration=0.5)
        if expert.holds is not None:
            ctx = context_for(world)
            problem = grasp_for_setup(world, ctx.ik, ctx.arm, expert.holds)
            if problem:
                return Invalid(f"setup: {problem}")
            after_setup_grasp(expert, world, rng, info)
        try:
            point = np.asarray(expert.plan(world, rng, info).interaction_point, dtype=float)
        except RuntimeError as err:
            return Invalid(f"setup: the expert has no plan here ({err})")
        return ExpertSetup(info, point)

    def succeeded(self, world: World, setup: ExpertSetup) -> bool:
        return world.fault is None and self.expert.success(world)


SLAP_TASKS: Mapping[str, ExpertTask] = {skill: ExpertTask(expert) for skill, expert in EXPERTS.items()}


# ---- instructions with ground-truth plans ---------------------------------------------------------

IN_HAND = "{in_hand}"


@dataclass(frozen=True)
class PlanSetup:
    """An end-to-end task in one apartment: the instruction and its ground-truth plan, with the
    person's object filled in."""

    instruction: str
    plan: str


@dataclass(frozen=True)
class PlanTask:
    """One instruction of the task set with its ground-truth plan.

    ``{in_hand}`` stands for the object the person holds in that apartment; such a task is valid
    only where the person holds something, and a task that hands something over is valid only
    where the person's hand is empty (one hand, one object). Valid also needs every noun of the
    plan in the apartment and the goal not holding at the start. Success: the plan's goal
    conditions (`agent.goals`)."""

    id: str
    instruction: str
    plan: tuple[str, ...]

    @property
    def name(self) -> str:
        return self.id

    @property
    def verbs(self) -> tuple[str, ...]:
        return tuple(line.split("(", 1)[0] for line in self.plan)

    def set_up(self, world: World, rng: np.random.Generator | None = None) -> PlanSetup | Invalid:
        from agent.executor import load_plan

        instruction, plan = self.instruction, "\n".join(self.plan)
        if IN_HAND in instruction or IN_HAND in plan:
            held = person_holds(world)
            if held is None:
                return Invalid("the person holds nothing here")
            instruction, plan = instruction.replace(IN_HAND, held), plan.replace(IN_HAND, held)
        elif any(c.verb == "hand_over" for c in load_plan(plan)) and (held := person_holds(world)) is not None:
            return Invalid(f"the person's hand is full (it holds the {held})")
        nouns = ApartmentNouns(world.ground_truth())
        missing = sorted({c.arg for c in load_plan(plan) if not nouns.has(c.arg)})
        if missing:
            return Invalid(f"the apartment has no {', '.join(missing)}")
        if judge(world.ground_truth(), goal_conditions(load_plan(plan))).success:
            return Invalid("the goal already holds at the start")
        return PlanSetup(instruction, plan)

    def succeeded(self, world: World, setup: PlanSetup) -> bool:
        from agent.executor import load_plan

        return judge(world.ground_truth(), goal_conditions(load_plan(setup.plan))).success


def person_holds(world: World) -> str | None:
    """The category of what the person holds, or None."""
    truth = world.ground_truth()
    for category, name in ApartmentNouns(truth).objects.items():
        if S.object_in_hand(truth, name):
            return category
    return None


def load_plan_tasks(path: Path | None = None) -> list[PlanTask]:
    """The end-to-end task set (default: the shipped `agent/data/e2e_tasks.jsonl`); a malformed
    line is a ValueError naming it."""
    from agent.executor import load_plan

    text = path.read_text() if path is not None else \
        resources.files("agent").joinpath("data/e2e_tasks.jsonl").read_text()
    tasks = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            task = PlanTask(str(row["id"]), str(row["instruction"]), tuple(row["plan"]))
            load_plan("\n".join(task.plan).replace(IN_HAND, "cup"))
        except (json.JSONDecodeError, KeyError, TypeError, SkillCodeError) as err:
            raise ValueError(f"task file line {n}: {err}; expected {{\"id\", \"instruction\", \"plan\": [calls]}}") \
                from None
        tasks.append(task)
    if not tasks:
        raise ValueError("the task file has no tasks")
    return tasks


def all_tasks(plan_tasks: list[PlanTask] | None = None) -> dict[str, EvalTask]:
    """Every evaluation task by its registry name: ``skill/<verb>``, ``slap/<skill>``, ``e2e/<id>``."""
    tasks: dict[str, EvalTask] = {f"skill/{k}": v for k, v in SKILL_TASKS.items()}
    tasks |= {f"slap/{k}": v for k, v in SLAP_TASKS.items()}
    tasks |= {f"e2e/{t.id}": t for t in (plan_tasks if plan_tasks is not None else load_plan_tasks())}
    return tasks
