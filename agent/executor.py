"""The executor: skill code in, skill calls dispatched, every step's outcome reported.

It parses with the planner's grammar (never `exec`/`eval`), checks the whole plan before the
robot moves (every verb has a registered skill, every noun is in the vocabulary with the right
role and, when an inventory is given, exists in this apartment), then runs the calls in order.

Before a plan runs (the first and every replan) it is put in hands-free order
(`planner.scheduling.hands_free`): an opening the plan asks for while the gripper would be full
is done before the fetch instead; ``ExecutionReport.planned`` keeps the plans as given.

Failure handling, in order: a failed step is retried after re-observing (a head sweep that
refreshes the maps, looking for the step's argument); if it fails again and a replanner is
given, the replanner is asked for a new plan from the current state with the failure's kind
and reason, at most ``max_replans`` times (a planner's `PlannerReplanner`, or for a given plan
`ResumeReplanner`, the same plan resumed); otherwise the run stops with the reason. A physics fault stops the
run at once: the world cannot be trusted after it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

from planner.gate import PlannerInputError
from planner.grammar import Plan, SkillCall, SkillCodeError, parse_plan, plan_problems
from planner.recovery import (
    BLOCKED,
    FAILED,
    GRASP_LOST,
    GRASP_MISSED,
    NO_ROOM,
    NOT_FOUND,
    UNREACHABLE,
    Recovery,
    gripper_problem,
)
from planner.scheduling import hands_free
from planner.simulation import PlanState, step
from planner.verbs import spec_of
from planner.vocabulary import Verb
from skills.base import ExecutionState, SkillContext, SkillRegistry, SkillResult
from skills.failures import FailureKind
from skills.looking import look_around


class PlanRejected(ValueError):
    """The plan cannot be run here; the message lists every problem found, one per line."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("the plan was rejected before the robot moved:\n  " + "\n  ".join(problems))
        self.problems = problems


@dataclass(frozen=True)
class ExecutorConfig:
    """How hard the executor tries.

    Fields:
        retries: re-observe and retry a failed step this many times before replanning (the issue: 1).
        max_replans: how many times the replanner may be asked for a new plan in one run.
        max_steps: a bound on executed calls over all plans, so replanning cannot loop forever.
        free_hands: run plans in hands-free order (module docstring); False runs them as given.
        map_plan_nouns: while a plan runs, every look that searches for something also maps the
            plan's other nouns (`WorldModel.also_look_for`), so a later step's object seen on
            the way is not searched for again.
    """

    retries: int = 1
    max_replans: int = 1
    max_steps: int = 24
    free_hands: bool = True
    map_plan_nouns: bool = True

    def __post_init__(self) -> None:
        if self.retries < 0:
            raise ValueError(f"retries must be >= 0, got {self.retries}")
        if self.max_replans < 0:
            raise ValueError(f"max_replans must be >= 0, got {self.max_replans}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")


@dataclass(frozen=True)
class StepOutcome:
    """One attempt at one call: which plan (0 = the first, 1 = after the first replan), which
    step of that plan, which attempt, and the skill's result."""

    plan_round: int
    index: int
    attempt: int
    call: SkillCall
    result: SkillResult

    @property
    def physics_fault(self) -> bool:
        return "physics_fault" in self.result.details


@dataclass
class ExecutionReport:
    """Everything that happened: the plans run (after scheduling), the plans as given, each
    attempt, and why the run stopped."""

    plans: list[Plan] = field(default_factory=list)
    planned: list[Plan] = field(default_factory=list)
    outcomes: list[StepOutcome] = field(default_factory=list)
    completed: bool = False
    stop_reason: str = ""
    interrupted: bool = False

    @property
    def failures_by_verb(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for o in self.outcomes:
            if not o.result.success:
                counts[str(o.call.verb)] = counts.get(str(o.call.verb), 0) + 1
        return counts


class Replanner(Protocol):
    """Gives a new plan for ``instruction`` from the current state, told what failed and why:
    ``kind`` is the failure's kind (None when the skill gave none), ``reason`` its words."""

    def replan(self, instruction: str, done: list[SkillCall], failed: SkillCall, reason: str,
               state: ExecutionState, *, kind: FailureKind | None) -> Plan: ...


# What the planner is told for each kind of skill failure (`planner.recovery.FAILURE_KINDS`).
# The planner's words are fewer than the kinds: a kind that needs the same next calls shares a
# word (an object not in the gripper is fetched again like a lost one; a receptacle not open is
# approached again like a blocked one), and every kind whose answer is no different from a
# plain retry of the approach is "failed".
RECOVERY_KINDS: dict[FailureKind, str] = {
    FailureKind.NOT_FOUND: NOT_FOUND,
    FailureKind.UNREACHABLE: UNREACHABLE,
    FailureKind.BLOCKED: BLOCKED,
    FailureKind.COLLISION: FAILED,
    FailureKind.NO_ROOM: NO_ROOM,
    FailureKind.GRASP_MISSED: GRASP_MISSED,
    FailureKind.GRASP_LOST: GRASP_LOST,
    FailureKind.NOT_HELD: GRASP_LOST,
    FailureKind.HANDS_FULL: FAILED,
    FailureKind.WRONG_GRASP: FAILED,
    FailureKind.NOT_OPEN: BLOCKED,
    FailureKind.NO_STAIN: FAILED,
    FailureKind.STAIN_LEFT: FAILED,
    FailureKind.NO_SKILL: FAILED,
    FailureKind.PHYSICS_FAULT: FAILED,
    FailureKind.WORLD_DISAGREES: FAILED,
    FailureKind.GOAL_UNMET: FAILED,
    FailureKind.REJECTED: FAILED,
    FailureKind.STEP_LIMIT: FAILED,
    FailureKind.INTERNAL_ERROR: FAILED,
}


def recovery_kind(kind: FailureKind | None) -> str:
    """The planner's word (`planner.recovery.FAILURE_KINDS`) for a skill failure of ``kind``;
    "failed" when the skill gave no kind. The planner imports nothing of the robot side, so the
    translation lives here, with the executor that hands failures to it."""
    return FAILED if kind is None else RECOVERY_KINDS[kind]


def reobserve(ctx: SkillContext, call: SkillCall) -> None:
    """Look around for the step's argument, refreshing the occupancy and instance maps."""
    look_around(ctx, [call.arg])


def load_plan(text: str) -> Plan:
    """Skill code -> Plan; blank lines and ``#`` comment lines are allowed in plan files."""
    lines = [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise SkillCodeError("the plan is empty: it needs at least one call such as goto(\"bottle\")")
    return parse_plan("\n".join(lines))


class Executor:
    """Runs plans on a `SkillContext` through a `SkillRegistry`."""

    def __init__(self, registry: SkillRegistry, config: ExecutorConfig | None = None,
                 replanner: Replanner | None = None,
                 reobserve_fn: Callable[[SkillContext, SkillCall], None] = reobserve) -> None:
        self.registry = registry
        self.config = config or ExecutorConfig()
        self.replanner = replanner
        self._reobserve = reobserve_fn

    def check(self, plan: Plan, inventory: Iterable[str] | None = None) -> Plan:
        """The plan itself when it can run; otherwise `PlanRejected` naming every problem."""
        problems = list(plan_problems(plan)) if len(plan) else ["the plan is empty"]
        known = set(self.registry.verbs)
        available = set(inventory) if inventory is not None else None
        for i, call in enumerate(plan, start=1):
            if str(call.verb) not in known:
                problems.append(f"step {i} {call}: no skill is registered for {str(call.verb)!r} "
                                f"(registered: {', '.join(sorted(known))})")
            elif not getattr(self.registry.get(str(call.verb)), "trained_for", lambda arg: True)(call.arg):
                problems.append(f"step {i} {call}: the learned {call.verb} skill was not trained for {call.arg!r}")
            if available is not None and call.arg not in available:
                problems.append(f"step {i} {call}: this apartment has no {call.arg!r} "
                                f"(it has: {', '.join(sorted(available))})")
        if problems:
            raise PlanRejected(problems)
        return plan

    def run(self, plan: Plan, ctx: SkillContext, instruction: str = "",
            on_outcome: Callable[[StepOutcome], None] | None = None,
            inventory: Iterable[str] | None = None,
            on_plan: Callable[[Plan, int], None] | None = None) -> ExecutionReport:
        """Execute ``plan`` (checked first); ``on_plan`` hears each plan as it starts (0 = the
        first, then one per replan) and ``on_outcome`` every attempt as it finishes.

        A KeyboardInterrupt is not swallowed: the report so far is attached to it as
        ``report`` so the caller can stop the robot and still write its recording.
        """
        inventory = list(inventory) if inventory is not None else None
        report = ExecutionReport(planned=[plan])
        plan = self._schedule(plan, ctx)
        report.plans.append(self.check(plan, inventory))
        if on_plan is not None:
            on_plan(plan, 0)
        pending = list(plan)
        done: list[SkillCall] = []
        index = 0
        try:
            while pending:
                if len(report.outcomes) >= self.config.max_steps:
                    report.stop_reason = f"stopped after {self.config.max_steps} skill calls"
                    return report
                call = pending[0]
                held = ctx.state.held
                outcome = self._attempt(call, ctx, len(report.plans) - 1, index, report, on_outcome)
                if outcome.physics_fault:
                    report.stop_reason = f"step {call} ended the episode: {outcome.result.reason}"
                    return report
                if outcome.result.success:
                    note_delivery(ctx.state, call, held)
                    done.append(pending.pop(0))
                    index += 1
                    continue
                reason = outcome.result.reason
                if self.replanner is None or len(report.plans) > self.config.max_replans:
                    report.stop_reason = f"{call} failed: {reason}"
                    return report
                try:
                    new_plan = self.replanner.replan(instruction, done, call, reason, ctx.state,
                                                     kind=outcome.result.kind)
                except PlannerInputError as err:
                    report.stop_reason = f"{call} failed: {reason}; replanning was refused: {err}"
                    return report
                report.planned.append(new_plan)
                if not len(new_plan):
                    report.stop_reason = f"{call} failed: {reason}; the replan left nothing to do"
                    return report
                new_plan = self._schedule(new_plan, ctx)
                report.plans.append(self.check(new_plan, inventory))
                if on_plan is not None:
                    on_plan(new_plan, len(report.plans) - 1)
                pending, index = list(new_plan), 0
            report.completed = True
            return report
        except KeyboardInterrupt as interrupt:
            report.interrupted = True
            report.stop_reason = "interrupted by the user"
            interrupt.report = report
            raise

    def _schedule(self, plan: Plan, ctx: SkillContext) -> Plan:
        """The plan in the order it runs; with ``map_plan_nouns`` its nouns become what every
        look also maps."""
        scheduled = hands_free(plan, ctx.state.held) if self.config.free_hands else plan
        if self.config.map_plan_nouns:
            ctx.world_model.also_look_for = tuple(dict.fromkeys(call.arg for call in scheduled))
        return scheduled

    def _attempt(self, call: SkillCall, ctx: SkillContext, plan_round: int, index: int, report: ExecutionReport,
                 on_outcome: Callable[[StepOutcome], None] | None) -> StepOutcome:
        skill = self.registry.get(str(call.verb))
        outcome = None
        for attempt in range(self.config.retries + 1):
            if attempt:
                self._reobserve(ctx, call)
            outcome = StepOutcome(plan_round, index, attempt, call, skill.run(ctx, call.arg))
            report.outcomes.append(outcome)
            if on_outcome is not None:
                on_outcome(outcome)
            if outcome.result.success or outcome.physics_fault:
                break
        assert outcome is not None
        return outcome


def note_delivery(state: ExecutionState, call: SkillCall, held_before: str | None) -> None:
    """Record in ``state`` what a successful ``call`` delivered (the object held before it, put
    down by a place or hand-over) or took back (a fetch clears the object's delivery): the
    verb table's step (`planner.simulation.step`) from what was held, deliveries only."""
    after = step(PlanState(held=held_before, delivered=state.delivered), call)
    state.delivered.clear()
    state.delivered.update(after.delivered)


def _skip_deliveries(calls: list[SkillCall], state: ExecutionState) -> list[SkillCall]:
    """``calls`` without the fetches of objects already delivered where they go: for such an
    object, its goto and fetch and the call that puts it down (the same verb and place) are
    dropped; what comes between (a goto to the place, closing it afterwards) stays."""
    out = list(calls)
    for obj, (verb, place) in state.delivered.items():
        fetch = next((i for i, c in enumerate(out) if spec_of(c.verb).fills and c.arg == obj), None)
        if fetch is None:
            continue
        put = next((j for j in range(fetch + 1, len(out))
                    if str(out[j].verb) == verb and out[j].arg == place), None)
        if put is None:
            continue
        drop = {fetch, put}
        if fetch > 0 and out[fetch - 1].verb == Verb.GOTO and out[fetch - 1].arg == obj:
            drop.add(fetch - 1)
        out = [c for k, c in enumerate(out) if k not in drop]
    return out


def resume_plan(plan: Plan, state: ExecutionState) -> Plan:
    """The part of a fresh plan still to do from ``state``: what is already held need not be
    fetched again, what was already put where the plan puts it need not be fetched and put
    there again, and a receptacle already open need not be opened again.

    "Already open" is what stood open when the replan was asked for and no kept call has closed
    since; an opening the fresh plan itself repeats is left to the skill, so this walks its own
    set of what is open rather than `planner.simulation.simulate`.
    """
    calls = _skip_deliveries(list(plan), state)
    if state.held is not None:
        grasps = [i for i, c in enumerate(calls) if c.arg == state.held and spec_of(c.verb).fills]
        if grasps:
            calls = calls[grasps[-1] + 1:]
    opened = set(state.opened)
    kept = []
    for c in calls:
        spec = spec_of(c.verb)
        if spec.opens and c.arg in opened:
            continue
        if spec.closes:
            opened.discard(c.arg)
        kept.append(c)
    return Plan(tuple(kept))


class ResumeReplanner:
    """Replanning without a planner, for a given plan (a plan file, the end-to-end evaluation's
    ground-truth plans): the same plan again, cut to what is left from the current state
    (`resume_plan`): a failed fetch is fetched again from a fresh search, a receptacle already
    opened is not opened again."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan

    def replan(self, instruction: str, done: list[SkillCall], failed: SkillCall, reason: str,
               state: ExecutionState, *, kind: FailureKind | None) -> Plan:
        return resume_plan(self.plan, state)


class PlannerReplanner:
    """Replanning through a planner with a ``plan(instruction) -> Plan`` method.

    A planner that can recover (``can_recover``: the fine-tuned planner) is given a recovery
    case (`planner.recovery`): what was done, what is held and open, the failed call and the
    kind of its failure in the planner's words (`recovery_kind`); it answers with the calls
    still to do. Any other planner, and a recovery answer that cannot run from what the gripper
    holds (`planner.recovery.gripper_problem`: a place with nothing held, a fetch with the
    gripper full) or that the planner refused (it named something the instruction does not),
    is replaced by the instruction planned again. Either plan is then cut to what is left from
    the current state (`resume_plan`: nothing already held is fetched, nothing already open is
    opened).
    """

    def __init__(self, planner) -> None:
        self.planner = planner

    def replan(self, instruction: str, done: list[SkillCall], failed: SkillCall, reason: str,
               state: ExecutionState, *, kind: FailureKind | None) -> Plan:
        if getattr(self.planner, "can_recover", False):
            recovery = Recovery(tuple(done), state.held, tuple(state.opened), failed, recovery_kind(kind))
            try:
                plan = self.planner.recover(instruction, recovery)
            except PlannerInputError:
                plan = None
            if plan is not None and gripper_problem(plan, state.held) is None:
                return resume_plan(plan, state)
        return resume_plan(self.planner.plan(instruction), state)
