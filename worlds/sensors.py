"""Rendering the robot's RGB-D cameras: colour, metric depth and instance segmentation.

Two render passes per frame: one whose colour and depth buffers are read
together (RGB and depth from the same rasterization), and one in
segmentation mode. Shadows and multisampling are off: on the CPU rasterizer
(Mesa llvmpipe under EGL) they were most of the cost, and multisampling would
blend instance ids at object borders.
"""

from __future__ import annotations

import contextlib
import os

import mujoco
import numpy as np

from worlds.stretch import CameraSpec

ROBOT_VISUAL_GROUP = 2


def _gl_context(width: int, height: int):
    """A headless OpenGL context: EGL unless MUJOCO_GL names another backend.

    Imported explicitly, so rendering works even when mujoco was imported (and picked its
    display-bound default) before this package set MUJOCO_GL.
    """
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        GLContext = mujoco.GLContext  # noqa: N806
    return GLContext(width, height)


class OffscreenRenderer:
    """An OpenGL context, a MuJoCo scene and buffers for one image size."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, max_geoms: int = 4000) -> None:
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(f"{width}x{height} exceeds the model's offscreen buffer "
                             f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}")
        self.model = model
        self.width, self.height = width, height
        self._closed = True
        self._gl = _gl_context(width, height)
        self._gl.make_current()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=max_geoms)
        self._perturb = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.zeros((height, width, 3), dtype=np.uint8)
        self._depth = np.zeros((height, width), dtype=np.float32)
        extent = model.stat.extent
        self._near = model.vis.map.znear * extent
        self._far = model.vis.map.zfar * extent
        self._closed = False

    def render(self, data: mujoco.MjData, camera: mujoco.MjvCamera, option: mujoco.MjvOption,
               segmentation: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """RGB, metric depth (0 = nothing within range) and, if asked, (objid, objtype) per pixel."""
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, data, option, self._perturb, camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._context)
        rgb = np.flipud(self._rgb).copy()
        z = np.flipud(self._depth)
        depth = (self._near / (1.0 - z * (1.0 - self._near / self._far))).astype(np.float32)
        depth[z >= 1.0] = 0.0
        seg = self._render_segmentation() if segmentation else None
        return rgb, depth, seg

    def _render_segmentation(self) -> np.ndarray:
        scene = self._scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        mujoco.mjr_render(self._rect, scene, self._context)
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._context)
        image = np.flipud(self._rgb).astype(np.int64)
        seg_code = image[..., 0] + (image[..., 1] << 8) + (image[..., 2] << 16)
        table = np.full((scene.ngeom + 1, 2), -1, dtype=np.int64)
        for i in range(scene.ngeom):
            g = scene.geoms[i]
            if g.segid != -1:
                table[g.segid + 1] = (g.objid, g.objtype)
        seg_code = np.where(seg_code > scene.ngeom, 0, seg_code)
        return table[seg_code]

    def close(self) -> None:
        """Free the GL resources with this renderer's own context current. Another context being
        current would make MuJoCo delete that context's buffers (GL names are per context), which
        is how an unclosed renderer collected by the garbage collector blanked other cameras."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        self._gl.make_current()
        self._context.free()
        self._gl.free()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown: the GL library may already be gone
            self.close()


class CameraRenderer:
    """Renders one of the model's cameras: RGB, depth and instance ids (robot and scene geoms only)."""

    def __init__(self, model: mujoco.MjModel, camera: str, spec: CameraSpec,
                 geom_instance: np.ndarray) -> None:
        self.camera = camera
        self.spec = spec
        self._renderer = OffscreenRenderer(model, spec.width, spec.height)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self._camera.fixedcamid < 0:
            raise ValueError(f"model has no camera {camera!r}")
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        self._option.geomgroup[0] = 1
        self._option.geomgroup[ROBOT_VISUAL_GROUP] = 1
        self._option.sitegroup[:] = 0
        # Geom id -> instance id, shifted by one so that "no geom" (-1) maps to instance 0.
        self._instance_of = np.concatenate([[0], geom_instance]).astype(np.int32)

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (uint8), depth (float32 m, 0 = no hit) and instance segmentation (int32)."""
        rgb, depth, seg = self._renderer.render(data, self._camera, self._option, segmentation=True)
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        return rgb, depth, self._instance_of[geom + 1]

    def close(self) -> None:
        self._renderer.close()
