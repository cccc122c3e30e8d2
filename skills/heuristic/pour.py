"""pour_into(Y): tip the held container over Y so what it holds falls in, then right it again.

The container's mouth is what has to be over Y, not the grasp: tipping swings the container
about the wrist, so the mouth ends up well away from where the fingers were. The skill knows the
container's geometry in the gripper's frame from the grasp (its up axis, how far its top stands
above and its bottom below the grasp centre, its radius), so forward kinematics of a tipped
wrist says where the mouth and the container's lowest point go. It plans a tipping path: from
over Y's centre, tipped as little as lets the container clear the rim, to fully tipped (wrist
pitch for a container held from above, wrist roll for one held from the side), each step with
the mouth over the centre and the container's lowest point ``rim_clearance`` above the rim (the
lift and arm make up for the wrist's swing; a base slide along its heading for what they cannot).
It moves to the path's start clear of the scene, follows it, waits for the contents to fall,
follows it back and stows the arm, still holding the container.

A container held from above tips about the wrist's pitch axis, which swings the mouth toward or
away from the base by about the gripper's length; the wrist yaw that leaves the arm room to make
up for it is chosen (`wrist_turns`).

Y's centre is the middle of its points' horizontal extent (a bowl seen from one side shows its
near outside and its far inside, so the median would lean toward the robot), its rim their
95th height percentile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from skills.base import SkillContext, SkillFailure, SkillResult, timed_run
from skills.failures import FailureKind
from skills.heuristic.locating import locate
from skills.heuristic.placing import approach_obstacles, check_still_held, finger_closing
from skills.heuristic.reaching import move_base_to, reach_first
from skills.motion.arm import Payload
from skills.motion.ik import StretchIK
from skills.motion.standoff import arm_direction
from skills.stowing import stow_arm
from worlds.control import GRIPPER_CLOSED
from worlds.joint_limits import ARM_RANGE, LIFT_RANGE, WRIST_PITCH_RANGE, WRIST_ROLL_RANGE, WRIST_YAW_RANGE
from worlds.kinematics import JointState

# The highest grasp centre (m) the reach search is asked for: about what the lift reaches
# pointing down; higher containers are reached tipped (`PourIntoSkill._path`).
REACHABLE_Z = 0.92
# Fractions of the full tilt tried for holding the container over the rim before pouring.
APPROACH_TILTS = (0.0, 0.2, 0.35, 0.45)


@dataclass(frozen=True)
class PourConfig:
    """tilt: how far (rad) the wrist tips the container; rim_clearance: height (m) of the
    container's lowest point above the rim all along the path; tip_steps: steps of the path;
    aim_tolerance: how near (m) the fully tipped mouth must come to over the centre; aim_rounds:
    base slides toward that; over_tolerance: how far (m) from over the centre the path may start;
    pour_seconds: time the contents get to fall at full tilt (traced: the candies trickle out of
    a cup tipped from the side; 2 s let 5 of 12 leave it, 5 s 11); step_pause: time (s) held at
    each step of the path, so the contents trickle out; last_tip: after ``pour_seconds`` the
    container tips this much further (rad) for ``last_tip_seconds`` (traced, candies-into-bowl
    seed 100: rolled 1.92 rad from the side, its mouth 20 degrees below level, the cup let 3 of
    12 candies out in 6 s; tipping all the way at once, 2.5 rad, emptied it but, on seed 101,
    mostly before the mouth was over the bowl)."""

    tilt: float = 2.0
    rim_clearance: float = 0.03
    tip_steps: int = 6
    aim_tolerance: float = 0.02
    aim_rounds: int = 3
    over_tolerance: float = 0.06
    pour_seconds: float = 5.0
    step_pause: float = 0.5
    last_tip: float = 0.5
    last_tip_seconds: float = 2.0

    def __post_init__(self) -> None:
        if not 0 < self.tilt <= math.pi or self.rim_clearance < 0 or self.aim_rounds < 1 or self.tip_steps < 1:
            raise ValueError("tilt in (0, pi], rim_clearance >= 0, aim_rounds >= 1 and tip_steps >= 1 are required")
        if self.last_tip < 0 or self.last_tip_seconds < 0:
            raise ValueError("last_tip and last_tip_seconds must be >= 0")


def tipped(joints: JointState, side: bool, tilt: float) -> JointState:
    """The wrist tipped by ``tilt``: pitch up from pointing down for a container held from above,
    roll (whichever way stays in range) for one held from the side, gripper level."""
    if not side:
        return replace(joints, wrist_pitch=min(WRIST_PITCH_RANGE[1], joints.wrist_pitch + tilt))
    roll = joints.wrist_roll + tilt
    if roll > WRIST_ROLL_RANGE[1]:
        roll = joints.wrist_roll - tilt
    return replace(joints, wrist_roll=float(np.clip(roll, *WRIST_ROLL_RANGE)))


def tipped_further(start: JointState, tipped_state: JointState, more: float) -> JointState:
    """``tipped_state`` (tipped from ``start`` by `tipped`) tipped ``more`` (rad) the same way,
    within the wrist's range."""
    rolled = tipped_state.wrist_roll - start.wrist_roll
    pitched = tipped_state.wrist_pitch - start.wrist_pitch
    roll = tipped_state.wrist_roll + (math.copysign(more, rolled) if rolled else 0.0)
    pitch = tipped_state.wrist_pitch + (more if pitched > 0 else 0.0)
    return replace(tipped_state, wrist_roll=float(np.clip(roll, *WRIST_ROLL_RANGE)),
                   wrist_pitch=float(min(WRIST_PITCH_RANGE[1], pitch)))


def wrist_turns(joints: JointState, side: bool) -> list[JointState]:
    """``joints`` and, for a container held from above, the wrist yaw turned half round (within
    its range): the gripper then tips toward the other side, swinging the mouth the other way
    (toward the base or away from it), which the arm's extension may allow when the first does not."""
    out = [joints]
    if not side:
        for turn in (math.pi, -math.pi):
            yaw = joints.wrist_yaw + turn
            if WRIST_YAW_RANGE[0] <= yaw <= WRIST_YAW_RANGE[1]:
                out.append(replace(joints, wrist_yaw=yaw))
    return out


def mouth_at(ik: StretchIK, joints: JointState, up_in_gripper: np.ndarray, rise: float) -> np.ndarray:
    """Where the container's mouth (``rise`` along its up axis from the grasp centre) is at ``joints``."""
    pose = ik.forward(joints)
    return pose[:3, 3] + pose[:3, :3] @ (up_in_gripper * rise)


def container_opening(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A container's centre (x, y: the middle of its points' extent) and rim height (m)."""
    lo, hi = np.percentile(points[:, :2], 5, axis=0), np.percentile(points[:, :2], 95, axis=0)
    return (lo + hi) / 2, float(np.percentile(points[:, 2], 95))


class PourIntoSkill:
    verb = "pour_into"

    def __init__(self, config: PourConfig | None = None) -> None:
        self.config = config or PourConfig()

    def run(self, ctx: SkillContext, argument: str) -> SkillResult:
        return timed_run(self.verb, argument, ctx, lambda: self._run(ctx, argument))

    def _run(self, ctx: SkillContext, container: str) -> dict:
        if ctx.state.held is None:
            raise SkillFailure(FailureKind.NOT_HELD, "pick up what to pour first")
        check_still_held(ctx, "before pouring")
        centre, rim, scene = self._locate(ctx, container)
        path, error = self._aim(ctx, centre, rim)
        if error >= self.config.aim_tolerance:
            raise SkillFailure(FailureKind.UNREACHABLE,
                               f"the tipped mouth stays {error * 100:.0f} cm from above the {container}")
        payload = Payload(ctx.state.held_drop, ctx.state.held_top)
        goal = ctx.ik.forward(path[0])[:3, 3]
        approach = ctx.arm.move_to(path[0], approach_obstacles(ctx, scene, goal), gripper=GRIPPER_CLOSED,
                                   payload=payload)
        if not approach.success:
            raise SkillFailure(FailureKind.UNREACHABLE, approach.reason)
        for state in path[1:]:
            ctx.arm.move_to(state, None, gripper=GRIPPER_CLOSED)
            ctx.robot.step(duration=self.config.step_pause)
        ctx.robot.step(duration=self.config.pour_seconds)
        if self.config.last_tip > 0:
            # What stayed in: tip further, the mouth still about over the centre, and hold.
            ctx.arm.move_to(tipped_further(path[0], path[-1], self.config.last_tip), None, gripper=GRIPPER_CLOSED)
            ctx.robot.step(duration=self.config.last_tip_seconds)
        for state in reversed(path[:-1]):
            ctx.arm.move_to(state, None, gripper=GRIPPER_CLOSED)
        check_still_held(ctx, "after pouring")
        stow_arm(ctx, holding=True)
        return {"poured": ctx.state.held, "into": container, "centre": [float(v) for v in centre],
                "rim": rim, "aim_error": error, "tip_steps": len(path) - 1}

    def _aim(self, ctx: SkillContext, centre: np.ndarray, rim: float) -> tuple[list[JointState], float]:
        """The tipping path (`_path`) and how far (m) its last, fully tipped mouth misses the centre.
        The base stands where the reach search puts it for the centre, then slides along its
        heading by what lift and arm cannot make up for the fully tipped container."""
        cfg, side = self.config, ctx.state.held_side
        joints = ctx.robot.proprioception().joints
        up = ctx.ik.forward(joints)[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        goal = np.array([centre[0], centre[1], min(rim + cfg.rim_clearance + ctx.state.held_drop, REACHABLE_Z)])
        _, start = reach_first(ctx, [goal], side, None if side else finger_closing(ctx))
        start = min(wrist_turns(start, side),
                    key=lambda state: float(np.linalg.norm(self._placed(ctx, state, up, centre, rim, 1.0)[1])))
        for _ in range(cfg.aim_rounds):
            _, miss = self._placed(ctx, start, up, centre, rim, 1.0)
            heading = np.array([math.cos(start.base[2]), math.sin(start.base[2])])
            slide = float(miss[:2] @ heading)
            if np.linalg.norm(miss) < cfg.aim_tolerance or abs(slide) < 0.005:
                break
            x, y, yaw = start.base
            move_base_to(ctx, (x + slide * heading[0], y + slide * heading[1], yaw))
            start = replace(start, base=ctx.robot.proprioception().joints.base)
        return self._path(ctx, start, up, centre, rim), float(np.linalg.norm(miss))

    def _path(self, ctx: SkillContext, start: JointState, up: np.ndarray, centre: np.ndarray, rim: float
              ) -> list[JointState]:
        """Joints from holding the container over the centre, tipped as little as lets it clear
        the rim (a container held from above cannot rise above a high bowl's rim upright: tipping
        lifts it), to fully tipped, in ``tip_steps`` steps; all along, its lowest point stays
        ``rim_clearance`` above the rim (the lift makes up for the wrist's swing)."""
        cfg = self.config
        for first in APPROACH_TILTS:
            _, miss = self._placed(ctx, start, up, centre, rim, first)
            if abs(miss[2]) < cfg.aim_tolerance and np.linalg.norm(miss[:2]) < cfg.over_tolerance:
                break
        else:
            raise SkillFailure(FailureKind.UNREACHABLE, "the container cannot be held above the rim")
        return [self._placed(ctx, start, up, centre, rim, float(f))[0]
                for f in np.linspace(first, 1.0, cfg.tip_steps + 1)]

    def _placed(self, ctx: SkillContext, start: JointState, up: np.ndarray, centre: np.ndarray, rim: float,
                fraction: float) -> tuple[JointState, np.ndarray]:
        """``start`` tipped by ``fraction`` of the tilt, its mouth over the centre with the
        container's lowest point ``rim_clearance`` above the rim, and what is still missing (m)."""
        state = tipped(start, ctx.state.held_side, fraction * self.config.tilt)
        height = rim + self.config.rim_clearance + self._mouth_above_lowest(ctx, state, up)
        return self._place_mouth(ctx, state, up, centre, height)

    def _mouth_above_lowest(self, ctx: SkillContext, state: JointState, up: np.ndarray) -> float:
        """How far (m) the mouth's centre stands above the container's lowest point at ``state``."""
        rotation = ctx.ik.forward(state)[:3, :3]
        axis = rotation @ up
        mouth_z = axis[2] * ctx.state.held_top
        bottom_z = -axis[2] * ctx.state.held_drop
        sideways = ctx.state.held_radius * math.sqrt(max(0.0, 1.0 - axis[2] ** 2))
        return mouth_z - (min(mouth_z, bottom_z) - sideways)

    def _place_mouth(self, ctx: SkillContext, state: JointState, up: np.ndarray, centre: np.ndarray,
                     height: float) -> tuple[JointState, np.ndarray]:
        """``state`` with lift and arm moved to bring the mouth over ``centre`` at ``height``, and what
        is still missing (m, odometry frame)."""
        wanted = np.array([centre[0], centre[1], height])
        yaw = state.base[2]
        arm_dir = arm_direction(yaw)
        for _ in range(3):
            miss = wanted - mouth_at(ctx.ik, state, up, ctx.state.held_top)
            state = replace(state, lift=float(np.clip(state.lift + miss[2], *LIFT_RANGE)),
                            arm=float(np.clip(state.arm + miss[:2] @ arm_dir, *ARM_RANGE)))
        return state, wanted - mouth_at(ctx.ik, state, up, ctx.state.held_top)

    def _locate(self, ctx: SkillContext, container: str) -> tuple[np.ndarray, float, np.ndarray]:
        """The container's centre and rim (`container_opening`) from a look toward it (`locate`,
        as pick_up looks at what it takes), and the rest of the scene's points."""
        points, scene = locate(ctx, container)
        centre, rim = container_opening(points)
        return centre, rim, scene


