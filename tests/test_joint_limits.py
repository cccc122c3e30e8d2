"""The one table of the Stretch's joint ranges (worlds.joint_limits) is the model's: the compiled
robot's joint and actuator ranges, as built from the URDF."""

import numpy as np

from worlds.joint_limits import (
    ARM_RANGE,
    HEAD_PAN_RANGE,
    HEAD_TILT_RANGE,
    LIFT_RANGE,
    WRIST_PITCH_RANGE,
    WRIST_ROLL_RANGE,
    WRIST_YAW_RANGE,
    arm_joint_limits,
)
from worlds.stretch import build_stretch_spec


def test_the_table_is_the_compiled_models_ranges():
    model = build_stretch_spec().compile()
    joints = {"joint_lift": LIFT_RANGE, "joint_wrist_yaw": WRIST_YAW_RANGE, "joint_wrist_pitch": WRIST_PITCH_RANGE,
              "joint_wrist_roll": WRIST_ROLL_RANGE, "joint_head_pan": HEAD_PAN_RANGE,
              "joint_head_tilt": HEAD_TILT_RANGE}
    for name, expected in joints.items():
        assert np.allclose(model.joint(name).range, expected), name
    assert np.allclose(model.actuator("arm").ctrlrange, ARM_RANGE)
    assert np.allclose(model.actuator("lift").ctrlrange, LIFT_RANGE)


def test_the_arms_ik_limits_come_from_the_table():
    from skills.motion.ik import IKConfig

    assert IKConfig().limits == arm_joint_limits()
    assert arm_joint_limits()["arm"] == ARM_RANGE and arm_joint_limits() is not arm_joint_limits()
