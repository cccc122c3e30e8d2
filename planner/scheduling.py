"""Free hands before opening: reorder a plan so that no open_object runs with a full gripper.

The canonical plans of docs/SKILLS.md open the destination after the object was picked up (family 4:
goto(Y) pick_up(X) goto(Z) open_object(Z) place_in(Z) close_object(Z)). A Stretch has one
gripper, and every way it opens a door or drawer needs the fingers: run in that order, the
robot would drop X to take the handle. The executor therefore runs an equivalent order, with
the opening done before the fetch: goto(Z) open_object(Z) goto(Y) pick_up(X) goto(Z)
place_in(Z) close_object(Z). Opening Z does not depend on X, so the task and every call stay
the same; only the order changes, and the robot walks to Z once more.

The rule, applied until nothing changes: a call that needs the fingers though it takes nothing
(``needs_empty_hand`` in the verb table: open_object) reached while the gripper holds something
(filled by a fetch, emptied by a place or hand-over: `planner.simulation`) is moved, with a
goto(Z) before it, to just before the fetch that filled the gripper: the goto that led to the
pick (over any such opening between them, as in family 11's goto(Y) open_object(Y)
pick_up(X)). An opening that cannot be moved (the object was held when the plan started) is
left where it is; the skill then says why it cannot run.
"""

from __future__ import annotations

from planner.grammar import Plan, SkillCall
from planner.simulation import PlanState, walk
from planner.verbs import spec_of
from planner.vocabulary import Verb


def _fetch_start(calls: list[SkillCall], pick: int) -> int:
    """Index of the goto that began the fetch ending in ``calls[pick]`` (the pick itself if none)."""
    j = pick - 1
    while j >= 0 and spec_of(calls[j].verb).needs_empty_hand:
        j -= 1
    return j if j >= 0 and calls[j].verb == Verb.GOTO else pick


def _first_move(calls: list[SkillCall], held_at_start: str | None) -> list[SkillCall] | None:
    """The calls with the first movable full-handed opening moved (module docstring), or None."""
    fetch = None
    for i, (call, before) in enumerate(walk(calls, PlanState(held=held_at_start))):
        spec = spec_of(call.verb)
        if spec.fills:
            fetch = _fetch_start(calls, i)
        elif spec.empties:
            fetch = None
        elif spec.needs_empty_hand and before.held is not None and fetch is not None:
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
