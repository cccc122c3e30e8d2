"""Arriving at the person: standing where their held-out palm is within reach, found in a masked
head scan (`skills.heuristic.handover.hand_spots`), looking from their other sides when the body
hides it. The palm becomes the goto target's position.
"""

from __future__ import annotations

import math

import numpy as np

from skills.base import SkillContext
from skills.base_planning import base_planner
from skills.heuristic.goto_config import GotoConfig
from skills.heuristic.goto_poses import drive_to_first, look_poses_around, spread
from skills.heuristic.handover import hand_spots
from skills.looking import masked_scan
from skills.motion.standoff import in_reach, rank_standoffs


class PersonHand:
    """goto's arrival before the person's hand (``person_target``; see `skills.heuristic.goto`)."""

    def __init__(self, config: GotoConfig) -> None:
        self.config = config

    def wants(self, target: str) -> bool:
        """Whether ``target`` is the person."""
        return target == self.config.person_target

    def stand_before(self, ctx: SkillContext, target: str) -> dict:
        """Find the person's palm, looking from other sides when it is hidden, and stand with it
        in reach (see the module docstring)."""
        cfg = self.config
        body = np.array(ctx.state.target_position[:2], dtype=float)
        here = ctx.robot.proprioception().base_pose
        first_side = math.atan2(here[1] - body[1], here[0] - body[0])
        looked: list[list[float]] = []
        for look in range(cfg.hand_looks + 1):
            xyz, cloud = masked_scan(ctx, target, cfg.scan)
            found = hand_spots(xyz, cloud.xyz.astype(float), cfg.hand) if len(xyz) else None
            if found is not None:
                palm = np.array([*found[0].mean(axis=0), found[1]])
                ctx.state.target_position = palm
                moved = self._approach_point(ctx, target, palm)
                return {"found": True, "palm": [float(v) for v in palm], "moved": moved, "looked_from": looked}
            if look == cfg.hand_looks:
                break
            pose = self._look_pose_around(ctx, body, first_side, look)
            if pose is not None:
                looked.append(list(pose))
        return {"found": False, "reason": "the person's open hand was not seen from any side", "looked_from": looked}

    def _look_pose_around(self, ctx: SkillContext, body: np.ndarray, first_side: float, look: int):
        """Drive to the first reachable of `look_poses_around`; the pose, or None."""
        poses = look_poses_around(body, first_side, look, self.config.hand_look_distance)
        return drive_to_first(ctx, base_planner(ctx, self.config.navigation.planner), poses,
                              self.config.person_target, self.config.navigation)

    def _approach_point(self, ctx: SkillContext, target: str, point: np.ndarray) -> bool:
        """Stand where ``point`` is within the arm's reach, unless it already is; whether the base moved."""
        here = ctx.robot.proprioception().base_pose
        if in_reach(here, point, out_range=(0.3, 0.75), along_limit=0.3):
            return False
        planner = base_planner(ctx, self.config.navigation.planner, here)
        candidates = rank_standoffs(planner, (float(point[0]), float(point[1])), here, self.config.search,
                                    height=float(point[2]))
        poses = [c.pose for c in spread(candidates, self.config.standoff_tries)]
        return drive_to_first(ctx, planner, poses, target, self.config.navigation) is not None
