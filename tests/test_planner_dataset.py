"""Task families, templates and the dataset generator (small generations; the full run is `-m slow`)."""

from __future__ import annotations

import argparse
import itertools
import json
import re
import string
import time
from collections import Counter
from pathlib import Path

import pytest

from agent.commands import dataset as dataset_command
from agent.errors import UsageError
from planner import dataset as dataset_module
from planner.dataset import (
    SPLITS,
    DatasetConfig,
    allocate,
    capacities,
    held_out_objects,
    read_split,
    write_dataset,
)
from planner.families import FAMILIES, FAMILY_BY_ID, family, put_away_family, put_away_plan
from planner.grammar import Plan, format_call, parse_call, plan_from_lines, plan_problems
from planner.templates import TEMPLATES, Template, agreement, expand, templates_for
from planner.vocabulary import (
    HOME_RECEPTACLES,
    NOUN_ALIASES,
    PLURAL_NOUNS,
    SIM_APARTMENT_OBJECTS,
    VOCABULARY,
    Kind,
)

# The SKILLS.md table, verbatim.
SKILLS_TABLE = {
    1: "goto(Y) pick_up(X) goto(Z) pour_into(Z) goto(W) place_on(W)",
    2: "goto(Y) open_object(Y) pick_up(X) close_object(Y) goto(Z) wipe(Z)",
    3: "goto(Y) pick_up(X) goto(Z) place_on(Z)",
    4: "goto(Y) pick_up(X) goto(Z) open_object(Z) place_in(Z) close_object(Z)",
    5: 'goto("human") take_from_human(X) goto(Z) open_object(Z) place_in(Z) close_object(Z)',
    6: 'goto(Y) pick_up(X) goto("human") hand_over(X)',
    7: "goto(Y) pick_up(X) goto(Z) wipe(Z)",
    8: 'goto("human") take_from_human(X) goto(Z) pour_into(Z)',
    9: 'goto("human") take_from_human(X) goto(Z) place_on(Z)',
    10: 'goto("human") take_from_human(X) goto(Z) wipe(Z)',
    11: "goto(Y) open_object(Y) pick_up(X) close_object(Y) goto(Z) open_object(Z) place_in(Z) close_object(Z)",
    12: 'goto(Y) open_object(Y) pick_up(X) close_object(Y) goto("human") hand_over(X)',
    13: "goto(Y) pick_up(X) goto(Z) pour_into(Z)",
    14: "goto(Y) open_object(Y) pick_up(X) close_object(Y) goto(Z) pour_into(Z)",
    15: "goto(Y) open_object(Y) pick_up(X) close_object(Y) goto(Z) place_on(Z)",
    16: 'goto("human") take_from_human(X) goto(Z) pour_into(Z) goto(Y) place_on(Y)',
}
LIMIT = 300


def _table_plan(family_id: int, bindings: dict[str, str]) -> Plan:
    text = SKILLS_TABLE[family_id]
    for slot, noun in bindings.items():
        text = text.replace(f"({slot.upper()})", f'("{noun}")')
    return plan_from_lines(re.findall(r"\w+\([^)]*\)", text))


def _example_bindings(family_id: int) -> dict[str, str]:
    fam = FAMILY_BY_ID[family_id]
    bindings = {}
    for slot in fam.slots:
        members = VOCABULARY.members(slot.kind)
        bindings[slot.name] = members[0] if slot.name != "z" or members[0] != bindings.get("y") else members[1]
    return bindings


# --- families --------------------------------------------------------------------------------------


@pytest.mark.parametrize("family_id", sorted(SKILLS_TABLE))
def test_family_plans_match_the_skills_md_table(family_id: int) -> None:
    fam = family(family_id)
    bindings = _example_bindings(family_id)
    plan = fam.plan(bindings)
    assert plan == _table_plan(family_id, bindings)
    assert plan_problems(plan) == []
    if fam.source_optional:
        without = fam.plan({k: v for k, v in bindings.items() if k != "y"}, source_named=False)
        assert without[0] == parse_call(f'goto("{bindings["x"]}")')
        assert without.calls[1:] == plan.calls[1:]
    elif fam.source is Kind.ARTICULATED:
        with pytest.raises(ValueError, match="always names its source"):
            fam.plan(bindings, source_named=False)


def test_family_table_matches_the_paper() -> None:
    assert [fam.id for fam in FAMILIES] == list(range(1, 17))
    assert sum(fam.paper_count for fam in FAMILIES) == 587765
    assert family(4).name == "Move X From Y Surface To Z Articulated"
    with pytest.raises(KeyError, match="numbered 1 to 16"):
        family(17)
    with pytest.raises(ValueError, match="must differ"):
        family(3).plan({"x": "mug", "y": "table", "z": "table"})
    with pytest.raises(ValueError, match="missing bindings"):
        family(3).plan({"x": "mug"})


def test_put_away_plans() -> None:
    assert put_away_plan("bottle").lines() == [
        'goto("bottle")', 'pick_up("bottle")', 'goto("fridge")',
        'open_object("fridge")', 'place_in("fridge")', 'close_object("fridge")',
    ]  # fmt: skip
    assert put_away_plan("book").lines() == ['goto("book")', 'pick_up("book")', 'goto("shelf")', 'place_on("shelf")']
    assert put_away_plan("keys", "table")[0] == parse_call('goto("table")')
    assert put_away_family("bottle", "drawer").id == 11
    assert put_away_family("book", "drawer").id == 15
    assert put_away_family("bottle", "human").id == 5
    assert put_away_family("book", "human").id == 9
    assert put_away_plan("book", "human").lines()[:2] == ['goto("human")', 'take_from_human("book")']
    with pytest.raises(ValueError, match="already is"):
        put_away_plan("bottle", "fridge")
    for obj in HOME_RECEPTACLES:
        assert plan_problems(put_away_plan(obj)) == []


# --- templates -------------------------------------------------------------------------------------


def test_expand_and_agreement() -> None:
    assert expand("[|please ]put the {x} [on|onto] the {z}") == (
        "put the {x} on the {z}", "put the {x} onto the {z}",
        "please put the {x} on the {z}", "please put the {x} onto the {z}",
    )  # fmt: skip
    assert expand("no choices") == ("no choices",)
    assert agreement("keys")["it"] == "them" and agreement("mug")["it"] == "it"
    assert "keys" in PLURAL_NOUNS


@pytest.mark.parametrize("family_id", sorted(SKILLS_TABLE))
def test_each_family_has_many_phrasings(family_id: int) -> None:
    fam = family(family_id)
    own = [t for t in templates_for(family_id) if not t.put_away]
    train = [t for t in own if not t.held_out]
    assert len(own) >= 25 and len(train) >= 20
    assert sum(t.held_out for t in own) >= 5
    assert len({t.text for t in own}) == len(own)
    assert any(t.text.startswith(("[could|can|would] you", "would you mind")) for t in own)  # polite
    assert any("the " not in t.text for t in own)  # terse notes drop the articles
    if fam.source_optional:
        assert sum(not t.names_source for t in train) >= 5
        assert sum(t.names_source for t in train) >= 5
    else:
        assert all(t.names_source for t in templates_for(family_id))


def test_bring_me_and_put_away_forms_exist() -> None:
    for family_id in (6, 12):
        texts = [t.text for t in templates_for(family_id)]
        assert any(text.startswith("[|please ][bring|get|fetch] me the {x}") for text in texts)
        assert any(text.startswith("hand me") for text in texts)
    put_away = {t.family for t in TEMPLATES if t.put_away}
    assert put_away == {3, 4, 5, 9, 11, 15}
    assert any(t.text == "[|please ]put away the {x}" for t in templates_for(4))


def test_template_validation() -> None:
    with pytest.raises(ValueError, match="lacks slots"):
        Template("t", 11, "move the {x} to the {z}")  # articulated source must be named
    with pytest.raises(ValueError, match="unknown fields"):
        Template("t", 3, "move the {x} to the {q}")
    with pytest.raises(ValueError, match="inside"):
        Template("t", 3, "move the {x} [to the {z}|there]")
    with pytest.raises(ValueError, match="no put-away form"):
        Template("t", 7, "put away the {x}", put_away=True)
    with pytest.raises(ValueError, match="cannot use"):
        Template("t", 6, "bring me the {x} from the {y} to the {z}")


def test_allocate_spreads_evenly_within_capacity() -> None:
    import random

    quotas = allocate(100, [5, 1000, 1000, 10], random.Random(0))
    assert quotas[0] == 5 and quotas[3] == 10 and sum(quotas) == 100
    assert abs(quotas[1] - quotas[2]) <= 1
    assert allocate(50, [3, 4], random.Random(0)) == [3, 4]


def test_targets_are_reachable_at_full_size() -> None:
    caps = capacities(DatasetConfig())
    for fam in FAMILIES:
        assert caps[fam.id]["train"] >= fam.paper_count, fam.id
        assert caps[fam.id]["unseen-phrasing"] >= 0.05 * fam.paper_count, fam.id
        assert caps[fam.id]["unseen-objects"] >= 0.05 * fam.paper_count, fam.id
    assert sum(c["train"] for c in caps.values()) >= 500_000


# --- generation ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, list[dict]]]:
    out = tmp_path_factory.mktemp("small") / "ds"
    write_dataset(out, DatasetConfig(seed=7, limit=LIMIT), progress=False)
    return out, {split: list(read_split(out / f"{split}.jsonl")) for split in SPLITS}


def test_writes_every_split_and_stats(small: tuple[Path, dict[str, list[dict]]]) -> None:
    out, data = small
    assert sorted(p.name for p in out.iterdir()) == sorted([*(f"{s}.jsonl" for s in SPLITS), "stats.json"])
    stats = json.loads((out / "stats.json").read_text())
    assert stats["splits"] == {split: len(rows) for split, rows in data.items()}
    assert stats["total"] == sum(len(rows) for rows in data.values())
    for row in data["train"][:50]:
        assert set(row) == {"family", "instruction", "plan", "objects", "template"}


def test_family_counts(small: tuple[Path, dict[str, list[dict]]]) -> None:
    out, data = small
    counts = {split: Counter(row["family"] for row in rows) for split, rows in data.items()}
    stats = {fam["id"]: fam for fam in json.loads((out / "stats.json").read_text())["families"]}
    for fam in FAMILIES:
        wanted = min(LIMIT, fam.paper_count)
        assert counts["train"][fam.id] + counts["test"][fam.id] == wanted
        assert counts["test"][fam.id] == round(0.1 * wanted)
        assert counts["unseen-phrasing"][fam.id] == counts["unseen-objects"][fam.id] == round(0.05 * wanted)
        assert all(stats[fam.id][split] == counts[split][fam.id] for split in SPLITS)


def test_splits_are_disjoint(small: tuple[Path, dict[str, list[dict]]]) -> None:
    _, data = small
    instructions = {split: [row["instruction"] for row in rows] for split, rows in data.items()}
    for split, items in instructions.items():
        assert len(items) == len(set(items)), split
    for i, first in enumerate(SPLITS):
        for second in SPLITS[i + 1 :]:
            assert not set(instructions[first]) & set(instructions[second]), (first, second)
    held_templates = {t.id for t in TEMPLATES if t.held_out}
    train_templates = {row["template"] for row in data["train"] + data["test"]}
    assert not train_templates & held_templates
    assert {row["template"] for row in data["unseen-phrasing"]} <= held_templates
    held_objects = set(held_out_objects(DatasetConfig(seed=7, limit=LIMIT)))
    assert held_objects and not held_objects & set(SIM_APARTMENT_OBJECTS)
    for split in ("train", "test", "unseen-phrasing"):
        for row in data[split]:
            assert not held_objects & set(row["objects"]), (split, row)
            assert not held_objects & set(plan_from_lines(row["plan"]).args), (split, row)
    for row in data["unseen-objects"]:
        assert held_objects & set(row["objects"]), row


def _bindings(row: dict) -> dict[str, str]:
    """Recover the slot nouns of a sample from its plan and family."""
    fam = FAMILY_BY_ID[row["family"]]
    args = plan_from_lines(row["plan"]).args
    values = {slot: args[i] for i, (_, slot) in enumerate(fam.steps) if i > 0 and slot != "human"}
    if fam.source_slot and args[0] != values["x"]:
        values[fam.source_slot] = args[0]
    return values


def _renderings(phrasing: str, values: dict[str, str]) -> set[str]:
    """Every instruction a phrasing yields for these nouns (canonical names or aliases)."""
    fields = {name for _, name, _, _ in string.Formatter().parse(phrasing) if name}
    slots = [slot for slot in values if slot in fields]
    if not set(fields) - {"it", "its", "is", "this", "s"} <= set(slots):
        return set()
    options = [(values[slot], *NOUN_ALIASES.get(values[slot], ())) for slot in slots]
    return {
        phrasing.format(**dict(zip(slots, chosen, strict=True)), **agreement(values["x"]))
        for chosen in itertools.product(*options)
    }


def test_unseen_phrasings_match_no_train_phrasing(small: tuple[Path, dict[str, list[dict]]]) -> None:
    _, data = small
    train: dict[int, list[str]] = {}
    for template in TEMPLATES:
        if not template.held_out:
            train.setdefault(template.family, []).extend(template.phrasings)
    for row in data["unseen-phrasing"]:
        values = _bindings(row)
        assert not any(row["instruction"] in _renderings(p, values) for p in train[row["family"]]), row
    for row in data["train"][:20]:
        values = _bindings(row)
        assert any(row["instruction"] in _renderings(p, values) for p in train[row["family"]]), row


def test_plans_are_canonical_and_follow_their_family(small: tuple[Path, dict[str, list[dict]]]) -> None:
    _, data = small
    plan_of: dict[str, list[str]] = {}
    for rows in data.values():
        for row in rows:
            plan = plan_from_lines(row["plan"])
            assert [format_call(call) for call in plan] == row["plan"]
            assert plan_problems(plan) == [], row
            fam = FAMILY_BY_ID[row["family"]]
            assert list(plan.verbs) == [verb for verb, _ in fam.steps], row
            values = _bindings(row)
            assert plan == fam.plan(values, source_named=fam.source_slot is None or fam.source_slot in values)
            assert plan_of.setdefault(row["instruction"], row["plan"]) == row["plan"]
            assert row["objects"] == list(dict.fromkeys(a for a in plan.args if a != "human"))
            assert row["instruction"] == row["instruction"].strip() and "{" not in row["instruction"]


def test_source_less_and_put_away_samples(small: tuple[Path, dict[str, list[dict]]]) -> None:
    _, data = small
    rows = data["train"] + data["test"]
    by_id = {t.id: t for t in TEMPLATES}
    for fam in FAMILIES:
        mine = [row for row in rows if row["family"] == fam.id]
        sourceless = [row for row in mine if not by_id[row["template"]].names_source]
        if fam.source_optional:
            assert sourceless, fam.id
            for row in sourceless:
                pick = plan_from_lines(row["plan"])[1]
                assert row["plan"][0] == f'goto("{pick.arg}")'
        else:
            assert not sourceless
    put_away = [row for row in rows if by_id[row["template"]].put_away]
    assert {row["family"] for row in put_away} == {3, 4, 5, 9, 11, 15}
    for row in put_away:
        plan = plan_from_lines(row["plan"])
        moved = next(call.arg for call in plan if call.verb in ("pick_up", "take_from_human"))
        assert row["plan"] == put_away_plan(moved, None if plan[0].arg == moved else plan[0].arg).lines()


def test_generation_is_deterministic(tmp_path: Path, small: tuple[Path, dict[str, list[dict]]]) -> None:
    first, _ = small
    again = tmp_path / "again"
    write_dataset(again, DatasetConfig(seed=7, limit=LIMIT), progress=False)
    for name in [*(f"{s}.jsonl" for s in SPLITS), "stats.json"]:
        assert (first / name).read_bytes() == (again / name).read_bytes(), name
    other = tmp_path / "other"
    write_dataset(other, DatasetConfig(seed=8, limit=LIMIT), progress=False)
    assert (first / "train.jsonl").read_bytes() != (other / "train.jsonl").read_bytes()


def test_writing_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object, **kwargs: object):
        yield from ()
        raise RuntimeError("interrupted")

    monkeypatch.setattr(dataset_module, "generate", broken)
    with pytest.raises(RuntimeError):
        write_dataset(tmp_path / "ds", DatasetConfig(limit=5), progress=False)
    assert list(tmp_path.iterdir()) == []


def test_existing_output_needs_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(FileExistsError, match="not empty"):
        write_dataset(out, DatasetConfig(limit=5), progress=False)
    write_dataset(out, DatasetConfig(limit=5), progress=False, overwrite=True)
    assert not (out / "keep.txt").exists() and (out / "train.jsonl").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


@pytest.mark.parametrize(
    "kwargs",
    [{"seed": -1}, {"limit": 0}, {"test_fraction": 1.0}, {"unseen_fraction": -0.1}, {"family_targets": {17: 5}}],
)
def test_config_validation(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        DatasetConfig(**kwargs)


def _cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="agent")
    dataset_command.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


def test_cli_generate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ds"
    assert _cli(["dataset", "generate", "--out", str(out), "--seed", "1", "--limit", "20"]) == 0
    printed = capsys.readouterr().out
    assert "Move X From Y Surface To Z Articulated" in printed and "all families" in printed
    assert json.loads((out / "stats.json").read_text())["seed"] == 1
    with pytest.raises(UsageError, match="not empty"):
        _cli(["dataset", "generate", "--out", str(out), "--limit", "20"])
    with pytest.raises(UsageError, match="limit must be a positive integer"):
        _cli(["dataset", "generate", "--out", str(tmp_path / "new"), "--limit", "0"])
    with pytest.raises(UsageError, match="seed"):
        _cli(["dataset", "generate", "--out", str(tmp_path / "new"), "--seed", "-3"])


@pytest.mark.slow
def test_full_dataset_size_and_time(tmp_path: Path) -> None:
    start = time.perf_counter()
    stats = write_dataset(tmp_path / "full", DatasetConfig(seed=0), progress=False)
    elapsed = time.perf_counter() - start
    assert stats.total >= 500_000
    assert stats.split_totals["train"] + stats.split_totals["test"] == 587765
    assert elapsed < 60
