"""A segmentation-based stand-in for Detic: masks from the renderer, names matched by text embeddings.

No open-vocabulary detector ships offline, so `SegmentationDetector` simulates
one. Its masks are the renderer's instance segments (which the `Observation`
carries without saying what they are); what each segment *is* comes from a
``label_source`` the caller passes in, normally `labels_from_ground_truth` of the
world. This is the one place in perception allowed to know that mapping: it is
the detector's sensor model, as docs/DESIGN.md permits.

What makes it a detector rather than an oracle:

* Words, not ids: a query is matched to category names by MiniLM cosine similarity
  ("refrigerator" finds the fridge, "drawer" finds both drawers, "cup" does not find the mug),
  and the match strength scales the score.
* Confidence: score = similarity x size confidence (small, distant segments score low) plus
  noise; detections under a threshold are dropped.
* A noise model, on by default (`NoiseModel`): misses, false positives (another visible
  segment reported as the query, as a detector confuses a mug for a cup) and mask erosion.

Each detection has its mask, score and 3D centroid (odometry frame, from depth and the
kinematic camera pose), and `semantic_mask` gives SLAP's binary per-pixel query channel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from perception.pointcloud import deproject
from perception.text import TextEncoder
from worlds.observation import CameraImage

LabelSource = Mapping[int, str] | Callable[[], Mapping[int, str]]


class _HasInstanceLabels(Protocol):
    def instance_labels(self) -> Mapping[int, tuple[str, str]]: ...


class _HasGroundTruth(Protocol):
    def ground_truth(self) -> _HasInstanceLabels: ...


def labels_from_ground_truth(truth: _HasInstanceLabels) -> dict[int, str]:
    """Segmentation id -> category name, from the world's ground truth (the sensor model's input)."""
    return {seg_id: category for seg_id, (_, category) in truth.instance_labels().items()}


@dataclass(frozen=True)
class NoiseModel:
    """How the simulated detector errs. Rates are per call, so each view of a scan errs independently.

    Fields:
        miss_rate: probability that a segment that should be detected is not (default 10 %).
        false_positive_rate: probability, per call and query, of one spurious detection: another
            visible segment (no larger than ``false_positive_max_pixels``) reported as the query
            with a passing score (default 5 %).
        erosion_px: (min, max) pixels that masks are eroded by, uniform per mask (default 1-2):
            detector masks fall short of object borders.
        score_sigma: standard deviation of Gaussian noise added to scores (default 0.05).
        false_positive_max_pixels: the largest segment a false positive can be made of, so walls
            and floors are not reported as a bottle.
    """

    miss_rate: float = 0.10
    false_positive_rate: float = 0.05
    erosion_px: tuple[int, int] = (1, 2)
    score_sigma: float = 0.05
    false_positive_max_pixels: int = 4000

    def __post_init__(self) -> None:
        for name in ("miss_rate", "false_positive_rate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {getattr(self, name)}")
        lo, hi = self.erosion_px
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi):
            raise ValueError(f"erosion_px must be integers 0 <= min <= max, got {self.erosion_px}")
        if self.score_sigma < 0:
            raise ValueError(f"score_sigma must be >= 0, got {self.score_sigma}")
        if self.false_positive_max_pixels <= 0:
            raise ValueError(f"false_positive_max_pixels must be positive, got {self.false_positive_max_pixels}")

    @classmethod
    def off(cls) -> NoiseModel:
        """A perfect sensor model: no misses, no false positives, exact masks, exact scores."""
        return cls(miss_rate=0.0, false_positive_rate=0.0, erosion_px=(0, 0), score_sigma=0.0)

    @property
    def enabled(self) -> bool:
        return bool(self.miss_rate or self.false_positive_rate or self.erosion_px[1] or self.score_sigma)


@dataclass(frozen=True)
class DetectorConfig:
    """Matching, confidence and noise of the simulated detector.

    Fields:
        match_threshold: least cosine similarity of query and category name for a match. At 0.65,
            "person" finds "human" (0.76) and "counter" the "kitchen counter" (0.71).
        match_margin: a category also matches if within this of the query's best match, so "drawer"
            finds top and bottom drawer (0.89, 0.87), while "cup" does not find "mug" (1.0 vs 0.71).
        score_threshold: detections scoring below this are dropped (the confidence threshold).
        area_scale: pixels; size confidence is 1 - exp(-area / area_scale), so a segment needs
            about 28 px to pass a 0.5 threshold at similarity 1.
        min_pixels: masks smaller than this (after erosion) are dropped.
        min_range, max_range: m; depth used for centroids.
        ignored_categories: never detected (the renderer's "none" background).
        noise: the error model; `NoiseModel.off()` for a perfect detector.
        seed: seeds the detector's own generator, used when a call passes none; `reset` reseeds
            it per episode.
    """

    match_threshold: float = 0.65
    match_margin: float = 0.05
    score_threshold: float = 0.5
    area_scale: float = 40.0
    min_pixels: int = 10
    min_range: float = 0.1
    max_range: float = 6.0
    ignored_categories: tuple[str, ...] = ("none",)
    noise: NoiseModel = field(default_factory=NoiseModel)
    seed: int = 0

    def __post_init__(self) -> None:
        if not -1.0 <= self.match_threshold <= 1.0:
            raise ValueError(f"match_threshold must be a cosine similarity in [-1, 1], got {self.match_threshold}")
        if self.match_margin < 0:
            raise ValueError(f"match_margin must be >= 0, got {self.match_margin}")
        if not 0.0 <= self.score_threshold <= 1.0:
            raise ValueError(f"score_threshold must be in [0, 1], got {self.score_threshold}")
        if self.area_scale <= 0 or self.min_pixels < 1:
            raise ValueError("area_scale must be positive and min_pixels at least 1")
        if not 0.0 <= self.min_range < self.max_range:
            raise ValueError(f"need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}")
        if self.seed < 0:
            raise ValueError(f"seed must be non-negative, got {self.seed}")


@dataclass(frozen=True, eq=False)
class Detection:
    """One detected instance in one camera frame.

    Fields:
        category: the query (vocabulary entry) it was matched to, as Detic reports its class.
        score: confidence in [0, 1].
        mask: (H, W) bool pixels of the instance.
        centroid: (3,) mean of the mask's deprojected points in the odometry frame, or None if no
            mask pixel has valid depth.
        instance_id: the segmentation id under the mask (the observation's own segmentation image
            carries the same ids; they say nothing about what an instance is).
        pixels: mask area.
        camera: name of the camera the frame came from.
    """

    category: str
    score: float
    mask: np.ndarray
    centroid: np.ndarray | None
    instance_id: int
    pixels: int
    camera: str


def erode(mask: np.ndarray, iterations: int) -> np.ndarray:
    """Binary erosion with a 3x3 square, ``iterations`` times; image borders do not erode."""
    out = mask.astype(bool)
    for _ in range(iterations):
        p = np.pad(out, 1, mode="edge")
        h, w = out.shape
        acc = p[1:h + 1, 1:w + 1].copy()
        for dr in (0, 1, 2):
            for dc in (0, 1, 2):
                acc &= p[dr:dr + h, dc:dc + w]
        out = acc
    return out


def semantic_mask(detections: Sequence[Detection], shape: tuple[int, int]) -> np.ndarray:
    """SLAP's binary semantic channel: the union of the detections' masks."""
    out = np.zeros(shape, dtype=bool)
    for d in detections:
        if d.mask.shape != shape:
            raise ValueError(f"detection mask {d.mask.shape} does not match shape {shape}")
        out |= d.mask
    return out


class SegmentationDetector:
    """Open-vocabulary detection simulated from instance segmentation (a stand-in for Detic)."""

    def __init__(self, label_source: LabelSource, config: DetectorConfig | None = None,
                 encoder: TextEncoder | None = None) -> None:
        """``label_source``: segmentation id -> category name, or a callable returning that mapping."""
        self.config = config or DetectorConfig()
        self._labels = label_source
        self.encoder = encoder or TextEncoder()
        self._rng = np.random.default_rng(self.config.seed)

    @classmethod
    def for_world(cls, world: _HasGroundTruth, config: DetectorConfig | None = None,
                  encoder: TextEncoder | None = None) -> SegmentationDetector:
        """A detector whose sensor model reads ``world``'s instance labels."""
        return cls(lambda: labels_from_ground_truth(world.ground_truth()), config, encoder)

    def reset(self, seed: int) -> None:
        """Reseed the detector's own generator, e.g. at the start of an episode."""
        self._rng = np.random.default_rng(seed)

    def labels(self) -> Mapping[int, str]:
        return self._labels() if callable(self._labels) else self._labels

    def match(self, queries: Sequence[str], categories: Sequence[str]) -> np.ndarray:
        """(Q, C) similarity where category c matches query q, 0 where it does not."""
        cfg = self.config
        sim = self.encoder.similarity(list(queries), list(categories))
        if not sim.size:
            return sim
        best = sim.max(axis=1, keepdims=True)
        ok = (sim >= cfg.match_threshold) & (sim >= best - cfg.match_margin)
        return np.where(ok, sim, 0.0)

    def detect(self, image: CameraImage, queries: str | Sequence[str],
               rng: np.random.Generator | None = None) -> list[Detection]:
        """Detections of the ``queries`` in one frame, best score first.

        A segment whose category matches several queries is reported once, as the best-matching
        query. ``rng`` drives the noise model (default: the detector's own seeded generator).
        """
        queries = [queries] if isinstance(queries, str) else list(queries)
        if not queries or any(not q.strip() for q in queries):
            raise ValueError(f"queries must be non-empty strings, got {queries!r}")
        rng = self._rng if rng is None else rng
        cfg, noise = self.config, self.config.noise
        labels = self.labels()
        seg = image.segmentation
        ids, counts = np.unique(seg, return_counts=True)
        present = [(int(i), int(n)) for i, n in zip(ids, counts, strict=True)
                   if int(i) in labels and labels[int(i)] not in cfg.ignored_categories]
        if not present:
            return []
        # Match against every category the detector knows, not only those in view: otherwise a
        # "mug" query with no mug in sight would take the best visible match (a cup) instead.
        categories = sorted({c for c in labels.values() if c not in cfg.ignored_categories})
        sim = self.match(queries, categories)
        out: list[Detection] = []
        detected_by: set[int] = set()
        for seg_id, _ in present:
            column = sim[:, categories.index(labels[seg_id])]
            q = int(np.argmax(column))
            if column[q] <= 0.0:
                continue
            detected_by.add(seg_id)
            if rng.uniform() < noise.miss_rate:
                continue
            det = self._make(image, seg_id, queries[q], float(column[q]), rng)
            if det is not None:
                out.append(det)
        for q in queries:
            if rng.uniform() >= noise.false_positive_rate:
                continue
            candidates = [i for i, n in present
                          if i not in detected_by and cfg.min_pixels <= n <= noise.false_positive_max_pixels]
            if not candidates:
                continue
            seg_id = candidates[int(rng.integers(len(candidates)))]
            hi = min(1.0, cfg.score_threshold + 0.3)
            det = self._make(image, seg_id, q, 1.0, rng, score=float(rng.uniform(cfg.score_threshold, hi)))
            if det is not None:
                out.append(det)
        return sorted(out, key=lambda d: -d.score)

    def _make(self, image: CameraImage, seg_id: int, category: str, similarity: float,
              rng: np.random.Generator, score: float | None = None) -> Detection | None:
        cfg, noise = self.config, self.config.noise
        lo, hi = noise.erosion_px
        mask = erode(image.segmentation == seg_id, int(rng.integers(lo, hi + 1)) if hi else 0)
        pixels = int(mask.sum())
        if pixels < cfg.min_pixels:
            return None
        if score is None:
            size_conf = 1.0 - math.exp(-pixels / cfg.area_scale)
            jitter = rng.normal(0.0, noise.score_sigma) if noise.score_sigma else 0.0
            score = float(np.clip(similarity * size_conf + jitter, 0.0, 1.0))
        if score < cfg.score_threshold:
            return None
        points = deproject(image, mask=mask, min_range=cfg.min_range, max_range=cfg.max_range)
        centroid = points.xyz.astype(np.float64).mean(axis=0) if len(points) else None
        mask.flags.writeable = False
        return Detection(category, score, mask, centroid, seg_id, pixels, image.name)

    def semantic_channel(self, image: CameraImage, queries: str | Sequence[str],
                         rng: np.random.Generator | None = None) -> np.ndarray:
        """(H, W) bool: pixels of detected query instances (SLAP's per-point semantic feature)."""
        return semantic_mask(self.detect(image, queries, rng), image.shape)
