"""hand_over(X): put the held object X into the person's open hand.

The person holds a hand out, palm up, at about table height (`worlds.apartment.furniture`), so
handing over is placing onto a small surface: the palm. Unlike a table top, the palm is not the
most common level among the person's points (a body seen from the side spreads its points over
every height), so the hand is found as the level between ``min_height`` and ``max_level_height``
that leaves the most free room on a flat patch; the low rims of fingers and thumb stand above
that level and are kept clear like any obstacle. The palm is small and the detector's masks are
eroded at their edges, so the skill looks with a whole head scan (as goto did to find the hand),
not a single view. The object is lowered onto the palm from
above, released, and the gripper rises away, as `PlaceOnSkill` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.scan import HeadScanConfig
from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.heuristic.place import PlaceConfig, PlaceOnSkill, free_spots
from skills.looking import masked_scan

PERSON = "human"


@dataclass(frozen=True)
class HandOverConfig:
    """place: the placing settings, sized for a palm (1 cm raster, 2.5 cm kept free around the
    spot, no margin from the palm's edge: its rims hold the object, and they count as obstacles
    from 6 mm above the palm: they are 1.2-2 cm high); min_height: lowest level (m)
    taken for a hand; level_band: half thickness (m) of a level's slice of points; scan: the head
    scan that finds the hand."""

    place: PlaceConfig = PlaceConfig(cell=0.01, footprint=0.025, edge_margin=0.0, release_height=0.02,
                                     max_level_height=1.1, standing=0.006)
    min_height: float = 0.5
    level_band: float = 0.008
    scan: HeadScanConfig = HeadScanConfig()

    def __post_init__(self) -> None:
        if not 0 < self.min_height < self.place.max_level_height:
            raise ValueError("min_height must lie between 0 and the place config's max_level_height")


def hand_spots(points: np.ndarray, obstacles: np.ndarray, config: HandOverConfig) -> tuple[np.ndarray, float] | None:
    """Free spots on the palm among a person's ``points`` and the palm's height: of the levels
    (1 cm apart) between ``min_height`` and ``max_level_height``, the one with the most room
    clear of ``obstacles`` (everything seen, so also what the hand may already hold)."""
    z = points[:, 2]
    best: tuple[np.ndarray, float] | None = None
    for height in np.arange(config.min_height, config.place.max_level_height, 0.01):
        level = points[np.abs(z - height) < config.level_band]
        if len(level) < 30:
            continue
        refined = float(np.median(level[:, 2]))
        spots = free_spots(level, obstacles, refined, config.place)
        if len(spots) and (best is None or len(spots) > len(best[0])):
            best = (spots, refined)
    return best


class HandOverSkill(PlaceOnSkill):
    """hand_over(X): X must be the held object; the receiver is the person goto("human") found."""

    verb = "hand_over"

    def __init__(self, config: HandOverConfig | None = None) -> None:
        self.hand = config or HandOverConfig()
        super().__init__(self.hand.place)

    def _run(self, ctx: SkillContext, obj: str) -> dict:
        if ctx.state.held != obj:
            held = f"the {ctx.state.held}" if ctx.state.held else "nothing"
            raise SkillFailure(FailureKind.NOT_HELD,
                               f"hand_over({obj!r}) needs the {obj} in the gripper, which holds {held}")
        details = super()._run(ctx, PERSON)
        return {**details, "handed": obj}

    def _surface_points(self, ctx: SkillContext, surface: str, guess: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The palm is found in a masked head scan, which covers the view whatever ``guess`` is."""
        xyz, cloud = masked_scan(ctx, surface, self.hand.scan)
        if len(xyz) == 0:
            raise SkillFailure(FailureKind.NOT_FOUND, f"no {surface!r} in view from here; goto it first")
        scene = cloud.xyz[cloud.channels["mask"] < 0.5].astype(float)
        return xyz.astype(float), scene, np.array(ctx.robot.proprioception().base_pose)

    def _level_spots(self, points: np.ndarray, everything: np.ndarray) -> tuple[np.ndarray, float] | None:
        return hand_spots(points, everything, self.hand)
