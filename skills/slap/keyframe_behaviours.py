"""The keyframe executor's per-verb behaviours, each a rule on the keyframes that one setting of
`ExecutionConfig` turns on (the learned skills set them per verb, `skills.slap.skill`; the
experts' exact keyframes need none):

* `TouchDown` (``press``): a held tool's move steeply down is felt, not predicted, and the
  pressed keyframes after it are levelled under the surface felt.
* `HookRetries` (``insertion_retries``): an open gripper blocked short of the keyframe where it
  closes tries again shifted along its closing axis and turned.
* `LetGo` (``let_go_radius``): the pull's last move blocked with only a release left lets go
  where it stopped; a release beside a pull that stopped short moves with it.
* `PullShort` (``pull_reach_slack``): a held keyframe a little out of reach is followed as far
  as the arm reaches.
* `PushThrough` (``push_through``): a held push followed by a retreat goes on until blocked.

The executor (`skills.slap.execution.KeyframeExecutor`) asks them and makes the motions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skills.motion.contact import TouchConfig
from skills.motion.ik import IKResult
from skills.slap.keyframe_paths import offset_pose


@dataclass(frozen=True)
class PressConfig:
    """Pressing a held tool onto a surface by feel, for skills whose keyframes wipe a surface.

    A learned keyframe is a centimetre or two off in height: above the surface it presses
    nothing, below it the stiff lift would press tens of newtons. So the first keyframe reached
    by a closed-gripper move down by at least ``min_descent`` (and steeper than 45 degrees) - the
    touch-down - is approached ``approach`` higher than predicted and then lowered by feel
    (`lower_until_contact`) at most ``max_descent``; every later keyframe within ``band`` of the
    touch-down's predicted height is a pressed one and goes to ``depth`` under the felt
    surface. The wiped surfaces (tables, counters) are level, so the pressed keyframes are
    levelled, not shifted: their predicted heights differ by noise (a traced learned wipe's
    return lane rose 1.8 cm above its touch-down and, shifted with it, wiped nothing).
    """

    min_descent: float = 0.015
    approach: float = 0.02
    max_descent: float = 0.06
    depth: float = 0.003
    band: float = 0.02
    touch: TouchConfig = field(default_factory=TouchConfig)

    def __post_init__(self) -> None:
        if min(self.min_descent, self.max_descent, self.band) <= 0 or self.approach < 0 or self.depth < 0:
            raise ValueError("min_descent, max_descent and band must be > 0, approach and depth >= 0")


@dataclass(frozen=True)
class TouchDown:
    """Pressing by feel (see `PressConfig`; None: keyframes' heights are taken as given)."""

    press: PressConfig | None

    def applies(self, k: int, targets: list[np.ndarray], closed: np.ndarray) -> bool:
        """Whether the move to keyframe k is the touch-down of a held tool."""
        press = self.press
        if press is None or not (closed[k - 1] and closed[k]):
            return False
        step = targets[k][:3, 3] - targets[k - 1][:3, 3]
        return bool(-step[2] >= press.min_descent and -step[2] > float(np.linalg.norm(step[:2])))

    def level(self, k: int, targets: list[np.ndarray], predicted: float, felt: np.ndarray) -> None:
        """Keyframe k (predicted at height ``predicted``) becomes where the tool touched, ``felt``;
        the keyframes after it within ``band`` of its predicted height go ``depth`` under it."""
        press = self.press
        for j in range(k + 1, len(targets)):
            if abs(float(targets[j][2, 3]) - predicted) <= press.band:
                targets[j] = targets[j].copy()
                targets[j][2, 3] = float(felt[2]) - press.depth
        targets[k] = targets[k].copy()
        targets[k][2, 3] = float(felt[2])


@dataclass(frozen=True)
class HookRetries:
    """(sideways m, turn rad) offsets tried in turn for an open gripper blocked short of a
    keyframe where it is to close; a retry counts when it ends within ``tolerance`` (m)."""

    retries: tuple[tuple[float, float], ...]
    tolerance: float

    @staticmethod
    def shifted(targets: list[np.ndarray], k: int, closing: np.ndarray, sideways: float, turn: float
                ) -> list[np.ndarray]:
        """Keyframes k-1 and k turned by ``turn`` about the vertical through keyframe k, then moved
        ``sideways`` along the fingers' closing axis (``closing``, in the grasp frame)."""
        return [offset_pose(targets[i], targets[k][:3, 3], closing, sideways, turn) for i in (k - 1, k)]


@dataclass(frozen=True)
class LetGo:
    """Letting go where a pull ends (``radius`` m; 0: never)."""

    radius: float

    def after(self, k: int, targets: list[np.ndarray], closed: np.ndarray) -> bool:
        """Whether keyframe k ends a pull and only letting go is left: the gripper closed over the
        last three keyframes up to k, and one open keyframe after k within ``radius`` of it (a
        door's slide off the bar, a drawer's lift off the handle). Where the closed gripper is
        blocked on that last move, the door or drawer has been pulled, and letting go where the
        arm stopped leaves it open; holding on would leave the arm on the handle."""
        if self.radius <= 0 or k < 2 or k != len(targets) - 2:
            return False
        ending = float(np.linalg.norm(targets[k + 1][:3, 3] - targets[k][:3, 3]))
        return bool(closed[k - 2] and closed[k - 1] and closed[k] and not closed[k + 1]
                    and ending <= self.radius)

    def release_where_stopped(self, k: int, targets: list[np.ndarray], closed: np.ndarray,
                              stopped: np.ndarray) -> None:
        """Keyframe k becomes ``stopped``, where a pull short of it ended; an open keyframe k+1
        within ``radius`` of where k was (the release at the pull's end, which would lie out of
        reach as well) moves there too, keeping its orientation."""
        planned = targets[k][:3, 3].copy()
        targets[k] = stopped
        if (self.radius > 0 and k + 1 < len(targets) and not closed[k + 1]
                and float(np.linalg.norm(targets[k + 1][:3, 3] - planned)) <= self.radius):
            release = targets[k + 1].copy()
            release[:3, 3] = stopped[:3, 3]
            targets[k + 1] = release


@dataclass(frozen=True)
class PullShort:
    """Following a held keyframe out of reach by at most ``slack`` (m; 0: never) as far as the arm
    reaches, its orientation within ``angle_tolerance`` (rad)."""

    slack: float
    angle_tolerance: float

    def applies(self, k: int, closed: np.ndarray, end: IKResult) -> bool:
        """Whether an unreachable keyframe k is followed as far as the arm reaches instead of
        failing: the gripper holds from k-1 to k and the IK's best attempt (``end``) misses k by
        at most ``slack`` in position, the orientation within the tolerance."""
        return bool(k >= 1 and closed[k - 1] and closed[k] and end.position_error <= self.slack
                    and end.angle_error <= self.angle_tolerance)


@dataclass(frozen=True)
class PushThrough:
    """Pushing on past a shut keyframe by up to ``distance`` (m; 0: never)."""

    distance: float

    def applies(self, k: int, targets: list[np.ndarray], closed: np.ndarray) -> bool:
        """Whether keyframe k ends a push to go on with: the gripper closed from k-1 through k+1,
        and the move after k goes back against the push (the retreat)."""
        if self.distance <= 0 or k < 1 or k + 1 >= len(targets):
            return False
        if not (closed[k - 1] and closed[k] and closed[k + 1]):
            return False
        push = targets[k][:2, 3] - targets[k - 1][:2, 3]
        back = targets[k + 1][:2, 3] - targets[k][:2, 3]
        return bool(np.linalg.norm(push) > 1e-3 and float(np.dot(push, back)) < 0.0)
