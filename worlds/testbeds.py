"""Small constructed scenes for checking the robot itself (grasps, controllers), registered by name.

A test bench is a `Scene` like the apartment: `World(config, scene=tabletop(...))`
runs it with the same controllers, sensors and success checks.
"""

from __future__ import annotations

from collections.abc import Callable

from worlds.apartment.furniture import FURNITURE_KINDS
from worlds.apartment.generator import ApartmentInfo, add_floor_walls_lights
from worlds.apartment.geometry import Pose2D, Rect
from worlds.apartment.layout import Layout, Room, Wall
from worlds.apartment.objects import SEEN_DISTRACTORS, TARGET_OBJECTS, UNSEEN_DISTRACTORS
from worlds.apartment.parts import FurnitureInfo, ObjectInfo, Volume
from worlds.geometry import yaw_to_quat
from worlds.scene import Scene, compile_scene, robot_spec
from worlds.stretch import StretchConfig

TABLE_SIZE = (0.5, 0.8, 0.5)


def tabletop(object_category: str, object_xy: tuple[float, float], robot: StretchConfig | None = None) -> Scene:
    """The robot at the origin facing +x, a 0.5 m high table on its arm side (-y), one object on it.

    ``object_xy`` is the object's position in the world (the table spans x -0.4..0.4, y -0.95..-0.45).
    """
    kinds = {**TARGET_OBJECTS, **SEEN_DISTRACTORS, **UNSEEN_DISTRACTORS}
    if object_category not in kinds:
        raise KeyError(f"unknown object {object_category!r}; accepted: {', '.join(sorted(kinds))}")
    spec = robot_spec(robot)
    room = Rect(-2.0, -2.0, 2.0, 2.0)
    layout = Layout((Room("lab", room),), (), tuple(Wall(r) for r in (
        Rect(-2.05, -2.05, 2.05, -2.0), Rect(-2.05, 2.0, 2.05, 2.05), Rect(-2.05, -2.0, -2.0, 2.0),
        Rect(2.0, -2.0, 2.05, 2.0))), Rect(-2.05, -2.05, 2.05, 2.05))
    walls = add_floor_walls_lights(spec, layout)
    kind = FURNITURE_KINDS["dining_table"]
    pose = Pose2D(0.0, -0.7, -1.5707963267948966)
    body = spec.worldbody.add_body()
    body.name = "table"
    body.pos = [pose.x, pose.y, 0.0]
    body.quat = yaw_to_quat(pose.yaw)
    built = kind.build(body, "table", TABLE_SIZE)
    table = FurnitureInfo("table", "table", "lab", pose, TABLE_SIZE, "table", built.surfaces)
    obj_kind = kinds[object_category]
    obj_body = spec.worldbody.add_body()
    obj_body.name = object_category
    obj_body.pos = [object_xy[0], object_xy[1], TABLE_SIZE[2] + 0.002]
    obj_body.add_freejoint().name = f"{object_category}/free"
    shape = obj_kind.build(obj_body, object_category)
    volume = Volume(object_category, object_category, object_category, *shape.inside) if shape.inside else None
    obj = ObjectInfo(object_category, object_category, object_category, "target", shape.radius, shape.height,
                     shape.mass, volume)
    apartment = ApartmentInfo(0, "seen", layout, (table,), (obj,), Pose2D(0.0, 0.0, 0.0), "floor", walls)
    return compile_scene(spec, apartment)


TESTBEDS: dict[str, Callable[..., Scene]] = {"tabletop": tabletop}
