"""Replanning after a failure: what the planner is told, and the plan it should answer with.

When a step fails twice the executor asks the planner for a new plan from where the robot
stands. The planner reads a *recovery case* (``prompts/recovery.txt``): the instruction, the
calls done so far, what the gripper holds, what stands open, and the call that failed with
the kind of failure, in the planner's words (`FAILURE_KINDS`: "not found", "unreachable",
"blocked", "no room", "grasp missed", "grasp lost", and "failed" for every other). The planner
imports nothing of the robot side: the executor translates a skill's own failure kind into
these words (`agent.executor.recovery_kind`). It answers with the calls still to do.

The right answer (`continuation`) follows from the plan being run, where it failed and how:

- a failed ``goto`` is tried again: the rest of the plan from it;
- any other failed call is approached again: the goto that led to it, then the rest;
- a lost grasp (the held object slipped out on the way or while being put down) fetches the
  object again first: ``goto(X) pick_up(X)``, then the goto to where it was going (when the
  failed call was not that goto), then the rest.

The failure kind is what changes the answer: after "not found" at ``place_in("fridge")`` the
robot still holds the bottle and goes back to the fridge, after "grasp lost" it fetches the
bottle first. Plans are walked in the order the executor runs them (hands-free order,
`planner.scheduling`), so the training cases see the states the executor reports.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass

from planner.failure_kinds import (
    BLOCKED,
    FAILED,
    FAILURE_KINDS,
    GRASP_LOST,
    GRASP_MISSED,
    NO_ROOM,
    NOT_FOUND,
    UNREACHABLE,
)
from planner.grammar import Plan, SkillCall
from planner.scheduling import hands_free
from planner.simulation import PlanState, simulate, walk
from planner.verbs import NEEDS_HELD_VERBS, spec_of
from planner.vocabulary import Verb

# The failure words are the executor's too; they are defined with the verb table, which names
# the failures each verb can meet (`planner.verbs.VerbSpec.failures`).
__all__ = [
    "BLOCKED", "FAILED", "FAILURE_KINDS", "GRASP_LOST", "GRASP_MISSED", "NEEDS_HELD", "NO_ROOM", "NOT_FOUND",
    "RECOVERY_MAX_CALLS", "UNREACHABLE", "Recovery", "continuation", "drafted_recovery", "gripper_problem",
    "recovery_case", "state_after",
]  # fmt: skip

# The longest answer a recovery case can need: a lost grasp early in a long plan run in
# hands-free order (the fetch again, the approach and the rest) is 9 calls over the train split.
RECOVERY_MAX_CALLS = 10


@dataclass(frozen=True)
class Recovery:
    """What a replanning planner is told: the calls done (in the order run), the object held
    (None: nothing), the receptacles standing open, the call that failed and how."""

    done: tuple[SkillCall, ...]
    held: str | None
    opened: tuple[str, ...]
    failed: SkillCall
    kind: str

    def __post_init__(self) -> None:
        if self.kind not in FAILURE_KINDS:
            raise ValueError(f"unknown failure kind {self.kind!r}; kinds: {', '.join(FAILURE_KINDS)}")
        object.__setattr__(self, "done", tuple(self.done))
        object.__setattr__(self, "opened", tuple(sorted(self.opened)))


def state_after(calls: Sequence[SkillCall]) -> tuple[str | None, tuple[str, ...]]:
    """(object held, receptacles open) after ``calls`` all succeeded from empty hands, all closed."""
    after = simulate(calls)[-1]
    return after.held, tuple(sorted(after.opened))


def _last_goto(calls: Sequence[SkillCall]) -> SkillCall | None:
    return next((c for c in reversed(calls) if c.verb == Verb.GOTO), None)


# Calls that need an object in the gripper (they put it down or use it).
NEEDS_HELD = NEEDS_HELD_VERBS


def gripper_problem(plan: Plan, held: str | None) -> str | None:
    """Why ``plan`` cannot run from a gripper holding ``held`` (None: empty): a call that needs
    something held while nothing is, or a fetch with the gripper full; None when it can.

    A recovery answer is checked with it before it runs: the model answers most recovery cases
    as the rule does, but not all, and one that forgot the fetch would place nothing.
    """
    for call, before in walk(plan, PlanState(held=held)):
        spec = spec_of(call.verb)
        if spec.fills and before.held is not None:
            return f"{call} while the {before.held} is still in the gripper"
        if spec.needs_held and before.held is None:
            return f"{call} with nothing in the gripper"
    return None


def continuation(plan: Plan, index: int, kind: str) -> tuple[Recovery, Plan]:
    """The recovery case and its answer when ``plan`` (in the order run) fails at call
    ``index`` with a failure of ``kind`` (module docstring)."""
    if not 0 <= index < len(plan):
        raise ValueError(f"index {index} is outside a plan of {len(plan)} calls")
    calls = list(plan)
    done, failed, rest = calls[:index], calls[index], calls[index:]
    held, opened = state_after(done)
    lost = held if kind == GRASP_LOST and not spec_of(failed.verb).fills else None
    again: list[SkillCall] = []
    if lost is not None:
        again += [SkillCall(Verb.GOTO, lost), SkillCall(Verb.PICK_UP, lost)]
        held = None
    if failed.verb != Verb.GOTO:
        approach = _last_goto(done)
        if approach is not None:
            again.append(approach)
    return Recovery(tuple(done), held, opened, failed, kind), Plan(tuple(again + rest))


def recovery_case(plan: Plan, rng: random.Random) -> tuple[Recovery, Plan]:
    """A random failure of ``plan`` (in the order run): a call and a kind it can meet."""
    calls = list(plan)
    index = rng.randrange(len(calls))
    failed = calls[index]
    held, _ = state_after(calls[:index])
    spec = spec_of(failed.verb)
    kinds = (*spec.failures, *spec.failures_carrying) if held is not None else spec.failures
    return continuation(plan, index, rng.choice(kinds))


def drafted_recovery(guess: Plan, recovery: Recovery) -> Plan:
    """A guess of the answer to ``recovery`` for speculative decoding: the rule's answer for
    ``guess`` (a guessed full plan) when, run in hands-free order, it did what ``recovery``
    says was done and then reached the failed call; empty otherwise."""
    calls = list(hands_free(guess))
    index = len(recovery.done)
    if index >= len(calls) or tuple(calls[:index]) != recovery.done or calls[index] != recovery.failed:
        return Plan(())
    return continuation(Plan(tuple(calls)), index, recovery.kind)[1]
