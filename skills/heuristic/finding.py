"""Finding an object again where it is believed to be: the position goto refined or the map holds,
looks toward it (a little lower and higher on retries), and looks from farther out when it is
hidden from where the base stands (under a shelf's next level).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from skills.base import SkillContext, SkillFailure
from skills.base_planning import base_planner
from skills.failures import FailureKind
from skills.looking import look_at
from skills.navigation import NavigationConfig, drive_to
from worlds.observation import Observation

# Where an object hidden from close by is looked for instead (m out from it; `look_from_farther`)
# and how far (m) in front of it the depth at its pixel must be for it to count as hidden.
FARTHER_LOOKS = (0.9, 1.2)
HIDDEN_TOLERANCE = 0.1


def believed_position(ctx: SkillContext, name: str) -> np.ndarray:
    """Where ``name`` is believed to be: the position the last goto refined, if it went there,
    else the mapped instance most likely real; SkillFailure when it was never seen."""
    if ctx.state.target == name and ctx.state.target_position is not None:
        return np.asarray(ctx.state.target_position, dtype=float)
    mapped = ctx.world_model.best_instance(name, np.array(ctx.robot.proprioception().base_pose[:2]))
    if mapped is None:
        raise SkillFailure(FailureKind.NOT_FOUND, f"{name!r} has not been seen; goto it first")
    return mapped.position


# Where find_in_view points the head on successive looks: at the guess, a little lower, higher.
LOOK_HEIGHTS = (0.0, -0.1, 0.1, 0.0)


def find_in_view(ctx: SkillContext, name: str, guess: np.ndarray, radius: float = 0.5, tries: int = 3,
                 needed: int = 1):
    """Look toward ``guess`` (a little lower and higher on retries, at most ``tries`` looks) until
    ``needed`` looks have detected ``name`` within ``radius`` of it; returns the last observation
    and those looks' detections (empty unless ``needed`` looks saw it)."""
    obs = None
    near: list = []
    seen = 0
    for dz in LOOK_HEIGHTS[:tries]:
        obs, detections = look_at(ctx, np.asarray(guess) + np.array([0.0, 0.0, dz]), [name])
        found = [d for d in detections
                 if d.centroid is not None and np.linalg.norm(d.centroid[:2] - np.asarray(guess)[:2]) < radius]
        near += found
        seen += bool(found)
        if seen == needed:
            return obs, near
    return obs, []


def look_from_farther(ctx: SkillContext, name: str, position: np.ndarray, distances: Sequence[float],
                      navigation: NavigationConfig, look: Callable[[], tuple[Observation | None, list]]
                      ) -> tuple[Observation | None, list]:
    """For ``name`` hidden from where the base stands: drive out to each of ``distances`` (m
    from ``position``, on the line from it through the base, the heading kept) in turn and
    ``look()`` there (returns an observation and detections); at the first look that detects
    it, drive back and return that look. (None, []) when none did (the base then stays at the
    last pose it reached). What hides an object on a shelf's lower level from close by, the
    level above, lets the head see under it from farther out."""
    here = ctx.robot.proprioception().base_pose
    away = np.asarray(here[:2], dtype=float) - np.asarray(position[:2], dtype=float)
    if np.linalg.norm(away) < 1e-6:
        return None, []
    away /= np.linalg.norm(away)
    planner = base_planner(ctx, navigation.planner, here)
    for distance in distances:
        pose = (float(position[0] + distance * away[0]), float(position[1] + distance * away[1]), here[2])
        if not planner.valid(*pose):
            continue
        try:
            drive_to(ctx, pose, navigation, [name])
        except SkillFailure as failure:
            if failure.kind != FailureKind.UNREACHABLE:
                raise
            continue
        obs, found = look()
        if found:
            drive_to(ctx, here, navigation, [name])
            return obs, found
    return None, []
