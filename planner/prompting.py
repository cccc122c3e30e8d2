"""Prompts as token ids: the templates in ``prompts/`` plus skill code spelled by the codec.

Both modes use one case format (``prompts/case.txt``): the instruction, the homes
of the objects it mentions, and ``Skill code:``; the plan follows. The LoRA
model sees exactly one case; the in-context prompt is ``prompts/icl_header.txt``
followed by solved example cases and then the query case.

Plans inside prompts are spelled with ``SkillCodec.encode_plan``, the same
tokens the decoder emits, so an example teaches the model the very token
sequences it will be allowed to write.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.decoding import SkillCodec
from planner.grammar import Plan
from planner.grounding import Lexicon, homes

PROMPTS_DIR = Path(__file__).resolve().parent.parent / "prompts"
CASE_FILE = "case.txt"
HEADER_FILE = "icl_header.txt"
NO_HOMES = "none"


@dataclass(frozen=True)
class PromptTemplates:
    """The plain-text templates; ``case`` has the fields ``{instruction}`` and ``{homes}``."""

    case: str
    header: str

    def __post_init__(self) -> None:
        for field in ("{instruction}", "{homes}"):
            if field not in self.case:
                raise ValueError(f"the case template must contain {field}")
        if not self.case.endswith("\n"):
            raise ValueError("the case template must end with a newline (the plan starts on the next line)")

    @classmethod
    def load(cls, folder: Path = PROMPTS_DIR) -> PromptTemplates:
        try:
            return cls((folder / CASE_FILE).read_text(encoding="utf-8"), (folder / HEADER_FILE).read_text("utf-8"))
        except FileNotFoundError as err:
            raise FileNotFoundError(f"prompt template missing: {err.filename}") from None


class PromptBuilder:
    """Renders cases and assembles prompt token ids for one tokenizer."""

    def __init__(self, tokenizer: Any, codec: SkillCodec, lexicon: Lexicon, templates: PromptTemplates) -> None:
        self.tokenizer = tokenizer
        self.codec = codec
        self.lexicon = lexicon
        self.templates = templates

    def case_text(self, instruction: str) -> str:
        """The case block for a normalized instruction (homes found by the lexicon)."""
        found = homes(self.lexicon.objects(self.lexicon.nouns(instruction)))
        listed = "; ".join(f"{obj}: {home}" for obj, home in found) or NO_HOMES
        return self.templates.case.format(instruction=instruction, homes=listed)

    def _ids(self, text: str, first: bool) -> list[int]:
        return list(self.tokenizer(text, add_special_tokens=first)["input_ids"])

    def query(self, instruction: str) -> list[int]:
        """The fine-tuned model's prompt: one case, waiting for its plan."""
        return self._ids(self.case_text(instruction), first=True)

    def training_pair(self, instruction: str, plan: Plan) -> tuple[list[int], list[int]]:
        """(prompt ids, plan ids) for one training case."""
        return self.query(instruction), self.codec.encode_plan(plan)

    def in_context(self, examples: Sequence[tuple[str, Plan]], instruction: str) -> list[int]:
        """Header, solved examples (instruction, plan), then the query case."""
        ids = self._ids(self.templates.header, first=True)
        for text, plan in examples:
            ids += self._ids(self.case_text(text), first=False)
            ids += self.codec.encode_plan(plan)
        ids += self._ids(self.case_text(instruction), first=False)
        return ids
