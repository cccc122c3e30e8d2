"""What a keyframe execution is asked to do (`ExecutionConfig`: how keyframes are connected, and
which per-verb behaviours of `skills.slap.keyframe_behaviours` are on) and what it reports
(`ExecutionResult`). The executor is `skills.slap.execution`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from skills.failures import FailureKind, describe
from skills.motion.ik import IKConfig
from skills.slap.keyframe_behaviours import PressConfig


@dataclass(frozen=True)
class ExecutionConfig:
    """How keyframes are connected.

    Fields:
        spacing: m between Cartesian path samples; angle_step: rad between them (orientation).
        arc_max_turn: rad; a closed-gripper chain whose chords turn less than this at a keyframe
            is interpolated on the circle through three consecutive keyframes.
        max_yaw_relax: rad; how far the orientation about the vertical may be relaxed for a
            fixed-base solution inside a Cartesian segment.
        base_ik: IK limits for the first keyframe when it needs the base to move (forward m, yaw rad).
        max_base_travel: m; how far the base may drive along its heading to follow a Cartesian
            segment (it never turns there).
        base_speed: m/s; the base's speed along such a segment, at most.
        heading_gain: 1/s; the base turns back to the start heading at this rate times the
            error while it follows a segment.
        gripper_seconds: s to wait for the gripper to open or close.
        track_tolerance: m; largest gripper position error at a keyframe before the motion
            counts as blocked.
        sample_tolerance: m; an intermediate path sample the IK misses by less than this (and 5 deg)
            is commanded as solved (the path, not the keyframe, is approximate there).
        settle_seconds: s the arm is given at each keyframe to finish its motion.
        keyframe_position_tolerance (m), keyframe_angle_tolerance (rad): how closely the IK must
            meet a keyframe's pose. The experts' exact keyframes use the IK's own 5 mm / 3 deg; a
            learned policy's keyframes are estimates, and a few degrees of wrist pitch the Stretch
            cannot reach from its base should not stop a drawer pull, so `SlapSkill` loosens them.
        insertion_retries: (sideways m, turn rad) offsets tried in turn when the open gripper is
            blocked short of a keyframe where it is to close (a finger meant for the slot behind
            a handle struck the door or the bar); see `KeyframeExecutor._insert`. Empty: none
            (the experts' exact keyframes need none); `SlapSkill` sets them. insertion_tolerance:
            m; a retry counts when it ends this near its keyframe (a finger 1.5 cm short of it
            has the bar at its tip, and the bar slips out on the pull).
        let_go_radius: m; where the closed gripper is blocked on the move that ends a pull and
            only an open keyframe within this of it follows, it lets go there and the sequence
            counts as done (`KeyframeExecutor._lets_go_after`); where a pull stops short of its
            keyframe (``pull_reach_slack``), an open keyframe within this of that keyframe is
            taken where the pull stopped. 0: never (the experts).
        press: press a held tool onto the surface by feel (`PressConfig`); None: keyframes'
            heights are taken as given (the experts, every skill that wipes nothing).
        pull_reach_slack: m; where the gripper holds from keyframe k-1 to keyframe k and
            keyframe k lies out of the arm's reach by at most this (the IK's best attempt), the
            path is followed as far as the arm reaches and keyframe k becomes where it stopped
            (`KeyframeExecutor._pulls_short`): a door swung 75 instead of 80 degrees is open,
            while failing there leaves it a third open with the arm on the handle. 0: never
            (the experts' keyframes are reachable; a held object must reach its release).
        push_through: m; where the closed gripper pushes from keyframe k-1 to keyframe k and
            moves back after it (the shut of a close), the push goes on along its horizontal
            direction by up to this far until the arm is blocked or out of reach, and keyframe
            k becomes where it stopped (`KeyframeExecutor._push_on`). A local crop does not show
            how far a drawer stands open, so a learned shut can end 8 cm before the front is
            home; pushing until the drawer stops the gripper is what a person does. 0: never
            (the experts' shut keyframes are exact).
        push_block: m; the gripper lagging its step by more than this ends the push-through
            (what was pushed is home).
    """

    spacing: float = 0.015
    angle_step: float = math.radians(4.0)
    arc_max_turn: float = math.radians(60.0)
    max_yaw_relax: float = math.radians(35.0)
    base_ik: IKConfig = field(default_factory=lambda: IKConfig(base_forward_limit=0.3, base_yaw_limit=0.4))
    max_base_travel: float = 1.3
    base_speed: float = 0.12
    heading_gain: float = 3.0
    gripper_seconds: float = 1.2
    track_tolerance: float = 0.04
    sample_tolerance: float = 0.02
    settle_seconds: float = 1.0
    keyframe_position_tolerance: float = 0.005
    keyframe_angle_tolerance: float = math.radians(3.0)
    insertion_retries: tuple[tuple[float, float], ...] = ()
    insertion_tolerance: float = 0.012
    let_go_radius: float = 0.0
    press: PressConfig | None = None
    pull_reach_slack: float = 0.0
    push_through: float = 0.0
    push_block: float = 0.015

    def __post_init__(self) -> None:
        if self.spacing <= 0 or self.angle_step <= 0:
            raise ValueError("spacing and angle_step must be positive")
        if not 0 < self.arc_max_turn < math.pi:
            raise ValueError("arc_max_turn must be in (0, pi)")
        if self.max_yaw_relax < 0 or self.track_tolerance <= 0:
            raise ValueError("max_yaw_relax must be >= 0 and track_tolerance > 0")
        if self.pull_reach_slack < 0:
            raise ValueError(f"pull_reach_slack must be >= 0 m, got {self.pull_reach_slack}")
        if self.push_through < 0 or self.push_block <= 0:
            raise ValueError(f"push_through must be >= 0 m and push_block > 0 m, got {self.push_through}, "
                             f"{self.push_block}")


@dataclass(frozen=True)
class ExecutionResult:
    """success; reason (empty on success, else the kind and detail in words, for people);
    keyframes reached; the largest gripper position error (m) at a keyframe; note: what the
    execution did differently from the keyframes (a hook retry, letting go early), else empty;
    ``kind``: UNREACHABLE, COLLISION, BLOCKED or PHYSICS_FAULT (None on success), what callers
    read, and ``detail``, the reason without the kind's words, so that a skill passing the
    failure on (`skills.base.SkillFailure`) shows the same reason."""

    success: bool
    reason: str
    reached: int
    max_error: float = 0.0
    note: str = ""
    kind: FailureKind | None = None
    detail: str = ""

    @classmethod
    def failed(cls, kind: FailureKind, detail: str, reached: int, max_error: float = 0.0,
               note: str = "") -> ExecutionResult:
        """A failure of ``kind``: its reason is the kind and ``detail`` in words."""
        return cls(False, describe(kind, detail), reached, max_error, note, kind, detail)
