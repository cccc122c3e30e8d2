"""Take the bottle: a side grasp, the gripper level, fingers closing across the bottle's body.

The paper's Stretch task "take bottle": approach with the gripper in the right orientation, grasp,
lift, retract keeping the grasp. A top-down pinch (the heuristic pick) fails where there is no
room above; a side grasp does not need it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.experts.base import ExpertPlan, furniture_rects, wall_rects
from worlds.geometry import rot2, to_base
from worlds.moving_standoff import BASE_CENTRE, BASE_RADIUS
from worlds.planar import rect_distance
from worlds.reach import HORIZONTAL, Reach, keyframes, solve_moving, table
from worlds.world import World

PAD_OFFSET = 0.013


def support_sides(world: World, point: np.ndarray):
    """The furniture under ``point`` and its free sides as (outward normal (world, 2-D), distance
    from the point to that edge), nearest first: the front only for wall-standing furniture."""
    from worlds.apartment.furniture import FURNITURE_KINDS

    best = None
    for f in world.apartment.furniture:
        c, s = math.cos(f.pose.yaw), math.sin(f.pose.yaw)
        dx, dy = point[0] - f.pose.x, point[1] - f.pose.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        d, w = f.size[0] / 2, f.size[1] / 2
        if abs(lx) > d or abs(ly) > w:
            continue
        kind = next((k for k in FURNITURE_KINDS.values() if k.category == f.category), None)
        sides = [((1.0, 0.0), d - lx)]
        if kind is None or kind.placement != "wall":
            sides += [((-1.0, 0.0), d + lx), ((0.0, 1.0), w - ly), ((0.0, -1.0), w + ly)]
        best = (f, [(np.array([c * nx - s * ny, s * nx + c * ny]), float(e))
                    for (nx, ny), e in sorted(sides, key=lambda t: t[1])])
    return best


@dataclass(frozen=True)
class TakeBottle:
    """Take the bottle from the surface it stands on, grasping it from the side.

    Task: the gripper level and pointing across the surface's nearest free edge at the bottle,
    fingers wide open, moves in until the bottle is between the pads, closes, lifts the bottle
    8 cm and retracts the arm 15 cm keeping the grasp.
    Keyframes (4): approach (open, 12 cm back along the arm), grasp (then closed), lifted, retracted.
    Randomization: the standoff (the nearest free side with room for the robot, arm direction +-3
    deg, extension at the grasp), the grasp height
    on the body (8-12 cm above the base) and point (+-5 mm).
    Success: `object_held` (both fingers on the bottle, lifted off every support), after physics
    settles.
    """

    verb: str = "pick_up"
    skill: str = "take_bottle"
    target: str = "bottle"
    holds: str | None = None
    instructions: tuple[str, ...] = ("pick up the bottle", "pick up a bottle from the table", "grab my water bottle")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        truth = world.ground_truth()
        bottle = truth.object_position("bottle")
        found = support_sides(world, bottle)
        if found is None:
            raise RuntimeError("the bottle does not stand on furniture")
        furniture, sides = found
        obstacles = np.concatenate([furniture_rects(world), wall_rects(world)])
        g = table(*HORIZONTAL).pose(Reach(0.0, 0.0, 0.0, *HORIZONTAL))[:3, 3]
        for attempt in range(40):
            normal, edge = sides[min(attempt // 10, len(sides) - 1)]
            if edge > 0.55:
                continue
            alpha = math.atan2(-normal[1], -normal[0]) + float(rng.uniform(-0.05, 0.05))
            heading = alpha + math.pi / 2
            R = rot2(heading)
            arm = float(rng.uniform(max(0.16, edge - 0.13), 0.46))
            xy = bottle[:2] - R @ np.array([g[0], g[1] - arm - PAD_OFFSET])
            centre = xy + R @ np.array(BASE_CENTRE)
            if rect_distance(centre[None], obstacles)[0] >= BASE_RADIUS + 0.02:
                pose = (float(xy[0]), float(xy[1]), float(heading))
                world.place_robot(*pose)
                return {"furniture": furniture.name, "standoff": list(pose)}
        raise RuntimeError(f"no room for the robot at the {furniture.name} within reach of the bottle")

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        truth = world.ground_truth()
        base = world.proprioception().base_pose
        bottle = truth.object_position("bottle")
        R = rot2(base[2])
        direction = R @ np.array([0.0, -1.0])
        grasp = bottle + np.array([*(PAD_OFFSET * direction), float(rng.uniform(0.08, 0.12))])
        grasp[:2] += rng.uniform(-0.005, 0.005, 2)
        d3 = np.array([*direction, 0.0])
        points = np.array([grasp - 0.12 * d3, grasp, grasp + [0.0, 0.0, 0.08], grasp + [0.0, 0.0, 0.08] - 0.15 * d3])
        tb = table(*HORIZONTAL)
        local = to_base(points, base)
        reaches = []
        for p in local:
            found = solve_moving(tb, p, np.array([0.0, -1.0, 0.0]))
            if found is None:
                raise RuntimeError(f"a take keyframe at {np.round(p, 3).tolist()} (base frame) is out of reach")
            reaches.append(found[0])
        approach, hold, lifted, back = reaches
        positions, quats, grip = keyframes([(approach, False), (hold, True), (lifted, True), (back, True)])
        return ExpertPlan(to_base(bottle + [0.0, 0.0, 0.1], base), positions, quats, grip,
                          {"furniture": setup["furniture"]})

    def success(self, world: World) -> bool:
        return S.object_held(world.ground_truth(), "bottle")
