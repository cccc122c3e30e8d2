"""Lookup tables built once per compiled scene: names to ids, geoms to segmentation instances,
the robot's, the furniture's, the stains' and the wipe tools' geoms.

What the ground truth (`worlds.ground_truth`), the wipe tracker (`worlds.wiping`) and the world's
contact checks read the compiled model through.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from worlds.apartment.parts import Articulation, FurnitureInfo, ObjectInfo, Stain, Surface, Volume
from worlds.apartment.stains import WIPE_TOOLS
from worlds.scene import Scene


@dataclass(frozen=True)
class Instance:
    """One segmentation instance: id, name, category, and what it is (robot, structure, furniture,
    part (a drawer or door), object)."""

    id: int
    name: str
    category: str
    kind: str


class SceneIndex:
    """Lookup tables built once per compiled scene: names to ids, geoms to instances."""

    def __init__(self, scene: Scene) -> None:
        model = scene.model
        apt = scene.apartment
        self.model = model
        self.objects: dict[str, ObjectInfo] = {o.name: o for o in apt.objects}
        self.furniture: dict[str, FurnitureInfo] = {f.name: f for f in apt.furniture}
        self.articulations: dict[str, Articulation] = {
            a.name: a for f in apt.furniture for a in f.articulations}
        self.surfaces: tuple[Surface, ...] = tuple(s for f in apt.furniture for s in f.surfaces)
        self.volumes: dict[str, Volume] = {v.name: v for f in apt.furniture for v in f.volumes}
        for o in apt.objects:
            if o.volume is not None:
                self.volumes[o.name] = o.volume
        self.robot_bodies = scene.robot_bodies
        self.body_id = {model.body(b).name: b for b in range(model.nbody)}
        self.instances: list[Instance] = [Instance(0, "none", "none", "none")]
        body_instance = np.zeros(model.nbody, dtype=np.int32)
        robot_id = self._new_instance("robot", "robot", "robot")
        for b in self.robot_bodies:
            body_instance[b] = robot_id
        for f in apt.furniture:
            fid = self._new_instance(f.name, f.category, "furniture")
            for b in self._subtree(self.body_id[f.body]):
                body_instance[b] = fid
            for a in f.articulations:
                pid = self._new_instance(a.name, a.category, "part")
                for b in self._subtree(self.body_id[a.name]):
                    body_instance[b] = pid
        for o in apt.objects:
            body_instance[self.body_id[o.body]] = self._new_instance(o.name, o.category, "object")
        self.stains: dict[str, Stain] = {s.name: s for s in apt.stains}
        for s in apt.stains:
            body_instance[self.body_id[s.body]] = self._new_instance(s.name, "stain", "mark")
        geom_instance = body_instance[model.geom_bodyid].copy()
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, apt.floor_geom)
        geom_instance[floor] = self._new_instance("floor", "floor", "structure")
        wall_id = self._new_instance("walls", "wall", "structure")
        for name in apt.wall_geoms:
            geom_instance[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)] = wall_id
        self.geom_instance = geom_instance
        kinds = np.array([self.instances[i].kind for i in geom_instance])
        self.robot_geom = kinds == "robot"
        self.static_furniture_geom = (kinds == "furniture") | (geom_instance == wall_id)
        self.part_geom = kinds == "part"
        self.person_geoms = self.geom_ids(tuple(
            g for f in apt.furniture if f.category == "human" for s in f.surfaces for g in s.geoms))
        left, right = (self._subtree_geoms(n) for n in ("link_gripper_finger_left", "link_gripper_finger_right"))
        self.finger_geoms = (left, right)
        surfaces = {s.name: s for s in self.surfaces}
        self.stain_tiles = {s.name: np.array(sorted(self.geom_ids(s.geoms)), dtype=int) for s in apt.stains}
        self.stain_surface_geoms = {s.name: self.geom_ids(surfaces[s.surface].geoms) for s in apt.stains}
        tool_bodies = [self.body_id[o.body] for o in apt.objects if o.category in WIPE_TOOLS]
        self.wipe_tool_geom = np.isin(model.geom_bodyid, tool_bodies) & (model.geom_contype != 0)

    def _new_instance(self, name: str, category: str, kind: str) -> int:
        self.instances.append(Instance(len(self.instances), name, category, kind))
        return len(self.instances) - 1

    def _subtree(self, root: int) -> list[int]:
        out = [root]
        for b in range(root + 1, self.model.nbody):
            parent = self.model.body_parentid[b]
            if parent in out:
                out.append(b)
        return out

    def _subtree_geoms(self, body_name: str) -> frozenset[int]:
        bodies = set(self._subtree(self.body_id[body_name]))
        return frozenset(g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] in bodies)

    def geom_ids(self, names: tuple[str, ...]) -> frozenset[int]:
        return frozenset(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names)
