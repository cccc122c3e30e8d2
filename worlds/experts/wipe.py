"""Wipe the stain on the dining table with the held sponge (beyond the paper: success is at
least 70% of the stain's tiles passed over, `worlds.success.surface_wiped`).

The sponge is held from above, as the heuristic pick leaves it. The expert turns the wrist so the
sponge's long side lies along the arm, presses it onto the table and wipes two lanes along the
base's heading (the base drives them), one lane nearer the base and one farther out, each long
enough to pass over the stain's end tiles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.experts.base import ExpertPlan
from worlds.experts.containers import stand_at_support
from worlds.experts.place import hanging_drop, in_gripper_frame, wrist_reaches
from worlds.geometry import to_base
from worlds.joint_limits import WRIST_YAW_RANGE
from worlds.kinematics import GRASP_FRAME
from worlds.reach import Reach, keyframes, kinematics
from worlds.world import World

TOOL = "sponge"
SURFACE = "table"
# How far (m) the pressed sponge's bottom is commanded below the table top, how high it hovers
# before it comes down and after, and how far past the stain's end tiles a lane runs (the
# sponge's centre; its narrow side is 6.6 cm, so the end tiles' centres are passed over).
PRESS = 0.004
HOVER = 0.04
LANE_OVERRUN = 0.01
# The lanes' middles lie this far in from the stain's outer tile centres along the arm (the
# sponge's long side is 10 cm: it passes over tiles within 5 cm of its middle).
LANE_INSET = 0.035
WRIST_YAWS = tuple(np.linspace(*WRIST_YAW_RANGE, 116))
# Yaws whose alignment (the sponge's long side along the arm, 1 = exact) is within this of the
# best count as aligned; of them the one farthest from the wrist's limits is taken (the sponge
# is symmetric, so two yaws half a turn apart align it).
ALIGNED = 0.002


def stain_tiles(world: World) -> tuple[object, np.ndarray]:
    """The stain on the dining table and its tile centres (world, (T, 3))."""
    truth = world.ground_truth()
    stains = truth.stains_on(SURFACE)
    if not stains:
        raise RuntimeError("no stain on the table")
    stain = stains[0]
    pose = truth.body_pose(stain.body)
    local = np.array([[x, y, stain.z] for x, y in stain.tiles])
    return stain, local @ pose[:3, :3].T + pose[:3, 3]


@dataclass(frozen=True)
class WipeTable:
    """Wipe the table's stain with the held sponge.

    Task: turn the sponge (held from above) to lie along the arm, come down onto the table at
    the start of the near lane, press and wipe along the base's heading past the stain's far end
    tiles, move out along the arm to the far lane, wipe back, rise.
    Keyframes (6, closed throughout): hovering over the near lane's start, pressed there, pressed
    at its end, pressed at the far lane's end, pressed at its start, hovering there.
    Randomization: the standoff (nearest free side of the table, arm extension, heading +-3 deg),
    the lanes' inset (+-5 mm) and the press (+-1 mm).
    Success: `surface_wiped` (at least 70% of the table's stain's tiles), after physics settles.
    """

    verb: str = "wipe"
    skill: str = "wipe_table"
    target: str = SURFACE
    holds: str | None = TOOL
    instructions: tuple[str, ...] = ("wipe the table", "clean the stain off the table with the sponge",
                                     "scrub the dirty spot on the table")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        stain, tiles = stain_tiles(world)
        centre = tiles.mean(axis=0)
        pose = stand_at_support(world, centre, rng)
        return {"stain": stain.name, "centre": centre.tolist(), "standoff": pose}

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        kin = kinematics()
        base = world.proprioception().base_pose
        joints = world.joint_state()
        _, tiles = stain_tiles(world)
        local = to_base(tiles, base)
        # Base frame: x along the heading (the lanes), -y along the arm (across them).
        xs, ys = local[:, 0], local[:, 1]
        z = float(tiles[0, 2]) + hanging_drop(world, TOOL) - PRESS + float(rng.uniform(-0.001, 0.001))
        inset = LANE_INSET + float(rng.uniform(-0.005, 0.005))
        near, far = float(ys.max()) - inset, float(ys.min()) + inset
        if near < far:
            near = far = float(ys.mean())
        start, end = float(xs.min()) - LANE_OVERRUN, float(xs.max()) + LANE_OVERRUN
        yaw = self._wrist_yaw(kin, joints, in_gripper_frame(world, TOOL))
        pressed = np.array([[start, near, z], [end, near, z], [end, far, z], [start, far, z]])
        up = np.array([0.0, 0.0, HOVER])
        points = np.vstack([pressed[0] + up, pressed, pressed[3] + up])
        reaches = wrist_reaches(points, yaw, joints.wrist_pitch, joints.wrist_roll)
        positions, quats, grip = keyframes([(r, True) for r in reaches])
        return ExpertPlan(to_base(np.asarray(setup["centre"]), base), positions, quats, grip,
                          {"stain": setup["stain"], "wrist_yaw": yaw})

    @staticmethod
    def _wrist_yaw(kin, joints, tool_in_grasp: np.ndarray) -> float:
        """The wrist yaw (within its range) that turns the sponge's long side (its x axis; its
        pose in the grasp frame given) along the arm, the farthest from the range's ends of those
        that do (`ALIGNED`): a learned keyframe a few degrees past a demo's yaw at a limit cannot
        be reached."""
        long_in_grasp = tool_in_grasp[:3, 0]

        def along_arm(yaw: float) -> float:
            R = kin.frame_pose(Reach(0.0, 0.0, yaw, joints.wrist_pitch, joints.wrist_roll).state(), GRASP_FRAME)
            return abs(float((R[:3, :3] @ long_in_grasp)[1]))

        score = {yaw: along_arm(yaw) for yaw in WRIST_YAWS}
        best = max(score.values())
        low, high = WRIST_YAW_RANGE
        return float(max((yaw for yaw, s in score.items() if s >= best - ALIGNED),
                         key=lambda yaw: min(yaw - low, high - yaw)))

    def success(self, world: World) -> bool:
        return S.surface_wiped(world.ground_truth(), SURFACE)

