"""Base path planning with OMPL in SE(2), the Stretch's footprint against an occupancy grid.

The footprint is the base's rectangle (the drive axle sits near its front).
A state is valid when every point of its outline lies farther than a margin
from the nearest obstacle; a Euclidean distance transform of the grid makes
that one look-up per outline point. RRT-Connect finds a path through states where the base can also turn
in place, OMPL's simplifier shortens it, and the result is checked again the
way a differential drive will execute it: turn in place at each waypoint, then
drive straight (backwards where the path says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class GridMap:
    """A 2D occupancy grid: ``blocked[i, j]`` covers x in [x0 + i*res, x0 + (i+1)*res), same for y."""

    blocked: np.ndarray
    origin: tuple[float, float]
    resolution: float

    def __post_init__(self) -> None:
        if self.blocked.ndim != 2 or self.blocked.dtype != bool:
            raise ValueError("blocked must be a 2D boolean array")
        if self.resolution <= 0:
            raise ValueError("resolution must be positive")

    @property
    def extent(self) -> tuple[float, float, float, float]:
        x0, y0 = self.origin
        nx, ny = self.blocked.shape
        return x0, y0, x0 + nx * self.resolution, y0 + ny * self.resolution

    def cell(self, x: float, y: float) -> tuple[int, int]:
        return (int(math.floor((x - self.origin[0]) / self.resolution)),
                int(math.floor((y - self.origin[1]) / self.resolution)))


@dataclass(frozen=True)
class Footprint:
    """The robot seen from above, arm retracted: the base's rectangle in the base frame.

    ``box`` = (x from, x to, half width); the origin is the drive axle. Defaults: the Stretch 3
    base, 0.34 x 0.34 m, axle 5 cm behind the front. ``spacing`` is how densely the outline
    is sampled for clearance checks (m).
    """

    box: tuple[float, float, float] = (-0.29, 0.05, 0.17)
    spacing: float = 0.03

    def __post_init__(self) -> None:
        x0, x1, half = self.box
        if not (x0 < 0.0 <= x1 and half > 0 and self.spacing > 0):
            raise ValueError("box must contain the axle (x0 < 0 <= x1), half width and spacing > 0")

    @cached_property
    def outline(self) -> np.ndarray:
        """Points on the rectangle's boundary, corners included, in the base frame."""
        x0, x1, half = self.box
        xs = np.linspace(x0, x1, max(2, int((x1 - x0) / self.spacing) + 1))
        ys = np.linspace(-half, half, max(2, int(2 * half / self.spacing) + 1))
        return np.concatenate([np.stack([xs, np.full_like(xs, -half)], 1), np.stack([xs, np.full_like(xs, half)], 1),
                               np.stack([np.full_like(ys, x0), ys], 1), np.stack([np.full_like(ys, x1), ys], 1)])

    def points(self, x: float, y: float, yaw: float) -> np.ndarray:
        c, s = math.cos(yaw), math.sin(yaw)
        o = self.outline
        return np.stack([x + c * o[:, 0] - s * o[:, 1], y + s * o[:, 0] + c * o[:, 1]], axis=1)

    @property
    def sweep_radius(self) -> float:
        """Radius of the disk the base sweeps when it turns in place about its axle."""
        x0, x1, half = self.box
        return max(math.hypot(x0, half), math.hypot(x1, half))


@dataclass(frozen=True)
class PlannerConfig:
    """margin: extra clearance (m) beyond the footprint; solve_time: OMPL budget (s);
    check_step: spacing (m / rad) at which straight drives and in-place turns are re-checked."""

    margin: float = 0.05
    solve_time: float = 1.0
    check_step: float = 0.05
    seed: int = 0

    def __post_init__(self) -> None:
        if self.margin < 0 or self.solve_time <= 0 or self.check_step <= 0:
            raise ValueError("margin >= 0, solve_time > 0 and check_step > 0 are required")


@dataclass(frozen=True)
class BasePath:
    """Waypoints (x, y, yaw) from start to goal; empty with a reason when planning failed."""

    waypoints: tuple[tuple[float, float, float], ...]
    reason: str = ""

    @property
    def ok(self) -> bool:
        return bool(self.waypoints)

    @property
    def length(self) -> float:
        pts = np.array([w[:2] for w in self.waypoints])
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


class ClearanceField:
    """Distance (m) from any point to the nearest blocked cell; outside the grid counts as blocked."""

    def __init__(self, grid: GridMap) -> None:
        self.grid = grid
        self.distance = ndimage.distance_transform_edt(~grid.blocked) * grid.resolution

    def at(self, points: np.ndarray) -> np.ndarray:
        nx, ny = self.grid.blocked.shape
        i = np.floor((points[:, 0] - self.grid.origin[0]) / self.grid.resolution).astype(int)
        j = np.floor((points[:, 1] - self.grid.origin[1]) / self.grid.resolution).astype(int)
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        out = np.zeros(len(points))
        out[inside] = self.distance[i[inside], j[inside]]
        return out


class BasePlanner:
    """Plans collision-free base motions on one occupancy grid."""

    def __init__(self, grid: GridMap, footprint: Footprint | None = None, config: PlannerConfig | None = None):
        self.grid = grid
        self.footprint = footprint or Footprint()
        self.config = config or PlannerConfig()
        self.clearance = ClearanceField(grid)

    def valid(self, x: float, y: float, yaw: float) -> bool:
        """The footprint's outline keeps ``margin`` from every obstacle (the inside then does too:
        obstacles are at least one cell, thicker than the outline's gaps)."""
        return bool(np.all(self.clearance.at(self.footprint.points(x, y, yaw)) > self.config.margin))

    @property
    def sweep_radius(self) -> float:
        return self.footprint.sweep_radius

    def rotation_safe(self, x: float, y: float) -> bool:
        """Whether the base can turn in place here, whatever its heading."""
        return bool(self.clearance.at(np.array([[x, y]]))[0] > self.sweep_radius + self.config.margin)

    def executable(self, waypoints) -> str | None:
        """Why driving through ``waypoints`` would collide, or None if it would not.

        Each waypoint's yaw is the body heading while driving the segment that ends there:
        the base first turns in place to it, then drives straight (backwards when the
        heading points away from the segment).
        """
        step = self.config.check_step
        yaw = waypoints[0][2]
        for (x0, y0, _), (x1, y1, heading) in zip(waypoints, waypoints[1:], strict=False):
            for a in _turn(yaw, heading, step):
                if not self.valid(x0, y0, a):
                    return f"turning in place at ({x0:.2f}, {y0:.2f}) would collide"
            dist = math.hypot(x1 - x0, y1 - y0)
            for t in np.linspace(0.0, 1.0, max(2, int(dist / step) + 1)):
                if not self.valid(x0 + t * (x1 - x0), y0 + t * (y1 - y0), heading):
                    return f"driving from ({x0:.2f}, {y0:.2f}) to ({x1:.2f}, {y1:.2f}) would collide"
            yaw = heading
        return None

    def _connected(self, start, goal) -> bool:
        """Whether start and goal share a region where the base can turn.

        A necessary condition for a path, so an enclosed goal fails at once instead of
        after the whole OMPL budget."""
        free = self.clearance.distance > self.sweep_radius + self.config.margin
        labels, _ = ndimage.label(free)
        a, b = self.grid.cell(*start[:2]), self.grid.cell(*goal[:2])
        return bool(labels[a] and labels[a] == labels[b])

    def _straight_to_turnable(self, pose) -> tuple[float, float] | None:
        """The nearest point straight ahead or behind ``pose`` where the base can turn,
        reachable without turning; None if there is none within 0.8 m."""
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        for d in np.arange(0.0, 0.8, 0.02):
            for signed in (d, -d):
                px, py = x + signed * c, y + signed * s
                if not self.rotation_safe(px, py):
                    continue
                line = np.linspace(0.0, signed, max(2, int(abs(signed) / 0.02) + 1))
                if all(self.valid(x + t * c, y + t * s, yaw) for t in line):
                    return px, py
        return None

    def plan(self, start: tuple[float, float, float], goal: tuple[float, float, float]) -> BasePath:
        """A path from start to goal poses, or an empty path saying why there is none.

        The base leaves the start by driving straight (forward or back) to a spot where it
        can turn, OMPL connects that to a turnable spot on the goal's heading line, and the
        base drives straight along that line into the goal.
        """
        if not self.valid(*start):
            return BasePath((), "the start pose is in collision on the map")
        if not self.valid(*goal):
            return BasePath((), "the goal pose is in collision on the map")
        exit_point = self._straight_to_turnable(start)
        if exit_point is None:
            return BasePath((), "boxed in: the base can neither turn nor drive straight to where it could")
        entry_point = self._straight_to_turnable(goal)
        if entry_point is None:
            return BasePath((), "the goal cannot be approached: there is no room to turn near it")
        a = (*exit_point, start[2])
        b = (*entry_point, goal[2])
        if not self._connected(a, b):
            return BasePath((), "the goal is enclosed: no free corridor on the map connects it to the start")
        if math.hypot(a[0] - b[0], a[1] - b[1]) < 1e-6:
            middle = [a]
        else:
            middle = _solve_ompl(self, a, b)
            if middle is None:
                return BasePath((), f"no collision-free path found in {self.config.solve_time:.1f} s")
        waypoints = [tuple(start), a]
        for (x0, y0, _), (x1, y1, _) in zip(middle, middle[1:], strict=False):
            if math.hypot(x1 - x0, y1 - y0) > 1e-6:
                waypoints.append((x1, y1, math.atan2(y1 - y0, x1 - x0)))
        waypoints += [(b[0], b[1], waypoints[-1][2]), (goal[0], goal[1], goal[2])]
        waypoints = _drop_repeats(waypoints)
        problem = self.executable(waypoints)
        if problem is not None:
            return BasePath((), f"the path cannot be driven: {problem}")
        return BasePath(tuple((float(x), float(y), float(t)) for x, y, t in waypoints))


def _drop_repeats(waypoints: list) -> list:
    out = [waypoints[0]]
    for w in waypoints[1:]:
        if math.hypot(w[0] - out[-1][0], w[1] - out[-1][1]) > 1e-6:
            out.append(w)
        else:
            out[-1] = (out[-1][0], out[-1][1], w[2])
    return out


def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def _turn(a0: float, a1: float, step: float) -> np.ndarray:
    delta = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    return a0 + np.linspace(0.0, delta, max(2, int(abs(delta) / step) + 1))


@cache
def _seed_ompl_once(seed: int) -> None:
    """OMPL's random generator is process-wide and can be seeded only before first use."""
    from ompl import util as ou

    ou.RNG.setSeed(seed + 1)


def _solve_ompl(planner: BasePlanner, start, goal) -> list[tuple[float, float, float]] | None:
    """RRT-Connect in SE(2) plus OMPL's path simplifier. Planner objects stay local to this call
    (nanobind reports leaks for OMPL objects that outlive the interpreter)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    _seed_ompl_once(planner.config.seed)
    space = ob.SE2StateSpace()
    x0, y0, x1, y1 = planner.grid.extent
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(
        lambda s: planner.rotation_safe(s.getX(), s.getY()) and planner.valid(s.getX(), s.getY(), s.getYaw()))
    space_info = setup.getSpaceInformation()
    space_info.setStateValidityCheckingResolution(
        planner.config.check_step / max(x1 - x0, y1 - y0))
    s, g = space.allocState(), space.allocState()
    # OMPL's SO(2) bounds are [-pi, pi): a heading of exactly pi reads as out of bounds.
    s.setXY(float(start[0]), float(start[1]))
    s.setYaw(_wrap(start[2]))
    g.setXY(float(goal[0]), float(goal[1]))
    g.setYaw(_wrap(goal[2]))
    setup.setStartAndGoalStates(s, g)
    setup.setPlanner(og.RRTConnect(space_info))
    status = setup.solve(planner.config.solve_time)
    if not setup.haveExactSolutionPath() or "Exact" not in str(status):
        return None
    setup.simplifySolution(0.5)
    path = setup.getSolutionPath()
    return [(st.getX(), st.getY(), st.getYaw()) for st in (path.getState(i) for i in range(path.getStateCount()))]
