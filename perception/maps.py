"""Maps built while the robot moves: 2D occupancy and explored area from depth, and an instance map.

Heuristic skills (search, go to) need to know where the robot can drive, which
parts of the apartment it has seen, and where it saw what. Both maps are
updated from observations only: depth through the kinematic camera pose, and
detections from the detector.

Occupancy: 5 cm cells in the odometry frame. In each frame, a cell with enough points
between ``obstacle_min_height`` and ``obstacle_max_height`` (the robot's height) is evidence of
an obstacle; a cell where the floor is seen (and no obstacle) is evidence of free space.
Evidence accumulates as log-odds, so a door that swings open is cleared after being seen
open a few times. Each cell also keeps the highest obstacle point seen in it (``top``), so a
planner can tell furniture a carried object would pass over from furniture it would strike.
Points on the robot itself (its base footprint and the arm, located by
forward kinematics) are ignored, and the cells under the base are free: the robot stands there.
Free space is only what was seen as floor; rays are not traced through it.

Instances: detections with 3D centroids, fused with earlier ones of the same category within
``merge_distance``; each keeps a running mean position, a count and its best score, and the
misses of frames that looked for it, had it in plain view and did not detect it, so a false
detection (the detector's noise model makes them) loses out to repeated looks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from perception.detector import Detection
from perception.pointcloud import deproject, project
from worlds.kinematics import JointState, StretchKinematics
from worlds.observation import CameraImage, Observation

# Robot frames that the arm's self-filter runs through, from the lift carriage to the grasp point.
ARM_FRAMES = ("link_lift", "link_arm_l0", "link_wrist_yaw", "link_grasp_center")


@dataclass(frozen=True)
class OccupancyConfig:
    """Grid geometry and evidence rules.

    Fields:
        cell_size: m (5 cm).
        bounds: (x_min, y_min, x_max, y_max) of the mapped area in the odometry frame, m.
        floor_height: points below this height (m) are floor.
        obstacle_min_height, obstacle_max_height: points between these heights (m) are obstacles;
            the top is the robot's height, above which nothing can hit it.
        min_points: points an obstacle cell needs in one frame (single stray points don't count).
        hit_log_odds, free_log_odds: evidence added per frame for an obstacle / free observation;
            hits weigh more, so a table top seen once is not erased by the floor seen beneath it.
        clamp: log-odds are kept in [-clamp, clamp] so that the map can change its mind.
        max_range: m; depth beyond it is not used (too noisy on a real sensor).
        base_box: (x from, x to, half width) in m, the base's outline in its own frame (origin at the
            drive axle) plus a small margin: points above it are the robot's own, and its cells
            are free. A box, not a disk: furniture a hand's width in front of the base is real.
        arm_radius: m; points within this of the arm's kinematic chain are the robot's own
            (0 turns the arm filter off).
        layer_height: m; the height bands in which each cell records whether an obstacle point
            was seen (`OccupancyMap.occupied_between`).
    """

    cell_size: float = 0.05
    bounds: tuple[float, float, float, float] = (-5.0, -5.0, 20.0, 20.0)
    floor_height: float = 0.03
    obstacle_min_height: float = 0.05
    obstacle_max_height: float = 1.6
    min_points: int = 2
    hit_log_odds: float = 0.85
    free_log_odds: float = 0.4
    clamp: float = 4.0
    max_range: float = 3.5
    layer_height: float = 0.1
    base_box: tuple[float, float, float] = (-0.36, 0.12, 0.24)
    arm_radius: float = 0.12

    def __post_init__(self) -> None:
        if self.cell_size <= 0:
            raise ValueError(f"cell_size must be positive (m), got {self.cell_size}")
        x0, y0, x1, y1 = self.bounds
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"bounds must be (x_min, y_min, x_max, y_max) with min < max, got {self.bounds}")
        if not self.floor_height <= self.obstacle_min_height < self.obstacle_max_height:
            raise ValueError("need floor_height <= obstacle_min_height < obstacle_max_height, got "
                             f"{self.floor_height}, {self.obstacle_min_height}, {self.obstacle_max_height}")
        if self.min_points < 1:
            raise ValueError(f"min_points must be at least 1, got {self.min_points}")
        if self.hit_log_odds <= 0 or self.free_log_odds <= 0 or self.clamp <= 0:
            raise ValueError("hit_log_odds, free_log_odds and clamp must be positive")
        x0, x1, half = self.base_box
        if not (x0 < 0.0 < x1 and half > 0):
            raise ValueError(f"base_box must be (x from < 0 < x to, half width > 0), got {self.base_box}")
        if self.max_range <= 0 or self.arm_radius < 0 or self.layer_height <= 0:
            raise ValueError("max_range and layer_height must be positive and arm_radius non-negative")

    @property
    def shape(self) -> tuple[int, int]:
        x0, y0, x1, y1 = self.bounds
        return math.ceil((x1 - x0) / self.cell_size - 1e-9), math.ceil((y1 - y0) / self.cell_size - 1e-9)


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip((points - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


class OccupancyMap:
    """Log-odds occupancy and an explored mask on a 2D grid indexed [ix, iy] (x first)."""

    def __init__(self, config: OccupancyConfig | None = None) -> None:
        self.config = config or OccupancyConfig()
        self.log_odds = np.zeros(self.config.shape, dtype=np.float32)
        self.explored = np.zeros(self.config.shape, dtype=bool)
        self.top = np.full(self.config.shape, -np.inf, dtype=np.float32)
        # The least camera distance (m) at which an obstacle point was seen in each cell: how
        # closely a surface has been looked at, for the search's inspections of table tops.
        self.nearest_view = np.full(self.config.shape, np.inf, dtype=np.float32)
        # Which height bands (``layer_height`` m each, from the obstacle floor up) of each cell
        # held an obstacle point: a wall fills them all, a counter under wall cupboards leaves
        # a gap where an arm passes.
        n_layers = math.ceil((self.config.obstacle_max_height - self.config.obstacle_min_height)
                             / self.config.layer_height - 1e-9)
        self.layers = np.zeros((n_layers, *self.config.shape), dtype=bool)
        self.frames = 0

    @cached_property
    def _kinematics(self) -> StretchKinematics:
        return StretchKinematics()

    @property
    def occupied(self) -> np.ndarray:
        return self.log_odds > 0.0

    @property
    def free(self) -> np.ndarray:
        return self.explored & (self.log_odds <= 0.0)

    def occupied_between(self, low: float, high: float) -> np.ndarray:
        """Occupied cells where an obstacle point was seen in a height band that overlaps
        [low, high] (m)."""
        cfg = self.config
        first = max(0, math.floor((low - cfg.obstacle_min_height) / cfg.layer_height))
        last = min(len(self.layers) - 1, math.floor((high - cfg.obstacle_min_height) / cfg.layer_height))
        if last < first:
            return np.zeros(cfg.shape, dtype=bool)
        return self.occupied & self.layers[first:last + 1].any(axis=0)

    def occupied_above(self, height: float) -> np.ndarray:
        """Occupied cells where an obstacle was seen at or above ``height`` (m)."""
        return self.occupied & (self.top >= height)

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell indices (ix, iy) of (N, 2) odometry positions, and which fall inside the map."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x0, y0, _, _ = self.config.bounds
        ix = np.floor((xy[:, 0] - x0) / self.config.cell_size).astype(np.int64)
        iy = np.floor((xy[:, 1] - y0) / self.config.cell_size).astype(np.int64)
        nx, ny = self.config.shape
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        return ix, iy, inside

    def cell_centre(self, ix: int, iy: int) -> np.ndarray:
        x0, y0, _, _ = self.config.bounds
        return np.array([x0 + (ix + 0.5) * self.config.cell_size, y0 + (iy + 0.5) * self.config.cell_size])

    def value_at(self, grid: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """A grid's values at odometry positions (False / 0 outside the map)."""
        ix, iy, inside = self.cells(xy)
        out = np.zeros(len(ix), dtype=grid.dtype)
        out[inside] = grid[ix[inside], iy[inside]]
        return out

    def top_points(self, centre_xy: np.ndarray, radius: float, depth: float = 0.04) -> np.ndarray:
        """(N, 3) points at the centres of the occupied cells within ``radius`` (m) of
        ``centre_xy``: at each cell's highest point seen and ``depth`` (m) below it, where a
        furniture top's edge and its slab are. The map remembers what the camera's current view
        may leave out: looking at an object 0.8 m away, the head camera's view begins about
        0.3 m out, beyond a kitchen counter's edge beside the base."""
        ix, iy = np.nonzero(self.occupied & np.isfinite(self.top))
        x0, y0, _, _ = self.config.bounds
        xy = np.stack([x0 + (ix + 0.5) * self.config.cell_size, y0 + (iy + 0.5) * self.config.cell_size], axis=1)
        near = np.linalg.norm(xy - np.asarray(centre_xy, dtype=float)[:2], axis=1) <= radius
        xy, top = xy[near], self.top[ix[near], iy[near]].astype(np.float64)
        return np.concatenate([np.column_stack([xy, top]), np.column_stack([xy, top - depth])])

    def self_mask(self, xyz: np.ndarray, joints: JointState) -> np.ndarray:
        """Points that lie on the robot: its base footprint column and its arm."""
        cfg = self.config
        mine = self._under_base(xyz[:, :2], joints)
        if cfg.arm_radius > 0 and len(xyz):
            poses = self._kinematics.frame_poses(joints, ARM_FRAMES)
            chain = [poses[f][:3, 3] for f in ARM_FRAMES]
            for a, b in zip(chain[:-1], chain[1:], strict=True):
                mine |= _segment_distance(xyz, a, b) <= cfg.arm_radius
        return mine

    def update(self, image: CameraImage, joints: JointState) -> None:
        """Add one depth frame taken with the robot at ``joints``."""
        cfg = self.config
        xyz = deproject(image, max_range=cfg.max_range).xyz.astype(np.float64)
        xyz = xyz[~self.self_mask(xyz, joints)]
        z = xyz[:, 2]
        floor = z < cfg.floor_height
        obstacle = (z >= cfg.obstacle_min_height) & (z <= cfg.obstacle_max_height)
        shape = cfg.shape
        hits = self._count(xyz[obstacle, :2], shape) >= cfg.min_points
        seen_floor = self._count(xyz[floor, :2], shape) > 0
        seen_free = seen_floor & ~hits
        footprint = self._footprint(joints)
        seen_free |= footprint
        hits &= ~footprint
        self.log_odds[hits] += cfg.hit_log_odds
        ix, iy, inside = self.cells(xyz[obstacle, :2])
        np.maximum.at(self.top, (ix[inside], iy[inside]), z[obstacle][inside].astype(np.float32))
        ranges = np.linalg.norm(xyz[obstacle] - image.pose[:3, 3], axis=1)
        np.minimum.at(self.nearest_view, (ix[inside], iy[inside]), ranges[inside].astype(np.float32))
        band = np.floor((z[obstacle][inside] - cfg.obstacle_min_height) / cfg.layer_height).astype(np.int64)
        self.layers[np.clip(band, 0, len(self.layers) - 1), ix[inside], iy[inside]] = True
        self.log_odds[seen_free] -= cfg.free_log_odds
        np.clip(self.log_odds, -cfg.clamp, cfg.clamp, out=self.log_odds)
        self.explored |= hits | seen_free
        self.frames += 1

    def update_observation(self, obs: Observation) -> None:
        """Add the head frame of an observation."""
        self.update(obs.head, obs.proprio.joints)

    def _count(self, xy: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        ix, iy, inside = self.cells(xy)
        flat = ix[inside] * shape[1] + iy[inside]
        return np.bincount(flat, minlength=shape[0] * shape[1]).reshape(shape)

    def _under_base(self, xy: np.ndarray, joints: JointState) -> np.ndarray:
        """Which (N, 2) odometry positions lie inside the base's box."""
        bx, by, yaw = joints.base
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = xy[:, 0] - bx, xy[:, 1] - by
        u, v = c * dx + s * dy, -s * dx + c * dy
        x0, x1, half = self.config.base_box
        return (u >= x0) & (u <= x1) & (np.abs(v) <= half)

    def _footprint(self, joints: JointState) -> np.ndarray:
        """Cells whose centre lies under the robot's base."""
        cfg = self.config
        nx, ny = cfg.shape
        x0, y0, _, _ = cfg.bounds
        bx, by, _ = joints.base
        reach = max(abs(cfg.base_box[0]), cfg.base_box[1]) + cfg.base_box[2]
        ix, iy, _ = self.cells(np.array([[bx - reach, by - reach], [bx + reach, by + reach]]))
        i0, i1 = max(0, int(ix[0])), min(nx, int(ix[1]) + 1)
        j0, j1 = max(0, int(iy[0])), min(ny, int(iy[1]) + 1)
        out = np.zeros(cfg.shape, dtype=bool)
        if i0 >= i1 or j0 >= j1:
            return out
        gi, gj = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1), indexing="ij")
        centres = np.stack([x0 + (gi.ravel() + 0.5) * cfg.cell_size, y0 + (gj.ravel() + 0.5) * cfg.cell_size], 1)
        out[i0:i1, j0:j1] = self._under_base(centres, joints).reshape(gi.shape)
        return out


@dataclass(frozen=True)
class InstanceMapConfig:
    """How detections are fused into instances.

    Fields:
        merge_distance: m; a detection joins the nearest instance of its category within this
            distance (3D, between centroids), else it starts a new one.
        min_score: detections scoring below this are ignored.
        miss_pixels: a frame that looked for an instance's category and did not find it counts
            as a miss only where the instance would have shown at least this many pixels (its
            largest mask so far, scaled by the squared depth): about three times the area the
            detector needs to pass its threshold, so objects too small to detect from there
            are not held against.
        occlusion_tolerance: m; the frame's depth at the instance may lie this much in front of
            it (the instance's position is the mean of its visible surface); anything nearer
            hides it, and a hidden instance is not missed.
        border_px: instances projecting within this many pixels of the image border are not
            missed (they may be cut off).
        doubt_ratio: an instance missed more than this many times per sighting is doubtful: a
            false detection, or an object no longer there.
    """

    merge_distance: float = 0.3
    min_score: float = 0.0
    miss_pixels: float = 80.0
    occlusion_tolerance: float = 0.1
    border_px: int = 4
    doubt_ratio: float = 2.0

    def __post_init__(self) -> None:
        if self.merge_distance <= 0:
            raise ValueError(f"merge_distance must be positive (m), got {self.merge_distance}")
        if not 0.0 <= self.min_score <= 1.0:
            raise ValueError(f"min_score must be in [0, 1], got {self.min_score}")
        if self.miss_pixels <= 0 or self.occlusion_tolerance < 0 or self.border_px < 0 or self.doubt_ratio <= 0:
            raise ValueError("miss_pixels and doubt_ratio must be positive, occlusion_tolerance and border_px >= 0")


def hidden_at(image: CameraImage, point: np.ndarray, tolerance: float, border_px: int = 0) -> bool | None:
    """Whether something more than ``tolerance`` (m) in front of ``point`` (odometry frame)
    covers its pixel in ``image`` (the median depth of the 3 x 3 pixels around it); None when
    the point is behind the camera, outside the image (or within ``border_px`` of its edge), or
    its pixels have no depth."""
    (uv,), (z,) = project(image, np.asarray(point, dtype=np.float64))
    if z <= 0.1:
        return None
    h, w = image.shape
    col, row = int(math.floor(uv[0])), int(math.floor(uv[1]))
    if not (border_px <= col < w - border_px and border_px <= row < h - border_px):
        return None
    window = image.depth[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2]
    window = window[np.isfinite(window) & (window > 0)]
    if not len(window):
        return None
    return bool(np.median(window) < z - tolerance)


@dataclass(eq=False)
class MappedInstance:
    """An object the robot has seen: map id, category, mean position (odometry, m), how many
    detections support it, its best score and when it was last seen (sim time, s); ``retired``
    once the object is known to have left that place (`InstanceMap.retire`). ``misses``: frames
    that looked for its category, had it in plain view and did not detect it there;
    ``apparent_area``: its largest mask (pixels) times the squared depth it was seen at, the
    area it would show from 1 m."""

    id: int
    category: str
    position: np.ndarray
    observations: int
    score: float
    last_seen: float
    retired: bool = False
    misses: int = 0
    apparent_area: float = 0.0

    @property
    def support(self) -> int:
        """Sightings less misses: how strongly the frames so far say it is there."""
        return self.observations - self.misses


@dataclass
class InstanceMap:
    """Instances of detected categories with 3D positions, updated frame by frame."""

    config: InstanceMapConfig = field(default_factory=InstanceMapConfig)
    _instances: list[MappedInstance] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self._instances)

    def update(self, detections: list[Detection], time: float, image: CameraImage | None = None,
               queried: Sequence[str] = ()) -> list[int]:
        """Fuse one frame's detections; returns the ids of the instances they went to.

        Within one frame each instance takes at most one detection (two bottles side by side stay
        two), matched greedily from the closest pair. With the ``image`` the detections came from
        and the categories it was searched for (``queried``), every instance of those categories
        that the frame shows in plain view without a detection there counts a miss (`would_show`):
        a false detection is rarely repeated but often looked at again.
        """
        usable = [d for d in detections if d.centroid is not None and d.score >= self.config.min_score]
        taken = self._match(usable)
        ids = []
        for di, d in enumerate(usable):
            inst = self._fuse(d, taken.get(di), time)
            if image is not None:
                _, (depth,) = project(image, d.centroid)
                inst.apparent_area = max(inst.apparent_area, d.pixels * float(depth) ** 2)
            ids.append(inst.id)
        if image is not None:
            self._count_misses(image, queried, ids)
        return ids

    def _match(self, usable: list[Detection]) -> dict[int, int]:
        """Which instance each detection (by index) goes to: pairs of the same category within
        ``merge_distance``, taken greedily from the closest, each side at most once."""
        pairs = []
        for di, d in enumerate(usable):
            for inst in self._instances:
                if inst.category == d.category and not inst.retired:
                    dist = float(np.linalg.norm(inst.position - d.centroid))
                    if dist <= self.config.merge_distance:
                        pairs.append((dist, di, inst.id))
        taken_det: dict[int, int] = {}
        taken_inst: set[int] = set()
        for _, di, iid in sorted(pairs):
            if di not in taken_det and iid not in taken_inst:
                taken_det[di] = iid
                taken_inst.add(iid)
        return taken_det

    def _fuse(self, d: Detection, iid: int | None, time: float) -> MappedInstance:
        """Detection ``d`` averaged into instance ``iid``, or a new instance when None."""
        if iid is not None:
            inst = self._instances[iid]
            n = inst.observations
            inst.position = (inst.position * n + d.centroid) / (n + 1)
            inst.observations = n + 1
            inst.score = max(inst.score, d.score)
            inst.last_seen = time
            return inst
        inst = MappedInstance(len(self._instances), d.category, np.array(d.centroid, dtype=np.float64),
                              1, d.score, time)
        self._instances.append(inst)
        return inst

    def _count_misses(self, image: CameraImage, queried: Sequence[str], ids: list[int]) -> None:
        """A miss for every instance of the ``queried`` categories that ``image`` shows in plain
        view (`would_show`) without a detection this frame (``ids``)."""
        looked_for = [i for i in self._instances if i.category in queried and not i.retired and i.id not in ids]
        for inst in looked_for:
            if self.would_show(inst, image):
                inst.misses += 1

    def would_show(self, inst: MappedInstance, image: CameraImage) -> bool:
        """Whether ``image`` has ``inst`` in plain view: in front of the camera, inside the image
        (away from its border), big enough to detect (``miss_pixels``) and not hidden (the depth
        around its pixel is not nearer than ``occlusion_tolerance`` in front of it)."""
        cfg = self.config
        (_,), (z,) = project(image, inst.position)
        if z <= 0.1 or inst.apparent_area / z**2 < cfg.miss_pixels:
            return False
        return hidden_at(image, inst.position, cfg.occlusion_tolerance, cfg.border_px) is False

    def doubtful(self, inst: MappedInstance) -> bool:
        """Missed more than ``doubt_ratio`` times per sighting."""
        return inst.misses > self.config.doubt_ratio * inst.observations

    def instances(self, category: str | None = None, min_observations: int = 1) -> list[MappedInstance]:
        """Instances (of one category, if given) seen at least ``min_observations`` times,
        best supported first."""
        found = [i for i in self._instances if not i.retired
                 and (category is None or i.category == category) and i.observations >= min_observations]
        return sorted(found, key=lambda i: (-i.observations, -i.score, i.id))

    def retire(self, category: str) -> None:
        """Forget where ``category`` was seen (it has moved: it was in the gripper): its
        instances are no longer listed, and new detections start new ones."""
        for inst in self._instances:
            if inst.category == category:
                inst.retired = True

    def nearest(self, category: str, position: np.ndarray, min_observations: int = 1) -> MappedInstance | None:
        """The instance of ``category`` closest (in the plane) to ``position``, if any."""
        found = self.instances(category, min_observations)
        if not found:
            return None
        p = np.asarray(position, dtype=np.float64)[:2]
        return min(found, key=lambda i: float(np.linalg.norm(i.position[:2] - p)))
