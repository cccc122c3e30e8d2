"""The real planner: SmolLM2-135M-Instruct with the shipped LoRA adapter (``-m slow``).

First use converts the GGUF model, generates the dataset and embeds the
retrieval index into the cache (about a minute); later runs take seconds.
"""

from __future__ import annotations

import statistics

import pytest
import torch

from planner.benchmark import choose_cases
from planner.cache import split_cases
from planner.families import put_away_plan
from planner.gate import NotHouseholdError
from planner.grammar import plan_from_lines
from planner.llm_planner import Planner, PlannerConfig

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def planner() -> Planner:
    torch.set_num_threads(1)
    return Planner(PlannerConfig(mode="lora"))


def test_put_away_the_bottle(planner: Planner) -> None:
    assert planner.plan("put away the bottle") == put_away_plan("bottle")
    assert planner.plan("Put away the bottle.") == put_away_plan("bottle")


@pytest.mark.parametrize("text", ["asdf", "what is 2+2", ""])
def test_refuses_non_household_text(planner: Planner, text: str) -> None:
    with pytest.raises(ValueError):
        planner.plan(text)
    if text:
        with pytest.raises(NotHouseholdError):
            planner.plan(text)


def test_plans_test_split_cases_fast_and_right(planner: Planner) -> None:
    cases = choose_cases(split_cases("test"), 32, seed=11)
    correct, seconds = 0, []
    for case in cases:
        result = planner.plan_with_details(case.instruction)
        seconds.append(result.seconds)
        correct += result.plan == plan_from_lines(case.plan)
    assert correct >= 30
    assert statistics.median(seconds) < 1.5


def test_icl_mode_plans_a_simple_instruction() -> None:
    planner = Planner(PlannerConfig(mode="icl"))
    plan = planner.plan("move the mug from the table to the desk")
    assert len(plan) >= 1
