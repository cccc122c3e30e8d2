"""Skill code: parse it into typed calls, print it back, and check it against the vocabulary.

This is the one module that knows the docs/SKILLS.md grammar::

    plan  := call ("\\n" call)*
    call  := VERB "(" STRING ")"

The planner's output is untrusted text, so it is read by a small hand-written
scanner, never by ``exec``/``eval``/``ast``: nothing in a plan can run code, and
every rejection says where (line and column), what was wrong and what is accepted.

Reading is lenient where a language model's harmless habits would otherwise cost
a whole plan: blank lines, spaces around tokens, single quotes (the paper writes
``goto('bottle')``) and runs of spaces inside the noun are accepted. Printing is
strict: ``format_plan`` always writes the canonical ``verb("noun")`` lines, so
``parse_plan(format_plan(p)) == p`` for every plan.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

from planner.verbs import VERB_ARGUMENT_KINDS
from planner.vocabulary import VOCABULARY, Kind, Verb, Vocabulary

ACCEPTED_VERBS = ", ".join(verb.value for verb in Verb)
CALL_SHAPE = 'verb("noun"), e.g. goto("kitchen counter")'
_QUOTES = ('"', "'")
_VERB_NAMES = frozenset(verb.value for verb in Verb)
_MAX_SHOWN = 40


class SkillCodeError(ValueError):
    """Skill code that cannot be read or does not fit the vocabulary.

    ``line`` and ``column`` are 1-based and point at the offending text (``None``
    when the problem is not tied to one place, e.g. an empty plan).
    """

    def __init__(self, reason: str, *, line: int | None = None, column: int | None = None) -> None:
        self.reason = reason
        self.line = line
        self.column = column
        where = ""
        if line is not None:
            where = f"line {line}" + (f", column {column}" if column is not None else "") + ": "
        super().__init__(where + reason)


def _show(text: str) -> str:
    """A short, quoted excerpt of offending text for error messages."""
    if len(text) > _MAX_SHOWN:
        text = text[:_MAX_SHOWN] + "..."
    return repr(text)


def _normalize_noun(raw: str) -> str:
    """Collapse whitespace runs and trim, so ``"kitchen  counter "`` reads as ``kitchen counter``."""
    return " ".join(raw.split())


def _argument_problem(arg: str) -> str | None:
    """Why ``arg`` cannot be a skill argument, or None. Grammar-level only, not vocabulary."""
    if not arg:
        return "the argument is empty; name an object, receptacle or the human"
    for char in arg:
        if char in _QUOTES or char == "\\":
            return f"the argument may not contain {char!r}"
        if not char.isprintable():
            return f"the argument may not contain the control character {char!r}"
    if arg != _normalize_noun(arg):
        return "the argument must not start or end with spaces or contain runs of spaces"
    return None


@dataclass(frozen=True)
class SkillCall:
    """One skill invocation, e.g. ``SkillCall(Verb.GOTO, "kitchen counter")``.

    Construction checks the grammar (a known verb, a well-formed noun) but not the
    vocabulary; ``validate_plan`` does that, so a parser can still report which
    nouns a model invented.
    """

    verb: Verb
    arg: str

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "verb", Verb(self.verb))
        except ValueError:
            raise SkillCodeError(
                f"unknown verb {_show(str(self.verb))}; accepted verbs: {ACCEPTED_VERBS}"
            ) from None
        if not isinstance(self.arg, str):
            raise SkillCodeError(f"the argument must be a string, got {type(self.arg).__name__}")
        if problem := _argument_problem(self.arg):
            raise SkillCodeError(problem)

    def __str__(self) -> str:
        return format_call(self)


@dataclass(frozen=True)
class Plan:
    """An ordered sequence of skill calls; behaves as a read-only sequence."""

    calls: tuple[SkillCall, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "calls", tuple(self.calls))
        for call in self.calls:
            if not isinstance(call, SkillCall):
                raise TypeError(f"a Plan holds SkillCall items, got {type(call).__name__}")

    def __len__(self) -> int:
        return len(self.calls)

    def __iter__(self) -> Iterator[SkillCall]:
        return iter(self.calls)

    def __getitem__(self, index: int) -> SkillCall:
        return self.calls[index]

    @property
    def verbs(self) -> tuple[Verb, ...]:
        return tuple(call.verb for call in self.calls)

    @property
    def args(self) -> tuple[str, ...]:
        return tuple(call.arg for call in self.calls)

    def lines(self) -> list[str]:
        """Canonical call strings, one per step (the dataset's ``plan`` field)."""
        return [format_call(call) for call in self.calls]

    def __str__(self) -> str:
        return format_plan(self)

    @classmethod
    def of(cls, *steps: tuple[str | Verb, str]) -> Plan:
        """Build a plan from ``(verb, arg)`` pairs, e.g. ``Plan.of(("goto", "table"))``."""
        return cls(tuple(SkillCall(Verb(verb), arg) for verb, arg in steps))


def format_call(call: SkillCall) -> str:
    """The canonical text of one call: ``verb("noun")``."""
    return f'{call.verb.value}("{call.arg}")'


def format_plan(plan: Plan | Iterable[SkillCall]) -> str:
    """The canonical text of a plan: one call per line, no trailing newline."""
    return "\n".join(format_call(call) for call in plan)


class _LineScanner:
    """Reads one line of skill code left to right, keeping the column for error messages."""

    def __init__(self, text: str, line_no: int) -> None:
        self.text = text
        self.line_no = line_no
        self.pos = 0

    def error(self, reason: str, pos: int | None = None) -> SkillCodeError:
        return SkillCodeError(reason, line=self.line_no, column=(self.pos if pos is None else pos) + 1)

    def skip_spaces(self) -> None:
        while self.pos < len(self.text) and self.text[self.pos] in " \t":
            self.pos += 1

    def peek(self) -> str:
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def rest(self) -> str:
        return self.text[self.pos :]

    def read_word(self) -> str:
        start = self.pos
        while self.pos < len(self.text) and (self.text[self.pos].isalnum() or self.text[self.pos] == "_"):
            self.pos += 1
        return self.text[start : self.pos]

    def expect(self, char: str, context: str) -> None:
        self.skip_spaces()
        found = self.peek()
        if found != char:
            shown = _show(self.rest()) if found else "the end of the line"
            raise self.error(f"expected {char!r} {context}, found {shown}; a call looks like {CALL_SHAPE}")
        self.pos += 1

    def read_string(self) -> str:
        self.skip_spaces()
        quote = self.peek()
        if quote not in _QUOTES:
            shown = _show(self.rest()) if quote else "the end of the line"
            raise self.error(f'expected a quoted noun such as "table", found {shown}')
        start = self.pos
        self.pos += 1
        end = self.text.find(quote, self.pos)
        if end < 0:
            raise self.error(f"the string opened here is never closed with {quote}", start)
        raw = self.text[self.pos : end]
        noun = _normalize_noun(raw)
        if problem := _argument_problem(noun):
            raise self.error(problem, start)
        self.pos = end + 1
        return noun


def _parse_line(text: str, line_no: int) -> SkillCall:
    scanner = _LineScanner(text, line_no)
    scanner.skip_spaces()
    start = scanner.pos
    word = scanner.read_word()
    if not word:
        raise scanner.error(
            f"expected a verb, found {_show(scanner.rest())}; accepted verbs: {ACCEPTED_VERBS}"
        )
    if word not in _VERB_NAMES:
        hint = " (verbs are lowercase)" if word.lower() in _VERB_NAMES else ""
        raise scanner.error(f"unknown verb {_show(word)}{hint}; accepted verbs: {ACCEPTED_VERBS}", start)
    scanner.expect("(", f"after the verb {word}")
    arg = scanner.read_string()
    scanner.expect(")", "after the noun")
    scanner.skip_spaces()
    if scanner.rest():
        raise scanner.error(
            f"unexpected text after the call: {_show(scanner.rest())}; write exactly one call per line"
        )
    return SkillCall(Verb(word), arg)


def parse_call(text: str) -> SkillCall:
    """Parse a single call such as ``pick_up("mug")``."""
    if not isinstance(text, str):
        raise SkillCodeError(f"skill code must be text (str), got {type(text).__name__}")
    if "\n" in text or "\r" in text:
        raise SkillCodeError("a single call cannot span several lines; use parse_plan for a plan")
    return _parse_line(text, 1)


def parse_plan(text: str) -> Plan:
    """Parse skill code (one call per line; blank lines ignored) into a Plan.

    Raises SkillCodeError, a ValueError, for anything else: its message gives the
    line and column, what was wrong and what is accepted.
    """
    if not isinstance(text, str):
        raise SkillCodeError(f"skill code must be text (str), got {type(text).__name__}")
    calls = []
    for line_no, line in enumerate(text.replace("\r\n", "\n").replace("\r", "\n").split("\n"), start=1):
        if line.strip():
            calls.append(_parse_line(line, line_no))
    if not calls:
        raise SkillCodeError(f"the plan is empty; write one call per line, each like {CALL_SHAPE}")
    return Plan(tuple(calls))


def plan_from_lines(lines: Sequence[str]) -> Plan:
    """Parse a list of call strings, as stored in the dataset's ``plan`` field."""
    if isinstance(lines, str) or not isinstance(lines, Sequence):
        raise SkillCodeError("expected a list of call strings")
    calls = []
    for index, line in enumerate(lines, start=1):
        try:
            calls.append(parse_call(line))
        except SkillCodeError as err:
            raise SkillCodeError(f"step {index}: {err.reason}", line=index, column=err.column) from None
    return Plan(tuple(calls))


def plan_problems(plan: Plan, vocabulary: Vocabulary = VOCABULARY) -> list[str]:
    """Every way ``plan`` misuses the vocabulary, as readable sentences; empty when it is valid.

    Checks that each noun is known and that its role suits the verb (pick_up needs
    a movable object, place_in an articulated receptacle, ...). It does not check
    the order of steps: whether a skill can run is the executor's business.
    """
    problems = []
    for step, call in enumerate(plan, start=1):
        kinds = vocabulary.kinds_of(call.arg)
        allowed = VERB_ARGUMENT_KINDS[call.verb]
        if not kinds:
            problems.append(f"step {step}: {format_call(call)}: unknown noun {call.arg!r}")
        elif not kinds & allowed:
            have = " and ".join(sorted(_describe(kind) for kind in kinds))
            want = " or ".join(sorted(_describe(kind) for kind in allowed))
            problems.append(
                f"step {step}: {format_call(call)}: {call.verb.value} needs {want}, "
                f"but {call.arg!r} is {have}"
            )
    return problems


def _describe(kind: Kind) -> str:
    if kind is Kind.HUMAN:
        return "the human"
    article = "an" if kind.value[0] in "aeiou" else "a"
    return f"{article} {kind.value}"


def validate_plan(plan: Plan, vocabulary: Vocabulary = VOCABULARY) -> Plan:
    """Return ``plan`` unchanged if it fits the vocabulary, else raise SkillCodeError listing all problems."""
    problems = plan_problems(plan, vocabulary)
    if problems:
        raise SkillCodeError("the plan does not fit the vocabulary:\n  " + "\n  ".join(problems))
    return plan
