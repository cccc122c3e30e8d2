"""Policy-facing data carries no route to ground truth or to the simulator."""

import dataclasses
import pickle

import mujoco
import numpy as np
import pytest

from worlds import Observation, World, make
from worlds.ground_truth import GroundTruth
from worlds.kinematics import JointState
from worlds.observation import CameraImage, Proprioception

ALLOWED_CLASSES = (Observation, CameraImage, Proprioception, JointState)
FORBIDDEN = (World, GroundTruth, mujoco.MjModel, mujoco.MjData)


def walk(value, path="obs"):
    """Yield (path, value) for everything reachable from an observation's fields."""
    yield path, value
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            yield from walk(getattr(value, f.name), f"{path}.{f.name}")
    elif isinstance(value, tuple | list):
        for i, item in enumerate(value):
            yield from walk(item, f"{path}[{i}]")
    elif isinstance(value, dict):
        for k, item in value.items():
            yield from walk(item, f"{path}[{k!r}]")


@pytest.fixture(scope="module")
def observation():
    world = make(seed=1, split="unseen")
    world.step(duration=0.2)
    obs = world.observe()
    yield obs, world
    world.close()


def test_observation_holds_only_plain_values(observation):
    obs, _ = observation
    for path, value in walk(obs):
        assert not isinstance(value, FORBIDDEN), path
        if isinstance(value, np.ndarray):
            assert value.dtype != object, path
            assert not value.flags.writeable, f"{path} must be read-only"
            assert value.base is None or isinstance(value.base, np.ndarray) and value.base.base is None, path
        elif dataclasses.is_dataclass(value):
            assert isinstance(value, ALLOWED_CLASSES), path
        else:
            assert value is None or isinstance(value, str | int | float | bool | tuple | np.floating), (path, value)


def test_observation_arrays_are_copies_not_views_of_the_simulator(observation):
    obs, world = observation
    before = obs.head.depth.copy()
    world.step(duration=0.5)
    world.data.qpos[:] = world.data.qpos + 0.0
    assert np.array_equal(obs.head.depth, before)
    for arr in (obs.head.rgb, obs.head.depth, obs.head.segmentation, obs.head.pose, obs.head.intrinsics):
        assert not np.shares_memory(arr, world.data.qpos) and not np.shares_memory(arr, world.data.xpos)


def test_observation_survives_pickling_without_the_world(observation):
    obs, _ = observation
    clone = pickle.loads(pickle.dumps(obs))
    assert np.array_equal(clone.head.rgb, obs.head.rgb)
    assert clone.proprio == obs.proprio
    assert b"mujoco" not in pickle.dumps(obs)


def test_segmentation_ids_are_opaque_without_the_ground_truth(observation):
    """Ids are small integers; what they mean lives only in GroundTruth.instance_labels()."""
    obs, world = observation
    ids = np.unique(obs.head.segmentation)
    assert ids.dtype.kind == "i" and ids.min() >= 0
    labels = world.ground_truth().instance_labels()
    assert set(ids.tolist()) <= set(labels)
    assert not any(isinstance(getattr(obs.head, f.name), dict) for f in dataclasses.fields(obs.head))
