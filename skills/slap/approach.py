"""The approach step: stand where the demonstrations stood before predicting keyframes.

pi_R predicts keyframes relative to the base, and every demo started from its expert's standoff
(e.g. beside a fridge's handle side, the arm diagonal to the door). At run time the skill starts
wherever navigation left the robot, so before acting it moves to a start pose like the demos',
derived from the predicted interaction point, as the paper does. No ground truth is involved:
the demos' start poses are recovered from their own clouds with the same estimator the skill
uses at run time.

The estimator (`face_frame`): the receptacle face at the interaction point p is a vertical plane
fitted to the cloud's masked points within ``radius`` of p.

* Fit: RANSAC over vertical planes (a plane through two sampled points 3-15 cm apart, containing
  the vertical, i.e. a 2-D line through their x-y), the one with the most points within
  ``inlier_distance`` among those that do not have p behind them (seen from the viewpoint:
  handles and rims sit on or in front of their face, while near a handle the side face of a box
  has it behind), refined by least squares (PCA of the inliers' x-y, twice, re-selecting
  inliers); the best few hypotheses are refined in turn until one keeps p in front and fits its
  points tightly (RMS below ``max_rms``). Handles, knobs and the parts of neighbouring faces are
  outliers.
* Frame: origin = p projected onto the plane (x-y); outward normal n = the plane normal on the
  side of the viewpoint (the camera, i.e. the base origin of the cloud's frame: the robot sees the
  face it stands before); tangent t = n turned +90 degrees (seen from in front of the face, t
  points to the right). The apartment never mirrors furniture, so "right" names the same side of
  a receptacle in every demo (the hinge side of its doors).
* Refusals (`FaceFitError`): fewer than ``min_points`` masked points near p; fewer than
  ``min_inlier_share`` of them on the best plane; inliers spanning less than ``min_extent`` along
  the face or in height (a thin strip: e.g. a horizontal top cut by a vertical plane, or a clump);
  the viewpoint within ``min_view_distance`` of the plane (the side is ambiguous); none of the
  ``candidates`` best planes keeping p in front with an RMS residual below ``max_rms`` (a plane
  cutting diagonally across two faces fits loosely).

Known failure cases: (1) near a corner of a box the side face may outnumber the front within the
radius (seen very obliquely, the front is sparse), and the frame turns by 90 degrees; (2) for
targets without a vertical face (a bottle, an object on a shelf deep inside a fridge) the fitted
plane is whatever is nearby (the shelf's back wall, the object's silhouette), so the statistics are
only as consistent as those scenes; (3) a wrong p_I gives a wrong frame: the approach trusts pi_I;
(4) an open door seen edge-on, or from its inner side (from in front of an open fridge, where
navigation's standoff puts the robot, only the door's inner face is visible while p_I lies on
its outer face, behind it), gives no acceptable plane and is refused: the outward side is the
viewpoint's, and a thin panel seen from behind cannot be told from a box's side face by the
point's depth alone; (5) the detector's mask noise (misses, erosion) thins the points but rarely
biases the plane.

`start_pose_statistics(demos)` expresses each demo's start pose (the origin of its cloud's base
frame) in its own face frame: along-normal distance, lateral offset along t and the heading
relative to facing the face, and keeps per skill the median and the 5-95 % range.
`approach_pose(stats, frame)` turns them back into an odometry pose before a run-time frame.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from perception.pointcloud import PointCloud
from skills.slap.demos import MASK_CHANNEL, Demo
from worlds.geometry import wrap_angle

Pose = tuple[float, float, float]


class FaceFitError(ValueError):
    """No usable face at the point: the message says which check failed."""


@dataclass(frozen=True)
class FaceConfig:
    """How the face at the interaction point is estimated (see the module docstring).

    Fields:
        radius: m; masked points within this 3-D distance of the point are fitted.
        min_points: fewest masked points within the radius.
        max_points: at most this many (a seeded uniform sample) go into the fit.
        inlier_distance: m; a point within this of the plane is an inlier.
        iterations: RANSAC hypotheses.
        min_inlier_share: the best plane must hold at least this share of the points.
        min_extent: m; the inliers' 5-95 % spread along the face and in height must reach this.
        min_view_distance: m; the viewpoint must be this far from the plane.
        max_behind: m; planes with the interaction point farther than this behind them (on the
            side away from the viewpoint) are not candidates: handles and rims sit in front of
            or on their face, while the side face of a box near a handle has it behind.
        max_rms: m; the inliers' RMS distance to the refined plane must stay below this (a plane
            cutting diagonally across two faces collects points but fits them loosely).
        candidates: how many of the best hypotheses are refined in turn until one passes the
            ``max_behind`` and ``max_rms`` checks.
        seed: the RANSAC generator's seed (the same cloud gives the same frame).
    """

    radius: float = 0.3
    min_points: int = 30
    max_points: int = 4000
    inlier_distance: float = 0.015
    iterations: int = 256
    min_inlier_share: float = 0.25
    min_extent: float = 0.08
    min_view_distance: float = 0.05
    max_behind: float = 0.02
    max_rms: float = 0.006
    candidates: int = 16
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("radius", "inlier_distance", "min_extent", "min_view_distance"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.max_behind < 0:
            raise ValueError(f"max_behind must be >= 0, got {self.max_behind}")
        if self.min_points < 3 or self.max_points < self.min_points or self.iterations < 1 or self.candidates < 1:
            raise ValueError("need min_points >= 3, max_points >= min_points, iterations >= 1 and candidates >= 1")
        if not self.max_rms > 0:
            raise ValueError(f"max_rms must be positive, got {self.max_rms}")
        if not 0 < self.min_inlier_share <= 1:
            raise ValueError(f"min_inlier_share must be in (0, 1], got {self.min_inlier_share}")


@dataclass(frozen=True)
class FaceFrame:
    """A receptacle face as a 2-D frame in some horizontal frame (base or odometry).

    origin: (2,) the interaction point projected onto the face; normal: (2,) unit, outward (toward
    the viewpoint); tangent: (2,) unit, the normal turned +90 degrees; height: the point's z;
    inliers / points: the fit's support; rms: m, the inliers' distance to the plane.
    """

    origin: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    height: float = 0.0
    inliers: int = 0
    points: int = 0
    rms: float = 0.0

    @property
    def facing_angle(self) -> float:
        """The heading that looks straight at the face (along the inward normal)."""
        return math.atan2(-float(self.normal[1]), -float(self.normal[0]))

    def transformed(self, pose: Pose) -> FaceFrame:
        """This frame (given in the base frame at ``pose``) in the frame ``pose`` is given in."""
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        return dataclasses.replace(self, origin=rot @ self.origin + np.array([x, y]), normal=rot @ self.normal,
                                   tangent=rot @ self.tangent)

    def pose_in_frame(self, pose: Pose) -> tuple[float, float, float]:
        """(along-normal distance, lateral offset along the tangent, heading relative to facing the
        face: 0 looks straight at it, +pi/2 has it on the left)."""
        d = np.array(pose[:2], dtype=float) - self.origin
        return float(d @ self.normal), float(d @ self.tangent), wrap_angle(pose[2] - self.facing_angle)

    def pose_from(self, distance: float, lateral: float, heading: float) -> Pose:
        """The inverse of `pose_in_frame`."""
        xy = self.origin + distance * self.normal + lateral * self.tangent
        return float(xy[0]), float(xy[1]), wrap_angle(self.facing_angle + heading)


def _line_fit(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid, unit normal) of the least-squares line through xy (M, 2)."""
    c = xy.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((xy - c).T))
    return c, vecs[:, 0]


def _spread(values: np.ndarray) -> float:
    lo, hi = np.percentile(values, [5, 95])
    return float(hi - lo)


def face_frame(cloud: PointCloud | np.ndarray, point, mask: np.ndarray | None = None,
               config: FaceConfig | None = None, viewpoint=(0.0, 0.0)) -> FaceFrame:
    """The face at ``point`` from the masked points of ``cloud`` near it, in the cloud's frame.

    ``cloud``: a `PointCloud` (its `MASK_CHANNEL` is the mask unless ``mask`` is given) or (N, 3)
    points; ``mask``: (N,) bool; ``viewpoint``: (x, y) the face is seen from (the base origin for
    a base-frame cloud). Raises `FaceFitError` when no face can be trusted.
    """
    config = config or FaceConfig()
    xyz, mask = _masked_points(cloud, mask)
    p = np.asarray(point, dtype=np.float64).reshape(3)
    near = xyz[mask]
    near = near[np.linalg.norm(near - p, axis=1) <= config.radius]
    if len(near) < config.min_points:
        raise FaceFitError(f"too few mask points: {len(near)} within {config.radius} m of the interaction "
                           f"point (need {config.min_points})")
    rng = np.random.default_rng(config.seed)
    if len(near) > config.max_points:
        near = near[rng.choice(len(near), config.max_points, replace=False)]
    xy = near[:, :2]
    view = np.asarray(viewpoint, dtype=np.float64)
    distances, support = _vertical_planes(xy, p, view, config, rng)
    inliers = _best_refined_plane(xy, p, view, distances, support, config)
    return _frame_on(xy, near, inliers, p, view, config)


def _masked_points(cloud: PointCloud | np.ndarray, mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The cloud's points (N, 3, float64) and the mask (N, bool) `face_frame` fits."""
    if isinstance(cloud, PointCloud):
        xyz = cloud.xyz
        if mask is None:
            if MASK_CHANNEL not in cloud.channels:
                raise FaceFitError(f"the cloud has no {MASK_CHANNEL!r} mask channel and no mask was given")
            mask = cloud.channels[MASK_CHANNEL] >= 0.5
    else:
        xyz = np.asarray(cloud)
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    mask = np.ones(len(xyz), bool) if mask is None else np.asarray(mask, dtype=bool).reshape(-1)
    if len(mask) != len(xyz):
        raise FaceFitError(f"the mask has {len(mask)} entries for {len(xyz)} points")
    return xyz, mask


def _vertical_planes(xy: np.ndarray, p: np.ndarray, view: np.ndarray, config: FaceConfig,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC over vertical planes, all hypotheses at once: each point's distance to each
    hypothesis (H, M) and each hypothesis's support (its inliers; -1 where it has the point
    behind it)."""
    # Pairs 3-15 cm apart (local pairs lie on one face far more often than random ones).
    i, j = rng.integers(len(xy), size=(2, 4 * config.iterations))
    direction = xy[j] - xy[i]
    length = np.linalg.norm(direction, axis=1)
    good = np.flatnonzero((length > 0.03) & (length < 0.15))[:config.iterations]
    if not len(good):
        raise FaceFitError("degenerate fit: no two mask points near the interaction point lie 3-15 cm "
                           "apart horizontally")
    direction, anchor = direction[good] / length[good, None], xy[i[good]]
    normals = np.column_stack([-direction[:, 1], direction[:, 0]])
    # Orient each hypothesis toward the viewpoint; the point must not lie behind its face.
    normals *= np.where(np.einsum("hk,hk->h", normals, view - anchor) < 0, -1.0, 1.0)[:, None]
    ahead = np.einsum("hk,hk->h", normals, p[:2] - anchor) >= -config.max_behind
    if not ahead.any():
        raise FaceFitError("degenerate fit: every vertical plane through the mask points has the "
                           "interaction point behind it")
    distances = np.abs(np.einsum("hk,hmk->hm", normals, xy[None] - anchor[:, None]))
    support = np.where(ahead, (distances < config.inlier_distance).sum(axis=1), -1)
    return distances, support


def _best_refined_plane(xy: np.ndarray, p: np.ndarray, view: np.ndarray, distances: np.ndarray,
                        support: np.ndarray, config: FaceConfig) -> np.ndarray:
    """The inliers (M, bool) of the first of the ``candidates`` best-supported hypotheses that,
    refined by least squares, keeps the point in front and fits tightly."""
    inliers, rejected = None, []
    for best in np.argsort(-support, kind="stable")[:config.candidates]:
        if support[best] < 3:
            break
        candidate = distances[best] < config.inlier_distance
        for _ in range(2):
            centre, normal = _line_fit(xy[candidate])
            candidate = np.abs((xy - centre) @ normal) < config.inlier_distance
        if candidate.sum() < 3:
            continue
        centre, normal = _line_fit(xy[candidate])
        normal = normal if (view - centre) @ normal >= 0 else -normal
        rms = float(np.sqrt(np.mean(((xy[candidate] - centre) @ normal) ** 2)))
        if (p[:2] - centre) @ normal >= -config.max_behind and rms <= config.max_rms:
            inliers = candidate
            break
        rejected.append("the point behind it" if (p[:2] - centre) @ normal < -config.max_behind
                        else f"a loose fit (RMS {rms:.4f} m > {config.max_rms})")
    if inliers is None:
        raise FaceFitError("degenerate fit: every well-supported vertical plane has "
                           + (", ".join(sorted(set(rejected))) or "fewer than 3 points"))
    return inliers


def _frame_on(xy: np.ndarray, near: np.ndarray, inliers: np.ndarray, p: np.ndarray, view: np.ndarray,
              config: FaceConfig) -> FaceFrame:
    """The face frame on the plane fitted to ``inliers``, after the checks of its support, its
    extent and the viewpoint's side (see the module docstring)."""
    count = int(inliers.sum())
    if count < max(3, config.min_inlier_share * len(xy)):
        raise FaceFitError(f"degenerate fit: the best vertical plane holds {count} of {len(xy)} mask points "
                           f"(need {config.min_inlier_share:.0%})")
    centre, normal = _line_fit(xy[inliers])
    tangent = np.array([-normal[1], normal[0]])
    along, height = _spread(xy[inliers] @ tangent), _spread(near[inliers, 2])
    if min(along, height) < config.min_extent:
        raise FaceFitError(f"degenerate fit: the plane's points span {along:.3f} m along the face and "
                           f"{height:.3f} m in height (need {config.min_extent} m each)")
    side = float((view - centre) @ normal)
    if abs(side) < config.min_view_distance:
        raise FaceFitError(f"degenerate fit: the viewpoint is {abs(side):.3f} m from the face's plane, "
                           "so its outward side is ambiguous")
    if side < 0:
        normal = -normal
    behind = float((p[:2] - centre) @ normal)
    if behind < -config.max_behind:
        raise FaceFitError(f"degenerate fit: the interaction point lies {-behind:.3f} m behind the fitted face")
    tangent = np.array([-normal[1], normal[0]])
    origin = p[:2] - float((p[:2] - centre) @ normal) * normal
    rms = float(np.sqrt(np.mean(((xy[inliers] - centre) @ normal) ** 2)))
    return FaceFrame(origin, normal, tangent, float(p[2]), count, len(xy), rms)


@dataclass(frozen=True)
class StartPoseStats:
    """A skill's demo start poses in the face frame: medians and 5-95 % ranges.

    distance: m along the outward normal; lateral: m along the tangent; heading: rad, base yaw
    minus the heading that faces the face (the circular median; its range is relative to it,
    wrapped; a Stretch with its arm, base -y, pointing at the face has +pi/2); demos:
    how many demos gave a frame; failed: how many were refused by the estimator.
    """

    distance: float
    lateral: float
    heading: float
    distance_range: tuple[float, float]
    lateral_range: tuple[float, float]
    heading_range: tuple[float, float]
    demos: int
    failed: int = 0

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> StartPoseStats:
        return cls(**{k: tuple(float(x) for x in v) if isinstance(v, list) else v for k, v in d.items()})

    def covers(self, distance: float, lateral: float, heading: float, margin: tuple[float, float] = (0.0, 0.0)
               ) -> bool:
        """Whether a pose in the face frame lies within the demos' ranges (widened by ``margin``: m, rad)."""
        m, a = margin
        dh = wrap_angle(heading - self.heading)
        return (self.distance_range[0] - m <= distance <= self.distance_range[1] + m
                and self.lateral_range[0] - m <= lateral <= self.lateral_range[1] + m
                and self.heading_range[0] - a <= dh <= self.heading_range[1] + a)


@dataclass(frozen=True)
class ApproachTable:
    """What the approach step needs at run time: the estimator's settings and each skill's
    statistics; ``refused``: skills none of whose demos gave a frame, with the first reason."""

    face: FaceConfig = field(default_factory=FaceConfig)
    skills: dict[str, StartPoseStats] = field(default_factory=dict)
    refused: dict[str, str] = field(default_factory=dict)

    def to_meta(self) -> dict:
        return {"face": dataclasses.asdict(self.face), "skills": {k: v.to_dict() for k, v in self.skills.items()},
                "refused": dict(self.refused)}

    @classmethod
    def from_meta(cls, meta: dict | None) -> ApproachTable | None:
        """None for checkpoints written before the approach step existed."""
        if not meta:
            return None
        return cls(FaceConfig(**meta.get("face", {})),
                   {k: StartPoseStats.from_dict(v) for k, v in meta.get("skills", {}).items()},
                   dict(meta.get("refused", {})))


def circular_median(angles: np.ndarray) -> float:
    """The median of angles (rad) measured from their circular mean, wrapped to (-pi, pi]."""
    mean = math.atan2(float(np.sin(angles).sum()), float(np.cos(angles).sum()))
    return wrap_angle(mean + float(np.median([wrap_angle(a - mean) for a in angles])))


def start_pose_statistics(demos: list[Demo], config: FaceConfig | None = None) -> ApproachTable:
    """Per skill, the demos' start poses (their clouds' base-frame origins) in their own face
    frames, estimated with `face_frame` on each demo's cloud, mask and interaction point."""
    config = config or FaceConfig()
    poses: dict[str, list[tuple[float, float, float]]] = {}
    failed: dict[str, list[str]] = {}
    for demo in demos:
        poses.setdefault(demo.skill, [])
        try:
            frame = face_frame(demo.cloud, demo.interaction_point, demo.mask, config)
        except FaceFitError as err:
            failed.setdefault(demo.skill, []).append(str(err))
            continue
        poses[demo.skill].append(frame.pose_in_frame((0.0, 0.0, 0.0)))
    skills, refused = {}, {}
    for skill, rows in sorted(poses.items()):
        bad = failed.get(skill, [])
        if not rows:
            refused[skill] = bad[0]
            continue
        a = np.array(rows)
        heading = circular_median(a[:, 2])
        rel = np.array([wrap_angle(h - heading) for h in a[:, 2]])

        def band(v):
            lo, hi = np.percentile(v, [5, 95])
            return float(lo), float(hi)

        skills[skill] = StartPoseStats(float(np.median(a[:, 0])), float(np.median(a[:, 1])), heading,
                                       band(a[:, 0]), band(a[:, 1]), band(rel), len(rows), len(bad))
    return ApproachTable(config, skills, refused)


def approach_pose(stats: StartPoseStats, frame: FaceFrame) -> Pose:
    """The demo-like start pose before ``frame`` (its frame's coordinates, e.g. odometry)."""
    return frame.pose_from(stats.distance, stats.lateral, stats.heading)


def demo_like_poses(stats: StartPoseStats, frame: FaceFrame, steps: int = 5) -> list[Pose]:
    """Start poses before ``frame`` spanning the demos' 5-95 % ranges (``steps`` values per
    component), nearest the median first (distance measured in units of each range's width): the
    fall-backs when the median pose itself is blocked on the robot's map."""
    def values(lo: float, hi: float, centre: float) -> np.ndarray:
        return np.unique(np.r_[centre, np.linspace(lo, hi, steps)])

    d = values(*stats.distance_range, stats.distance)
    lat = values(*stats.lateral_range, stats.lateral)
    h = values(*stats.heading_range, 0.0)
    grid = np.stack(np.meshgrid(d, lat, h, indexing="ij"), axis=-1).reshape(-1, 3)
    widths = np.array([np.ptp(stats.distance_range), np.ptp(stats.lateral_range), np.ptp(stats.heading_range)])
    cost = np.linalg.norm((grid - [stats.distance, stats.lateral, 0.0]) / np.maximum(widths, 1e-3), axis=1)
    return [frame.pose_from(a, b, stats.heading + c) for a, b, c in grid[np.argsort(cost, kind="stable")]]
