"""Which vocabulary nouns an instruction mentions, and whether a plan stays within them.

Three uses, all deterministic string matching against the closed vocabulary:

- The input gate: every task family moves an object X and every phrasing names
  it, so an instruction that names no movable object the robot knows ("asdf",
  "what is 2+2") cannot be planned and is rejected before the model runs.
- The prompt's *homes* line: "put away the X" names no destination; the
  destination is X's home in the project's put-away table
  (``vocabulary.HOME_RECEPTACLES``). That table is the robot's household
  knowledge, not something a 135M model can be expected to memorise for ~300
  objects, let alone for objects it never saw in training, so the prompt states
  the home of each mentioned object and the model learns when to use it.
- The output check, which constrained decoding also enforces (``Grounding``):
  a plan may only name what the instruction mentions, the homes of mentioned
  objects, and the human when the instruction refers to a person ("me", "my",
  "hand it over", "here's ...": ``PERSON_WORDS``); anything else is an
  invented noun, and without a person neither ``take_from_human`` nor
  ``hand_over`` has anyone to work with.

Matching is on whole words, longest noun first ("kitchen counter" before
"kitchen", "cup of coffee" before "cup"), through the everyday aliases
("couch" is the sofa) and with a plural "s"/"es" tolerated.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from planner.grammar import Plan, SkillCall
from planner.verbs import PERSON_VERBS
from planner.vocabulary import HOME_RECEPTACLES, HUMAN, NOUN_ALIASES, VOCABULARY, Kind, Verb, Vocabulary

# Words by which an instruction refers to a person: the speaker ("bring me", "my keys", "i'm
# holding"), someone named ("the person", "the user") or a hand-over ("hand it over", "here's the
# sponge"). Every instruction of the generated dataset whose plan involves the human (all splits,
# 77,218 of them) has one outside its nouns, so requiring one refuses no dataset plan.
PERSON_WORDS: tuple[str, ...] = (
    "me", "my", "mine", "myself", "i", "i'm", "i'll", "i've", "i'd", "we", "us", "our",
    "person", "human", "user", "someone", "somebody", "hand", "hands", "here", "here's",
)  # fmt: skip
_PERSON_PATTERN = re.compile(rf"(?<![a-z0-9'])({'|'.join(map(re.escape, PERSON_WORDS))})(?![a-z0-9'])")


def normalize_instruction(text: str) -> str:
    """Lowercase, NFKC, one space between words: the dataset's instructions are all written this way."""
    text = unicodedata.normalize("NFKC", text)
    text = "".join(ch if ch.isprintable() else " " for ch in text)
    return " ".join(text.lower().split())


@dataclass(frozen=True)
class Mention:
    """A noun found in an instruction: its canonical name and where it was written."""

    noun: str
    start: int
    end: int


class Lexicon:
    """Surface forms (canonical nouns and aliases) of a vocabulary, compiled to one regex."""

    def __init__(self, vocabulary: Vocabulary = VOCABULARY, aliases: Mapping[str, tuple[str, ...]] = NOUN_ALIASES):
        self.vocabulary = vocabulary
        forms = {noun: noun for noun in vocabulary.names if noun != HUMAN}
        for noun, words in aliases.items():
            if noun in vocabulary.names:
                for word in words:
                    forms.setdefault(word, noun)
        self._forms = forms
        alternatives = "|".join(re.escape(form) for form in sorted(forms, key=len, reverse=True))
        self._pattern = re.compile(rf"(?<![a-z0-9])({alternatives})(?:e?s)?(?![a-z0-9])")

    def mentions(self, instruction: str) -> list[Mention]:
        """Nouns in a normalized instruction, left to right, longest match at each place."""
        return [Mention(self._forms[m.group(1)], m.start(), m.end()) for m in self._pattern.finditer(instruction)]

    def mentions_person(self, instruction: str) -> bool:
        """Whether a normalized instruction refers to a person outside its nouns (the "hand" of
        "hand cream" is not one)."""
        text = instruction
        for m in self.mentions(instruction):
            text = text[: m.start] + " " * (m.end - m.start) + text[m.end :]
        return _PERSON_PATTERN.search(text) is not None

    def nouns(self, instruction: str) -> tuple[str, ...]:
        """The distinct canonical nouns mentioned, in order of first mention."""
        return tuple(dict.fromkeys(m.noun for m in self.mentions(instruction)))

    def objects(self, nouns: Iterable[str]) -> tuple[str, ...]:
        """Those of ``nouns`` that are movable objects (the X every family moves)."""
        return tuple(n for n in nouns if Kind.MOVABLE in self.vocabulary.kinds_of(n))


def homes(objects: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """(object, home receptacle) for each object that has a home."""
    return tuple((obj, HOME_RECEPTACLES[obj]) for obj in objects if obj in HOME_RECEPTACLES)


def allowed_nouns(nouns: Iterable[str], vocabulary: Vocabulary = VOCABULARY, person: bool = True) -> frozenset[str]:
    """What a plan for an instruction mentioning ``nouns`` may name; the human only when the
    instruction refers to a ``person``."""
    nouns = tuple(nouns)
    movable = [n for n in nouns if Kind.MOVABLE in vocabulary.kinds_of(n)]
    return frozenset((*nouns, *((HUMAN,) if person else ()), *(home for _, home in homes(movable))))


@dataclass(frozen=True)
class Grounding:
    """What a plan for one instruction may contain: the ``nouns`` it may name, and whether the
    person verbs may appear (``person``)."""

    nouns: frozenset[str]
    person: bool

    @classmethod
    def of(cls, lexicon: Lexicon, instruction: str) -> Grounding:
        """The grounding of a normalized instruction."""
        person = lexicon.mentions_person(instruction)
        return cls(allowed_nouns(lexicon.nouns(instruction), lexicon.vocabulary, person), person)

    @property
    def verbs(self) -> frozenset[Verb]:
        """The verbs a plan may use: all but the person verbs when no person is referred to."""
        return frozenset(Verb) if self.person else frozenset(Verb) - PERSON_VERBS

    def allows(self, call: SkillCall) -> bool:
        return call.verb in self.verbs and call.arg in self.nouns

    def invented(self, plan: Plan) -> list[str]:
        """Nouns of ``plan`` the instruction gave no reason to name, in plan order; a person verb
        where no person is referred to counts as naming the human."""
        named = (HUMAN if call.verb not in self.verbs else call.arg for call in plan)
        return list(dict.fromkeys(arg for arg in named if arg not in self.nouns))


def ungrounded(plan: Plan, nouns: Iterable[str], vocabulary: Vocabulary = VOCABULARY, person: bool = True) -> list[str]:
    """Nouns of ``plan`` that an instruction mentioning ``nouns`` (and referring to a ``person``
    or not) gave no reason to name (`Grounding.invented`)."""
    return Grounding(allowed_nouns(nouns, vocabulary, person), person).invented(plan)
