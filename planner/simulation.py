"""What a plan leaves in the gripper, standing open and delivered, call by call.

Every part of the project that reasons about a plan symbolically (the hands-free reordering,
the state a failure leaves, the executor's deliveries, a plan's goal) walks it the same way:
each call's effect is its row of the verb table (`planner.verbs`), applied by `step`. The walk
assumes every call succeeds as the table says; it is what a plan means, not what the robot did.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from planner.grammar import SkillCall
from planner.verbs import spec_of


def _no_deliveries() -> Mapping[str, tuple[str, str]]:
    return MappingProxyType({})


@dataclass(frozen=True)
class PlanState:
    """Fields:
        held: the object in the gripper; None when it is empty.
        opened: the receptacles standing open.
        delivered: per object put down since it was last fetched, the call that put it down
            (verb name, argument), keyed by the object held when it was put down, in the order
            first delivered (the executor keeps the same record, `agent.executor.note_delivery`).
    """

    held: str | None = None
    opened: frozenset[str] = frozenset()
    delivered: Mapping[str, tuple[str, str]] = field(default_factory=_no_deliveries)

    def __post_init__(self) -> None:
        object.__setattr__(self, "opened", frozenset(self.opened))
        object.__setattr__(self, "delivered", MappingProxyType(dict(self.delivered)))


def step(state: PlanState, call: SkillCall) -> PlanState:
    """The state after ``call`` succeeds from ``state``: a fetch fills the gripper with its
    argument (and takes back its delivery), an emptying call delivers what was held there, an
    opening or closing leaves its argument open or closed."""
    spec = spec_of(call.verb)
    held, opened, delivered = state.held, set(state.opened), dict(state.delivered)
    if spec.fills:
        delivered.pop(call.arg, None)
        held = call.arg
    elif spec.empties:
        if held is not None:
            delivered[held] = (spec.verb.value, call.arg)
        held = None
    if spec.opens:
        opened.add(call.arg)
    elif spec.closes:
        opened.discard(call.arg)
    return PlanState(held, frozenset(opened), delivered)


def simulate(calls: Iterable[SkillCall], start: PlanState | None = None) -> tuple[PlanState, ...]:
    """The states a run of ``calls`` passes through from ``start`` (default: empty gripper,
    everything closed, nothing delivered): ``states[i]`` is the state before call ``i``, and
    the last is the state after them all (one more state than calls)."""
    states = [start if start is not None else PlanState()]
    for call in calls:
        states.append(step(states[-1], call))
    return tuple(states)


def walk(calls: Iterable[SkillCall], start: PlanState | None = None) -> list[tuple[SkillCall, PlanState]]:
    """Each of ``calls`` with the state it starts from (`simulate`)."""
    calls = list(calls)
    return list(zip(calls, simulate(calls, start)[:-1], strict=True))
