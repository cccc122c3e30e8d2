"""The verb table: each row agrees with the grammar and the vocabulary, what is derived from it
is what the modules once listed by hand, and the plan walk gives the states worked out by hand."""

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

from planner.failure_kinds import BLOCKED, FAILURE_KINDS, GRASP_LOST, GRASP_MISSED, NO_ROOM, NOT_FOUND, UNREACHABLE
from planner.grammar import SkillCall, parse_plan, plan_problems
from planner.grounding import Grounding
from planner.prompting import PromptTemplates, render_header
from planner.simulation import PlanState, simulate, step, walk
from planner.verbs import (
    EMPTYING_VERBS,
    FAILURES_BY_VERB,
    FILLING_VERBS,
    NEEDS_HELD_VERBS,
    PERSON_VERBS,
    RECEIVERS,
    SKILL_INSTRUCTIONS,
    SKILL_PREFIXES,
    VERB_ARGUMENT_KINDS,
    VERB_SPECS,
    VERBS,
    VerbSpec,
    prompt_verb_list,
    spec_of,
)
from planner.vocabulary import HUMAN, VOCABULARY, Kind, Verb
from worlds.experts import EXPERTS


def plan(*lines: str):
    return parse_plan("\n".join(lines))


# The in-context header exactly as the shipped adapter's prompts had it before the verb list was
# written from the table: a change here changes what the planner reads.
PINNED_HEADER = (
    "You are the task planner of a household robot. Turn each instruction into skill code: one call per line, "
    "each call a verb and one quoted noun. The verbs are goto, pick_up, place_on, place_in, open_object, "
    "close_object, pour_into, wipe, take_from_human and hand_over. The robot goes to a place before acting there, "
    "opens a drawer, cabinet or fridge before taking something out of it or putting something in, and closes it "
    "afterwards. \"Homes\" says where each mentioned object is put away. A blank line ends the plan.\n\n"
)
# The sha256 of prompts/icl_header.txt as it was shipped, before it held the {verbs} field.
PINNED_HEADER_SHA256 = "6816dadc617ac96e67727abbb037d75040940e27ff10dd33537c3d8e1780fc24"


def test_the_rendered_prompt_is_the_one_the_planner_was_trained_on():
    header = PromptTemplates.load().header
    assert header == PINNED_HEADER
    assert hashlib.sha256(header.encode("utf-8")).hexdigest() == PINNED_HEADER_SHA256
    assert prompt_verb_list() == ("goto, pick_up, place_on, place_in, open_object, close_object, pour_into, wipe, "
                                  "take_from_human and hand_over")
    with pytest.raises(ValueError, match="verbs"):
        render_header("The verbs are listed nowhere.\n")


def test_the_table_has_one_row_per_verb_in_the_grammars_order():
    assert tuple(spec.verb for spec in VERBS) == tuple(Verb)
    assert all(VERB_SPECS[verb].verb is verb and spec_of(verb.value) is VERB_SPECS[verb] for verb in Verb)


@pytest.mark.parametrize("spec", VERBS, ids=lambda s: s.verb.value)
def test_each_row_accepts_what_the_grammar_accepts_and_suits_its_effects(spec):
    for noun in sorted({name for kind in Kind for name in VOCABULARY.members(kind)[:3]}):
        accepted = not plan_problems(plan(f'{spec.verb.value}("{noun}")'))
        assert accepted == bool(VOCABULARY.kinds_of(noun) & spec.arguments), (spec.verb, noun)
    if spec.fills or spec.argument_is_held:
        assert spec.arguments == {Kind.MOVABLE}, "what fills the gripper, or is named as held, is an object"
    if spec.opens or spec.closes:
        assert spec.arguments == {Kind.ARTICULATED}
    if spec.empties and not spec.argument_is_held:
        assert spec.arguments <= {Kind.SURFACE, Kind.ARTICULATED}, "a place names where the object goes"
    if spec.receiver is not None:
        assert spec.receiver in VOCABULARY.names
    assert set(spec.failures) <= set(FAILURE_KINDS) and spec.failures, "every verb can fail"
    without_person = Grounding(frozenset({"cup"}), person=False)
    assert without_person.allows(SkillCall(spec.verb, "cup")) != spec.with_person


def test_the_derived_lists_are_the_ones_the_modules_kept_by_hand():
    assert FILLING_VERBS == (Verb.PICK_UP, Verb.TAKE_FROM_HUMAN)
    assert EMPTYING_VERBS == (Verb.PLACE_ON, Verb.PLACE_IN, Verb.HAND_OVER)
    assert set(NEEDS_HELD_VERBS) == {*EMPTYING_VERBS, Verb.POUR_INTO, Verb.WIPE}
    assert frozenset({Verb.TAKE_FROM_HUMAN, Verb.HAND_OVER}) == PERSON_VERBS
    assert [v for v in Verb if spec_of(v).needs_empty_hand] == [Verb.OPEN_OBJECT]
    assert [v for v in Verb if spec_of(v).opens] == [Verb.OPEN_OBJECT]
    assert [v for v in Verb if spec_of(v).closes] == [Verb.CLOSE_OBJECT]
    assert FAILURES_BY_VERB == {
        Verb.GOTO: (NOT_FOUND, UNREACHABLE, BLOCKED),
        Verb.PICK_UP: (NOT_FOUND, UNREACHABLE, BLOCKED, GRASP_MISSED),
        Verb.TAKE_FROM_HUMAN: (NOT_FOUND, GRASP_MISSED),
        Verb.PLACE_ON: (NOT_FOUND, UNREACHABLE, BLOCKED, NO_ROOM, GRASP_LOST),
        Verb.PLACE_IN: (NOT_FOUND, UNREACHABLE, BLOCKED, NO_ROOM, GRASP_LOST),
        Verb.POUR_INTO: (NOT_FOUND, UNREACHABLE, GRASP_LOST),
        Verb.HAND_OVER: (NOT_FOUND, UNREACHABLE, GRASP_LOST),
        Verb.WIPE: (NOT_FOUND, BLOCKED, GRASP_LOST),
        Verb.OPEN_OBJECT: (NOT_FOUND, UNREACHABLE, BLOCKED),
        Verb.CLOSE_OBJECT: (NOT_FOUND, UNREACHABLE, BLOCKED),
    }
    assert [v for v in Verb if spec_of(v).failures_carrying] == [Verb.GOTO]
    assert dict(SKILL_PREFIXES) == {"open_object": "open", "close_object": "close", "place_in": "place_in",
                                    "pour_into": "pour_into", "wipe": "wipe", "hand_over": "hand_over",
                                    "pick_up": "take", "take_from_human": "take_from_human"}
    assert dict(SKILL_INSTRUCTIONS) == {
        "open_object": "open the {}", "close_object": "close the {}", "place_in": "put it in the {}",
        "pour_into": "pour it into the {}", "wipe": "wipe the {}", "hand_over": "hand the {} over",
        "pick_up": "take the {}", "take_from_human": "take the {} from the person"}
    assert dict(RECEIVERS) == {"hand_over": HUMAN}
    assert VERB_ARGUMENT_KINDS[Verb.GOTO] == {Kind.MOVABLE, Kind.SURFACE, Kind.ARTICULATED, Kind.POUR_TARGET,
                                              Kind.HUMAN}


def test_every_shipped_learned_skill_is_named_after_a_verb_prefix():
    prefixes = set(SKILL_PREFIXES.values())
    for skill in EXPERTS:
        assert skill in prefixes or any(skill.startswith(p + "_") for p in prefixes), skill


@pytest.mark.parametrize(("fields", "problem"), [
    ({"fills": True, "empties": True, "needs_held": True}, "a fetch"),
    ({"empties": True, "goal": "on"}, "needs something held"),
    ({"opens": True}, '"open"'),
    ({"goal": "on"}, "delivery goal"),
    ({"goal": "levitating"}, "unknown goal kind"),
    ({"failures": ("exploded",)}, "unknown failure kinds"),
    ({"skill_prefix": "lift"}, "prefix and an instruction"),
    ({"skill_prefix": "lift", "skill_instruction": "lift it"}, "one {}"),
    ({"receiver": HUMAN}, "needs it held"),
])
def test_a_row_that_contradicts_itself_is_refused(fields, problem):
    with pytest.raises(ValueError, match=problem):
        VerbSpec(Verb.GOTO, frozenset({Kind.MOVABLE}), **fields)


def test_a_rows_prompt_name_is_the_verbs_own_unless_given():
    assert VerbSpec(Verb.GOTO, frozenset({Kind.HUMAN})).prompt_name == "goto"
    assert VerbSpec(Verb.GOTO, frozenset({Kind.HUMAN}), prompt_name="go to").prompt_name == "go to"


def test_the_walk_follows_the_gripper_what_stands_open_and_what_was_delivered():
    put_away = plan('goto("fridge")', 'open_object("fridge")', 'goto("bottle")', 'pick_up("bottle")',
                    'goto("fridge")', 'place_in("fridge")', 'close_object("fridge")')
    states = simulate(put_away)
    assert len(states) == len(put_away) + 1 and states[0] == PlanState()
    assert [s.held for s in states] == [None, None, None, None, "bottle", "bottle", None, None]
    assert [sorted(s.opened) for s in states] == [[], [], ["fridge"], ["fridge"], ["fridge"], ["fridge"],
                                                  ["fridge"], []]
    assert [dict(s.delivered) for s in states[5:]] == [{}, {"bottle": ("place_in", "fridge")},
                                                       {"bottle": ("place_in", "fridge")}]
    assert [before for _, before in walk(put_away)] == list(states[:-1])


def test_a_hand_over_delivers_what_is_held_and_a_fetch_takes_a_delivery_back():
    states = simulate(plan('goto("human")', 'take_from_human("cup")', 'goto("human")', 'hand_over("cup")',
                           'goto("cup")', 'pick_up("cup")', 'goto("bowl")', 'pour_into("bowl")'))
    assert dict(states[4].delivered) == {"cup": ("hand_over", "cup")} and states[4].held is None
    assert states[6].held == "cup" and dict(states[6].delivered) == {}
    assert states[-1].held == "cup", "a pour keeps the cup in the gripper"


def test_a_walk_from_a_given_state_and_calls_that_cannot_run():
    start = PlanState(held="mug", opened={"drawer"}, delivered={"spoon": ("place_in", "drawer")})
    after = simulate(plan('place_on("table")', 'place_on("desk")', 'close_object("drawer")'), start)[-1]
    assert after.held is None and after.opened == frozenset()
    assert list(after.delivered.items()) == [("spoon", ("place_in", "drawer")), ("mug", ("place_on", "table"))], \
        "the second place had nothing to put down"
    again = step(after, SkillCall(Verb.PICK_UP, "spoon"))
    assert again.held == "spoon" and list(again.delivered) == ["mug"]
    assert dict(start.delivered) == {"spoon": ("place_in", "drawer")}, "a step never changes the state it is given"


def test_the_table_and_the_walk_import_nothing_of_the_robot_side():
    code = ("import sys, planner.verbs, planner.simulation, planner.scheduling, planner.recovery; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'agent', 'skills', 'worlds', 'perception'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert out.stdout.strip() == "[]"
