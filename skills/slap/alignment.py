"""Face-aligned crops: pi_R reads and predicts in the frame of the receptacle's face, not the base's.

pi_R's keyframes are offsets from p_I, and in the paper they are expressed in the robot's base
frame. A door's arc then turns with the robot's heading before the door: the demos stood within
about +-10 degrees of their median heading, the approach step accepts up to 15 degrees more, and
at the end of a 40 cm arc 10-25 degrees move the keyframe 7-17 cm off the handle's circle, where
the bar slides out of the fingers (on dev seeds the learned door openings reached
every keyframe and left the door at 8-50% of its travel). Driving to the demos' median pose
first opened 8 of 10 doors instead of 4, but cost the drawers and the closings their success
elsewhere (17 of 24 against 22), so the base pose is not the place to fix it.

Here the crop, the interaction point's keyframes and their orientations are turned about the
vertical through p_I so that the face's outward normal (`approach.face_frame`, fitted to the
masked points near p_I, the same estimator as the approach step's) points along the frame's +x;
pi_R learns and predicts there, and the prediction is turned back. A skill is aligned when the
face fit succeeded on at least ``min_share`` of its training demos (not a bowl, a basket or a
person, where the fit finds whatever is nearby) and their face directions spread over at least
``min_spread`` (5-95 %): the doors' demos stood within +-10 degrees, the drawers' within +-3,
where the base frame is already the face's and a fit's error of a degree or two would only
turn a pull that must follow the drawer's slide. When the fit fails at run time for an aligned
skill, the circular median of its demos' normal directions in the base frame stands in (the
approach step put the robot where the demos stood).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from perception.pointcloud import PointCloud
from skills.slap.approach import FaceConfig, FaceFitError, circular_median, face_frame
from skills.slap.datasets import matrix_to_quaternion, quaternion_to_matrix
from skills.slap.demos import MASK_CHANNEL, Demo
from worlds.geometry import rot_z


def turn_points(xyz: np.ndarray, centre: np.ndarray, yaw: float) -> np.ndarray:
    """(N, 3) points turned by ``yaw`` about the vertical through ``centre``."""
    centre = np.asarray(centre, dtype=np.float64).reshape(1, 3)
    return ((np.asarray(xyz, dtype=np.float64) - centre) @ rot_z(yaw).T + centre).astype(np.float32)


def turn_quaternions(q: np.ndarray, yaw: float) -> np.ndarray:
    """(K, 4) orientations (w, x, y, z) turned by ``yaw`` about the vertical (w >= 0)."""
    return matrix_to_quaternion(rot_z(yaw)[None] @ quaternion_to_matrix(q))


def face_yaw(cloud: PointCloud, point: np.ndarray, config: FaceConfig) -> float:
    """The direction of the outward face normal at ``point`` in the cloud's frame; raises
    `FaceFitError` when there is no face to fit."""
    mask = cloud.channels.get(MASK_CHANNEL)
    if mask is None:
        raise FaceFitError(f"the cloud has no {MASK_CHANNEL!r} mask channel")
    frame = face_frame(cloud, point, np.asarray(mask) >= 0.5, config)
    return math.atan2(float(frame.normal[1]), float(frame.normal[0]))


def aligned_demo(demo: Demo, yaw: float) -> Demo:
    """The demo turned by ``-yaw`` about the vertical through its interaction point: a face whose
    normal had direction ``yaw`` then faces +x. Only pi_R's inputs and targets change (the
    proprioception is the robot's and stays)."""
    p = demo.interaction_point
    cloud = PointCloud(turn_points(demo.cloud.xyz, p, -yaw), demo.cloud.rgb, demo.cloud.frame, demo.cloud.channels)
    return dataclasses.replace(demo, cloud=cloud, positions=turn_points(demo.positions, p, -yaw),
                               quaternions=turn_quaternions(demo.quaternions, -yaw))


@dataclass(frozen=True)
class FaceAlignment:
    """Which skills pi_R sees face-aligned, and each one's stand-in direction.

    Fields:
        face: the face estimator (the same at training and at run time).
        fallback_yaw: aligned skill -> the circular median of its demos' face-normal directions
            in their base frames (rad), used when the run-time fit fails.
    """

    face: FaceConfig
    fallback_yaw: dict[str, float]

    def aligned(self, skill: str | None) -> bool:
        return skill is not None and skill in self.fallback_yaw

    def yaw(self, skill: str, cloud: PointCloud, point: np.ndarray) -> tuple[float, bool]:
        """(direction to align with, whether it came from a fit at ``point``) for an aligned skill."""
        if not self.aligned(skill):
            raise KeyError(f"{skill!r} is not a face-aligned skill; aligned: {', '.join(sorted(self.fallback_yaw))}")
        try:
            return face_yaw(cloud, point, self.face), True
        except FaceFitError:
            return self.fallback_yaw[skill], False

    def to_meta(self) -> dict:
        return {"face": dataclasses.asdict(self.face), "fallback_yaw": dict(sorted(self.fallback_yaw.items()))}

    @classmethod
    def from_meta(cls, meta: dict | None) -> FaceAlignment | None:
        """None for checkpoints trained without alignment."""
        if not meta:
            return None
        return cls(FaceConfig(**meta["face"]), {k: float(v) for k, v in meta["fallback_yaw"].items()})


def face_alignment(demos: list[Demo], config: FaceConfig, min_share: float = 0.9, min_spread: float = 0.2
                   ) -> FaceAlignment:
    """The skills of ``demos`` whose demos gave a face fit at least ``min_share`` of the time with
    directions spread over at least ``min_spread`` rad (5-95 %), each with the circular median
    of its fitted directions as the stand-in."""
    if not 0 < min_share <= 1:
        raise ValueError(f"min_share must be in (0, 1], got {min_share}")
    if min_spread < 0:
        raise ValueError(f"min_spread must be >= 0 rad, got {min_spread}")
    fitted: dict[str, list[float]] = {}
    counts: dict[str, int] = {}
    for demo in demos:
        counts[demo.skill] = counts.get(demo.skill, 0) + 1
        try:
            yaw = face_yaw(demo.cloud, demo.interaction_point, config)
        except FaceFitError:
            continue
        fitted.setdefault(demo.skill, []).append(yaw)
    fallback = {}
    for skill, yaws in sorted(fitted.items()):
        median = circular_median(np.array(yaws))
        lo, hi = np.percentile([math.remainder(y - median, 2 * math.pi) for y in yaws], [5, 95])
        if len(yaws) >= min_share * counts[skill] and hi - lo >= min_spread:
            fallback[skill] = median
    return FaceAlignment(config, fallback)
