"""Which implementation runs each verb: heuristic or learned (SLAP), configurable per verb.

The default takes the heuristic skill where one exists and the learned one otherwise, as the
SKILLS.md table assigns them. A learned skill is available only when its trained checkpoint is;
asking for one that is not is an error naming the command that trains it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from planner.vocabulary import Verb
from skills.base import SkillRegistry
from skills.heuristic import heuristic_registry

IMPLEMENTATIONS = ("heuristic", "slap")
# The models shipped with the project; `agent train slap --out skills/slap/checkpoints` rebuilds them.
DEFAULT_SLAP_CHECKPOINTS = Path(__file__).resolve().parent.parent / "skills" / "slap" / "checkpoints"


def _default_choice() -> dict[str, str]:
    heuristic = set(heuristic_registry().verbs)
    return {str(v): "heuristic" if str(v) in heuristic else "slap" for v in Verb}


@dataclass(frozen=True)
class SkillChoice:
    """Fields:
        by_verb: verb -> "heuristic" or "slap"; verbs left out take the default.
        slap_checkpoints: folder of trained SLAP models (`agent train slap --out`); None takes
            `DEFAULT_SLAP_CHECKPOINTS` when it holds a trained model, else no learned skills.
        learned: False for a heuristic-only agent (no SLAP model is loaded at all).
    """

    by_verb: dict[str, str] = field(default_factory=dict)
    slap_checkpoints: str | None = None
    learned: bool = True

    def __post_init__(self) -> None:
        verbs = {str(v) for v in Verb}
        for verb, impl in self.by_verb.items():
            if verb not in verbs:
                raise ValueError(f"unknown verb {verb!r}; accepted: {', '.join(sorted(verbs))}")
            if impl not in IMPLEMENTATIONS:
                raise ValueError(f"unknown implementation {impl!r} for {verb}; accepted: {', '.join(IMPLEMENTATIONS)}")

    def resolved(self) -> dict[str, str]:
        return _default_choice() | dict(self.by_verb)


def slap_folder(choice: SkillChoice) -> Path | None:
    """Where the trained SLAP models are, or None when there are none to use."""
    folder = Path(choice.slap_checkpoints) if choice.slap_checkpoints is not None else DEFAULT_SLAP_CHECKPOINTS
    trained = (folder / "interaction").is_dir() and (folder / "relative_action").is_dir()
    if choice.slap_checkpoints is not None and not trained:
        raise ValueError(f"no trained SLAP models in {folder} (expected interaction/ and relative_action/ from "
                         f"`agent train slap --out {folder}`)")
    return folder if trained else None


def build_registry(choice: SkillChoice) -> SkillRegistry:
    """A registry with the chosen implementation of each verb that has one.

    A learned verb is registered only when the SLAP model has at least one trained skill for it, so
    the executor rejects a plan that needs a missing one before the robot moves, naming the verb.
    """
    heuristic = heuristic_registry()
    registry = SkillRegistry()
    resolved = choice.resolved()
    folder = slap_folder(choice) if choice.learned and "slap" in resolved.values() else None
    policy = None
    if folder is not None:
        from skills.slap.policy import SlapPolicy

        policy = SlapPolicy(folder)
    for verb, impl in resolved.items():
        if impl == "heuristic":
            if verb not in heuristic.verbs:
                raise ValueError(f"there is no heuristic skill for {verb}; "
                                 f"heuristic verbs: {', '.join(heuristic.verbs)}")
            registry.register(heuristic.get(verb))
        elif policy is not None:
            from skills.slap.skill import VERB_PREFIX, SlapSkill

            if verb in VERB_PREFIX and any(name.startswith(VERB_PREFIX[verb] + "_") for name in policy.skills):
                registry.register(SlapSkill(verb, policy))
    return registry
