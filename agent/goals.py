"""What a plan should leave true in the apartment, and the world's verdict on it.

A plan's goal is read off its calls symbolically, each verb's fact from the verb table
(`planner.verbs`): the held object ends where the last `place_on`/`place_in`/`hand_over` put
it, a receptacle ends open or closed as the last `open_object`/`close_object` left it, a
`pour_into` target ends with the candies, a plan that ends holding something must still hold it.
The verdict evaluates those conditions with the world's success checks (`worlds.success`) after
physics has settled, so a skill's own belief of success never decides a task.

Nouns are resolved against the apartment's instances by category: "fridge" is the fridge's
interior volume and its door, "drawer" is any drawer (a condition on "drawer" holds when it holds
for one of them; "closed" must hold for all of them), "table" is every surface of category table.

`agent run` judges the plan it executed (given or inferred); the end-to-end evaluation judges the
ground-truth plan of the instruction, so a wrong inferred plan fails there.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from planner.grammar import Plan
from planner.simulation import simulate
from planner.verbs import spec_of
from worlds import success
from worlds.ground_truth import GroundTruth

HUMAN = "human"


@dataclass(frozen=True)
class Condition:
    """One goal fact: ``kind`` is on | inside | closed | open | poured | in_hand | held | wiped."""

    kind: str
    subject: str
    target: str = ""

    def __str__(self) -> str:
        phrases = {"on": f"{self.subject} on the {self.target}", "inside": f"{self.subject} inside the {self.target}",
                   "closed": f"{self.subject} closed", "open": f"{self.subject} open",
                   "poured": f"candies poured into the {self.subject}",
                   "in_hand": f"{self.subject} in the person's hand",
                   "held": f"{self.subject} held", "wiped": f"{self.subject} wiped"}
        return phrases[self.kind]


@dataclass(frozen=True)
class ConditionResult:
    condition: Condition
    satisfied: bool
    reason: str = ""


@dataclass(frozen=True)
class Verdict:
    """The world's judgement of a task: every goal condition with its outcome."""

    results: tuple[ConditionResult, ...]

    @property
    def success(self) -> bool:
        return bool(self.results) and all(r.satisfied for r in self.results)

    def summary(self) -> str:
        marks = [f"{'ok' if r.satisfied else 'NOT'}: {r.condition}{f' ({r.reason})' if r.reason else ''}"
                 for r in self.results]
        return "; ".join(marks) if marks else "the plan states no goal"


def goal_conditions(plan: Plan) -> tuple[Condition, ...]:
    """The facts ``plan`` should leave true, in the order it establishes them.

    Each call's fact is its verb's ``goal`` (`planner.verbs`): a delivery (place, hand-over) is
    one fact per object, the last one standing, and a fetch takes it back; an opening or closing
    one fact per receptacle, the last one standing; a pour or a wipe one fact each. A delivery's
    object is the one held then (`planner.simulation`), except for a verb whose argument names
    the held object (hand_over), whose fact is about that object whatever the walk holds.
    """
    states = simulate(plan)
    placed: dict[str, Condition] = {}
    articulated: dict[str, str] = {}
    extra: list[Condition] = []
    for call, before in zip(plan, states[:-1], strict=True):
        spec, arg = spec_of(call.verb), call.arg
        if spec.fills:
            placed.pop(arg, None)
        elif spec.empties:
            subject = arg if spec.argument_is_held else before.held
            if subject is not None:
                placed[subject] = Condition(spec.goal, subject, "" if spec.argument_is_held else arg)
        elif spec.opens or spec.closes:
            articulated[arg] = spec.goal
        elif spec.goal is not None:
            extra.append(Condition(spec.goal, arg))
    held = states[-1].held
    conditions = [*placed.values(), *extra, *(Condition(state, name) for name, state in articulated.items())]
    if held is not None:
        conditions.append(Condition("held", held))
    return tuple(dict.fromkeys(conditions))


class ApartmentNouns:
    """The apartment's instances grouped by the canonical nouns that name them."""

    def __init__(self, truth: GroundTruth) -> None:
        index = truth.index
        self.objects = {o.category: name for name, o in index.objects.items() if o.role != "candy"}
        self.volumes = _by_category((name, v.category) for name, v in index.volumes.items())
        self.articulations = _by_category((name, a.category) for name, a in index.articulations.items())
        self.surfaces = _by_category((s.name, s.category) for s in index.surfaces)

    def all(self) -> set[str]:
        """Every noun a plan may use here; "human" when the apartment has a person."""
        nouns = set(self.objects) | set(self.volumes) | set(self.articulations) | set(self.surfaces)
        return nouns | ({HUMAN} if HUMAN in self.surfaces else set())

    def has(self, noun: str) -> bool:
        return noun in self.all()


def _by_category(pairs: Iterable[tuple[str, str]]) -> dict[str, list[str]]:
    """Instances by category, and every drawer also under the generic noun "drawer"."""
    groups: dict[str, list[str]] = {}
    for name, category in pairs:
        groups.setdefault(category, []).append(name)
        if category.endswith("drawer") and category != "drawer":
            groups.setdefault("drawer", []).append(name)
    return groups


def _check(truth: GroundTruth, nouns: ApartmentNouns, c: Condition) -> tuple[bool, str]:
    if c.kind in ("on", "inside", "in_hand", "held") and c.subject not in nouns.objects:
        return False, f"the apartment has no {c.subject}"
    obj = nouns.objects.get(c.subject, "")
    if c.kind == "on":
        names = nouns.surfaces.get(c.target, [])
        return any(success.object_on_surface(truth, obj, n) for n in names), "" if names else f"no {c.target}"
    if c.kind == "inside":
        names = nouns.volumes.get(c.target, [])
        return any(success.object_inside(truth, obj, n) for n in names), "" if names else f"no {c.target}"
    if c.kind in ("open", "closed"):
        names = nouns.articulations.get(c.subject, [])
        if not names:
            return False, f"the apartment has no {c.subject} to open or close"
        if c.kind == "open":
            return any(success.articulation_open(truth, n) for n in names), ""
        return all(success.articulation_closed(truth, n) for n in names), ""
    if c.kind == "poured":
        names = nouns.volumes.get(c.subject, [])
        return any(success.candies_in(truth, n) for n in names), "" if names else f"no {c.subject}"
    if c.kind == "in_hand":
        return success.object_in_hand(truth, obj), ""
    if c.kind == "held":
        return success.object_held(truth, obj), ""
    if c.kind == "wiped":
        names = [n for n in nouns.surfaces.get(c.subject, []) if truth.stains_on(n)]
        if not names:
            return False, f"no stain on any {c.subject}"
        return any(success.surface_wiped(truth, n) for n in names), ""
    return False, f"unknown condition kind {c.kind!r}"


def judge(truth: GroundTruth, conditions: Iterable[Condition]) -> Verdict:
    """Evaluate each condition in the current (settled) state."""
    nouns = ApartmentNouns(truth)
    results = []
    for c in conditions:
        ok, reason = _check(truth, nouns, c)
        results.append(ConditionResult(c, bool(ok), reason))
    return Verdict(tuple(results))
