"""goto(X): search until X is seen, then drive to a standoff pose facing it.

Search is frontier exploration: look all around, and if X is not among the
detections, drive to the nearest reachable frontier of the explored map and
look again. When no frontier is left, it looks from nearer at the furniture tops
seen only from afar (`skills.heuristic.inspection`), and instances whose approach
was put off get one last try. Once X is mapped, the standoff pose puts X within
the arm's reach on the arm side (never through a wall, for an object):
`skills.motion.standoff.rank_standoffs` scores free poses around X by reach
(farther out for high points, which are taken from the side; for an object to be
picked up, poses the arm cannot grasp it from come last), clearance and
directness, and when the drive to the best one cannot be planned the next
distinct ones are tried. A final look from there refines X's position
for the skill that follows; when X is hidden there (the depth at its pixel lies in
front of it: an object under a shelf's next level), the look is taken from farther out on
the same line and the robot comes back. Holding something level from the side, the robot
drives with it turned to point backwards, over the base's rear corner, and turns it back on
arrival (`skills.stowing.tuck_held`).

For box-like receptacles (``front_targets``: fridge, cabinet, drawers) the standoff is then
moved before the receptacle's front (`skills.heuristic.fronts`): a head scan with the detector's
mask finds the side with a handle and free floor, and the robot stands ``front_distances`` out
from its centre with the arm toward it (the paper's standoff p - d v facing v, with v the
front's inward normal). When the sides in view show no handle, it looks from before an unseen
side with free floor, at most ``front_looks`` times, and otherwise stays where it is (the
details say so). This is what the learned skills that follow were demonstrated from. Back at a
receptacle it opened, the robot stands before the front remembered from that visit: the open
door now hides the handle the search looks for.

For the person (``person_target``) the standoff is then moved before the held-out hand, where
`take_from_human` and `hand_over` work: a head scan with the detector's mask finds the palm
(`skills.heuristic.handover.hand_spots`); when the body hides it, the robot looks from the
person's other sides (``hand_looks``, ``hand_look_distance`` out), and once the palm is seen it
stands where the palm is within reach, as for any point. The palm becomes the goto target's
position.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

from perception.maps import hidden_at
from perception.scan import HeadScanConfig
from planner.vocabulary import VOCABULARY, Kind
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.heuristic.finding import FARTHER_LOOKS, HIDDEN_TOLERANCE, find_in_view, look_from_farther
from skills.heuristic.fronts import FrontConfig, face_candidates, unseen_open_faces
from skills.heuristic.handover import HandOverConfig, hand_spots
from skills.heuristic.inspection import InspectionConfig, look_at_surface, next_inspection
from skills.looking import look_around, masked_scan
from skills.motion.base_planner import BasePlanner, GridMap
from skills.motion.standoff import StandoffConfig, StandoffSearchConfig, facing_yaw, in_reach, rank_standoffs
from skills.navigation import NavigationConfig, drive_to
from skills.stowing import stow_arm, tuck_held, untuck_held


@dataclass(frozen=True)
class GotoConfig:
    """max_frontiers: frontiers visited before giving up; confirm_radius: how near (m) a close look
    must see X to its mapped position to confirm it; confirm_looks: how many close looks must
    see it, of at most two more (with the default noise a false detection on the same object
    twice is rarer than 1 in 400; the detector's 10% misses leave a real object seen fewer than
    two times in four about 1 in 270 times); retry_after: frontiers explored before an instance
    whose approach failed is tried again; standoff: the fixed-distance standoff
    settings of `choose_standoff` (kept for callers; goto itself uses ``search``);
    min_frontier_distance: frontiers closer than this (m) are not worth a drive; search: the
    reach-aware standoff search; standoff_tries: how many of its best candidates are tried in
    turn when the drive to one cannot be planned; inspection: the look at furniture tops seen only
    from afar once no frontier is left (`skills.heuristic.inspection`); open_door_shifts: how far
    (m) along the front, away from the hinge, the return to a door the agent opened may stand
    when the swung door covers every pose straight before the front's centre (those that keep
    the arm's line 10 cm inside the opening); inside_depth: how far (m) behind an opened door's
    front the return to it takes the receptacle to be (where the next skill looks)."""

    max_frontiers: int = 12
    confirm_radius: float = 0.35
    confirm_looks: int = 2
    retry_after: int = 3
    standoff: StandoffConfig = StandoffConfig()
    search: StandoffSearchConfig = StandoffSearchConfig()
    standoff_tries: int = 3
    navigation: NavigationConfig = NavigationConfig()
    min_frontier_distance: float = 0.8
    front_targets: tuple[str, ...] = ("fridge", "cabinet", "drawer", "chest of drawers")
    front_distances: tuple[float, ...] = (0.8, 0.7, 0.9, 1.0, 0.6)
    front_looks: int = 2
    open_door_shifts: tuple[float, ...] = (0.1, 0.2)
    inside_depth: float = 0.25
    tuck_held: bool = True
    farther_looks: tuple[float, ...] = FARTHER_LOOKS
    hidden_tolerance: float = HIDDEN_TOLERANCE
    front: FrontConfig = FrontConfig()
    scan: HeadScanConfig = HeadScanConfig()
    person_target: str = "human"
    hand_looks: int = 3
    hand_look_distance: float = 1.1
    hand: HandOverConfig = HandOverConfig()
    inspection: InspectionConfig = InspectionConfig()

    def __post_init__(self) -> None:
        if self.max_frontiers < 0:
            raise ValueError("max_frontiers must be >= 0")
        if not 1 <= self.confirm_looks <= 2:
            raise ValueError(f"confirm_looks must be 1 or 2, got {self.confirm_looks}")


class GotoSkill:
    verb = "goto"

    def __init__(self, config: GotoConfig | None = None) -> None:
        self.config = config or GotoConfig()

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._run(ctx, argument))

    def _run(self, ctx: SkillContext, target: str) -> dict:
        stow_arm(ctx, holding=ctx.state.held is not None)
        tucked = tuck_held(ctx) if self.config.tuck_held else None
        try:
            details = self._search_and_approach(ctx, target)
        finally:
            untucked = tucked is not None and untuck_held(ctx, tucked)
        if tucked is not None:
            details["held_tucked"] = {"from_yaw": tucked, "untucked": untucked}
        return details

    def _search_and_approach(self, ctx: SkillContext, target: str) -> dict:
        if target in ctx.state.opened and target in ctx.state.fronts and self._wants_front(target):
            details = self._back_to_open_front(ctx, target)
            if details is not None:
                return details
        look_around(ctx, [target])
        visited = 0
        tried: list[np.ndarray] = []
        # Instances whose approach failed -> (places looked from by then, the failure): passed
        # over until ``retry_after`` more frontiers or surfaces have been looked from (a false
        # detection in a corner must not end the search; a real object's floor may be mapped by then).
        deferred: dict[int, tuple[int, SkillFailure]] = {}
        retried: set[int] = set()
        surfaces: list[np.ndarray] = []
        revisited: list[int | None] = []
        inspected = 0
        while True:
            skip = [i for i, (at, _) in deferred.items() if visited < at + self.config.retry_after]
            found = ctx.world_model.best_instance(target, np.array(ctx.robot.proprioception().base_pose[:2]), skip)
            if found is not None:
                try:
                    details = self._approach(ctx, target, found.position)
                except SkillFailure as failure:
                    if failure.kind != FailureKind.UNREACHABLE:
                        raise
                    deferred[found.id] = (visited, failure)
                    continue
                if details is not None:
                    return self._arrived(ctx, target, details)
                ctx.world_model.reject(found.id)
                continue
            explored = visited - inspected
            goal = None if explored >= self.config.max_frontiers else self._next_frontier(ctx, tried)
            surface = None
            if goal is None and inspected < self.config.inspection.max_inspections:
                planner = base_planner(ctx, self.config.navigation.planner)
                goal, surface = next_inspection(ctx, planner, surfaces, self.config.inspection) or (None, None)
            if goal is None:
                stale = [i for i, (at, _) in deferred.items() if at < visited and i not in retried]
                if stale:
                    # The map has grown since these were put off: each gets one last try.
                    retried.update(stale)
                    deferred.update({i: (visited - self.config.retry_after, deferred[i][1]) for i in stale})
                    continue
                details = self._revisit_doubted(ctx, target, revisited)
                if details is not None:
                    return details
                if revisited and revisited[-1] is not None:
                    continue
                if deferred:
                    last = next(reversed(deferred.values()))[1]
                    raise SkillFailure(last.kind, last.detail)
                if explored >= self.config.max_frontiers:
                    raise SkillFailure(FailureKind.NOT_FOUND,
                                       f"{target!r} not seen after exploring {explored} frontiers"
                                       f" and inspecting {inspected} surfaces")
                raise SkillFailure(FailureKind.NOT_FOUND, f"{target!r} not seen and no reachable frontier or surface"
                                   f" to inspect is left ({inspected} inspected)")
            with contextlib.suppress(SkillFailure):
                drive_to(ctx, goal, self.config.navigation, [target])
            visited += 1
            if surface is None:
                look_around(ctx, [target])
            else:
                inspected += 1
                look_at_surface(ctx, surface, [target], self.config.inspection)

    def _revisit_doubted(self, ctx: SkillContext, target: str, revisited: list[int | None]) -> dict | None:
        """With nothing left to search: approach the best instance of ``target`` not yet
        revisited that the map doubts or had rejected (traced: a sponge beside which two picks
        were blocked was missed in the looks around them, became doubtful, and the search that
        followed found it nowhere). Appends its id to ``revisited`` (None when there is none
        left); goto's details when the closer look confirms it, else None."""
        here = np.array(ctx.robot.proprioception().base_pose[:2])
        candidate = ctx.world_model.best_instance(target, here, skip=[i for i in revisited if i is not None],
                                                  doubted=True)
        revisited.append(None if candidate is None else candidate.id)
        if candidate is None:
            return None
        ctx.world_model.rejected.discard(candidate.id)
        try:
            details = self._approach(ctx, target, candidate.position)
        except SkillFailure as failure:
            if failure.kind != FailureKind.UNREACHABLE:
                raise
            return None
        if details is None:
            ctx.world_model.reject(candidate.id)
            return None
        return self._arrived(ctx, target, {**details, "revisited_doubtful": True})

    def _arrived(self, ctx: SkillContext, target: str, details: dict) -> dict:
        """goto's details once the closer look confirmed ``target``: before a receptacle's front,
        or the person's hand, the base moves on there."""
        if self._wants_front(target):
            details["front"] = self._stand_before_front(ctx, target)
        if target == self.config.person_target:
            details["hand"] = self._stand_before_hand(ctx, target)
        return details

    def _wants_front(self, target: str) -> bool:
        return target in self.config.front_targets or target.split()[-1] in self.config.front_targets

    def _stand_before_front(self, ctx: SkillContext, target: str) -> dict:
        """Find the receptacle's front and stand before it (see the module docstring)."""
        cfg = self.config
        looked: list[list[float]] = []
        for look in range(cfg.front_looks + 1):
            xyz, _ = masked_scan(ctx, target, cfg.scan)
            planner = base_planner(ctx, cfg.navigation.planner)
            try:
                faces = face_candidates(xyz, ctx.world_model.obstacles(), ctx.robot.proprioception().base_pose[:2],
                                        cfg.front)
            except ValueError as err:
                return {"found": False, "reason": str(err), "looked_from": looked}
            front = next((f for f in sorted(faces, key=lambda f: -f.handle_points) if f.is_front(cfg.front)), None)
            if front is not None:
                ctx.state.fronts[target] = (front.centre, front.normal)
                pose = self._free_pose_before(ctx, planner, front.centre, front.normal, cfg.front_distances, target)
                if pose is None:
                    return {"found": True, "moved": False, "reason": "no free pose before the front",
                            "normal": list(front.normal), "looked_from": looked}
                return {"found": True, "moved": True, "standoff": list(pose), "centre": list(front.centre),
                        "normal": list(front.normal), "handle_points": front.handle_points, "looked_from": looked}
            if look == cfg.front_looks:
                break
            looks = (look_poses_before(f.centre, f.normal) for f in unseen_open_faces(faces, cfg.front))
            pose = next((p for poses in looks if (p := self._drive_to_first(ctx, planner, poses, target)) is not None),
                        None)
            if pose is None:
                break
            looked.append(list(pose))
        return {"found": False, "reason": "no side in view has a handle and free floor", "looked_from": looked}

    def _stand_before_hand(self, ctx: SkillContext, target: str) -> dict:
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
        return self._drive_to_first(ctx, base_planner(ctx, self.config.navigation.planner), poses,
                                    self.config.person_target)

    def _approach_point(self, ctx: SkillContext, target: str, point: np.ndarray) -> bool:
        """Stand where ``point`` is within the arm's reach, unless it already is; whether the base moved."""
        here = ctx.robot.proprioception().base_pose
        if in_reach(here, point, out_range=(0.3, 0.75), along_limit=0.3):
            return False
        planner = base_planner(ctx, self.config.navigation.planner, here)
        candidates = rank_standoffs(planner, (float(point[0]), float(point[1])), here, self.config.search,
                                    height=float(point[2]))
        poses = [c.pose for c in _spread(candidates, self.config.standoff_tries)]
        return self._drive_to_first(ctx, planner, poses, target) is not None

    def _walls(self, ctx: SkillContext, target: str, z: float) -> GridMap | None:
        """What the arm cannot reach through to ``target``, for an object (to take, or to pour
        into or set something on); None for furniture and the person, whose mapped position lies
        inside their own tall outline."""
        if Kind.MOVABLE not in VOCABULARY.kinds_of(target):
            return None
        search = self.config.search
        return ctx.world_model.walls(search.wall_height, search.wall_heights(z))

    @staticmethod
    def _to_grasp(ctx: SkillContext, target: str) -> bool:
        """Whether the robot goes to ``target`` to pick it up: an object, approached with an
        empty gripper (holding something, it goes to an object to pour into it or put on it)."""
        return ctx.state.held is None and Kind.MOVABLE in VOCABULARY.kinds_of(target)

    def _back_to_open_front(self, ctx: SkillContext, target: str) -> dict | None:
        """Stand before the front remembered from the visit that opened ``target`` (an open door
        hides the handle the front search looks for); None when no pose there can be reached."""
        centre, normal = ctx.state.fronts[target]
        look_around(ctx, [target])
        planner = base_planner(ctx, self.config.navigation.planner)
        door = ctx.state.doors.get(target)
        poses = open_front_poses(centre, normal, self.config.front_distances, door, self.config.open_door_shifts)
        pose = self._drive_to_first(ctx, planner, poses, target)
        if pose is None:
            return None
        details = {"standoff": list(pose), "front": {"found": True, "remembered": True, "centre": list(centre),
                                                     "normal": list(normal)}}
        if door is not None:
            # What comes next looks inside: at the middle of the opening, at the handle's height.
            # The mapped position is no guide: traced, with the door open it had moved onto the
            # door's end, and a look aimed there saw no shelf.
            inside = np.asarray(centre, dtype=float) - self.config.inside_depth * np.asarray(normal, dtype=float)
            ctx.state.target = target
            ctx.state.target_position = np.array([inside[0], inside[1], float(door.bar[2])])
            details["target_position"] = [float(v) for v in ctx.state.target_position]
        return details

    def _free_pose_before(self, ctx: SkillContext, planner: BasePlanner, centre, normal, distances, target: str):
        """Drive to the first free pose ``distances`` out from a face's ``centre`` along its
        ``normal``, arm toward it; the pose, or None when none is free or none can be driven to."""
        return self._drive_to_first(ctx, planner, open_front_poses(centre, normal, distances, None, ()), target)

    def _drive_to_first(self, ctx: SkillContext, planner: BasePlanner, poses, target: str):
        """Drive to the first of ``poses`` that is free on ``planner``'s map and that a path leads
        to; that pose, or None."""
        for pose in poses:
            if not planner.valid(*pose):
                continue
            try:
                drive_to(ctx, pose, self.config.navigation, [target])
            except SkillFailure as failure:
                if failure.kind != FailureKind.UNREACHABLE:
                    raise
                continue
            return pose
        return None

    def _next_frontier(self, ctx: SkillContext, tried: list[np.ndarray]) -> tuple[float, float, float] | None:
        """A pose on seen floor, in the robot's region, next to the nearest frontier worth
        visiting (frontiers touch the unknown, which the planner treats as blocked)."""
        here = ctx.robot.proprioception().base_pose
        planner = base_planner(ctx, self.config.navigation.planner, here)
        cells = np.argwhere(planner.region(here))
        if len(cells) == 0:
            return None
        spots = np.array(planner.grid.origin) + (cells + 0.5) * planner.grid.resolution
        options = []
        for f in ctx.world_model.frontiers():
            if np.linalg.norm(f - np.array(here[:2])) < self.config.min_frontier_distance:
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

    def _approach(self, ctx: SkillContext, target: str, position: np.ndarray) -> dict | None:
        """Drive to a standoff at ``position``; if the floor around it is not mapped yet, first
        drive as close as the map allows and look again. None when the target is not there on
        a close look (it was a false detection)."""
        pose = direction = None
        for _ in range(3):
            pose_now = ctx.robot.proprioception().base_pose
            if in_reach(pose_now, position, out_range=(0.3, 0.75), along_limit=0.3):
                pose, direction = pose_now, (0.0, 0.0)
                break
            planner = base_planner(ctx, self.config.navigation.planner, pose_now)
            candidates = rank_standoffs(planner, (float(position[0]), float(position[1])), pose_now,
                                        self.config.search, height=float(position[2]),
                                        grasp=self._to_grasp(ctx, target),
                                        walls=self._walls(ctx, target, float(position[2])))
            unreached: SkillFailure | None = None
            for candidate in _spread(candidates, self.config.standoff_tries):
                try:
                    drive_to(ctx, candidate.pose, self.config.navigation, [target])
                except SkillFailure as failure:
                    if failure.kind != FailureKind.UNREACHABLE:
                        raise
                    unreached = failure
                    continue
                pose, direction = candidate.pose, candidate.direction
                break
            if pose is not None:
                break
            if unreached is not None:
                raise SkillFailure(unreached.kind, unreached.detail)
            closer = _closest_reachable(planner, position, pose_now)
            if closer is None:
                raise SkillFailure(FailureKind.UNREACHABLE, f"no free floor to stand at near {target!r}")
            drive_to(ctx, closer, self.config.navigation, [target])
            look_around(ctx, [target])
            refined = ctx.world_model.best_instance(target, position)
            position = refined.position if refined is not None else position
        else:
            raise SkillFailure(FailureKind.UNREACHABLE, f"no free floor to stand at near {target!r}")
        obs, confirmed = self._confirm(ctx, target, position)
        farther = (not confirmed and obs is not None and Kind.MOVABLE in VOCABULARY.kinds_of(target)
                   and bool(hidden_at(obs.head, position, self.config.hidden_tolerance)))
        if farther:
            confirmed = self._confirm_from_farther(ctx, target, position)
        if not confirmed:
            return None
        final = np.mean([d.centroid for d in confirmed], axis=0)
        ctx.state.target = target
        ctx.state.target_position = np.array(final, dtype=float)
        return {"standoff": pose, "direction": direction, "target_position": [float(v) for v in final],
                "seen_from_farther": farther}

    def _confirm(self, ctx: SkillContext, target: str, position: np.ndarray):
        """The close looks at ``position`` (`find_in_view`): the last observation and the
        detections of the looks that saw ``target``, empty unless ``confirm_looks`` did."""
        return find_in_view(ctx, target, position, radius=self.config.confirm_radius,
                            tries=self.config.confirm_looks + 2, needed=self.config.confirm_looks)

    def _confirm_from_farther(self, ctx: SkillContext, target: str, position: np.ndarray) -> list:
        """The close looks again from ``farther_looks`` (`look_from_farther`) for ``target``
        hidden from the standoff; the confirming detections, or []. Traced (goto, unseen seed
        108): an apple 25 cm deep on a shelf's 0.43 m level, under the next level at 0.77 m, is
        seen by the 1.3 m high head from 1.3 m away and hidden from 0.66 m in."""
        return look_from_farther(ctx, target, position, self.config.farther_looks, self.config.navigation,
                                 lambda: self._confirm(ctx, target, position))[1]


def open_front_poses(centre, normal, distances: tuple[float, ...], door, shifts: tuple[float, ...]
                     ) -> list[tuple[float, float, float]]:
    """Poses to stand at on the return to a front, arm toward it: ``distances`` (m) out from its
    ``centre`` along its ``normal``; then, for a door the agent opened (``door``, a
    `skills.heuristic.doors.PerceivedDoor`, or None), the same moved ``shifts`` (m) along the
    front away from the hinge, those that keep the arm's line 10 cm inside the opening. Traced: a
    fridge door swung to 74 degrees stood over all five poses before the front's centre, and the
    return with the bottle found no front and no shelf."""
    yaw = facing_yaw(normal)
    c, n = np.asarray(centre, dtype=float), np.asarray(normal, dtype=float)
    offsets = [0.0] + ([] if door is None else [s for s in shifts if 0 < s <= door.width / 2 - 0.1])
    tangent = np.zeros(2) if door is None else np.asarray(door.tangent, dtype=float)
    return [(float(p[0]), float(p[1]), yaw) for s in offsets for d in distances
            for p in [c + d * n + s * tangent]]


def look_poses_before(centre, normal, distances: tuple[float, ...] = (1.0, 1.2, 0.8),
                      turns: tuple[float, ...] = (0.0, 0.4, -0.4, 0.7, -0.7)) -> list[tuple[float, float, float]]:
    """Poses to look at a face from: ``distances`` out from its ``centre`` along its ``normal``
    turned by each of ``turns`` (rad; within 0.7 the face is still seen face-on enough to judge,
    `FaceCandidate.seen`), the arm toward the centre; straight out first. The floor straight out
    may not be mapped yet (the planner takes unknown floor for blocked: a fridge approached
    from its side had no look pose at all), while the floor to one side is."""
    base = math.atan2(normal[1], normal[0])
    poses = []
    for turn in turns:
        u = (math.cos(base + turn), math.sin(base + turn))
        poses += [(float(centre[0] + d * u[0]), float(centre[1] + d * u[1]), facing_yaw(u)) for d in distances]
    return poses


def look_poses_around(body: np.ndarray, first_side: float, look: int, distance: float
                      ) -> list[tuple[float, float, float]]:
    """Poses ``distance`` from ``body`` (x, y) with the arm toward it, on other sides than
    ``first_side`` (the direction, from the body, of the first look): a quarter turn around for
    look 0, the other quarter for look 1, behind for look 2, then the remaining ones in turn
    (to try when the first cannot be reached)."""
    turns = (math.pi / 2, -math.pi / 2, math.pi)
    k = look % len(turns)
    poses = []
    for turn in turns[k:] + turns[:k]:
        normal = (math.cos(first_side + turn), math.sin(first_side + turn))
        poses.append((float(body[0] + distance * normal[0]), float(body[1] + distance * normal[1]),
                      facing_yaw(normal)))
    return poses


def _spread(candidates: list, n: int) -> list:
    """The best candidate, then the next best ones at least 0.3 m from those taken (a failed
    drive to one pose would fail to its neighbours too)."""
    out = []
    for c in candidates:
        if all(math.hypot(c.pose[0] - o.pose[0], c.pose[1] - o.pose[1]) >= 0.3 for o in out):
            out.append(c)
            if len(out) == n:
                break
    return out


def _closest_reachable(planner: BasePlanner, point: np.ndarray, here) -> tuple[float, float, float] | None:
    """A free pose in the robot's region as near ``point`` as possible but at least 0.7 m away,
    heading toward the point."""
    cells = np.argwhere(planner.region(here))
    if len(cells) == 0:
        return None
    spots = np.array(planner.grid.origin) + (cells + 0.5) * planner.grid.resolution
    d = np.linalg.norm(spots - np.asarray(point)[:2], axis=1)
    d[d < 0.7] = np.inf
    for k in np.argsort(d)[:200]:
        if not np.isfinite(d[k]):
            return None
        x, y = spots[k]
        pose = (float(x), float(y), float(math.atan2(point[1] - y, point[0] - x)))
        if planner.valid(*pose):
            return pose
    return None
