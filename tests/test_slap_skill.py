"""SlapSkill: which trained skill a call runs, plan checks against what was trained, and one real
call in the apartment (observe -> predict -> execute) returning a result instead of raising."""

import numpy as np
import pytest

from agent.executor import Executor, PlanRejected
from perception.detector import DetectorConfig, NoiseModel
from planner.grammar import parse_plan
from skills.base import SkillRegistry
from skills.context import context_for
from skills.failures import FailureKind
from skills.slap.policy import SlapPolicy
from skills.slap.skill import SlapSkill, skill_name
from tests.slap_fakes import HashEmbedder, train_tiny_open_fridge
from worlds.experts import expert_for
from worlds.world import make


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory):
    folder, _ = train_tiny_open_fridge(tmp_path_factory.mktemp("slap"))
    return SlapPolicy(folder, embedder=HashEmbedder())


def test_calls_map_to_trained_skill_names():
    assert skill_name("open_object", "fridge") == "open_fridge"
    assert skill_name("place_in", "top drawer") == "place_in_top_drawer"
    assert skill_name("close_object", "cabinet") == "close_cabinet"
    with pytest.raises(ValueError, match="no SLAP skill family"):
        skill_name("goto", "fridge")


def test_the_policy_keeps_its_phrasings_and_the_executor_checks_them(tiny_policy):
    skill = SlapSkill("open_object", tiny_policy)
    assert tiny_policy.instructions == {"open_fridge": ["open the fridge"]}
    assert skill.instruction("fridge") == "open the fridge" and skill.trained_for("fridge")
    assert not skill.trained_for("cabinet")
    executor = Executor(SkillRegistry([skill]))
    executor.check(parse_plan('open_object("fridge")'))
    with pytest.raises(PlanRejected, match="not trained for 'cabinet'"):
        executor.check(parse_plan('open_object("cabinet")'))


@pytest.mark.parametrize("approach", [False, True])
def test_a_real_call_observes_predicts_and_reports(tiny_policy, approach):
    """An undertrained model will not open the fridge; the call must still end in a result with
    the prediction it acted on, after a real head scan, without touching ground truth. With the
    approach step its p_I may fall off the fridge's mask; the skill then acts from where it stands,
    or the drive to the approach pose fails ("unreachable")."""
    world = make(seed=1, render_gripper_camera=False)
    expert_for("open_fridge").setup(world, np.random.default_rng(0))
    world.step(duration=0.5)
    ctx = context_for(world, DetectorConfig(noise=NoiseModel.off()))
    t0 = world.time
    skill = SlapSkill("open_object", tiny_policy, approach=approach)
    result = skill.run(ctx, "fridge")
    assert world.time > t0 + 1.0
    assert result.details.get("skill") == "open_fridge", result.reason
    prediction = skill.last_prediction
    assert prediction is not None and len(prediction.positions) == tiny_policy.skills["open_fridge"]
    assert any(np.allclose(prediction.interaction_point, v) for v in prediction.voxels)
    assert len(result.details["attention_odom"]) == int(np.ceil(0.05 * len(prediction.voxels)))
    assert len(result.details["keyframes_odom"]) == len(prediction.positions)
    assert result.success or result.kind in (FailureKind.UNREACHABLE, FailureKind.COLLISION, FailureKind.BLOCKED)
    assert ("fridge" in ctx.state.opened) == result.success


def test_an_evaluation_episode_measures_the_interaction_error(tiny_policy):
    from agent.slap_eval import SlapEvalConfig, run_episode

    e = run_episode(SlapEvalConfig(split="seen", detector_noise=False), "open_fridge", 1, tiny_policy)
    assert e.valid, e.reason
    assert e.ipm_error_cm is not None and 0.0 <= e.ipm_error_cm < 300.0
    assert e.success == (e.reason == "") and "interaction" in e.latency_ms
    missing = run_episode(SlapEvalConfig(split="seen"), "close_fridge", 1, tiny_policy)
    assert not missing.valid and "no skill 'close_fridge'" in missing.reason


def test_the_summary_table_against_hand_computed_values():
    from agent.slap_eval import SlapEpisode, summarize

    eps = [SlapEpisode("open_fridge", "slap", s, True, s < 3, "", 2.0 * s, {"interaction": 70.0 + s},
                       kind="" if s < 3 else "blocked") for s in range(4)]
    eps += [SlapEpisode("open_fridge", "slap", 9, False, False, "setup", kind="unreachable"),
            SlapEpisode("open_fridge", "monolithic", 0, True, False, "x", None, {"monolithic": 30.0},
                        kind="collision"),
            SlapEpisode("open_fridge", "monolithic", 1, True, False, "x", None, {"monolithic": 30.0},
                        kind="collision"),
            SlapEpisode("close_fridge", "slap", 0, True, True, "", 1.0, {"interaction": 60.0}),
            SlapEpisode("close_fridge", "slap", 1, True, False, "", 1.0, {"interaction": 60.0},
                        kind="world disagrees")]
    s = summarize(eps)
    row = s["by_skill"]["open_fridge"]["slap"]
    assert (row["valid"], row["successes"], row["success_rate"]) == (4, 3, 0.75)
    assert row["ipm_error_cm"] == pytest.approx(3.0) and row["median_latency_ms"] == pytest.approx(71.5)
    # The invalid episode's kind is not a failure of the skill.
    assert row["failures_by_kind"] == {"blocked": 1}
    assert s["by_skill"]["open_fridge"]["monolithic"]["ipm_error_cm"] is None
    assert s["overall"]["slap"] == {"mean_success_rate": pytest.approx(0.625), "skills": 2, "valid": 6,
                                    "failures_by_kind": {"blocked": 1, "world disagrees": 1}}
    assert s["overall"]["monolithic"]["mean_success_rate"] == 0.0
    assert s["overall"]["monolithic"]["failures_by_kind"] == {"collision": 2}


def test_evaluation_calls_name_the_receptacle_as_a_plan_would():
    from agent.slap_eval import call_argument

    class Trained:
        skills = {"open_top_drawer": 5, "close_drawer": 4, "place_in_fridge": 6, "take_bottle": 4}
        instructions: dict = {}

    cases = [("open_top_drawer", "open_object", "drawer", "top drawer"), ("close_drawer", "close_object", "drawer",
             "drawer"), ("place_in_fridge", "place_in", "fridge", "fridge"), ("take_bottle", "pick_up", "bottle",
             "bottle"), ("open_cabinet", "open_object", "cabinet", None)]
    for skill, verb, target, argument in cases:
        assert call_argument(SlapSkill(verb, Trained()), skill, target) == argument
