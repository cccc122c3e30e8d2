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

from planner.grammar import Plan, SkillCall
from planner.scheduling import EMPTIES, FILLS, hands_free
from planner.vocabulary import Verb

NOT_FOUND = "not found"
UNREACHABLE = "unreachable"
BLOCKED = "blocked"
NO_ROOM = "no room"
GRASP_MISSED = "grasp missed"
GRASP_LOST = "grasp lost"
FAILED = "failed"
# The longest answer a recovery case can need: a lost grasp early in a long plan run in
# hands-free order (the fetch again, the approach and the rest) is 9 calls over the train split.
RECOVERY_MAX_CALLS = 10
FAILURE_KINDS = (NOT_FOUND, UNREACHABLE, BLOCKED, NO_ROOM, GRASP_MISSED, GRASP_LOST, FAILED)

# The failures each verb can meet, for generating recovery cases (a goto only loses its
# object when something is carried; `recovery_case` adds that).
_KINDS_BY_VERB: dict[Verb, tuple[str, ...]] = {
    Verb.GOTO: (NOT_FOUND, UNREACHABLE, BLOCKED),
    Verb.PICK_UP: (NOT_FOUND, UNREACHABLE, BLOCKED, GRASP_MISSED),
    Verb.TAKE_FROM_HUMAN: (NOT_FOUND, GRASP_MISSED),
    Verb.PLACE_ON: (NOT_FOUND, UNREACHABLE, BLOCKED, NO_ROOM, GRASP_LOST),
    Verb.PLACE_IN: (NOT_FOUND, UNREACHABLE, BLOCKED, NO_ROOM, GRASP_LOST),
    Verb.POUR_INTO: (NOT_FOUND, UNREACHABLE, GRASP_LOST),
    Verb.HAND_OVER: (NOT_FOUND, UNREACHABLE, GRASP_LOST),
    Verb.WIPE: (NOT_FOUND, BLOCKED, GRASP_LOST),
    Verb.OPEN_OBJECT: (NOT_FOUND, UNREACHABLE, BLOCKED),
    Verb.CLOSE_OBJECT: (NOT_FOUND, UNREACHABLE, BLOCKED),
}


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
    held: str | None = None
    opened: set[str] = set()
    for call in calls:
        if call.verb in FILLS:
            held = call.arg
        elif call.verb in EMPTIES:
            held = None
        elif call.verb == Verb.OPEN_OBJECT:
            opened.add(call.arg)
        elif call.verb == Verb.CLOSE_OBJECT:
            opened.discard(call.arg)
    return held, tuple(sorted(opened))


def _last_goto(calls: Sequence[SkillCall]) -> SkillCall | None:
    return next((c for c in reversed(calls) if c.verb == Verb.GOTO), None)


# Calls that need an object in the gripper (they put it down or use it).
NEEDS_HELD = (*EMPTIES, Verb.POUR_INTO, Verb.WIPE)


def gripper_problem(plan: Plan, held: str | None) -> str | None:
    """Why ``plan`` cannot run from a gripper holding ``held`` (None: empty): a call that needs
    something held while nothing is, or a fetch with the gripper full; None when it can.

    A recovery answer is checked with it before it runs: the model answers most recovery cases
    as the rule does, but not all, and one that forgot the fetch would place nothing.
    """
    for call in plan:
        if call.verb in FILLS:
            if held is not None:
                return f"{call} while the {held} is still in the gripper"
            held = call.arg
        elif call.verb in NEEDS_HELD:
            if held is None:
                return f"{call} with nothing in the gripper"
            if call.verb in EMPTIES:
                held = None
    return None


def continuation(plan: Plan, index: int, kind: str) -> tuple[Recovery, Plan]:
    """The recovery case and its answer when ``plan`` (in the order run) fails at call
    ``index`` with a failure of ``kind`` (module docstring)."""
    if not 0 <= index < len(plan):
        raise ValueError(f"index {index} is outside a plan of {len(plan)} calls")
    calls = list(plan)
    done, failed, rest = calls[:index], calls[index], calls[index:]
    held, opened = state_after(done)
    lost = held if kind == GRASP_LOST and failed.verb not in FILLS else None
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
    kinds = _KINDS_BY_VERB[failed.verb]
    if failed.verb == Verb.GOTO and held is not None:
        kinds = (*kinds, GRASP_LOST)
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
