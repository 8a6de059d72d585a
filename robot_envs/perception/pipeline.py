"""The pose pipeline: render, detect the rotated box, read the depth at its centre, back-project, orient.

Paper: Sec. III-A, Fig. 1-2, Eq. (1)-(5).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from robot_envs.perception.camera import Camera, Frame, Roi
from robot_envs.perception.detector import BoxDetection, CupDetector, DarkCupDetector, NotFound
from robot_envs.perception.geometry import (
    CameraIntrinsics,
    FloatArray,
    ToolOffset,
    back_project,
    back_project_checked,
    check_extrinsic,
    cylinder_axis,
    cylinder_centre,
    object_rotation_from_axis,
    object_rotation_in_world,
    point_map,
    ray_direction_checked,
    rot_y,
    rpy_from_matrix,
    silhouette_box_offset_checked,
    surface_to_axis,
    tracking_point,
)
from robot_envs.perception.noise import SensorNoise
from robot_envs.validation import check_field_types


@dataclass(frozen=True)
class CupPose:
    """
    The pipeline's estimate of the cup's pose.

    :param box: the detected rotated box (Fig. 2)
    :param center: ``(C_x, C_y)``: the box centre less the predicted silhouette shift, i.e. the estimated
        projection of the cup's centre, pixels
    :param depth: Z_c, the depth along the optical axis of the cup's surface at the box centre, metres
    :param surface_point: the back-projected surface point A, world frame, metres (Eq. 2)
    :param position: the cup's centre (surface point moved by the radius along the ray), world frame, metres
    :param rotation: ``^w_o R``, the object orientation in the world (Eq. 1, 3)
    :param rpy_deg: (U, V, W), the RPY inverse solution of ``rotation``, degrees
    :param gripper_target: the tracking point D, where the gripper frame must be (Eq. 4, 5)
    :param flange_target: where the last link's frame must be for the gripper to be at D
    :param timings_ms: time spent per stage (render, noise, detect, geometry), milliseconds
    """

    box: BoxDetection
    center: tuple[float, float]
    depth: float
    surface_point: FloatArray
    position: FloatArray
    rotation: FloatArray
    rpy_deg: tuple[float, float, float]
    gripper_target: FloatArray
    flange_target: FloatArray
    timings_ms: dict[str, float] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True

    @property
    def angle_deg(self) -> float:
        return self.box.angle_deg


#: Where the cup's orientation comes from (:attr:`PipelineConfig.orientation`)
Orientation = Literal["image", "depth"]
ORIENTATIONS: tuple[str, ...] = get_args(Orientation)


@dataclass(frozen=True)
class PipelineConfig:
    """
    Parameters of :func:`estimate_pose`.

    :param cup_radius: the cup's radius, metres (the depth ray hits the surface; the centre is this far behind)
    :param cup_half_height: half the cup's height, metres (checks the box's size against the depth)
    :param tool: the gripper and object offsets of Eq. (4)
    :param depth_band: fraction of the box's half length, along the axis through the centre, whose depth
        samples are pooled (median) for Z_c
    :param size_tolerance: largest accepted relative difference between the box's width and the cup's width
        projected at the measured depth (a larger one means an occluded or wrong region)
    :param max_depth: depths beyond this (metres) are the background, not the cup
    :param silhouette_iterations: rounds of the silhouette-shift correction of the centre (0: none)
    :param workspace: ``(low, high)`` corners of the world box the cup's centre can be in, metres; a candidate
        that back-projects outside it is another object of the cup's colour and size (None: anywhere)
    :param depth_edge: Split the detector's regions where the depth jumps by more than this (m) between
        neighbouring pixels (the farther pixel is left out), so that an object of the cup's colour next to it in
        the image but at another depth (the gripper, seen from above) is not taken for part of it; None: off
    :param self_filter: Leave out the pixels where the camera's robot knows itself to be
        (``SelfFilteringCamera.robot_pixels``: the robot's model drawn at its joint state), so that a gripper or a
        link of the cup's colour next to it in the image is not taken for part of it; off by default
    :param orientation: ``"image"``: the paper's Eq. (1), the box's angle in the image (the cup's tilt for a level
        camera that sees it side-on); ``"depth"``: the cup's axis in 3-D from the depth image's surface normals
        (:func:`~robot_envs.perception.geometry.cylinder_axis`), for a camera anywhere, with Eq. (1) where the
        depth cannot tell (too few or too flat normals)
    """

    cup_radius: float = 0.035
    cup_half_height: float = 0.055
    tool: ToolOffset = field(default_factory=ToolOffset)
    depth_band: float = 0.5
    size_tolerance: float = 0.25
    max_depth: float = 4.0
    silhouette_iterations: int = 2
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    orientation: Orientation = "image"
    depth_edge: float | None = None
    self_filter: bool = False

    def __post_init__(self) -> None:
        check_field_types(self)
        if self.depth_edge is not None and not self.depth_edge > 0:
            raise ValueError(f"depth_edge must be > 0 metres or None, got {self.depth_edge}")
        if self.workspace is not None and np.any(np.asarray(self.workspace[0]) > np.asarray(self.workspace[1])):
            raise ValueError(f"workspace must be (low, high) corners with low <= high, got {self.workspace}")
        if not (self.cup_radius > 0 and self.cup_half_height > 0):
            raise ValueError("cup_radius and cup_half_height must be > 0 metres")
        if not (0.0 < self.depth_band <= 1.0):
            raise ValueError(f"depth_band must lie in (0, 1], got {self.depth_band}")
        if not self.size_tolerance > 0:
            raise ValueError(f"size_tolerance must be > 0, got {self.size_tolerance}")


def behind_depth_edges(depth: NDArray[np.floating], jump: float) -> NDArray[np.bool_]:
    """
    The pixels that lie more than ``jump`` (m) behind a 4-neighbour, or have no depth: the far side of every depth
    edge. The nearer object keeps its whole silhouette; objects at different depths come apart.

    :param depth: (h, w) metric depth (non-finite or <= 0: no return)
    :param jump: metres
    """
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.inf)
    behind = ~np.isfinite(z)
    with np.errstate(invalid="ignore"):  # inf - inf: no edge between two pixels without depth
        d = z[:, 1:] - z[:, :-1]
        behind[:, 1:] |= d > jump
        behind[:, :-1] |= -d > jump
        d = z[1:, :] - z[:-1, :]
        behind[1:, :] |= d > jump
        behind[:-1, :] |= -d > jump
    return behind


def workspace_mask(
    depth: NDArray[np.floating],
    roi: Roi,
    intrinsics: CameraIntrinsics,
    camera_to_world: NDArray[np.float64],
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]],
) -> NDArray[np.bool_]:
    """
    The pixels of a depth window whose back-projected point (Eq. 2) lies in the world box ``workspace``.

    :param depth: (h, w) metric depth of the window (non-finite or <= 0: outside)
    :param roi: where the window lies in the full image
    :param intrinsics: the camera intrinsics
    :param camera_to_world: a checked extrinsic matrix
    :param workspace: (low, high) corners, world frame, metres
    """
    valid = np.isfinite(depth) & (depth > 0)
    points = point_map(np.where(valid, depth, 0.0), roi.u0, roi.v0, intrinsics) @ camera_to_world[:3, :3].T
    points += camera_to_world[:3, 3]
    low, high = (np.asarray(c, dtype=np.float64) for c in workspace)
    return valid & np.all((points >= low) & (points <= high), axis=-1)


def depth_at_center(frame: Frame, box: BoxDetection, band: float, max_depth: float) -> float | NotFound:
    """
    Z_c at the box centre: the median depth of the pixels on three lines along the cup's axis through the
    centre (the depth of a cylinder seen side-on is constant along its axis and grows across it).

    :param frame: the rendered frame (its window's offset is taken off the box's coordinates)
    :param box: the detected box
    :param band: fraction of the box's half length sampled on each side of the centre
    :param max_depth: depths at or beyond this count as no return
    """
    length, _ = box.size
    cu, cv = box.center
    axis = box.axis
    normal = np.array([-axis[1], axis[0]])
    n = max(3, int(length * band))
    s = np.linspace(-0.5 * band * length, 0.5 * band * length, n)
    off = np.array([[-1.0], [0.0], [1.0]])  # the three lines, one pixel apart across the axis
    us = np.floor(cu + s * axis[0] + off * normal[0] - frame.roi.u0).astype(int).ravel()
    vs = np.floor(cv + s * axis[1] + off * normal[1] - frame.roi.v0).astype(int).ravel()
    inside = (us >= 0) & (vs >= 0) & (us < frame.depth.shape[1]) & (vs < frame.depth.shape[0])
    z = frame.depth[vs[inside], us[inside]]
    z = z[np.isfinite(z) & (z > 0) & (z < max_depth)]
    if len(z) < max(3, len(us) // 3):
        return NotFound(f"no valid depth at the box centre ({len(z)} of {len(us)} samples valid)")
    return float(np.median(z))


def size_check(box: BoxDetection, depth: float, intrinsics: CameraIntrinsics, config: PipelineConfig) -> str | None:
    """
    None if the box's sides match the cup's width and height projected at ``depth`` (within
    ``config.size_tolerance``); else why not (an occluded cup, or another dark object).
    """
    length_px, width_px = box.size
    scale = intrinsics.fx / (depth + config.cup_radius)
    tol = config.size_tolerance
    expected = 2.0 * config.cup_radius * scale
    if abs(width_px - expected) > tol * expected:
        return f"box width {width_px:.1f} px does not match the cup's {expected:.1f} px at {depth:.3f} m (occluded?)"
    expected = 2.0 * config.cup_half_height * scale
    if abs(length_px - expected) > tol * expected:
        return f"box length {length_px:.1f} px does not match the cup's {expected:.1f} px at {depth:.3f} m (occluded?)"
    return None


def workspace_check(
    box: BoxDetection, depth: float, intrinsics: CameraIntrinsics, camera_to_world: NDArray[np.float64], config: PipelineConfig
) -> str | None:
    """
    None if the box's centre, back-projected at ``depth``, lies in ``config.workspace`` (or there is none); else
    why not (an object of the cup's look elsewhere in view).
    """
    if config.workspace is None:
        return None
    point = back_project(*box.center, depth + config.cup_radius, intrinsics, camera_to_world)
    low, high = (np.asarray(c) for c in config.workspace)
    if np.all(point >= low) and np.all(point <= high):
        return None
    where = ", ".join(f"{v:.3f}" for v in point)
    return f"a cup-like object lies outside the workspace (not the offered cup, at ({where}) m)"


def _ridge_points(frame: Frame, box: BoxDetection, depth: float, intrinsics: CameraIntrinsics, size: float) -> FloatArray:
    # the camera-frame points along the box's middle line: the cylinder's generator facing the camera, a straight
    # line parallel to its axis (the middle 70 % of the length: the ends may show the rim and the inside)
    length, _ = box.size
    s = np.linspace(-0.35 * length, 0.35 * length, max(5, int(0.7 * length)))
    u = box.center[0] + s * box.axis[0] - frame.roi.u0
    v = box.center[1] + s * box.axis[1] - frame.roi.v0
    iu, iv = np.floor(u).astype(int), np.floor(v).astype(int)
    inside = (iu >= 0) & (iv >= 0) & (iu < frame.depth.shape[1]) & (iv < frame.depth.shape[0])
    iu, iv = iu[inside], iv[inside]
    z = frame.depth[iv, iu].astype(np.float64)
    keep = np.isfinite(z) & (z > 0) & (np.abs(z - depth) <= size)
    iu, iv, z = iu[keep], iv[keep], z[keep]
    uc, vc = iu + frame.roi.u0 + 0.5, iv + frame.roi.v0 + 0.5
    return np.column_stack([(uc - intrinsics.cx) * z / intrinsics.fx, (vc - intrinsics.cy) * z / intrinsics.fy, z])


def axis_from_depth(
    frame: Frame,
    box: BoxDetection,
    depth: float,
    intrinsics: CameraIntrinsics,
    camera_to_world: NDArray[np.float64],
    config: PipelineConfig,
) -> FloatArray | None:
    """
    The cup's axis in the world from the depth inside its box. First the line through the back-projected points
    of the box's middle line (the generator of the cylinder facing the camera, parallel to its axis); then the
    direction perpendicular to the surface normals of the pixels within the middle 80 % of the box's sides whose
    depth lies within the cup's size of ``depth``, keeping the normals within 20 degrees of perpendicular to the
    current axis (the rim, the inside and the handle are not the side wall), twice.

    :param frame: the frame (its window's offset is taken off the box's coordinates)
    :param box: the detected box, full-image pixel coordinates
    :param depth: Z_c at the box centre, metres
    :param intrinsics: the camera intrinsics
    :param camera_to_world: a checked extrinsic matrix (Eq. 2)
    :param config: the cup's size
    :return: a unit direction (sign arbitrary), or None when the depth cannot tell
    """
    size = config.cup_half_height + config.cup_radius
    ridge = _ridge_points(frame, box, depth, intrinsics, size)
    if len(ridge) < 5:
        return None
    _, _, vt = np.linalg.svd(ridge - ridge.mean(axis=0), full_matrices=False)
    axis: FloatArray = vt[0]
    window = box_points(frame, box, depth, intrinsics, size, 0.4)
    if window is not None:
        points, valid = window
        for _ in range(2):
            found = cylinder_axis(points, valid, prior=axis, max_cos=math.sin(math.radians(20.0)))
            if found is None:
                break
            axis = found
    return camera_to_world[:3, :3] @ axis


def box_points(
    frame: Frame, box: BoxDetection, depth: float, intrinsics: CameraIntrinsics, size: float, fraction: float = 0.5
) -> tuple[FloatArray, NDArray[np.bool_]] | None:
    """
    The camera-frame points of the window round the box, and which of them lie within ``fraction`` of the box's
    sides of its centre (0.5: the whole box) at a depth within ``size`` of ``depth``; None for a box of 5 pixels or
    fewer a side.

    :param frame: the frame (its window's offset is taken off the box's coordinates)
    :param box: the detected box, full-image pixel coordinates
    :param depth: Z_c at the box centre, metres
    :param intrinsics: the camera intrinsics
    :param size: how far from ``depth`` a point may be (m)
    :param fraction: the part of the box's length and width, each side of its centre, that counts
    """
    corners = box.corners - np.array([frame.roi.u0, frame.roi.v0])
    h, w = frame.depth.shape
    u0, v0 = (max(0, int(np.floor(c))) for c in corners.min(axis=0))
    u1, v1 = min(w, int(np.ceil(corners[:, 0].max())) + 1), min(h, int(np.ceil(corners[:, 1].max())) + 1)
    if u1 - u0 <= 5 or v1 - v0 <= 5:
        return None
    z = frame.depth[v0:v1, u0:u1]
    points = point_map(z, frame.roi.u0 + u0, frame.roi.v0 + v0, intrinsics)
    length, width = box.size
    along, across = box.axis, np.array([-box.axis[1], box.axis[0]])
    # pixel centres relative to the box's centre, full-image pixels
    us = np.arange(u0, u1) + frame.roi.u0 + 0.5 - box.center[0]
    vs = np.arange(v0, v1) + frame.roi.v0 + 0.5 - box.center[1]
    rel = np.stack(np.broadcast_arrays(us[None, :], vs[:, None]), axis=-1)
    inside = (np.abs(rel @ along) <= fraction * length) & (np.abs(rel @ across) <= fraction * width)
    near = np.isfinite(z) & (z > 0) & (np.abs(z - depth) <= size)
    return points, inside & near


def _centre_from_depth(
    frame: Frame,
    box: BoxDetection,
    depth: float,
    intrinsics: CameraIntrinsics,
    t: NDArray[np.float64],
    config: PipelineConfig,
    axis: FloatArray,
    start: FloatArray,
) -> FloatArray:
    # the cylinder's centre fitted to the box's points (geometry.cylinder_centre); the box's estimate where the
    # points cannot tell
    window = box_points(frame, box, depth, intrinsics, config.cup_half_height + config.cup_radius)
    if window is None:
        return start
    points, valid = window
    world = points[valid] @ t[:3, :3].T + t[:3, 3]
    centre = cylinder_centre(world, axis, start, config.cup_radius, config.cup_half_height)
    return start if centre is None else centre


def estimate_pose(
    frame: Frame,
    box: BoxDetection,
    intrinsics: CameraIntrinsics,
    camera_to_world: NDArray[np.float64],
    config: PipelineConfig,
) -> CupPose | NotFound:
    """
    From the box and the depth to the cup's pose: Eq. (2) back-projection, the radius correction, Eq. (1), (3)
    orientation, the RPY inverse solution, Eq. (4), (5) tracking point.

    The box's centre is the centre of the cup's silhouette, which a camera looking down on the cup sees shifted
    towards the end face it sees (by up to a pixel or two); the pipeline predicts that shift from its own
    estimate of the pose (:func:`~robot_envs.perception.geometry.silhouette_box_offset`) and takes it off,
    twice, so that ``center`` estimates the projection of the cup's centre.

    Paper: Sec. III-A, Eq. (1)-(5).

    :param frame: the rendered (possibly noisy) frame
    :param box: the detected box, full-image pixel coordinates
    :param intrinsics: the camera intrinsics
    :param camera_to_world: the extrinsic matrix (Eq. 2)
    :param config: pipeline parameters
    """
    t = check_extrinsic(camera_to_world)
    z = depth_at_center(frame, box, config.depth_band, config.max_depth)
    if isinstance(z, NotFound):
        return z
    rejected = size_check(box, z, intrinsics, config)
    if rejected is not None:
        return NotFound(rejected)
    rotation, found = None, None
    if config.orientation == "depth":  # the axis in 3-D, for a camera that does not see the cup side-on
        found = axis_from_depth(frame, box, z, intrinsics, t, config)
        rotation = None if found is None else object_rotation_from_axis(found, t)
    if rotation is None:
        rotation = object_rotation_in_world(t, box.angle_deg)  # Eq. (1), (3)
    if box.handle_side < 0:
        # Eq. (1)'s P shows the cup's front, its handle (object Z) on the axis's right; on the left, the camera
        # sees the cup's back (it observes from the operator's other side): the same axis, turned half a turn
        rotation = rotation @ rot_y(math.pi)
    axis = rotation[:, 1]
    box_center = np.array(box.center)
    center = box_center
    for _ in range(config.silhouette_iterations + 1):
        # t was checked above: the unchecked forms skip checking it again at every projection
        surface = back_project_checked(center[0], center[1], z, intrinsics, t)  # Eq. (2): point A
        ray = ray_direction_checked(center[0], center[1], intrinsics, t)
        position = surface_to_axis(surface, ray, config.cup_radius, axis)
        if _ == config.silhouette_iterations:
            break
        offset = silhouette_box_offset_checked(position, rotation, config.cup_radius, config.cup_half_height, intrinsics, t)
        center = box_center - offset
    if config.orientation == "depth" and found is not None:
        # seen from above, the ray through the box's centre meets the rim or the inside, not the side wall that
        # the radius correction assumes: the axis's line from the side wall's points, the centre below the rim
        position = _centre_from_depth(frame, box, z, intrinsics, t, config, axis, position)
    gripper, flange = tracking_point(position, rotation, config.tool)  # Eq. (4), (5)
    return CupPose(
        box=box,
        center=(float(center[0]), float(center[1])),
        depth=z,
        surface_point=surface,
        position=position,
        rotation=rotation,
        rpy_deg=rpy_from_matrix(rotation),
        gripper_target=gripper,
        flange_target=flange,
    )


def _where(
    frame: Frame,
    k: CameraIntrinsics,
    pose: NDArray[np.float64],
    config: PipelineConfig,
    detector: CupDetector,
    camera: Camera | None = None,
) -> NDArray[np.bool_] | None:
    # the pixels the depth allows to be the cup's: off the depth edges, not the robot's own, and in the operator's
    # space for a detector that does not know the cup's colour; None: no restriction
    where = None if config.depth_edge is None else ~behind_depth_edges(frame.depth, config.depth_edge)
    if config.self_filter:
        robot_pixels = getattr(camera, "robot_pixels", None)
        if robot_pixels is None:
            raise ValueError("PipelineConfig.self_filter needs a camera with robot_pixels(frame) (SelfFilteringCamera)")
        mine = ~robot_pixels(frame)
        where = mine if where is None else where & mine
    if getattr(detector, "needs_depth", False):
        if config.workspace is None:
            raise ValueError(f"{type(detector).__name__} finds the cup by its depth: PipelineConfig.workspace must be set")
        inside = workspace_mask(frame.depth, frame.roi, k, pose, config.workspace)
        where = inside if where is None else where & inside
    return where


def perceive(
    camera: Camera,
    noise: SensorNoise | None = None,
    rng: np.random.Generator | None = None,
    detector: CupDetector | None = None,
    config: PipelineConfig | None = None,
    use_roi: bool = True,
    full_frame_fallback: bool = True,
) -> CupPose | NotFound:
    """
    Render the camera and run the pipeline. After a detection, the next call renders only a window around it
    (``use_roi``); a window in which the cup is not found is retried on the full frame, and the next call renders
    the full frame too, unless ``full_frame_fallback`` is off.

    The handover scene's :meth:`~robot_envs.scene.CupHandoverScene.perceive` calls this with its own noise model,
    noise generator and cup.

    :param camera: the camera (:class:`~robot_envs.perception.camera.Camera`: its renderer, intrinsics and pose)
    :param noise: the sensor noise model (default: none)
    :param rng: the noise's generator; needed when ``noise`` is enabled
    :param detector: the detector (default: :class:`DarkCupDetector`)
    :param config: pipeline parameters (default: :class:`PipelineConfig`'s, the scene's default cup and the paper's
        tool offsets)
    :param use_roi: render a window around the last detection instead of the full frame
    :param full_frame_fallback: on a miss in the window, retry on the full frame and render the full frame next
        time; off, keep the window (for a caller that knows the cup is hidden there: the gripper in front of it)
    """
    noise = noise if noise is not None else SensorNoise()
    if noise.enabled and rng is None:
        raise ValueError("rng must be a numpy Generator when noise is enabled (it draws the sensor noise), got None")
    detector = detector if detector is not None else DarkCupDetector()
    config = config if config is not None else PipelineConfig()
    renderer = camera.rgbd_renderer
    k = camera.intrinsics
    timings: dict[str, float] = {}
    roi = renderer.roi if use_roi else None
    result: CupPose | NotFound = NotFound("not run")
    pose = camera.camera_to_world()  # one camera pose for every candidate and attempt of this call
    for attempt in (roi, None) if roi is not None and full_frame_fallback else (roi,):
        t0 = time.perf_counter()
        frame = renderer.render(attempt)
        t1 = time.perf_counter()
        # no generator only with the noise off (checked above), when the frame passes unchanged
        rgb, depth = (frame.rgb, frame.depth) if rng is None else noise.apply(frame.rgb, frame.depth, rng)
        frame = Frame(rgb=rgb, depth=depth, roi=frame.roi)
        t2 = time.perf_counter()

        def accept(candidate: BoxDetection, frame: Frame = frame) -> str | None:
            z = depth_at_center(frame, candidate, config.depth_band, config.max_depth)
            if isinstance(z, NotFound):
                return z.reason
            return size_check(candidate, z, k, config) or workspace_check(candidate, z, k, pose, config)

        offset = (frame.roi.u0, frame.roi.v0)
        where = _where(frame, k, pose, config, detector, camera)
        if where is None:
            box = detector.detect(frame.rgb, offset=offset, accept=accept)
        else:
            box = detector.detect(frame.rgb, offset=offset, accept=accept, where=where)
        t3 = time.perf_counter()
        for key, dt in (("render", t1 - t0), ("noise", t2 - t1), ("detect", t3 - t2)):
            timings[key] = timings.get(key, 0.0) + 1e3 * dt
        if isinstance(box, NotFound):
            result = box
            continue
        result = estimate_pose(frame, box, k, pose, config)
        timings["geometry"] = timings.get("geometry", 0.0) + 1e3 * (time.perf_counter() - t3)
        if isinstance(result, CupPose):
            break
    if isinstance(result, CupPose):
        length, _ = result.box.size
        renderer.roi = Roi.around(result.center, 1.1 * length + 16, k) if use_roi else None
        return CupPose(**{**result.__dict__, "timings_ms": timings})
    if full_frame_fallback or roi is None:
        renderer.invalidate_roi()
    return result
