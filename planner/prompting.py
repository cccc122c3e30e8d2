"""Prompts as token ids: the templates in ``prompts/`` plus skill code spelled by the codec.

Both modes use one case format (``prompts/case.txt``): the instruction, the homes
of the objects it mentions, and ``Skill code:``; the plan follows. The LoRA
model sees exactly one case; the in-context prompt is ``prompts/icl_header.txt`` (its
``{verbs}`` written from the verb table, `planner.verbs`) followed by solved example cases
and then the query case. A replan after a
failure is a *recovery case* (``prompts/recovery.txt``, `planner.recovery`): the
same lines plus what was done, what is held and open, and what failed and how;
the calls still to do follow.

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
from planner.recovery import Recovery
from planner.verbs import prompt_verb_list

PROMPTS_DIR = Path(__file__).resolve().parent.parent / "prompts"
CASE_FILE = "case.txt"
HEADER_FILE = "icl_header.txt"
RECOVERY_FILE = "recovery.txt"
NO_HOMES = "none"
NOTHING = "nothing"
RECOVERY_FIELDS = ("{instruction}", "{homes}", "{done}", "{held}", "{opened}", "{failed}")
VERBS_FIELD = "{verbs}"


@dataclass(frozen=True)
class PromptTemplates:
    """The plain-text templates; ``case`` has the fields ``{instruction}`` and ``{homes}``,
    ``recovery`` those of ``RECOVERY_FIELDS``."""

    case: str
    header: str
    recovery: str

    def __post_init__(self) -> None:
        checks = (("case", self.case, RECOVERY_FIELDS[:2]), ("recovery", self.recovery, RECOVERY_FIELDS))
        for name, text, fields in checks:
            for field in fields:
                if field not in text:
                    raise ValueError(f"the {name} template must contain {field}")
            if not text.endswith("\n"):
                raise ValueError(f"the {name} template must end with a newline (the plan starts on the next line)")

    @classmethod
    def load(cls, folder: Path = PROMPTS_DIR) -> PromptTemplates:
        """The templates in ``folder``, the header's ``{verbs}`` filled in (`render_header`)."""
        try:
            case, header, recovery = ((folder / name).read_text(encoding="utf-8")
                                      for name in (CASE_FILE, HEADER_FILE, RECOVERY_FILE))
        except FileNotFoundError as err:
            raise FileNotFoundError(f"prompt template missing: {err.filename}") from None
        return cls(case, render_header(header), recovery)


def render_header(template: str) -> str:
    """The in-context header with its verb list (``{verbs}``) written from the verb table
    (`planner.verbs.prompt_verb_list`), so the prompt names every verb the grammar accepts."""
    if VERBS_FIELD not in template:
        raise ValueError(f"the header template must contain {VERBS_FIELD}")
    return template.replace(VERBS_FIELD, prompt_verb_list())


class PromptBuilder:
    """Renders cases and assembles prompt token ids for one tokenizer."""

    def __init__(self, tokenizer: Any, codec: SkillCodec, lexicon: Lexicon, templates: PromptTemplates) -> None:
        self.tokenizer = tokenizer
        self.codec = codec
        self.lexicon = lexicon
        self.templates = templates

    def _homes(self, instruction: str) -> str:
        found = homes(self.lexicon.objects(self.lexicon.nouns(instruction)))
        return "; ".join(f"{obj}: {home}" for obj, home in found) or NO_HOMES

    def case_text(self, instruction: str) -> str:
        """The case block for a normalized instruction (homes found by the lexicon)."""
        return self.templates.case.format(instruction=instruction, homes=self._homes(instruction))

    def recovery_text(self, instruction: str, recovery: Recovery) -> str:
        """The recovery case block: the case's lines, then the state and the failure."""
        return self.templates.recovery.format(
            instruction=instruction, homes=self._homes(instruction),
            done=" ".join(map(str, recovery.done)) or NOTHING, held=recovery.held or NOTHING,
            opened=", ".join(recovery.opened) or NOTHING, failed=f"{recovery.failed}: {recovery.kind}",
        )  # fmt: skip

    def recovery_query(self, instruction: str, recovery: Recovery) -> list[int]:
        """The fine-tuned model's prompt for a replan: one recovery case, waiting for the calls left."""
        return self._ids(self.recovery_text(instruction, recovery), first=True)

    def _ids(self, text: str, first: bool) -> list[int]:
        return list(self.tokenizer(text, add_special_tokens=first)["input_ids"])

    def query(self, instruction: str) -> list[int]:
        """The fine-tuned model's prompt: one case, waiting for its plan."""
        return self._ids(self.case_text(instruction), first=True)

    def in_context(self, examples: Sequence[tuple[str, Plan]], instruction: str) -> list[int]:
        """Header, solved examples (instruction, plan), then the query case."""
        ids = self._ids(self.templates.header, first=True)
        for text, plan in examples:
            ids += self._ids(self.case_text(text), first=False)
            ids += self.codec.encode_plan(plan)
        ids += self._ids(self.case_text(instruction), first=False)
        return ids
