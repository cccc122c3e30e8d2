"""goto's search for a target not yet mapped: frontier exploration, with the instances whose
approach failed put off for a while, and what the search has looked at so far.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.base_planning import base_planner
from skills.heuristic.goto_config import GotoConfig


@dataclass
class SearchState:
    """One goto's search so far: places looked from (``visited``, of them ``inspected`` surfaces),
    frontiers driven to (``tried``), surfaces considered, instances revisited (None once none
    was left), and the instances whose approach failed with the places looked from by then and
    the failure (``deferred``): passed over until ``retry_after`` more frontiers or surfaces
    have been looked from (a false detection in a corner must not end the search; a real
    object's floor may be mapped by then), each retried once more when nothing else is left
    (``retried``)."""

    visited: int = 0
    inspected: int = 0
    tried: list[np.ndarray] = field(default_factory=list)
    deferred: dict[int, tuple[int, SkillFailure]] = field(default_factory=dict)
    retried: set[int] = field(default_factory=set)
    surfaces: list[np.ndarray] = field(default_factory=list)
    revisited: list[int | None] = field(default_factory=list)

    def put_off(self, retry_after: int) -> list[int]:
        """The instances passed over now: put off fewer than ``retry_after`` looks ago."""
        return [i for i, (at, _) in self.deferred.items() if self.visited < at + retry_after]

    def retry_stale(self, retry_after: int) -> bool:
        """With nothing else left, give each instance put off before the last look one last try
        (the map has grown since); whether there was any."""
        stale = [i for i, (at, _) in self.deferred.items() if at < self.visited and i not in self.retried]
        if not stale:
            return False
        self.retried.update(stale)
        self.deferred.update({i: (self.visited - retry_after, self.deferred[i][1]) for i in stale})
        return True


def next_frontier(ctx: SkillContext, config: GotoConfig, tried: list[np.ndarray]
                  ) -> tuple[float, float, float] | None:
    """A pose on seen floor, in the robot's region, next to the nearest frontier worth
    visiting (frontiers touch the unknown, which the planner treats as blocked)."""
    here = ctx.robot.proprioception().base_pose
    planner = base_planner(ctx, config.navigation.planner, here)
    cells = np.argwhere(planner.region(here))
    if len(cells) == 0:
        return None
    spots = np.array(planner.grid.origin) + (cells + 0.5) * planner.grid.resolution
    options = []
    for f in ctx.world_model.frontiers():
        if np.linalg.norm(f - np.array(here[:2])) < config.min_frontier_distance:
            continue
        if any(np.linalg.norm(f - t) < 0.5 for t in tried):
            continue
        d = np.linalg.norm(spots - f, axis=1)
        for k in np.argsort(d)[:40]:
            if d[k] > 1.0:
                break
            x, y = spots[k]
            pose = (float(x), float(y), float(math.atan2(f[1] - y, f[0] - x)))
            if planner.valid(*pose):
                options.append((float(np.linalg.norm(f - np.array(here[:2]))), pose, f))
                break
    if not options:
        return None
    _, pose, frontier = min(options, key=lambda o: o[0])
    tried.append(frontier)
    return pose
