"""Compose the Stretch and a generated apartment into one compiled MuJoCo model."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from worlds.apartment.generator import ApartmentInfo, SplitRanges, generate_apartment
from worlds.stretch import (
    HOME,
    STOW,
    ActuatorLayout,
    StretchConfig,
    build_stretch_spec,
    pose_qpos,
    pose_targets,
)


@dataclass(frozen=True)
class Scene:
    """A compiled model and the static description of what is in it."""

    model: mujoco.MjModel
    apartment: ApartmentInfo
    actuators: ActuatorLayout
    robot_bodies: frozenset[int]


def robot_body_ids(model: mujoco.MjModel) -> frozenset[int]:
    """Every body of the robot's kinematic tree (rooted at base_link)."""
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base_link")
    return frozenset(b for b in range(model.nbody) if model.body_rootid[b] == root)


def fill_keyframes(model: mujoco.MjModel, apartment: ApartmentInfo, actuators: ActuatorLayout) -> None:
    """`home` and `stow` keyframes: the scene at rest with the robot at its start in that pose."""
    default = model.qpos0.copy()
    start = apartment.robot_start
    for key_name, pose in (("home", HOME), ("stow", STOW)):
        k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, key_name)
        qpos = default.copy()
        for joint, value in pose_qpos(model, pose).items():
            qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)]] = value
        for joint, value in (("base_x", start.x), ("base_y", start.y), ("base_yaw", start.yaw)):
            qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)]] = value
        model.key_qpos[k] = qpos
        ctrl = np.zeros(model.nu)
        for name, value in pose_targets(pose).items():
            ctrl[getattr(actuators, name)] = value
        model.key_ctrl[k] = ctrl


def robot_spec(robot: StretchConfig | None = None) -> mujoco.MjSpec:
    """A Stretch spec ready for a scene to be added, with (empty) home/stow keyframes."""
    spec = build_stretch_spec(robot)
    for name in ("home", "stow"):
        spec.add_key().name = name
    return spec


def compile_scene(spec: mujoco.MjSpec, apartment: ApartmentInfo) -> Scene:
    """Compile robot + scene and fill the keyframes at the robot's start."""
    model = spec.compile()
    actuators = ActuatorLayout.from_model(model)
    fill_keyframes(model, apartment, actuators)
    return Scene(model, apartment, actuators, robot_body_ids(model))


def build_scene(seed: int, split: str, robot: StretchConfig | None = None,
                ranges: SplitRanges | None = None) -> Scene:
    """Robot + seeded apartment, compiled, with home/stow keyframes at the robot's start."""
    spec = robot_spec(robot)
    return compile_scene(spec, generate_apartment(spec, seed, split, ranges))
