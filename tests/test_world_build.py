"""Every seeded apartment builds, settles without interpenetration, and is reproducible."""

import mujoco
import numpy as np
import pytest

from worlds import make
from worlds.apartment.furniture import FURNITURE_KINDS
from worlds.apartment.objects import SEEN_DISTRACTORS, UNSEEN_DISTRACTORS

SEEDS = range(20)
MAX_PENETRATION = 0.003


@pytest.mark.parametrize("split", ["seen", "unseen"])
def test_twenty_seeds_settle_at_rest_without_interpenetration(split):
    for seed in SEEDS:
        world = make(seed=seed, split=split, render_gripper_camera=False)
        with world:
            world.step(duration=2.0)
            truth = world.ground_truth()
            depths = [world.data.contact[i].dist for i in range(world.data.ncon)]
            assert min(depths, default=0.0) > -MAX_PENETRATION, (seed, split, min(depths))
            moving = [n for n in truth.object_names() if not truth.at_rest(n)]
            assert not moving, (seed, split, moving)
            assert world.collision_steps == 0, (seed, split)


def test_same_seed_same_world_and_seeds_differ():
    a, b, c = (make(seed=s, split="seen", render_gripper_camera=False) for s in (7, 7, 8))
    with a, b, c:
        assert np.array_equal(a.model.qpos0, b.model.qpos0)
        assert np.array_equal(a.data.qpos, b.data.qpos)
        assert a.apartment.furniture == b.apartment.furniture
        assert a.apartment.robot_start == b.apartment.robot_start
        assert a.apartment.furniture != c.apartment.furniture


def test_apartment_has_the_required_rooms_furniture_and_objects():
    with make(seed=3, split="seen", render_gripper_camera=False) as world:
        apt = world.apartment
        assert {r.name for r in apt.layout.rooms} == {"kitchen", "living room", "bedroom"}
        assert len(apt.layout.doorways) == 2
        kinds = {f.name for f in apt.furniture}
        assert set(FURNITURE_KINDS) <= kinds
        categories = {o.category for o in apt.objects}
        for needed in ("bottle", "cup", "mug", "bowl", "basket", "lemon", "apple", "sponge", "plate", "spoon",
                       "cup of candies"):
            assert needed in categories
        assert sum(o.category == "candy" for o in apt.objects) >= 10
        chest = next(f for f in apt.furniture if f.category == "chest of drawers")
        handles = {a.category: a.handle_kind for a in chest.articulations}
        assert handles == {"top drawer": "loop", "bottom drawer": "bar"}
        hinged = {a.category for f in apt.furniture for a in f.articulations if a.kind == "hinge"}
        assert hinged == {"cabinet", "fridge"}


def test_distractor_libraries_are_disjoint_and_split_specific():
    assert len(SEEN_DISTRACTORS) >= 8 and len(UNSEEN_DISTRACTORS) >= 8
    assert not set(SEEN_DISTRACTORS) & set(UNSEEN_DISTRACTORS)
    for split, library, other in (("seen", SEEN_DISTRACTORS, UNSEEN_DISTRACTORS),
                                  ("unseen", UNSEEN_DISTRACTORS, SEEN_DISTRACTORS)):
        for seed in range(3):
            with make(seed=seed, split=split, render_gripper_camera=False) as world:
                distractors = {o.category for o in world.apartment.objects if o.role == "distractor"}
                assert distractors and distractors <= set(library) and not distractors & set(other)


def test_unseen_target_positions_fall_outside_the_training_band():
    """Seen targets sit in the central band of their surface; unseen ones have an axis outside it.

    (An object the person holds sits where the hand is, so it is not counted.)"""
    band = (0.2, 0.8)

    def fractions(world):
        truth = world.ground_truth()
        out = []
        for o in world.apartment.objects:
            if o.role != "target" or o.category in ("lemon",):
                continue
            p = truth.object_position(o.name)
            for s in truth.index.surfaces:
                if s.category == "human":
                    continue
                local = truth.surface_local(p, s)
                margin = o.radius + 0.01
                r = s.rect
                if abs(local[2] - s.z) < 0.05 and r.contains(local[0], local[1]) and r.width > 2 * margin \
                        and r.depth > 2 * margin:
                    out.append(((local[0] - r.x0 - margin) / (r.width - 2 * margin),
                                (local[1] - r.y0 - margin) / (r.depth - 2 * margin)))
                    break
        return out

    eps = 1e-6
    for seed in range(3):
        with make(seed=seed, split="seen", render_gripper_camera=False) as world:
            seen = fractions(world)
        with make(seed=seed, split="unseen", render_gripper_camera=False) as world:
            unseen = fractions(world)
        assert seen and unseen
        assert all(band[0] - eps <= u <= band[1] + eps and band[0] - eps <= v <= band[1] + eps for u, v in seen)
        assert all(not (band[0] < u < band[1]) or not (band[0] < v < band[1]) for u, v in unseen)


def test_every_category_is_named_and_furniture_is_reachable_floor():
    with make(seed=5, split="unseen", render_gripper_camera=False) as world:
        labels = world.ground_truth().instance_labels()
        names = {name for name, _ in labels.values()}
        assert "robot" in names and "floor" in names
        for o in world.apartment.objects:
            assert o.category and o.name in names
        start = world.apartment.robot_start
        assert world.apartment.layout.room_at(start.x, start.y) is not None


def test_model_uses_required_solver_settings():
    with make(seed=0, render_gripper_camera=False) as world:
        opt = world.model.opt
        assert opt.timestep == pytest.approx(0.002)
        assert opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        assert opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


@pytest.mark.parametrize("split,seeds", [("seen", range(0, 6)), ("unseen", range(100, 106))])
def test_hinged_door_pieces_keep_their_working_floor_free(split, seeds):
    """The floor before a fridge or cabinet, widened on the handle side (where the robot pulls the
    door) and the hinge side (where it pushes it shut), holds no other furniture and stays in the
    room: without it a chair beside the handle leaves no standoff for opening the door."""
    from worlds.apartment.generator import _front_zone, generate_apartment
    from worlds.apartment.geometry import footprint_rect

    for seed in seeds:
        apartment = generate_apartment(mujoco.MjSpec(), seed, split)
        rooms = {r.name: r.interior for r in apartment.layout.rooms}
        for piece in apartment.furniture:
            kind = FURNITURE_KINDS.get(piece.name)
            if kind is None or kind.handle_clearance <= 0:
                continue
            zone = _front_zone(piece.pose, piece.size[0], piece.size[1], kind)
            assert zone.width > piece.size[1] + 1.2 or zone.depth > piece.size[1] + 1.2
            assert rooms[piece.room].contains_rect(zone), (seed, piece.name)
            for other in apartment.furniture:
                if other.name != piece.name:
                    rect = footprint_rect(other.pose, other.size[0], other.size[1])
                    assert not rect.overlaps(zone), (split, seed, piece.name, other.name)
