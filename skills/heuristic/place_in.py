"""place_in(Y) for a fridge or cabinet the agent opened, and for an open drawer: onto a free spot
of an inner level, as place_on puts it on a surface, or let go over the drawer's opening.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.heuristic.drawer_place import place_in_drawer
from skills.heuristic.grasp_kinematics import side_pointings, solve_side
from skills.heuristic.place import PlaceConfig, PlaceOnSkill
from skills.heuristic.placing import check_holding, sparse_points
from skills.heuristic.reaching import FIXED_BASE_IK
from skills.motion.arm import LIFT_TOP, Payload
from worlds.kinematics import JointState

# A receptacle's inner level: at least INNER_MIN_POINTS of its points lie over the level's extent
# (plus INNER_MARGIN, m) and more than INNER_CLEARANCE (m) above it.
INNER_MARGIN = 0.02
INNER_CLEARANCE = 0.05
INNER_MIN_POINTS = 30
# How far (m) around a spot inside a receptacle the map's obstacle tops count as its roof.
ROOF_RADIUS = 0.35
# How much higher (m) a tilted gripper brings its object (its bottom lies lower under the grasp
# centre than when held from above: about 1 cm for an apple turned to 0.3 rad).
TILTED_RAISE = 0.02
# Inside a receptacle the object is brought lower over its spot when the level above leaves no
# room for 10 cm (a cabinet's shelf: the downward gripper stands 33 cm from its grasp centre to
# the top of the arm).
INSIDE_CONFIG = PlaceConfig(approach_heights=(0.1, 0.07, 0.045, 0.03))
# Drawers: their floor is hidden behind their front, the object is let go over the opening.
DRAWERS = ("top drawer", "bottom drawer")


class PlaceInSkill(PlaceOnSkill):
    """place_in(Y) for a fridge or cabinet the agent opened: the held object goes onto the free
    flat space of one of Y's inner levels (its shelf or floor), exactly as place_on puts it on a
    surface; into an open drawer it is let go over the opening (`skills.heuristic.drawer_place`).
    The levels come from Y's mask seen through the open door; a level above
    ``max_level_height`` (the top of a fridge) is not used, nor one with nothing of Y above it
    (the top of a cabinet). Unlike the learned place_in skills,
    demonstrated with objects held from above, it sets down objects taken from the side too."""

    verb = "place_in"
    receptacles = ("fridge", "cabinet", *DRAWERS)

    def __init__(self, config: PlaceConfig | None = None) -> None:
        super().__init__(config or INSIDE_CONFIG)

    def handles(self, argument: str) -> bool:
        return argument in self.receptacles

    def _lowered(self, ctx: SkillContext, goal: np.ndarray, target: JointState, obstacles: np.ndarray,
                 payload: Payload) -> tuple[JointState, tuple[float, JointState], bool]:
        """Under a low shelf or top the downward gripper does not fit (it stands 33 cm from its
        grasp centre to the top of the arm: a 0.86 m cabinet's top meets the arm over its 0.48 m
        shelf): the gripper is turned toward level, pointing along the arm, the object still in
        it, as far as needed (``tilts``, rad below level, in order) for an approach to be clear.
        The object's bottom then lies lower under the grasp centre than held from above; it is
        brought ``TILTED_RAISE`` higher, and the lowering stops on contact."""
        now = ctx.robot.proprioception().joints
        position = np.asarray(goal, dtype=float) + np.array([0.0, 0.0, TILTED_RAISE])
        for tilt in self.config.tilts:
            result = solve_side(ctx.ik, position, side_pointings(ctx.ik, now, position, tilt=tilt), now,
                                FIXED_BASE_IK, tilt=tilt)
            if not result.success:
                continue
            tilted = replace(result.state, gripper=now.gripper)
            for h in self.config.approach_heights:
                above = replace(tilted, lift=min(LIFT_TOP, tilted.lift + h))
                if ctx.arm.first_clear_order(now, above, obstacles, payload) is not None:
                    return tilted, (h, above), True
        return super()._lowered(ctx, goal, target, obstacles, payload)

    def _structure(self, points: np.ndarray, height: float) -> np.ndarray:
        """The receptacle's points above the chosen level (the shelf or top over it, its sides,
        its door): traced, a cabinet's top was left out of the arm's check with the rest of its
        points, and the wrist struck it on the way over the shelf."""
        return sparse_points(points[points[:, 2] > height + INNER_CLEARANCE])

    def _find_spots(self, ctx: SkillContext, surface: str, count: int = 8, spacing: float = 0.06
                    ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        spots, height, scene, structure = super()._find_spots(ctx, surface, count, spacing)
        return spots, height, scene, np.concatenate([structure, self._roof(ctx, spots, height)])

    @staticmethod
    def _roof(ctx: SkillContext, spots: np.ndarray, height: float) -> np.ndarray:
        """What the map says hangs over the spots: a point at the top of every occupied cell
        within ``ROOF_RADIUS`` of a spot whose top stands higher than ``INNER_CLEARANCE`` over
        the level. Traced: the held apple, stowed high before the head, hid the front edge of a
        cabinet's top from the look for spots, the arm's check passed through it and the wrist
        struck it; the map had seen that top from the approach."""
        occ = ctx.world_model.occupancy
        cfg = occ.config
        above = occ.occupied & (occ.top > height + INNER_CLEARANCE)
        i, j = np.nonzero(above)
        xy = np.column_stack([cfg.bounds[0] + (i + 0.5) * cfg.cell_size, cfg.bounds[1] + (j + 0.5) * cfg.cell_size])
        if not len(xy) or not len(spots):
            return np.zeros((0, 3))
        near = np.min(np.linalg.norm(xy[:, None, :] - np.asarray(spots)[None, :, :2], axis=2), axis=1) <= ROOF_RADIUS
        tops = occ.top[i[near], j[near]].astype(float)
        # Two layers 2 cm apart: a slab, not a sheet the spheres' check could graze.
        return np.concatenate([np.column_stack([xy[near], tops]), np.column_stack([xy[near], tops - 0.02])])

    def _usable_level(self, points: np.ndarray, level: np.ndarray, height: float) -> bool:
        """An inner level has the receptacle above it (its top, a shelf); the carcass's top has
        nothing of it above, and an object set there is on the cabinet, not in it (traced: a
        0.86 m cabinet's top was the highest level in view, below ``max_level_height``). Only
        points over the level count: the open door stands beside the carcass."""
        lo, hi = level[:, :2].min(axis=0) - INNER_MARGIN, level[:, :2].max(axis=0) + INNER_MARGIN
        over = np.all((points[:, :2] >= lo) & (points[:, :2] <= hi), axis=1) & (points[:, 2] > height + INNER_CLEARANCE)
        return int(over.sum()) >= INNER_MIN_POINTS

    def _run(self, ctx: SkillContext, surface: str) -> dict:
        if surface not in self.receptacles:
            raise SkillFailure(FailureKind.NO_SKILL,
                               f"this skill places into {', '.join(self.receptacles)}, not {surface!r}")
        if surface not in ctx.state.opened:
            raise SkillFailure(FailureKind.NOT_OPEN, f"the {surface} is not open (open_object it first)")
        if surface in DRAWERS:
            check_holding(ctx)
            return place_in_drawer(ctx, surface)
        return super()._run(ctx, surface)
