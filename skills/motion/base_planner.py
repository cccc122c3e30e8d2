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

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from worlds.geometry import wrap_angle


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
    """The robot seen from above: the base's rectangle in the base frame, and what it carries.

    ``box`` = (x from, x to, half width); the origin is the drive axle. Defaults: the Stretch 3
    base, 0.34 x 0.34 m, axle 5 cm behind the front. ``spacing`` is how densely the outline
    is sampled for clearance checks (m). ``payload`` = (x, y, radius) is a held object's disc in
    the base frame: with the arm retracted it hangs beside the base, beyond the rectangle, and
    sweeps a wide circle when the base turns.
    """

    box: tuple[float, float, float] = (-0.29, 0.05, 0.17)
    spacing: float = 0.03
    payload: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        x0, x1, half = self.box
        if not (x0 < 0.0 <= x1 and half > 0 and self.spacing > 0):
            raise ValueError("box must contain the axle (x0 < 0 <= x1), half width and spacing > 0")
        if self.payload is not None and self.payload[2] <= 0:
            raise ValueError(f"a payload's radius must be positive, got {self.payload[2]}")

    @cached_property
    def outline(self) -> np.ndarray:
        """Points on the rectangle's boundary, corners included, in the base frame."""
        x0, x1, half = self.box
        xs = np.linspace(x0, x1, max(2, int((x1 - x0) / self.spacing) + 1))
        ys = np.linspace(-half, half, max(2, int(2 * half / self.spacing) + 1))
        return np.concatenate([np.stack([xs, np.full_like(xs, -half)], 1), np.stack([xs, np.full_like(xs, half)], 1),
                               np.stack([np.full_like(ys, x0), ys], 1), np.stack([np.full_like(ys, x1), ys], 1)])

    @cached_property
    def payload_outline(self) -> np.ndarray:
        """The payload disc's centre and boundary points in the base frame; none without a payload."""
        if self.payload is None:
            return np.zeros((0, 2))
        x, y, r = self.payload
        angles = np.linspace(0.0, 2 * math.pi, max(8, int(2 * math.pi * r / self.spacing) + 1), endpoint=False)
        return np.concatenate([[[x, y]], np.stack([x + r * np.cos(angles), y + r * np.sin(angles)], 1)])

    def points(self, x: float, y: float, yaw: float, outline: np.ndarray | None = None) -> np.ndarray:
        """``outline`` (default: the base's) placed at pose (x, y, yaw)."""
        return self.points_many(np.array([[x, y, yaw]]), outline)[0]

    def points_many(self, poses: np.ndarray, outline: np.ndarray | None = None) -> np.ndarray:
        """``outline`` (default: the base's) at many poses at once: (N, 3) poses -> (N, M, 2) points."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        o = self.outline if outline is None else outline
        return np.stack([poses[:, 0:1] + c * o[:, 0] - s * o[:, 1], poses[:, 1:2] + s * o[:, 0] + c * o[:, 1]],
                        axis=2)


# The budget of the short plans that back the base out or shift it a little before a grasp
# (about 1 s here): where those fail, the caller has other ways to try.
QUICK_SOLVE_ITERATIONS = 14_000


@dataclass(frozen=True)
class PlannerConfig:
    """margin: extra clearance (m) beyond the footprint; solve_iterations: OMPL's budget, counted
    in RRT-Connect iterations rather than seconds (70,000 take about 5 s on this 2-core machine), so
    that whether a plan is found does not depend on how fast or how busy the machine is;
    check_step: spacing (m / rad) at which straight drives and in-place turns are checked;
    max_step: longest motion (m) RRT-Connect tries in one extension."""

    margin: float = 0.05
    solve_iterations: int = 70_000
    check_step: float = 0.05
    max_step: float = 0.8
    seed: int = 0

    def __post_init__(self) -> None:
        if self.margin < 0 or self.solve_iterations <= 0 or self.check_step <= 0:
            raise ValueError("margin >= 0, solve_iterations > 0 and check_step > 0 are required")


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
    """Plans collision-free base motions on one occupancy grid.

    Motions between planner states are what a differential drive does: turn in place toward
    the next state (or away from it, to back up), drive straight, turn to the state's heading.
    OMPL checks exactly these motions (`segment_problem`), so every plan can be driven.
    """

    def __init__(self, grid: GridMap, footprint: Footprint | None = None, config: PlannerConfig | None = None,
                 payload_grid: GridMap | None = None):
        """``payload_grid``: the obstacles the footprint's payload would strike (those reaching the
        height it is carried at); the base's ``grid`` when not given."""
        self.grid = grid
        self.footprint = footprint or Footprint()
        self.config = config or PlannerConfig()
        self.clearance = ClearanceField(grid)
        self.payload_clearance = self.clearance if payload_grid is None else ClearanceField(payload_grid)

    def valid(self, x: float, y: float, yaw: float) -> bool:
        """The footprint's outline keeps ``margin`` from every obstacle (the inside then does too:
        obstacles are at least one cell, thicker than the outline's gaps), its payload's too."""
        return bool(self.valid_many(np.array([[x, y, yaw]]))[0])

    def valid_many(self, poses: np.ndarray) -> np.ndarray:
        """`valid` for each of (N, 3) poses, in one vectorized look-up per outline."""
        return self.clearance_many(poses) > self.config.margin

    def clearance_many(self, poses: np.ndarray) -> np.ndarray:
        """For each of (N, 3) poses, the least distance (m) from the footprint's outline (and its
        payload's, against the payload's obstacles) to an obstacle."""
        least = self._least(self.clearance, self.footprint.points_many(poses))
        if self.footprint.payload is not None:
            outline = self.footprint.payload_outline
            least = np.minimum(least, self._least(self.payload_clearance, self.footprint.points_many(poses, outline)))
        return least

    def _least(self, field: ClearanceField, pts: np.ndarray) -> np.ndarray:
        n, m, _ = pts.shape
        return field.at(pts.reshape(-1, 2)).reshape(n, m).min(axis=1)

    def body_heading(self, x0: float, y0: float, yaw0: float, x1: float, y1: float) -> float:
        """Heading to hold while driving from (x0, y0) to (x1, y1): facing the way, or facing away
        (driving backwards) when that needs the smaller turn from ``yaw0``."""
        forward = math.atan2(y1 - y0, x1 - x0)
        backward = forward + math.pi
        return forward if abs(wrap_angle(forward - yaw0)) <= abs(wrap_angle(backward - yaw0)) else wrap_angle(backward)

    def segment_problem(self, a: tuple[float, float, float], b: tuple[float, float, float]) -> str | None:
        """Why turn-drive-turn from pose a to pose b would collide, or None if it would not.

        Every sample of the motion (turn, drive, turn, at ``check_step``) is checked in one
        vectorized look-up on the clearance field; the first colliding phase is reported."""
        step = self.config.check_step
        (x0, y0, yaw0), (x1, y1, yaw1) = a, b
        dist = math.hypot(x1 - x0, y1 - y0)
        heading = self.body_heading(x0, y0, yaw0, x1, y1) if dist > 1e-6 else yaw1
        turn0 = _turn(yaw0, heading, step)
        t = np.linspace(0.0, 1.0, max(2, int(dist / step) + 1))
        turn1 = _turn(heading, yaw1, step)
        poses = np.concatenate([
            np.column_stack([np.full(len(turn0), x0), np.full(len(turn0), y0), turn0]),
            np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0), np.full(len(t), heading)]),
            np.column_stack([np.full(len(turn1), x1), np.full(len(turn1), y1), turn1])])
        ok = self.valid_many(poses)
        if ok.all():
            return None
        first = int(np.argmin(ok))
        if first < len(turn0):
            return f"turning in place at ({x0:.2f}, {y0:.2f}) would collide"
        if first < len(turn0) + len(t):
            return f"driving from ({x0:.2f}, {y0:.2f}) to ({x1:.2f}, {y1:.2f}) would collide"
        return f"turning in place at ({x1:.2f}, {y1:.2f}) would collide"

    def executable(self, waypoints) -> str | None:
        """Why driving through ``waypoints`` would collide, or None. Each waypoint's yaw is the body
        heading held while driving the segment that ends there; zero-length segments are turns."""
        yaw = waypoints[0][2]
        for (x0, y0, _), (x1, y1, heading) in zip(waypoints, waypoints[1:], strict=False):
            problem = self.segment_problem((x0, y0, yaw), (x1, y1, heading))
            if problem is not None:
                return problem
            yaw = heading
        return None

    def passable_cells(self) -> np.ndarray:
        """Cells where the footprint's centre can be in some orientation (necessary, not sufficient)."""
        half = self.footprint.box[2]
        return self.clearance.distance > half + self.config.margin

    def region(self, pose: tuple[float, float, float]) -> np.ndarray:
        """The passable region (mask) that holds the footprint centre of ``pose``."""
        labels, _ = ndimage.label(self.passable_cells())
        i, j = self.grid.cell(*self._centre(pose))
        nx, ny = labels.shape
        label = labels[i, j] if 0 <= i < nx and 0 <= j < ny else 0
        return labels == label if label else np.zeros(labels.shape, dtype=bool)

    def can_reach(self, start: tuple[float, float, float], goal: tuple[float, float, float],
                  region: np.ndarray | None = None) -> bool:
        """Quick necessary test for a plan: the goal pose is free and in the start's region
        (pass ``region`` from `region(start)` to reuse it across many goals)."""
        if not self.valid(*goal):
            return False
        region = self.region(start) if region is None else region
        i, j = self.grid.cell(*self._centre(goal))
        nx, ny = region.shape
        return bool(0 <= i < nx and 0 <= j < ny and region[i, j])

    def _centre(self, pose) -> tuple[float, float]:
        x0, x1, _ = self.footprint.box
        mid = (x0 + x1) / 2
        return pose[0] + mid * math.cos(pose[2]), pose[1] + mid * math.sin(pose[2])

    def plan(self, start: tuple[float, float, float], goal: tuple[float, float, float]) -> BasePath:
        """A path from start to goal poses, or an empty path saying why there is none."""
        if not self.valid(*start):
            return BasePath((), "the start pose is in collision on the map")
        if not self.valid(*goal):
            return BasePath((), "the goal pose is in collision on the map")
        if not self.can_reach(start, goal):
            return BasePath((), "the goal is enclosed: no free corridor on the map connects it to the start")
        states = [tuple(start), tuple(goal)]
        if self.segment_problem(start, goal) is not None:
            states = _solve_ompl(self, start, goal)
            if states is None:
                return BasePath((), f"no collision-free path found in {self.config.solve_iterations} iterations")
            states[0], states[-1] = tuple(start), tuple(goal)
        waypoints = [tuple(start)]
        for a, b in zip(states, states[1:], strict=False):
            if math.hypot(b[0] - a[0], b[1] - a[1]) > 1e-6:
                waypoints.append((b[0], b[1], self.body_heading(a[0], a[1], a[2], b[0], b[1])))
            waypoints.append((b[0], b[1], b[2]))
        problem = self.executable(waypoints)
        if problem is not None:
            return BasePath((), f"the path cannot be driven: {problem}")
        return BasePath(tuple((float(x), float(y), float(t)) for x, y, t in waypoints))


def _turn(a0: float, a1: float, step: float) -> np.ndarray:
    delta = wrap_angle(a1 - a0)
    return a0 + np.linspace(0.0, delta, max(2, int(abs(delta) / step) + 1))


def _turn_drive_validator(space_info, planner: BasePlanner):
    """An OMPL motion validator (defined on first use: OMPL is imported lazily)."""
    from ompl import base as ob

    class TurnDriveValidator(ob.MotionValidator):
        """Checks the motion a differential drive makes between two states (see segment_problem)."""

        def __init__(self, space_info, planner: BasePlanner) -> None:
            super().__init__(space_info)
            self.planner = planner

        def checkMotion(self, s1, s2, *_) -> bool:  # noqa: N802 (OMPL's name)
            return self.planner.segment_problem((s1.getX(), s1.getY(), s1.getYaw()),
                                                (s2.getX(), s2.getY(), s2.getYaw())) is None

    return TurnDriveValidator(space_info, planner)


def problem_seed(seed: int, start, goal) -> int:
    """A seed for one planning problem, from the configured seed and the exact start and goal.

    OMPL draws the seeds of the random generators a solve creates from one process-wide stream;
    seeded once, a plan would depend on how many plans the process made before it, so an
    episode in the middle of an evaluation could not be replayed alone. Reseeding before each
    solve from the problem itself makes a plan a function of its inputs (while a solve ends at
    its first solution, as RRT-Connect's does, well within the time budget).
    """
    data = np.array([seed, *start, *goal], dtype=np.float64).tobytes()
    return int.from_bytes(hashlib.blake2b(data, digest_size=4).digest(), "little") or 1


def _seed_ompl(seed: int) -> None:
    """Reseeds OMPL's stream; OMPL logs an error when its stream was used before, which is the
    point here, so logging is off around the call."""
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(seed)
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)


def iteration_budget(iterations: int):
    """An OMPL termination condition that ends a solve after ``iterations`` checks of it:
    RRT-Connect checks once per iteration, so a seeded solve ends at the same point on any
    machine, where a timed one ends wherever the clock says."""
    from ompl import base as ob

    count = 0

    def spent() -> bool:
        nonlocal count
        count += 1
        return count > iterations

    return ob.PlannerTerminationCondition(spent)


def _solve_ompl(planner: BasePlanner, start, goal) -> list[tuple[float, float, float]] | None:
    """RRT-Connect in SE(2) plus OMPL's path simplifier. Planner objects stay local to this call
    (nanobind reports leaks for OMPL objects that outlive the interpreter)."""
    from ompl import base as ob
    from ompl import geometric as og

    _seed_ompl(problem_seed(planner.config.seed, start, goal))
    space = ob.SE2StateSpace()
    x0, y0, x1, y1 = planner.grid.extent
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: planner.valid(s.getX(), s.getY(), s.getYaw()))
    space_info = setup.getSpaceInformation()
    validator = _turn_drive_validator(space_info, planner)
    space_info.setMotionValidator(validator)
    s, g = space.allocState(), space.allocState()
    # OMPL's SO(2) bounds are [-pi, pi): a heading of exactly pi reads as out of bounds.
    s.setXY(float(start[0]), float(start[1]))
    s.setYaw(wrap_angle(start[2]))
    g.setXY(float(goal[0]), float(goal[1]))
    g.setYaw(wrap_angle(goal[2]))
    setup.setStartAndGoalStates(s, g)
    rrt = og.RRTConnect(space_info)
    rrt.setRange(planner.config.max_step)
    setup.setPlanner(rrt)
    status = setup.solve(iteration_budget(planner.config.solve_iterations))
    if not setup.haveExactSolutionPath() or "Exact" not in str(status):
        return None
    path = setup.getSolutionPath()
    raw = _states(path)
    # Only the simplifier steps that check whole motions: the others ask the validator for the
    # last valid point along a motion, which a Python validator cannot report.
    simplifier = og.PathSimplifier(space_info)
    simplifier.reduceVertices(path)
    simplifier.ropeShortcutPath(path)
    simplified = _states(path)
    del validator
    if any(planner.segment_problem(a, b) for a, b in zip(simplified, simplified[1:], strict=False)):
        return raw
    return simplified


def _states(path) -> list[tuple[float, float, float]]:
    return [(st.getX(), st.getY(), st.getYaw()) for st in (path.getState(i) for i in range(path.getStateCount()))]
