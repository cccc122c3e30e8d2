"""The input gate: reject what is not a household instruction instead of inventing a plan for it.

Checks, in order (each failure raises a ``PlannerInputError`` saying what was wrong):

1. text, not empty, at most ``max_chars`` characters (after normalization);
2. it names at least one movable object of the vocabulary (every task family
   moves an object X, and every phrasing of every family names it);
3. it is not a question about something ("what is an apple", "is the cup of
   coffee hot?"): it does not open with a question word or a copula. Requests
   phrased as questions open with "can/could/would you" and pass;
4. its all-MiniLM-L6-v2 embedding is at least ``threshold`` cosine-similar to
   its nearest train instruction in the retrieval index.

How the threshold was chosen (``calibrate``): on hand-written calibration
sentences that are *not* from the dataset (never the test or unseen splits):
household commands in wordings the templates do not use, and non-household
text (questions, chit-chat, gibberish, other chores). The threshold is the
lowest positive score minus a margin of 0.05, so every calibration command
passes, and ``agent planner calibrate-gate`` prints how many negatives it
rejects. Negatives that name a known object ("is the cup of coffee hot?") can
score like commands; check 2 already rejects most others, and the output check
(a plan may only name what the instruction mentions) catches invented nouns.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.grounding import Lexicon, normalize_instruction

# Calibration sentences: written for the gate, phrased unlike the dataset templates.
CALIBRATION_COMMANDS: tuple[str, ...] = (
    "put away the bottle",
    "bring me a cup of coffee",
    "wipe the table with a sponge, would you",
    "grab my keys out of the drawer",
    "toss the toy into the bottom drawer",
    "give the book back to me",
    "pour the cup of coffee down the sink",
    "fetch the phone",
    "i want an apple",
    "the remote goes on the coffee table",
    "stick the milk carton in the fridge",
    "hey robot, take the mug to the kitchen counter",
    "the towel belongs on the shelf",
    "park the plate on the desk",
    "i'm thirsty, get me the water bottle from the fridge",
    "move my phone to the nightstand",
    "could the spoon go into the drawer",
    "the banana should be on the kitchen counter",
    "store the bowl in the cabinet",
    "hand the lemon to me",
    "tidy up: the book goes back on the shelf",
    "empty the glass of water into the pot",
    "clean the desk using the brush",
    "take the cup from me",
    "put my keys away",
)  # fmt: skip
CALIBRATION_OTHER: tuple[str, ...] = (
    "asdf", "what is 2+2", "hello", "tell me a joke", "what's the weather like today?", "qwertyuiop",
    "how tall is mount everest", "write a poem about the sea", "1234567",
    "the quick brown fox jumps over the lazy dog", "who won the world cup", "translate hello into french",
    "sing a song", "turn on the lights", "what time is it", "how do i bake bread", "call my mother",
    "play some music", "set an alarm for seven", "order a pizza", "what is the capital of france",
    "lorem ipsum dolor sit amet", "good morning", "thank you", "explain quantum physics",
    "is the cup of coffee hot?", "what color is the table", "how many books do i have",
    "what is an apple", "i like bananas",
)  # fmt: skip

CALIBRATION_MARGIN = 0.05
DEFAULT_THRESHOLD = 0.51
"""Set by ``calibrate`` on the calibration sentences above against the default 4000-case index
(lowest command 0.566 - 0.05 = 0.516, rounded down); see BENCHMARKS.md, "Planner"."""

# Openings of questions about things; "when" is left out ("when you get a chance, ...").
QUESTION_OPENINGS = frozenset({
    "what", "what's", "who", "who's", "whom", "whose", "which", "where", "where's", "why", "how", "how's",
    "is", "are", "was", "were", "does", "did",
})  # fmt: skip


def is_question(text: str) -> bool:
    """Whether a normalized instruction asks about something instead of asking for something."""
    words = text.split()
    return bool(words) and words[0].strip(",.!?") in QUESTION_OPENINGS


class PlannerInputError(ValueError):
    """The instruction cannot be planned; the message says why and what is accepted."""


class NotHouseholdError(PlannerInputError):
    """The text is not a household instruction the robot's skills can carry out."""


@dataclass(frozen=True)
class GateConfig:
    """Limits of the input gate.

    Attributes:
        threshold: minimum cosine similarity to the nearest indexed train
            instruction; None switches the similarity check off.
        max_chars: longest accepted instruction (household commands are short;
            the longest dataset instruction is about 150 characters).
    """

    threshold: float | None = DEFAULT_THRESHOLD
    max_chars: int = 300

    def __post_init__(self) -> None:
        if self.threshold is not None and not -1.0 <= self.threshold <= 1.0:
            raise ValueError(f"threshold is a cosine similarity in [-1, 1], got {self.threshold}")
        if self.max_chars < 1:
            raise ValueError(f"max_chars must be positive, got {self.max_chars}")


@dataclass(frozen=True)
class Calibration:
    """Gate scores of the calibration sentences and the threshold they give."""

    command_scores: tuple[float, ...]
    other_scores: tuple[float, ...]
    threshold: float

    @property
    def other_rejected(self) -> float:
        return float(np.mean([s < self.threshold for s in self.other_scores]))

    def lines(self) -> list[str]:
        commands, others = sorted(self.command_scores), sorted(self.other_scores)
        return [
            f"commands ({len(commands)}): min {commands[0]:.3f}  median {np.median(commands):.3f}",
            f"other text ({len(others)}): median {np.median(others):.3f}  max {others[-1]:.3f}",
            f"threshold = min command - {CALIBRATION_MARGIN} = {self.threshold:.3f}; "
            f"similarity alone rejects {self.other_rejected:.0%} of the other text",
        ]


def calibrate(command_scores: Sequence[float], other_scores: Sequence[float]) -> Calibration:
    """The threshold rule: accept every calibration command, with a margin."""
    if not command_scores or not other_scores:
        raise ValueError("calibration needs scores for commands and for other text")
    threshold = min(command_scores) - CALIBRATION_MARGIN
    return Calibration(tuple(command_scores), tuple(other_scores), threshold)


def screen(instruction: object, lexicon: Lexicon, config: GateConfig) -> tuple[str, tuple[str, ...]]:
    """Checks 1-3, which need no model: (normalized text, nouns it mentions), or PlannerInputError."""
    if not isinstance(instruction, str):
        raise PlannerInputError(f"an instruction must be text, got {type(instruction).__name__}")
    text = normalize_instruction(instruction)
    if not text:
        raise PlannerInputError('the instruction is empty; say what to do, e.g. "put away the bottle"')
    if len(text) > config.max_chars:
        raise PlannerInputError(
            f"the instruction is {len(text)} characters long; at most {config.max_chars} are accepted"
        )
    shown = repr(text[:60] + ("..." if len(text) > 60 else ""))
    nouns = lexicon.nouns(text)
    if not lexicon.objects(nouns):
        raise NotHouseholdError(
            f"{shown} names no object the robot can move, so it is not a household task it can plan; "
            'name one, e.g. "bring me the mug from the table"'
        )
    if is_question(text):
        raise NotHouseholdError(
            f'{shown} is a question, not a task; say what to do, e.g. "put the apple in the fridge"'
        )
    return text, nouns


def check_similarity(text: str, similarity: float, config: GateConfig) -> None:
    """Check 4: raise NotHouseholdError when ``similarity`` to the nearest train instruction is too low."""
    if config.threshold is not None and similarity < config.threshold:
        raise NotHouseholdError(
            f"{text[:60]!r} does not read like a household instruction (similarity {similarity:.2f} to the "
            f"nearest known instruction, {config.threshold:.2f} needed); ask the robot to move, fetch, hand "
            "over, pour, wipe or put away an object"
        )
