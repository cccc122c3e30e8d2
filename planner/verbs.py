"""One table of what each skill verb does, read by every part of the project that reasons about plans.

A call's effect on the gripper and on what stands open decides how plans are reordered
(`planner.scheduling`), what a failure leaves and what a recovery answer must do
(`planner.recovery`), what the executor may skip when it resumes (`agent.executor`) and what a
plan should leave true (`agent.goals`). Each of those once kept its own list of verbs; `VERBS`
is now the one place that says it, and `planner.simulation.simulate` the one walk over a plan
that follows from it. The planner imports nothing of the robot side, so the table lives here
and the robot side reads the planner's names from it (learned-skill prefixes, receivers).

Adding a verb: a `Verb` member (`planner.vocabulary`, whose order is the grammar's and the
prompt's), its row in `VERBS` (the import-time checks below say what is missing), its skill
(a heuristic one in `skills.heuristic`, or learned ones named with its ``skill_prefix``) and its
tests. What still needs a hand elsewhere, and why:

- the prompt's verb list is rendered from the table (`prompt_verb_list`), so a new verb changes
  the text the shipped LoRA adapter was trained on: the planner must be trained again, and the
  pinned prompt in ``tests/test_verbs.py`` updated;
- a verb whose goal is a new kind of fact needs that fact checked in the world (`agent.goals`,
  `worlds.success`); one that reuses a kind of `GOAL_KINDS` needs nothing there;
- the dataset's task families (`planner.families`) are plan shapes, not verb properties: a verb
  appears in generated plans only when a family uses it;
- the per-verb skill evaluation (`agent.skill_eval`) sets up each verb's scene by hand, and
  which implementation runs a verb by default (`agent.skill_choice`) and how a learned verb
  executes its keyframes (pressing, pulling, pushing: `skills.slap.skill`) are measured
  choices about its skill, not what the verb means;
- rules that name one verb for what it does, not for a property others could share, name it
  directly: ``goto`` is the approach the reordering adds and recovery repeats, ``pick_up`` the
  fetch a lost grasp is answered with.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from planner.failure_kinds import BLOCKED, FAILURE_KINDS, GRASP_LOST, GRASP_MISSED, NO_ROOM, NOT_FOUND, UNREACHABLE
from planner.vocabulary import HUMAN, Kind, Verb

# The goal facts a call can establish (`agent.goals.Condition` kinds, "held" aside: that one is
# what a plan ends holding, not what a call does).
DELIVERY_GOALS = ("on", "inside", "in_hand")
ARTICULATION_GOALS = ("open", "closed")
MARK_GOALS = ("poured", "wiped")
GOAL_KINDS = (*DELIVERY_GOALS, *ARTICULATION_GOALS, *MARK_GOALS)


@dataclass(frozen=True)
class VerbSpec:
    """What one verb does.

    Fields:
        verb: the verb.
        arguments: the noun kinds its argument may have (docs/SKILLS.md's argument column).
        fills: a fetch: it needs an empty gripper and leaves its argument in it.
        empties: it puts the held object down or away: the gripper ends empty.
        needs_held: it needs an object in the gripper (every emptying verb, and the verbs that
            use the object: pouring, wiping).
        needs_empty_hand: it needs the fingers free though it takes nothing (a handle to pull),
            so hands-free order does it before the fetch that would fill them. A fetch's own need
            of an empty gripper is part of ``fills``.
        opens, closes: it leaves its argument standing open, or closed.
        goal: the kind of goal fact the call establishes (`GOAL_KINDS`), None for none.
        receiver: for a verb whose argument names the held object rather than what it acts on
            (hand_over(X) puts X into the person's hand), what it acts on; None otherwise.
        with_person: it needs the person, whatever object it names.
        failures: the failures it can meet, in the recovery case's words, for generated cases.
        failures_carrying: more failures it can meet while something is carried (a goto loses
            the object on the way).
        skill_prefix: learned (SLAP) skills that serve it are named ``<prefix>_<argument>``;
            None when it has none.
        skill_instruction: the learned skill's instruction, ``{}`` standing for the argument.
        prompt_name: how the planner prompt's verb list writes it (empty: the verb's own name).
    """

    verb: Verb
    arguments: frozenset[Kind]
    fills: bool = False
    empties: bool = False
    needs_held: bool = False
    needs_empty_hand: bool = False
    opens: bool = False
    closes: bool = False
    goal: str | None = None
    receiver: str | None = None
    with_person: bool = False
    failures: tuple[str, ...] = ()
    failures_carrying: tuple[str, ...] = ()
    skill_prefix: str | None = None
    skill_instruction: str | None = None
    prompt_name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "verb", Verb(self.verb))
        object.__setattr__(self, "arguments", frozenset(self.arguments))
        if not self.prompt_name:
            object.__setattr__(self, "prompt_name", self.verb.value)
        for problem in _spec_problems(self):
            raise ValueError(f"the {self.verb} row of the verb table: {problem}")

    @property
    def argument_is_held(self) -> bool:
        """Whether the argument names the held object (the call acts on ``receiver``)."""
        return self.receiver is not None


def _spec_problems(spec: VerbSpec) -> list[str]:
    """Why ``spec`` contradicts itself, one line per problem; empty when it does not."""
    return _hand_problems(spec) + _goal_problems(spec)


def _hand_problems(spec: VerbSpec) -> list[str]:
    """What contradicts itself in the row's arguments and its effects on the hand and on doors."""
    problems = []
    if not spec.arguments:
        problems.append("it accepts no noun kind")
    if spec.fills and (spec.empties or spec.needs_held or spec.needs_empty_hand):
        problems.append("a fetch needs an empty gripper and fills it: it cannot also empty or need it held")
    if spec.empties and not spec.needs_held:
        problems.append("emptying the gripper needs something held")
    if spec.needs_held and spec.needs_empty_hand:
        problems.append("it cannot need the gripper both full and empty")
    if spec.opens and spec.closes:
        problems.append("it cannot both open and close")
    if spec.receiver is not None and not spec.needs_held:
        problems.append("a verb whose argument is the held object needs it held")
    return problems


def _goal_problems(spec: VerbSpec) -> list[str]:
    """What contradicts itself in the row's goal, failure kinds and learned skill."""
    problems = []
    if spec.goal is not None and spec.goal not in GOAL_KINDS:
        problems.append(f"unknown goal kind {spec.goal!r}; kinds: {', '.join(GOAL_KINDS)}")
    if spec.empties != (spec.goal in DELIVERY_GOALS):
        problems.append(f"a verb that empties the gripper, and only such a verb, has a delivery goal {DELIVERY_GOALS}")
    if (spec.opens, spec.closes) != (spec.goal == "open", spec.goal == "closed"):
        problems.append('opening has the goal "open" and closing "closed", and no other verb has either')
    if stray := [kind for kind in (*spec.failures, *spec.failures_carrying) if kind not in FAILURE_KINDS]:
        problems.append(f"unknown failure kinds {stray}; kinds: {', '.join(FAILURE_KINDS)}")
    if (spec.skill_prefix is None) != (spec.skill_instruction is None):
        problems.append("a learned skill needs both a name prefix and an instruction")
    if spec.skill_instruction is not None and spec.skill_instruction.count("{}") != 1:
        problems.append("the learned skill's instruction must hold one {} for the argument")
    return problems


_FINDABLE = frozenset({Kind.MOVABLE, Kind.SURFACE, Kind.ARTICULATED, Kind.POUR_TARGET, Kind.HUMAN})
_REACH = (NOT_FOUND, UNREACHABLE, BLOCKED)
_PUT_DOWN = (*_REACH, NO_ROOM, GRASP_LOST)

VERBS: tuple[VerbSpec, ...] = (
    VerbSpec(Verb.GOTO, _FINDABLE, failures=_REACH, failures_carrying=(GRASP_LOST,)),
    VerbSpec(Verb.PICK_UP, frozenset({Kind.MOVABLE}), fills=True, failures=(*_REACH, GRASP_MISSED),
             skill_prefix="take", skill_instruction="take the {}"),
    VerbSpec(Verb.PLACE_ON, frozenset({Kind.SURFACE}), empties=True, needs_held=True, goal="on",
             failures=_PUT_DOWN),
    VerbSpec(Verb.PLACE_IN, frozenset({Kind.ARTICULATED}), empties=True, needs_held=True, goal="inside",
             failures=_PUT_DOWN, skill_prefix="place_in", skill_instruction="put it in the {}"),
    VerbSpec(Verb.OPEN_OBJECT, frozenset({Kind.ARTICULATED}), needs_empty_hand=True, opens=True, goal="open",
             failures=_REACH, skill_prefix="open", skill_instruction="open the {}"),
    VerbSpec(Verb.CLOSE_OBJECT, frozenset({Kind.ARTICULATED}), closes=True, goal="closed",
             failures=_REACH, skill_prefix="close", skill_instruction="close the {}"),
    VerbSpec(Verb.POUR_INTO, frozenset({Kind.POUR_TARGET}), needs_held=True, goal="poured",
             failures=(NOT_FOUND, UNREACHABLE, GRASP_LOST),
             skill_prefix="pour_into", skill_instruction="pour it into the {}"),
    VerbSpec(Verb.WIPE, frozenset({Kind.SURFACE}), needs_held=True, goal="wiped",
             failures=(NOT_FOUND, BLOCKED, GRASP_LOST), skill_prefix="wipe", skill_instruction="wipe the {}"),
    VerbSpec(Verb.TAKE_FROM_HUMAN, frozenset({Kind.MOVABLE}), fills=True, with_person=True,
             failures=(NOT_FOUND, GRASP_MISSED),
             skill_prefix="take_from_human", skill_instruction="take the {} from the person"),
    VerbSpec(Verb.HAND_OVER, frozenset({Kind.MOVABLE}), empties=True, needs_held=True, goal="in_hand",
             receiver=HUMAN, with_person=True, failures=(NOT_FOUND, UNREACHABLE, GRASP_LOST),
             skill_prefix="hand_over", skill_instruction="hand the {} over"),
)
"""Every verb's row, in the grammar's order (`Verb`): the order of the prompt's verb list."""

if tuple(spec.verb for spec in VERBS) != tuple(Verb):
    raise ValueError(f"the verb table must have one row per verb, in the order of Verb: {', '.join(Verb)}")

VERB_SPECS: Mapping[Verb, VerbSpec] = MappingProxyType({spec.verb: spec for spec in VERBS})


def spec_of(verb: Verb | str) -> VerbSpec:
    """The row of ``verb`` (a `Verb` or its name)."""
    return VERB_SPECS[Verb(verb)]


def verbs_where(test: Callable[[VerbSpec], bool]) -> tuple[Verb, ...]:
    """The verbs whose spec passes ``test``, in the grammar's order."""
    return tuple(spec.verb for spec in VERBS if test(spec))


FILLING_VERBS = verbs_where(lambda s: s.fills)
EMPTYING_VERBS = verbs_where(lambda s: s.empties)
NEEDS_HELD_VERBS = verbs_where(lambda s: s.needs_held)
PERSON_VERBS = frozenset(verbs_where(lambda s: s.with_person))

VERB_ARGUMENT_KINDS: Mapping[Verb, frozenset[Kind]] = MappingProxyType({s.verb: s.arguments for s in VERBS})
"""Which noun kinds each verb accepts. goto accepts anything that can be found: an object, a
receptacle, a pour target or the person."""

FAILURES_BY_VERB: Mapping[Verb, tuple[str, ...]] = MappingProxyType({s.verb: s.failures for s in VERBS})

SKILL_PREFIXES: Mapping[str, str] = MappingProxyType(
    {s.verb.value: s.skill_prefix for s in VERBS if s.skill_prefix is not None})
"""Verb name -> the prefix of the learned skills that serve it (open_object -> "open")."""
SKILL_INSTRUCTIONS: Mapping[str, str] = MappingProxyType(
    {s.verb.value: s.skill_instruction for s in VERBS if s.skill_instruction is not None})
RECEIVERS: Mapping[str, str] = MappingProxyType({s.verb.value: s.receiver for s in VERBS if s.receiver is not None})
"""Verb name -> what it acts on, for the verbs whose argument is the held object."""


def prompt_verb_list() -> str:
    """The verbs as the planner prompt lists them: "goto, pick_up, ... take_from_human and hand_over"."""
    names = [spec.prompt_name for spec in VERBS]
    return f"{', '.join(names[:-1])} and {names[-1]}"
