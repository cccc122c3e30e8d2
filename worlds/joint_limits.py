"""The Stretch 3's joint ranges: the one table of them that the model, the IK, the experts and
the skills read.

Ranges are (low, high) in m or rad, as the URDF gives them (`worlds.stretch` builds the model
from it; a test checks the compiled model against this table); the arm's is the total
extension of its four telescoping segments. A skill's own margin below a limit (a lift goal
kept under the top) is that skill's named constant, not an entry here.
"""

from __future__ import annotations

LIFT_RANGE = (0.0, 1.1)
ARM_RANGE = (0.0, 0.52)
WRIST_YAW_RANGE = (-1.75, 4.0)
WRIST_PITCH_RANGE = (-1.57, 0.56)
WRIST_ROLL_RANGE = (-3.14, 3.14)
HEAD_PAN_RANGE = (-3.9, 1.5)
HEAD_TILT_RANGE = (-1.53, 0.79)


def arm_joint_limits() -> dict[str, tuple[float, float]]:
    """The ranges of the joints the arm's IK solves for, by joint name (a fresh dict)."""
    return {"lift": LIFT_RANGE, "arm": ARM_RANGE, "wrist_yaw": WRIST_YAW_RANGE, "wrist_pitch": WRIST_PITCH_RANGE,
            "wrist_roll": WRIST_ROLL_RANGE}
