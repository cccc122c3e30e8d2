"""Instruction templates: many ways to phrase each task family.

Why so many: a planner fine-tuned on a handful of phrasings learns the phrasings,
not the task. Each family has 25 hand-written base templates: polite ("could you
...?", "would you mind ...?"), plain imperatives, first-person ("i need ...",
"here's the ..."), terse notes ("mug: counter to table"), "bring me"/"hand me"
forms for the to-human families, and, for families whose source is a surface,
phrasings that leave the source out. "Put away" templates, whose destination is
the object's home, join families 3, 4, 5, 9, 11 and 15.

Template syntax:
    ``{x} {y} {z} {w}``   slots, filled with nouns (see families.py for their kinds)
    ``{it} {its} {is} {this} {s}``   agree with X: it/them, its/their, is/are, this/these,
                          and a verb's -s ("the {x} need{s}")
    ``[a|b|c]``           synonyms; a template stands for every choice (no nesting,
                          no slots inside), so all its phrasings share one slot set

Templates marked held out are never used for the train or test splits; they make
the ``unseen-phrasing`` split. The last five of each family are held out, chosen
for wording (verbs, idioms) that the train templates do not use.

The file is long because it is data: 16 families of 25 templates each, kept in one place
so that the held-out choice of each family can be read beside its train templates.
"""

from __future__ import annotations

import itertools
import re
import string
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType

from planner.families import FAMILY_BY_ID, PUT_AWAY_FAMILY
from planner.vocabulary import PLURAL_NOUNS, Kind

SLOT_FIELDS = frozenset({"x", "y", "z", "w"})
AGREEMENT_FIELDS = frozenset({"it", "its", "is", "this", "s"})
_ALTERNATION = re.compile(r"\[([^\[\]]*)\]")


def agreement(noun: str) -> dict[str, str]:
    """The words that agree with ``noun`` in number, for the ``{it}``-style fields."""
    if noun in PLURAL_NOUNS:
        return {"it": "them", "its": "their", "is": "are", "this": "these", "s": ""}
    return {"it": "it", "its": "its", "is": "is", "this": "this", "s": "s"}


def expand(text: str) -> tuple[str, ...]:
    """Every phrasing a template stands for, in a fixed order, repeats removed."""
    pieces = _ALTERNATION.split(text)
    fixed, choices = pieces[0::2], [piece.split("|") for piece in pieces[1::2]]
    out: dict[str, None] = {}
    for picked in itertools.product(*choices):
        parts = [fixed[0]]
        for choice, tail in zip(picked, fixed[1:], strict=True):
            parts.extend((choice, tail))
        out.setdefault("".join(parts), None)
    return tuple(out)


def _fields(text: str) -> set[str]:
    return {name for _, name, _, _ in string.Formatter().parse(text) if name is not None}


@dataclass(frozen=True)
class Template:
    """One base template of a family.

    Attributes:
        id: stable name, ``f03-t07`` (family 3, template 7) or ``f04-pa02`` (put-away).
        family: the family id whose plan the phrasing asks for.
        text: the template (see the module docstring for the syntax).
        held_out: reserved for the unseen-phrasing split.
        put_away: the destination is not said; it is X's home receptacle.
    """

    id: str
    family: int
    text: str
    held_out: bool = False
    put_away: bool = False

    def __post_init__(self) -> None:
        if self.family not in FAMILY_BY_ID:
            raise ValueError(f"template {self.id}: unknown family {self.family}")
        stripped = _ALTERNATION.sub("", self.text)
        if "[" in stripped or "]" in stripped or "|" in stripped:
            raise ValueError(f"template {self.id}: unbalanced or nested [..|..] in {self.text!r}")
        for alternative in _ALTERNATION.findall(self.text):
            if "{" in alternative:
                raise ValueError(f"template {self.id}: slots may not appear inside [..|..]")
        fields = _fields(self.text)
        if unknown := fields - SLOT_FIELDS - AGREEMENT_FIELDS:
            raise ValueError(f"template {self.id}: unknown fields {sorted(unknown)}")
        fam = FAMILY_BY_ID[self.family]
        required = set(fam.slot_names)
        if self.put_away:
            if self.family not in PUT_AWAY_FAMILY.values():
                raise ValueError(f"template {self.id}: family {self.family} has no put-away form")
            required.discard("z")
        if fam.source_optional and "y" not in fields:
            required.discard("y")
        if missing := required - fields:
            raise ValueError(f"template {self.id}: {self.text!r} lacks slots {sorted(missing)}")
        if extra := (fields & SLOT_FIELDS) - required:
            raise ValueError(
                f"template {self.id}: {self.text!r} uses slots the plan cannot use: {sorted(extra)}"
            )

    @cached_property
    def slots(self) -> tuple[str, ...]:
        """The slots the phrasing names, in x, y, z, w order."""
        fields = _fields(self.text)
        return tuple(name for name in ("x", "y", "z", "w") if name in fields)

    @property
    def names_source(self) -> bool:
        """False for a phrasing of a surface-source family that leaves the source out."""
        fam = FAMILY_BY_ID[self.family]
        return fam.source_slot is None or fam.source_slot in self.slots

    @cached_property
    def phrasings(self) -> tuple[str, ...]:
        return expand(self.text)


# Per family: (train templates, held-out templates).
_FAMILY_TEXTS: Mapping[int, tuple[tuple[str, ...], tuple[str, ...]]] = MappingProxyType({
    1: ((
        "[|please ]pour the {x} from the {y} into the {z}, then [put|place|set] {it} on the {w}",
        "take the {x} from the {y}, pour {it} into the {z}, and [leave|put] {it} on the {w}",
        "[could|can|would] you grab the {x} on the {y}, empty {it} into the {z}, then set {it} on the {w}?",
        "get the {x} off the {y}, pour {it} in the {z}, then put {it} on the {w}",
        "{x} from {y}: pour into {z}, then place on {w}",
        "pick up the {x} from the {y}, [pour|empty] {it} into the {z} and place {it} on the {w} afterwards",
        "i need the {x} from the {y} poured into the {z}; leave {it} on the {w} when you're done",
        "bring the {x} from the {y} over to the {z}, pour {it} in, then put {it} on the {w}",
        "go to the {y}, grab the {x}, pour {it} into the {z}, and set {it} on the {w}",
        "empty the {x} from the {y} into the {z} and then put {it} on the {w}",
        "[|please ]pour the {x} into the {z}, then [put|place|set] {it} on the {w}",
        "[could|can] you empty the {x} into the {z} and then leave {it} on the {w}?",
        "find the {x}, pour {it} into the {z}, and put {it} on the {w}",
        "{x}: pour into {z}, then place on {w}",
        "pour the {x} in the {z} and set {it} down on the {w} afterwards",
        "grab the {x}, [pour|empty] {it} into the {z}, then put {it} on the {w}",
        "empty the {x} into the {z}, then leave {it} on the {w}, please",
        "take the {x}, pour {it} into the {z}, and place {it} on the {w}",
        "pour out the {x} into the {z} and put {it} on the {w}",
        "i'd like the {x} poured into the {z} and then placed on the {w}",
    ), (
        "would you mind pouring the {x} from the {y} into the {z} and then putting {it} on the {w}?",
        "the {x} on the {y} should be poured into the {z}, and then {it} can go on the {w}",
        "when you get a chance, tip the {x} into the {z} and rest {it} on the {w}",
        "dump the {x} from the {y} into the {z}, then drop {it} off on the {w}",
        "use the {x} to fill the {z}, then park {it} on the {w}",
    )),
    2: ((
        "[|please ]take the {x} out of the {y} and [wipe|clean|wipe down] the {z}",
        "get the {x} from the {y} and [wipe|clean|wipe down] the {z} with {it}",
        "[could|can|would] you grab the {x} from the {y} and wipe the {z}?",
        "open the {y}, take out the {x}, and wipe the {z}",
        "use the {x} from the {y} to [wipe|clean] the {z}",
        "[wipe|clean|wipe down] the {z} with the {x} from the {y}",
        "{x} from {y}, wipe {z}",
        "the {z} is dirty; use the {x} in the {y} to wipe it",
        "fetch the {x} from the {y} and scrub the {z}",
        "pull the {x} out of the {y} and give the {z} a wipe",
        "grab the {x} inside the {y} and wipe off the {z}",
        "wipe the {z} using the {x} that's in the {y}",
        "i spilled something on the {z}; grab the {x} from the {y} and wipe it up",
        "clean the {z}, the {x} {is} in the {y}",
        "get the {x} out of the {y}, then wipe the {z} with {it}",
        "[|please ]retrieve the {x} from the {y} and wipe down the {z}",
        "take the {x} from inside the {y} and clean up the {z}",
        "{z} needs wiping: use the {x} from the {y}",
        "go to the {y}, get the {x}, and wipe the {z}",
        "remove the {x} from the {y} and wipe the {z} clean",
    ), (
        "would you mind cleaning the {z} with the {x} you'll find in the {y}?",
        "the {x} {is} kept in the {y}; please use {it} to wipe the {z}",
        "give the {z} a good scrub with the {x} from the {y}",
        "could you dig the {x} out of the {y} and polish the {z}?",
        "wipe the {z} down, and use the {x} from the {y} for it",
    )),
    3: ((
        "[|please ][move|put|place|set] the {x} from the {y} [to|onto|on] the {z}",
        "[could|can|would] you move the {x} from the {y} to the {z}?",
        "take the {x} off the {y} and [put|place|set] {it} on the {z}",
        "[pick up|grab|get] the {x} from the {y} and put {it} on the {z}",
        "{x}: {y} to {z}",
        "{x} from {y} to {z}",
        "i need the {x} moved from the {y} to the {z}",
        "go to the {y}, pick up the {x}, and place {it} on the {z}",
        "relocate the {x} from the {y} to the {z}[|, please]",
        "grab the {x} sitting on the {y} and leave {it} on the {z}",
        "the {x} on the {y} should go on the {z}",
        "transfer the {x} from the {y} to the {z}",
        "clear the {x} off the {y} and set {it} down on the {z}",
        "carry the {x} from the {y} over to the {z}",
        "[|please ][move|put|place|set] the {x} [on|onto] the {z}",
        "[could|can|would] you put the {x} on the {z}?",
        "find the {x} and put {it} on the {z}",
        "{x} to {z}",
        "pick up the {x} and set {it} on the {z}",
        "put the {x} away on the {z}",
        "move the {x} over to the {z}",
        "the {x} should go on the {z}",
    ), (
        "would you mind moving the {x} from the {y} to the {z}?",
        "i left the {x} on the {y}; could you bring {it} over to the {z}?",
        "shift the {x} from the {y} onto the {z}",
        "the {z} is where the {x} belong{s}, please take {it} there",
        "drop the {x} off on the {z}",
    )),
    4: ((
        "[|please ][move|put|place] the {x} from the {y} [into|in|inside] the {z}",
        "[could|can|would] you put the {x} from the {y} in the {z}?",
        "take the {x} off the {y} and [put|place|store] {it} in the {z}",
        "pick up the {x} from the {y}, open the {z}, and put {it} inside",
        "{x}: {y} to {z}",
        "{x} from {y} into {z}",
        "store the {x} from the {y} in the {z}",
        "grab the {x} on the {y} and stash {it} in the {z}",
        "go to the {y}, get the {x}, and place {it} in the {z}",
        "the {x} on the {y} should go in the {z}",
        "clear the {x} off the {y} and put {it} away in the {z}",
        "i need the {x} from the {y} put in the {z}",
        "move the {x} from the {y} to the {z}",
        "carry the {x} from the {y} and put {it} into the {z}",
        "[|please ]put the {x} [in|into|inside] the {z}",
        "[could|can|would] you store the {x} in the {z}?",
        "find the {x} and put {it} in the {z}",
        "{x} into {z}",
        "open the {z} and put the {x} inside",
        "stash the {x} in the {z}[|, please]",
        "put the {x} away in the {z}",
        "the {x} should go in the {z}",
        "pick up the {x} and place {it} in the {z}",
    ), (
        "would you mind putting the {x} from the {y} into the {z}?",
        "the {x} {is} on the {y}; tuck {it} into the {z}",
        "i left the {x} on the {y}, can you keep {it} in the {z}?",
        "tuck the {x} away in the {z}",
        "keep the {x} in the {z} from now on",
    )),
    5: ((
        "[|please ]take the {x} from [me|my hand] and put {it} in the {z}",
        "[could|can|would] you take the {x} from me and store {it} in the {z}?",
        "here's the {x}, put {it} [in|into|inside] the {z}",
        "i'm holding the {x}; [put|place|store] {it} in the {z}",
        "grab the {x} from me and stash {it} in the {z}",
        "take the {x} i'm holding and put {it} in the {z}",
        "i have the {x}, please put {it} away in the {z}",
        "here, put {this} {x} in the {z}",
        "take my {x} and place {it} inside the {z}",
        "{x} from me into {z}",
        "take {x} from human, put in {z}",
        "i'll hand you the {x}; put {it} in the {z}",
        "get the {x} from me and put {it} into the {z}",
        "take the {x} from the [person|human|user] and put {it} in the {z}",
        "take {this} {x} off my hands and store {it} in the {z}",
        "i'm giving you the {x}, keep {it} in the {z}",
        "please put the {x} i'm handing you into the {z}",
        "take the {x} from me, open the {z}, and put {it} inside",
        "accept the {x} from me and place {it} in the {z}",
        "i'm done with the {x}; put {it} in the {z} for me",
    ), (
        "would you mind taking the {x} from me and putting {it} in the {z}?",
        "relieve me of the {x} and tuck {it} into the {z}",
        "when i hand you the {x}, stow {it} in the {z}",
        "receive the {x} from me and drop {it} into the {z}",
        "the {x} in my hand should go into the {z}",
    )),
    6: ((
        "[|please ][bring|get|fetch] me the {x} from the {y}",
        "hand me the {x} from the {y}",
        "[could|can|would] you bring me the {x} from the {y}?",
        "get me the {x} that's on the {y}",
        "fetch the {x} from the {y} for me",
        "grab the {x} off the {y} and [give|hand|pass] {it} to me",
        "i need the {x} from the {y}",
        "{x} from {y} to me",
        "pass me the {x} on the {y}",
        "go to the {y} and bring me the {x}",
        "take the {x} from the {y} to the [person|human|user]",
        "can i have the {x} from the {y}[|, please]?",
        "[|please ][bring|get|fetch] me the {x}",
        "hand me the {x}[|, please]",
        "[could|can|would] you get me the {x}?",
        "fetch the {x} for me",
        "i want the {x}",
        "give me the {x}",
        "{x} to me",
        "find the {x} and bring {it} to me",
        "bring the {x} to the [person|human|user]",
        "pass me the {x}",
    ), (
        "would you mind handing me the {x} from the {y}?",
        "i could use the {x} that's on the {y}",
        "deliver the {x} to me",
        "i'd love the {x} from the {y}, thanks",
        "can you go grab the {x} and give {it} to me?",
    )),
    7: ((
        "[|please ]take the {x} from the {y} and [wipe|clean|wipe down] the {z}",
        "[could|can|would] you grab the {x} on the {y} and wipe the {z}?",
        "use the {x} from the {y} to [wipe|clean] the {z}",
        "[wipe|clean|wipe down] the {z} with the {x} from the {y}",
        "{x} from {y}, wipe {z}",
        "pick up the {x} off the {y} and wipe the {z} with {it}",
        "get the {x} on the {y}, then clean the {z}",
        "the {z} is dirty; use the {x} on the {y} to wipe it",
        "go to the {y}, grab the {x}, and wipe down the {z}",
        "wipe the {z} using the {x} that's on the {y}",
        "fetch the {x} from the {y} and scrub the {z}",
        "[|please ][wipe|clean|wipe down] the {z} with the {x}",
        "[could|can|would] you wipe the {z} with the {x}?",
        "use the {x} to [wipe|clean] the {z}",
        "grab the {x} and wipe down the {z}",
        "clean the {z} using the {x}",
        "{z}: wipe with {x}",
        "find the {x} and clean the {z} with {it}",
        "take the {x} and scrub the {z}",
        "wipe off the {z} with the {x}[|, please]",
    ), (
        "would you mind cleaning the {z} with the {x} from the {y}?",
        "give the {z} a good scrub with the {x} from the {y}",
        "the {z} needs a wipe; the {x} on the {y} will do",
        "polish the {z} with the {x}",
        "could you tidy up the {z} with the {x}?",
    )),
    8: ((
        "[|please ]take the {x} from [me|my hand] and pour {it} into the {z}",
        "[could|can|would] you take the {x} from me and empty {it} into the {z}?",
        "here's the {x}, pour {it} in the {z}",
        "i'm holding the {x}; [pour|empty] {it} into the {z}",
        "grab the {x} from me and pour {it} into the {z}",
        "take the {x} i'm holding and pour {it} into the {z}",
        "{x} from me, pour into {z}",
        "take {x} from human, pour in {z}",
        "i'll hand you the {x}; pour {it} into the {z}",
        "get the {x} from me and empty {it} out into the {z}",
        "take the {x} from the [person|human|user] and pour {it} into the {z}",
        "here, pour {this} {x} into the {z}",
        "take my {x} and empty {it} in the {z}",
        "i'm giving you the {x}, pour {it} into the {z}",
        "please pour the {x} i'm handing you into the {z}",
        "take {this} {x} from me and dump {it} into the {z}",
        "pour the {x} from my hand into the {z}",
        "accept the {x} from me and pour {it} out into the {z}",
        "i have the {x}; could you pour {it} in the {z}?",
        "i don't want the {x} anymore, pour {it} into the {z}",
    ), (
        "would you mind taking the {x} from me and pouring {it} into the {z}?",
        "when i pass you the {x}, empty {it} into the {z}",
        "relieve me of the {x} and tip {it} out into the {z}",
        "the {x} in my hand should be poured into the {z}",
        "receive the {x} from me and fill the {z} with {it}",
    )),
    9: ((
        "[|please ]take the {x} from [me|my hand] and put {it} on the {z}",
        "[could|can|would] you take the {x} from me and set {it} on the {z}?",
        "here's the {x}, put {it} [on|onto] the {z}",
        "i'm holding the {x}; [put|place|leave] {it} on the {z}",
        "grab the {x} from me and leave {it} on the {z}",
        "take the {x} i'm holding and place {it} on the {z}",
        "here, put {this} {x} on the {z}",
        "take my {x} and set {it} down on the {z}",
        "{x} from me to {z}",
        "take {x} from human, place on {z}",
        "i'll hand you the {x}; put {it} on the {z}",
        "get the {x} from me and put {it} onto the {z}",
        "take the {x} from the [person|human|user] and put {it} on the {z}",
        "take {this} {x} off my hands and put {it} on the {z}",
        "i'm giving you the {x}, leave {it} on the {z}",
        "please put the {x} i'm handing you on the {z}",
        "accept the {x} from me and place {it} on the {z}",
        "i'm done with the {x}; put {it} on the {z} for me",
        "take the {x} from me and carry {it} to the {z}",
        "i have the {x}, please set {it} on the {z}",
    ), (
        "would you mind taking the {x} from me and putting {it} on the {z}?",
        "relieve me of the {x} and rest {it} on the {z}",
        "when i hand you the {x}, drop {it} off on the {z}",
        "receive the {x} from me and park {it} on the {z}",
        "the {x} in my hand should go on the {z}",
    )),
    10: ((
        "[|please ]take the {x} from [me|my hand] and [wipe|clean|wipe down] the {z}",
        "[could|can|would] you take the {x} from me and wipe the {z}?",
        "here's the {x}, [wipe|clean] the {z} with {it}",
        "i'm holding the {x}; use {it} to wipe the {z}",
        "grab the {x} from me and clean the {z}",
        "take the {x} i'm handing you and wipe down the {z}",
        "{x} from me, wipe {z}",
        "take {x} from human, wipe {z}",
        "i'll hand you the {x}; wipe the {z} with {it}",
        "get the {x} from me and scrub the {z}",
        "take the {x} from the [person|human|user] and wipe the {z}",
        "here, wipe the {z} with {this} {x}",
        "take my {x} and clean the {z}",
        "i'm giving you the {x}, clean the {z} with {it}",
        "use the {x} i'm holding to wipe the {z}",
        "take {this} {x} from me and wipe off the {z}",
        "wipe the {z} with the {x} from my hand",
        "accept the {x} from me and wipe the {z} clean",
        "i have the {x}; could you wipe the {z} with {it}?",
        "take the {x} from me, then clean up the {z}",
    ), (
        "would you mind taking the {x} from me and wiping the {z}?",
        "when i pass you the {x}, give the {z} a scrub",
        "relieve me of the {x} and polish the {z} with {it}",
        "the {z} is dirty; here's the {x}, go wipe it",
        "receive the {x} from me and tidy up the {z} with {it}",
    )),
    11: ((
        "[|please ][move|put|transfer] the {x} from the {y} [to|into] the {z}",
        "take the {x} out of the {y} and put {it} in the {z}",
        "[could|can|would] you move the {x} from the {y} into the {z}?",
        "get the {x} out of the {y} and store {it} in the {z}",
        "open the {y}, take out the {x}, and put {it} in the {z}",
        "the {x} in the {y} should go in the {z}",
        "{x}: {y} to {z}",
        "{x} out of {y} into {z}",
        "remove the {x} from the {y} and place {it} in the {z}",
        "the {x} {is} in the {y}; move {it} to the {z}",
        "i put the {x} in the {y} by mistake; please move {it} to the {z}",
        "pull the {x} out of the {y} and stash {it} in the {z}",
        "relocate the {x} from the {y} to the {z}[|, please]",
        "please get the {x} from the {y} and put {it} into the {z}",
        "grab the {x} from inside the {y} and put {it} inside the {z}",
        "i'd like the {x} moved from the {y} to the {z}",
        "fetch the {x} from the {y} and keep {it} in the {z}",
        "move the {x} out of the {y} and into the {z}",
        "clear the {x} out of the {y} and into the {z}",
        "go to the {y}, get the {x}, and store {it} in the {z}",
    ), (
        "would you mind moving the {x} from the {y} over to the {z}?",
        "the {x} doesn't belong in the {y}; tuck {it} into the {z}",
        "swap the {x} over from the {y} to the {z}",
        "dig the {x} out of the {y} and stow {it} in the {z}",
        "in the {y} you'll find the {x}; stow {it} in the {z}",
    )),
    12: ((
        "[|please ][bring|get|fetch] me the {x} from the {y}",
        "hand me the {x} from the {y}",
        "[could|can|would] you bring me the {x} from the {y}?",
        "get the {x} out of the {y} and [give|hand|pass] {it} to me",
        "open the {y} and hand me the {x}",
        "fetch me the {x} from inside the {y}",
        "get me the {x} that's in the {y}",
        "i need the {x} from the {y}",
        "{x} from {y} to me",
        "take the {x} out of the {y} and bring {it} to the [person|human|user]",
        "pass me the {x} in the {y}",
        "can i have the {x} from the {y}[|, please]?",
        "go to the {y}, take out the {x}, and give {it} to me",
        "retrieve the {x} from the {y} for me",
        "pull the {x} out of the {y} and hand {it} over",
        "grab the {x} from the {y} and bring {it} here",
        "i want the {x} that's in the {y}",
        "the {x} {is} in the {y}; bring {it} to me",
        "give me the {x} from the {y}",
        "please get the {x} out of the {y} for me",
    ), (
        "would you mind handing me the {x} from the {y}?",
        "i could use the {x} that's in the {y}",
        "dig the {x} out of the {y} and pass {it} over to me",
        "i'd love the {x} from the {y}, thanks",
        "deliver the {x} in the {y} to me",
    )),
    13: ((
        "[|please ]pour the {x} from the {y} into the {z}",
        "take the {x} from the {y} and pour {it} into the {z}",
        "grab the {x} on the {y} and empty {it} into the {z}",
        "[could|can|would] you get the {x} from the {y} and pour {it} in the {z}?",
        "empty the {x} from the {y} into the {z}",
        "{x} from {y}, pour into {z}",
        "pick up the {x} from the {y} and [pour|empty] {it} into the {z}",
        "go to the {y}, grab the {x}, and pour {it} into the {z}",
        "bring the {x} from the {y} to the {z} and pour {it} in",
        "i need the {x} on the {y} poured into the {z}",
        "pour out the {x} from the {y} into the {z}",
        "[|please ][pour|empty] the {x} into the {z}",
        "[could|can|would] you pour the {x} in the {z}?",
        "find the {x} and pour {it} into the {z}",
        "pour {x} into {z}",
        "grab the {x} and empty {it} into the {z}",
        "pour out the {x} into the {z}[|, please]",
        "take the {x} and pour {it} out into the {z}",
        "i'd like the {x} poured into the {z}",
        "pick up the {x} and pour {it} in the {z}",
    ), (
        "would you mind pouring the {x} from the {y} into the {z}?",
        "the {x} on the {y} should be poured into the {z}",
        "use the {x} to fill the {z}",
        "fill the {z} with the {x} from the {y}",
        "when you get a chance, tip the {x} into the {z}",
    )),
    14: ((
        "[|please ]take the {x} out of the {y} and pour {it} into the {z}",
        "get the {x} from the {y} and [pour|empty] {it} into the {z}",
        "[could|can|would] you grab the {x} from the {y} and pour {it} in the {z}?",
        "open the {y}, take out the {x}, and pour {it} into the {z}",
        "pour the {x} from the {y} into the {z}",
        "{x} from {y}, pour into {z}",
        "empty the {x} from the {y} into the {z}",
        "fetch the {x} from inside the {y} and pour {it} into the {z}",
        "the {x} {is} in the {y}; pour {it} into the {z}",
        "pull the {x} out of the {y} and empty {it} in the {z}",
        "remove the {x} from the {y} and pour {it} out into the {z}",
        "go to the {y}, get the {x}, and pour {it} into the {z}",
        "i need the {x} from the {y} poured into the {z}",
        "get the {x} out of the {y}, then pour {it} into the {z}",
        "retrieve the {x} from the {y} and empty {it} into the {z}",
        "pour out the {x} from the {y} into the {z}",
        "grab the {x} inside the {y} and pour {it} into the {z}[|, please]",
        "take the {x} from the {y} and pour {it} in the {z}",
        "please get the {x} out of the {y} and empty {it} into the {z}",
        "open the {y} and pour the {x} into the {z}",
    ), (
        "would you mind pouring the {x} from the {y} into the {z}?",
        "the {x} in the {y} should be poured into the {z}",
        "dig the {x} out of the {y} and tip {it} out into the {z}",
        "fill the {z} with the {x} from the {y}",
        "in the {y} you'll find the {x}; dump {it} into the {z}",
    )),
    15: ((
        "[|please ][move|put|place] the {x} from the {y} [to|onto|on] the {z}",
        "take the {x} out of the {y} and put {it} on the {z}",
        "[could|can|would] you move the {x} from the {y} to the {z}?",
        "get the {x} out of the {y} and set {it} on the {z}",
        "open the {y}, take out the {x}, and place {it} on the {z}",
        "the {x} in the {y} should go on the {z}",
        "{x}: {y} to {z}",
        "{x} out of {y} onto {z}",
        "remove the {x} from the {y} and leave {it} on the {z}",
        "the {x} {is} in the {y}; move {it} to the {z}",
        "pull the {x} out of the {y} and put {it} on the {z}",
        "relocate the {x} from the {y} to the {z}[|, please]",
        "please get the {x} from the {y} and put {it} onto the {z}",
        "grab the {x} from inside the {y} and set {it} down on the {z}",
        "i'd like the {x} moved from the {y} to the {z}",
        "fetch the {x} from the {y} and place {it} on the {z}",
        "move the {x} out of the {y} and onto the {z}",
        "go to the {y}, get the {x}, and put {it} on the {z}",
        "take the {x} from the {y} and carry {it} to the {z}",
        "i need the {x} from the {y} on the {z}",
    ), (
        "would you mind moving the {x} from the {y} over to the {z}?",
        "the {x} doesn't belong in the {y}; rest {it} on the {z}",
        "dig the {x} out of the {y} and park {it} on the {z}",
        "in the {y} you'll find the {x}; lay {it} on the {z}",
        "shift the {x} out of the {y} onto the {z}",
    )),
    16: ((
        "[|please ]take the {x} from [me|my hand], pour {it} into the {z}, then [put|set] {it} on the {y}",
        "[could|can|would] you take the {x} from me, empty {it} into the {z}, and leave {it} on the {y}?",
        "here's the {x}: pour {it} in the {z}, then put {it} on the {y}",
        "i'm holding the {x}; pour {it} into the {z} and set {it} down on the {y}",
        "grab the {x} from me, empty {it} into the {z}, and place {it} on the {y}",
        "{x} from me: pour into {z}, then place on {y}",
        "take {x} from human, pour in {z}, place on {y}",
        "i'll hand you the {x}; pour {it} into the {z} and then put {it} on the {y}",
        "take the {x} from the [person|human|user], pour {it} into the {z}, and put {it} on the {y}",
        "here, empty {this} {x} into the {z} and leave {it} on the {y}",
        "take my {x}, pour {it} into the {z}, then set {it} on the {y}",
        "i'm giving you the {x}: empty {it} in the {z} and put {it} on the {y}",
        "pour the {x} i'm handing you into the {z}, then place {it} on the {y}",
        "take {this} {x} from me, dump {it} into the {z}, and put {it} on the {y}",
        "get the {x} from me, pour {it} into the {z}, then leave {it} on the {y}",
        "accept the {x} from me, pour {it} out into the {z}, and set {it} on the {y}",
        "i have the {x}; pour {it} in the {z} and put {it} on the {y} afterwards",
        "take the {x} i'm holding, empty {it} into the {z}, then place {it} on the {y}",
        "pour the {x} from my hand into the {z} and then set {it} on the {y}",
        "i'm done with the {x}: pour {it} into the {z} and leave {it} on the {y}",
    ), (
        "would you mind taking the {x} from me, pouring {it} into the {z}, and putting {it} on the {y}?",
        "when i pass you the {x}, empty {it} into the {z} and park {it} on the {y}",
        "relieve me of the {x}, tip {it} out into the {z}, then rest {it} on the {y}",
        "receive the {x} from me, fill the {z} with {it}, and leave {it} on the {y}",
        "the {x} in my hand should be poured into the {z} and then set on the {y}",
    )),
})  # fmt: skip

# Put-away phrasings by where X comes from (None: not said): (train, held out).
_PUT_AWAY_TEXTS: Mapping[Kind | None, tuple[tuple[str, ...], tuple[str, ...]]] = MappingProxyType({
    None: ((
        "[|please ]put away the {x}",
        "put the {x} away[|, please]",
        "[could|can|would] you put the {x} away?",
        "put the {x} back in {its} place",
        "return the {x} to where {it} belong{s}",
        "tidy away the {x}",
        "{x}: put away",
    ), (
        "would you mind putting the {x} away?",
        "the {x} need{s} putting away",
    )),
    Kind.SURFACE: ((
        "put away the {x} that's on the {y}",
        "take the {x} from the {y} and put {it} away",
        "clear the {x} off the {y} and put {it} back in {its} place",
    ), (
        "the {x} on the {y} need{s} putting away",
    )),
    Kind.ARTICULATED: ((
        "take the {x} out of the {y} and put {it} away",
        "get the {x} from the {y} and put {it} back in {its} place",
        "[could|can] you put away the {x} in the {y}?",
    ), (
        "the {x} in the {y} need{s} putting away",
    )),
    Kind.HUMAN: ((
        "take the {x} from me and put {it} away",
        "here's the {x}, put {it} away[|, please]",
        "[could|can] you put {this} {x} away for me?",
        "i'm done with the {x}; put {it} back in {its} place",
    ), (
        "would you mind putting away the {x} i'm holding?",
    )),
})  # fmt: skip


def _build() -> tuple[Template, ...]:
    templates: list[Template] = []
    for family_id, (train, held_out) in _FAMILY_TEXTS.items():
        for number, text in enumerate((*train, *held_out), start=1):
            templates.append(
                Template(f"f{family_id:02d}-t{number:02d}", family_id, text, number > len(train))
            )
    for (source, _home), family_id in PUT_AWAY_FAMILY.items():
        train, held_out = _PUT_AWAY_TEXTS[source]
        offset = sum(1 for template in templates if template.family == family_id and template.put_away)
        for number, text in enumerate((*train, *held_out), start=offset + 1):
            templates.append(
                Template(
                    f"f{family_id:02d}-pa{number:02d}", family_id, text, number - offset > len(train), True
                )
            )
    return tuple(templates)


TEMPLATES: tuple[Template, ...] = _build()
"""Every template, family by family."""


def templates_for(family_id: int) -> tuple[Template, ...]:
    """The templates of one family (put-away ones included), in id order."""
    return tuple(template for template in TEMPLATES if template.family == family_id)
