"""Camera geometry of the pose pipeline: projection, back-projection, orientation, tracking point.

Paper: Sec. III-A, Fig. 1-2, Eq. (1)-(5).

Frames (all right-handed, metres):

- world {Ow}: robosuite's world frame (z up, the table top at z = 0.8 m by default);
- camera {Oc}: the OpenCV convention, x to the image's right, y down the image, z along the optical axis;
  this is robosuite's ``get_camera_extrinsic_matrix`` frame (MuJoCo's camera frame with y and z flipped);
- object {Oo}: origin at the cup's geometric centre, Y along the cup's long side (its axis) upwards, Z the
  normal of the front surface pointing away from the robot, X = Y x Z (Fig. 1);
- gripper {Os}: same axes as the last link (flange) frame, its origin ``flange_to_gripper`` along the
  flange's Z (276 mm in the paper).

Pixel coordinates are continuous: pixel column ``i`` spans ``[i, i + 1)``, so its centre is ``i + 0.5``;
``(u, v)`` = (column, row) with the row counted from the image's top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Eq. (1): the object frame of an upright cup facing away from the camera's right, in camera axes.
#: Columns are the object's X, Y, Z in the camera frame: X along the optical axis, Y up the image, Z to the right.
UPRIGHT_OBJECT_IN_CAMERA: FloatArray = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class CameraIntrinsics:
    """
    Pinhole intrinsics of an undistorted camera (the MuJoCo camera has no lens distortion).

    :param fx: focal length along the image x axis, in pixels
    :param fy: focal length along the image y axis, in pixels
    :param cx: principal point column, in continuous pixel coordinates
    :param cy: principal point row, in continuous pixel coordinates
    :param width: image width in pixels
    :param height: image height in pixels
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        if not (self.width > 0 and self.height > 0):
            raise ValueError(f"image size must be positive, got width={self.width}, height={self.height}")
        if not (math.isfinite(self.fx) and math.isfinite(self.fy) and self.fx > 0 and self.fy > 0):
            raise ValueError(f"focal lengths must be finite and positive, got fx={self.fx}, fy={self.fy}")
        if not (math.isfinite(self.cx) and math.isfinite(self.cy)):
            raise ValueError(f"principal point must be finite, got cx={self.cx}, cy={self.cy}")

    @classmethod
    def from_fovy(cls, fovy_deg: float, width: int, height: int) -> CameraIntrinsics:
        """
        Intrinsics of a MuJoCo camera: square pixels, vertical field of view ``fovy_deg``, principal point at
        the image centre (as robosuite's ``camera_utils.get_camera_intrinsic_matrix``).

        :param fovy_deg: vertical field of view in degrees, in (0, 180)
        :param width: image width in pixels
        :param height: image height in pixels
        """
        if not (0.0 < fovy_deg < 180.0):
            raise ValueError(f"fovy_deg must lie in (0, 180) degrees, got {fovy_deg}")
        if not (width > 0 and height > 0):
            raise ValueError(f"image size must be positive, got width={width}, height={height}")
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(f, f, width / 2.0, height / 2.0, int(width), int(height))

    @property
    def matrix(self) -> FloatArray:
        """The 3x3 intrinsic matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


def _close(a: FloatArray, b: FloatArray, atol: float, rtol: float = 1e-5) -> bool:
    # np.allclose(a, b, rtol, atol) for finite arrays
    return bool((np.abs(a - b) <= atol + rtol * np.abs(b)).all())


def _det3(r: FloatArray) -> float:
    # a 3x3 determinant in scalars: np.linalg.det and np.cross cost more than the rest of the check
    (a, b, c), (d, e, f), (g, h, i) = r.tolist()
    return float(a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g))


def check_extrinsic(camera_to_world: ArrayLike) -> FloatArray:
    """
    Validate a 4x4 camera-to-world transform (Eq. 2) and return it as a float array.

    :param camera_to_world: the homogeneous matrix ``[[R, p], [0, 1]]`` of the camera frame in the world
    """
    t = np.asarray(camera_to_world, dtype=np.float64)
    if t.shape != (4, 4) or not np.isfinite(t).all():
        raise ValueError(f"the extrinsic matrix must be a finite 4x4 array, got shape {t.shape}")
    if not _close(t[3], _LAST_ROW, 1e-8):
        raise ValueError(f"the extrinsic matrix's last row must be [0, 0, 0, 1], got {t[3]}")
    r = t[:3, :3]
    # np.allclose's test, without its overhead (every projection of a perception pass validates its matrix)
    if not _close(r.T @ r, _EYE3, 1e-6) or _det3(r) <= 0:
        raise ValueError("the extrinsic matrix's rotation block must be a proper rotation (orthonormal, det +1)")
    return t


def extrinsic_matrix(rotation: ArrayLike, position: ArrayLike) -> FloatArray:
    """
    Eq. (2): the camera-to-world transform ``[[R_wc, p_wc], [0, 1]]``.

    Paper: Eq. (2).

    :param rotation: 3x3 rotation of the camera frame (OpenCV axes) in the world
    :param position: camera position in the world, metres
    """
    t = np.eye(4)
    t[:3, :3] = np.asarray(rotation, dtype=np.float64)
    t[:3, 3] = np.asarray(position, dtype=np.float64)
    return check_extrinsic(t)


def look_at_extrinsic(position: ArrayLike, target: ArrayLike) -> FloatArray:
    """
    The extrinsic matrix (Eq. 2, OpenCV axes: x right, y down, z along the optical axis) of a camera at
    ``position`` whose optical axis passes through ``target``, with world +z up in the image (world +x when the
    camera looks straight down or up).

    :param position: the camera's centre, world frame, metres
    :param target: a point on the optical axis, world frame, metres
    """
    eye = np.asarray(position, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    norm = float(np.linalg.norm(forward))
    if norm < 1e-9:
        raise ValueError("the camera's target must differ from its position")
    forward /= norm
    up = np.array([0.0, 0.0, 1.0])
    if abs(forward @ up) > 0.999:
        up = np.array([1.0, 0.0, 0.0])
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    return extrinsic_matrix(np.column_stack([right, np.cross(forward, right), forward]), eye)


def project(points_world: ArrayLike, intrinsics: CameraIntrinsics, camera_to_world: ArrayLike) -> FloatArray:
    """
    Project world points to continuous pixel coordinates and depth.

    :param points_world: array of shape (..., 3), metres
    :param intrinsics: the camera intrinsics
    :param camera_to_world: 4x4 extrinsic matrix (Eq. 2)
    :return: array of shape (..., 3): ``(u, v, z_c)`` with ``z_c`` the depth along the optical axis
    """
    return project_checked(points_world, intrinsics, check_extrinsic(camera_to_world))


def project_checked(points_world: ArrayLike, intrinsics: CameraIntrinsics, t: FloatArray) -> FloatArray:
    """:func:`project` with an extrinsic matrix that :func:`check_extrinsic` has passed (a perception pass checks
    its matrix once, not at every projection)."""
    p = np.asarray(points_world, dtype=np.float64)
    pc = (p - t[:3, 3]) @ t[:3, :3]  # R^T (p - t), row-vector form
    z = pc[..., 2]
    u = intrinsics.fx * pc[..., 0] / z + intrinsics.cx
    v = intrinsics.fy * pc[..., 1] / z + intrinsics.cy
    return np.stack([u, v, z], axis=-1)


def back_project(u: float, v: float, depth: float, intrinsics: CameraIntrinsics, camera_to_world: ArrayLike) -> FloatArray:
    """
    Back-project a pixel with its depth to the world: ``^w P_A = ^w_c T [Z_c K^-1 (u, v, 1)^T; 1]``.

    Paper: Sec. III-A (the point A of Fig. 2 and its depth Z_c) and Eq. (2).

    :param u: pixel column, continuous coordinates
    :param v: pixel row, continuous coordinates
    :param depth: Z_c, the depth along the optical axis in metres (not the distance along the ray)
    :param intrinsics: the camera intrinsics
    :param camera_to_world: 4x4 extrinsic matrix (Eq. 2)
    """
    return back_project_checked(u, v, depth, intrinsics, check_extrinsic(camera_to_world))


def back_project_checked(u: float, v: float, depth: float, intrinsics: CameraIntrinsics, t: FloatArray) -> FloatArray:
    """:func:`back_project` with an extrinsic matrix that :func:`check_extrinsic` has passed."""
    if not (math.isfinite(depth) and depth > 0):
        raise ValueError(f"depth must be finite and positive, got {depth}")
    pc = np.array([(u - intrinsics.cx) * depth / intrinsics.fx, (v - intrinsics.cy) * depth / intrinsics.fy, depth])
    return t[:3, :3] @ pc + t[:3, 3]


def ray_direction(u: float, v: float, intrinsics: CameraIntrinsics, camera_to_world: ArrayLike) -> FloatArray:
    """
    Unit direction, in the world, of the viewing ray through pixel ``(u, v)``.

    :param u: pixel column, continuous coordinates
    :param v: pixel row, continuous coordinates
    :param intrinsics: the camera intrinsics
    :param camera_to_world: 4x4 extrinsic matrix (Eq. 2)
    """
    return ray_direction_checked(u, v, intrinsics, check_extrinsic(camera_to_world))


def ray_direction_checked(u: float, v: float, intrinsics: CameraIntrinsics, t: FloatArray) -> FloatArray:
    """:func:`ray_direction` with an extrinsic matrix that :func:`check_extrinsic` has passed."""
    d = np.array([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1.0])
    d = t[:3, :3] @ d
    return d / np.linalg.norm(d)


def surface_to_axis(surface_point: ArrayLike, ray: ArrayLike, radius: float, axis: ArrayLike | None = None) -> FloatArray:
    """
    Move a point seen on a cylinder's surface onto its axis.

    The depth ray through the projected centre hits the cup's near surface, not its axis. A ray that crosses
    the axis at an angle ``beta`` to the cross-section plane (``sin beta = |ray . axis|``) travels
    ``radius / cos beta`` from the surface to the axis; ``radius`` when the axis is unknown or perpendicular.

    :param surface_point: the back-projected surface point, world frame
    :param ray: unit viewing-ray direction, world frame
    :param radius: cylinder radius in metres, >= 0
    :param axis: unit direction of the cylinder's axis, world frame (None: taken perpendicular to the ray)
    """
    if not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be finite and >= 0, got {radius}")
    d = np.asarray(ray, dtype=np.float64)
    travel = radius
    if axis is not None:
        s = float(d @ np.asarray(axis, dtype=np.float64))
        travel = radius / math.sqrt(max(1e-12, 1.0 - s * s))
    return np.asarray(surface_point, dtype=np.float64) + travel * d


def silhouette_box_offset(
    position: ArrayLike,
    rotation: ArrayLike,
    radius: float,
    half_height: float,
    intrinsics: CameraIntrinsics,
    camera_to_world: ArrayLike,
    n: int = 90,
) -> FloatArray:
    """
    Where the centre of a closed cylinder's silhouette box lies relative to the projection of its centre, pixels.

    Seen from above (or below) the camera sees one end face; the silhouette, the convex hull of the two end
    circles, then bulges further at the end seen more obliquely, and its box's centre moves off the projected
    centre by up to a pixel or two. The box is taken along the projected axis, as the detector fits it.

    :param position: the cylinder's centre, world frame
    :param rotation: its orientation; column 1 (Y) is the axis
    :param radius: metres
    :param half_height: metres
    :param intrinsics: the camera intrinsics
    :param camera_to_world: 4x4 extrinsic matrix (Eq. 2)
    :param n: points sampled on each end circle
    """
    return silhouette_box_offset_checked(
        position, rotation, radius, half_height, intrinsics, check_extrinsic(camera_to_world), n
    )


def silhouette_box_offset_checked(
    position: ArrayLike,
    rotation: ArrayLike,
    radius: float,
    half_height: float,
    intrinsics: CameraIntrinsics,
    t: FloatArray,
    n: int = 90,
) -> FloatArray:
    """:func:`silhouette_box_offset` with an extrinsic matrix that :func:`check_extrinsic` has passed."""
    r = np.asarray(rotation, dtype=np.float64)
    p = np.asarray(position, dtype=np.float64)
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    ring = radius * (np.cos(a)[:, None] * r[:, 0] + np.sin(a)[:, None] * r[:, 2])
    ends = np.concatenate([p + half_height * r[:, 1] + ring, p - half_height * r[:, 1] + ring])
    uv = project_checked(np.vstack([ends, p, p + half_height * r[:, 1], p - half_height * r[:, 1]]), intrinsics, t)
    pts, c, top, bottom = uv[:-3, :2], uv[-3, :2], uv[-2, :2], uv[-1, :2]
    axis = top - bottom
    axis /= np.linalg.norm(axis)
    normal = np.array([-axis[1], axis[0]])
    along = (pts - c) @ axis
    across = (pts - c) @ normal
    return 0.5 * (along.max() + along.min()) * axis + 0.5 * (across.max() + across.min()) * normal


def rot_z(angle_rad: float) -> FloatArray:
    """Rotation by ``angle_rad`` about the Z axis."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle_rad: float) -> FloatArray:
    """Rotation by ``angle_rad`` about the Y axis."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_x(angle_rad: float) -> FloatArray:
    """Rotation by ``angle_rad`` about the X axis."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def object_rotation_in_camera(theta_deg: float) -> FloatArray:
    """
    Eq. (1): the object's orientation in the camera frame from the box angle theta.

    ``^c_o R = R(Z_c, -theta) . P`` with ``P`` the upright cup (:data:`UPRIGHT_OBJECT_IN_CAMERA`). The paper's
    text says "rotating -theta around the Z_c axis"; a rotation about the fixed camera axis multiplies from the
    left. (The printed product ``P . R(Z_c, -theta)`` would turn the cup about its own Z, towards the camera,
    which the image angle cannot show; both agree at theta = 0.) ``R(Z_c, -theta)`` is the paper's matrix
    ``[[c, s, 0], [-s, c, 0], [0, 0, 1]]``; with the image's y axis pointing down, a positive theta turns the
    cup's top towards the image's left (counter-clockwise on screen), as :func:`box_center_angle` measures it.

    Paper: Eq. (1).

    :param theta_deg: the box angle theta of Fig. 2, degrees
    """
    return rot_z(-math.radians(theta_deg)) @ UPRIGHT_OBJECT_IN_CAMERA


def object_rotation_in_world(camera_to_world: ArrayLike, theta_deg: float) -> FloatArray:
    """
    Eq. (3): ``^w_o R = ^w_c R . ^c_o R``.

    Paper: Eq. (3).

    :param camera_to_world: 4x4 extrinsic matrix (Eq. 2)
    :param theta_deg: the box angle theta of Fig. 2, degrees
    """
    return check_extrinsic(camera_to_world)[:3, :3] @ object_rotation_in_camera(theta_deg)


def rpy_from_matrix(rotation: ArrayLike) -> tuple[float, float, float]:
    """
    The RPY inverse solution (U, V, W) in degrees, with ``R = R_z(U) . R_y(V) . R_x(W)``.

    This is the EPSON controller's convention (U about Z, V about Y, W about X, fixed world axes in the
    order X, Y, Z). Near the singularity ``V = +-90`` degrees, W is set to 0 and U absorbs the rotation.

    Paper: Sec. III-A, "RPY inverse solution ... (U, V, W)".

    :param rotation: a 3x3 rotation matrix
    """
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3):
        raise ValueError(f"rotation must be 3x3, got shape {r.shape}")
    sy = -r[2, 0]
    v = math.asin(max(-1.0, min(1.0, sy)))
    if abs(sy) < 1.0 - 1e-9:
        u = math.atan2(r[1, 0], r[0, 0])
        w = math.atan2(r[2, 1], r[2, 2])
    else:  # gimbal lock: only U - W (or U + W) is defined
        u = math.atan2(-r[0, 1], r[1, 1])
        w = 0.0
    return math.degrees(u), math.degrees(v), math.degrees(w)


def matrix_from_rpy(u_deg: float, v_deg: float, w_deg: float) -> FloatArray:
    """``R_z(U) . R_y(V) . R_x(W)``, the inverse of :func:`rpy_from_matrix`."""
    return rot_z(math.radians(u_deg)) @ rot_y(math.radians(v_deg)) @ rot_x(math.radians(w_deg))


def point_map(depth: ArrayLike, u0: int, v0: int, intrinsics: CameraIntrinsics) -> FloatArray:
    """
    The camera-frame points of a depth window: pixel ``(i, j)`` of the window is the full image's pixel
    ``(v0 + i, u0 + j)``, seen at its centre ``(u0 + j + 0.5, v0 + i + 0.5)`` (Eq. 2 without the extrinsic).

    :param depth: (h, w) depths along the optical axis, metres (non-finite or <= 0: no return)
    :param u0: the window's first column in the full image
    :param v0: the window's first row
    :param intrinsics: the camera intrinsics
    :return: (h, w, 3) points ``(X_c, Y_c, Z_c)``, metres
    """
    z = np.asarray(depth, dtype=np.float64)
    h, w = z.shape
    u = np.arange(w, dtype=np.float64) + (u0 + 0.5)
    v = np.arange(h, dtype=np.float64) + (v0 + 0.5)
    x = (u[None, :] - intrinsics.cx) * z / intrinsics.fx
    y = (v[:, None] - intrinsics.cy) * z / intrinsics.fy
    return np.stack([x, y, z], axis=-1)


def cylinder_axis(
    points: ArrayLike,
    valid: ArrayLike,
    step: int = 2,
    min_normals: int = 30,
    min_spread: float = 0.05,
    prior: ArrayLike | None = None,
    max_cos: float = 1.0,
) -> FloatArray | None:
    """
    The direction of a cylinder's axis from a map of points on its surface: every surface normal of a cylinder
    is perpendicular to its axis, so the axis is the eigenvector of the normals' scatter matrix with the smallest
    eigenvalue. The normals are the cross products of central differences ``step`` pixels apart.

    :param points: (h, w, 3) points, in any frame (the axis is returned in the same frame)
    :param valid: (h, w) which points lie on the cylinder
    :param step: pixels between the differenced points (larger: smoother normals on a noisy depth)
    :param min_normals: fewest normals to decide on
    :param min_spread: smallest middle eigenvalue (of 1 in all): the normals must turn about the axis by enough
        to fix it (a nearly flat patch does not)
    :param prior: an estimate of the axis: only the normals with ``|n . prior| <= max_cos`` are used (the side
        wall's, not an end face's or a handle's)
    :param max_cos: see ``prior``
    :return: the unit axis (its sign arbitrary), or None when the points cannot tell
    """
    p = np.asarray(points, dtype=np.float64)
    ok = np.asarray(valid, dtype=bool)
    k = int(step)
    if p.ndim != 3 or p.shape[2] != 3 or ok.shape != p.shape[:2] or k < 1:
        raise ValueError(f"points must be (h, w, 3) with valid (h, w) and step >= 1, got {p.shape}, {ok.shape}, {step}")
    if min(ok.shape) <= 2 * k:
        return None
    du = p[k:-k, 2 * k :] - p[k:-k, : -2 * k]
    dv = p[2 * k :, k:-k] - p[: -2 * k, k:-k]
    both = ok[k:-k, 2 * k :] & ok[k:-k, : -2 * k] & ok[2 * k :, k:-k] & ok[: -2 * k, k:-k] & ok[k:-k, k:-k]
    normals = np.cross(du[both], dv[both])
    length = np.linalg.norm(normals, axis=1)
    normals = normals[length > 0] / length[length > 0, None]
    if prior is not None:
        guess = np.asarray(prior, dtype=np.float64)
        normals = normals[np.abs(normals @ (guess / np.linalg.norm(guess))) <= max_cos]
    if len(normals) < min_normals:
        return None
    scatter = normals.T @ normals / len(normals)
    values, vectors = np.linalg.eigh(scatter)
    if values[1] < min_spread:
        return None
    axis: FloatArray = vectors[:, 0]
    return axis


def cylinder_centre(
    points: ArrayLike,
    axis: ArrayLike,
    start: ArrayLike,
    radius: float,
    half_height: float,
    iterations: int = 6,
    inlier: float = 0.004,
    min_points: int = 30,
) -> FloatArray | None:
    """
    The centre of an upright-ish cup (a cylinder open at its upper end) from points on its surface and its axis's
    direction: the axis's line is where the points lie ``radius`` from it (Gauss-Newton in the plane perpendicular
    to the axis, the points more than ``inlier`` off that distance left out at each step: the inside's bottom, the
    hand, the handle), and the centre lies ``half_height`` below the highest of them along the axis (the rim, which
    a camera above it sees).

    :param points: (n, 3) points, world frame, metres
    :param axis: the axis's direction (its sign does not matter: the upper end is the rim)
    :param start: the first estimate of the centre, world frame
    :param radius: the cylinder's radius, metres
    :param half_height: half its height, metres
    :param iterations: Gauss-Newton steps
    :param inlier: largest distance from the surface of a point that counts (m)
    :param min_points: fewest points on the surface to decide on
    :return: the centre, or None when too few points lie on the surface or the fit moves the axis further than
        the radius from ``start``
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(axis, dtype=np.float64)
    d = d / np.linalg.norm(d) * (1.0 if d[2] >= 0 else -1.0)
    c0 = np.asarray(start, dtype=np.float64)
    c = c0.copy()
    keep = np.ones(len(p), dtype=bool)
    for _ in range(iterations):
        if keep.sum() < min_points:
            return None
        q = p[keep] - c
        radial = q - np.outer(q @ d, d)
        dist = np.maximum(np.linalg.norm(radial, axis=1), 1e-9)
        jac = -radial / dist[:, None]  # d(dist)/dc, already perpendicular to the axis
        step = np.linalg.lstsq(jac, radius - dist, rcond=None)[0]
        c = c + step - (step @ d) * d
        q = p - c
        keep = np.abs(np.linalg.norm(q - np.outer(q @ d, d), axis=1) - radius) <= inlier
    lateral = c - c0 - ((c - c0) @ d) * d
    if keep.sum() < min_points or np.linalg.norm(lateral) > radius:
        return None
    top = float(np.percentile((p[keep] - c) @ d, 99.5))  # the rim, not a stray point above it
    centre: FloatArray = c + (top - half_height) * d
    return centre


def object_rotation_from_axis(
    axis_world: ArrayLike, camera_to_world: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)
) -> FloatArray | None:
    """
    The object's orientation ``^w_o R`` from its axis in 3-D, for a camera anywhere: Eq. (1), (3) generalised.

    Object Y is the axis, taken upwards (``up``: a cup is offered less than 90 degrees from upright); object X
    is the camera's optical axis made perpendicular to it (Eq. 1's ``P`` has X along the optical axis); Z is
    X x Y. For an axis parallel to the image plane (a level camera looking at the cup side-on) this is exactly
    :func:`object_rotation_in_world` of the axis's image angle.

    Paper: Eq. (1), (3), generalised to an axis out of the image plane.

    :param axis_world: direction of the cup's axis, world frame (its sign does not matter)
    :param camera_to_world: 4x4 extrinsic matrix (Eq. 2)
    :param up: the world's up direction
    :return: the rotation, or None when the axis lies along the optical axis (the camera looks into the cup)
    """
    t = check_extrinsic(camera_to_world)
    y = np.asarray(axis_world, dtype=np.float64)
    y = y / np.linalg.norm(y)
    if y @ np.asarray(up, dtype=np.float64) < 0:
        y = -y
    optical = t[:3, 2]
    x = optical - (optical @ y) * y
    norm = float(np.linalg.norm(x))
    if norm < 1e-3:
        return None
    x = x / norm
    return np.column_stack([x, y, np.cross(x, y)])


@dataclass(frozen=True)
class ToolOffset:
    """
    Offsets of the gripper frame and of the grasped object's centre (Fig. 1, Eq. 4).

    :param flange_to_gripper: distance from the last link's (flange's) frame to the gripper frame along the
        flange's Z, metres (the paper's 276 mm)
    :param gripper_to_object: distance from the gripper frame to the grasped object's centre along the
        gripper's Z, metres (the paper's 120 mm: ``^o p_D = (0, 0, 120)``)
    """

    flange_to_gripper: float = 0.276
    gripper_to_object: float = 0.120

    def __post_init__(self) -> None:
        for name in ("flange_to_gripper", "gripper_to_object"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")


def tracking_point(object_position: ArrayLike, object_rotation: ArrayLike, tool: ToolOffset) -> tuple[FloatArray, FloatArray]:
    """
    Eq. (4), (5): where the gripper and the flange must be for a grasp of the object with ``^w_s R = ^w_o R``.

    When the claw holds the object, the object centre is ``^o p_D = (0, 0, gripper_to_object)`` along the
    gripper's Z (Eq. 4), so the tracking point D, the gripper frame's target, is
    ``^w p_D = ^w p_o - ^w_o R . ^o p_D`` (Eq. 5 adds the object's position, which the printed Eq. 5 leaves
    implicit), and the flange target lies ``flange_to_gripper`` further back along the same Z.

    Paper: Eq. (4), (5).

    :param object_position: the object centre in the world, metres
    :param object_rotation: ``^w_o R``, the object orientation in the world (Eq. 3)
    :param tool: the tool offsets
    :return: ``(gripper_target, flange_target)``, world positions in metres
    """
    r = np.asarray(object_rotation, dtype=np.float64)
    p = np.asarray(object_position, dtype=np.float64)
    z = r[:, 2]
    d = p - r @ np.array([0.0, 0.0, tool.gripper_to_object])
    return d, d - tool.flange_to_gripper * z


def box_center_angle(corners: ArrayLike) -> tuple[float, float, float]:
    """
    Fig. 2: centre ``(C_x, C_y)`` and angle ``theta`` of a rotated box from its four corners.

    The centre is the mean of the corners. theta is the angle, in degrees in (-90, 90], between the image's
    "up" direction and the box's long side taken upwards, positive counter-clockwise on screen (the top
    leaning to the image's left), which is the angle Eq. (1) turns the object by.

    Paper: Fig. 2.

    :param corners: array (4, 2) of ``(u, v)`` corners in order around the box
    """
    c = np.asarray(corners, dtype=np.float64)
    if c.shape != (4, 2) or not np.all(np.isfinite(c)):
        raise ValueError(f"corners must be a finite (4, 2) array, got shape {c.shape}")
    cx, cy = c.mean(axis=0)
    side_a = c[1] - c[0]
    side_b = c[2] - c[1]
    long_side = side_a if np.hypot(*side_a) >= np.hypot(*side_b) else side_b
    return float(cx), float(cy), image_angle(long_side)


def image_angle(direction: ArrayLike) -> float:
    """
    Angle theta, degrees in (-90, 90], of an image direction ``(du, dv)`` taken upwards (Fig. 2 convention).

    :param direction: a 2D vector in pixel coordinates (the sign does not matter)
    """
    du, dv = (float(x) for x in np.asarray(direction, dtype=np.float64))
    if dv > 0 or (dv == 0 and du > 0):  # point it up the image (v decreases)
        du, dv = -du, -dv
    theta = math.degrees(math.atan2(-du, -dv))
    return 90.0 if theta <= -90.0 else theta
