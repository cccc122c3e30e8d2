"""The simulated Stretch 3 apartment: robot model, procedural world, sensors, controllers, success checks.

This package is the bottom of the import graph: it imports nothing else of the project.
"""

import os

# MuJoCo picks its OpenGL backend when it is first imported, and its default needs a display.
# EGL renders headless on the CPU; set it before anything below imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

# ruff: noqa: E402

from worlds.control import GRIPPER_CLOSED, GRIPPER_OPEN, RobotCommand
from worlds.observation import CameraImage, Observation, Proprioception
from worlds.world import PhysicsFault, StepResult, World, WorldConfig, make

__all__ = ["GRIPPER_CLOSED", "GRIPPER_OPEN", "CameraImage", "Observation", "PhysicsFault", "Proprioception",
           "RobotCommand", "StepResult", "World", "WorldConfig", "make"]
