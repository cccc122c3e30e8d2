"""Assembling a `SkillContext` for a world: the robot interface, a detector and empty maps."""

from __future__ import annotations

from perception.detector import DetectorConfig, SegmentationDetector
from skills.base import SkillContext
from skills.motion.arm import ArmMotion
from skills.motion.follower import Robot
from skills.motion.ik import StretchIK
from skills.world_model import WorldModel
from worlds.kinematics import StretchKinematics
from worlds.world import World


def context_for(world: World, detector: DetectorConfig | None = None, robot: Robot | None = None) -> SkillContext:
    """A fresh context on ``world``. The detector's simulated sensor model is the one part that
    reads the world's segmentation labels (docs/DESIGN.md); skills receive only the detector.

    ``robot`` replaces the world as the interface skills drive, e.g. a recording proxy around it.
    """
    robot = robot or world
    kinematics = StretchKinematics()
    return SkillContext(robot=robot, world_model=WorldModel(SegmentationDetector.for_world(world, detector)),
                        ik=StretchIK(kinematics=kinematics), arm=ArmMotion(robot, kinematics=kinematics))
