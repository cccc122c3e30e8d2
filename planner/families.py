"""The 16 task families of the SLAP paper as data: slots, their kinds and the canonical plan.

Why data and not code: the generator, the benchmark and the tests all need the
same answer to "what is the plan for family 4 with these nouns?". Each family
lists its slots (X the object, Y a source or second surface, Z the destination,
W a final surface), the kind of noun each slot takes, and its plan as steps over
those slots, exactly as the docs/SKILLS.md table writes it. ``Family.plan`` binds the
slots and applies the one rule docs/SKILLS.md adds: a family whose source is a
surface may be phrased without the source, and then the plan starts with
``goto(X)`` instead of ``goto(Y)``.

It also decides how "put away the X" is planned (``put_away_plan``): the
destination is X's home receptacle (vocabulary.HOME_RECEPTACLES), and the plan
is the plan of the family that matches the source and the home.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from planner.grammar import Plan, SkillCall
from planner.vocabulary import HUMAN, VOCABULARY, Kind, Verb, Vocabulary, home_of

SLOT_NAMES = ("x", "y", "z", "w")
_SOURCE_SLOT = "y"


@dataclass(frozen=True)
class Slot:
    """A hole in a family's plan and instructions, filled with a noun of ``kind``."""

    name: str
    kind: Kind

    def __post_init__(self) -> None:
        if self.name not in SLOT_NAMES:
            raise ValueError(f"slot name {self.name!r} is not one of {SLOT_NAMES}")
        if self.kind is Kind.HUMAN:
            raise ValueError("the human is written into a family's steps, not a slot")


@dataclass(frozen=True)
class Family:
    """One task family.

    Attributes:
        id: 1..16, the row of the docs/SKILLS.md table.
        name: the paper's family name.
        slots: the slots in the order the name mentions them.
        source: where X comes from: a surface, an articulated receptacle or the human.
        steps: the canonical plan, each step a verb and a slot name (or ``"human"``).
        paper_count: the number of samples the paper generated for the family; the
            generator's default target.
        distinct: pairs of slots that must name different nouns (moving a mug from
            the table to the table is not a task).
    """

    id: int
    name: str
    slots: tuple[Slot, ...]
    source: Kind
    steps: tuple[tuple[Verb, str], ...]
    paper_count: int
    distinct: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        names = [slot.name for slot in self.slots]
        if len(set(names)) != len(names):
            raise ValueError(f"family {self.id}: repeated slot names {names}")
        if "x" not in names:
            raise ValueError(f"family {self.id}: every family moves an object X")
        if self.source not in (Kind.SURFACE, Kind.ARTICULATED, Kind.HUMAN):
            raise ValueError(f"family {self.id}: the source must be a surface, articulated or the human")
        for verb, target in self.steps:
            Verb(verb)
            if target != HUMAN and target not in names:
                raise ValueError(f"family {self.id}: step {verb}({target}) names an undeclared slot")
        first = self.steps[0]
        expected = _SOURCE_SLOT if self.source is not Kind.HUMAN else HUMAN
        if first != (Verb.GOTO, expected):
            raise ValueError(f"family {self.id}: the plan must start with goto({expected})")
        if self.source is not Kind.HUMAN and self.slot(_SOURCE_SLOT).kind is not self.source:
            raise ValueError(f"family {self.id}: slot y must be the {self.source} source")
        for pair in self.distinct:
            if not set(pair) <= set(names):
                raise ValueError(f"family {self.id}: distinct pair {pair} names an undeclared slot")
        if self.paper_count <= 0:
            raise ValueError(f"family {self.id}: paper_count must be positive")

    @property
    def slot_names(self) -> tuple[str, ...]:
        return tuple(slot.name for slot in self.slots)

    @property
    def source_slot(self) -> str | None:
        """The slot holding X's source, or None when X comes from the human."""
        return None if self.source is Kind.HUMAN else _SOURCE_SLOT

    @property
    def source_optional(self) -> bool:
        """Whether an instruction may leave the source out (only surface sources, per docs/SKILLS.md)."""
        return self.source is Kind.SURFACE

    def slot(self, name: str) -> Slot:
        for slot in self.slots:
            if slot.name == name:
                return slot
        raise KeyError(f"family {self.id} has no slot {name!r}; its slots are {self.slot_names}")

    def plan(self, bindings: Mapping[str, str], *, source_named: bool = True) -> Plan:
        """The canonical plan with slots bound to nouns.

        With ``source_named=False`` (allowed only for surface sources) the ``y``
        binding is not needed and the plan starts with ``goto(X)``.
        """
        needed = set(self.slot_names)
        if not source_named:
            if not self.source_optional:
                raise ValueError(f"family {self.id} ({self.name}) always names its source")
            needed.discard(_SOURCE_SLOT)
        if missing := sorted(needed - set(bindings)):
            raise ValueError(f"family {self.id}: missing bindings for slots {missing}")
        for left, right in self.distinct:
            if left in needed and right in needed and bindings[left] == bindings[right]:
                raise ValueError(f"family {self.id}: slots {left} and {right} must differ")
        values = {**bindings, HUMAN: HUMAN}
        steps = self.steps if source_named else ((Verb.GOTO, "x"), *self.steps[1:])
        return Plan(tuple(SkillCall(verb, values[target]) for verb, target in steps))


def _steps(*pairs: tuple[str, str]) -> tuple[tuple[Verb, str], ...]:
    return tuple((Verb(verb), target) for verb, target in pairs)


_X_MOVABLE = Slot("x", Kind.MOVABLE)
_X_SPILLABLE = Slot("x", Kind.SPILLABLE)
_X_WIPE_TOOL = Slot("x", Kind.WIPE_TOOL)
_Y_SURFACE = Slot("y", Kind.SURFACE)
_Y_ARTICULATED = Slot("y", Kind.ARTICULATED)
_Z_SURFACE = Slot("z", Kind.SURFACE)
_Z_ARTICULATED = Slot("z", Kind.ARTICULATED)
_Z_POUR = Slot("z", Kind.POUR_TARGET)
_Z_WIPE = Slot("z", Kind.WIPE_TARGET)

# Recurring step runs, named as in the paper's family names.
_FROM_SURFACE = (("goto", "y"), ("pick_up", "x"))
_FROM_ARTICULATED = (("goto", "y"), ("open_object", "y"), ("pick_up", "x"), ("close_object", "y"))
_FROM_HUMAN = (("goto", HUMAN), ("take_from_human", "x"))
_TO_SURFACE = (("goto", "z"), ("place_on", "z"))
_TO_ARTICULATED = (("goto", "z"), ("open_object", "z"), ("place_in", "z"), ("close_object", "z"))
_TO_HUMAN = (("goto", HUMAN), ("hand_over", "x"))
_POUR = (("goto", "z"), ("pour_into", "z"))
_WIPE = (("goto", "z"), ("wipe", "z"))

FAMILIES: tuple[Family, ...] = (
    Family(1, "Bring X From Y Surface To Pour In Z Then Place On W Surface",
           (_X_SPILLABLE, _Y_SURFACE, _Z_POUR, Slot("w", Kind.SURFACE)), Kind.SURFACE,
           _steps(*_FROM_SURFACE, *_POUR, ("goto", "w"), ("place_on", "w")), 35640),
    Family(2, "Bring X From Y Articulated To Wipe Z", (_X_WIPE_TOOL, _Y_ARTICULATED, _Z_WIPE),
           Kind.ARTICULATED, _steps(*_FROM_ARTICULATED, *_WIPE), 612),
    Family(3, "Move X From Y Surface To Z Surface", (_X_MOVABLE, _Y_SURFACE, _Z_SURFACE), Kind.SURFACE,
           _steps(*_FROM_SURFACE, *_TO_SURFACE), 16092, distinct=(("y", "z"),)),
    Family(4, "Move X From Y Surface To Z Articulated", (_X_MOVABLE, _Y_SURFACE, _Z_ARTICULATED),
           Kind.SURFACE, _steps(*_FROM_SURFACE, *_TO_ARTICULATED), 301400),
    Family(5, "Take X From Human To Z Articulated", (_X_MOVABLE, _Z_ARTICULATED), Kind.HUMAN,
           _steps(*_FROM_HUMAN, *_TO_ARTICULATED), 19300),
    Family(6, "Bring X From Y Surface To Human", (_X_MOVABLE, _Y_SURFACE), Kind.SURFACE,
           _steps(*_FROM_SURFACE, *_TO_HUMAN), 5933),
    Family(7, "Bring X From Y Surface To Wipe Z", (_X_WIPE_TOOL, _Y_SURFACE, _Z_WIPE), Kind.SURFACE,
           _steps(*_FROM_SURFACE, *_WIPE), 3168),
    Family(8, "Take X From Human To Pour In Z", (_X_SPILLABLE, _Z_POUR), Kind.HUMAN,
           _steps(*_FROM_HUMAN, *_POUR), 2184),
    Family(9, "Take X From Human To Z Surface", (_X_MOVABLE, _Z_SURFACE), Kind.HUMAN,
           _steps(*_FROM_HUMAN, *_TO_SURFACE), 8050),
    Family(10, "Take X From Human To Wipe Z", (_X_WIPE_TOOL, _Z_WIPE), Kind.HUMAN,
           _steps(*_FROM_HUMAN, *_WIPE), 1458),
    Family(11, "Move X From Y Articulated To Z Articulated", (_X_MOVABLE, _Y_ARTICULATED, _Z_ARTICULATED),
           Kind.ARTICULATED, _steps(*_FROM_ARTICULATED, *_TO_ARTICULATED), 97923, distinct=(("y", "z"),)),
    Family(12, "Bring X From Y Articulated To Human", (_X_MOVABLE, _Y_ARTICULATED), Kind.ARTICULATED,
           _steps(*_FROM_ARTICULATED, *_TO_HUMAN), 13617),
    Family(13, "Bring X From Y Surface To Pour In Z", (_X_SPILLABLE, _Y_SURFACE, _Z_POUR), Kind.SURFACE,
           _steps(*_FROM_SURFACE, *_POUR), 3960),
    Family(14, "Bring X From Y Articulated To Pour In Z", (_X_SPILLABLE, _Y_ARTICULATED, _Z_POUR),
           Kind.ARTICULATED, _steps(*_FROM_ARTICULATED, *_POUR), 8712),
    Family(15, "Move X From Y Articulated To Z Surface", (_X_MOVABLE, _Y_ARTICULATED, _Z_SURFACE),
           Kind.ARTICULATED, _steps(*_FROM_ARTICULATED, *_TO_SURFACE), 50060),
    Family(16, "Take X From Human To Pour In Z And Place On Y Surface", (_X_SPILLABLE, _Z_POUR, _Y_SURFACE),
           Kind.HUMAN, _steps(*_FROM_HUMAN, *_POUR, ("goto", "y"), ("place_on", "y")), 19656),
)  # fmt: skip

FAMILY_BY_ID: Mapping[int, Family] = MappingProxyType({family.id: family for family in FAMILIES})


def family(family_id: int) -> Family:
    """Look a family up by its docs/SKILLS.md number."""
    try:
        return FAMILY_BY_ID[family_id]
    except KeyError:
        raise KeyError(f"no task family {family_id!r}; families are numbered 1 to {len(FAMILIES)}") from None


# "Put away" names no destination: the destination is the object's home. Which family's plan that
# is depends on where X comes from (None: not said) and on the home's kind.
PUT_AWAY_FAMILY: Mapping[tuple[Kind | None, Kind], int] = MappingProxyType({
    (None, Kind.SURFACE): 3,
    (None, Kind.ARTICULATED): 4,
    (Kind.SURFACE, Kind.SURFACE): 3,
    (Kind.SURFACE, Kind.ARTICULATED): 4,
    (Kind.ARTICULATED, Kind.SURFACE): 15,
    (Kind.ARTICULATED, Kind.ARTICULATED): 11,
    (Kind.HUMAN, Kind.SURFACE): 9,
    (Kind.HUMAN, Kind.ARTICULATED): 5,
})  # fmt: skip


def receptacle_kind(noun: str, vocabulary: Vocabulary = VOCABULARY) -> Kind:
    """Whether ``noun`` is a surface, an articulated receptacle or the human (the roles a source can have)."""
    kinds = vocabulary.kinds_of(noun)
    for kind in (Kind.HUMAN, Kind.ARTICULATED, Kind.SURFACE):
        if kind in kinds:
            return kind
    raise ValueError(f"{noun!r} is not a surface, an articulated receptacle or the human")


def put_away_family(obj: str, source: str | None = None, vocabulary: Vocabulary = VOCABULARY) -> Family:
    """The family whose plan "put away <obj> [from <source>]" follows."""
    home_kind = receptacle_kind(home_of(obj), vocabulary)
    source_kind = None if source is None else receptacle_kind(source, vocabulary)
    return FAMILY_BY_ID[PUT_AWAY_FAMILY[(source_kind, home_kind)]]


def put_away_plan(obj: str, source: str | None = None, vocabulary: Vocabulary = VOCABULARY) -> Plan:
    """The canonical plan for "put away <obj>", optionally saying where it is now.

    Without a source the robot looks for the object first, so the plan starts with
    ``goto(obj)``; e.g. "put away the bottle" is goto("bottle") pick_up("bottle")
    goto("fridge") open_object("fridge") place_in("fridge") close_object("fridge").
    """
    home = home_of(obj)
    if source == home:
        raise ValueError(f"the {obj} would be put away in the {home}, where it already is")
    chosen = put_away_family(obj, source, vocabulary)
    bindings = {"x": obj, "z": home}
    if source is not None and chosen.source_slot is not None:
        bindings[chosen.source_slot] = source
    return chosen.plan(bindings, source_named=source is not None)
