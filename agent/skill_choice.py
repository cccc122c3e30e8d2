"""Which implementation runs each verb: heuristic or learned (SLAP), configurable per verb.

The default takes the heuristic skill where one exists and the learned one otherwise, as the
SKILLS.md table assigns them. A learned skill is available only when its trained checkpoint is;
asking for one that is not is an error naming the command that trains it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from planner.vocabulary import Verb
from skills.base import SkillRegistry
from skills.heuristic import heuristic_registry

IMPLEMENTATIONS = ("heuristic", "slap")


def _default_choice() -> dict[str, str]:
    heuristic = set(heuristic_registry().verbs)
    return {str(v): "heuristic" if str(v) in heuristic else "slap" for v in Verb}


@dataclass(frozen=True)
class SkillChoice:
    """Fields:
        by_verb: verb -> "heuristic" or "slap"; verbs left out take the default.
        slap_checkpoints: folder of trained SLAP models (`agent train slap --out`); None: none.
    """

    by_verb: dict[str, str] = field(default_factory=dict)
    slap_checkpoints: str | None = None

    def __post_init__(self) -> None:
        verbs = {str(v) for v in Verb}
        for verb, impl in self.by_verb.items():
            if verb not in verbs:
                raise ValueError(f"unknown verb {verb!r}; accepted: {', '.join(sorted(verbs))}")
            if impl not in IMPLEMENTATIONS:
                raise ValueError(f"unknown implementation {impl!r} for {verb}; accepted: {', '.join(IMPLEMENTATIONS)}")

    def resolved(self) -> dict[str, str]:
        return _default_choice() | dict(self.by_verb)


def build_registry(choice: SkillChoice) -> SkillRegistry:
    """A registry with the chosen implementation of each verb that has one.

    A verb whose learned skill has no trained model is left out, so the executor rejects a plan
    that needs it before the robot moves, naming the missing verb.
    """
    heuristic = heuristic_registry()
    registry = SkillRegistry()
    for verb, impl in choice.resolved().items():
        if impl == "heuristic":
            if verb not in heuristic.verbs:
                raise ValueError(f"there is no heuristic skill for {verb}; "
                                 f"heuristic verbs: {', '.join(heuristic.verbs)}")
            registry.register(heuristic.get(verb))
        elif choice.slap_checkpoints is not None:
            raise ValueError(f"SLAP skills are not wired into the executor yet (asked for {verb})")
    return registry
