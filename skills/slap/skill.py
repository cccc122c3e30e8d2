"""Learned SLAP skills: observe, predict the interaction point and keyframes, execute them.

One `SlapSkill` serves one verb (open_object, close_object, place_in, ...); the argument picks the
trained skill by name, ``<prefix>_<argument>`` with spaces as underscores: open_object("fridge")
runs the model's "open_fridge" skill, place_in("top drawer") its "place_in_top_drawer" or, when
there is no such skill, the generic "place_in_drawer". The
instruction the model is conditioned on is the skill's first phrasing as the demonstrations had it
(e.g. "open the fridge").

A call: a head scan (the same `HeadScanConfig` as demo collection) merged into a base-frame cloud
whose "semantic" channel is the detector's mask of the argument; `SlapPolicy.predict`; the
keyframes run through `skills.slap.execution` (the first motion collision-checked against the
scan, the rest as dense Cartesian paths). The skill believes it succeeded when every keyframe was
reached; the world's success checks judge it in evaluations. It reads no ground truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from perception.maps import OccupancyMap
from perception.pointcloud import PointCloud, to_base, voxelize
from perception.scan import HeadScanConfig, head_scan, mask_channel, scan_cloud
from planner.verbs import RECEIVERS, SKILL_INSTRUCTIONS, SKILL_PREFIXES, spec_of
from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.looking import look_around
from skills.motion.standoff import facing_yaw
from skills.navigation import NavigationConfig, drive_to
from skills.slap.approach import FaceFitError, approach_pose, demo_like_poses, face_frame
from skills.slap.demos import MASK_CHANNEL, proprio_vector
from skills.slap.execution import ExecutionConfig, execute_keyframes
from skills.slap.keyframe_behaviours import PressConfig
from skills.slap.policy import SlapPolicy, SlapPrediction
from skills.stowing import stow_arm
from worlds.geometry import rot_z, wrap_angle
from worlds.kinematics import JointState
from worlds.observation import Observation

# Learned keyframes are estimates: the IK may meet them within 2 cm and 8 degrees (see ExecutionConfig).
# Hook retries: 1.5 and 3 cm either way along the closing axis, 12 degrees either way, and the
# 1.5 cm shifts with the turns.
_RETRIES = tuple((side, math.radians(turn)) for side, turn in
                 ((0.015, 0.0), (-0.015, 0.0), (0.0, 12.0), (0.0, -12.0), (0.03, 0.0), (-0.03, 0.0),
                  (0.015, 12.0), (0.015, -12.0), (-0.015, 12.0), (-0.015, -12.0)))
LEARNED_EXECUTION = ExecutionConfig(keyframe_position_tolerance=0.02, keyframe_angle_tolerance=math.radians(8.0),
                                    insertion_retries=_RETRIES, let_go_radius=0.02)
# Verbs whose learned keyframes press a held tool onto a surface, which is felt, not predicted.
PRESSING_VERBS = frozenset({"wipe"})
# Verbs whose held moves pull something articulated: a pull whose end lies up to this far (m)
# beyond the arm's reach goes as far as the arm reaches (`ExecutionConfig.pull_reach_slack`).
PULLING_VERBS = frozenset({"open_object"})
PULL_REACH_SLACK = 0.05
# Verbs whose held moves push something articulated home: the shut goes on until the arm is
# blocked, up to this far (m) past its keyframe (`ExecutionConfig.push_through`).
PUSHING_VERBS = frozenset({"close_object"})
PUSH_THROUGH = 0.10


def learned_execution(verb: str) -> ExecutionConfig:
    """How a learned verb's keyframes are executed: `LEARNED_EXECUTION`, pressing by feel for
    `PRESSING_VERBS`, pulling as far as the arm reaches for `PULLING_VERBS`, pushing on until
    blocked for `PUSHING_VERBS`."""
    if verb in PRESSING_VERBS:
        return replace(LEARNED_EXECUTION, press=PressConfig())
    if verb in PULLING_VERBS:
        return replace(LEARNED_EXECUTION, pull_reach_slack=PULL_REACH_SLACK)
    if verb in PUSHING_VERBS:
        return replace(LEARNED_EXECUTION, push_through=PUSH_THROUGH)
    return LEARNED_EXECUTION

# Learned skill names and instructions per verb come from the verb table (`planner.verbs`).
VERB_PREFIX = SKILL_PREFIXES
INSTRUCTION = SKILL_INSTRUCTIONS


def skill_name(verb: str, argument: str) -> str:
    """The trained skill a call runs, e.g. ("open_object", "fridge") -> "open_fridge"."""
    if verb not in VERB_PREFIX:
        raise ValueError(f"no SLAP skill family for verb {verb!r}; accepted: {', '.join(VERB_PREFIX)}")
    return f"{VERB_PREFIX[verb]}_{argument.replace(' ', '_')}"


# Verbs whose argument is not what the skill acts on: hand_over(X) names the held object, and the
# skill puts it into the person's hand, whatever X is. Their learned skill is the verb's generic
# one ("hand_over"), and the detector's mask marks the receiver instead of the argument.
RECEIVER = RECEIVERS


def skill_candidates(verb: str, argument: str) -> list[str]:
    """Trained skills that could serve a call, most specific first: close_object("top drawer")
    may run "close_top_drawer" or, failing that, the generic "close_drawer"; hand_over("lemon")
    "hand_over_lemon" or the generic "hand_over"."""
    names = [skill_name(verb, argument)]
    words = argument.split()
    if len(words) > 1:
        names.append(skill_name(verb, words[-1]))
    if verb in RECEIVER:
        names.append(VERB_PREFIX[verb])
    return names


def mask_target(verb: str, argument: str) -> str:
    """What the detector's mask marks for a call: the argument, or the verb's receiver."""
    return RECEIVER.get(verb, argument)


@dataclass(frozen=True)
class SlapObservation:
    """What SLAP sees at a skill's start: the base-frame cloud with the mask channel, the same cloud
    in the odometry frame (for collision checks), the base pose, the proprioception vector and the
    joint state it came from (the robot's own points are masked out of collision clouds with it)."""

    cloud: PointCloud
    odom_cloud: PointCloud
    base_pose: tuple[float, float, float]
    proprio: np.ndarray
    joints: JointState | None = None


def scan_for_slap(robot, detector, target: str, scan: HeadScanConfig | None = None,
                  on_view: Callable[[Observation], object] | None = None) -> SlapObservation:
    """Head scan, merged, with ``detector``'s mask of ``target`` as the "semantic" channel: what
    SLAP sees, the same for demo collection and for the learned skill. ``on_view`` hears each view."""
    scan = scan or HeadScanConfig()
    result = head_scan(robot, scan)
    if on_view is not None:
        for view in result.views:
            on_view(view)

    odom = scan_cloud(result, scan, channels=mask_channel(detector, target, MASK_CHANNEL), frame="odom")
    joints = robot.proprioception().joints
    return SlapObservation(to_base(odom, result.base_pose), odom, result.base_pose, proprio_vector(joints), joints)


def observe_for_slap(ctx: SkillContext, target: str, scan: HeadScanConfig | None = None,
                     update_map: bool = False) -> SlapObservation:
    """`scan_for_slap` with the context's detector; ``update_map`` also adds the views to the world
    model's occupancy (for driving)."""
    return scan_for_slap(ctx.robot, ctx.world_model.detector, target, scan,
                         ctx.world_model.update if update_map else None)


def arm_obstacles(odom_cloud: PointCloud, joints: JointState, first_keyframe: np.ndarray,
                  base_pose: tuple[float, float, float], voxel: float = 0.02, contact_radius: float = 0.12
                  ) -> np.ndarray:
    """Scan points the first arm motion must avoid: voxelized, without the robot's own points and
    without the neighbourhood of the first keyframe (the last approach onto it is a contact)."""
    pts = voxelize(odom_cloud, voxel, backend="numpy").xyz.astype(float)
    first = _base_to_odom(base_pose)(first_keyframe)[0]
    keep = np.linalg.norm(pts - first, axis=1) > contact_radius
    keep &= ~OccupancyMap().self_mask(pts, joints)
    return pts[keep]


def _base_to_odom(base_pose: tuple[float, float, float]):
    x, y, yaw = base_pose
    rot = rot_z(yaw)

    def convert(points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=float).reshape(-1, 3) @ rot.T + np.array([x, y, 0.0])

    return convert


def _prediction_details(name: str, prediction: SlapPrediction, base_pose: tuple[float, float, float]) -> dict:
    """What a call reports of the prediction it acted on (or would have): p_I (base frame), the
    attention and the keyframes in odometry, the latencies."""
    to_odom = _base_to_odom(base_pose)
    point = prediction.interaction_point
    return {"skill": name, "interaction_point": None if point is None else point.tolist(),
            "latency_ms": prediction.timings_ms,
            "attention_odom": to_odom(prediction.voxels[prediction.attention()]).tolist(),
            "keyframes_odom": to_odom(prediction.positions).tolist()}


@dataclass
class SlapSkill:
    """A verb carried out by a trained SLAP policy (see the module docstring).

    ``min_mask_points``: the skill refuses to act when the detector marked fewer scan points than
    this as the argument: pi_I would be guessing.
    ``execution``: how the keyframes are run; None (default): `learned_execution` of the verb.
    ``approach``: before predicting the keyframes it acts on, move the base to the demo-like start
    pose before the face at p_I (needs the checkpoint's start-pose statistics; skipped, and said so
    in the details, for skills without them and for the monolithic baseline, which has no p_I).
    The robot stays where it is when it is within ``approach_tolerance`` (m, rad) of that pose or,
    with ``accept_demo_range``, when its pose in the face frame lies within the demos' 5-95 %
    ranges widened by the tolerance. After a drive it scans and predicts again, and drives again
    while the new goal is still off, at most ``approach_drives`` times (p_I from a view like the
    demos' is better than from afar). ``navigation``: the drive's settings.
    Statistics from fewer than ``min_approach_demos`` demos, or with more demos refused by the
    face estimator than fitted, are not trusted (a receptacle's inside seen past an open door
    rarely gives a face). Without trusted statistics, when goto found the receptacle's front
    (``ctx.state.fronts``), the robot first stands ``front_distance`` before its centre with the
    arm toward it, as the place experts stand; otherwise it acts from where it is.
    ``last_prediction`` is the prediction of the call's last scan (the one acted on);
    ``start_prediction`` the one from the pose the call started at (they differ when it drove).
    """

    verb: str
    policy: SlapPolicy
    scan: HeadScanConfig = field(default_factory=HeadScanConfig)
    execution: ExecutionConfig | None = None
    min_mask_points: int = 20
    approach: bool = True
    approach_tolerance: tuple[float, float] = (0.10, math.radians(15.0))
    accept_demo_range: bool = True
    approach_drives: int = 2
    min_approach_demos: int = 3
    front_distance: float = 0.55
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    last_prediction: SlapPrediction | None = None
    start_prediction: SlapPrediction | None = None

    def __post_init__(self) -> None:
        if self.approach_drives < 1:
            raise ValueError(f"approach_drives must be >= 1, got {self.approach_drives}")
        if self.verb not in VERB_PREFIX:
            raise ValueError(f"no SLAP skill family for verb {self.verb!r}; accepted: {', '.join(VERB_PREFIX)}")
        if self.execution is None:
            self.execution = learned_execution(self.verb)

    def resolve(self, argument: str) -> str | None:
        """The trained skill this call runs, or None when the model has none for it."""
        return next((n for n in skill_candidates(self.verb, argument) if n in self.policy.skills), None)

    def instruction(self, argument: str) -> str:
        """A phrasing the skill was trained with (its first, sorted), else the verb's template."""
        name = self.resolve(argument) or skill_name(self.verb, argument)
        known = getattr(self.policy, "instructions", {}).get(name)
        return known[0] if known else INSTRUCTION[self.verb].format(argument)

    def trained_for(self, argument: str) -> bool:
        return self.resolve(argument) is not None

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._body(ctx, argument))

    def _body(self, ctx: SkillContext, argument: str) -> dict:
        self.last_prediction = self.start_prediction = None
        name = self.resolve(argument)
        if name is None:
            raise SkillFailure(FailureKind.NO_SKILL, f"no trained SLAP skill for {self.verb}({argument!r}); "
                               f"the model knows: {', '.join(sorted(self.policy.skills))}")
        seen, prediction = self._observe_and_predict(ctx, argument, name)
        self.start_prediction = prediction
        approach = None
        if self.approach:
            seen, prediction, approach = self._approach(ctx, argument, name, seen, prediction)
        obstacles = arm_obstacles(seen.odom_cloud, seen.joints, prediction.positions[0], seen.base_pose)
        result = execute_keyframes(ctx.robot, ctx.ik, ctx.arm, prediction.positions, prediction.quaternions,
                                   prediction.gripper_closed.astype(float), seen.base_pose, obstacles, self.execution)
        details = {**_prediction_details(name, prediction, seen.base_pose), "keyframes_reached": result.reached,
                   "approach": approach, "execution_note": result.note}
        if not result.success:
            raise SkillFailure(result.kind, result.detail, **details)
        self._update_state(ctx, argument)
        return details

    def _observe_and_predict(self, ctx: SkillContext, argument: str, name: str
                             ) -> tuple[SlapObservation, SlapPrediction]:
        target = mask_target(self.verb, argument)
        seen = observe_for_slap(ctx, target, self.scan, update_map=self.approach)
        marked = int((seen.cloud.channels[MASK_CHANNEL] >= 0.5).sum())
        if marked < self.min_mask_points:
            raise SkillFailure(FailureKind.NOT_FOUND, f"the detector marked {marked} points as {target!r}", skill=name)
        prediction = self.policy.predict(seen.cloud, self.instruction(argument), seen.proprio, skill=name)
        self.last_prediction = prediction
        return seen, prediction

    def _approach(self, ctx: SkillContext, argument: str, name: str, seen: SlapObservation,
                  prediction: SlapPrediction) -> tuple[SlapObservation, SlapPrediction, dict]:
        """The approach step (see the class docstring): (observation, prediction, what it did)."""
        table = getattr(self.policy, "approach", None)
        stats = table.skills.get(name) if table is not None else None
        point = prediction.interaction_point
        if point is None:
            return seen, prediction, {"moved": False, "skipped": "the policy predicts no interaction point"}
        if stats is None or stats.demos < self.min_approach_demos or stats.failed > stats.demos:
            why = (f"the checkpoint has no start-pose statistics for {name!r}" if stats is None else
                   f"start-pose statistics from {stats.demos} demos ({stats.failed} refused) are not trusted")
            return self._stand_before_front(ctx, argument, name, seen, prediction, why)
        drives: list[dict] = []
        while True:
            details = {**_prediction_details(name, prediction, seen.base_pose), "keyframes_reached": 0}
            try:
                frame = face_frame(seen.cloud, prediction.interaction_point,
                                   seen.cloud.channels[MASK_CHANNEL] >= 0.5, table.face)
            except FaceFitError as err:
                # No face to stand relative to (an open fridge's interior, a door seen edge-on): act
                # from where the robot is, as without the approach step, rather than give up.
                key = "refit_failed" if drives else "skipped"
                return seen, prediction, {"moved": bool(drives), key: f"no face fit: {err}", "drives": drives}
            here = frame.pose_in_frame((0.0, 0.0, 0.0))
            odom_frame = frame.transformed(seen.base_pose)
            goal = self._free_goal(ctx, seen.base_pose, approach_pose(stats, odom_frame), stats, odom_frame)
            x, y, yaw = seen.base_pose
            offset = math.hypot(goal[0] - x, goal[1] - y)
            turn = abs(wrap_angle(goal[2] - yaw))
            info = {"goal": list(goal), "start": list(seen.base_pose), "offset_m": offset, "turn_rad": turn,
                    "face_frame_pose": list(here)}
            if (offset <= self.approach_tolerance[0] and turn <= self.approach_tolerance[1]) or (
                    self.accept_demo_range and stats.covers(*here, margin=self.approach_tolerance)):
                return seen, prediction, {"moved": bool(drives), **info, "drives": drives}
            if len(drives) >= self.approach_drives:
                # p_I, and so the goal, came from a closer, more demo-like view: act from here
                return seen, prediction, {"moved": True, **info, "drives": drives}
            stow_arm(ctx, holding=ctx.state.held is not None)
            self._drive(ctx, argument, goal, {**details, "approach": {"drives": drives, **info}})
            drives.append(info)
            seen, prediction = self._observe_and_predict(ctx, argument, name)

    def _stand_before_front(self, ctx: SkillContext, argument: str, name: str, seen: SlapObservation,
                            prediction: SlapPrediction, why: str) -> tuple[SlapObservation, SlapPrediction, dict]:
        """Without trusted statistics: stand before the front goto found, if any (class docstring)."""
        front = ctx.state.fronts.get(mask_target(self.verb, argument))
        if front is None:
            return seen, prediction, {"moved": False, "skipped": why}
        (cx, cy), (nx, ny) = front
        goal = (cx + self.front_distance * nx, cy + self.front_distance * ny, facing_yaw((nx, ny)))
        details = {**_prediction_details(name, prediction, seen.base_pose), "keyframes_reached": 0}
        stow_arm(ctx, holding=ctx.state.held is not None)
        self._drive(ctx, argument, goal, {**details, "approach": {"goal": list(goal), "front": True}})
        seen, prediction = self._observe_and_predict(ctx, argument, name)
        return seen, prediction, {"moved": True, "goal": list(goal), "front": True, "why": why}

    def _free_goal(self, ctx: SkillContext, here, goal, stats, frame):
        """``goal`` if the robot's map has it free, else the demo-like pose nearest the median that
        is (`demo_like_poses`); ``goal`` when none is (the drive then reports why)."""
        planner = base_planner(ctx, self.navigation.planner, here)
        if planner.valid(*goal):
            return goal
        return next((pose for pose in demo_like_poses(stats, frame) if planner.valid(*pose)), goal)

    def _drive(self, ctx: SkillContext, argument: str, goal, details: dict) -> None:
        """drive_to ``goal``; when no path is found, look around (more of the map) and try once more."""
        try:
            drive_to(ctx, goal, self.navigation, [argument])
        except SkillFailure as failure:
            if failure.kind != FailureKind.UNREACHABLE:
                raise SkillFailure(failure.kind, failure.detail, **details) from None
            look_around(ctx, [argument])
            try:
                drive_to(ctx, goal, self.navigation, [argument])
            except SkillFailure as again:
                raise SkillFailure(again.kind, f"{again.detail} (the approach pose)", **details) from None

    def _update_state(self, ctx: SkillContext, argument: str) -> None:
        """What the call did, as the verb table says (`planner.verbs`)."""
        state, spec = ctx.state, spec_of(self.verb)
        if spec.opens:
            state.opened.add(argument)
        elif spec.closes:
            state.opened.discard(argument)
        elif spec.empties:
            state.held = None
        elif spec.fills:
            state.held = argument
