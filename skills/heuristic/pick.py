"""pick_up(X) and take_from_human(X): grasp X from above (or from the side), lift, check the fingers hold it.

X is located by looking at where goto left it and detecting it (`skills.heuristic.locating`);
its mask and depth give the grasps (`skills.heuristic.grasp_geometry`). Grasps are chosen by
what the arm can reach (`skills.heuristic.grasp_choice`): a top-down grasp first (a side grasp
first for tall objects, like a bottle), the other when IK cannot reach the first; when neither
reaches from where the base stands, nearby base poses at each grasp's comfortable distance are
tried (the arm reaches 0.12-0.64 m out pointing down, 0.45-0.9 m level;
`skills.heuristic.reaching`). The arm approaches along a collision-checked motion
(`skills.heuristic.ways_in`), makes the final move (down, or along the arm), closes and lifts as
high as what was seen above allows (`skills.heuristic.grasp_execution`,
`skills.heuristic.lifting`); the grasp is believed to have worked when the fingers stop short of
closing (something is between them). The world's success check judges it in evaluations.

This module holds the two skills: the pick taken again when the object slips while the arm
comes in, the other sides tried when no grasp can be made from here, and an object taken tilted
or on its axis set down nearer and taken again.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from planner.vocabulary import VOCABULARY
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.failures import FailureKind
from skills.heuristic.finding import believed_position
from skills.heuristic.grasp_execution import pick_object
from skills.heuristic.grasp_geometry import SIDE_MIN_HEIGHT, GraspConfig
from skills.heuristic.lifting import away_from, in_from_under
from skills.heuristic.locating import locate
from skills.heuristic.other_sides import other_side_standoffs
from skills.heuristic.pick_config import PickConfig
from skills.heuristic.ways_in import back_along_axis
from skills.motion.arm import LIFT_TOP
from skills.motion.standoff import arm_direction
from skills.navigation import drive_to
from skills.stowing import stow_arm
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand

# The shortest container of something (m, as its points show it) taken from the side, so it can
# be poured from: the side grasp then closes 5.5 cm above the bottom seen, 1.5 cm below the top.
SPILLABLE_SIDE_MIN_HEIGHT = SIDE_MIN_HEIGHT + 0.015


class PickUpSkill:
    verb = "pick_up"

    def __init__(self, config: PickConfig | None = None) -> None:
        self.config = config or PickConfig()

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._run(ctx, argument))

    def _run(self, ctx: SkillContext, name: str) -> dict:
        """A pick, stowed; taken once more when the object slips out of the fingers while the
        arm comes in (traced: a bowl taken by its wall 7.7 cm from its centre held through the
        lift and fell as the arm retracted), so that the skill reports what it holds."""
        if ctx.state.held is not None:
            raise SkillFailure(FailureKind.HANDS_FULL, f"already holding {ctx.state.held!r}")
        details = self._pick_and_stow(ctx, name)
        if self._still_held(ctx):
            return details
        self._let_go_of_nothing(ctx)
        try:
            details = {**self._pick_and_stow(ctx, name), "slipped_while_stowing": True}
        except SkillFailure as again:
            raise SkillFailure(again.kind, f"{again.detail} (taken again after the {name} slipped out of the gripper "
                               "while the arm came in)", **again.details) from None
        if self._still_held(ctx):
            return details
        self._let_go_of_nothing(ctx)
        raise SkillFailure(FailureKind.GRASP_LOST,
                           f"the {name} slipped out of the gripper while the arm came in, twice")

    def _still_held(self, ctx: SkillContext) -> bool:
        return ctx.robot.proprioception().gripper_width >= self.config.held_width

    @staticmethod
    def _let_go_of_nothing(ctx: SkillContext) -> None:
        """Open the fingers that closed on nothing and forget the object as held."""
        ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.0)
        ctx.state.held, ctx.state.held_side = None, False
        stow_arm(ctx)

    def _pick_and_stow(self, ctx: SkillContext, name: str) -> dict:
        points, obstacles = locate(ctx, name)
        config = self.config
        if name in VOCABULARY.spillable:
            # Held from above, the gripper's palm would cover the mouth: a container of something
            # is taken from the side, as a person would, so that it can be poured from. Traced: the
            # 9 cm cup of candies showed 7.7 cm of points (the eroded mask lost its bottom cm), was
            # too short for the usual side grasp, was taken from above and poured nothing.
            config = replace(config, grasp=replace(config.grasp, side_first_height=SIDE_MIN_HEIGHT,
                                                   side_min_object_height=SPILLABLE_SIDE_MIN_HEIGHT))
        try:
            details = pick_object(ctx, name, points, obstacles, config)
        except SkillFailure as failure:
            if failure.kind not in (FailureKind.BLOCKED, FailureKind.UNREACHABLE) or self.config.other_sides <= 0:
                raise
            details = self._from_other_sides(ctx, name, config, failure)
        if details["tilt"]:
            # Held tilted, the object could not be wiped with nor poured from: it is set down
            # within a downward gripper's reach and taken again, never tilted this time. Where no
            # free support lies nearer, it stays held as taken from the side (place_on sets it
            # down with the gripper level: a mug at the back of a counter was so delivered).
            if self._reseat(ctx, name, details, obstacles, self._nearer_shifts(ctx, details)):
                # Folded high over the base, the gripper hides the object from the head camera.
                stow_arm(ctx)
                ctx.arm.move_to(replace(ctx.robot.proprioception().joints, lift=LOOK_LIFT), None, gripper=GRIPPER_OPEN)
                points, obstacles = locate(ctx, name)
                untilted = replace(config, grasp=replace(config.grasp, tilted=False))
                details = {**pick_object(ctx, name, points, obstacles, untilted), "regrasped": True}
        elif details["side"] and details["depth"] < config.grasp.side_depth and self._reseat(
                ctx, name, details, obstacles, (RESEAT_SHIFT,)):
            points, obstacles = locate(ctx, name)
            details = {**pick_object(ctx, name, points, obstacles, config), "reseated": True}
        if ctx.state.held is not None:
            in_from_under(ctx, away_from(obstacles, np.asarray(details["grasp"]), ctx.state.held_radius,
                                          float(details["bottom"]), float(details["grasp"][2]) + ctx.state.held_top))
        stow_arm(ctx, holding=True)
        return details

    def _from_other_sides(self, ctx: SkillContext, name: str, config: PickConfig, first: SkillFailure) -> dict:
        """No grasp from here could be made (``first``: blocked or out of reach): drive to
        standoffs on other sides of the object (`skills.heuristic.other_sides`) and try from each
        in turn; the first pick's details, with the pose it was made from. When none serves, the
        failure is ``first``'s kind, its detail followed by what each side said."""
        poses = other_side_standoffs(ctx, believed_position(ctx, name), self.config.other_sides,
                                     self.config.other_side_turn, self.config.navigation.planner)
        tried = []
        for pose in poses:
            stow_arm(ctx)
            try:
                drive_to(ctx, pose, self.config.navigation, [name])
                points, obstacles = locate(ctx, name)
                return {**pick_object(ctx, name, points, obstacles, config), "other_side": list(pose)}
            except SkillFailure as again:
                if again.kind not in (FailureKind.BLOCKED, FailureKind.UNREACHABLE, FailureKind.NOT_FOUND):
                    raise
                tried.append(again.reason)
        raise SkillFailure(first.kind, f"{first.detail} (and from {len(tried)} other side(s): "
                           f"{'; '.join(tried) or 'no free standoff'})")

    @staticmethod
    def _nearer_shifts(ctx: SkillContext, details: dict) -> tuple[float, ...]:
        """How far (m) toward the base to set down an object taken tilted, most first: to where a
        downward gripper reaches comfortably (`REGRASP_REACH` out from the base), then by less."""
        joints = ctx.robot.proprioception().joints
        out = float((np.asarray(details["grasp"][:2]) - np.asarray(joints.base[:2])) @ arm_direction(joints.base[2]))
        most = out - REGRASP_REACH
        return tuple(float(v) for v in np.arange(most, RESEAT_SHIFT - 1e-9, -0.04)) or (RESEAT_SHIFT,)

    def _reseat(self, ctx: SkillContext, name: str, details: dict, scene: np.ndarray,
                shifts: tuple[float, ...]) -> bool:
        """Set the object just taken down again nearer the base, by the first of ``shifts`` (m)
        that puts it on its support and clear of what stood beside it, let go and back out along
        the gripper's axis; whether it did. The belief of where the object is moves with it.
        Held on its axis (a neighbour kept the fingers from going deeper), the pads squeeze the
        near half of a bottle, which slides out of them on the way (traced: the finger gap shrank
        from 5.2 to 3.8 cm over a 2 m drive, and the bottle fell as the arm swung it into a
        fridge); moved away from the neighbour, it is taken again past its axis. Taken tilted
        (`plan_tilted`), it is set down within a downward gripper's reach."""
        lifted = ctx.robot.proprioception().joints
        tilt = float(details.get("tilt", 0.0))
        outward = arm_direction(lifted.base[2])
        bottom = support_height(scene, np.asarray(details["grasp"][:2]), float(details["bottom"]))
        if bottom is None:
            return False
        for shift in shifts:
            if lifted.arm - shift < RESEAT_BACK_OUT * math.cos(tilt):
                continue
            spot = np.asarray(details["grasp"][:2]) - shift * outward
            near = np.linalg.norm(scene[:, :2] - spot, axis=1)
            support = (near < RESEAT_SUPPORT_RADIUS) & (np.abs(scene[:, 2] - bottom) < 0.015)
            in_way = (near < 0.04) & (scene[:, 2] > bottom + 0.02) & (scene[:, 2] < bottom + 0.3)
            if support.sum() >= 5 and not in_way.any():
                break
        else:
            return False
        ctx.arm.move_to(replace(lifted, arm=lifted.arm - shift), None, gripper=GRIPPER_CLOSED)
        # Down to the height it was taken at (plus a few millimetres): lower, the fingertips
        # would meet the support as they open.
        moved = ctx.robot.proprioception().joints
        drop = float(ctx.ik.forward(moved)[2, 3]) - (float(details["grasp"][2]) + SET_DOWN_ABOVE)
        ctx.arm.move_to(replace(moved, lift=moved.lift - drop), None, gripper=GRIPPER_CLOSED)
        ctx.robot.step(RobotCommand(gripper=GRIPPER_OPEN), duration=1.0)
        ctx.state.held, ctx.state.held_side = None, False
        belief = believed_position(ctx, name)
        ctx.state.target, ctx.state.target_position = name, np.array([*(belief[:2] - shift * outward), belief[2]])
        now = ctx.robot.proprioception().joints
        ctx.arm.move_to(back_along_axis(now, RESEAT_BACK_OUT, tilt), None, gripper=GRIPPER_OPEN)
        ctx.arm.move_to(replace(ctx.robot.proprioception().joints, lift=min(LIFT_TOP, now.lift + 0.1)), None,
                        gripper=GRIPPER_OPEN)
        return True


def support_height(scene: np.ndarray, xy: np.ndarray, bottom: float) -> float | None:
    """The height (m) of the surface an object stood on at ``xy``: the top of the scene's points
    around it (within 12 cm) from 8 cm below its estimated ``bottom`` to 1 cm above it (a ball's
    bottom is hidden from the camera and estimated a few centimetres high); None when too few
    points show it."""
    near = np.linalg.norm(scene[:, :2] - xy, axis=1) < 0.12
    level = scene[near & (scene[:, 2] > bottom - 0.08) & (scene[:, 2] < bottom + 0.01), 2]
    return float(np.percentile(level, 90)) if len(level) >= 10 else None


# How far (m) toward the base an object held on its axis is set down to be taken again, and how
# far the open fingers back out along the arm after letting it go.
RESEAT_SHIFT = 0.08
RESEAT_BACK_OUT = 0.12
# How near (m) a spot to set an object down must have 5 points of its support: a table seen
# obliquely from the head shows 4 within 3 cm of spots on it (traced on a 0.5 m table 0.7-0.8 m
# out), and the smallest objects set down so are 6-8 cm across.
RESEAT_SUPPORT_RADIUS = 0.04
# How far (m) above the height it was taken at an object is set down again (it drops onto its support).
SET_DOWN_ABOVE = 0.003
# How far out (m) from the base an object taken tilted is set down: where a downward gripper
# reaches comfortably (0.12-0.64 m).
REGRASP_REACH = 0.55
# Lift height (m) of the folded arm while the head looks at the object set down: a driving stow's.
LOOK_LIFT = 0.35
# In the person's cupped hand an object's lower part is hidden and the visible bottom is not a
# support: the pads close lower (1.5 cm above the bottom seen, not 2.2 cm), and a fingertip
# meeting the (soft) hand stops the descent. At 0.5 cm above it the fingertips of a sponge's
# grasp across its length came down onto the hand's rims, 1-1.5 cm above the palm, and stopped
# 16-36 mm short (traced, unseen seeds 105 and 108). The hand is held out where the person
# stands: no other side of it is driven to.
TAKE_CONFIG = PickConfig(grasp=GraspConfig(min_height=0.015, tilted=False), other_sides=0, bottom_from_support=False)


class TakeFromHumanSkill(PickUpSkill):
    """The same grasp choice, of an object resting in the person's open hand."""

    verb = "take_from_human"

    def __init__(self, config: PickConfig | None = None) -> None:
        super().__init__(config or TAKE_CONFIG)
