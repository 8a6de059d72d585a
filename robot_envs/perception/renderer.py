"""On-demand RGB-D rendering of the fixed camera, full frame or a region of interest.

MuJoCo renders with OpenGL (Mesa EGL on the CPU on a machine without a GPU), where the time goes into
rasterising pixels and reading them back. Three things make it cheaper without changing what the camera sees
of the cup: switching off shadows, reflections, the skybox and multisample anti-aliasing (a binary-edged
silhouette is what the detector wants anyway), and rendering only a region of interest: the camera's frustum
is narrowed to a window around the last detection, so the renderer draws and reads back only that window, at
the full image's pixel scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from robot_envs.perception.camera import Frame, Roi
from robot_envs.perception.geometry import CameraIntrinsics
from robot_envs.validation import check_field_types


@dataclass(frozen=True)
class RenderQuality:
    """
    What the renderer draws.

    :param shadows: cast shadows (off: faster, and no dark shadow next to a black cup)
    :param reflections: mirror reflections of the floor and table
    :param skybox: draw the skybox
    :param msaa_samples: multisample anti-aliasing samples of the offscreen buffer (0: off)
    :param cylinder_slices: sides of the prisms MuJoCo draws cylinders with (its default 28 makes the cup's
        silhouette a polygon that changes as the cup turns about its axis)
    :param cull: skip the geoms whose bounding sphere lies wholly outside the rendered window's frustum. The
        image is the same pixel for pixel (a geom outside the frustum draws nothing, with shadows and reflections
        off); on the CPU most of a window's render time goes into the arm's 170k-triangle meshes, which are out
        of the window until the gripper reaches the cup. Ignored while shadows or reflections are on, where a
        geom out of view can still darken or mirror into it
    """

    shadows: bool = False
    reflections: bool = False
    skybox: bool = False
    msaa_samples: int = 0
    cylinder_slices: int = 96
    cull: bool = True

    def __post_init__(self) -> None:
        check_field_types(self)
        if self.msaa_samples not in (0, 2, 4, 8, 16):
            raise ValueError(f"msaa_samples must be one of 0, 2, 4, 8, 16, got {self.msaa_samples}")


def metric_depth(buffer: NDArray[np.float32], extent: float, znear: float, zfar: float) -> NDArray[np.float32]:
    """
    MuJoCo's normalised depth buffer (0..1, non-linear) to metric depth along the optical axis, metres.

    As robosuite's ``camera_utils.get_real_depth_map``: ``near / (1 - d (1 - near / far))`` with ``near`` and
    ``far`` the model's ``vis.map.znear`` and ``zfar`` times its extent.
    """
    near = znear * extent
    far = zfar * extent
    return (near / (1.0 - buffer * (1.0 - near / far))).astype(np.float32, copy=False)


#: Slack of the frustum test, metres: a sphere this close to a side plane is kept
CULL_MARGIN = 0.005


def cull_outside(scn: Any, win: Roi, k: CameraIntrinsics) -> int:
    """
    Hide (type ``mjGEOM_NONE``, until the next ``mjv_updateScene``) the model geoms of ``scn`` whose bounding
    sphere lies wholly outside the frustum of window ``win``, seen from the scene's camera as ``mjr_render`` draws
    it (the mean of its two eyes). Planes (no bounding radius) and decorations are kept.

    :param scn: the scene, after ``mjv_updateScene``
    :param win: the window rendered, pixels of the full image
    :param k: the full image's intrinsics
    :return: the number of geoms hidden
    """
    n = scn.ngeom
    if n == 0:
        return 0
    geoms = [scn.geoms[i] for i in range(n)]
    candidates = [g for g in geoms if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.modelrbound > 0.0]
    if not candidates:
        return 0
    pos = np.array([g.pos for g in candidates])
    radius = np.array([g.modelrbound for g in candidates]) + CULL_MARGIN
    cam = mujoco.mjv_averageCamera(scn.camera[0], scn.camera[1])  # the eyes sit ipd apart; mono draws their mean
    forward, up = np.asarray(cam.forward, dtype=np.float64), np.asarray(cam.up, dtype=np.float64)
    rel: NDArray[np.float64] = pos - np.asarray(cam.pos, dtype=np.float64)
    x, y, z = rel @ np.cross(forward, up), rel @ up, rel @ forward
    near = float(cam.frustum_near)
    # the window's side planes through the camera centre, as slopes x/z and y/z (y up: rows count downward)
    left, right = (win.u0 - k.cx) / k.fx, (win.u0 + win.width - k.cx) / k.fx
    top, bottom = (k.cy - win.v0) / k.fy, (k.cy - win.v0 - win.height) / k.fy
    outside = (
        (z < near - radius)
        | ((x - left * z) / np.hypot(1.0, left) < -radius)
        | ((right * z - x) / np.hypot(1.0, right) < -radius)
        | ((top * z - y) / np.hypot(1.0, top) < -radius)
        | ((y - bottom * z) / np.hypot(1.0, bottom) < -radius)
    )
    for g, out in zip(candidates, outside, strict=True):
        if out:
            g.type = mujoco.mjtGeom.mjGEOM_NONE
    return int(outside.sum())


def hide_all_but(scn: Any, keep: frozenset[int]) -> int:
    """
    Hide (type ``mjGEOM_NONE``, until the next ``mjv_updateScene``) every geom of ``scn`` but the model geoms whose
    ids are in ``keep``, decorations included.

    :param scn: the scene, after ``mjv_updateScene``
    :param keep: model geom ids to keep
    :return: the number of geoms hidden
    """
    hidden = 0
    for i in range(scn.ngeom):
        g = scn.geoms[i]
        if not (g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid in keep):
            g.type = mujoco.mjtGeom.mjGEOM_NONE
            hidden += 1
    return hidden


class RgbdRenderer:
    """
    Renders one fixed camera of a robosuite ``MjSim`` through its offscreen render context.

    :param sim: the robosuite simulation (its offscreen context must exist: ``has_offscreen_renderer=True``)
    :param camera_name: the camera
    :param intrinsics: the full image's intrinsics (its size is the render size)
    :param quality: what to draw
    """

    def __init__(self, sim: Any, camera_name: str, intrinsics: CameraIntrinsics, quality: RenderQuality) -> None:
        self.sim = sim
        self.intrinsics = intrinsics
        self.quality = quality
        m = sim.model._model
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
        if self.camera_id < 0:
            raise ValueError(f"no camera named {camera_name!r} in the model")
        self.roi: Roi | None = None  # the window to render next; None: the full frame

    def invalidate_roi(self) -> None:
        """Render the full frame next time (after a reset, or when the cup was lost)."""
        self.roi = None

    def _context(self) -> Any:
        ctx = self.sim._render_context_offscreen
        if ctx is None:
            raise RuntimeError("the simulation has no offscreen render context (has_offscreen_renderer=False)")
        w, h = self.intrinsics.width, self.intrinsics.height
        # another scene's context may be the current one (several scenes in one process): make ours current
        ctx.gl_ctx.make_current()
        if ctx.con.offWidth < w or ctx.con.offHeight < h:
            ctx.update_offscreen_size(max(w, ctx.con.offWidth), max(h, ctx.con.offHeight))
        return ctx

    def render(self, roi: Roi | None = None) -> Frame:
        """
        Render the full frame, or only ``roi`` (at the full image's pixel scale).

        :param roi: the window to render; None: the full image
        """
        win = roi if roi is not None else Roi(0, 0, self.intrinsics.width, self.intrinsics.height)
        rgb, depth = self._draw(win, None)
        return Frame(rgb=rgb, depth=depth, roi=win)

    def render_depth_of(self, geoms: frozenset[int], roi: Roi) -> NDArray[np.float32]:
        """
        The depth image of the model geoms ``geoms`` alone, every other geom hidden: what a robot's self-filter
        draws from its own model at its joint state, to compare with the measured depth.

        :param geoms: model geom ids to draw
        :param roi: the window to render (pixels of the full image)
        :return: metric depth (m) where one of ``geoms`` is drawn, ``inf`` elsewhere
        """
        _, depth = self._draw(roi, geoms)
        far = float(self.sim.model._model.vis.map.zfar * self.sim.model._model.stat.extent)
        return np.where(depth < 0.999 * far, depth, np.inf).astype(np.float32)

    def _draw(self, win: Roi, only: frozenset[int] | None) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        # one pass through the offscreen context: the RGB and metric depth of window ``win``; with ``only``, the
        # model geoms of those ids alone
        ctx = self._context()
        k = self.intrinsics
        m, d = self.sim.model._model, self.sim.data._data
        ctx.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        ctx.cam.fixedcamid = self.camera_id
        mujoco.mjv_updateScene(m, d, ctx.vopt, ctx.pert, ctx.cam, mujoco.mjtCatBit.mjCAT_ALL, ctx.scn)
        flags = ctx.scn.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.quality.shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self.quality.reflections)
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = int(self.quality.skybox)
        # the frustum at the near plane from the intrinsics, narrowed to the window: pixel u maps to
        # x = (u - cx) near / fx. mjv_updateScene does not reset frustum_center and frustum_width, so they are
        # set for every render and put back afterwards for other users of the context (robosuite's sim.render)
        saved = [(cam.frustum_center, cam.frustum_width, cam.frustum_top, cam.frustum_bottom) for cam in ctx.scn.camera]
        for cam in ctx.scn.camera:
            near = cam.frustum_near
            left = (win.u0 - k.cx) * near / k.fx
            right = (win.u0 + win.width - k.cx) * near / k.fx
            cam.frustum_center = 0.5 * (left + right)
            cam.frustum_width = 0.5 * (right - left)
            cam.frustum_top = (k.cy - win.v0) * near / k.fy
            cam.frustum_bottom = (k.cy - win.v0 - win.height) * near / k.fy
        if only is not None:
            hide_all_but(ctx.scn, only)
        if self.quality.cull and not (self.quality.shadows or self.quality.reflections):
            cull_outside(ctx.scn, win, k)
        viewport = mujoco.MjrRect(0, 0, win.width, win.height)
        mujoco.mjr_render(viewport, ctx.scn, ctx.con)
        for cam, (center, width, top, bottom) in zip(ctx.scn.camera, saved, strict=True):
            cam.frustum_center, cam.frustum_width, cam.frustum_top, cam.frustum_bottom = center, width, top, bottom
        rgb = np.empty((win.height, win.width, 3), dtype=np.uint8)
        buf = np.empty((win.height, win.width), dtype=np.float32)
        mujoco.mjr_readPixels(rgb, buf, viewport, ctx.con)
        # OpenGL's rows start at the bottom
        depth = metric_depth(buf[::-1], m.stat.extent, m.vis.map.znear, m.vis.map.zfar)
        return rgb[::-1].copy(), depth
