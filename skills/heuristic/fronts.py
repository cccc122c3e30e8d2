"""Which face of a box-like receptacle (fridge, cabinet, chest of drawers) is its front.

The SLAP skills that open, close and fill receptacles were demonstrated from in front of the
face with the doors, so navigation should bring the robot there rather than to whichever side
it happened to arrive at (seen from its side, a fridge's door is edge-on and pi_I's view is
nothing like the demos'). The front is found from what the robot sees and maps, not from the
apartment's ground truth:

* Orientation: the receptacle's masked points (odometry frame, floor dropped) are fitted with
  RANSAC lines in x-y; the best-supported line gives the box's axes (its faces are that line's
  direction and the perpendicular, both ways: four candidate faces).
* Each candidate face's plane is the densest 1 cm slab among the points within ``band`` of the
  box's outer extent along that normal (the face itself, not the handle sticking out of it).
* Handle evidence: points ``handle_offset`` in front of that plane (a bar or knob stands 2.5-8 cm
  proud of a door or drawer front, on posts 3.5-4 cm long; a plain side face has none), away
  from the face's ends by ``edge_margin`` (silhouette pixels carry the mask onto the wall
  behind). Every articulated receptacle in the vocabulary opens by a handle on its front.
* Free floor: the share of cells in a strip ``free_depth`` in front of the face, as wide as the
  face, where the map has seen no obstacle (a back against a wall or a side against a counter
  has none; floor not yet seen counts as free, so an unseen side is worth a look).

The front is the face with free floor in front and the most handle points (at least
``min_handle_points``); `None` when no face qualifies (the caller keeps its standoff).
Limitation: from a pose that sees only a side face, the front's handle may be hidden; the
result is then `None` or, with a handle glimpsed at an angle, still the front.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skills.motion.base_planner import GridMap


@dataclass(frozen=True)
class FrontConfig:
    """Settings of `receptacle_front` (see the module docstring); lengths in m."""

    min_height: float = 0.05
    iterations: int = 400
    pair_distance: tuple[float, float] = (0.03, 0.2)
    inlier_distance: float = 0.015
    band: float = 0.15
    slab: float = 0.01
    handle_offset: tuple[float, float] = (0.025, 0.08)
    free_depth: tuple[float, float] = (0.25, 0.8)
    min_free_share: float = 0.7
    min_handle_points: int = 15
    max_handle_share: float = 0.35
    min_face_points: int = 200
    min_face_width: float = 0.25
    edge_margin: float = 0.015
    min_view_cos: float = 0.5
    min_points: int = 50
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0 < self.handle_offset[0] < self.handle_offset[1]:
            raise ValueError(f"handle_offset must be 0 < near < far, got {self.handle_offset}")
        if not 0 <= self.free_depth[0] < self.free_depth[1]:
            raise ValueError(f"free_depth must be 0 <= near < far, got {self.free_depth}")
        if not 0 < self.min_free_share <= 1:
            raise ValueError(f"min_free_share must be in (0, 1], got {self.min_free_share}")


@dataclass(frozen=True)
class FaceCandidate:
    """One side of the box: its centre on the plane (x, y), outward unit normal, width along the
    face, the share of free floor in front, the points standing proud of it, the points on its
    plane and whether it was seen face-on enough to judge (``min_face_points`` on the plane,
    ``min_face_width`` wide, the viewpoint within 60 degrees of its normal, ``min_view_cos``): a
    face seen edge-on has a few points on any plane, its "proud" points are just the rest of the
    box, and a handle at its far end may be hidden."""

    centre: tuple[float, float]
    normal: tuple[float, float]
    width: float
    free_share: float
    handle_points: int
    plane_points: int
    seen: bool

    def is_front(self, config: FrontConfig) -> bool:
        return (self.seen and self.free_share >= config.min_free_share
                and self.handle_points >= config.min_handle_points
                and self.handle_points <= config.max_handle_share * self.plane_points)


def _box_axis(xy: np.ndarray, config: FrontConfig, rng: np.random.Generator) -> np.ndarray:
    """Unit direction of the best-supported RANSAC line through the points (one of the box axes),
    refined by least squares over its inliers."""
    i, j = rng.integers(len(xy), size=(2, 4 * config.iterations))
    d = xy[j] - xy[i]
    length = np.linalg.norm(d, axis=1)
    good = np.flatnonzero((length > config.pair_distance[0]) & (length < config.pair_distance[1]))
    good = good[:config.iterations]
    if not len(good):
        raise ValueError("no two receptacle points lie far enough apart to fit a face")
    d, anchor = d[good] / length[good, None], xy[i[good]]
    normals = np.column_stack([-d[:, 1], d[:, 0]])
    distance = np.abs(np.einsum("hk,hmk->hm", normals, xy[None] - anchor[:, None]))
    best = int(np.argmax((distance < config.inlier_distance).sum(axis=1)))
    inliers = xy[distance[best] < config.inlier_distance]
    # Least squares on the best line's inliers: the sampled pair only fixes it to a degree or so.
    _, _, vt = np.linalg.svd(inliers - inliers.mean(axis=0), full_matrices=False)
    return vt[0] if vt[0] @ d[best] >= 0 else -vt[0]


def face_candidates(xyz: np.ndarray, grid: GridMap, viewpoint, config: FrontConfig | None = None
                    ) -> list[FaceCandidate]:
    """The four sides of the receptacle whose points (N, 3, odometry frame) are ``xyz``, seen from
    ``viewpoint`` (x, y: where the scan was taken)."""
    config = config or FrontConfig()
    pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
    pts = pts[pts[:, 2] > config.min_height]
    if len(pts) < config.min_points:
        raise ValueError(f"too few receptacle points to find its front: {len(pts)} (need {config.min_points})")
    rng = np.random.default_rng(config.seed)
    xy = pts[:, :2]
    sample = xy[rng.choice(len(xy), min(len(xy), 1500), replace=False)]
    axis = _box_axis(sample, config, rng)
    out = []
    for normal in (axis, -axis, np.array([-axis[1], axis[0]]), np.array([axis[1], -axis[0]])):
        tangent = np.array([-normal[1], normal[0]])
        s, t = xy @ normal, xy @ tangent
        outer = float(np.percentile(s, 99.5))
        bins = np.arange(outer - config.band, outer + config.slab, config.slab)
        counts, edges = np.histogram(s[s > outer - config.band], bins=bins)
        plane = float(edges[int(np.argmax(counts))] + config.slab / 2)
        on_plane = np.abs(s - plane) <= config.slab
        seen = int(on_plane.sum()) >= config.min_face_points
        lo, hi = np.percentile(t[on_plane] if seen else t, [0.5, 99.5])
        inner = (t > lo + config.edge_margin) & (t < hi - config.edge_margin)
        proud = int((inner & (s > plane + config.handle_offset[0]) & (s < plane + config.handle_offset[1])).sum())
        centre = plane * normal + (lo + hi) / 2 * tangent
        to_view = np.asarray(viewpoint, dtype=float)[:2] - centre
        frontal = float(to_view @ normal / max(np.linalg.norm(to_view), 1e-9)) >= config.min_view_cos
        out.append(FaceCandidate((float(centre[0]), float(centre[1])), (float(normal[0]), float(normal[1])),
                                 float(hi - lo), _free_share(grid, centre, normal, tangent, float(hi - lo), config),
                                 proud, int(on_plane.sum()), seen and frontal and hi - lo >= config.min_face_width))
    return out


def _free_share(grid: GridMap, centre: np.ndarray, normal: np.ndarray, tangent: np.ndarray, width: float,
                config: FrontConfig) -> float:
    step = grid.resolution / 2
    depths = np.arange(config.free_depth[0], config.free_depth[1] + 1e-9, step)
    across = np.arange(-0.4 * width, 0.4 * width + 1e-9, step)
    d, a = np.meshgrid(depths, across, indexing="ij")
    xy = centre + d.reshape(-1, 1) * normal + a.reshape(-1, 1) * tangent
    i = np.floor((xy[:, 0] - grid.origin[0]) / grid.resolution).astype(int)
    j = np.floor((xy[:, 1] - grid.origin[1]) / grid.resolution).astype(int)
    nx, ny = grid.blocked.shape
    inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    free = np.zeros(len(xy), bool)
    free[inside] = ~grid.blocked[i[inside], j[inside]]
    return float(free.mean())


def receptacle_front(xyz: np.ndarray, grid: GridMap, viewpoint, config: FrontConfig | None = None
                     ) -> FaceCandidate | None:
    """The receptacle's front (see the module docstring), or None when no face qualifies."""
    config = config or FrontConfig()
    faces = [f for f in face_candidates(xyz, grid, viewpoint, config) if f.is_front(config)]
    return max(faces, key=lambda f: (f.handle_points, f.free_share)) if faces else None


def unseen_open_faces(faces: list[FaceCandidate], config: FrontConfig | None = None) -> list[FaceCandidate]:
    """Sides not yet seen face-on that have free floor in front: where to look for the front
    when the seen sides have no handle. Those with a handle glimpsed at an angle (at least
    ``min_handle_points`` proud of them) come first, then the most free: seen from beside a
    chest of drawers, its front showed 629 handle points and a plain side none, and looking at
    the side first (as free) left the front edge-on in both looks."""
    config = config or FrontConfig()
    return sorted((f for f in faces if not f.seen and f.free_share >= config.min_free_share),
                  key=lambda f: (f.handle_points < config.min_handle_points, -f.free_share))
