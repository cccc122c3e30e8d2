"""place_in uses a receptacle's inner levels, never its top."""

import numpy as np

from skills.heuristic.place import PlaceInSkill, PlaceOnSkill


def _plane(x, y, z, step=0.01):
    xs, ys = np.meshgrid(np.arange(*x, step), np.arange(*y, step), indexing="ij")
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])


def _cabinet(with_floor: bool = True) -> np.ndarray:
    """A 0.4 x 0.6 m cabinet seen through its open door: its top at 0.86 m, its inner floor at
    0.45 m, and the open door standing beside it (x < 0)."""
    parts = [_plane((0.0, 0.4), (0.0, 0.6), 0.86)]
    if with_floor:
        parts.append(_plane((0.02, 0.38), (0.02, 0.58), 0.45))
    zs, ys = np.meshgrid(np.arange(0.05, 0.86, 0.01), np.arange(-0.6, 0.0, 0.01), indexing="ij")
    parts.append(np.column_stack([np.full(zs.size, -0.3), ys.ravel(), zs.ravel()]))  # the door, open
    return np.concatenate(parts)


def test_place_in_takes_the_inner_floor_and_place_on_the_top():
    points = _cabinet()
    on = PlaceOnSkill()._level_spots(points, points)
    inside = PlaceInSkill()._level_spots(points, points)
    assert on is not None and abs(on[1] - 0.86) < 0.01, "on the cabinet: its top"
    assert inside is not None and abs(inside[1] - 0.45) < 0.01, "in the cabinet: its floor"
    spots = inside[0]
    assert np.all((spots[:, 0] > 0.0) & (spots[:, 0] < 0.4) & (spots[:, 1] > 0.0) & (spots[:, 1] < 0.6))


def test_with_no_inner_level_in_view_there_is_no_spot_inside():
    points = _cabinet(with_floor=False)
    assert PlaceOnSkill()._level_spots(points, points) is not None
    assert PlaceInSkill()._level_spots(points, points) is None, "the top is not inside, the door beside it no roof"
