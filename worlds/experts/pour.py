"""Pour the held cup of candies into the bowl (the SLAP paper's Stretch task "pour into bowl").

The cup is held from above (gripper pointing down), as the heuristic pick leaves it; the
collection's set-up grasps it physically and then puts the candies back into it (they stay on
the table when the set-up lifts the cup away from them). Tipping the wrist's pitch swings the
cup about the wrist, so the grasp has to stand off the bowl for the cup's mouth to come over
its middle: the expert knows the cup in the gripper's frame (ground truth at the skill's start)
and puts the grasp where forward kinematics of the tipped wrist brings the mouth over the bowl,
with the cup's lowest point above the rim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.apartment.objects import candy_offsets
from worlds.experts.base import ExpertPlan, set_object
from worlds.experts.containers import container_frame, move_near_edge, stand_at_support
from worlds.experts.place import in_gripper_frame, wrist_reaches
from worlds.geometry import to_base
from worlds.joint_limits import WRIST_YAW_RANGE
from worlds.kinematics import GRASP_FRAME
from worlds.reach import Reach, keyframes, kinematics
from worlds.world import World

CUP = "cup of candies"
BOWL = "bowl"
# The wrist pitch's upper limit (rad): pointing down is -pi/2, so the cup tips at most ~2.1 rad.
PITCH_MAX = 0.56
# Fractions of the full tip at the keyframes between upright and fully tipped.
PART_TIP = 0.55
# Height (m) of the upright cup's bottom over the rim at the first keyframe, and of the tipped
# cup's lowest point over the rim.
UPRIGHT_CLEARANCE = 0.04
TIPPED_CLEARANCE = 0.02
# Wrist yaws tried (rad, the wrist's range): the cup is round, so any yaw holds it alike, and the
# yaw decides which way the tip swings the gripper (along the arm, which the arm's extension makes
# up for, or along the base's heading, which the base has to drive).
WRIST_YAWS = tuple(np.linspace(*WRIST_YAW_RANGE, 24))


def refill_cup(world: World, rng: np.random.Generator) -> None:
    """Put every candy back into the cup where it now is (upright, in the gripper): a constructed
    start state, the same two layers the generator starts them in, jittered by 2 mm."""
    truth = world.ground_truth()
    origin, yaw = container_frame(world, CUP)
    c, s = math.cos(yaw), math.sin(yaw)
    for name, (ox, oy, oz) in zip(sorted(truth.object_names(role="candy"), key=lambda n: int(n[5:])),
                                  candy_offsets(), strict=False):
        dx, dy = rng.uniform(-0.002, 0.002, 2)
        set_object(world, name, (origin[0] + c * (ox + dx) - s * (oy + dy), origin[1] + s * (ox + dx) + c * (oy + dy),
                                 origin[2] + oz + 0.004))
    world.step(duration=0.4)


def _cup_points(radius: float, height: float, samples: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """The cup's bottom and mouth rims as points in its own frame (z up from its base), and the
    mouth's centre."""
    a = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    ring = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)], axis=1)
    return np.vstack([ring, ring + [0.0, 0.0, height]]), np.array([0.0, 0.0, height])


@dataclass(frozen=True)
class PourIntoBowl:
    """Pour the candies from the held cup into the bowl.

    Task: carry the cup upright over the bowl, tip it (wrist pitch up from pointing down) in two
    steps until its mouth, over the bowl's middle, points down past level, hold it there while
    the candies fall, and right it again over the bowl. Lift, arm and the base's travel along its
    heading keep the mouth over the bowl's middle and the cup's lowest point above the rim as the
    wrist turns.
    Keyframes (5, closed throughout): upright above (the cup's bottom 4 cm over the rim), part
    tipped, fully tipped, fully tipped 0.1 rad further (the candies' time to fall), upright above.
    Randomization: the bowl's place near its table's edge, the standoff (nearest free side, arm
    extension, heading +-3 deg), the tip (1.85-2.05 rad), the mouth's aim (+-1 cm about the
    bowl's middle).
    Success: `candies_in` the bowl (at least half the candies), after physics settles.
    """

    verb: str = "pour_into"
    skill: str = "pour_into_bowl"
    target: str = BOWL
    holds: str | None = CUP
    instructions: tuple[str, ...] = ("pour the candies into the bowl", "pour it into the bowl",
                                     "empty the cup into the bowl on the table")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        truth = world.ground_truth()
        move_near_edge(world, BOWL, rng)
        origin, _ = container_frame(world, BOWL)
        pose = stand_at_support(world, origin, rng)
        rim = float(origin[2] + truth.object(BOWL).height)
        return {"container": BOWL, "centre": origin.tolist(), "rim": rim, "standoff": pose}

    def after_grasp(self, world: World, rng: np.random.Generator, setup: dict) -> None:
        refill_cup(world, rng)

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        truth = world.ground_truth()
        kin = kinematics()
        base = world.proprioception().base_pose
        joints = world.joint_state()
        cup_in_grasp = in_gripper_frame(world, CUP)
        centre = to_base(np.asarray(setup["centre"]), base)
        aim = centre[:2] + rng.uniform(-0.01, 0.01, 2)
        rim = float(setup["rim"])
        tilt = float(rng.uniform(1.85, 2.05))
        info = truth.object(CUP)
        cup = _cup_points(info.radius, info.height)
        found, problem = [], RuntimeError("no wrist turn within the wrist's range")
        for yaw in WRIST_YAWS:
            try:
                found.append(self._reaches(kin, cup, cup_in_grasp, aim, rim, tilt, float(yaw), joints))
            except RuntimeError as err:
                problem = err
        if not found:
            raise problem
        # The wrist turn that leaves the base the least driving along its heading.
        reaches = min(found, key=lambda rs: max(abs(r.forward) for r in rs))
        positions, quats, grip = keyframes([(r, True) for r in reaches])
        return ExpertPlan(np.array([*aim, rim]), positions, quats, grip,
                          {"container": BOWL, "tilt": tilt, "rim": rim})

    @staticmethod
    def _reaches(kin, cup: tuple[np.ndarray, np.ndarray], cup_in_grasp: np.ndarray, aim: np.ndarray,
                 rim: float, tilt: float, yaw: float, joints) -> list[Reach]:
        """The five keyframes' joint solutions (class docstring) with the wrist turned to ``yaw``:
        at each pitch the grasp stands where the tipped cup (``cup``: its rims and mouth,
        `_cup_points`) has its mouth over ``aim`` (base frame) and its lowest point above ``rim``;
        raises RuntimeError when one is out of reach."""
        roll = joints.wrist_roll
        rims, mouth = cup
        pitches = [joints.wrist_pitch + f * tilt for f in (0.0, PART_TIP, 1.0)] + [joints.wrist_pitch + tilt + 0.1]
        pitches = [min(p, PITCH_MAX) for p in pitches]
        grasps = []
        for k, pitch in enumerate(pitches):
            R = kin.frame_pose(Reach(0.0, 0.0, yaw, pitch, roll).state(), GRASP_FRAME)[:3, :3]
            Rc, tc = R @ cup_in_grasp[:3, :3], R @ cup_in_grasp[:3, 3]
            lowest = float(np.min((rims @ Rc.T + tc)[:, 2]))
            mouth_at = Rc @ mouth + tc
            z = rim + (UPRIGHT_CLEARANCE if k == 0 else TIPPED_CLEARANCE) - lowest
            grasps.append(np.array([aim[0] - mouth_at[0], aim[1] - mouth_at[1], z]))
        # Upright: over the bowl at the first tip's grasp, so the tip starts from above the bowl.
        upright = np.array([grasps[1][0], grasps[1][1], grasps[0][2]])
        points = np.array([upright, *grasps[1:], upright])
        return [wrist_reaches(p[None], yaw, pitch, roll)[0]
                for p, pitch in zip(points, [pitches[0], *pitches[1:], pitches[0]], strict=True)]

    def success(self, world: World) -> bool:
        return S.candies_in(world.ground_truth(), BOWL)
