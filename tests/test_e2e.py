"""The end-to-end task set, episode validity rules, and how the evaluations record a bug."""

import json

import pytest

from agent import e2e, skill_eval
from agent.cli import main
from agent.e2e import E2EConfig, run_episode
from agent.episode import TaskRecord
from agent.eval_tasks import Invalid, load_plan_tasks
from agent.skill_choice import SkillChoice
from planner.grammar import parse_plan
from planner.vocabulary import Verb
from worlds.world import make

LEARNED = {"place_in", "open_object", "close_object", "pour_into", "wipe", "hand_over"}


def test_the_shipped_task_set_meets_the_issue():
    tasks = load_plan_tasks()
    assert len(tasks) >= 10 and len({t.id for t in tasks}) == len(tasks)
    assert all(4 <= len(t.plan) <= 8 for t in tasks)
    assert sum(bool(set(t.verbs) & LEARNED) for t in tasks) >= 5
    assert sum(not set(t.verbs) & LEARNED for t in tasks) >= 3
    assert {str(v) for v in Verb} == {v for t in tasks for v in t.verbs}


def test_placeholders_resolve_to_what_the_person_holds_and_a_full_hand_takes_nothing():
    task = next(t for t in load_plan_tasks() if t.id == "from-person-to-table")
    give = next(t for t in load_plan_tasks() if t.id == "lemon-to-person")
    seen, setup_give = {}, {}
    for seed in range(8):
        world = make(seed=seed)
        world.step(duration=0.5)
        setup = task.set_up(world)
        seen[seed] = setup
        setup_give[seed] = give.set_up(world)
    held = [s for s in seen.values() if not isinstance(s, Invalid)]
    empty = [s for s in seen.values() if isinstance(s, Invalid)]
    assert held and all("{in_hand}" not in s.plan and "take the " in s.instruction for s in held)
    assert all(s.reason == "the person holds nothing here" for s in empty)
    for s in held:
        assert parse_plan(s.plan)[1].arg in s.instruction
    # Handing over is valid exactly where the person's hand is empty.
    for seed, setup in seen.items():
        full = not isinstance(setup, Invalid)
        assert isinstance(setup_give[seed], Invalid) == full
        if full:
            assert setup_give[seed].reason == \
                f"the person's hand is full (it holds the {parse_plan(setup.plan)[1].arg})"


def test_a_plan_needing_learned_skills_fails_heuristic_only_without_moving():
    task = next(t for t in load_plan_tasks() if t.id == "sponge-into-top-drawer")
    record = run_episode(E2EConfig(plans="gt", split="seen", skills=SkillChoice(learned=False)), task, 0)
    assert record.valid and not record.success and record.steps == []
    assert "open_object(\"top drawer\")" in record.reason


def test_bad_task_files_and_ids_exit_2(tmp_path, capsys):
    bad = tmp_path / "tasks.jsonl"
    bad.write_text(json.dumps({"id": "x", "instruction": "y", "plan": ["fly(\"moon\")"]}) + "\n")
    assert main(["eval", "e2e", "--tasks", str(bad)]) == 2
    assert "line 1" in capsys.readouterr().err
    assert main(["eval", "e2e", "--task", "nope", "--skill-set", "heuristic"]) == 2
    assert "unknown task id" in capsys.readouterr().err
    with pytest.raises(ValueError, match="plans must be"):
        E2EConfig(plans="oracle")


def test_a_bug_in_one_episode_fails_it_with_the_error_instead_of_ending_the_evaluation(monkeypatch, capsys):
    task = next(t for t in load_plan_tasks() if t.id == "put-away-bottle")

    def broken(*args, **kwargs):
        raise TypeError("HandOverSkill._surface_points() takes 3 positional arguments but 4 were given")

    monkeypatch.setattr(e2e, "_episode_in", broken)
    record = run_episode(E2EConfig(plans="gt", split="seen"), task, 0)
    assert record.valid and not record.success
    assert record.reason == ("internal error: TypeError: HandOverSkill._surface_points() takes 3 positional "
                             "arguments but 4 were given")
    assert "Traceback" in capsys.readouterr().err


def test_a_bug_in_a_skill_evaluation_episode_is_recorded_not_raised(monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise KeyError("sponge")

    monkeypatch.setattr(skill_eval, "_run_steps", broken)
    record = skill_eval.run_episode(skill_eval.SkillEvalConfig(skill="goto", split="seen"), 0)
    assert record.valid and not record.success and record.reason == "internal error: KeyError: 'sponge'"
    assert "Traceback" in capsys.readouterr().err


def test_a_failed_goal_names_the_conditions_that_do_not_hold(monkeypatch):
    task = next(t for t in load_plan_tasks() if t.id == "sponge-into-top-drawer")
    verdict = [{"condition": "sponge inside the top drawer", "satisfied": False, "reason": ""},
               {"condition": "top drawer closed", "satisfied": True, "reason": ""}]
    finished = TaskRecord(task.instruction, 0, "seen", [list(task.plan)], [], True, "", verdict, False,
                          0.0, 1.0, 1.0)
    monkeypatch.setattr(e2e, "run_task", lambda *args, **kwargs: finished)
    record = run_episode(E2EConfig(plans="gt", split="seen"), task, 0)
    assert record.valid and not record.success
    assert record.reason == "the goal does not hold at the end (not: sponge inside the top drawer)"
