"""Keyframe demonstrations: the record SLAP learns from, and its HDF5 file format.

One demonstration is one successful execution of one skill by a scripted expert. It holds what
the robot saw and knew when the skill started (the head-scan cloud in the base frame at that
moment, with the detector's binary mask channel of the skill's target, the instruction and the
proprioception) and what the expert did: the interaction point and a short sequence of gripper
keyframes. Every pose is expressed in that start base frame, so a keyframe stays valid while the
base moves to reach it.

The file format is one HDF5 group per episode (``/episodes/<name>``); an episode is written
completely into a temporary group and renamed, so an interrupted collection never leaves a
half-written episode behind and can resume by skipping names already present.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from perception.pointcloud import BASE_FRAME, PointCloud
from worlds.kinematics import JointState

FORMAT_VERSION = 1
MASK_CHANNEL = "semantic"
PROPRIO_FIELDS = ("lift", "arm", "wrist_yaw", "wrist_pitch", "wrist_roll", "gripper", "head_pan", "head_tilt")


def proprio_vector(joints: JointState) -> np.ndarray:
    """The proprioception SLAP conditions on: every joint but the base, whose pose is the frame
    origin. Order: `PROPRIO_FIELDS`."""
    return np.array([getattr(joints, name) for name in PROPRIO_FIELDS], dtype=np.float32)


def _unit_quaternions(q: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(norms < 1e-6):
        raise ValueError("keyframe quaternions must be non-zero")
    q = q / norms
    return np.where(q[:, :1] < 0, -q, q)


@dataclass(frozen=True, eq=False)
class Demo:
    """One skill demonstration.

    Fields:
        skill: the skill's name (e.g. "open_top_drawer"); one multi-task model learns many.
        instruction: the language command the expert was given (one of the skill's phrasings).
        cloud: the aggregated head-scan cloud in the base frame at the skill's start, carrying
            the detector's binary mask channel `MASK_CHANNEL` for the skill's target.
        proprio: (8,) joint positions at the start, `PROPRIO_FIELDS` order.
        interaction_point: (3,) the point the skill acts on (a handle, a rim), base frame, metres.
        positions: (K, 3) gripper grasp-centre positions per keyframe, base frame, metres.
        quaternions: (K, 4) gripper orientations per keyframe, unit (w, x, y, z) with w >= 0.
        gripper: (K,) 1.0 where the gripper is closed at that keyframe, 0.0 where open.
        seed: the episode's world seed; split: "seen" or "unseen".
        meta: anything else worth keeping (furniture name, success details), JSON-serializable.
    """

    skill: str
    instruction: str
    cloud: PointCloud
    proprio: np.ndarray
    interaction_point: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray
    seed: int = 0
    split: str = "seen"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.skill or not self.instruction:
            raise ValueError("a demo needs a skill name and an instruction")
        if self.cloud.frame != BASE_FRAME:
            raise ValueError(f"a demo's cloud must be in the {BASE_FRAME!r} frame, got {self.cloud.frame!r}")
        if MASK_CHANNEL not in self.cloud.channels:
            raise ValueError(f"a demo's cloud must carry the {MASK_CHANNEL!r} mask channel")
        positions = np.asarray(self.positions, dtype=np.float32).reshape(-1, 3)
        k = len(positions)
        if k == 0:
            raise ValueError("a demo needs at least one keyframe")
        quaternions = np.asarray(self.quaternions, dtype=np.float32)
        if quaternions.shape != (k, 4):
            raise ValueError(f"quaternions must be ({k}, 4) like the positions, got {quaternions.shape}")
        gripper = np.asarray(self.gripper, dtype=np.float32)
        if gripper.shape != (k,):
            raise ValueError(f"gripper must be ({k},), got {gripper.shape}")
        proprio = np.asarray(self.proprio, dtype=np.float32)
        if proprio.shape != (len(PROPRIO_FIELDS),):
            raise ValueError(f"proprio must be ({len(PROPRIO_FIELDS)},) in {PROPRIO_FIELDS} order, "
                             f"got {proprio.shape}")
        point = np.asarray(self.interaction_point, dtype=np.float32)
        if point.shape != (3,):
            raise ValueError(f"interaction_point must be (3,), got {point.shape}")
        if self.split not in ("seen", "unseen"):
            raise ValueError(f"split must be 'seen' or 'unseen', got {self.split!r}")
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "quaternions", _unit_quaternions(quaternions))
        object.__setattr__(self, "gripper", gripper)
        object.__setattr__(self, "proprio", proprio)
        object.__setattr__(self, "interaction_point", point)

    @property
    def num_keyframes(self) -> int:
        return len(self.positions)

    @property
    def mask(self) -> np.ndarray:
        """(N,) bool: the points the detector marked as the skill's target."""
        return self.cloud.channels[MASK_CHANNEL] >= 0.5


def _write(group: h5py.Group, demo: Demo) -> None:
    group.attrs["skill"] = demo.skill
    group.attrs["instruction"] = demo.instruction
    group.attrs["seed"] = int(demo.seed)
    group.attrs["split"] = demo.split
    group.attrs["meta"] = json.dumps(demo.meta)
    cloud = group.create_group("cloud")
    cloud.create_dataset("xyz", data=demo.cloud.xyz, compression="gzip")
    cloud.create_dataset("rgb", data=demo.cloud.rgb, compression="gzip")
    channels = cloud.create_group("channels")
    for name, values in demo.cloud.channels.items():
        channels.create_dataset(name, data=values, compression="gzip")
    for name in ("proprio", "interaction_point", "positions", "quaternions", "gripper"):
        group.create_dataset(name, data=getattr(demo, name))


def _read(group: h5py.Group) -> Demo:
    cloud = group["cloud"]
    channels = {name: cloud["channels"][name][()] for name in cloud["channels"]}
    return Demo(
        skill=str(group.attrs["skill"]), instruction=str(group.attrs["instruction"]),
        cloud=PointCloud(cloud["xyz"][()], cloud["rgb"][()], BASE_FRAME, channels),
        proprio=group["proprio"][()], interaction_point=group["interaction_point"][()],
        positions=group["positions"][()], quaternions=group["quaternions"][()], gripper=group["gripper"][()],
        seed=int(group.attrs["seed"]), split=str(group.attrs["split"]), meta=json.loads(group.attrs["meta"]))


class DemoFile:
    """An HDF5 file of demonstrations, one group per episode under ``/episodes``.

    Open it for appending with ``DemoFile(path, "a")`` (created if missing) or for reading with
    mode "r". Episode names are caller-chosen (e.g. ``open_top_drawer/seed_00012``) so a resumed
    collection can skip what it already has.
    """

    def __init__(self, path: str | Path, mode: str = "r") -> None:
        if mode not in ("r", "a"):
            raise ValueError(f"mode must be 'r' or 'a', got {mode!r}")
        self.path = Path(path)
        if mode == "r" and not self.path.is_file():
            raise FileNotFoundError(f"no demo file at {self.path}")
        self._file = h5py.File(self.path, mode)
        if mode == "a":
            self._file.attrs.setdefault("format_version", FORMAT_VERSION)
            self._file.require_group("episodes")
        version = int(self._file.attrs.get("format_version", -1))
        if version != FORMAT_VERSION:
            raise ValueError(f"{self.path} has demo format version {version}; this code reads {FORMAT_VERSION}")

    def __enter__(self) -> DemoFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._file.close()

    def names(self) -> list[str]:
        """Episode names, sorted; nested names come back with their slashes."""
        found: list[str] = []
        self._file["episodes"].visititems(
            lambda name, obj: found.append(name) if isinstance(obj, h5py.Group) and "skill" in obj.attrs else None)
        return sorted(found)

    def __contains__(self, name: str) -> bool:
        return f"episodes/{name}" in self._file and "skill" in self._file[f"episodes/{name}"].attrs

    def __len__(self) -> int:
        return len(self.names())

    def write(self, name: str, demo: Demo) -> None:
        """Add one episode atomically: written under a temporary name, then moved into place."""
        if name in self:
            raise ValueError(f"{self.path} already has an episode named {name!r}")
        tmp = f"incomplete/{name}"
        if tmp in self._file:
            del self._file[tmp]
        _write(self._file.require_group("incomplete").create_group(name), demo)
        self._file.move(tmp, f"episodes/{name}")
        self._file.flush()

    def read(self, name: str) -> Demo:
        if name not in self:
            raise KeyError(f"no episode {name!r} in {self.path}; it has {len(self)} episodes")
        return _read(self._file[f"episodes/{name}"])

    def __iter__(self) -> Iterator[Demo]:
        for name in self.names():
            yield self.read(name)


def load_demos(paths: list[Path] | Path, skills: set[str] | None = None) -> list[Demo]:
    """Every demo in the given files (or every ``*.h5`` under a directory), optionally only some skills."""
    if isinstance(paths, Path | str):
        root = Path(paths)
        paths = sorted(root.glob("**/*.h5")) if root.is_dir() else [root]
    demos = []
    for path in paths:
        with DemoFile(path) as f:
            demos.extend(d for d in f if skills is None or d.skill in skills)
    return demos
