"""What the robot believes about the apartment: occupancy, explored area and detected instances.

Built only from observations (depth, the detector's masks) and proprioception.
Skills share one `WorldModel` through an episode, so what `goto` learned about
the room is there for `pick_up` and `place_on`.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from perception.detector import Detection, SegmentationDetector
from perception.maps import InstanceMap, OccupancyConfig, OccupancyMap
from skills.motion.base_planner import Footprint, GridMap
from worlds.observation import Observation


@dataclass
class WorldModel:
    """Maps built as the robot moves, plus the detector that feeds the instance map."""

    detector: SegmentationDetector
    occupancy: OccupancyMap = field(default_factory=lambda: OccupancyMap(OccupancyConfig()))
    instances: InstanceMap = field(default_factory=InstanceMap)
    rejected: set[int] = field(default_factory=set)
    # Categories mapped from every frame that looks for anything (`update`), e.g. the nouns of
    # the plan being run: a bowl in view while the robot looks for the candies is then already
    # on the map when the plan goes to the bowl. Traced: with only the searched category mapped,
    # the search for the candies drove past the bowl's table, and the search for the bowl that
    # followed never inspected that table again (it had been seen from close by) and failed.
    also_look_for: tuple[str, ...] = ()

    def reject(self, instance_id: int) -> None:
        """Forget an instance a closer look did not confirm (a false detection)."""
        self.rejected.add(instance_id)

    def update(self, obs: Observation, queries: Sequence[str] = ()) -> list[Detection]:
        """Add a head frame to the maps. With ``queries``, the frame is searched for them and for
        ``also_look_for``; all those detections go into the instance map, and those of
        ``queries`` are returned (a caller looking for the candies must not take the bowl for them)."""
        self.occupancy.update_observation(obs)
        if not queries:
            return []
        searched = list(dict.fromkeys([*queries, *self.also_look_for]))
        detections = self.detector.detect(obs.head, searched)
        self.instances.update(detections, obs.proprio.time, obs.head, searched)
        return [d for d in detections if d.category in queries]

    def grid(self, base_pose: tuple[float, float, float] | None = None, margin_cells: int = 10,
             blind_radius: float = 0.55, above: float | None = None) -> GridMap:
        """Occupancy for planning, cropped to the explored area (plus a margin).

        Observed obstacles and unexplored cells both block: the robot drives only where it
        has seen floor, so an unseen wall cannot surprise it. Exploration reaches new floor by
        driving to frontiers, which lie on seen floor. Around the robot (``base_pose``) the
        head camera has a blind ring, hidden by the robot's own body: unexplored cells within
        ``blind_radius`` of the base count as free (the robot stands there, or saw the area
        while approaching), while obstacles observed there still block.
        """
        occ = self.occupancy
        cfg = occ.config
        unknown = ~occ.explored
        if base_pose is not None:
            unknown &= ~self._under_base(base_pose, 0.1) & ~self._near(base_pose, blind_radius)
        seen = np.argwhere(~unknown)
        nx, ny = occ.explored.shape
        if len(seen) == 0:
            i0, j0, i1, j1 = 0, 0, nx, ny
        else:
            i0, j0 = np.maximum(seen.min(axis=0) - margin_cells, 0)
            i1, j1 = np.minimum(seen.max(axis=0) + margin_cells + 1, (nx, ny))
        occupied = occ.occupied if above is None else occ.occupied_above(above)
        blocked = (occupied | unknown)[i0:i1, j0:j1].copy()
        origin = (cfg.bounds[0] + i0 * cfg.cell_size, cfg.bounds[1] + j0 * cfg.cell_size)
        return GridMap(blocked, origin, cfg.cell_size)

    def obstacles(self) -> GridMap:
        """The obstacles seen so far over the whole mapped area (unexplored cells are not
        blocked here): for judging what stands before a face, not for planning."""
        occ = self.occupancy
        return GridMap(occ.occupied.copy(), (occ.config.bounds[0], occ.config.bounds[1]), occ.config.cell_size)

    def walls(self, height: float, band: tuple[float, float]) -> GridMap:
        """What the arm cannot reach over or through, over the whole mapped area: cells whose
        obstacles reach ``height`` (m) and also fill the height ``band`` (m) the arm passes at
        (walls, tall cupboards; not a counter under wall cupboards, nor a pot beside the object)."""
        occ = self.occupancy
        blocked = occ.occupied_above(height) & occ.occupied_between(*band)
        return GridMap(blocked, (occ.config.bounds[0], occ.config.bounds[1]), occ.config.cell_size)

    def _under_base(self, base_pose: tuple[float, float, float], margin: float) -> np.ndarray:
        x0, x1, half = Footprint().box
        occ = self.occupancy
        cfg = occ.config
        bx, by, yaw = base_pose
        step = cfg.cell_size / 2
        u, v = np.meshgrid(np.arange(x0 - margin, x1 + margin + 1e-9, step),
                           np.arange(-half - margin, half + margin + 1e-9, step), indexing="ij")
        c, s = np.cos(yaw), np.sin(yaw)
        xy = np.stack([bx + c * u.ravel() - s * v.ravel(), by + s * u.ravel() + c * v.ravel()], axis=1)
        ix, iy, inside = occ.cells(xy)
        mask = np.zeros(occ.explored.shape, dtype=bool)
        mask[ix[inside], iy[inside]] = True
        return mask

    def _near(self, base_pose: tuple[float, float, float], radius: float) -> np.ndarray:
        occ = self.occupancy
        cfg = occ.config
        nx, ny = occ.explored.shape
        x0, y0 = cfg.bounds[0], cfg.bounds[1]
        i = (np.arange(nx) + 0.5) * cfg.cell_size + x0
        j = (np.arange(ny) + 0.5) * cfg.cell_size + y0
        return (i[:, None] - base_pose[0]) ** 2 + (j[None, :] - base_pose[1]) ** 2 <= radius ** 2

    def best_instance(self, category: str, near: np.ndarray | None = None, skip: Collection[int] = (),
                      doubted: bool = False):
        """The mapped instance of ``category`` most likely real: the most sightings less misses
        (a false detection rarely repeats, and looks that had it in view and saw nothing count
        against it), ties going to the one nearest ``near``; doubtful ones (missed more often
        than seen, `InstanceMap.doubtful`) and rejected ones only when ``doubted`` (a search's
        last resort), never those in ``skip``. None if none is left."""
        found = [i for i in self.instances.instances(category) if i.id not in skip and (
            doubted or (i.id not in self.rejected and not self.instances.doubtful(i)))]
        if not found:
            return None
        most = max(i.support for i in found)
        best = [i for i in found if i.support == most]
        if near is None:
            return best[0]
        p = np.asarray(near, dtype=float)[:2]
        return min(best, key=lambda i: float(np.linalg.norm(i.position[:2] - p)))

    def surfaces_to_inspect(self, close_range: float, heights: tuple[float, float],
                            min_cells: int = 3) -> list[tuple[np.ndarray, float]]:
        """Furniture tops never seen from within ``close_range`` (m): clusters of occupied cells
        whose highest point lies in ``heights`` (m), each as (a cell of the cluster nearest its
        centroid (x, y), the cluster's median top height), largest first. A small object on a
        surface seen only from afar covers too few pixels for the detector, so a search that has
        mapped all the floor may still have to look at these from nearer."""
        occ = self.occupancy
        lo, hi = heights
        wanted = occ.occupied & (occ.top >= lo) & (occ.top <= hi) & (occ.nearest_view > close_range)
        labels, n = ndimage.label(wanted, structure=np.ones((3, 3), bool))
        out = []
        for k in range(1, n + 1):
            cells = np.argwhere(labels == k)
            if len(cells) < min_cells:
                continue
            middle = cells[np.argmin(np.linalg.norm(cells - cells.mean(axis=0), axis=1))]
            height = float(np.median(occ.top[cells[:, 0], cells[:, 1]]))
            out.append((len(cells), occ.cell_centre(int(middle[0]), int(middle[1])), height))
        out.sort(key=lambda c: -c[0])
        return [(xy, height) for _, xy, height in out]

    def frontiers(self, min_cells: int = 8) -> list[np.ndarray]:
        """Centres (x, y) of frontier clusters: free explored cells next to unexplored ones."""
        occ = self.occupancy
        free = occ.free
        unknown = ~occ.explored
        edge = free & ndimage.binary_dilation(unknown, structure=np.ones((3, 3), bool))
        labels, n = ndimage.label(edge, structure=np.ones((3, 3), bool))
        out = []
        for k in range(1, n + 1):
            cells = np.argwhere(labels == k)
            if len(cells) >= min_cells:
                ix, iy = cells.mean(axis=0)
                out.append(occ.cell_centre(int(round(ix)), int(round(iy))))
        return out
