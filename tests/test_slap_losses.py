"""SLAP's losses against hand-computed values, and the per-skill-group weights really switching."""

import math

import numpy as np
import pytest
import torch

from skills.slap.losses import (
    ActionLossConfig,
    InteractionLossConfig,
    LossWeights,
    action_loss,
    interaction_loss,
    locality_loss,
    quaternion_loss,
)


def test_locality_loss_is_the_softmax_weighted_squared_distance():
    points = torch.tensor([[0.0, 0, 0], [1.0, 0, 0], [0, 2.0, 0]])
    scores = torch.tensor([0.0, math.log(2.0), math.log(3.0)])  # softmax = 1/6, 2/6, 3/6
    target = torch.zeros(3)
    # 1/6 * 0 + 2/6 * 1 + 3/6 * 4 = 7/3
    assert float(locality_loss(scores, points, target)) == pytest.approx(7 / 3, rel=1e-6)


def test_interaction_loss_adds_w_over_P_times_locality():
    points = torch.tensor([[0.0, 0, 0], [1.0, 0, 0], [0, 2.0, 0]])
    scores = torch.tensor([0.0, math.log(2.0), math.log(3.0)])
    total, parts = interaction_loss(scores, points, 0, torch.zeros(3), InteractionLossConfig(locality_weight=6.0))
    ce = -math.log(1 / 6)
    assert parts["ce"] == pytest.approx(ce, rel=1e-6)
    assert float(total) == pytest.approx(ce + 6.0 / 3 * 7 / 3, rel=1e-6)


def test_quaternion_loss_hand_values_and_sign_invariance():
    q = torch.tensor([1.0, 0, 0, 0])
    half = math.cos(math.pi / 4)  # 90 degrees about z: (cos 45, 0, 0, sin 45)
    cases = [(q, 0.0), (-q, 0.0), (torch.tensor([half, 0, 0, half]), 0.5), (torch.tensor([0.0, 0, 0, 1.0]), 1.0)]
    for other, expected in cases:
        assert float(quaternion_loss(q, other)) == pytest.approx(expected, abs=1e-6)


def test_action_loss_hand_value():
    pos, pos_t = torch.tensor([[0.1, 0.0, 0.0]]), torch.zeros(1, 3)
    q = torch.tensor([[1.0, 0, 0, 0]])
    q_t = torch.tensor([[math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]])
    g, g_t = torch.tensor([0.0]), torch.tensor([1.0])
    total, _ = action_loss(pos, q, g, pos_t, q_t, g_t, LossWeights(2.0, 0.5, 0.1))
    assert float(total) == pytest.approx(2.0 * 0.01 + 0.5 * 0.5 + 0.1 * math.log(2.0), rel=1e-5)


def test_skill_groups_switch_the_weights():
    config = ActionLossConfig(groups={"tight": LossWeights(1.0, 0.01, 0.001), "loose": LossWeights(0.1, 0.5, 0.0)},
                              skill_groups={"hand_over": "loose"}, keyword_groups=(("pour", "loose"),),
                              default_group="tight")
    assert config.group_of("hand_over") == "loose"
    assert config.group_of("pour_into") == "loose"
    assert config.group_of("open_object") == "tight"
    rng = np.random.default_rng(0)
    args = [torch.as_tensor(rng.normal(size=s), dtype=torch.float32) for s in ((3, 3), (3, 4), (3,), (3, 3), (3, 4))]
    args[1] = torch.nn.functional.normalize(args[1], dim=-1)
    args[4] = torch.nn.functional.normalize(args[4], dim=-1)
    gripper_t = torch.tensor([0.0, 1.0, 1.0])
    tight, parts = action_loss(*args[:3], args[3], args[4], gripper_t, config.weights_for("open_object"))
    loose, _ = action_loss(*args[:3], args[3], args[4], gripper_t, config.weights_for("pour_into"))
    assert float(tight) == pytest.approx(parts["position"] + 0.01 * parts["orientation"] + 0.001 * parts["gripper"])
    assert float(loose) == pytest.approx(0.1 * parts["position"] + 0.5 * parts["orientation"])
    assert float(tight) != pytest.approx(float(loose))


def test_default_groups_separate_drawers_from_pouring_and_unknown_groups_are_refused():
    config = ActionLossConfig()
    assert config.weights_for("open_object") != config.weights_for("pour_into")
    assert config.weights_for("hand_over") == config.weights_for("wipe")
    with pytest.raises(ValueError, match="unknown loss weight group"):
        ActionLossConfig(skill_groups={"pour": "nonexistent"})
    with pytest.raises(ValueError, match=">= 0"):
        LossWeights(position=-1.0)
