"""Feeling a surface with the lift (skills.motion.contact) and pressing a learned wipe's keyframes
onto the table by feel (skills.slap.keyframe_behaviours.PressConfig)."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from skills.motion.contact import TouchConfig, lower_until_contact
from skills.slap.execution import ExecutionConfig, KeyframeExecutor
from skills.slap.keyframe_behaviours import PressConfig


class _Lift:
    """A lift that trails its setpoint by a constant ``free`` lag and stops on a floor at
    ``floor`` (m): the two behaviours the feel tells apart."""

    def __init__(self, start: float, floor: float, free: float = 0.0001) -> None:
        self.lift, self.floor, self.free, self.setpoints = start, floor, free, []

    def step(self, command=None, duration=None):
        if command is not None and command.lift is not None:
            self.setpoints.append(command.lift)
            self.lift = max(self.floor, command.lift + self.free)

    def proprioception(self):
        return SimpleNamespace(joints=SimpleNamespace(lift=self.lift))


def test_contact_is_felt_at_the_floor_and_the_press_held_one_lag_under_it():
    robot = _Lift(start=0.80, floor=0.7623)
    config = TouchConfig(step=0.0005, lag=0.00015)
    felt = lower_until_contact(robot, lowest=0.70, config=config)
    assert felt == pytest.approx(0.7623)
    # The last command holds the setpoint ``lag`` under the floor beyond the free lag: a light press.
    assert robot.setpoints[-1] == pytest.approx(0.7623 - 0.0001 - 0.00015)
    # No setpoint went more than two steps under the floor before it was felt.
    assert min(robot.setpoints) > 0.7623 - 2 * 0.0005 - 0.0001


def test_no_contact_above_the_lowest_setpoint_is_reported_as_none():
    robot = _Lift(start=0.80, floor=0.50)
    assert lower_until_contact(robot, lowest=0.75) is None
    assert robot.lift == pytest.approx(0.75 + 0.0001, abs=0.0006)


def test_touch_config_is_checked():
    with pytest.raises(ValueError, match="must be > 0"):
        TouchConfig(step=0.0)


def _at(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def test_the_touch_down_is_a_closed_gripper_move_steeply_down():
    executor = SimpleNamespace(config=ExecutionConfig(press=PressConfig(min_descent=0.015)))
    targets = [_at(0, -0.5, 0.80), _at(0.0, -0.5, 0.76), _at(0.2, -0.5, 0.76), _at(0.2, -0.5, 0.70),
               _at(0.2, -0.45, 0.69)]
    closed = np.array([True, True, True, False, True])
    touches = [KeyframeExecutor._touches_down(executor, k, targets, closed) for k in range(1, 5)]
    # 4 cm straight down, closed: yes; along the table: no; down but opening (a place): no;
    # 1 cm down while 5 cm sideways: no.
    assert touches == [True, False, False, False]
    no_press = SimpleNamespace(config=ExecutionConfig())
    assert not KeyframeExecutor._touches_down(no_press, 1, targets, closed)


@pytest.mark.slow
@pytest.mark.parametrize("raised,lanes,press,wiped", [(0.015, 0.0, True, True), (0.015, 0.0, False, False),
                                                      (-0.01, 0.0, True, True), (0.0, 0.018, True, True)])
def test_a_wipe_whose_keyframes_are_off_the_table_still_wipes_when_pressed_by_feel(monkeypatch, raised, lanes,
                                                                                   press, wiped):
    """The wipe expert's pressed keyframes moved 1.5 cm up (a learned wipe's typical error) wipe
    nothing as given, and the whole stain when pressed by feel; 1 cm into the table, the feel
    finds the surface on the way down from the approach; the pressed keyframes after the
    touch-down 1.8 cm above it (a learned wipe's tilt) are levelled onto the felt surface."""
    from agent import demo_collection
    from skills.slap.skill import LEARNED_EXECUTION
    from worlds.experts.wipe import WipeTable

    @dataclasses.dataclass(frozen=True)
    class OffTable(WipeTable):
        def plan(self, world, rng, setup):
            plan = super().plan(world, rng, setup)
            positions = plan.positions.copy()
            positions[1:5, 2] += raised
            positions[2:5, 2] += lanes
            return dataclasses.replace(plan, positions=positions)

    monkeypatch.setattr(demo_collection, "expert_for", lambda skill: OffTable())
    execution = dataclasses.replace(LEARNED_EXECUTION, press=PressConfig() if press else None)
    result = demo_collection.collect_episode(demo_collection.CollectionConfig(skill="wipe_table", execution=execution),
                                             seed=1)
    assert result.success == wiped, result.reason
    if not wiped:
        assert result.reason == "the success check failed after execution"
