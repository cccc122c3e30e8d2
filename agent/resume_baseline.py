"""The replanning baseline that recovery cases are measured against.

Before recovery cases, a failed step was replanned by asking the planner for the whole
instruction again and cutting that plan to what is left (`agent.executor.resume_plan`:
nothing held is fetched again, nothing delivered is delivered again, nothing open is opened
again); the executor still replans that way for a planner that cannot recover, and for
ground-truth plans. `OracleResume` is that scheme with a perfect planner: the first plan is
the case's gold plan, so `agent bench planner --recovery --baseline oracle-resume` measures
how often cutting a correct plan gives the calls truly left, with no model involved.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from agent.executor import resume_plan
from planner.cache import CaseRecord
from planner.gate import PlannerInputError
from planner.grammar import Plan, plan_from_lines
from planner.recovery import Recovery
from planner.scheduling import hands_free
from planner.simulation import simulate
from skills.base import ExecutionState


@dataclass(frozen=True)
class OracleAnswer:
    """The shape of a planner's detailed answer that the benchmark reads (no model: no passes)."""

    plan: Plan
    forwards: int = 0
    drafted: int = 0
    accepted: int = 0


@dataclass(frozen=True)
class OracleModel:
    name: str = "none (oracle first plans cut by resume_plan)"


def state_of(recovery: Recovery) -> ExecutionState:
    """The executor's state when ``recovery`` is asked for: held and open as it says, and the
    deliveries its done calls made (the executor records them as they succeed, by the same
    step: `planner.simulation`)."""
    delivered = simulate(recovery.done)[-1].delivered
    return ExecutionState(held=recovery.held, opened=set(recovery.opened), delivered=dict(delivered))


def resumed(first_plan: Plan, recovery: Recovery) -> Plan:
    """What the executor runs after replanning without recovery cases: the fresh plan cut to
    what is left, in hands-free order from what is held."""
    state = state_of(recovery)
    return hands_free(resume_plan(first_plan, state), state.held)


class OracleResume:
    """A stand-in for the planner in the benchmark: it knows each case's gold first plan."""

    can_recover = True
    model = OracleModel()

    def __init__(self, cases: Iterable[CaseRecord]) -> None:
        self._plans = {c.instruction: plan_from_lines(c.plan) for c in cases}

    def _first_plan(self, instruction: str) -> Plan:
        if instruction not in self._plans:
            raise PlannerInputError(f"the oracle knows only the benchmark's cases, not {instruction!r}")
        return self._plans[instruction]

    def plan(self, instruction: str, family: int | None = None) -> Plan:
        return self._first_plan(instruction)

    def recover_with_details(self, instruction: str, recovery: Recovery) -> OracleAnswer:
        return OracleAnswer(resumed(self._first_plan(instruction), recovery))
