"""Arriving at a box-like receptacle (fridge, cabinet, drawers): standing before its front, found
from a masked head scan (`skills.heuristic.fronts`), and back at one the agent opened, before the
front remembered from that visit (the open door hides the handle the search looks for).
"""

from __future__ import annotations

import numpy as np

from skills.base import SkillContext
from skills.base_planning import base_planner
from skills.heuristic.fronts import face_candidates, unseen_open_faces
from skills.heuristic.goto_config import GotoConfig
from skills.heuristic.goto_poses import drive_to_first, look_poses_before, open_front_poses
from skills.looking import look_around, masked_scan
from skills.motion.base_planner import BasePlanner


class ReceptacleFront:
    """goto's arrival before a receptacle's front (``front_targets``; see `skills.heuristic.goto`)."""

    def __init__(self, config: GotoConfig) -> None:
        self.config = config

    def wants(self, target: str) -> bool:
        """Whether goto stands before ``target``'s front: a receptacle, or a part of one (its drawer)."""
        return target in self.config.front_targets or target.split()[-1] in self.config.front_targets

    def stand_before(self, ctx: SkillContext, target: str) -> dict:
        """Find the receptacle's front and stand before it (see the module docstring)."""
        cfg = self.config
        looked: list[list[float]] = []
        for look in range(cfg.front_looks + 1):
            xyz, _ = masked_scan(ctx, target, cfg.scan)
            planner = base_planner(ctx, cfg.navigation.planner)
            try:
                faces = face_candidates(xyz, ctx.world_model.obstacles(), ctx.robot.proprioception().base_pose[:2],
                                        cfg.front)
            except ValueError as err:
                return {"found": False, "reason": str(err), "looked_from": looked}
            front = next((f for f in sorted(faces, key=lambda f: -f.handle_points) if f.is_front(cfg.front)), None)
            if front is not None:
                ctx.state.fronts[target] = (front.centre, front.normal)
                pose = self._free_pose_before(ctx, planner, front.centre, front.normal, cfg.front_distances, target)
                if pose is None:
                    return {"found": True, "moved": False, "reason": "no free pose before the front",
                            "normal": list(front.normal), "looked_from": looked}
                return {"found": True, "moved": True, "standoff": list(pose), "centre": list(front.centre),
                        "normal": list(front.normal), "handle_points": front.handle_points, "looked_from": looked}
            if look == cfg.front_looks:
                break
            looks = (look_poses_before(f.centre, f.normal) for f in unseen_open_faces(faces, cfg.front))
            pose = next((p for poses in looks
                         if (p := drive_to_first(ctx, planner, poses, target, cfg.navigation)) is not None), None)
            if pose is None:
                break
            looked.append(list(pose))
        return {"found": False, "reason": "no side in view has a handle and free floor", "looked_from": looked}

    def back_to_open(self, ctx: SkillContext, target: str) -> dict | None:
        """Stand before the front remembered from the visit that opened ``target`` (an open door
        hides the handle the front search looks for); None when no pose there can be reached."""
        centre, normal = ctx.state.fronts[target]
        look_around(ctx, [target])
        planner = base_planner(ctx, self.config.navigation.planner)
        door = ctx.state.doors.get(target)
        poses = open_front_poses(centre, normal, self.config.front_distances, door, self.config.open_door_shifts)
        pose = drive_to_first(ctx, planner, poses, target, self.config.navigation)
        if pose is None:
            return None
        details = {"standoff": list(pose), "front": {"found": True, "remembered": True, "centre": list(centre),
                                                     "normal": list(normal)}}
        if door is not None:
            # What comes next looks inside: at the middle of the opening, at the handle's height.
            # The mapped position is no guide: traced, with the door open it had moved onto the
            # door's end, and a look aimed there saw no shelf.
            inside = np.asarray(centre, dtype=float) - self.config.inside_depth * np.asarray(normal, dtype=float)
            ctx.state.target = target
            ctx.state.target_position = np.array([inside[0], inside[1], float(door.bar[2])])
            details["target_position"] = [float(v) for v in ctx.state.target_position]
        return details

    def _free_pose_before(self, ctx: SkillContext, planner: BasePlanner, centre, normal, distances, target: str):
        """Drive to the first free pose ``distances`` out from a face's ``centre`` along its
        ``normal``, arm toward it; the pose, or None when none is free or none can be driven to."""
        return drive_to_first(ctx, planner, open_front_poses(centre, normal, distances, None, ()), target,
                              self.config.navigation)
