"""Locating an object for a grasp: its points from a look at where it is believed to be (from
farther out when it is hidden from here), and the scene around it the arm must keep clear of,
with the map's furniture tops near the base that the head camera does not see.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from perception.maps import hidden_at
from perception.pointcloud import deproject, voxelize
from skills.base import SkillContext, SkillFailure
from skills.failures import FailureKind
from skills.heuristic.finding import FARTHER_LOOKS, HIDDEN_TOLERANCE, believed_position, find_in_view, look_from_farther
from skills.heuristic.pick_config import PickConfig
from skills.navigation import NavigationConfig
from worlds.kinematics import JointState

# How near (m) to where the object is believed to be a detection must lie to be taken as it: a
# false detection on the cup 25 cm from the cup of candies, in a look that missed the real one,
# was picked instead.
LOCATE_RADIUS = 0.15


def locate(ctx: SkillContext, name: str):
    """Look at the object's believed position; return (its points, the scene's other points).
    Hidden from here (under a shelf's next level), it is looked for from farther out and the base
    comes back (`look_from_farther`): the points are where they are in the odometry frame."""
    guess = believed_position(ctx, name)
    obs, near = find_in_view(ctx, name, guess, radius=LOCATE_RADIUS)
    if not near and obs is not None and hidden_at(obs.head, guess, HIDDEN_TOLERANCE):
        obs, near = look_from_farther(ctx, name, guess, FARTHER_LOOKS, NavigationConfig(),
                                      lambda: find_in_view(ctx, name, guess, radius=LOCATE_RADIUS))
    if not near:
        raise SkillFailure(FailureKind.NOT_FOUND, f"{name!r} is not visible from here")
    best = min(near, key=lambda d: float(np.linalg.norm(d.centroid - guess)))
    obj = deproject(obs.head, mask=best.mask, max_range=3.0).xyz.astype(float)
    scene = deproject(obs.head, mask=~best.mask, max_range=2.5)
    scene_xyz = voxelize(scene, PickConfig().obstacle_voxel, backend="numpy").xyz.astype(float)
    own = ctx.world_model.occupancy.self_mask(scene_xyz, obs.proprio.joints)
    scene_xyz = scene_xyz[~own]
    return obj, np.concatenate([scene_xyz, mapped_tops(ctx, obj, scene_xyz, obs.proprio.joints)])


# How far (m) around the base the map's furniture tops join the collision cloud: the retracted
# wrist stands 0.3 m out, its gripper and bracket 0.1 m more, and the head camera looking at the
# object leaves that near ring out of view. Farther out the map's tops may be stale (its top is
# the highest point ever seen in a cell: a cup set down 14 cm nearer left its old cells 0.99 m
# high, hidden behind it, and blocked the fingers' way past it). How far (m) from the object's
# points a cell must lie to count (the object's own cells are its top).
MAPPED_TOPS_RADIUS = 0.45
MAPPED_TOPS_CLEAR = 0.05


def mapped_tops(ctx: SkillContext, obj: np.ndarray, scene: np.ndarray, joints: JointState) -> np.ndarray:
    """The occupancy map's furniture tops around the base (`OccupancyMap.top_points`) in the
    cells the current view leaves empty, away from the object, for the arm's collision checks:
    traced, a lift rising with the arm retracted over a kitchen counter's edge, out of the head
    camera's view, met the counter's top with the bracket under the wrist. Where the camera sees
    now, its points are kept instead: a cell's centre stands up to half a cell off an edge (a
    bowl's cells, 2.5 cm wider than its rim, blocked the way past it to a cup behind)."""
    occupancy = ctx.world_model.occupancy
    tops = occupancy.top_points(np.asarray(joints.base[:2]), MAPPED_TOPS_RADIUS)
    if len(tops) == 0:
        return tops
    seen = np.zeros(occupancy.config.shape, dtype=bool)
    ix, iy, inside = occupancy.cells(np.concatenate([scene[:, :2], obj[:, :2]]))
    seen[ix[inside], iy[inside]] = True
    tops = tops[~occupancy.value_at(seen, tops[:, :2])]
    if len(obj) and len(tops):
        gap, _ = cKDTree(obj[:, :2]).query(tops[:, :2])
        tops = tops[gap > MAPPED_TOPS_CLEAR]
    return tops[~occupancy.self_mask(tops, joints)]
