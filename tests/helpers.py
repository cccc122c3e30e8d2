"""Constructing states for tests: tests may reach into the simulator; policies never do."""

import mujoco
import numpy as np

from worlds import World


def place_object(world: World, name: str, position, yaw: float = 0.0) -> None:
    """Put an object's base at ``position`` at rest (a constructed state, not a robot action)."""
    m, d = world.model, world.data
    body = m.body(world.ground_truth().object(name).body).id
    adr = m.jnt_qposadr[m.body_jntadr[body]]
    dof = m.jnt_dofadr[m.body_jntadr[body]]
    d.qpos[adr:adr + 3] = position
    d.qpos[adr + 3:adr + 7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
    d.qvel[dof:dof + 6] = 0
    mujoco.mj_forward(m, d)


def set_articulation(world: World, name: str, value: float) -> None:
    m, d = world.model, world.data
    joint = m.joint(world.ground_truth().articulation(name).joint)
    d.qpos[m.jnt_qposadr[joint.id]] = value
    d.qvel[m.jnt_dofadr[joint.id]] = 0
    mujoco.mj_forward(m, d)


def volume_centre(world: World, volume_name: str, lift: float = 0.0) -> np.ndarray:
    """World position of the bottom-centre of a receptacle's inside (plus ``lift`` metres)."""
    truth = world.ground_truth()
    v = truth.volume(volume_name)
    local = np.array([(v.lo[0] + v.hi[0]) / 2, (v.lo[1] + v.hi[1]) / 2, v.lo[2] + lift])
    pose = truth.body_pose(v.body)
    return pose[:3, :3] @ local + pose[:3, 3]


def free_floor_point(world: World) -> np.ndarray:
    """The middle of a doorway: always clear floor."""
    door = world.apartment.layout.doorways[0]
    return np.array([door.x, door.y_center, 0.0])


def push_joint(world: World, joint_name: str, effort: float, seconds: float) -> None:
    """Apply a generalized force (N or N*m) to a furniture joint for a while, then release it."""
    m, d = world.model, world.data
    dof = m.jnt_dofadr[m.joint(joint_name).id]
    d.qfrc_applied[dof] = effort
    try:
        world.step(duration=seconds)
    finally:
        d.qfrc_applied[dof] = 0.0


def ground_truth_grid(world: World):
    """Occupancy from the apartment's own description (walls and furniture footprints).

    For testing planners and followers apart from perception; skills build their maps from depth.
    """
    from skills.motion.base_planner import GridMap
    from worlds.apartment.generator import GRID_CELL, furniture_occupancy

    b = world.apartment.layout.bounds
    return GridMap(furniture_occupancy(world.apartment, GRID_CELL), (b.x0, b.y0), GRID_CELL)


def place_on_floor_ahead(world: World, placements: dict[str, tuple[float, float]], settle: float = 0.3) -> None:
    """Put objects on the floor at (forward, left) metres in the robot's base frame, then let them settle."""
    x, y, yaw = world.proprioception().base_pose
    c, s = np.cos(yaw), np.sin(yaw)
    for name, (fx, fy) in placements.items():
        place_object(world, name, (x + c * fx - s * fy, y + s * fx + c * fy, 0.002), yaw)
    world.step(duration=settle)


def face_open_floor(world: World) -> None:
    """Stand the robot 0.8 m before the first doorway, facing through it: the 1.4 m ahead is
    kept clear of furniture by the apartment generator, whatever the seed."""
    door = world.apartment.layout.doorways[0]
    world.place_robot(door.x - 0.8, door.y_center, 0.0)


def sponge_seen_from(viewer, yaw=0.3, spacing=0.003):
    """A 10 x 6.6 x 3.8 cm box on a surface at z = 0.9, its top face and the side faces that look
    toward ``viewer`` (x, y) sampled densely: what the head camera sees of a sponge."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    u, v = np.meshgrid(np.arange(-0.05, 0.05, spacing), np.arange(-0.033, 0.033, spacing))
    top = np.column_stack([u.ravel(), v.ravel(), np.full(u.size, 0.038)])
    faces = [top]
    for axis, half, other in ((0, 0.05, 0.033), (1, 0.033, 0.05)):
        for sign in (-1, 1):
            normal = rot[:, axis] * sign
            if normal @ (np.asarray(viewer) - [1.0, 2.0]) <= 0:
                continue
            a, z = np.meshgrid(np.arange(-other, other, spacing), np.arange(0.0, 0.038, spacing))
            face = np.zeros((a.size, 3))
            face[:, axis], face[:, 1 - axis], face[:, 2] = sign * half, a.ravel(), z.ravel()
            faces.append(face)
    local = np.concatenate(faces)
    return np.column_stack([local[:, :2] @ rot.T + [1.0, 2.0], local[:, 2] + 0.9])
