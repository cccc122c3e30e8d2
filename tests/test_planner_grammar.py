"""Skill-code grammar and vocabulary: parsing, printing, validation, and the nouns they rely on."""

from __future__ import annotations

import inspect

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner import grammar
from planner.grammar import (
    Plan,
    SkillCall,
    SkillCodeError,
    format_call,
    format_plan,
    parse_call,
    parse_plan,
    plan_from_lines,
    plan_problems,
    validate_plan,
)
from planner.vocabulary import (
    CORE_ARTICULATED,
    CORE_MOVABLE,
    CORE_POUR_TARGETS,
    CORE_SPILLABLE,
    CORE_SURFACES,
    CORE_WIPE_TARGETS,
    CORE_WIPE_TOOLS,
    HOME_RECEPTACLES,
    NOUN_ALIASES,
    PLURAL_NOUNS,
    SIM_APARTMENT_RECEPTACLES,
    VOCABULARY,
    Kind,
    Verb,
    Vocabulary,
    all_category_names,
    home_of,
)

SKILLS_EXAMPLE = 'goto("kitchen counter")\npick_up("mug")\ngoto("table")\nplace_on("table")'

# The simulated apartment's category names (the brief for worlds/); all must be valid nouns.
APARTMENT_OBJECTS = (
    "bottle", "cup", "mug", "bowl", "basket", "lemon", "apple", "sponge", "plate", "spoon", "pot",
    "cup of candies", "banana", "brush", "towel", "book", "remote", "phone", "keys", "toy", "soda can",
    "candle", "vase", "tissue box", "shoe", "stapler", "glasses case", "salt shaker",
)  # fmt: skip
APARTMENT_RECEPTACLES = (
    "table", "kitchen counter", "sink", "coffee table", "shelf", "desk", "nightstand", "sofa", "chair", "bed",
    "cabinet", "fridge", "drawer", "top drawer", "bottom drawer", "chest of drawers", "human",
)  # fmt: skip


# --- parsing -------------------------------------------------------------------------------------


def test_parses_the_skills_md_example_into_typed_calls() -> None:
    plan = parse_plan(SKILLS_EXAMPLE)
    assert plan.calls == (
        SkillCall(Verb.GOTO, "kitchen counter"),
        SkillCall(Verb.PICK_UP, "mug"),
        SkillCall(Verb.GOTO, "table"),
        SkillCall(Verb.PLACE_ON, "table"),
    )
    assert all(isinstance(call.verb, Verb) for call in plan)
    assert format_plan(plan) == SKILLS_EXAMPLE


def test_reading_is_lenient_printing_is_canonical() -> None:
    messy = "\r\n  goto( 'kitchen   counter' )  \r\n\n\tpick_up (\"mug\")\n\n"
    plan = parse_plan(messy)
    assert plan == Plan.of(("goto", "kitchen counter"), ("pick_up", "mug"))
    assert plan.lines() == ['goto("kitchen counter")', 'pick_up("mug")']
    assert str(plan) == 'goto("kitchen counter")\npick_up("mug")'


def test_parse_call_and_plan_from_lines() -> None:
    assert parse_call('hand_over("keys")') == SkillCall(Verb.HAND_OVER, "keys")
    assert plan_from_lines(['goto("human")', 'take_from_human("cup")']).verbs == (Verb.GOTO, Verb.TAKE_FROM_HUMAN)
    with pytest.raises(SkillCodeError, match="step 2"):
        plan_from_lines(['goto("human")', "take_from_human(cup)"])
    with pytest.raises(SkillCodeError, match="several lines"):
        parse_call('goto("a")\ngoto("b")')


@pytest.mark.parametrize(
    ("text", "line", "column", "fragment"),
    [
        ("", None, None, "the plan is empty"),
        ("\n  \n", None, None, "the plan is empty"),
        ("fly(\"table\")", 1, 1, "unknown verb 'fly'; accepted verbs: goto, pick_up"),
        ("Goto(\"table\")", 1, 1, "verbs are lowercase"),
        ("goto", 1, 5, "expected '(' after the verb goto, found the end of the line"),
        ("goto[\"table\"]", 1, 5, "expected '(' after the verb goto"),
        ("goto(table)", 1, 6, 'expected a quoted noun such as "table"'),
        ("goto(\"table)", 1, 6, "never closed"),
        ("goto(\"table\"", 1, 13, "expected ')' after the noun"),
        ("goto(\"\")", 1, 6, "the argument is empty"),
        ("goto(\"a\\\\b\")", 1, 6, "may not contain"),
        ("goto(\"it's\")", 1, 6, "may not contain"),
        ("goto(\"table\") pick_up(\"mug\")", 1, 15, "exactly one call per line"),
        ("goto(\"table\");", 1, 14, "unexpected text after the call"),
        ("goto(\"table\")\npick_up(\"mug\")\nplace_on(table)", 3, 10, "expected a quoted noun"),
        ("((((", 1, 1, "expected a verb"),
    ],
)
def test_errors_say_where_what_and_what_is_accepted(
    text: str, line: int | None, column: int | None, fragment: str
) -> None:
    with pytest.raises(SkillCodeError) as info:
        parse_plan(text)
    err = info.value
    assert isinstance(err, ValueError)
    assert (err.line, err.column) == (line, column)
    assert fragment in str(err)
    if line is not None:
        assert str(err).startswith(f"line {line}, column {column}: ")


@pytest.mark.parametrize("value", [None, b'goto("table")', 42, ['goto("table")']])
def test_non_text_input_is_a_clear_error(value: object) -> None:
    with pytest.raises(SkillCodeError, match="must be text"):
        parse_plan(value)  # type: ignore[arg-type]


def test_skill_call_rejects_malformed_arguments_and_verbs() -> None:
    for bad in ("", " table", "table ", "kitchen  counter", 'say "hi"', "tab\tle"):
        with pytest.raises(SkillCodeError):
            SkillCall(Verb.GOTO, bad)
    with pytest.raises(SkillCodeError, match="unknown verb"):
        SkillCall("teleport", "table")  # type: ignore[arg-type]
    assert SkillCall("goto", "table").verb is Verb.GOTO  # type: ignore[arg-type]


def test_the_parser_never_evaluates_code() -> None:
    source = inspect.getsource(grammar)
    for forbidden in ("eval(", "exec(", "literal_eval", "import ast", "compile("):
        assert forbidden not in source


# --- property tests --------------------------------------------------------------------------------

_word = st.text(
    alphabet=st.characters(exclude_categories=("C", "Z"), exclude_characters="\"'\\"), min_size=1, max_size=8
)
_noun = st.one_of(
    st.sampled_from(sorted(VOCABULARY.names)),
    st.lists(_word, min_size=1, max_size=4).map(" ".join),
)
_call = st.builds(SkillCall, st.sampled_from(list(Verb)), _noun)
_plan = st.lists(_call, min_size=1, max_size=12).map(lambda calls: Plan(tuple(calls)))


@given(_plan)
def test_round_trip_parse_of_print_is_identity(plan: Plan) -> None:
    assert parse_plan(format_plan(plan)) == plan
    assert plan_from_lines(plan.lines()) == plan
    for call in plan:
        assert parse_call(format_call(call)) == call


def _is_clean_outcome(text: str) -> None:
    """Either a plan that re-reads to itself, or a SkillCodeError that says where it went wrong."""
    try:
        plan = parse_plan(text)
    except SkillCodeError as err:
        assert str(err)
        if err.line is not None:
            assert 1 <= err.line <= text.replace("\r\n", "\n").replace("\r", "\n").count("\n") + 1
        return
    assert len(plan) >= 1
    assert parse_plan(format_plan(plan)) == plan


@given(st.text(max_size=200))
def test_garbage_never_crashes_the_parser(text: str) -> None:
    _is_clean_outcome(text)


@settings(suppress_health_check=[HealthCheck.too_slow])
@given(_plan, st.data())
def test_corrupted_plans_give_clear_errors(plan: Plan, data: st.DataObject) -> None:
    text = format_plan(plan)
    position = data.draw(st.integers(0, len(text)))
    junk = data.draw(st.text(alphabet="()\"'\\\n \t,;#abc_", min_size=1, max_size=4))
    cut = data.draw(st.integers(0, 3))
    _is_clean_outcome(text[:position] + junk + text[position + cut :])


# --- validation ------------------------------------------------------------------------------------


def test_valid_plan_passes_and_is_returned() -> None:
    plan = parse_plan(
        'goto("drawer")\nopen_object("drawer")\npick_up("sponge")\nclose_object("drawer")\n'
        'goto("table")\nwipe("table")\ngoto("human")\nhand_over("sponge")'
    )
    assert validate_plan(plan) is plan
    assert plan_problems(plan) == []


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        ('pick_up("table")', "pick_up needs a movable, but 'table' is a surface"),
        ('place_in("table")', "place_in needs an articulated receptacle"),
        ('place_on("fridge")', "place_on needs a surface"),
        ('open_object("mug")', "open_object needs an articulated receptacle"),
        ('pour_into("table")', "pour_into needs a pour target"),
        ('wipe("fridge")', "wipe needs a surface"),
        ('hand_over("human")', "hand_over needs a movable, but 'human' is the human"),
        ('goto("unicorn")', "unknown noun 'unicorn'"),
    ],
)
def test_validation_checks_argument_kinds(call: str, fragment: str) -> None:
    plan = parse_plan(f'goto("table")\n{call}')
    problems = plan_problems(plan)
    assert len(problems) == 1 and problems[0].startswith("step 2: ")
    assert fragment in problems[0]
    with pytest.raises(SkillCodeError, match="does not fit the vocabulary"):
        validate_plan(plan)


def test_validation_reports_every_problem() -> None:
    plan = parse_plan('pick_up("sofa")\nplace_in("shelf")\ngoto("nowhere")')
    assert [p.split(":")[0] for p in plan_problems(plan)] == ["step 1", "step 2", "step 3"]


def test_validation_against_a_smaller_vocabulary() -> None:
    from planner.vocabulary import CORE_VOCABULARY

    plan = parse_plan('goto("microwave")')
    assert plan_problems(plan) == []
    assert "unknown noun" in plan_problems(plan, CORE_VOCABULARY)[0]


# --- vocabulary ------------------------------------------------------------------------------------


def test_core_vocabulary_is_skills_md_verbatim() -> None:
    assert CORE_MOVABLE == (
        "bottle", "water bottle", "cup", "mug", "bowl", "plate", "spoon", "lemon", "apple", "banana",
        "sponge", "brush", "towel", "book", "remote", "phone", "keys", "toy",
    )  # fmt: skip
    assert CORE_SPILLABLE == ("cup of coffee", "glass of water", "bowl of jelly beans", "cup of candies")
    assert CORE_WIPE_TOOLS == ("sponge", "brush", "towel")
    assert CORE_SURFACES == ("table", "kitchen counter", "coffee table", "shelf", "desk", "nightstand", "sofa")
    assert CORE_ARTICULATED == ("drawer", "top drawer", "bottom drawer", "cabinet", "fridge")
    assert CORE_POUR_TARGETS == ("bowl", "sink", "pot")
    assert CORE_WIPE_TARGETS == ("table", "kitchen counter", "coffee table", "desk")
    assert [verb.value for verb in Verb] == [
        "goto", "pick_up", "place_on", "place_in", "open_object", "close_object", "pour_into", "wipe",
        "take_from_human", "hand_over",
    ]  # fmt: skip


def test_extended_vocabulary_keeps_core_roles_and_is_large() -> None:
    for names, kind in (
        (CORE_MOVABLE + CORE_SPILLABLE, Kind.MOVABLE),
        (CORE_SPILLABLE, Kind.SPILLABLE),
        (CORE_WIPE_TOOLS, Kind.WIPE_TOOL),
        (CORE_SURFACES, Kind.SURFACE),
        (CORE_ARTICULATED, Kind.ARTICULATED),
        (CORE_POUR_TARGETS, Kind.POUR_TARGET),
        (CORE_WIPE_TARGETS, Kind.WIPE_TARGET),
    ):
        for name in names:
            assert kind in VOCABULARY.kinds_of(name), (name, kind)
    plain = set(VOCABULARY.movable) - set(VOCABULARY.spillable) - set(VOCABULARY.wipe_tools)
    assert len(plain) >= 150
    assert len(VOCABULARY.spillable) >= 20 and len(VOCABULARY.wipe_tools) >= 10
    assert len(VOCABULARY.surfaces) > len(CORE_SURFACES) and len(VOCABULARY.articulated) > len(CORE_ARTICULATED)
    assert VOCABULARY.kinds_of("human") == {Kind.HUMAN}


def test_every_apartment_category_is_a_known_noun() -> None:
    names = all_category_names()
    assert set(APARTMENT_OBJECTS) <= names
    assert set(APARTMENT_RECEPTACLES) <= names
    for name in APARTMENT_OBJECTS:
        assert Kind.MOVABLE in VOCABULARY.kinds_of(name)


def test_put_away_homes_are_total_and_sensible() -> None:
    assert set(HOME_RECEPTACLES) == set(VOCABULARY.movable)
    for obj, home in HOME_RECEPTACLES.items():
        assert home in SIM_APARTMENT_RECEPTACLES and home not in ("sink", "human"), obj
        assert VOCABULARY.kinds_of(home) & {Kind.SURFACE, Kind.ARTICULATED}, obj
    expected = {
        "bottle": "fridge", "keys": "drawer", "book": "shelf", "spoon": "drawer", "plate": "cabinet",
        "stapler": "top drawer", "toy": "bottom drawer", "remote": "coffee table", "banana": "kitchen counter",
    }  # fmt: skip
    assert {obj: home_of(obj) for obj in expected} == expected
    with pytest.raises(KeyError, match="no home receptacle"):
        home_of("table")


def test_aliases_and_plurals_are_consistent() -> None:
    names = all_category_names()
    aliases = [alias for group in NOUN_ALIASES.values() for alias in group]
    assert set(NOUN_ALIASES) <= names
    assert not set(aliases) & names and len(aliases) == len(set(aliases))
    assert names >= PLURAL_NOUNS


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"spillable": ("cup of tea",)}, "must also be movable"),
        ({"wipe_targets": ("fridge",)}, "must be a surface"),
        ({"articulated": ("table",)}, "both a surface and an articulated"),
        ({"movable": ("Mug",)}, "not canonical"),
        ({"movable": ("human",)}, "names the person"),
        ({"surfaces": ("table", "table")}, "duplicate"),
    ],
)
def test_vocabulary_invariants_are_enforced(changes: dict[str, tuple[str, ...]], fragment: str) -> None:
    fields = dict(movable=("mug",), spillable=(), wipe_tools=(), surfaces=("table",), articulated=("fridge",),
                  pour_targets=("sink",), wipe_targets=("table",))  # fmt: skip
    fields.update(changes)
    with pytest.raises(ValueError, match=fragment):
        Vocabulary(**fields)
