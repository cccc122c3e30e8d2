"""Every object and receptacle in the apartment carries a category name the planner knows."""

from planner.vocabulary import CORE_MOVABLE, all_category_names
from worlds import make
from worlds.apartment.furniture import FURNITURE_KINDS
from worlds.apartment.objects import SEEN_DISTRACTORS, TARGET_OBJECTS, UNSEEN_DISTRACTORS


def test_library_categories_are_in_the_planner_vocabulary():
    names = all_category_names()
    categories = set(TARGET_OBJECTS) | set(SEEN_DISTRACTORS) | set(UNSEEN_DISTRACTORS)
    categories |= {k.category for k in FURNITURE_KINDS.values()}
    assert categories - names == set()


def test_built_apartment_names_its_parts_from_the_vocabulary():
    names = all_category_names()
    with make(seed=9, split="unseen", render_gripper_camera=False) as world:
        apt = world.apartment
        parts = {a.category for f in apt.furniture for a in f.articulations}
        volumes = {v.category for f in apt.furniture for v in f.volumes}
        surfaces = {s.category for f in apt.furniture for s in f.surfaces}
        objects = {o.category for o in apt.objects if o.role != "candy"}
    assert parts == {"top drawer", "bottom drawer", "cabinet", "fridge"}
    assert (parts | volumes | surfaces | objects) - names == set()


def test_task_objects_use_core_names_verbatim():
    core = set(CORE_MOVABLE)
    for name in ("bottle", "cup", "mug", "bowl", "plate", "spoon", "lemon", "apple", "sponge"):
        assert name in core and name in TARGET_OBJECTS
