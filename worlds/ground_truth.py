"""Ground truth: the simulator's state of the apartment, by name.

Only success checks, scripted experts and the detector's simulated sensor model
may use this (docs/DESIGN.md). Policies get an `Observation` instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from worlds.apartment.parts import Articulation, ObjectInfo, Stain, Surface, Volume
from worlds.scene_index import SceneIndex
from worlds.wiping import wiped_tiles

AT_REST_LINEAR = 0.02
AT_REST_ANGULAR = 0.5


@dataclass(frozen=True)
class Contact:
    """A contact between two geoms, with the bodies they belong to and the normal force (N)."""

    geom1: int
    geom2: int
    body1: str
    body2: str
    force: float


class GroundTruth:
    """Read-only view of the live simulation for success checks, experts and sensor models."""

    def __init__(self, index: SceneIndex, data: mujoco.MjData) -> None:
        self.index = index
        self._data = data
        self._scratch = mujoco.MjData(index.model)

    @property
    def model(self) -> mujoco.MjModel:
        return self.index.model

    @property
    def time(self) -> float:
        return float(self._data.time)

    # ---- objects -------------------------------------------------------------------------------
    def object_names(self, role: str | None = None) -> list[str]:
        return [n for n, o in self.index.objects.items() if role is None or o.role == role]

    def object(self, name: str) -> ObjectInfo:
        try:
            return self.index.objects[name]
        except KeyError:
            raise KeyError(f"unknown object {name!r}; this apartment has: "
                           f"{', '.join(self.object_names(role='target') + self.object_names(role='distractor'))}"
                           ) from None

    def body_pose(self, body: str) -> np.ndarray:
        b = self.index.body_id[body]
        pose = np.eye(4)
        pose[:3, :3] = self._data.xmat[b].reshape(3, 3)
        pose[:3, 3] = self._data.xpos[b]
        return pose

    def object_pose(self, name: str) -> np.ndarray:
        return self.body_pose(self.object(name).body)

    def object_position(self, name: str) -> np.ndarray:
        """Origin of the object's frame: the centre of its base."""
        return self.object_pose(name)[:3, 3]

    def object_com(self, name: str) -> np.ndarray:
        """The object's centre of mass."""
        return self._data.xipos[self.index.body_id[self.object(name).body]].copy()

    def object_velocity(self, name: str) -> tuple[float, float]:
        """Linear (m/s) and angular (rad/s) speed of an object's free joint."""
        b = self.index.body_id[self.object(name).body]
        dof = self.model.jnt_dofadr[self.model.body_jntadr[b]]
        v = self._data.qvel[dof:dof + 6]
        return float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:]))

    def at_rest(self, name: str) -> bool:
        lin, ang = self.object_velocity(name)
        return lin < AT_REST_LINEAR and ang < AT_REST_ANGULAR

    # ---- furniture -----------------------------------------------------------------------------
    def articulation(self, name: str) -> Articulation:
        try:
            return self.index.articulations[name]
        except KeyError:
            raise KeyError(f"unknown drawer or door {name!r}; known: {', '.join(self.index.articulations)}") from None

    def joint_position(self, articulation: str) -> float:
        a = self.articulation(articulation)
        j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, a.joint)
        return float(self._data.qpos[self.model.jnt_qposadr[j]])

    def open_fraction(self, articulation: str) -> float:
        """0 when closed, 1 when fully open."""
        a = self.articulation(articulation)
        lo, hi = a.open_range
        return (self.joint_position(articulation) - lo) / (hi - lo)

    def volume(self, name: str) -> Volume:
        try:
            return self.index.volumes[name]
        except KeyError:
            raise KeyError(f"unknown receptacle {name!r}; known: {', '.join(self.index.volumes)}") from None

    def in_volume(self, point: np.ndarray, volume: Volume) -> bool:
        pose = self.body_pose(volume.body)
        local = pose[:3, :3].T @ (np.asarray(point) - pose[:3, 3])
        return volume.contains_local(local)

    def surfaces(self, target: str) -> list[Surface]:
        """Surfaces matching a furniture instance name, a surface name or a category."""
        return [s for s in self.index.surfaces
                if target in (s.name, s.category, s.body) or s.name.startswith(f"{target}/")]

    def stains_on(self, target: str) -> list[Stain]:
        """The stains on the surfaces ``target`` names (as `surfaces` reads it)."""
        names = {s.name for s in self.surfaces(target)}
        return [s for s in self.index.stains.values() if s.surface in names]

    def wiped_fraction(self, stain: str) -> float:
        """The share of a stain's tiles wiped so far (0 at reset)."""
        try:
            info = self.index.stains[stain]
        except KeyError:
            raise KeyError(f"unknown stain {stain!r}; known: {', '.join(self.index.stains) or 'none'}") from None
        return float(wiped_tiles(self.model, self.index.stain_tiles[stain], info).mean())

    def surface_local(self, point: np.ndarray, surface: Surface) -> np.ndarray:
        pose = self.body_pose(surface.body)
        return pose[:3, :3].T @ (np.asarray(point) - pose[:3, 3])

    # ---- contacts ------------------------------------------------------------------------------
    def _all_contacts(self) -> mujoco.MjData:
        """The current state re-evaluated with sleeping disabled.

        MuJoCo skips collision detection for bodies that sleep (objects at rest), so the live
        contact list misses a bottle standing still on a table. A scratch copy of the state,
        forwarded with every body awake, has all of them; the live simulation is untouched.
        """
        m, d, s = self.model, self._data, self._scratch
        s.qpos[:] = d.qpos
        s.qvel[:] = d.qvel
        s.act[:] = d.act
        s.ctrl[:] = d.ctrl
        s.time = d.time
        sleep = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        flags = m.opt.enableflags
        m.opt.enableflags = flags & ~sleep
        try:
            mujoco.mj_forward(m, s)
        finally:
            m.opt.enableflags = flags
        return s

    def contacts(self) -> list[Contact]:
        """Every contact in the current state, sleeping bodies included, with normal forces."""
        data = self._all_contacts()
        out = []
        force = np.zeros(6)
        names = self.model.names
        for i in range(data.ncon):
            c = data.contact[i]
            mujoco.mj_contactForce(self.model, data, i, force)
            b1, b2 = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
            out.append(Contact(int(c.geom1), int(c.geom2), _name(names, self.model.name_bodyadr[b1]),
                               _name(names, self.model.name_bodyadr[b2]), float(abs(force[0]))))
        return out

    def geoms_touching(self, body: str) -> set[int]:
        """Geoms (of other bodies) in contact with ``body``."""
        b = self.index.body_id[body]
        out = set()
        for c in self.contacts():
            g1b, g2b = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
            if g1b == b and g2b != b:
                out.add(c.geom2)
            elif g2b == b and g1b != b:
                out.add(c.geom1)
        return out

    def robot_furniture_contacts(self, min_force: float = 1.0) -> list[Contact]:
        """Robot touching static furniture or walls (drawers and doors excluded) with > min_force N."""
        rg, fg = self.index.robot_geom, self.index.static_furniture_geom
        return [c for c in self.contacts() if c.force > min_force
                and ((rg[c.geom1] and fg[c.geom2]) or (rg[c.geom2] and fg[c.geom1]))]

    def instance_labels(self) -> dict[int, tuple[str, str]]:
        """Segmentation id -> (instance name, category): the detector's sensor model reads this."""
        return {i.id: (i.name, i.category) for i in self.index.instances}


def _name(names: bytes, adr: int) -> str:
    end = names.index(b"\0", adr)
    return names[adr:end].decode()
