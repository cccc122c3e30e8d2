"""SLAP's losses: the interaction predictor's cross-entropy + locality loss, the action losses.

Interaction (paper, "Training SLAP"): ``L_I = CE(scores, nearest voxel of P) + w / |P| * L_loc``
with ``L_loc = sum_k softmax(f)_k * ||p_I - k||^2``, a softmax-weighted mean squared distance of
P's points to the true interaction point: it punishes confident scores far from the target more
than near misses, which plain cross-entropy cannot tell apart.

Relative action: ``lambda_p ||dp - dp*||^2 + lambda_q (1 - <q, q*>^2) + lambda_g BCE(g, g*)``.
The quaternion term uses the squared inner product so that q and -q (the same rotation) cost the
same. The weights come in groups (the paper's Stretch experiments used a forgiving set for noisy
skills such as pouring and handing over, and a tight set for drawers); `ActionLossConfig` maps
each skill to its group, and the mapping is actually used per sample (the published code's
switch always picked the same set).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F


def locality_loss(scores: torch.Tensor, points: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """sum_k softmax(scores)_k ||points_k - target||^2 for one scene: scores (M,), points (M, 3), target (3,)."""
    weights = torch.softmax(scores, dim=0)
    return (weights * (points - target).square().sum(dim=1)).sum()


@dataclass(frozen=True)
class InteractionLossConfig:
    """Fields:
        locality_weight: w in ``CE + w / |P| * L_loc``; L_loc is in m^2, so w sets how much
            spread (in metres) the scores may keep around the target.
    """

    locality_weight: float = 1000.0

    def __post_init__(self) -> None:
        if self.locality_weight < 0:
            raise ValueError(f"locality_weight must be >= 0, got {self.locality_weight}")


def interaction_loss(scores: torch.Tensor, points: torch.Tensor, target_index: int, target_point: torch.Tensor,
                     config: InteractionLossConfig) -> tuple[torch.Tensor, dict[str, float]]:
    """The paper's L_I for one scene; returns the loss and its parts for logging."""
    ce = F.cross_entropy(scores[None], torch.tensor([int(target_index)]))
    loc = locality_loss(scores, points, target_point)
    total = ce + config.locality_weight / len(points) * loc
    return total, {"ce": ce.item(), "locality": loc.item()}


def quaternion_loss(q: torch.Tensor, q_target: torch.Tensor) -> torch.Tensor:
    """(..., 4) unit quaternions -> (...) ``1 - <q, q*>^2``: 0 for the same rotation (either sign), 1 at 180 deg."""
    return 1.0 - (q * q_target).sum(dim=-1).square()


@dataclass(frozen=True)
class LossWeights:
    """Fields:
        position: lambda_p on ||dp - dp*||^2 (metres^2).
        orientation: lambda_q on 1 - <q, q*>^2.
        gripper: lambda_g on the gripper's binary cross-entropy.
    """

    position: float = 1.0
    orientation: float = 0.01
    gripper: float = 0.001

    def __post_init__(self) -> None:
        for name in ("position", "orientation", "gripper"):
            if getattr(self, name) < 0:
                raise ValueError(f"loss weight {name} must be >= 0, got {getattr(self, name)}")


def _default_groups() -> dict[str, LossWeights]:
    # Tight: drawers and placing repeat the same motion; forgiving: pouring, wiping and handovers
    # vary from demo to demo, so position errors there are down-weighted and orientation counts more.
    return {"tight": LossWeights(1.0, 0.01, 0.001), "forgiving": LossWeights(0.25, 0.02, 0.001)}


@dataclass(frozen=True)
class ActionLossConfig:
    """Per-skill-group weights of the relative action (and monolithic) loss.

    Fields:
        groups: group name -> weights.
        skill_groups: skill name -> group name, checked first (exact names).
        keyword_groups: (substring, group) pairs tried in order when a skill has no exact entry,
            so "pour_into_bowl" falls in the group of "pour".
        default_group: the group of every other skill.
    """

    groups: Mapping[str, LossWeights] = field(default_factory=_default_groups)
    skill_groups: Mapping[str, str] = field(default_factory=dict)
    keyword_groups: tuple[tuple[str, str], ...] = (("pour", "forgiving"), ("wipe", "forgiving"),
                                                   ("hand_over", "forgiving"), ("handover", "forgiving"),
                                                   ("from_human", "forgiving"))
    default_group: str = "tight"

    def __post_init__(self) -> None:
        groups = {str(k): v if isinstance(v, LossWeights) else LossWeights(**v) for k, v in self.groups.items()}
        object.__setattr__(self, "groups", groups)
        object.__setattr__(self, "skill_groups", dict(self.skill_groups))
        object.__setattr__(self, "keyword_groups", tuple((str(a), str(b)) for a, b in self.keyword_groups))
        named = [self.default_group, *self.skill_groups.values(), *(g for _, g in self.keyword_groups)]
        unknown = sorted({g for g in named if g not in groups})
        if unknown:
            raise ValueError(f"unknown loss weight group(s) {unknown}; defined groups: {sorted(groups)}")

    def group_of(self, skill: str) -> str:
        if skill in self.skill_groups:
            return self.skill_groups[skill]
        for keyword, group in self.keyword_groups:
            if keyword in skill:
                return group
        return self.default_group

    def weights_for(self, skill: str) -> LossWeights:
        return self.groups[self.group_of(skill)]


def action_loss(position: torch.Tensor, quaternion: torch.Tensor, gripper_logit: torch.Tensor,
                position_target: torch.Tensor, quaternion_target: torch.Tensor, gripper_target: torch.Tensor,
                weights: LossWeights) -> tuple[torch.Tensor, dict[str, float]]:
    """L_R over one keyframe sequence, averaged over its K keyframes.

    position (K, 3) (an offset from p_I for pi_R, absolute for the monolithic baseline),
    quaternion (K, 4) unit, gripper_logit (K,); targets alike with gripper_target in {0, 1}.
    """
    lp = (position - position_target).square().sum(dim=-1).mean()
    lq = quaternion_loss(quaternion, quaternion_target).mean()
    lg = F.binary_cross_entropy_with_logits(gripper_logit, gripper_target)
    total = weights.position * lp + weights.orientation * lq + weights.gripper * lg
    return total, {"position": lp.item(), "orientation": lq.item(), "gripper": lg.item()}
