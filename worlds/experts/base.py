"""The expert framework: what a scripted expert is, what it plans, and the ground truth it reads.

An expert is, with the success checks, the only code that reads ground truth (docs/DESIGN.md). It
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
robot's controllers, the same way it will run the learned policy's predictions. The geometry the
experts plan with reads no ground truth and lives below them: `worlds.geometry` (angles,
rotations, frames), `worlds.reach` (the gripper's fixed-base reach, keyframes from it),
`worlds.moving_standoff` (base poses that reach a whole path), `worlds.planar` (distances on the
floor) and `worlds.door_geometry` (a hinged door's motion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from worlds.world import World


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


# ---- the world's obstacles, from the ground truth -----------------------------------------------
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
