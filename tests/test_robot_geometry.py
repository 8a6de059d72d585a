"""Pure geometry of the pose pipeline (paper Eq. 1-5) on analytic cases, the hand script and the noise model."""

import math

import numpy as np
import pytest

pytest.importorskip("cv2")
pytest.importorskip("mujoco")

from robot_envs.hand import HandScript
from robot_envs.perception import (
    CameraIntrinsics,
    SensorNoise,
    ToolOffset,
    back_project,
    box_center_angle,
    extrinsic_matrix,
    image_angle,
    matrix_from_rpy,
    object_rotation_in_camera,
    object_rotation_in_world,
    project,
    ray_direction,
    rpy_from_matrix,
    surface_to_axis,
    tracking_point,
)
from robot_envs.perception.geometry import UPRIGHT_OBJECT_IN_CAMERA, check_extrinsic, rot_x, rot_z

K = CameraIntrinsics.from_fovy(60.0, 640, 480)
IDENTITY = np.eye(4)


def test_intrinsics_from_fovy():
    f = 240.0 / math.tan(math.radians(30.0))
    assert K.fx == pytest.approx(f) and K.fy == pytest.approx(f)
    assert (K.cx, K.cy) == (320.0, 240.0)
    np.testing.assert_allclose(K.matrix, [[f, 0, 320], [0, f, 240], [0, 0, 1]])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"fovy_deg": 0.0, "width": 640, "height": 480},
        {"fovy_deg": 180.0, "width": 640, "height": 480},
        {"fovy_deg": 60.0, "width": 0, "height": 480},
        {"fovy_deg": 60.0, "width": 640, "height": -1},
    ],
)
def test_invalid_intrinsics_raise(kwargs):
    with pytest.raises(ValueError):
        CameraIntrinsics.from_fovy(**kwargs)


def test_invalid_focal_length_raises():
    with pytest.raises(ValueError, match="focal"):
        CameraIntrinsics(0.0, 500.0, 320.0, 240.0, 640, 480)
    with pytest.raises(ValueError, match="principal"):
        CameraIntrinsics(500.0, 500.0, math.nan, 240.0, 640, 480)


def test_invalid_extrinsic_raises():
    with pytest.raises(ValueError, match="4x4"):
        check_extrinsic(np.eye(3))
    bad = np.eye(4)
    bad[:3, :3] *= 2.0
    with pytest.raises(ValueError, match="rotation"):
        check_extrinsic(bad)
    bad = np.eye(4)
    bad[3, 0] = 1.0
    with pytest.raises(ValueError, match="last row"):
        check_extrinsic(bad)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="proper"):
        check_extrinsic(mirror)


def test_project_analytic():
    # camera at the origin looking along +z: (x, y, z) -> (fx x / z + cx, fy y / z + cy)
    u, v, z = project([0.1, -0.2, 2.0], K, IDENTITY)
    assert u == pytest.approx(K.fx * 0.05 + 320.0)
    assert v == pytest.approx(K.fy * -0.1 + 240.0)
    assert z == pytest.approx(2.0)


def test_back_project_inverts_project():
    rng = np.random.default_rng(0)
    t = extrinsic_matrix(rot_z(0.3) @ rot_x(-1.7), [0.2, -1.0, 1.3])
    in_camera = np.column_stack([rng.uniform(-0.3, 0.3, 20), rng.uniform(-0.2, 0.2, 20), rng.uniform(0.5, 2, 20)])
    points = in_camera @ t[:3, :3].T + t[:3, 3]
    for p in points:
        u, v, z = project(p, K, t)
        np.testing.assert_allclose(back_project(u, v, z, K, t), p, atol=1e-12)
        # the ray through the projection passes through the point
        d = ray_direction(u, v, K, t)
        along = (p - t[:3, 3]) @ d
        np.testing.assert_allclose(t[:3, 3] + along * d, p, atol=1e-12)


@pytest.mark.parametrize("depth", [0.0, -1.0, math.nan, math.inf])
def test_back_project_rejects_invalid_depth(depth):
    with pytest.raises(ValueError, match="depth"):
        back_project(320.0, 240.0, depth, K, IDENTITY)


def test_surface_to_axis():
    # the ray along +z hits a cylinder of radius 0.04 whose axis crosses it at z = 1.04
    np.testing.assert_allclose(surface_to_axis([0, 0, 1.0], [0, 0, 1.0], 0.04), [0, 0, 1.04])
    # a ray at 30 degrees to the cross-section plane travels r / cos(30) inside
    d = np.array([0.0, math.sin(math.radians(30)), math.cos(math.radians(30))])
    out = surface_to_axis([0, 0, 0], d, 0.04, axis=[0, 1.0, 0])
    assert np.linalg.norm(out) == pytest.approx(0.04 / math.cos(math.radians(30)))
    with pytest.raises(ValueError):
        surface_to_axis([0, 0, 0], d, -0.01)


def test_eq1_upright_and_rotation():
    np.testing.assert_allclose(object_rotation_in_camera(0.0), UPRIGHT_OBJECT_IN_CAMERA)
    for theta in (-60.0, -12.5, 0.0, 33.0, 89.0):
        r = object_rotation_in_camera(theta)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        # the object's Y (the cup's axis) lies in the image plane at the image angle theta
        y = r[:, 1]
        assert y[2] == pytest.approx(0.0, abs=1e-12)
        assert image_angle(y[:2]) == pytest.approx(theta)
        # the object's X is the optical axis (the cup faces the camera's side), Z in the image plane
        np.testing.assert_allclose(r[:, 0], [0, 0, 1], atol=1e-12)


def test_eq1_matches_paper_matrix_at_zero_and_left_product():
    # the paper's printed matrix [[0,0,1],[s,-c,0],[c,s,0]] is P R(Z, -theta); we rotate about the camera's Z
    theta = math.radians(20.0)
    c, s = math.cos(theta), math.sin(theta)
    rz = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])  # the paper's R(Z_c, -theta)
    np.testing.assert_allclose(object_rotation_in_camera(20.0), rz @ UPRIGHT_OBJECT_IN_CAMERA, atol=1e-12)
    np.testing.assert_allclose(UPRIGHT_OBJECT_IN_CAMERA @ rz, [[0, 0, 1], [s, -c, 0], [c, s, 0]], atol=1e-12)


def test_eq3_world_rotation():
    t = extrinsic_matrix(rot_z(0.4) @ rot_x(-math.pi / 2), [0, -1, 1.3])
    np.testing.assert_allclose(object_rotation_in_world(t, 15.0), t[:3, :3] @ object_rotation_in_camera(15.0))


def test_rpy_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(50):
        u, v, w = rng.uniform(-179, 179), rng.uniform(-89, 89), rng.uniform(-179, 179)
        r = matrix_from_rpy(u, v, w)
        np.testing.assert_allclose(rpy_from_matrix(r), (u, v, w), atol=1e-9)
    # gimbal lock: V = 90, only U - W is defined; the matrix must still be reproduced
    r = matrix_from_rpy(30.0, 90.0, 10.0)
    np.testing.assert_allclose(matrix_from_rpy(*rpy_from_matrix(r)), r, atol=1e-9)
    with pytest.raises(ValueError):
        rpy_from_matrix(np.eye(4))


def test_tracking_point_eq4_eq5():
    tool = ToolOffset()
    assert (tool.flange_to_gripper, tool.gripper_to_object) == (0.276, 0.120)
    d, flange = tracking_point([1.0, 2.0, 3.0], np.eye(3), tool)
    np.testing.assert_allclose(d, [1.0, 2.0, 2.88])
    np.testing.assert_allclose(flange, [1.0, 2.0, 2.604])
    # with the gripper oriented as the object, the object centre is 120 mm along the gripper's Z (Eq. 4)
    r = matrix_from_rpy(20.0, -30.0, 45.0)
    p = np.array([0.1, 0.2, 1.1])
    d, flange = tracking_point(p, r, tool)
    np.testing.assert_allclose(r.T @ (p - d), [0, 0, 0.120], atol=1e-12)
    np.testing.assert_allclose(r.T @ (d - flange), [0, 0, 0.276], atol=1e-12)
    with pytest.raises(ValueError):
        ToolOffset(flange_to_gripper=math.nan)


@pytest.mark.parametrize("theta", [-75.0, -30.0, 0.0, 10.0, 45.0, 89.0])
def test_box_center_angle(theta):
    # a 20 x 50 box centred at (100, 80), its long side at the image angle theta
    t = math.radians(theta)
    up = np.array([-math.sin(t), -math.cos(t)])
    side = np.array([-up[1], up[0]])
    c = np.array([100.0, 80.0])
    corners = np.array([c + 25 * up + 10 * side, c - 25 * up + 10 * side, c - 25 * up - 10 * side, c + 25 * up - 10 * side])
    cx, cy, angle = box_center_angle(corners)
    assert (cx, cy) == pytest.approx((100.0, 80.0))
    assert angle == pytest.approx(theta)
    # the corner order (which side comes first) does not matter
    assert box_center_angle(np.roll(corners, 1, axis=0))[2] == pytest.approx(theta)
    with pytest.raises(ValueError):
        box_center_angle(corners[:3])


def test_image_angle_convention():
    assert image_angle([0.0, -1.0]) == pytest.approx(0.0)  # straight up
    assert image_angle([0.0, 1.0]) == pytest.approx(0.0)  # the sign of the direction does not matter
    assert image_angle([-1.0, -1.0]) == pytest.approx(45.0)  # top to the left: counter-clockwise on screen
    assert image_angle([1.0, -1.0]) == pytest.approx(-45.0)
    assert image_angle([1.0, 0.0]) == pytest.approx(90.0)


def test_hand_script_path_pause_hold_move():
    script = HandScript([0.0, 0.0, 1.0])
    script.append_move([0.1, 0.0, 1.0], speed=0.05)  # 2 s
    script.append_pause(1.0)
    assert script.end_time == pytest.approx(3.0)
    script.advance(1.0)
    np.testing.assert_allclose(script.position(), [0.05, 0, 1.0])
    assert script.moving
    script.pause()
    script.advance(5.0)
    np.testing.assert_allclose(script.position(), [0.05, 0, 1.0])
    assert not script.moving
    script.resume()
    script.advance(1.5)
    np.testing.assert_allclose(script.position(), [0.1, 0, 1.0])
    script.move_to([0.1, 0.1, 1.0], speed=0.1)
    script.advance(0.5)
    np.testing.assert_allclose(script.position(), [0.1, 0.05, 1.0])
    script.hold()
    script.advance(10.0)
    np.testing.assert_allclose(script.position(), [0.1, 0.05, 1.0])
    with pytest.raises(ValueError):
        script.append_move([0, 0, 0], speed=0.0)
    with pytest.raises(ValueError):
        script.append_pause(-1.0)


def test_hand_script_random_is_reproducible_and_bounded():
    low, high = np.array([0.0, -0.1, 1.0]), np.array([0.2, 0.1, 1.2])
    a = HandScript.random(np.random.default_rng(3), low, high, 3, (0.02, 0.05), (0.5, 1.0))
    b = HandScript.random(np.random.default_rng(3), low, high, 3, (0.02, 0.05), (0.5, 1.0))
    for _ in range(100):
        np.testing.assert_array_equal(a.position(), b.position())
        assert np.all(a.position() >= low - 1e-12) and np.all(a.position() <= high + 1e-12)
        a.advance(0.1)
        b.advance(0.1)


def test_sensor_noise():
    rng = np.random.default_rng(0)
    rgb = np.full((100, 100, 3), 128, np.uint8)
    depth = np.full((100, 100), 2.0, np.float32)
    off = SensorNoise()
    assert off.apply(rgb, depth, rng)[0] is rgb
    on = SensorNoise(enabled=True, depth_step=0.0)
    noisy_rgb, noisy_depth = on.apply(rgb, depth, rng)
    assert noisy_depth.std() == pytest.approx(on.depth_sigma(2.0), rel=0.1)  # 12 mm at 2 m: grows with z^2
    assert on.depth_sigma(1.0) == pytest.approx(0.003)
    assert noisy_rgb.astype(float).std() == pytest.approx(3.0, rel=0.1)
    step = SensorNoise(enabled=True, depth_sigma_1m=0.0, rgb_sigma=0.0)
    np.testing.assert_allclose(step.apply(rgb, depth + 0.00037, rng)[1], 2.0, atol=1e-6)  # millimetre steps
    with pytest.raises(ValueError):
        SensorNoise(depth_sigma_1m=-1.0)
