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

from perception.pointcloud import PointCloud, deproject, voxelize
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.failures import FailureKind
from skills.heuristic.finding import believed_position, find_in_view
from skills.heuristic.grasping import GraspConfig, side_pointings, solve_side
from skills.heuristic.pick import FIXED_BASE_IK, PickConfig, reach_first
from skills.heuristic.ways_in import LIFT_TOP, pre_grasp
from skills.looking import NEAR_FLOOR_POSES, observe_views
from skills.motion.arm import Payload
from skills.motion.standoff import arm_direction
from skills.stowing import stow_arm
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand
from worlds.joint_limits import LIFT_RANGE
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


def finger_closing(ctx: SkillContext) -> np.ndarray:
    """The horizontal direction the fingers close along now (unit, odometry frame)."""
    frames = ctx.ik.kin.frame_poses(ctx.robot.proprioception().joints,
                                    ("link_gripper_fingertip_left", "link_gripper_fingertip_right"))
    axis = frames["link_gripper_fingertip_left"][:2, 3] - frames["link_gripper_fingertip_right"][:2, 3]
    return axis / max(np.linalg.norm(axis), 1e-9)


def check_holding(ctx: SkillContext) -> None:
    """Fail before placing when nothing is held, or what was held has slipped out."""
    if ctx.state.held is None:
        raise SkillFailure(FailureKind.NOT_HELD, "pick something up first")
    check_still_held(ctx, "before placing")


def check_still_held(ctx: SkillContext, when: str) -> None:
    """Fail (and forget the object) when the fingers have closed on nothing: the object was lost
    on the way, and what the plan does next must start from picking it up again. Wherever the
    map saw it before, it is not there now (it was in the gripper): those sightings are dropped,
    and the floor around the base is looked at, where it most likely fell, so that a new search
    starts from there."""
    width = ctx.robot.proprioception().gripper_width
    if width < PickConfig().held_width:
        lost = ctx.state.held
        ctx.state.held = None
        ctx.state.held_side = False
        if lost is not None:
            ctx.world_model.instances.retire(lost)
            observe_views(ctx, NEAR_FLOOR_POSES, [lost])
        raise SkillFailure(FailureKind.GRASP_LOST, f"the {lost} slipped out of the gripper {when} "
                           f"(finger gap {width * 1000:.0f} mm)")


def held_over(target: JointState, height: float) -> JointState:
    """Where the held object waits before it is lowered onto ``target``: ``height`` (m) above
    it (`ways_in.pre_grasp`: the lift raised, or along the arm where the lift has no room)."""
    return pre_grasp(target, PickConfig(grasp=GraspConfig(approach_height=height)))


def let_go(ctx: SkillContext, target: JointState, back_out: bool, rise: float, retract: bool) -> str | None:
    """Open the fingers at ``target`` and withdraw: first 12 cm back along the arm when
    ``back_out`` (the gripper points along it: held from the side or tilted, a straight rise
    would drag the object), then ``rise`` (m) up, then, when ``retract`` (inside a receptacle),
    out along the arm before the wrist folds, which would sweep its sides; then stowed.
    Returns what was held."""
    ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.2)
    held = ctx.state.held
    ctx.state.held, ctx.state.held_side = None, False
    if back_out:
        ctx.arm.move_to(replace(ctx.robot.proprioception().joints, arm=max(0.0, target.arm - 0.12)), None,
                        gripper=GRIPPER_OPEN)
    ctx.arm.move_to(replace(ctx.robot.proprioception().joints, lift=min(LIFT_RANGE[1], target.lift + rise)), None,
                    gripper=GRIPPER_OPEN)
    if retract:
        ctx.arm.move_to(replace(ctx.robot.proprioception().joints, arm=0.0), None, gripper=GRIPPER_OPEN)
    stow_arm(ctx)
    return held


def sparse_points(xyz: np.ndarray, voxel: float = 0.02) -> np.ndarray:
    """``xyz`` (odometry frame) de-duplicated on a ``voxel`` (m) grid: what the arm's collision
    check needs, at a fraction of the points."""
    if not len(xyz):
        return np.zeros((0, 3))
    return voxelize(PointCloud(xyz, np.zeros_like(xyz, dtype=np.uint8), "odom"), voxel,
                    backend="numpy").xyz.astype(float)


def approach_obstacles(ctx: SkillContext, scene: np.ndarray, spot: np.ndarray, top: float | None = None
                       ) -> np.ndarray:
    """The scene at 2 cm, without the robot's own points, the held object (a column around the
    grasp centre, from the object's bottom up) and the column above the spot, up to ``top`` (m)
    when given: what hangs over the spot higher than that is in the arm's way (traced: the
    column took out the front edge of a cabinet's top over the shelf spot, the detector's eroded
    mask had left it out of the cabinet's points, and the wrist struck it on the way in)."""
    sparse = sparse_points(scene)
    joints = ctx.robot.proprioception().joints
    own = ctx.world_model.occupancy.self_mask(sparse, joints)
    grasp = ctx.ik.forward(joints)[:3, 3]
    held = ((np.linalg.norm(sparse[:, :2] - grasp[:2], axis=1) < 0.08)
            & (sparse[:, 2] > grasp[2] - ctx.state.held_drop - 0.03) & (sparse[:, 2] < grasp[2] + 0.25))
    far = np.linalg.norm(sparse[:, :2] - spot[:2], axis=1) > 0.12
    if top is not None:
        far |= sparse[:, 2] > top
    return sparse[~own & ~held & far]


# A receptacle's inner level: at least INNER_MIN_POINTS of its points lie over the level's extent
# (plus INNER_MARGIN, m) and more than INNER_CLEARANCE (m) above it.
INNER_MARGIN = 0.02
INNER_CLEARANCE = 0.05
INNER_MIN_POINTS = 30
# How far (m) around a spot inside a receptacle the map's obstacle tops count as its roof.
ROOF_RADIUS = 0.35
# How far (m) above a set-down object's top the points over its spot start to count as obstacles.
OVER_SPOT_MARGIN = 0.05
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
            from skills.heuristic.drawer_place import place_in_drawer  # it builds on this module

            check_holding(ctx)
            return place_in_drawer(ctx, surface)
        return super()._run(ctx, surface)
