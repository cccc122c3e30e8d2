"""Planning the base's moves on the robot's own map, with what it carries: the held object is part
of the footprint, checked against the obstacles that reach its height.
"""

from __future__ import annotations

import math

import numpy as np

from skills.base import SkillContext
from skills.motion.base_planner import BasePlanner, Footprint, GridMap, PlannerConfig

# Slack (m) added to a held object's measured radius, and the height below its bottom down to which
# furniture counts as in its way, when the base plans with it.
PAYLOAD_SLACK = 0.02
PAYLOAD_CLEARANCE = 0.03


def grasp_in_base(ctx: SkillContext, joints) -> np.ndarray:
    """The grasp centre at ``joints`` in the base frame (m)."""
    grasp = ctx.ik.forward(joints)[:3, 3]
    x, y, yaw = joints.base
    dx, dy = grasp[0] - x, grasp[1] - y
    return np.array([math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy, grasp[2]])


def carried_footprint(ctx: SkillContext) -> tuple[Footprint, float]:
    """The robot's footprint with the held object (if any) as its payload, where the arm holds it
    now, and the height (m) of the object's bottom less ``PAYLOAD_CLEARANCE`` (-inf when nothing
    is held). Held beside the base, an object sweeps a circle much wider than the base when it
    turns: this is what drove a bottle into a fridge's side before the planners knew of it."""
    if ctx.state.held is None:
        return Footprint(), -math.inf
    local = grasp_in_base(ctx, ctx.robot.proprioception().joints)
    payload = (float(local[0]), float(local[1]), ctx.state.held_radius + PAYLOAD_SLACK)
    return Footprint(payload=payload), float(local[2] - ctx.state.held_drop - PAYLOAD_CLEARANCE)


def base_planner(ctx: SkillContext, config: PlannerConfig, here: tuple[float, float, float] | None = None
                 ) -> BasePlanner:
    """A planner on the robot's map around ``here`` (default: where the base stands). While an
    object is held it is part of the footprint, checked against the obstacles that reach its
    height: it passes over a table, not into a fridge or a wall (`carried_footprint`). The cells
    around the object where it hangs now are free on that map: it is there, so nothing else is
    (what the map holds there is the object itself, seen before it was taken)."""
    here = here or ctx.robot.proprioception().base_pose
    grid = ctx.world_model.grid(here)
    footprint, bottom = carried_footprint(ctx)
    if footprint.payload is None:
        return BasePlanner(grid, config=config)
    payload_grid = ctx.world_model.grid(here, above=bottom)
    now = footprint.points(*ctx.robot.proprioception().base_pose, footprint.payload_outline)[0]
    clear = footprint.payload[2] + config.margin + payload_grid.resolution
    payload_grid.blocked[cells_within(payload_grid, now, clear)] = False
    return BasePlanner(grid, footprint, config, payload_grid=payload_grid)


def cells_within(grid: GridMap, centre: np.ndarray, radius: float) -> np.ndarray:
    """Mask of the grid cells whose centres lie within ``radius`` of ``centre``."""
    nx, ny = grid.blocked.shape
    xs = grid.origin[0] + (np.arange(nx) + 0.5) * grid.resolution
    ys = grid.origin[1] + (np.arange(ny) + 0.5) * grid.resolution
    return (xs[:, None] - centre[0]) ** 2 + (ys[None, :] - centre[1]) ** 2 <= radius ** 2
