"""Retrieval by an instruction's structure: its nouns replaced by their roles, so that the nearest
train cases share the plan's shape rather than its objects."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from planner.grounding import Lexicon
from planner.retrieval import INSTRUCTION_VIEW, STRUCTURE_VIEW, ExampleIndex, structure_of
from tests.test_planner_llm import _cases

torch.set_num_threads(1)


@pytest.mark.parametrize(("text", "structure"), [
    ("put the kiwi in the fridge", "put the thing in the cabinet"),
    ("pour the cup of coffee into the bowl", "pour the cup of water into the thing"),
    ("wipe the kitchen counter with the sponge", "wipe the table with the sponge"),
    ("bring me the mugs from the couch", "bring me the thing from the table"),
    ("open the top drawer", "open the cabinet"),
    ("go to sleep", "go to sleep"),
])  # fmt: skip
def test_structure_replaces_each_noun_by_its_role(text: str, structure: str) -> None:
    assert structure_of(text, Lexicon()) == structure


def test_structure_view_embeds_queries_as_it_embeds_cases() -> None:
    records = _cases()["train"][:6]
    index = ExampleIndex.build(records, view=STRUCTURE_VIEW)
    query = records[0].instruction
    # A case's own instruction, embedded as a query, is nearest to itself (similarity 1).
    nearest = index.nearest(index.embed(query), 1)[0]
    assert nearest.record == records[0] and nearest.similarity == pytest.approx(1.0, abs=1e-4)
    assert index.viewed(query) == structure_of(query, Lexicon()) != query


def test_unknown_views_are_refused() -> None:
    with pytest.raises(ValueError, match="view must be one of"):
        ExampleIndex(_cases()["train"][:1], np.zeros((1, 4)), embedder=None, view="nouns")  # type: ignore[arg-type]


def test_nearest_by_structure_shares_the_task_family_far_more_often() -> None:
    """Over the 48 cases of the three held-out splits, the nearest of 88 train cases: as written it
    is of the query's family for 10% of them (it shares objects), by structure for 65%."""
    cases = _cases()
    plain = ExampleIndex.build(cases["train"][::2], view=INSTRUCTION_VIEW)
    structure = ExampleIndex.build(cases["train"][::2], plain.embedder, STRUCTURE_VIEW)
    queries = cases["test"] + cases["unseen-phrasing"] + cases["unseen-objects"]

    def same_family(index: ExampleIndex) -> float:
        return float(np.mean([index.nearest(index.embed(q.instruction), 1)[0].record.family == q.family
                              for q in queries]))  # fmt: skip

    by_text, by_structure = same_family(plain), same_family(structure)
    assert by_structure >= 0.5
    assert by_structure >= by_text + 0.3


def test_the_benchmark_command_offers_every_example_source() -> None:
    from agent.commands.bench import EXAMPLE_CHOICES
    from planner.llm_planner import EXAMPLE_SOURCES

    assert EXAMPLE_CHOICES == EXAMPLE_SOURCES
