"""wipe(Z): wipe the stain on surface Z with the held tool (sponge, brush, towel), in strokes.

The stain is what the detector calls "stain" on Z's level, seen from a look toward Z and then a
second look at the stain itself. Stretch's arm extends sideways, so the strokes run along the
arm: for each lane across the stain (lanes ``lane_spacing`` apart along the base's heading, the
base sliding along its heading from one lane to the next), the tool is lowered onto the surface
at one end of the lane until it bears on the surface, and swept to the other end by
the arm alone, ``overshoot`` past the stain, then lifted ``hover`` above it; the lanes alternate
direction. After a pass the skill looks again: a wiped stain is no longer seen (the world sinks
wiped tiles out of sight), and what is left gets one more pass. It succeeds when the stain's
seen area has shrunk to ``done_share`` of what it was; the tool stays in the gripper.

The lift is position-controlled and stiff, so the tool is pressed by feel, not by height: lowered
in millimetre steps until the lift falls behind its setpoint (a few newtons on the surface),
which makes the surface's estimated height matter only for where the slow descent starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from perception.pointcloud import deproject
from planner.vocabulary import CORE_WIPE_TOOLS
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.failures import FailureKind
from skills.heuristic.finding import believed_position
from skills.heuristic.other_sides import other_side_standoffs
from skills.heuristic.placing import approach_obstacles, check_still_held
from skills.heuristic.reaching import move_base_to, reach_first
from skills.looking import look_at
from skills.motion.arm import Payload
from skills.motion.contact import TouchConfig, lower_until_contact
from skills.motion.standoff import arm_direction
from skills.navigation import NavigationConfig, drive_to
from skills.stowing import stow_arm
from worlds.control import GRIPPER_CLOSED, RobotCommand
from worlds.joint_limits import ARM_RANGE
from worlds.kinematics import JointState

STAIN = "stain"
LOOK_OFFSETS = (0.0, -0.1, 0.1)


@dataclass(frozen=True)
class WipeConfig:
    """lane_spacing: distance (m) between strokes (under a sponge's narrow side, so lanes overlap
    whichever way the tool is held); overshoot: how far (m) a stroke runs past the stain's ends;
    hover: height (m) of the tool's bottom above the surface between strokes; slow_zone: height
    (m) above the expected surface from which the tool is lowered in ``touch_step`` steps until
    the lift lags its setpoint by ``contact_lag`` (m), at most ``max_press`` (m) past where the
    surface was expected; passes: most passes over the stain;
    done_share: the share of the stain's first seen area that may still be seen at the end;
    area_cell: cell (m) in which the stain's seen area is counted; level_band: how far (m) from
    the surface's level stain points may lie; standoffs: when the stain is beyond the arm's reach
    from where goto left the base (a table's stain at its far side), how many standoffs around
    the stain's middle are driven to and tried; navigation: how the base drives there."""

    lane_spacing: float = 0.045
    overshoot: float = 0.03
    hover: float = 0.04
    slow_zone: float = 0.015
    touch_step: float = 0.0005
    contact_lag: float = 0.00015
    max_press: float = 0.03
    passes: int = 2
    done_share: float = 0.15
    standoffs: int = 2
    navigation: NavigationConfig = NavigationConfig()
    area_cell: float = 0.02
    level_band: float = 0.03

    def __post_init__(self) -> None:
        if min(self.lane_spacing, self.hover, self.area_cell, self.touch_step, self.contact_lag) <= 0 \
                or self.passes < 1 or not 0 <= self.slow_zone < self.hover:
            raise ValueError("lane_spacing, hover, area_cell, touch_step and contact_lag must be > 0, "
                             "passes >= 1 and slow_zone in [0, hover)")
        if not 0.0 <= self.done_share < 1.0:
            raise ValueError(f"done_share must be in [0, 1), got {self.done_share}")


def seen_area(points: np.ndarray, cell: float) -> float:
    """Area (m^2) of the cells of side ``cell`` that hold at least one of ``points`` (x, y)."""
    if len(points) == 0:
        return 0.0
    cells = np.unique(np.floor(points[:, :2] / cell).astype(int), axis=0)
    return float(len(cells) * cell * cell)


def quarters(top: np.ndarray) -> list[np.ndarray]:
    """The middles of the four quarters of a surface's points' horizontal extent, at its height."""
    lo, hi = top[:, :2].min(axis=0), top[:, :2].max(axis=0)
    z = float(np.median(top[:, 2]))
    return [np.array([lo[0] + fx * (hi[0] - lo[0]), lo[1] + fy * (hi[1] - lo[1]), z])
            for fx in (0.25, 0.75) for fy in (0.25, 0.75)]


def in_base_frame(points: np.ndarray, base: tuple[float, float, float]) -> np.ndarray:
    """(u, v): along the base's heading and to its left, from the base's centre."""
    x, y, yaw = base
    c, s = math.cos(yaw), math.sin(yaw)
    d = points[:, :2] - np.array([x, y])
    return np.column_stack([d @ np.array([c, s]), d @ np.array([-s, c])])


def stroke_lanes(uv: np.ndarray, spacing: float, overshoot: float) -> list[tuple[float, float, float]]:
    """Strokes covering the points ``uv`` (base frame): (u of the lane, v where it starts, v where
    it ends), lanes at most ``spacing`` apart from the stain's near to far end along u, each as
    long as the points within a lane's width of it (plus ``overshoot``), alternating direction."""
    lo, hi = float(uv[:, 0].min()), float(uv[:, 0].max())
    count = max(1, math.ceil((hi - lo) / spacing) + 1) if hi - lo > 1e-6 else 1
    lanes = [0.5 * (lo + hi)] if count == 1 else list(np.linspace(lo, hi, count))
    strokes: list[tuple[float, float, float]] = []
    for u in lanes:
        near = uv[np.abs(uv[:, 0] - u) <= spacing]
        if not len(near):
            continue
        a, b = float(near[:, 1].min()) - overshoot, float(near[:, 1].max()) + overshoot
        strokes.append((float(u), a, b) if len(strokes) % 2 == 0 else (float(u), b, a))
    return strokes


class WipeSkill:
    verb = "wipe"

    def __init__(self, config: WipeConfig | None = None, tools: tuple[str, ...] = CORE_WIPE_TOOLS) -> None:
        self.config = config or WipeConfig()
        self.tools = tools

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._run(ctx, argument))

    def _run(self, ctx: SkillContext, surface: str) -> dict:
        cfg = self.config
        if ctx.state.held not in self.tools:
            raise SkillFailure(FailureKind.NOT_HELD, f"nothing to wipe with: hold one of {', '.join(self.tools)} "
                               f"(holding {ctx.state.held or 'nothing'})")
        if ctx.state.held_side:
            raise SkillFailure(FailureKind.WRONG_GRASP,
                               f"the {ctx.state.held} is held from the side; wiping needs it held from above")
        check_still_held(ctx, "before wiping")
        stain, level, scene = self._find_stain(ctx, surface)
        # Measured the way the stain left will be (two looks at its middle), so the two compare.
        stain = np.concatenate([stain, self._stain_left(ctx, stain, level)])
        first = seen_area(stain, cfg.area_cell)
        left, passes, strokes, skipped = first, 0, 0, 0
        while passes < cfg.passes and left > cfg.done_share * first:
            made, missed = self._wipe_pass(ctx, stain, level, scene if passes == 0 else None)
            strokes, skipped, passes = strokes + made, skipped + missed, passes + 1
            check_still_held(ctx, "while wiping")
            stain = self._stain_left(ctx, stain, level)
            left = seen_area(stain, cfg.area_cell)
        stow_arm(ctx, holding=True)
        report = {"wiped": surface, "with": ctx.state.held, "passes": passes, "strokes": strokes,
                  "strokes_skipped": skipped, "stain_area_m2": first, "left_area_m2": left, "level": level}
        if left > cfg.done_share * first:
            raise SkillFailure(FailureKind.STAIN_LEFT, f"{100 * left / first:.0f}% of the stain on the {surface} "
                               f"is still seen after {passes} passes")
        return report

    # ---- perception ----------------------------------------------------------------------------
    def _find_stain(self, ctx: SkillContext, surface: str) -> tuple[np.ndarray, float, np.ndarray]:
        """The stain's points on the surface (odometry frame), the surface's level and the rest of
        the scene, from a look toward the surface and a closer look at the stain."""
        guess = believed_position(ctx, surface)
        top = stain = np.zeros((0, 3))
        # The detector misses now and then: look again, a little lower and higher; then, with the
        # surface seen, at each quarter of it (a large table's stain may lie outside the first view).
        looks = [guess + np.array([0.0, 0.0, dz]) for dz in LOOK_OFFSETS]
        while looks and not len(stain):
            obs, detections = look_at(ctx, looks.pop(0), [surface, STAIN])
            tops = [d for d in detections if d.category == surface]
            if not tops:
                continue
            seen = deproject(obs.head, mask=np.logical_or.reduce([d.mask for d in tops]), max_range=3.0
                             ).xyz.astype(float)
            if not len(top):
                looks = quarters(seen) + looks
            top = np.concatenate([top, seen])
            stain = self._on(seen, self._stain_points(obs, detections))
        if not len(top):
            raise SkillFailure(FailureKind.NOT_FOUND, f"{surface!r} is not visible from here")
        if not len(stain):
            raise SkillFailure(FailureKind.NO_STAIN, f"no stain seen on the {surface}")
        obs, detections = look_at(ctx, stain.mean(axis=0), [surface, STAIN])
        stain = np.concatenate([stain, self._on(top, self._stain_points(obs, detections))])
        level = float(np.median(stain[:, 2]))
        scene = deproject(obs.head, max_range=2.5).xyz.astype(float)
        return stain, level, scene

    @staticmethod
    def _stain_points(obs, detections) -> np.ndarray:
        masks = [d.mask for d in detections if d.category == STAIN]
        if not masks:
            return np.zeros((0, 3))
        return deproject(obs.head, mask=np.logical_or.reduce(masks), max_range=3.0).xyz.astype(float)

    def _on(self, top: np.ndarray, stain: np.ndarray) -> np.ndarray:
        """The stain points lying on the surface seen as ``top``: over its extent, near its height."""
        if not len(stain) or not len(top):
            return np.zeros((0, 3))
        return self._within(stain, top, float(np.median(top[:, 2])))

    def _within(self, points: np.ndarray, region: np.ndarray, height: float) -> np.ndarray:
        """``points`` over the horizontal extent of ``region`` (5 cm around it) and within
        ``level_band`` of ``height``."""
        lo, hi = region[:, :2].min(axis=0) - 0.05, region[:, :2].max(axis=0) + 0.05
        keep = (np.all((points[:, :2] >= lo) & (points[:, :2] <= hi), axis=1)
                & (np.abs(points[:, 2] - height) < self.config.level_band))
        return points[keep]

    def _stain_left(self, ctx: SkillContext, stain: np.ndarray, level: float) -> np.ndarray:
        """The stain still seen, from two looks at where it was (together: the detector misses
        each patch now and then, and a patch missed is not a patch wiped): their points within
        a lane of the earlier ones and near the level."""
        seen = []
        for dz in LOOK_OFFSETS[:2]:
            obs, detections = look_at(ctx, stain.mean(axis=0) + np.array([0.0, 0.0, dz]), [STAIN])
            seen.append(self._stain_points(obs, detections))
        seen = np.concatenate(seen)
        return self._within(seen, stain, level) if len(seen) else seen

    # ---- motion --------------------------------------------------------------------------------
    def _wipe_pass(self, ctx: SkillContext, stain: np.ndarray, level: float, scene: np.ndarray | None
                   ) -> tuple[int, int]:
        """Every stroke of `stroke_lanes` over ``stain``, from a stance where the arm reaches the
        stain's middle with the tool hovering; ``scene`` (first pass) checks the arm's way there.
        Returns the strokes made and those skipped (the base could not reach their lane)."""
        cfg = self.config
        drop = ctx.state.held_drop
        middle = 0.5 * (stain.min(axis=0) + stain.max(axis=0))
        hover_z = level + drop + cfg.hover
        over_middle = np.array([middle[0], middle[1], hover_z])
        reached = self._reach_over(ctx, over_middle)
        if self._step_aside(ctx, stain, reached):
            _, reached = reach_first(ctx, [over_middle], False, self._along_arm(ctx))
        reached = replace(reached, gripper=ctx.robot.proprioception().joints.gripper)
        obstacles = None if scene is None else approach_obstacles(ctx, scene, middle)
        first_move = ctx.arm.move_to(reached, obstacles, gripper=GRIPPER_CLOSED,
                                     payload=Payload(drop, ctx.state.held_top))
        if not first_move.success:
            raise SkillFailure(FailureKind.UNREACHABLE, first_move.reason)
        stance = ctx.robot.proprioception().joints
        grip_uv = in_base_frame(ctx.ik.forward(stance)[:3, 3][None], stance.base)[0]
        heading = np.array([math.cos(stance.base[2]), math.sin(stance.base[2])])
        made = skipped = 0
        for u, v_from, v_to in stroke_lanes(in_base_frame(stain, stance.base), cfg.lane_spacing, cfg.overshoot):
            shift = u - grip_uv[0]
            x, y, yaw = stance.base
            try:
                move_base_to(ctx, (x + shift * heading[0], y + shift * heading[1], yaw))
            except SkillFailure:
                # The map stops the base short of this lane (furniture beside it): the look
                # after the pass says whether the stain is clean enough without it.
                skipped += 1
                continue
            self._stroke(ctx, stance, self._arm_for(stance, grip_uv, v_from), self._arm_for(stance, grip_uv, v_to))
            made += 1
        return made, skipped

    def _reach_over(self, ctx: SkillContext, over_middle: np.ndarray) -> JointState:
        """The arm's pose over the stain's middle (`reach_first`, the base moved as it needs);
        out of reach from here, from the best standoffs around the middle in turn (traced: goto
        stood at a table's near edge, its stain 0.5 m beyond the arm)."""
        try:
            return reach_first(ctx, [over_middle], False, self._along_arm(ctx))[1]
        except SkillFailure as failure:
            if failure.kind != FailureKind.UNREACHABLE or self.config.standoffs <= 0:
                raise
            unreached = failure
        poses = other_side_standoffs(ctx, over_middle, self.config.standoffs, 0.0, self.config.navigation.planner)
        tried = []
        for pose in poses:
            try:
                stow_arm(ctx, holding=True)
                drive_to(ctx, pose, self.config.navigation, [STAIN])
                return reach_first(ctx, [over_middle], False, self._along_arm(ctx))[1]
            except SkillFailure as again:
                if again.kind not in (FailureKind.UNREACHABLE, FailureKind.BLOCKED):
                    raise
                tried.append(again.reason)
        raise SkillFailure(unreached.kind, f"{unreached.detail} (and from {len(tried)} standoff(s) by the stain: "
                           f"{'; '.join(tried) or 'none free'})")

    @staticmethod
    def _along_arm(ctx: SkillContext) -> np.ndarray:
        """The fingers' closing direction for stroking: along the arm, the strokes' direction. The
        surface drags the tool's bottom; across the fingers that drag would turn it about the
        line between the pads, which only the pads' torsional friction resists (a sponge so held
        tipped a little more with every stroke and fell out at the sixth); along them, the pads
        take it squarely."""
        return arm_direction(ctx.robot.proprioception().base_pose[2])

    def _step_aside(self, ctx: SkillContext, stain: np.ndarray, reached: JointState) -> bool:
        """Move the base sideways (arm still in) so that the stain lies in the middle of the arm's
        reach, when its far end lies beyond it (the reach search stops at the first pose that
        reaches the middle, often with the arm near full extension). The base goes as much of the
        way as the map lets it (a table's edge stops it). Whether it moved."""
        grip_v = in_base_frame(ctx.ik.forward(reached)[:3, 3][None], reached.base)[0, 1]
        v = in_base_frame(stain, reached.base)[:, 1]
        farthest = grip_v - (ARM_RANGE[1] - reached.arm)
        if v.min() - self.config.overshoot >= farthest:
            return False
        middle_of_reach = grip_v + reached.arm - 0.5 * ARM_RANGE[1]
        shift = 0.5 * (v.min() + v.max()) - middle_of_reach
        x, y, yaw = ctx.robot.proprioception().base_pose
        left = np.array([-math.sin(yaw), math.cos(yaw)])
        for fraction in (1.0, 0.75, 0.5, 0.25):
            pose = (x + fraction * shift * left[0], y + fraction * shift * left[1], yaw)
            try:
                move_base_to(ctx, pose)
            except SkillFailure:
                continue
            return True
        return False

    @staticmethod
    def _arm_for(stance: JointState, grip_uv: np.ndarray, v: float) -> float:
        """The arm extension putting the tool at ``v`` (left of the base): the arm extends to the
        base's right, so one metre more extension is one metre less v."""
        return float(np.clip(stance.arm + (grip_uv[1] - v), *ARM_RANGE))

    def _stroke(self, ctx: SkillContext, stance: JointState, arm_from: float, arm_to: float) -> None:
        """Hover over the lane's start, touch down (`_touch_down`), sweep along the arm to its
        end, lift."""
        hover = stance.lift
        ctx.arm.move_to(replace(stance, base=ctx.robot.proprioception().joints.base, arm=arm_from), None,
                        gripper=GRIPPER_CLOSED)
        self._touch_down(ctx, hover)
        self._drive(ctx, {"arm": arm_to}, 1.0 + abs(arm_to - arm_from) / 0.1)
        self._drive(ctx, {"lift": hover}, 1.0)

    def _touch_down(self, ctx: SkillContext, hover: float) -> None:
        """Lower the lift quickly to ``slow_zone`` above the expected surface, then by feel
        (`lower_until_contact`) at most ``max_press`` past it, and hold it there. (Commanded a
        few millimetres below the surface, the lift would press tens of newtons and the stroke
        would drag the tool out of the fingers.)"""
        cfg = self.config
        self._drive(ctx, {"lift": hover - cfg.hover + cfg.slow_zone}, 1.0)
        lower_until_contact(ctx.robot, hover - cfg.hover - cfg.max_press,
                            TouchConfig(cfg.touch_step, 0.03, cfg.contact_lag))

    @staticmethod
    def _drive(ctx: SkillContext, target: dict[str, float], timeout: float) -> None:
        """Command joints and wait until they get there or stop moving (pressed on the surface)."""
        ctx.robot.step(RobotCommand(**target, gripper=GRIPPER_CLOSED), duration=0.1)
        t, last = 0.0, None
        while t < timeout:
            joints = ctx.robot.proprioception().joints
            now = np.array([getattr(joints, j) for j in target])
            if np.all(np.abs(now - np.array(list(target.values()))) < 0.005):
                return
            if last is not None and np.all(np.abs(now - last) < 0.0005):
                return
            last = now
            ctx.robot.step(duration=0.1)
            t += 0.1
