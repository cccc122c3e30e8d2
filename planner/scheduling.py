"""Free hands before opening: reorder a plan so that no open_object runs with a full gripper.

The canonical plans of SKILLS.md open the destination after the object was picked up (family 4:
goto(Y) pick_up(X) goto(Z) open_object(Z) place_in(Z) close_object(Z)). A Stretch has one
gripper, and every way it opens a door or drawer needs the fingers: run in that order, the
robot would drop X to take the handle. The executor therefore runs an equivalent order, with
the opening done before the fetch: goto(Z) open_object(Z) goto(Y) pick_up(X) goto(Z)
place_in(Z) close_object(Z). Opening Z does not depend on X, so the task and every call stay
the same; only the order changes, and the robot walks to Z once more.

The rule, applied until nothing changes: an open_object(Z) reached while the gripper holds
something (filled by pick_up or take_from_human, emptied by place_on, place_in or hand_over) is
moved, with a goto(Z) before it, to just before the fetch that filled the gripper: the goto
that led to the pick (over any open_object between them, as in family 11's goto(Y)
open_object(Y) pick_up(X)). An opening that cannot be moved (the object was held when the plan
started) is left where it is; the skill then says why it cannot run.
"""

from __future__ import annotations

from planner.grammar import Plan, SkillCall
from planner.vocabulary import Verb

FILLS = (Verb.PICK_UP, Verb.TAKE_FROM_HUMAN)
EMPTIES = (Verb.PLACE_ON, Verb.PLACE_IN, Verb.HAND_OVER)


def _fetch_start(calls: list[SkillCall], pick: int) -> int:
    """Index of the goto that began the fetch ending in ``calls[pick]`` (the pick itself if none)."""
    j = pick - 1
    while j >= 0 and calls[j].verb == Verb.OPEN_OBJECT:
        j -= 1
    return j if j >= 0 and calls[j].verb == Verb.GOTO else pick


def _first_move(calls: list[SkillCall], held_at_start: str | None) -> list[SkillCall] | None:
    """The calls with the first movable full-handed opening moved (module docstring), or None."""
    held, fetch = held_at_start, None
    for i, call in enumerate(calls):
        if call.verb in FILLS:
            held, fetch = call.arg, _fetch_start(calls, i)
        elif call.verb in EMPTIES:
            held, fetch = None, None
        elif call.verb == Verb.OPEN_OBJECT and held is not None and fetch is not None:
            return [*calls[:fetch], SkillCall(Verb.GOTO, call.arg), call, *calls[fetch:i], *calls[i + 1:]]
    return None


def hands_free(plan: Plan, held_at_start: str | None = None) -> Plan:
    """``plan`` with every movable opening done before the fetch that would fill the gripper."""
    calls = list(plan)
    for _ in range(len(calls)):
        moved = _first_move(calls, held_at_start)
        if moved is None:
            break
        calls = moved
    return Plan(tuple(calls))
