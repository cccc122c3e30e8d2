"""Pictures of a world for people: a labelled top-down map and viewable camera images.

This is a debugging and documentation aid, so it may read ground truth (names
and positions); nothing a policy sees comes from here.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from worlds.sensors import OffscreenRenderer
from worlds.world import World

MAP_PIXELS_PER_METRE = 80


def upright(image: np.ndarray) -> np.ndarray:
    """The head camera is mounted sideways (portrait); turn its image the way a person expects."""
    return np.ascontiguousarray(np.rot90(image, -1))


def colorize_depth(depth: np.ndarray, max_depth: float = 6.0) -> np.ndarray:
    """Depth (m) to RGB: near is yellow, far is dark blue, no return is black."""
    t = np.clip(depth / max_depth, 0.0, 1.0)
    stops = np.array([[253, 231, 37], [53, 183, 121], [49, 104, 142], [68, 1, 84]], dtype=float)
    pos = t * (len(stops) - 1)
    i = np.minimum(pos.astype(int), len(stops) - 2)
    f = (pos - i)[..., None]
    rgb = stops[i] * (1 - f) + stops[i + 1] * f
    rgb[depth <= 0] = 0
    return rgb.astype(np.uint8)


def colorize_segmentation(seg: np.ndarray) -> np.ndarray:
    """Instance ids to distinct colours (0, no instance, is black)."""
    ids = seg.astype(np.uint32)
    h = (ids * np.uint32(2654435761)) & np.uint32(0xFFFFFF)
    rgb = np.stack([(h >> 16) & 255, (h >> 8) & 255, h & 255], axis=-1).astype(np.uint8)
    rgb = (rgb // 2 + 96).astype(np.uint8)
    rgb[ids == 0] = 0
    return rgb


def label_segmentation(world: World, seg: np.ndarray) -> Image.Image:
    """Coloured segmentation with each visible instance's name at its mask centre."""
    image = Image.fromarray(colorize_segmentation(seg))
    draw = ImageDraw.Draw(image)
    labels = world.ground_truth().instance_labels()
    font = ImageFont.load_default()
    for inst in np.unique(seg):
        if inst == 0 or labels[int(inst)][1] in ("floor", "wall"):
            continue
        rows, cols = np.nonzero(seg == inst)
        if len(rows) < 30:
            continue
        draw.text((float(cols.mean()) - 12, float(rows.mean()) - 5), labels[int(inst)][0], fill=(255, 255, 255),
                  font=font)
    return image


def top_down_map(world: World) -> Image.Image:
    """Orthographic render from above with rooms, furniture, objects and the robot labelled."""
    bounds = world.apartment.layout.bounds
    model = world.model
    width = min(model.vis.global_.offwidth, int(bounds.width * MAP_PIXELS_PER_METRE))
    height = min(model.vis.global_.offheight, int(width * bounds.depth / bounds.width))
    scale = width / bounds.width
    renderer = OffscreenRenderer(model, width, height)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = [*bounds.center, 0.0]
    camera.distance = 20.0
    camera.azimuth = 90.0
    camera.elevation = -90.0
    camera.orthographic = 1
    option = mujoco.MjvOption()
    saved_fovy = model.vis.global_.fovy
    model.vis.global_.fovy = bounds.depth
    try:
        rgb, _, _ = renderer.render(world.data, camera, option, segmentation=False)
    finally:
        model.vis.global_.fovy = saved_fovy
        renderer.close()
    image = Image.fromarray(rgb)
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default()

    def px(x: float, y: float) -> tuple[float, float]:
        return ((x - bounds.x0) * scale, (bounds.y1 - y) * scale)

    truth = world.ground_truth()
    for room in world.apartment.layout.rooms:
        x, y = px(room.interior.x0 + 0.15, room.interior.y1 - 0.1)
        draw.text((x, y), room.name.upper(), fill=(140, 20, 20), font=font)
    for f in world.apartment.furniture:
        _tag(draw, px(f.pose.x, f.pose.y), f.name.replace("_", " "), (20, 20, 120), font)
    for name in truth.object_names(role="target") + truth.object_names(role="distractor"):
        p = truth.object_position(name)
        _tag(draw, px(p[0], p[1]), name, (0, 90, 0) if truth.object(name).role == "target" else (90, 90, 90), font,
             dot=True)
    x, y, yaw = world.joint_state().base
    cx, cy = px(x, y)
    hx, hy = px(x + 0.4 * math.cos(yaw), y + 0.4 * math.sin(yaw))
    draw.line([(cx, cy), (hx, hy)], fill=(220, 60, 0), width=3)
    _tag(draw, (cx, cy), "robot", (220, 60, 0), font, dot=True)
    return image


def _tag(draw: ImageDraw.ImageDraw, xy: tuple[float, float], text: str, colour, font, dot: bool = False) -> None:
    x, y = xy
    if dot:
        draw.ellipse([x - 3, y - 3, x + 3, y + 3], fill=colour)
    box = draw.textbbox((x + 4, y - 6), text, font=font)
    draw.rectangle(box, fill=(255, 255, 255))
    draw.text((x + 4, y - 6), text, fill=colour, font=font)


class ChaseCamera:
    """A third-person view that follows the robot from behind and above, for episode videos.

    The default azimuth offset puts the camera behind the robot's right side, where the
    Stretch's arm reaches out.

    It renders with its own offscreen context and reads the robot's base pose from the
    simulation, like a camera operator would; it is a viewing aid, never a robot sensor.
    """

    def __init__(self, world: World, width: int = 640, height: int = 360, distance: float = 3.0,
                 elevation: float = -45.0, azimuth_offset: float = 45.0) -> None:
        self._world = world
        self._renderer = OffscreenRenderer(world.model, width, height)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.distance = distance
        self._camera.elevation = elevation
        self._azimuth_offset = azimuth_offset
        self._option = mujoco.MjvOption()

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB of the robot in its surroundings now."""
        x, y, yaw = self._world.joint_state().base
        self._camera.lookat[:] = [x, y, 0.7]
        self._camera.azimuth = float(np.degrees(yaw)) + self._azimuth_offset
        rgb, _, _ = self._renderer.render(self._world.data, self._camera, self._option, segmentation=False)
        return rgb

    def close(self) -> None:
        self._renderer.close()
