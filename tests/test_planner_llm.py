"""The LLM planner end to end on a tiny from-scratch LLaMA: codec, decoding, gate, LoRA training, benchmark.

The tiny model (2 layers, 64 wide) and its byte-level BPE tokenizer are built in
a temporary folder, so the LoRA path (train, resume, save, merge, bf16 cast,
constrained and drafted decoding) runs in seconds without the real SmolLM2 weights. The
real model is exercised in tests/test_planner_llm_slow.py (``-m slow``).
"""

from __future__ import annotations

import argparse
import json
import random
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from safetensors.torch import load_file

from agent.cli import main as cli_main
from planner.benchmark import (
    CaseFileError,
    PlannerBenchConfig,
    choose_cases,
    load_case_file,
    recovery_of,
    run_planner_benchmark,
)
from planner.cache import CaseRecord
from planner.dataset import DatasetConfig, generate
from planner.decoding import END, SkillCodec, decode_plan
from planner.families import put_away_plan
from planner.gate import (
    CALIBRATION_COMMANDS,
    GateConfig,
    NotHouseholdError,
    PlannerInputError,
    calibrate,
    is_question,
    screen,
)
from planner.grammar import parse_plan, plan_from_lines, plan_problems
from planner.grounding import Grounding, Lexicon, normalize_instruction, ungrounded
from planner.llm import ADAPTER_WEIGHTS, PLANNER_FILE, ModelSetupError, merge_adapter, resolve_precision
from planner.llm_planner import Planner, PlannerConfig
from planner.lora import SHIPPED_ADAPTER, LoraTrainConfig, TrainingData, train_lora
from planner.lora_recipe import chained, train_recipe
from planner.prompting import PromptBuilder, PromptTemplates
from planner.recovery import GRASP_LOST, GRASP_MISSED, RECOVERY_MAX_CALLS, continuation, recovery_case
from planner.retrieval import ExampleIndex
from planner.scheduling import hands_free

torch.set_num_threads(1)


def _cases(limit: int = 12) -> dict[str, list[CaseRecord]]:
    out: dict[str, list[CaseRecord]] = {}
    for result in generate(DatasetConfig(seed=3, limit=limit)):
        for split, samples in result.samples.items():
            out.setdefault(split, []).extend(
                CaseRecord(s.instruction, s.plan, s.family, s.template) for s in samples
            )
    return out


@pytest.fixture(scope="module")
def cases() -> dict[str, list[CaseRecord]]:
    return _cases()


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory, cases: dict[str, list[CaseRecord]]) -> Path:
    """A 2-layer LlamaForCausalLM with a byte-level BPE tokenizer trained on the dataset's text."""
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import LlamaConfig, LlamaForCausalLM, PreTrainedTokenizerFast

    folder = tmp_path_factory.mktemp("tiny-llama")
    texts = [c.instruction for c in cases["train"]] + ["\n".join(c.plan) for c in cases["train"]]
    texts += [PromptTemplates.load().header, PromptTemplates.load().case]
    bpe = Tokenizer(models.BPE())
    bpe.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    bpe.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(vocab_size=400, special_tokens=["<pad>", "<eos>"],
                                  initial_alphabet=pre_tokenizers.ByteLevel.alphabet())  # fmt: skip
    bpe.train_from_iterator(texts, trainer)
    tokenizer = PreTrainedTokenizerFast(tokenizer_object=bpe, pad_token="<pad>", eos_token="<eos>")
    tokenizer.save_pretrained(folder)
    torch.manual_seed(0)
    config = LlamaConfig(vocab_size=len(tokenizer), hidden_size=64, intermediate_size=128, num_hidden_layers=2,
                         num_attention_heads=4, num_key_value_heads=2, max_position_embeddings=2048,
                         tie_word_embeddings=True, pad_token_id=0, eos_token_id=1, bos_token_id=1)  # fmt: skip
    LlamaForCausalLM(config).save_pretrained(folder)
    return folder


@pytest.fixture(scope="module")
def tokenizer(tiny_model: Path):
    from transformers import AutoTokenizer

    return AutoTokenizer.from_pretrained(tiny_model)


@pytest.fixture(scope="module")
def codec(tokenizer) -> SkillCodec:
    return SkillCodec.build(tokenizer)


def _tiny_train_config(tiny_model: Path, steps: int) -> LoraTrainConfig:
    return LoraTrainConfig(steps=steps, batch_size=4, learning_rate=5e-3, warmup_steps=1, rank=4, alpha=8,
                           save_every=2, model=str(tiny_model), bf16=False)  # fmt: skip


@pytest.fixture(scope="module")
def adapter(tmp_path_factory: pytest.TempPathFactory, tiny_model: Path, cases) -> Path:
    out = tmp_path_factory.mktemp("adapter") / "lora"
    train_lora(_tiny_train_config(tiny_model, 6), out, cases=cases["train"], progress=False, log=lambda _: None)
    return out


@pytest.fixture(scope="module")
def recovery_adapter(tmp_path_factory: pytest.TempPathFactory, tiny_model: Path, adapter: Path, cases) -> Path:
    """A second stage from ``adapter``: 2 steps, half of the cases recovery cases."""
    out = tmp_path_factory.mktemp("adapter") / "recovery"
    config = replace(_tiny_train_config(tiny_model, 2), recovery_share=0.5, init_adapter=str(adapter))
    train_lora(config, out, cases=cases["train"], progress=False, log=lambda _: None)
    return out


@pytest.fixture(scope="module")
def index(cases) -> ExampleIndex:
    return ExampleIndex.build(cases["train"][::2])


@pytest.fixture(scope="module")
def lora_planner(tiny_model: Path, adapter: Path, index: ExampleIndex) -> Planner:
    return Planner(PlannerConfig(mode="lora", model=str(tiny_model), adapter=str(adapter)), index=index,
                   log=lambda _: None)  # fmt: skip


# --- codec and constrained decoding ------------------------------------------------------------------


def test_codec_spells_every_plan_and_parses_back(codec: SkillCodec, tokenizer, cases) -> None:
    for case in cases["train"][::7]:
        plan = plan_from_lines(case.plan)
        text = tokenizer.decode(codec.encode_plan(plan))
        assert text == "\n".join(case.plan) + "\n\n"
        assert parse_plan(text) == plan


def test_decisions_are_the_branching_points_of_the_gold_path(codec: SkillCodec, cases) -> None:
    plan = plan_from_lines(cases["train"][0].plan)
    ids = codec.encode_plan(plan)
    decisions = codec.decisions(plan)
    assert 0 < len(decisions) < len(ids)
    for index, node in decisions:
        assert len(node.children) > 1 and ids[index] in node.children


class FakeLM:
    """A stand-in model over a KV-cache-like token list: its hidden state is the position.

    With ``target`` it scores the target's next token highest (an oracle);
    without, it scores each (context, token) pair pseudo-randomly but
    deterministically, so two decodings of the same prompt must agree.
    """

    def __init__(self, target: list[int] | None = None) -> None:
        self.target = target
        self.seq: list[int] = []

    def feed(self, ids, keep: int) -> torch.Tensor:
        self.seq.extend(ids)
        end = len(self.seq)
        return torch.arange(end - keep, end, dtype=torch.float).unsqueeze(1)

    def crop(self, count: int) -> None:
        del self.seq[len(self.seq) - count :]

    def score(self, hidden: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
        position = int(hidden[0])
        if self.target is not None:
            want = self.target[position + 1] if position + 1 < len(self.target) else -1
            return (allowed == want).float()
        context = tuple(self.seq[: position + 1])
        return torch.tensor([float(hash((context, int(t))) % 1000) for t in allowed])


def _decode(codec: SkillCodec, lm: FakeLM, prompt: list[int], draft=(), max_calls: int = 8):
    return decode_plan(codec, lm.feed, lm.score, prompt, max_calls, draft=draft, crop=lm.crop)


def test_an_oracle_model_decodes_the_gold_plan_with_one_forward_per_decision(codec: SkillCodec, cases) -> None:
    prompt = [5, 6, 7]
    for case in cases["test"][::5]:
        plan = plan_from_lines(case.plan)
        decoded = _decode(codec, FakeLM(prompt + codec.encode_plan(plan)), prompt)
        assert decoded.plan == plan
        assert decoded.forwards == len(codec.decisions(plan))
        assert decoded.tokens == len(codec.encode_plan(plan))


def test_a_right_draft_costs_one_forward_and_a_wrong_one_changes_nothing(codec: SkillCodec, cases) -> None:
    prompt = [5, 6, 7]
    plans = [plan_from_lines(c.plan) for c in cases["test"][:12]]
    for plan, other in zip(plans, plans[1:] + plans[:1], strict=True):
        oracle = _decode(codec, FakeLM(prompt + codec.encode_plan(plan)), prompt, draft=tuple(plan))
        assert oracle.plan == plan and oracle.forwards == 1 and oracle.accepted == oracle.drafted
        guided = _decode(codec, FakeLM(prompt + codec.encode_plan(plan)), prompt, draft=tuple(other))
        assert guided.plan == plan
        plain = _decode(codec, FakeLM(), prompt + [len(plan)])
        drafted = _decode(codec, FakeLM(), prompt + [len(plan)], draft=tuple(other))
        assert drafted.plan == plain.plan


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), max_calls=st.integers(1, 8))
def test_any_model_can_only_write_valid_skill_code(codec: SkillCodec, seed: int, max_calls: int) -> None:
    rng = torch.Generator().manual_seed(seed)
    decoded = decode_plan(codec, lambda ids, keep: torch.zeros(keep, 1),
                          lambda h, allowed: torch.rand(len(allowed), generator=rng), [1], max_calls=max_calls)
    assert 1 <= len(decoded.plan) <= max_calls
    assert parse_plan(decoded.text) == decoded.plan
    assert plan_problems(decoded.plan) == []


def test_end_is_offered_only_after_a_call(codec: SkillCodec) -> None:
    def leaves(node):
        return [node.value] if node.is_leaf else [v for child in node.children.values() for v in leaves(child)]

    assert END not in leaves(codec.call_trie(0))
    assert END in leaves(codec.call_trie(1))
    assert leaves(codec.call_trie(8)) == [END]
    place_in = leaves(codec.nouns_for[plan_from_lines(['place_in("drawer")'])[0].verb])
    assert "drawer" in place_in and "table" not in place_in


# --- grounding, prompts and the gate ----------------------------------------------------------------


def test_lexicon_finds_longest_nouns_through_aliases_and_plurals() -> None:
    lexicon = Lexicon()
    assert lexicon.nouns("put the mug on the couch") == ("mug", "sofa")
    assert lexicon.nouns("bring me the cup of coffee from the kitchen counter") == ("cup of coffee", "kitchen counter")
    assert lexicon.nouns("put the apples in the cupboard") == ("apple", "cupboard")
    assert lexicon.nouns("hand me my keys") == ("keys",)


def test_every_generated_instruction_names_its_object_and_grounds_its_plan(cases) -> None:
    lexicon = Lexicon()
    gate = GateConfig(threshold=None)
    for split, records in cases.items():
        for case in records:
            text, nouns = screen(case.instruction, lexicon, gate)
            grounding = Grounding.of(lexicon, text)
            plan = plan_from_lines(case.plan)
            assert ungrounded(plan, nouns, person=grounding.person) == [], (split, case.instruction)
            assert all(grounding.allows(call) for call in plan), (split, case.instruction)


@pytest.mark.parametrize(("text", "person"), [
    ("bring me the mug", True), ("pull the mug out of the drawer and hand it over", True),
    ("the shelf is dirty; here's the sponge, wipe it", True), ("take the cup from the person", True),
    ("i'm done with the bowl, put it in the sink", True), ("put away the bottle", False),
    ("put the hand cream on the shelf", False), ("when you get a chance, move the mug to the table", False),
])  # fmt: skip
def test_the_human_is_grounded_only_by_words_for_a_person(text: str, person: bool) -> None:
    lexicon = Lexicon()
    grounding = Grounding.of(lexicon, text)
    assert grounding.person is person
    assert ("human" in grounding.nouns) is person
    thing = lexicon.objects(lexicon.nouns(text))[0]
    take = plan_from_lines([f'take_from_human("{thing}")'])
    assert grounding.allows(take[0]) is person
    assert ungrounded(take, lexicon.nouns(text), person=person) == ([] if person else ["human"])


def test_put_away_grounds_the_home_but_nothing_else() -> None:
    grounding = Grounding.of(Lexicon(), "put away the bottle")
    assert grounding.nouns == {"bottle", "fridge"}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000))
def test_a_restricted_codec_writes_only_grounded_plans_with_the_same_tokens(codec: SkillCodec, seed: int) -> None:
    grounding = Grounding.of(Lexicon(), "move the book from the desk to the table")
    within = codec.within(grounding.nouns, grounding.verbs)
    assert set(within.noun_ids) == grounding.nouns == {"book", "desk", "table", "shelf"}  # the shelf: the book's home
    # No receptacle, pour target or person: the verbs that need one cannot start a call.
    assert {v.value for v in within.open_ids} == {"goto", "pick_up", "place_on", "wipe"}
    rng = torch.Generator().manual_seed(seed)
    decoded = decode_plan(within, lambda ids, keep: torch.zeros(keep, 1),
                          lambda h, allowed: torch.rand(len(allowed), generator=rng), [1])  # fmt: skip
    assert all(grounding.allows(call) for call in decoded.plan)
    assert within.encode_plan(decoded.plan) == codec.encode_plan(decoded.plan)


@pytest.mark.parametrize("text", ["", "   ", "asdf", "what is 2+2", "is the cup of coffee hot?", "x" * 400, None, 3])
def test_the_gate_refuses_what_cannot_be_planned(text) -> None:
    with pytest.raises(PlannerInputError):
        screen(text, Lexicon(), GateConfig())


def test_questions_and_polite_requests_are_told_apart() -> None:
    assert is_question("what is an apple") and is_question("is the mug clean?")
    assert not is_question("could you put the mug on the table?")
    assert not is_question("when you get a chance, wipe the table with the sponge")


def test_calibration_accepts_every_command_with_a_margin() -> None:
    result = calibrate([0.6, 0.7, 0.9], [0.2, 0.3])
    assert result.threshold == pytest.approx(0.55) and result.other_rejected == 1.0
    for text in CALIBRATION_COMMANDS:
        screen(text, Lexicon(), GateConfig(threshold=None))


def test_prompts_state_homes_and_hold_the_examples(tokenizer, codec: SkillCodec) -> None:
    builder = PromptBuilder(tokenizer, codec, Lexicon(), PromptTemplates.load())
    assert "Homes: bottle: fridge" in builder.case_text("put away the bottle")
    assert "Homes: none" in builder.case_text("wipe the table")
    example = plan_from_lines(['goto("mug")', 'pick_up("mug")', 'goto("table")', 'place_on("table")'])
    text = tokenizer.decode(builder.in_context([("put the mug on the table", example)], "put away the bottle"))
    assert text.index("put the mug on the table") < text.index('place_on("table")') < text.index("put away the bottle")
    assert text.endswith("Skill code:\n")


def test_a_recovery_prompt_states_what_was_done_held_open_and_what_failed(tokenizer, codec: SkillCodec) -> None:
    builder = PromptBuilder(tokenizer, codec, Lexicon(), PromptTemplates.load())
    run = hands_free(put_away_plan("bottle"))
    recovery, _ = continuation(run, 5, GRASP_LOST)
    assert builder.recovery_text("put away the bottle", recovery) == (
        "Instruction: put away the bottle\nHomes: bottle: fridge\n"
        'Done: goto("fridge") open_object("fridge") goto("bottle") pick_up("bottle") goto("fridge")\n'
        'Holding: nothing\nOpen: fridge\nFailed: place_in("fridge"): grasp lost\nSkill code:\n')


def test_recovery_training_cases_put_the_loss_on_the_answer(tokenizer, codec: SkillCodec, cases) -> None:
    builder = PromptBuilder(tokenizer, codec, Lexicon(), PromptTemplates.load())
    data = TrainingData(cases["train"], builder, 8, recovery_share=1.0)
    case = cases["train"][0]
    example = data.encode_recovery(case, random.Random(3))
    recovery, answer = recovery_case(hands_free(plan_from_lines(case.plan)), random.Random(3))
    assert list(example.ids[:example.prompt_len]) == builder.recovery_query(normalize_instruction(case.instruction),
                                                                            recovery)
    assert list(example.ids[example.prompt_len:]) == codec.encode_plan(answer)
    assert all(position >= example.prompt_len - 1 for position, _, _ in example.decisions)
    plain = TrainingData(cases["train"], builder, 8)
    assert plain.batch(0, 5, 4) == plain.batch(0, 5, 4)
    assert {e.prompt_len for e in data.batch(0, 5, 4)} != {e.prompt_len for e in plain.batch(0, 5, 4)}


# --- LoRA training ---------------------------------------------------------------------------------


def test_training_writes_a_small_fp16_adapter_with_its_settings(adapter: Path) -> None:
    meta = json.loads((adapter / PLANNER_FILE).read_text())
    assert meta["steps_done"] == 6 and meta["fingerprint"]["num_hidden_layers"] == 2
    weights = load_file(str(adapter / ADAPTER_WEIGHTS))
    assert weights and all(t.dtype == torch.float16 for t in weights.values())
    assert not (adapter / "checkpoint").exists()
    losses = [json.loads(line)["loss"] for line in (adapter / "train_log.jsonl").read_text().splitlines()]
    assert len(losses) == 6 and all(loss == loss for loss in losses)


def test_an_interrupted_run_resumes_to_the_same_adapter(tmp_path: Path, tiny_model: Path, adapter: Path, cases):
    out = tmp_path / "resumed"
    config = _tiny_train_config(tiny_model, 6)

    def stop(step: int, _loss: float) -> None:
        if step == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_lora(config, out, cases=cases["train"], progress=False, on_step=stop, log=lambda _: None)
    assert (out / "checkpoint" / "state.json").is_file()
    result = train_lora(config, out, cases=cases["train"], progress=False, log=lambda _: None)
    assert result.resumed_from == 3 and result.steps == 6
    straight, resumed = load_file(str(adapter / ADAPTER_WEIGHTS)), load_file(str(out / ADAPTER_WEIGHTS))
    for name, tensor in straight.items():
        torch.testing.assert_close(resumed[name], tensor, atol=2e-3, rtol=0)
    again = train_lora(config, out, cases=cases["train"], progress=False, log=lambda _: None)
    assert again.steps == 6


def test_a_second_stage_starts_from_the_first_and_records_both(tmp_path: Path, tiny_model: Path, adapter: Path,
                                                                cases) -> None:
    out = tmp_path / "stage2"
    still = replace(_tiny_train_config(tiny_model, 1), learning_rate=1e-9, recovery_share=0.5,
                    init_adapter=str(adapter))
    train_lora(still, out, cases=cases["train"], progress=False, log=lambda _: None)
    first, second = load_file(str(adapter / ADAPTER_WEIGHTS)), load_file(str(out / ADAPTER_WEIGHTS))
    assert first.keys() == second.keys()
    for name, tensor in first.items():
        torch.testing.assert_close(second[name], tensor, atol=1e-3, rtol=0)
    meta = json.loads((out / PLANNER_FILE).read_text())
    assert meta["recovery"] and meta["init"]["steps_done"] == 6 and meta["train"]["init_adapter"] == str(adapter)
    assert not json.loads((adapter / PLANNER_FILE).read_text())["recovery"]
    wide = replace(_tiny_train_config(tiny_model, 1), rank=8, alpha=16, init_adapter=str(adapter))
    with pytest.raises(ModelSetupError, match="rank 4"):
        train_lora(wide, tmp_path / "wide", cases=cases["train"], progress=False, log=lambda _: None)


def _tiny_recipe(tiny_model: Path) -> list[LoraTrainConfig]:
    """The recovery_adapter fixture's two stages (6 steps, then 2 with half recovery cases) as a recipe."""
    return [_tiny_train_config(tiny_model, 6), replace(_tiny_train_config(tiny_model, 2), recovery_share=0.5)]


def test_a_recipe_trains_its_stages_in_one_run_as_separate_runs_do(tmp_path: Path, tiny_model: Path,
                                                                     recovery_adapter: Path, cases) -> None:
    out = tmp_path / "recipe"
    result = train_recipe(_tiny_recipe(tiny_model), out, cases=cases["train"], progress=False, log=lambda _: None)
    assert [stage.steps for stage in result.stages] == [6, 2] and result.out == out
    separate, together = load_file(str(recovery_adapter / ADAPTER_WEIGHTS)), load_file(str(out / ADAPTER_WEIGHTS))
    assert separate.keys() == together.keys()
    for name, tensor in separate.items():
        torch.testing.assert_close(together[name], tensor, atol=2e-3, rtol=0)
    assert not (out / "stage1").exists() and not (out / "checkpoint").exists()
    assert len((out / "train_log_stage1.jsonl").read_text().splitlines()) == 6
    assert len((out / "train_log.jsonl").read_text().splitlines()) == 2
    meta = json.loads((out / PLANNER_FILE).read_text())
    assert meta["init"]["steps_done"] == 6 and meta["train"]["init_adapter"] == str(out / "stage1")
    again = train_recipe(_tiny_recipe(tiny_model), out, cases=cases["train"], progress=False, log=lambda _: None)
    assert [(stage.steps, stage.resumed_from) for stage in again.stages] == [(6, 6), (2, 2)]
    assert again.seconds == pytest.approx(meta["seconds"] + meta["init"]["seconds"])
    with pytest.raises(ModelSetupError, match="other settings"):
        train_recipe(_tiny_recipe(tiny_model)[:1], out, cases=cases["train"], progress=False, log=lambda _: None)


def test_an_interrupted_recipe_resumes_the_stage_it_was_in(tmp_path: Path, tiny_model: Path, cases) -> None:
    out, calls = tmp_path / "recipe", []

    def stop(step: int, _loss: float) -> None:
        calls.append(step)
        if len(calls) == 7:  # the second stage's first step
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_recipe(_tiny_recipe(tiny_model), out, cases=cases["train"], progress=False, on_step=stop,
                     log=lambda _: None)  # fmt: skip
    assert calls == [1, 2, 3, 4, 5, 6, 1] and (out / "stage1" / PLANNER_FILE).is_file()
    result = train_recipe(_tiny_recipe(tiny_model), out, cases=cases["train"], progress=False, log=lambda _: None)
    assert [(stage.steps, stage.resumed_from) for stage in result.stages] == [(6, 6), (2, 1)]
    assert not (out / "stage1").exists()


def test_a_recipe_starts_from_a_fresh_adapter(tiny_model: Path, adapter: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="fresh adapter"):
        train_recipe([replace(_tiny_train_config(tiny_model, 1), init_adapter=str(adapter))], tmp_path / "x")
    with pytest.raises(ValueError, match="at least one stage"):
        train_recipe([], tmp_path / "x")


def test_the_default_training_command_runs_the_shipped_adapters_recorded_stages() -> None:
    """What `agent planner train` runs without stage options is what the shipped planner.json records
    (precision aside: bf16 is chosen by the CPU)."""
    from agent.cli import build_parser
    from agent.commands.planner import training_stages

    parser = build_parser()
    stages = training_stages(parser.parse_args(["planner", "train"]))
    meta = json.loads((SHIPPED_ADAPTER / PLANNER_FILE).read_text())

    def settings(record: dict) -> dict:
        return {key: value for key, value in record.items() if key not in ("bf16", "init_adapter")}

    first, second = (settings(stage.to_dict()) for stage in chained(stages, Path("out")))
    assert len(stages) == 2 and settings(meta["train"]) == second
    assert settings(meta["init"]["train"]).items() <= first.items() and first["recovery_share"] == 0
    one = training_stages(parser.parse_args(["planner", "train", "--steps", "5", "--seed", "3"]))
    assert [(stage.steps, stage.seed, stage.recovery_share) for stage in one] == [(5, 3, 0.0)]
    seeded = training_stages(parser.parse_args(["planner", "train", "--seed", "3"]))
    assert [(stage.steps, stage.seed) for stage in seeded] == [(600, 3), (200, 3)]


def test_merging_the_adapter_matches_the_peft_model(tiny_model: Path, adapter: Path) -> None:
    from peft import PeftModel

    from planner.llm import load_model

    ids = torch.tensor([[5, 9, 17, 33, 2]])
    peft_base, _ = load_model(tiny_model)
    with torch.no_grad():
        want = PeftModel.from_pretrained(peft_base, str(adapter)).eval()(input_ids=ids).logits
        merged, _ = load_model(tiny_model)
        got = merge_adapter(merged, adapter)(input_ids=ids).logits
    torch.testing.assert_close(got, want, atol=1e-4, rtol=1e-4)


# --- the planner ------------------------------------------------------------------------------------


def test_the_lora_planner_plans_valid_skill_code_or_refuses(lora_planner: Planner, cases) -> None:
    assert lora_planner.model.precision == resolve_precision("auto")
    lexicon = Lexicon()
    for case in cases["test"][::9]:
        try:
            result = lora_planner.plan_with_details(case.instruction, family=case.family)
        except NotHouseholdError:
            continue
        assert plan_problems(result.plan) == [] and 1 <= len(result.plan) <= 8
        grounding = Grounding.of(lexicon, result.instruction)
        assert all(grounding.allows(call) for call in result.plan), case.instruction
        assert result.forwards <= result.tokens


@pytest.mark.parametrize("text", ["", "asdf", "what is 2+2", "hello there"])
def test_the_planner_refuses_non_household_text(lora_planner: Planner, text: str) -> None:
    with pytest.raises(PlannerInputError):
        lora_planner.plan(text)
    if text:
        with pytest.raises(NotHouseholdError):
            lora_planner.plan(text)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.one_of(
    st.text(max_size=80),
    st.tuples(st.sampled_from(["move the mug to the table", "PUT AWAY the bottle", "wipe the desk with a rag"]),
              st.sampled_from(["", "!!", " 🙂", "\x00", " \n\t", "?"])).map("".join),
))  # fmt: skip
def test_no_string_crashes_the_planner(lora_planner: Planner, text: str) -> None:
    try:
        plan = lora_planner.plan(text)
    except PlannerInputError:
        return
    assert plan_problems(plan) == []


def test_only_an_adapter_trained_on_recovery_cases_replans_from_them(
    lora_planner: Planner, tiny_model: Path, recovery_adapter: Path, index: ExampleIndex
) -> None:
    run = hands_free(put_away_plan("bottle"))
    recovery, _ = continuation(run, 3, GRASP_MISSED)
    assert not lora_planner.can_recover
    with pytest.raises(PlannerInputError, match="recovery cases"):
        lora_planner.recover("put away the bottle", recovery)
    planner = Planner(PlannerConfig(mode="lora", model=str(tiny_model), adapter=str(recovery_adapter)), index=index,
                      log=lambda _: None)  # fmt: skip
    assert planner.can_recover
    with pytest.raises(PlannerInputError):
        planner.recover("asdf", recovery)
    # Six training steps make a poor model, but decoding cannot leave the instruction's nouns.
    result = planner.recover_with_details("put away the bottle", recovery)
    assert plan_problems(result.plan) == [] and 1 <= len(result.plan) <= RECOVERY_MAX_CALLS
    assert set(result.plan.args) <= {"bottle", "fridge"}


@pytest.mark.parametrize("examples", ["similar", "structure"])
def test_the_icl_planner_runs_on_retrieved_examples(tiny_model: Path, index: ExampleIndex, examples: str) -> None:
    planner = Planner(PlannerConfig(mode="icl", model=str(tiny_model), precision="fp32", examples=examples),
                      index=index, log=lambda _: None)  # fmt: skip
    # Examples by structure come from the same cases, embedded in the structure view.
    assert planner.examples_index.view == ("structure" if examples == "structure" else "instruction")
    assert planner.examples_index.records == index.records
    try:
        result = planner.plan_with_details("bring me the mug from the table")
    except PlannerInputError:
        return
    assert result.prompt_tokens > 50 and plan_problems(result.plan) == []
    assert not planner.can_recover


# --- the benchmark ----------------------------------------------------------------------------------


def test_limited_cases_are_spread_over_families(cases) -> None:
    chosen = choose_cases(cases["train"], 32, seed=1)
    families = {c.family for c in chosen}
    assert len(chosen) == 32 and len(families) == 16
    assert choose_cases(cases["train"], 32, seed=1) == chosen


def test_case_files_are_checked_line_by_line(tmp_path: Path) -> None:
    good = tmp_path / "good.jsonl"
    good.write_text(json.dumps({"instruction": "put away the bottle", "plan": ['goto("bottle")']}) + "\n")
    assert load_case_file(good)[0].family is None
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps({"instruction": "x", "plan": ["goto(bottle)"]}) + "\n")
    with pytest.raises(CaseFileError, match=r"bad\.jsonl:1"):
        load_case_file(bad)
    assert cli_main(["bench", "planner", "--cases", str(bad)]) == 2
    assert cli_main(["bench", "planner", "--cases", str(tmp_path / "missing.jsonl")]) == 2


def test_the_benchmark_prints_the_table_and_writes_every_case(tmp_path: Path, lora_planner: Planner, cases) -> None:
    path = tmp_path / "cases.jsonl"
    path.write_text("".join(json.dumps({"instruction": c.instruction, "plan": list(c.plan), "family": c.family})
                            + "\n" for c in cases["test"][:40]))  # fmt: skip
    config = PlannerBenchConfig(mode="lora", cases=str(path), limit=6)
    result = run_planner_benchmark(config, planner=lora_planner, progress=False)
    lines = result.report_lines()
    assert any("all families" in line for line in lines) and result.overall.metrics.cases == 6
    data = result.as_dict()
    assert len(data["cases"]) == 6 and data["overall"]["latency"]["p50_s"] >= 0
    recovering = run_planner_benchmark(PlannerBenchConfig(mode="lora", cases=str(path), limit=6, recovery=True),
                                       planner=lora_planner, progress=False)
    assert all(c.error and "recovery cases" in c.error for c in recovering.cases)
    chosen = choose_cases(load_case_file(path), 6)
    assert [c.gold for c in recovering.cases] == [tuple(recovery_of(c, 0)[1].lines()) for c in chosen]
    with pytest.raises(ValueError, match="lora"):
        PlannerBenchConfig(mode="icl", recovery=True)
    assert result.examples_of_family is None and data["examples_of_family"] is None


@pytest.mark.parametrize("examples", ["oracle-family", "structure"])
def test_the_icl_benchmark_reports_how_many_examples_are_of_the_cases_family(
    tmp_path: Path, tiny_model: Path, index: ExampleIndex, cases, examples: str
) -> None:
    path = tmp_path / "cases.jsonl"
    path.write_text("".join(json.dumps({"instruction": c.instruction, "plan": list(c.plan), "family": c.family})
                            + "\n" for c in cases["test"]))  # fmt: skip
    config = PlannerBenchConfig(mode="icl", cases=str(path), limit=4, examples=examples, precision="fp32")
    planner = Planner(config.planner_config(), index=index, log=lambda _: None)
    result = run_planner_benchmark(config, planner=planner, progress=False)
    planned = [c for c in result.cases if c.error is None]
    assert planned and all(len(c.example_families) == 5 for c in planned)
    share = result.examples_of_family
    assert share == pytest.approx(sum(f == c.family for c in planned for f in c.example_families) / (5 * len(planned)))
    # Oracle-family examples are all of the case's family, by construction.
    assert share == 1.0 if examples == "oracle-family" else 0.0 < share <= 1.0
    assert any(f"own task family: {share:.1%}" in line for line in result.report_lines())


def test_the_planner_commands_are_registered() -> None:
    from agent.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["planner", "train", "--steps", "3", "--out", "x"])
    assert args.steps == 3 and isinstance(args, argparse.Namespace)
    args = parser.parse_args(["bench", "planner", "--mode", "icl", "--examples", "oracle-family"])
    assert args.examples == "oracle-family"
    assert normalize_instruction("  Put  Away\tthe BOTTLE ") == "put away the bottle"


def test_auto_precision_takes_bf16_only_where_the_cpu_runs_it_natively(monkeypatch) -> None:
    import planner.llm as llm

    for fast, expected in ((True, "bf16"), (False, "fp32")):
        monkeypatch.setattr(llm, "bf16_is_fast", lambda fast=fast: fast)
        assert llm.resolve_precision("auto") == expected
        assert llm.resolve_precision("fp32") == "fp32" and llm.resolve_precision("bf16") == "bf16"
    with pytest.raises(ValueError, match="auto, bf16, fp32"):
        llm.resolve_precision("int8")
