"""place_in(Y) for an open drawer: let the held object go over the drawer's opening.

From where the robot stands before a chest of drawers the head looks down onto an open drawer
at a slant, and the drawer's own front (30 cm tall) hides its floor: traced, the drawer's
mask held its front and the tops of its side walls, and every level `PlaceInSkill` found in
it was a slice of the front (no flat space). The opening is found from what is seen instead:

* the front's plane and direction come from the visit that opened the drawer (goto's front
  search, ``ExecutionState.fronts``: the closed front's centre and outward normal);
* the open front stands where the mask's points reach farthest along that normal, so the
  opening runs from the closed front's plane to the open front's inner face, along the normal,
  and across the front's extent (its points within a few centimetres of its plane);
* the rim is the top of the front.

The object is brought over the opening's middle, ``clearance`` above the rim, lowered to
there, and let go: it drops onto the drawer's floor. The drawer's walls are obstacles to the
arm on the way. Nothing here reads the simulator; the learned skill stays available as
`place_in(top drawer)=slap`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from perception.pointcloud import deproject
from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.heuristic.finding import believed_position, find_in_view
from skills.heuristic.placing import (
    approach_obstacles,
    check_still_held,
    finger_closing,
    held_over,
    let_go,
    sparse_points,
)
from skills.heuristic.reaching import reach_first
from skills.motion.arm import Payload
from worlds.control import GRIPPER_CLOSED


@dataclass(frozen=True)
class DrawerPlaceConfig:
    """Lengths in m. min_opening: least length along the normal of where the object's centre
    may be let go (the opening less ``wall_margin`` at each end and the front's band): 7 cm
    leaves a 10 cm sponge 2.5 cm from each wall (traced: a learned opening pulled the top drawer
    20-22 cm out, and the 12 cm asked before refused a drop the sponge fitted);
    wall_margin: kept from the closed front's plane and from the open front's inner face;
    front_band: points within this of the open front's plane are the front; clearance: gap
    between the object's bottom and the rim when it is let go; approach_height: how far above
    that the object is brought first; rise: how far the open gripper rises after."""

    min_opening: float = 0.07
    wall_margin: float = 0.04
    front_band: float = 0.03
    clearance: float = 0.03
    approach_height: float = 0.1
    rise: float = 0.1

    def __post_init__(self) -> None:
        if min(self.min_opening, self.front_band, self.approach_height, self.rise) <= 0 or self.wall_margin < 0:
            raise ValueError(f"drawer-placing lengths must be positive, got {self}")


@dataclass(frozen=True)
class DrawerOpening:
    """Where to let go over an open drawer (odometry frame): the opening's middle (x, y), the
    rim's height, and how long the opening is along the front's normal."""

    middle: np.ndarray
    rim: float
    length: float


def drawer_opening(points: np.ndarray, front_centre, normal, config: DrawerPlaceConfig | None = None
                   ) -> DrawerOpening:
    """The opening of an open drawer whose masked points (N, 3) are ``points``, given its closed
    front's centre (x, y) and outward normal (see the module docstring); ValueError when the
    drawer is not open far enough to drop into, or no front is seen."""
    config = config or DrawerPlaceConfig()
    n = np.asarray(normal, dtype=float)[:2]
    n = n / np.linalg.norm(n)
    tangent = np.array([-n[1], n[0]])
    rel = np.asarray(points, dtype=float)[:, :2] - np.asarray(front_centre, dtype=float)[:2]
    s, t = rel @ n, rel @ tangent
    if len(points) < 50:
        raise ValueError(f"too few points of the drawer in view ({len(points)})")
    out = float(np.percentile(s, 99))
    front = np.abs(s - out) < config.front_band
    if front.sum() < 30:
        raise ValueError("the drawer's front is not in view")
    near, far = config.wall_margin, out - config.front_band - config.wall_margin
    if far - near < config.min_opening:
        raise ValueError(f"the drawer is open only {100 * out:.0f} cm: no room to drop into")
    lo, hi = np.percentile(t[front], [2, 98])
    middle = np.asarray(front_centre, dtype=float)[:2] + 0.5 * (near + far) * n + 0.5 * (lo + hi) * tangent
    rim = float(np.percentile(np.asarray(points)[front, 2], 99))
    return DrawerOpening(middle, rim, far - near)


def place_in_drawer(ctx: SkillContext, drawer: str, config: DrawerPlaceConfig | None = None) -> dict:
    """Let the held object go over the open ``drawer``'s opening; raises SkillFailure with a
    reason (not found, no room, unreachable) otherwise."""
    config = config or DrawerPlaceConfig()
    if drawer not in ctx.state.fronts:
        raise SkillFailure(FailureKind.NOT_FOUND, f"the {drawer}'s front was never seen (goto it first)")
    centre, normal = ctx.state.fronts[drawer]
    obs, detections = find_in_view(ctx, drawer, believed_position(ctx, drawer), radius=1.0)
    if not detections:
        raise SkillFailure(FailureKind.NOT_FOUND, f"the {drawer} is not visible from here")
    mask = np.logical_or.reduce([d.mask for d in detections])
    points = deproject(obs.head, mask=mask, max_range=3.0).xyz.astype(float)
    scene = deproject(obs.head, mask=~mask, max_range=3.0).xyz.astype(float)
    scene = scene[~ctx.world_model.occupancy.self_mask(scene, ctx.robot.proprioception().joints)]
    try:
        opening = drawer_opening(points, centre, normal, config)
    except ValueError as err:
        raise SkillFailure(FailureKind.NO_ROOM, str(err)) from None
    side = ctx.state.held_side
    goal = np.array([*opening.middle, opening.rim + ctx.state.held_drop + config.clearance])
    _, reached = reach_first(ctx, [goal], side, None if side else finger_closing(ctx))
    check_still_held(ctx, "while moving into position")
    target = replace(reached, gripper=ctx.robot.proprioception().joints.gripper)
    obstacles = np.concatenate([approach_obstacles(ctx, scene, opening.middle), sparse_points(points)])
    above = held_over(target, config.approach_height)
    payload = Payload(ctx.state.held_drop, 0.1 if side else 0.0)
    approach = ctx.arm.move_to(above, obstacles, gripper=GRIPPER_CLOSED, payload=payload)
    if not approach.success:
        raise SkillFailure(FailureKind.UNREACHABLE, approach.reason)
    check_still_held(ctx, "on the way over the drawer")
    ctx.arm.move_to(target, None, gripper=GRIPPER_CLOSED)
    held = let_go(ctx, target, back_out=side, rise=config.rise, retract=True)
    return {"placed": held, "dropped_over": [float(v) for v in goal], "opening_length": opening.length,
            "rim": opening.rim}
