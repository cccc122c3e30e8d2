"""The expert framework: what a scripted expert is, what it plans, and the geometry it shares.

An expert is, with the success checks, the only code that reads ground truth (DESIGN.md). It
does three things for one skill:

* ``setup(world, rng)``: a constructed start state before the episode (a door ajar, a drawer
  open, the robot placed at a standoff in front of the receptacle); setting joint positions and
  robot poses is allowed here, never during the episode.
* ``plan(world, rng)``: from the ground truth at the skill's start, a short keyframe plan in the
  base frame at that moment: an interaction point and gripper poses with open/closed flags,
  with random noise so demonstrations vary.
* ``success(world)``: the world's success check for the skill, judged after physics settles.
* optionally ``after_grasp(world, rng, setup)``: set-up that needs the held object in the gripper
  (``holds``), run right after the set-up grasp (`after_setup_grasp`).

Executing a plan is not the expert's business: `skills.slap.execution` runs it through the
robot's controllers, the same way it will run the learned policy's predictions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from worlds.experts.reach import Reach, ReachTable
from worlds.world import World

# The base footprint as a circle in the base frame (the axle is near the front of the body).
BASE_CENTRE = (-0.08, 0.0)
BASE_RADIUS = 0.24
# Where the arm's tube leaves the mast and where the wrist sits at arm = 0 (base frame, x and y).
ARM_ROOT = (-0.021, -0.10)
WRIST_AT_ZERO = (-0.021, -0.145)


@dataclass(frozen=True)
class ExpertPlan:
    """A keyframe plan in the base frame at the skill's start.

    interaction_point: (3,) m; positions (K, 3) m; quaternions (K, 4) unit (w, x, y, z);
    gripper (K,) 1.0 closed / 0.0 open at each keyframe; meta: what the expert chose.
    """

    interaction_point: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray
    meta: dict = field(default_factory=dict)


class Expert(Protocol):
    """A skill's scripted expert (see the module docstring)."""

    skill: str
    verb: str
    target: str
    instructions: tuple[str, ...]
    holds: str | None

    def setup(self, world: World, rng: np.random.Generator) -> dict: ...

    def plan(self, world: World, rng: np.random.Generator) -> ExpertPlan: ...

    def success(self, world: World) -> bool: ...


def after_setup_grasp(expert: Expert, world: World, rng: np.random.Generator, setup: dict) -> None:
    """An expert's last set-up step once the held object is in the gripper, where it has one
    (``after_grasp``: the pour expert puts the candies back into the cup it holds)."""
    hook = getattr(expert, "after_grasp", None)
    if hook is not None:
        hook(world, rng, setup)


# ---- small geometry ------------------------------------------------------------------------------
def rot2(angle: float | np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quaternion(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R[:3, :3], dtype=float).reshape(-1))
    return -q if q[0] < 0 else q


def to_base(points: np.ndarray, base: tuple[float, float, float]) -> np.ndarray:
    """World (odometry) points (..., 3) into the base frame at ``base``."""
    x, y, yaw = base
    p = np.asarray(points, dtype=float)
    local = p.copy()
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = p[..., 0] - x, p[..., 1] - y
    local[..., 0] = c * dx + s * dy
    local[..., 1] = -s * dx + c * dy
    return local


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2-D distance from points p (..., 2) to segments a-b (..., 2), broadcasting."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def segment_distance(a0, a1, b0, b1) -> np.ndarray:
    """2-D distance between segments a0-a1 and b0-b1 (arrays (..., 2)), 0 where they cross."""
    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    d1, d2 = cross(a1 - a0, b0 - a0), cross(a1 - a0, b1 - a0)
    d3, d4 = cross(b1 - b0, a0 - b0), cross(b1 - b0, a1 - b0)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    dist = np.minimum(np.minimum(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
                      np.minimum(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)))
    return np.where(crossing, 0.0, dist)


def furniture_rects(world: World) -> np.ndarray:
    """(F, 4) footprints (x0, y0, x1, y1) of every piece of furniture, world frame."""
    from worlds.apartment.geometry import footprint_rect

    rects = [footprint_rect(f.pose, f.size[0], f.size[1]) for f in world.apartment.furniture]
    return np.array([[r.x0, r.y0, r.x1, r.y1] for r in rects])


def wall_rects(world: World) -> np.ndarray:
    """(W, 4) axis-aligned boxes of the walls (world frame), from their geoms."""
    m, d = world.model, world.data
    out = []
    for name in world.apartment.wall_geoms:
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        centre, half = d.geom_xpos[g], m.geom_size[g]
        R = d.geom_xmat[g].reshape(3, 3)
        ext = np.abs(R[:2, :2]) @ half[:2]
        out.append([centre[0] - ext[0], centre[1] - ext[1], centre[0] + ext[0], centre[1] + ext[1]])
    return np.array(out).reshape(-1, 4)


def rect_distance(p: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Distance from points p (N, 2) to the nearest rectangle (F, 4): (N,)."""
    if len(rects) == 0:
        return np.full(len(p), np.inf)
    dx = np.maximum(np.maximum(rects[None, :, 0] - p[:, None, 0], p[:, None, 0] - rects[None, :, 2]), 0.0)
    dy = np.maximum(np.maximum(rects[None, :, 1] - p[:, None, 1], p[:, None, 1] - rects[None, :, 3]), 0.0)
    return np.hypot(dx, dy).min(axis=1)


@dataclass(frozen=True)
class MovingStandoff:
    """A standoff for a path the base follows by driving along its heading (see `moving_standoff`)."""

    pose: tuple[float, float, float]
    reaches: list[Reach]


def moving_standoff(table: ReachTable, points: np.ndarray, approach: np.ndarray, arm_directions: list[float],
                    obstacles: np.ndarray, panels: list[tuple[np.ndarray, np.ndarray]] | None,
                    rng: np.random.Generator, arm0: tuple[float, float] = (0.3, 0.45),
                    forward_range: tuple[float, float] = (-0.3, 1.0), tries: int = 40,
                    base_clearance: float = 0.04, arm_clearance: float = 0.045,
                    stats: dict | None = None) -> MovingStandoff | None:
    """A base pose from which the gripper can follow ``points`` (J, 3 world) pointing along
    ``approach`` (J, 2 world) exactly, the base driving along its heading as needed.

    Candidates: the arm pointing along one of ``arm_directions`` (world angles, rad), the arm
    extended ``arm0`` (random in the range) at the first point. Feasible when every point has a
    solution with the base's travel in ``forward_range``, the base (at each point's travel) keeps
    clear of ``obstacles`` (F, 4 rectangles) and of the panel, and the arm's tube of the panel.
    """
    from worlds.experts.reach import solve_moving, yaw_index

    for _ in range(tries):
        alpha = float(arm_directions[int(rng.integers(len(arm_directions)))])
        heading = alpha + math.pi / 2
        R = rot2(heading)
        a_dir = np.array([*(R.T @ approach[0][:2]), 0.0])
        i = yaw_index(table, a_dir)
        if i is None:
            continue
        a0 = float(rng.uniform(*arm0))
        base_xy = points[0, :2] - R @ (table.g[i][:2] + np.array([0.0, -a0]))
        pose = (float(base_xy[0]), float(base_xy[1]), float(heading))
        local = to_base(points, pose)
        reaches = []
        for k in range(len(points)):
            d = np.array([*(R.T @ approach[k][:2]), 0.0])
            found = solve_moving(table, local[k], d, margin=0.02)
            if found is None or not forward_range[0] <= found[1] <= forward_range[1]:
                _count(stats, f"reach{k}")
                break
            reach, fwd = found
            centre = base_xy + R @ np.array([fwd + BASE_CENTRE[0], BASE_CENTRE[1]])
            if rect_distance(centre[None], obstacles)[0] < BASE_RADIUS + base_clearance:
                _count(stats, f"furniture{k}")
                break
            if panels is not None:
                p0, p1 = panels[k]
                if point_segment_distance(centre, p0, p1) < BASE_RADIUS + base_clearance:
                    _count(stats, f"panel{k}")
                    break
                root = base_xy + R @ np.array([fwd + ARM_ROOT[0], ARM_ROOT[1]])
                wrist = base_xy + R @ np.array([fwd + WRIST_AT_ZERO[0], WRIST_AT_ZERO[1] - reach.arm])
                if segment_distance(root, wrist, p0, p1) < arm_clearance:
                    _count(stats, f"arm{k}")
                    break
            reaches.append(reach)
        else:
            return MovingStandoff(pose, reaches)
    return None


def _count(stats: dict | None, key: str) -> None:
    if stats is not None:
        stats[key] = stats.get(key, 0) + 1


# ---- setup helpers (constructed states, before an episode) ---------------------------------------
def set_joint(world: World, joint: str, value: float) -> None:
    """Set a furniture joint's position at rest: a constructed start state, never an action."""
    m, d = world.model, world.data
    j = m.joint(joint)
    d.qpos[m.jnt_qposadr[j.id]] = value
    d.qvel[m.jnt_dofadr[j.id]] = 0.0
    mujoco.mj_forward(m, d)


def set_object(world: World, name: str, position, yaw: float = 0.0) -> None:
    """Put an object's base at ``position`` at rest (a constructed start state)."""
    m, d = world.model, world.data
    body = m.body(world.ground_truth().object(name).body).id
    adr = m.jnt_qposadr[m.body_jntadr[body]]
    dof = m.jnt_dofadr[m.body_jntadr[body]]
    d.qpos[adr:adr + 3] = position
    d.qpos[adr + 3:adr + 7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    d.qvel[dof:dof + 6] = 0
    mujoco.mj_forward(m, d)


def site_local(world: World, site: str) -> np.ndarray:
    return np.array(world.model.site_pos[world.model.site(site).id], dtype=float)


def keyframes(reaches: list[tuple[Reach, bool]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, quaternions and gripper flags (base frame) of keyframes given as fixed-base
    solutions with a closed flag each."""
    from worlds.experts.reach import GRASP_FRAME, _kinematics

    kin = _kinematics()
    positions, quats, grip = [], [], []
    for reach, closed in reaches:
        T = kin.frame_pose(reach.state(), GRASP_FRAME)
        positions.append(T[:3, 3])
        quats.append(quaternion(T))
        grip.append(1.0 if closed else 0.0)
    return np.array(positions), np.array(quats), np.array(grip)
