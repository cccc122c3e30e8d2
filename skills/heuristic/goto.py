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

The pieces: the search's state and frontiers (`skills.heuristic.goto_search`), the arrival before
a receptacle's front (`skills.heuristic.goto_front`) and before the person's hand
(`skills.heuristic.goto_hand`), the poses they stand and look from (`skills.heuristic.goto_poses`)
and the settings (`skills.heuristic.goto_config`).
"""

from __future__ import annotations

import contextlib

import numpy as np

from perception.maps import hidden_at
from planner.vocabulary import VOCABULARY, Kind
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.heuristic.finding import find_in_view, look_from_farther
from skills.heuristic.goto_config import GotoConfig
from skills.heuristic.goto_front import ReceptacleFront
from skills.heuristic.goto_hand import PersonHand
from skills.heuristic.goto_poses import closest_reachable, spread
from skills.heuristic.goto_search import SearchState, next_frontier
from skills.heuristic.inspection import look_at_surface, next_inspection
from skills.looking import look_around
from skills.motion.base_planner import GridMap
from skills.motion.standoff import in_reach, rank_standoffs
from skills.navigation import drive_to
from skills.stowing import stow_arm, tuck_held, untuck_held


class GotoSkill:
    verb = "goto"

    def __init__(self, config: GotoConfig | None = None) -> None:
        self.config = config or GotoConfig()
        self._front = ReceptacleFront(self.config)
        # How goto arrives at a target of each kind, in turn, with the details key each reports under.
        self._arrivals = (("front", self._front), ("hand", PersonHand(self.config)))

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
        """Search until ``target`` is mapped and a closer look confirms it there, then arrive
        (see the module docstring); back at a receptacle the agent opened, before its front."""
        if target in ctx.state.opened and target in ctx.state.fronts and self._front.wants(target):
            details = self._front.back_to_open(ctx, target)
            if details is not None:
                return details
        look_around(ctx, [target])
        search = SearchState()
        while True:
            here = np.array(ctx.robot.proprioception().base_pose[:2])
            found = ctx.world_model.best_instance(target, here, search.put_off(self.config.retry_after))
            if found is not None:
                details = self._try_instance(ctx, target, found, search)
                if details is not None:
                    return details
                continue
            goal, surface = self._next_place_to_look(ctx, search)
            if goal is None:
                if search.retry_stale(self.config.retry_after):
                    continue
                details = self._revisit_doubted(ctx, target, search.revisited)
                if details is not None:
                    return details
                if search.revisited and search.revisited[-1] is not None:
                    continue
                raise self._not_found(target, search)
            self._look_from(ctx, target, goal, surface, search)

    def _try_instance(self, ctx: SkillContext, target: str, found, search: SearchState) -> dict | None:
        """Approach a mapped instance of ``target``: goto's details when the closer look confirms
        it; None when it was put off (its approach unreachable for now) or rejected (not there)."""
        try:
            details = self._approach(ctx, target, found.position)
        except SkillFailure as failure:
            if failure.kind != FailureKind.UNREACHABLE:
                raise
            search.deferred[found.id] = (search.visited, failure)
            return None
        if details is not None:
            return self._arrived(ctx, target, details)
        ctx.world_model.reject(found.id)
        return None

    def _next_place_to_look(self, ctx: SkillContext, search: SearchState
                            ) -> tuple[tuple[float, float, float] | None, np.ndarray | None]:
        """The pose to look from next and, for an inspection, the surface point to look at: the
        nearest frontier while ``max_frontiers`` allow, else the next furniture top to inspect;
        (None, None) when neither is left."""
        explored = search.visited - search.inspected
        goal = None if explored >= self.config.max_frontiers else next_frontier(ctx, self.config, search.tried)
        surface = None
        if goal is None and search.inspected < self.config.inspection.max_inspections:
            planner = base_planner(ctx, self.config.navigation.planner)
            goal, surface = next_inspection(ctx, planner, search.surfaces, self.config.inspection) or (None, None)
        return goal, surface

    def _look_from(self, ctx: SkillContext, target: str, goal: tuple[float, float, float],
                   surface: np.ndarray | None, search: SearchState) -> None:
        """Drive to ``goal`` (as near as the drive gets) and look around there, or at ``surface``."""
        with contextlib.suppress(SkillFailure):
            drive_to(ctx, goal, self.config.navigation, [target])
        search.visited += 1
        if surface is None:
            look_around(ctx, [target])
        else:
            search.inspected += 1
            look_at_surface(ctx, surface, [target], self.config.inspection)

    def _not_found(self, target: str, search: SearchState) -> SkillFailure:
        """Why the search ends without ``target``: the last put-off approach's failure, else not found."""
        explored = search.visited - search.inspected
        if search.deferred:
            last = next(reversed(search.deferred.values()))[1]
            return SkillFailure(last.kind, last.detail)
        if explored >= self.config.max_frontiers:
            return SkillFailure(FailureKind.NOT_FOUND,
                                f"{target!r} not seen after exploring {explored} frontiers"
                                f" and inspecting {search.inspected} surfaces")
        return SkillFailure(FailureKind.NOT_FOUND, f"{target!r} not seen and no reachable frontier or surface"
                            f" to inspect is left ({search.inspected} inspected)")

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
        for key, arrival in self._arrivals:
            if arrival.wants(target):
                details[key] = arrival.stand_before(ctx, target)
        return details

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
            for candidate in spread(candidates, self.config.standoff_tries):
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
            closer = closest_reachable(planner, position, pose_now)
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
