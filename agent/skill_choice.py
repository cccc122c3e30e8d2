"""Which implementation runs each verb: heuristic or learned (SLAP), configurable per verb and
per call.

The default takes the heuristic skill where one exists and the learned one otherwise, as the
docs/SKILLS.md table assigns them, with one measured exception: open_object, close_object and
place_in on a hinged-door receptacle (fridge, cabinet) run heuristic skills
(`skills.heuristic.doors`, `skills.heuristic.place_in.PlaceInSkill`), because the learned opening
opened no door in the unseen evaluation (BENCHMARKS.md), the learned closing needs a face fit
that an open door in front of the robot often spoils, and the learned placing was demonstrated
with objects held from above while the heuristic pick takes tall ones from the side;
and place_in on a drawer runs `skills.heuristic.drawer_place`, because the learned one let the
object go over the drawer's front instead of its opening in two of three end-to-end episodes
(measured on dev seeds). `open_object=slap` (or `open_object(fridge)=slap`,
`place_in(top drawer)=slap`) brings the learned one back. hand_over,
pour_into and wipe, learned in the docs/SKILLS.md table, have learned skills in the shipped
checkpoints (16 skills) and heuristic ones (`skills.heuristic.handover`, `skills.heuristic.pour`,
`skills.heuristic.wipe`); the heuristic ones stay the default, as every end-to-end figure in
BENCHMARKS.md was measured with them (3/3 on the pouring and wiping tasks), and `hand_over=slap`,
`pour_into=slap` or `wipe=slap` picks the learned one. A choice for a
whole verb overrides the per-call defaults of that verb. A learned skill is available only when
its trained checkpoint is; asking for one that is not is an error naming the command that
trains it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from planner.verbs import SKILL_PREFIXES
from planner.vocabulary import Verb
from skills.base import RoutedSkill, SkillRegistry
from skills.heuristic import argument_heuristics, heuristic_registry

IMPLEMENTATIONS = ("heuristic", "slap")
# The models shipped with the project; `agent train slap --out skills/slap/checkpoints` rebuilds them.
DEFAULT_SLAP_CHECKPOINTS = Path(__file__).resolve().parent.parent / "skills" / "slap" / "checkpoints"


def _default_choice() -> dict[str, str]:
    heuristic = set(heuristic_registry().verbs)
    return {str(v): "heuristic" if str(v) in heuristic else "slap" for v in Verb}


# Calls whose default differs from their verb's (see the module docstring).
DEFAULT_CALLS = {f"{verb}({door})": "heuristic"
                 for verb in ("open_object", "close_object", "place_in") for door in ("fridge", "cabinet")}
DEFAULT_CALLS |= {f"place_in({drawer})": "heuristic" for drawer in ("top drawer", "bottom drawer")}


def split_call(key: str) -> tuple[str, str | None]:
    """"open_object(fridge)" -> ("open_object", "fridge"); "goto" -> ("goto", None)."""
    verb, sep, rest = key.partition("(")
    if not sep:
        return key, None
    if not rest.endswith(")") or not rest[:-1].strip():
        raise ValueError(f"expected VERB or VERB(ARGUMENT), got {key!r}")
    return verb.strip(), rest[:-1].strip().strip('"')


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
        for key, impl in self.by_verb.items():
            verb, argument = split_call(key)
            if verb not in verbs:
                raise ValueError(f"unknown verb {verb!r}; accepted: {', '.join(sorted(verbs))}")
            if impl not in IMPLEMENTATIONS:
                raise ValueError(f"unknown implementation {impl!r} for {key}; accepted: {', '.join(IMPLEMENTATIONS)}")
            heuristic = argument_heuristics().get(verb)
            if argument is not None and impl == "heuristic" and verb not in heuristic_registry().verbs and (
                    heuristic is None or not heuristic.handles(argument)):
                raise ValueError(f"there is no heuristic skill for {key}")

    def resolved(self) -> dict[str, str]:
        """verb -> implementation."""
        return _default_choice() | {k: v for k, v in self.by_verb.items() if split_call(k)[1] is None}

    def resolved_calls(self) -> dict[tuple[str, str], str]:
        """(verb, argument) -> implementation, for the calls chosen apart from their verb."""
        chosen_verbs = {k for k in self.by_verb if split_call(k)[1] is None}
        calls = {k: v for k, v in DEFAULT_CALLS.items() if split_call(k)[0] not in chosen_verbs}
        calls |= {k: v for k, v in self.by_verb.items() if split_call(k)[1] is not None}
        return {split_call(k): v for k, v in calls.items()}


def slap_folder(choice: SkillChoice) -> Path | None:
    """Where the trained SLAP models are, or None when there are none to use."""
    folder = Path(choice.slap_checkpoints) if choice.slap_checkpoints is not None else DEFAULT_SLAP_CHECKPOINTS
    trained = (folder / "interaction").is_dir() and (folder / "relative_action").is_dir()
    if choice.slap_checkpoints is not None and not trained:
        raise ValueError(f"no trained SLAP models in {folder} (expected interaction/ and relative_action/ from "
                         f"`agent train slap --out {folder}`)")
    return folder if trained else None


def wants_learned(choice: SkillChoice) -> bool:
    """Whether ``choice`` runs any learned skill (and so needs the SLAP models loaded)."""
    return choice.learned and ("slap" in choice.resolved().values() or "slap" in choice.resolved_calls().values())


def load_policy(choice: SkillChoice):
    """The SLAP policy ``choice`` runs its learned skills with, or None when it runs none."""
    folder = slap_folder(choice) if wants_learned(choice) else None
    if folder is None:
        return None
    from skills.slap.policy import SlapPolicy

    return SlapPolicy(folder)


def build_registry(choice: SkillChoice, policy=None) -> SkillRegistry:
    """A registry with the chosen implementation of each verb (and call) that has one.

    A learned verb is registered only when the SLAP model has at least one trained skill for it, so
    the executor rejects a plan that needs a missing one before the robot moves, naming the verb.
    A verb with calls chosen apart from it is a `RoutedSkill`. ``policy`` is the SLAP policy
    already loaded for ``choice`` (`load_policy`), so that many episodes share one load; None
    loads it here.
    """
    heuristic = heuristic_registry()
    by_argument = argument_heuristics()
    resolved = choice.resolved()
    calls = choice.resolved_calls()
    if policy is None:
        policy = load_policy(choice)
    elif not wants_learned(choice):
        policy = None

    def learned(verb: str):
        if policy is None:
            return None
        from skills.slap.skill import SlapSkill

        prefix = SKILL_PREFIXES.get(verb)
        if prefix is not None and any(name.startswith(prefix + "_") for name in policy.skills):
            return SlapSkill(verb, policy)
        return None

    def for_verb(verb: str, impl: str):
        if impl == "slap":
            return learned(verb)
        if verb not in heuristic.verbs:
            raise ValueError(f"there is no heuristic skill for {verb}; heuristic verbs: {', '.join(heuristic.verbs)}")
        return heuristic.get(verb)

    registry = SkillRegistry()
    for verb, impl in resolved.items():
        whole = for_verb(verb, impl)
        routes = {arg: skill for (v, arg), how in calls.items() if v == verb and how != impl
                  and (skill := by_argument.get(verb) if how == "heuristic" else learned(verb)) is not None}
        if routes:
            registry.register(RoutedSkill(verb, routes, whole))
        elif whole is not None:
            registry.register(whole)
    return registry
