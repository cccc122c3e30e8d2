"""Executing a keyframe sequence on the robot: the low-level controller that connects SLAP keyframes.

A keyframe is a gripper pose (4x4 of `link_grasp_center`) in the base frame at the skill's start,
plus whether the gripper is closed there. The same executor runs the scripted experts' plans
during demonstration collection and the learned SLAP policy's predictions, so it uses only the
robot interface (`step`, `proprioception`), IK and `ArmMotion` - never the simulator's state.

How a sequence runs:

* Keyframe 0 is reached by a collision-checked joint-space motion (`ArmMotion`) against the
  obstacle points given (the head-scan cloud); if no fixed-base IK solution exists, the base first
  drives along its heading (or, failing that, also turns) as the IK asks: a short, slow base
  adjustment.
* Every later keyframe is reached by a dense Cartesian path (``spacing`` metres, ``angle_step``
  radians per sample), each sample solved by IK from the current joints - fixed base if possible,
  else with the base driving a little along its heading (a Stretch follows a door's arc with its
  base and arm together; the base never turns inside a segment) - and commanded at the joints'
  speed limits, the base's forward velocity with it. These moves are contact-rich (grasp a
  handle, pull, push) and are not collision-checked against the cloud; a base that touches
  something stops the execution. Where a sample of that path has no IK solution while the
  gripper is open (nothing held or pulled), the rest of the way to the keyframe is a joint-space
  motion to its IK solution instead: two reachable keyframes can have unreachable orientations
  between them (a top drawer's hook keyframe in one unseen apartment); with the gripper closed
  the path is the motion, and the execution fails.
* Arcs: when the gripper stays closed over consecutive keyframes whose chords turn gently (less
  than ``arc_max_turn``), the path follows the circle through three consecutive keyframes rather
  than their chords. A handle held while a door swings moves on a circle about the hinge; the
  chord of a 40 degree arc of radius 0.65 m misses it by 4 cm in the middle, which would pull
  against the hinge. On a drawer's straight pull the three points are collinear and the path is
  the line. Where a sample of an arc has no IK solution, the rest of the way is the straight
  line from the last sample reached (a short last step can set a circle that bulges out of the
  reach).
* A grasped bar acts as a pivot about its axis, so inside a Cartesian segment the orientation
  about the vertical may be relaxed by up to ``max_yaw_relax`` when the exact orientation has no
  fixed-base solution (the fixed base determines the wrist yaw from the gripper position).
* The gripper value of a keyframe is applied after its pose is reached; while moving toward
  keyframe k the gripper keeps keyframe k-1's value, and toward keyframe 0 it takes keyframe 0's
  (an object held at the start stays held).

Failures come back as an `ExecutionResult` with a kind (`FailureKind`), which is what callers
read, and a reason in words: ``UNREACHABLE`` (IK failed), ``COLLISION`` (no clear arm motion to
the first keyframe), ``BLOCKED`` (the arm did not track the path), ``PHYSICS_FAULT``.

The module is the executor's motions, one class: the behaviours that change them per verb
live in `skills.slap.keyframe_behaviours`, the path shapes in `skills.slap.keyframe_paths`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from skills.failures import FailureKind, describe
from skills.motion.arm import ARM_JOINTS, ArmMotion
from skills.motion.base_planner import BasePath
from skills.motion.contact import lower_until_contact
from skills.motion.follower import FollowerConfig, PathFollower, Robot
from skills.motion.ik import IKConfig, IKResult, StretchIK
from skills.slap.execution_config import ExecutionConfig, ExecutionResult
from skills.slap.keyframe_behaviours import HookRetries, LetGo, PullShort, PushThrough, TouchDown
from skills.slap.keyframe_paths import arc_points, chord_turn, circle_through
from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, ControlLimits, RobotCommand
from worlds.geometry import base_transform, matrix_quaternion, pose_matrix, rot_z, slerp, wrap_angle
from worlds.kinematics import JointState
from worlds.world import PhysicsFault

FIXED_BASE = IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0)
SAMPLE_IK = IKConfig(base_forward_limit=0.0, base_yaw_limit=0.0, restarts=0, max_iterations=60)
# A path sample may drive the base a little along its heading (never turn it).
MOVING_SAMPLE_IK = IKConfig(base_forward_limit=0.2, base_yaw_limit=0.0, restarts=0, max_iterations=80)
FINE_BASE = FollowerConfig(max_linear=0.1, max_angular=0.4, position_tolerance=0.008,
                           heading_tolerance=math.radians(0.6))


class _Failed(Exception):
    """Stops an execution with a kind and a detail; `KeyframeExecutor.execute` turns it into a
    result."""

    def __init__(self, kind: FailureKind, detail: str = "") -> None:
        self.kind = kind
        self.detail = detail
        self.reason = describe(kind, detail)
        super().__init__(self.reason)


# A half turn about the gripper's axis (the grasp frame's x, pointing out of the fingers),
# applied on the right of a gripper pose: the parallel fingers trade places.
HALF_TURN = np.diag([1.0, -1.0, -1.0, 1.0])


class KeyframeExecutor:
    """Runs keyframe sequences on one robot (see the module docstring)."""

    def __init__(self, robot: Robot, ik: StretchIK, arm: ArmMotion, config: ExecutionConfig | None = None,
                 limits: ControlLimits | None = None) -> None:
        self.robot = robot
        self.config = config or ExecutionConfig()
        self.kin = ik.kin
        tol = {"position_tolerance": self.config.keyframe_position_tolerance,
               "angle_tolerance": self.config.keyframe_angle_tolerance}
        self.fixed = StretchIK(replace(FIXED_BASE, **tol), self.kin)
        self.sample_ik = StretchIK(SAMPLE_IK, self.kin)
        self.base_ik = StretchIK(replace(self.config.base_ik, **tol), self.kin)
        self.moving_ik = StretchIK(MOVING_SAMPLE_IK, self.kin)
        self.reach_ik = StretchIK(IKConfig(base_forward_limit=self.config.max_base_travel, base_yaw_limit=0.0, **tol),
                                  self.kin)
        self.arm = arm
        self.limits = limits or ControlLimits()
        # The arm joints' speed limits, in ARM_JOINTS order: how long each path sample's move takes.
        self._speeds = np.array([self.limits.joint_speed[j] for j in ARM_JOINTS])
        self._closed = False
        self._heading = 0.0

    # ---- public --------------------------------------------------------------------------------
    def execute(self, positions: np.ndarray, quaternions: np.ndarray, gripper: np.ndarray,
                start_base: tuple[float, float, float], obstacles: np.ndarray | None = None) -> ExecutionResult:
        """Run keyframes given in the base frame at ``start_base`` (odometry x, y, yaw).

        positions (K, 3), quaternions (K, 4) (w, x, y, z), gripper (K,) 1 = closed;
        obstacles: odometry-frame points the first motion must keep clear of.
        """
        positions = np.asarray(positions, dtype=float).reshape(-1, 3)
        quaternions = np.asarray(quaternions, dtype=float).reshape(-1, 4)
        gripper = np.asarray(gripper, dtype=float).reshape(-1)
        if not (len(positions) == len(quaternions) == len(gripper)) or len(positions) == 0:
            return ExecutionResult.failed(FailureKind.UNREACHABLE,
                                          "keyframe arrays are empty or of different lengths", 0)
        world_T = base_transform(start_base)
        targets = [world_T @ pose_matrix(p, q) for p, q in zip(positions, quaternions, strict=True)]
        closed = gripper >= 0.5
        self._heading = float(start_base[2])
        self._notes: list[str] = []
        reached, worst, pressed = 0, 0.0, False
        try:
            for k in range(len(targets)):
                if k == 0:
                    self._closed = bool(closed[0])
                    targets = self._first_either_way(targets, obstacles)
                elif not pressed and self._touches_down(k, targets, closed):
                    self._press(k, targets)
                    pressed = True
                else:
                    self._cartesian(k, targets, closed)
                    if (self._pushes_on(k, targets, closed)
                            and self._error(targets[k]) <= self.config.track_tolerance):
                        self._push_on(k, targets)
                target = targets[k]
                err = self._error(target)
                if err > self.config.track_tolerance and k > 0 and not closed[k - 1] and closed[k]:
                    err = self._insert(k, targets, closed, err)
                worst = max(worst, err)
                if err > self.config.track_tolerance and self._lets_go_after(k, targets, closed):
                    # The pull is done; sliding off the handle is what was blocked: let go here.
                    self._set_gripper(False)
                    self._notes.append(f"let go {err * 1000:.0f} mm short of keyframe {k} (blocked)")
                    return ExecutionResult(True, "", len(targets), worst, note="; ".join(self._notes))
                if err > self.config.track_tolerance:
                    raise _Failed(FailureKind.BLOCKED, f"keyframe {k} missed by {err * 1000:.0f} mm")
                self._set_gripper(bool(closed[k]))
                reached = k + 1
        except _Failed as failure:
            return ExecutionResult.failed(failure.kind, failure.detail, reached, worst, "; ".join(self._notes))
        except PhysicsFault as fault:
            return ExecutionResult.failed(FailureKind.PHYSICS_FAULT, str(fault), reached, worst, "; ".join(self._notes))
        return ExecutionResult(True, "", reached, worst, note="; ".join(self._notes))

    # ---- pieces --------------------------------------------------------------------------------
    def _joints(self) -> JointState:
        return self.robot.proprioception().joints

    def _error(self, target: np.ndarray) -> float:
        return float(np.linalg.norm(self.kin.frame_pose(self._joints(), "link_grasp_center")[:3, 3] - target[:3, 3]))

    def _check(self, result) -> None:
        fault = getattr(result, "fault", None)
        if fault:
            raise _Failed(FailureKind.PHYSICS_FAULT, str(fault))

    def _gripper_value(self) -> float:
        return GRIPPER_CLOSED if self._closed else GRIPPER_OPEN

    def _set_gripper(self, closed: bool) -> None:
        """Open or close at a keyframe (a no-op when it already is as asked)."""
        changed = closed != self._closed
        self._closed = closed
        if changed:
            self._check(self.robot.step(RobotCommand(gripper=self._gripper_value()),
                                        duration=self.config.gripper_seconds))

    def _solve(self, target: np.ndarray, start: JointState, solver: StretchIK) -> IKResult:
        """Exact orientation first; then the orientation about the vertical relaxed (fixed point:
        take the yaw the best compromise reached and ask again)."""
        result = solver.solve(target, start)
        if result.success or self.config.max_yaw_relax <= 0:
            return result
        relaxed = target.copy()
        total = 0.0
        for _ in range(4):
            reached = self.kin.frame_pose(result.state, "link_grasp_center")
            ax_t, ax_r = relaxed[:3, 0], reached[:3, 0]
            delta = math.atan2(ax_t[0] * ax_r[1] - ax_t[1] * ax_r[0], ax_t[0] * ax_r[0] + ax_t[1] * ax_r[1])
            total += delta
            if abs(total) > self.config.max_yaw_relax:
                break
            relaxed[:3, :3] = rot_z(delta) @ relaxed[:3, :3]
            result = solver.solve(relaxed, result.state)
            if result.success:
                return result
        return result

    def first_motion_clear(self, target: np.ndarray, start: JointState, obstacles: np.ndarray | None) -> bool:
        """Whether the first motion to keyframe 0 (``target``, odometry frame) from ``start``, a
        state the robot is not in (a standoff being chosen), would be solved and clear of
        ``obstacles``: the base moved as `execute` would move it, then the arm checked."""
        result = self._solve(target, start, self.fixed)
        if not result.success:
            moved = self._base_for_first(target, start)
            if not moved.success:
                return False
            start = replace(start, base=moved.state.base)
            result = self._solve(target, start, self.fixed)
            if not result.success:
                return False
        return self.arm.first_clear_order(start, result.state, obstacles) is not None

    def _first_either_way(self, targets: list[np.ndarray], obstacles: np.ndarray | None) -> list[np.ndarray]:
        """The first motion (`_first`) to the keyframes as predicted, else, when every way
        there collides, to the keyframes with the gripper turned half a turn about its axis
        (`HALF_TURN`: the two fingers trade places, the same grasp). Returns the keyframes
        used. Traced: keyframe 0 of a learned bottom-drawer opening put the bracket under the
        wrist 5 mm into the top drawer's handle; turned, the bracket stands on the other side."""
        try:
            self._first(targets[0], obstacles)
            return targets
        except _Failed as failure:
            if failure.kind != FailureKind.COLLISION:
                raise
            turned = [target @ HALF_TURN for target in targets]
            try:
                self._first(turned[0], obstacles)
            except _Failed:
                raise failure from None
        self._notes.append("gripper turned half a turn about its axis (the way to keyframe 0 as predicted collided)")
        return turned

    def _base_for_first(self, target: np.ndarray, start: JointState) -> IKResult:
        """The solution (its base: where the base goes) for keyframe 0 when the arm alone does
        not reach it: driving along the heading first, then with the base's wider freedom."""
        moved = self.reach_ik.solve(target, start)
        return moved if moved.success else self.base_ik.solve(target, start)

    def _first(self, target: np.ndarray, obstacles: np.ndarray | None) -> None:
        start = self._joints()
        result = self._solve(target, start, self.fixed)
        if not result.success:
            moved = self._base_for_first(target, start)
            if not moved.success:
                raise _Failed(FailureKind.UNREACHABLE, f"keyframe 0 ({moved.reason})")
            self._move_base(moved.state.base)
            result = self._solve(target, self._joints(), self.fixed)
            if not result.success:
                raise _Failed(FailureKind.UNREACHABLE, f"keyframe 0 after the base moved ({result.reason})")
        motion = self.arm.move_to(result.state, obstacles, gripper=self._gripper_value())
        if not motion.success:
            raise _Failed(FailureKind.COLLISION if motion.kind == FailureKind.COLLISION else FailureKind.BLOCKED,
                          motion.reason)

    def _touches_down(self, k: int, targets: list[np.ndarray], closed: np.ndarray) -> bool:
        """Whether the move to keyframe k is the touch-down of a held tool (`TouchDown`)."""
        return TouchDown(self.config.press).applies(k, targets, closed)

    def _press(self, k: int, targets: list[np.ndarray]) -> None:
        """The touch-down keyframe k approached ``approach`` higher, then the tool lowered by feel;
        keyframe k becomes where it touched, and the pressed keyframes after it go to
        ``depth`` under the felt surface (see `PressConfig`)."""
        press = self.config.press
        predicted = float(targets[k][2, 3])
        above = targets[k].copy()
        above[2, 3] += press.approach
        self._cartesian(1, [targets[k - 1], above], np.array([True, True]))
        lift = self._joints().lift
        if lower_until_contact(self.robot, lift - press.approach - press.max_descent, press.touch) is None:
            raise _Failed(FailureKind.BLOCKED, f"the held tool met no surface within {press.max_descent * 100:.0f} cm"
                          f" under keyframe {k}")
        felt = self.kin.frame_pose(self._joints(), "link_grasp_center")[:3, 3]
        TouchDown(press).level(k, targets, predicted, felt)
        off_mm = (float(felt[2]) - predicted) * 1000
        self._notes.append(f"pressed by feel: the surface {off_mm:+.0f} mm from keyframe {k}")

    def _lets_go_after(self, k: int, targets: list[np.ndarray], closed: np.ndarray) -> bool:
        """Whether keyframe k ends a pull and only letting go is left (`LetGo.after`)."""
        return LetGo(self.config.let_go_radius).after(k, targets, closed)

    def _insert(self, k: int, targets: list[np.ndarray], closed: np.ndarray, err: float) -> float:
        """Retry the open gripper's approach to grasp keyframe k from keyframe k-1, the pair
        shifted along the fingers' closing axis and turned about the vertical through keyframe
        k by each of ``insertion_retries`` in turn, until the keyframe is reached within
        ``insertion_tolerance`` (a learned hook keyframe 1-2 cm or 10-15 degrees off puts a
        finger into the door instead of the slot behind the bar; the arm stopping short is all
        the robot senses of it). The reached pair replaces keyframes k-1 and k; returns the
        remaining error at keyframe k."""
        hook = HookRetries(self.config.insertion_retries, self.config.insertion_tolerance)
        closing, first = self._closing_axis(), err
        for sideways, turn in hook.retries:
            shifted = hook.shifted(targets, k, closing, sideways, turn)
            here = self.kin.frame_pose(self._joints(), "link_grasp_center")
            try:
                self._cartesian(1, [here, shifted[0]], np.array([False, False]))
                self._cartesian(1, shifted, np.array([False, True]))
            except _Failed:
                continue
            err = self._error(shifted[1])
            if err <= hook.tolerance:
                targets[k - 1], targets[k] = shifted
                self._notes.append(f"keyframes {k - 1}-{k} shifted {sideways * 1000:+.0f} mm along the closing axis, "
                                   f"turned {math.degrees(turn):+.0f} deg (blocked {first * 1000:.0f} mm short)")
                return err
        return err

    def _closing_axis(self) -> np.ndarray:
        """The axis the fingers close along, in the grasp-centre frame (from the fingertips now)."""
        poses = self.kin.frame_poses(self._joints(), ("link_grasp_center", "link_gripper_fingertip_left",
                                                      "link_gripper_fingertip_right"))
        axis = poses["link_gripper_fingertip_left"][:3, 3] - poses["link_gripper_fingertip_right"][:3, 3]
        local = poses["link_grasp_center"][:3, :3].T @ axis
        return local / max(float(np.linalg.norm(local)), 1e-9)

    def _joint_move(self, k: int, target: np.ndarray) -> None:
        """To keyframe k in joint space, where the straight path to it leaves the arm's reach
        (the orientations between two reachable keyframes need not be reachable on the way): the
        base first if the keyframe needs it, then the arm."""
        end = self.reach_ik.solve(target, self._joints())
        if not end.success:
            raise _Failed(FailureKind.UNREACHABLE, f"keyframe {k} ({end.reason})")
        here = self._joints().base
        if math.hypot(end.state.base[0] - here[0], end.state.base[1] - here[1]) > 0.005:
            self._move_base(end.state.base)
            end = self._solve(target, self._joints(), self.fixed)
            if not end.success:
                raise _Failed(FailureKind.UNREACHABLE, f"keyframe {k} after the base moved ({end.reason})")
        motion = self.arm.move_to(replace(end.state, base=self._joints().base), None, gripper=self._gripper_value())
        if not motion.success:
            raise _Failed(FailureKind.BLOCKED, motion.reason)

    def _move_base(self, pose: tuple[float, float, float]) -> None:
        here = self.robot.proprioception().base_pose
        # Along the heading (forwards or backwards), then turn: the motion the IK modelled.
        result = PathFollower(self.robot, FINE_BASE).follow(BasePath((here, (pose[0], pose[1], here[2]), pose)))
        if not result.reached:
            raise _Failed(FailureKind.BLOCKED, f"base adjustment failed ({result.reason})")

    def _path(self, k: int, targets: list[np.ndarray], closed: np.ndarray, start: np.ndarray | None = None
              ) -> tuple[list[np.ndarray], bool]:
        """Sample poses after keyframe k-1 (or ``start``, then on the straight line) up to
        keyframe k, on an arc where one applies; and whether they are on an arc."""
        a, b = (targets[k - 1] if start is None else start), targets[k]
        pa, pb = a[:3, 3], b[:3, 3]
        circle = None
        if closed[k - 1] and start is None:
            for i, j, m in ((k - 2, k - 1, k), (k - 1, k, k + 1)):
                if i < 0 or m >= len(targets) or not closed[i] or not closed[j]:
                    continue
                p = [targets[x][:3, 3] for x in (i, j, m)]
                if chord_turn(*p) < self.config.arc_max_turn:
                    circle = circle_through(*p)
                    if circle is not None and circle[1] < 5.0:
                        break
                    circle = None
        qa, qb = matrix_quaternion(a), matrix_quaternion(b)
        angle = 2 * math.acos(min(1.0, abs(float(np.dot(qa, qb)))))
        dist = float(np.linalg.norm(pb - pa))
        if circle is not None:
            dist = max(dist, circle[1] * 2 * math.asin(min(1.0, dist / (2 * circle[1]))))
        n = max(1, int(math.ceil(max(dist / self.config.spacing, angle / self.config.angle_step))))
        points = arc_points(pa, pb, circle, n) if circle is not None else [
            pa + t * (pb - pa) for t in np.linspace(0.0, 1.0, n + 1)[1:]]
        poses = []
        for i, p in enumerate(points, start=1):
            T = pose_matrix(p, slerp(qa, qb, i / n))
            poses.append(T)
        return poses, circle is not None

    def _pulls_short(self, k: int, closed: np.ndarray, end: IKResult) -> bool:
        """Whether an unreachable keyframe k is followed as far as the arm reaches (`PullShort`)."""
        return PullShort(self.config.pull_reach_slack, self.config.keyframe_angle_tolerance).applies(k, closed, end)

    def _cartesian(self, k: int, targets: list[np.ndarray], closed: np.ndarray) -> None:
        end = self.reach_ik.solve(targets[k], self._joints())
        short = not end.success
        if short and not self._pulls_short(k, closed, end):
            raise _Failed(FailureKind.UNREACHABLE, f"keyframe {k} ({end.reason})")
        state = self._joints()
        poses, on_arc = self._path(k, targets, closed)
        i, last = 0, targets[k - 1]
        while i < len(poses):
            pose = poses[i]
            i += 1
            result = self.sample_ik.solve(pose, state)
            if not result.success:
                result = self.moving_ik.solve(pose, state)
            if not result.success:
                result = self._solve(pose, state, self.sample_ik)
            if not result.success and (result.position_error > self.config.sample_tolerance
                                       or result.angle_error > math.radians(5.0)):
                if on_arc:
                    # Three keyframes a short step apart can set a circle that bulges out of
                    # the reach (a held object's arc 5 cm above the lift's top on its way into
                    # a fridge): the rest of the way is the straight line instead.
                    poses, on_arc, i = self._path(k, targets, closed, start=last)[0], False, 0
                    self._notes.append(f"the arc to keyframe {k} left the reach: straight from there")
                    continue
                if short:
                    break
                if not closed[k - 1]:
                    # Nothing held or pulled: the way to the keyframe need not be straight.
                    self._joint_move(k, targets[k])
                    break
                raise _Failed(FailureKind.UNREACHABLE,
                              f"the path to keyframe {k} leaves the arm's reach ({result.reason})")
            self._step_to(result, k)
            state, last = replace(result.state, base=self._joints().base), pose
        self._settle()
        if short:
            stopped = self.kin.frame_pose(self._joints(), "link_grasp_center")
            miss = float(np.linalg.norm(stopped[:3, 3] - targets[k][:3, 3]))
            if miss > self.config.pull_reach_slack + self.config.track_tolerance:
                raise _Failed(FailureKind.UNREACHABLE,
                              f"keyframe {k} (the pull stopped {miss * 1000:.0f} mm short of it)")
            self._notes.append(f"pulled to {miss * 1000:.0f} mm short of keyframe {k} (out of reach)")
            LetGo(self.config.let_go_radius).release_where_stopped(k, targets, closed, stopped)

    def _step_to(self, result: IKResult, k: int) -> None:
        """Command one path sample's IK solution at the joints' speed limits, the base's forward
        motion with it; a base that touches something ends the execution."""
        now_state = self._joints()
        goal = np.array([getattr(result.state, j) for j in ARM_JOINTS])
        now = np.array([getattr(now_state, j) for j in ARM_JOINTS])
        bx, by, yaw = now_state.base
        forward = ((result.state.base[0] - bx) * math.cos(yaw) + (result.state.base[1] - by) * math.sin(yaw))
        duration = max(0.05, float(np.max(np.abs(goal - now) / self._speeds)) + 0.01,
                       abs(forward) / self.config.base_speed)
        # Hold the heading the keyframes were planned at: forces on the arm (a door pulling
        # back) would otherwise turn the base, and the IK keeps the heading fixed.
        turn = wrap_angle(self._heading - yaw)
        command = RobotCommand(base_linear=forward / duration,
                               base_angular=float(np.clip(self.config.heading_gain * turn, -0.5, 0.5)),
                               **{j: float(v) for j, v in zip(ARM_JOINTS, goal, strict=True)},
                               gripper=self._gripper_value())
        step = self.robot.step(command, duration=duration)
        self._check(step)
        if abs(forward) > 1e-4 and step.collision_steps:
            self.robot.step(RobotCommand(), duration=0.2)
            raise _Failed(FailureKind.BLOCKED, f"the base touched an obstacle on the way to keyframe {k}")

    def _settle(self) -> None:
        """Stop the base and let the arm finish: wait until it stops moving (or the settle time passes)."""
        self._check(self.robot.step(RobotCommand(), duration=0.1))
        elapsed = 0.0
        before = np.array([getattr(self._joints(), j) for j in ARM_JOINTS])
        while elapsed < self.config.settle_seconds:
            self._check(self.robot.step(duration=0.1))
            elapsed += 0.1
            now = np.array([getattr(self._joints(), j) for j in ARM_JOINTS])
            if np.max(np.abs(now - before)) < 1e-3:
                break
            before = now

    def _pushes_on(self, k: int, targets: list[np.ndarray], closed: np.ndarray) -> bool:
        """Whether keyframe k ends a push to go on with (`PushThrough`)."""
        return PushThrough(self.config.push_through).applies(k, targets, closed)

    def _push_on(self, k: int, targets: list[np.ndarray]) -> None:
        """Go on pushing past keyframe k along the push's horizontal direction, ``spacing`` at a
        time, at keyframe k's orientation and height, until the gripper lags a step by more than
        ``push_block`` (the drawer or door is home and stops it), a step has no IK solution with
        the base fixed or driving along its heading (the end of the reach), the base touches
        something on the way or ``push_through`` is covered; keyframe k becomes where the
        gripper stopped."""
        push = targets[k][:3, 3] - targets[k - 1][:3, 3]
        push[2] = 0.0
        push /= float(np.linalg.norm(push))
        start = self.kin.frame_pose(self._joints(), "link_grasp_center")[:3, 3]
        pose, state, why = targets[k].copy(), self._joints(), "covered"
        for i in range(1, int(math.ceil(self.config.push_through / self.config.spacing)) + 1):
            pose[:3, 3] = start + min(i * self.config.spacing, self.config.push_through) * push
            result = self.sample_ik.solve(pose, state)
            if not result.success:
                result = self.moving_ik.solve(pose, state)
            if not result.success:
                why = "out of reach"
                break
            try:
                self._step_to(result, k)
            except _Failed:
                why = "the base touched something"
                break
            if self._error(pose) > self.config.push_block:
                why = "blocked"
                break
            state = replace(result.state, base=self._joints().base)
        self._settle()
        stopped = self.kin.frame_pose(self._joints(), "link_grasp_center")
        gone = max(0.0, float(np.dot(stopped[:3, 3] - start, push)))
        self._notes.append(f"pushed on {gone * 1000:.0f} mm past keyframe {k} ({why})")
        targets[k] = stopped


def execute_keyframes(robot: Robot, ik: StretchIK, arm: ArmMotion, positions: np.ndarray,
                      quaternions: np.ndarray, gripper: np.ndarray, start_base: tuple[float, float, float],
                      obstacles: np.ndarray | None = None, config: ExecutionConfig | None = None) -> ExecutionResult:
    """Run keyframes (base frame at ``start_base``) on ``robot``; see `KeyframeExecutor`."""
    return KeyframeExecutor(robot, ik, arm, config).execute(positions, quaternions, gripper, start_base, obstacles)
