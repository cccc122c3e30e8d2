"""place_on(Y): put the held object down on free, flat space of surface Y.

Y's mask, deprojected, gives its horizontal levels (a table has one, a shelf
several): heights where many points gather. On the chosen level, free space is
where the level's points are and no other point rises above them; of the spots
nearest to the arm's comfortable reach, the first the arm reaches is chosen
(without moving the base if one allows it). The arm lowers the object
from above, opens, and rises again. An object taken from the side (a bottle) is
set down upright with the gripper level, and the gripper backs out along the
arm before rising, so the fingers do not drag it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from perception.pointcloud import deproject
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.failures import FailureKind
from skills.heuristic.finding import believed_position, find_in_view
from skills.heuristic.placing import (
    approach_obstacles,
    check_holding,
    check_still_held,
    finger_closing,
    held_over,
    let_go,
)
from skills.heuristic.reaching import reach_first
from skills.motion.arm import Payload
from skills.motion.standoff import arm_direction
from worlds.control import GRIPPER_CLOSED
from worlds.kinematics import JointState


@dataclass(frozen=True)
class PlaceConfig:
    """cell: resolution (m) of the free-space raster; footprint: radius (m) kept free around the
    spot; edge_margin: distance (m) kept from the level's edge; release_height: gap (m) between the
    object's bottom and the surface when the fingers open; reach: preferred distance (m) of the
    spot from the base axle along the arm; max_level_height: highest level (m) used;
    landing_tolerance: how far (m) above its target the lowering may stop on contact;
    standing: how far (m) above the level a point must be to stand on it (an obstacle);
    held_above: how far (m) an object taken from the side is assumed to stand above the grasp
    (the skill knows its bottom, not its top) in the approach's collision check; looks: how many
    looks toward the surface may be taken before "no room" (a look whose detections missed the
    fridge's inside, keeping only its door, showed no level to stand on); approach_heights: how
    far (m) above its target the object is brought before it is lowered, the first whose way
    there is clear (inside a cabinet the shelf or top above leaves less room than over a
    table); rise: how far (m) the open gripper rises after letting go, at most the approach's
    height plus 2 cm (the room it came down through); tilts: how far (rad below level) a gripper
    holding an object from above may be turned toward level where the downward gripper does not
    fit over a spot inside a receptacle (`PlaceInSkill`), tried in order; other_spots: where the
    way over the first reachable spot and down onto it is not clear, try the next reachable
    spots before the first one's fall-back."""

    cell: float = 0.02
    footprint: float = 0.06
    edge_margin: float = 0.05
    release_height: float = 0.015
    reach: float = 0.55
    max_level_height: float = 1.1
    landing_tolerance: float = 0.06
    standing: float = 0.015
    held_above: float = 0.1
    looks: int = 2
    approach_heights: tuple[float, ...] = (0.1,)
    rise: float = 0.12
    tilts: tuple[float, ...] = (0.9, 0.6, 0.3, 0.0)
    other_spots: bool = True

    def __post_init__(self) -> None:
        if min(self.cell, self.footprint, self.reach) <= 0 or self.edge_margin < 0:
            raise ValueError("place sizes must be positive")
        if self.looks < 1:
            raise ValueError(f"looks must be at least 1, got {self.looks}")
        if not self.approach_heights or min(self.approach_heights) <= 0 or self.rise <= 0:
            raise ValueError(f"approach heights and rise must be positive, got {self.approach_heights}, {self.rise}")


# How far (m) above a set-down object's top the points over its spot start to count as obstacles.
OVER_SPOT_MARGIN = 0.05


def surface_levels(points: np.ndarray, min_share: float = 0.08) -> list[float]:
    """Heights (m) of the horizontal levels in a surface's points, highest first."""
    if len(points) == 0:
        return []
    z = points[:, 2]
    bins = np.arange(z.min() - 0.01, z.max() + 0.02, 0.01)
    counts, edges = np.histogram(z, bins=bins)
    threshold = max(10, min_share * counts.max())
    levels = []
    for i in np.argsort(-counts):
        if counts[i] < threshold:
            break
        centre = 0.5 * (edges[i] + edges[i + 1])
        if all(abs(centre - level) > 0.05 for level in levels):
            levels.append(float(centre))
    refined = []
    for level in levels:
        near = z[np.abs(z - level) < 0.015]
        refined.append(float(np.median(near)))
    return sorted(refined, reverse=True)


def free_spots(level_points: np.ndarray, obstacles: np.ndarray, height: float, config: PlaceConfig
               ) -> np.ndarray:
    """Centres (x, y) of raster cells on a level with room for the object."""
    xy = level_points[:, :2]
    lo = xy.min(axis=0) - config.cell
    shape = tuple(np.ceil((xy.max(axis=0) + config.cell - lo) / config.cell).astype(int) + 1)
    support = np.zeros(shape, dtype=bool)
    idx = np.floor((xy - lo) / config.cell).astype(int)
    support[idx[:, 0], idx[:, 1]] = True
    support = ndimage.binary_closing(support, iterations=2)
    blocked = np.zeros(shape, dtype=bool)
    above = obstacles[(obstacles[:, 2] > height + config.standing) & (obstacles[:, 2] < height + 0.35)]
    if len(above):
        oi = np.floor((above[:, :2] - lo) / config.cell).astype(int)
        keep = (oi[:, 0] >= 0) & (oi[:, 0] < shape[0]) & (oi[:, 1] >= 0) & (oi[:, 1] < shape[1])
        blocked[oi[keep, 0], oi[keep, 1]] = True
    inside = ndimage.distance_transform_edt(support) * config.cell > config.edge_margin + config.footprint
    clear = ndimage.distance_transform_edt(~blocked) * config.cell > config.footprint
    cells = np.argwhere(inside & clear)
    return lo + (cells + 0.5) * config.cell


class PlaceOnSkill:
    verb = "place_on"

    def __init__(self, config: PlaceConfig | None = None) -> None:
        self.config = config or PlaceConfig()

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._run(ctx, argument))

    def _run(self, ctx: SkillContext, surface: str) -> dict:
        check_holding(ctx)
        spots, height, scene, structure = self._find_spots(ctx, surface)
        target_z = height + ctx.state.held_drop + self.config.release_height
        side = ctx.state.held_side
        goals = [np.array([x, y, target_z]) for x, y in spots]
        # The held object swings with the gripper: a column from its bottom to (taken from the
        # side) ``held_above`` over the grasp, so that it does not strike a shelf's edge or a wall.
        payload = Payload(ctx.state.held_drop, self.config.held_above if side else 0.0)
        # What stands over the spot above the held object's top, once set down, is in the way.
        over = height + ctx.state.held_drop + ctx.state.held_top + OVER_SPOT_MARGIN
        # Spots in turn until one has a clear way over it and down onto it (traced: the gripper's
        # body came down on a basket 19 cm from the first spot); where none has, the first
        # reachable spot's fall-back (`_lowered`).
        left = list(range(len(spots)))
        first = None
        found = None
        while left:
            try:
                i, reached = reach_first(ctx, [goals[j] for j in left], side, None if side else finger_closing(ctx))
            except SkillFailure:
                if first is None:
                    raise
                break
            k = left.pop(i)
            target = replace(reached, gripper=ctx.robot.proprioception().joints.gripper)
            obstacles = np.concatenate([approach_obstacles(ctx, scene, spots[k], top=over), structure])
            first = first or (k, target, obstacles)
            found = self._approach_pose(ctx, target, obstacles, payload)
            if found is not None or not self.config.other_spots:
                break
        tilted = False
        if found is None:
            k, target, obstacles = first
            target, found, tilted = self._lowered(ctx, goals[k], target, obstacles, payload)
        check_still_held(ctx, "while moving into position")
        spot = spots[k]
        height_used, above = found
        approach = ctx.arm.move_to(above, obstacles, gripper=GRIPPER_CLOSED, payload=payload)
        if not approach.success:
            raise SkillFailure(FailureKind.UNREACHABLE, approach.reason)
        # A side grasp can give way while the arm swings the object over (a bottle slid out of the
        # pads on the way into a fridge): releasing nothing is no placing.
        check_still_held(ctx, "on the way over the spot")
        if not ctx.arm.move_to(target, None, gripper=GRIPPER_CLOSED).success:
            # Lowering stops early when the object lands on the surface sooner than its estimated
            # height said (the camera sees only its top): that is contact, not failure.
            lift = ctx.robot.proprioception().joints.lift
            if not 0.0 <= lift - target.lift <= self.config.landing_tolerance:
                raise SkillFailure(FailureKind.BLOCKED, "could not lower the object onto the surface")
        held = let_go(ctx, target, back_out=side or tilted, rise=min(self.config.rise, height_used + 0.02),
                      retract=len(structure) > 0)
        return {"placed": held, "spot": [float(spot[0]), float(spot[1]), float(height)]}

    def _find_spots(self, ctx: SkillContext, surface: str, count: int = 8, spacing: float = 0.06
                    ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        """Up to ``count`` free spots on the surface (at least ``spacing`` apart, nearest the arm's
        comfortable reach first), their height, the rest of the scene's points, and the surface's
        own points the arm must keep clear of (`_structure`). Each look is
        aimed where the surface was believed to be before the first (a look's detections move
        that belief, toward a fridge's door when they missed its inside)."""
        guess = believed_position(ctx, surface)
        for _ in range(self.config.looks):
            points, scene, base = self._surface_points(ctx, surface, guess)
            # The robot's own arm and the object it holds are no obstacles on the surface: they move.
            scene = scene[~ctx.world_model.occupancy.self_mask(scene, ctx.robot.proprioception().joints)]
            found = self._level_spots(points, np.concatenate([scene, points]))
            if found is not None:
                break
        else:
            raise SkillFailure(FailureKind.NO_ROOM, f"no free flat space found on {surface!r}")
        spots, height = found
        arm_dir = arm_direction(base[2])
        preferred = base[:2] + self.config.reach * arm_dir
        chosen: list[np.ndarray] = []
        for k in np.argsort(np.linalg.norm(spots - preferred, axis=1)):
            if all(np.linalg.norm(spots[k] - c) >= spacing for c in chosen):
                chosen.append(spots[k])
                if len(chosen) == count:
                    break
        return np.array(chosen), height, scene, self._structure(points, height)

    def _structure(self, points: np.ndarray, height: float) -> np.ndarray:
        """The surface's points that are obstacles to the arm: none for a surface (what stands
        on it is in the scene)."""
        return np.zeros((0, 3))

    def _approach_pose(self, ctx: SkillContext, target: JointState, obstacles: np.ndarray, payload: Payload
                       ) -> tuple[float, JointState] | None:
        """The first of the approach heights (m) whose pose over the target the arm reaches
        clear of ``obstacles`` from where it is, and lowers the object from onto the target
        clear of them too, and that pose; None when none is clear."""
        now = ctx.robot.proprioception().joints
        for h in self.config.approach_heights:
            above = held_over(target, h)
            if (ctx.arm.first_clear_order(now, above, obstacles, payload) is not None
                    and ctx.arm.first_clear_order(above, target, obstacles, payload) is not None):
                return h, above
        return None

    def _lowered(self, ctx: SkillContext, goal: np.ndarray, target: JointState, obstacles: np.ndarray,
                 payload: Payload) -> tuple[JointState, tuple[float, JointState], bool]:
        """Where no approach over ``target`` is clear: the target, its approach and whether the
        gripper is tilted. On a surface, the lowest approach as it is (its move reports the
        blocked motion)."""
        h = self.config.approach_heights[-1]
        return target, (h, held_over(target, h)), False

    def _usable_level(self, points: np.ndarray, level: np.ndarray, height: float) -> bool:
        """Any level of a surface will do for place_on."""
        return True

    def _surface_points(self, ctx: SkillContext, surface: str, guess: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The surface's points and the rest of the scene (odometry frame) from a look toward
        ``guess``, and the base pose they were seen from."""
        obs, detections = find_in_view(ctx, surface, guess, radius=1.0)
        if not detections:
            raise SkillFailure(FailureKind.NOT_FOUND, f"{surface!r} is not visible from here")
        mask = np.zeros(obs.head.shape, dtype=bool)
        for d in detections:
            mask |= d.mask
        points = deproject(obs.head, mask=mask, max_range=3.0).xyz.astype(float)
        scene = deproject(obs.head, mask=~mask, max_range=3.0).xyz.astype(float)
        return points, scene, np.array(obs.proprio.base_pose)

    def _level_spots(self, points: np.ndarray, everything: np.ndarray) -> tuple[np.ndarray, float] | None:
        """Free spots on the highest usable level of the surface's ``points`` and its height;
        ``everything`` seen is what may stand on it."""
        for height in surface_levels(points):
            if height > self.config.max_level_height:
                continue
            level = points[np.abs(points[:, 2] - height) < 0.015]
            if len(level) < 30 or not self._usable_level(points, level, height):
                continue
            spots = free_spots(level, everything, height, self.config)
            if len(spots):
                return spots, height
        return None
