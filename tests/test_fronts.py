"""The front of a box-like receptacle, found from its points and the map (skills.heuristic.fronts)."""

from types import SimpleNamespace

import numpy as np
import pytest

from skills.heuristic.fronts import FaceCandidate, FrontConfig, face_candidates, receptacle_front, unseen_open_faces
from skills.heuristic.goto_poses import look_poses_before, open_front_poses
from skills.motion.base_planner import GridMap
from skills.motion.standoff import facing_yaw


def _face(rng, n, x=None, y=None, xr=(0, 0), yr=(0, 0), z=(0.1, 1.7)):
    """n points on an axis-aligned vertical rectangle (x fixed or y fixed)."""
    px = np.full(n, x) if x is not None else rng.uniform(*xr, n)
    py = np.full(n, y) if y is not None else rng.uniform(*yr, n)
    return np.column_stack([px, py, rng.uniform(*z, n)])


def _fridge(rng, handle=True):
    """A 0.7 x 0.8 box, front at x = 0 facing +x, side at y = 0.4 visible; a vertical bar 5 cm
    proud of the front near its +y end."""
    parts = [_face(rng, 6000, x=0.0, yr=(-0.4, 0.4)), _face(rng, 4000, y=0.4, xr=(-0.7, 0.0))]
    if handle:
        parts.append(_face(rng, 300, x=0.05, yr=(0.33, 0.35), z=(0.8, 1.1)))
    return np.concatenate(parts)


def _free_grid(blocked_rect=None):
    """Free floor over x, y in [-3, 3) at 5 cm, a wall behind the box (x < -0.72), optionally a
    blocked rectangle (x0, y0, x1, y1)."""
    res, origin = 0.05, (-3.0, -3.0)
    xs = origin[0] + (np.arange(120) + 0.5) * res
    ys = origin[1] + (np.arange(120) + 0.5) * res
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    blocked = X < -0.72
    if blocked_rect is not None:
        x0, y0, x1, y1 = blocked_rect
        blocked |= (x0 < X) & (x1 > X) & (y0 < Y) & (y1 > Y)
    return GridMap(blocked, origin, res)


def test_front_is_the_face_with_the_handle_and_free_floor():
    rng = np.random.default_rng(0)
    front = receptacle_front(_fridge(rng), _free_grid(), viewpoint=(1.2, 1.0))
    assert front is not None
    assert np.allclose(front.normal, (1.0, 0.0), atol=0.02)
    assert front.centre[0] == pytest.approx(0.0, abs=0.01)
    assert front.centre[1] == pytest.approx(0.0, abs=0.02)
    assert front.width == pytest.approx(0.8, abs=0.02)
    assert 250 <= front.handle_points <= 300


def test_no_handle_or_no_free_floor_means_no_front():
    rng = np.random.default_rng(1)
    assert receptacle_front(_fridge(rng, handle=False), _free_grid(), viewpoint=(1.2, 1.0)) is None
    blocked_front = _free_grid(blocked_rect=(0.3, -0.5, 1.0, 0.5))
    assert receptacle_front(_fridge(rng), blocked_front, viewpoint=(1.2, 1.0)) is None


def test_points_at_the_silhouette_are_not_a_handle():
    """Mixed pixels at a face's end carry the mask onto the wall behind it: they stand proud of
    the side face's plane but at its very end, and must not make the side a front."""
    rng = np.random.default_rng(2)
    cloud = np.concatenate([_fridge(rng, handle=False), _face(rng, 200, y=0.45, xr=(-0.705, -0.70))])
    faces = face_candidates(cloud, _free_grid(), viewpoint=(-0.3, 1.5))
    side = next(f for f in faces if np.allclose(f.normal, (0.0, 1.0), atol=0.02))
    assert side.seen and side.handle_points == 0


def test_a_face_seen_edge_on_is_not_judged_but_offered_for_a_look():
    """From beside the box (far off the front's normal) the front is 'unseen': a hidden handle
    cannot rule it out, so it is among the faces to look at, while the wall-backed rear is not."""
    rng = np.random.default_rng(3)
    cloud = np.concatenate([_face(rng, 6000, x=0.0, yr=(-0.4, 0.4)), _face(rng, 4000, y=0.4, xr=(-0.7, 0.0))])
    faces = face_candidates(cloud, _free_grid(), viewpoint=(0.1, 1.5))
    front = next(f for f in faces if np.allclose(f.normal, (1.0, 0.0), atol=0.02))
    assert not front.seen
    looks = unseen_open_faces(faces)
    assert any(np.allclose(f.normal, (1.0, 0.0), atol=0.02) for f in looks)
    assert not any(np.allclose(f.normal, (-1.0, 0.0), atol=0.02) for f in looks)


def test_a_face_with_a_handle_glimpsed_at_an_angle_is_looked_at_before_plainer_freer_ones():
    def face(normal, free, handle):
        return FaceCandidate((0.0, 0.0), normal, 0.7, free, handle, 5000, False)

    plain, glimpsed, few = face((1.0, 0.0), 1.0, 0), face((0.0, 1.0), 0.8, 629), face((-1.0, 0.0), 0.9, 5)
    walled = face((0.0, -1.0), 0.3, 900)
    assert unseen_open_faces([plain, glimpsed, few, walled]) == [glimpsed, plain, few]


def test_look_poses_before_a_face_point_the_arm_at_it_from_within_its_judging_angle():
    centre, normal = (2.0, 1.0), (0.0, 1.0)
    poses = look_poses_before(centre, normal)
    assert poses[0] == pytest.approx((2.0, 2.0, facing_yaw(normal)))
    assert len(poses) == 15
    for x, y, yaw in poses:
        out = np.array([x - centre[0], y - centre[1]])
        assert 0.8 - 1e-9 <= np.linalg.norm(out) <= 1.2 + 1e-9
        assert out @ np.asarray(normal) / np.linalg.norm(out) >= np.cos(0.7) - 1e-9, "judged face-on from there"
        arm = np.array([np.sin(yaw), -np.cos(yaw)])
        assert arm == pytest.approx(-out / np.linalg.norm(out), abs=1e-9), "the arm points at the centre"


def test_the_return_to_an_opened_door_may_stand_off_the_centre_away_from_the_hinge():
    # The fridge of the traced episode: front centre (9.63, 1.41), normal +x, hinge at y = 1.07.
    centre, normal = (9.63, 1.41), (1.0, 0.0)
    door = SimpleNamespace(tangent=np.array([0.0, 1.0]), width=0.68)
    poses = open_front_poses(centre, normal, (0.8, 0.7), door, (0.1, 0.2, 0.3))
    yaw = facing_yaw(normal)
    expected = [(10.43, 1.41, yaw), (10.33, 1.41, yaw), (10.43, 1.51, yaw), (10.33, 1.51, yaw),
                (10.43, 1.61, yaw), (10.33, 1.61, yaw)]
    assert np.array(poses) == pytest.approx(np.array(expected)), "0.3 m: the arm 4 cm from the edge"
    assert np.array(open_front_poses(centre, normal, (0.8, 0.7), None, (0.1, 0.2))) == pytest.approx(
        np.array(poses[:2])), \
        "a front the agent did not open: straight before its centre only"


def test_facing_yaw_points_the_arm_at_the_face():
    """The Stretch's arm is its -y axis: for a face with outward normal n the arm must point
    along -n."""
    for normal in ((1.0, 0.0), (0.0, 1.0), (-0.6, 0.8)):
        yaw = facing_yaw(normal)
        arm = np.array([np.sin(yaw), -np.cos(yaw)])
        assert np.allclose(arm, -np.asarray(normal), atol=1e-9)


def test_too_few_points_is_a_clear_error():
    with pytest.raises(ValueError, match="too few receptacle points"):
        face_candidates(np.zeros((10, 3)) + [0, 0, 1], _free_grid(), viewpoint=(1, 1), config=FrontConfig())
