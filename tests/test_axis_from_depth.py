"""The cup's axis in 3-D from the depth image (PipelineConfig.orientation="depth"), against Eq. (1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_envs.perception.geometry import (
    CameraIntrinsics,
    cylinder_axis,
    look_at_extrinsic,
    object_rotation_from_axis,
    object_rotation_in_world,
    point_map,
    rot_x,
    rot_z,
)

K = CameraIntrinsics(fx=500.0, fy=500.0, cx=160.0, cy=120.0, width=320, height=240)


def _cylinder_depth(axis: np.ndarray, centre: np.ndarray, radius: float, half: float) -> np.ndarray:
    """Ray-cast a finite cylinder (side wall only) seen by camera K at the origin: depth along the optical axis."""
    v, u = np.mgrid[0 : K.height, 0 : K.width] + 0.5
    d = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=-1)
    a = axis / np.linalg.norm(axis)
    # |(t d - c) x a| = r: a quadratic in t along each ray
    dp = d - (d @ a)[..., None] * a
    cp = -centre - (-centre @ a) * a
    qa, qb, qc = (dp * dp).sum(-1), 2 * (dp * cp).sum(-1), cp @ cp - radius**2
    disc = qb * qb - 4 * qa * qc
    t = np.where(disc >= 0, (-qb - np.sqrt(np.maximum(disc, 0))) / (2 * qa), np.nan)
    along = (t[..., None] * d - centre) @ a
    t = np.where(np.abs(along) <= half, t, np.nan)
    return t  # the ray's third component is 1: t is the depth Z_c


@pytest.mark.parametrize("tilt_deg", [0.0, 25.0, 50.0])
def test_the_axis_of_a_ray_cast_cylinder_is_found(tilt_deg: float) -> None:
    axis = rot_x(math.radians(tilt_deg)) @ rot_z(math.radians(20.0)) @ np.array([0.0, -1.0, 0.0])
    depth = _cylinder_depth(axis, np.array([0.02, -0.01, 0.8]), 0.035, 0.055)
    valid = np.isfinite(depth)
    points = point_map(np.where(valid, depth, 0.0), 0, 0, K)
    found = cylinder_axis(points, valid)
    assert found is not None
    assert math.degrees(math.acos(min(1.0, abs(found @ axis)))) < 1.0  # chords, not tangents, at grazing angles


def test_a_flat_patch_cannot_tell_the_axis() -> None:
    depth = np.full((40, 40), 0.8)
    assert cylinder_axis(point_map(depth, 100, 100, K), np.ones((40, 40), bool)) is None
    assert cylinder_axis(np.zeros((3, 3, 3)), np.ones((3, 3), bool)) is None  # too small to difference
    with pytest.raises(ValueError, match="points must be"):
        cylinder_axis(np.zeros((5, 5)), np.ones((5, 5), bool))


@pytest.mark.parametrize("theta", [-40.0, -5.0, 0.0, 30.0, 75.0])
def test_the_3d_rotation_is_eq1_for_an_axis_in_the_image_plane(theta: float) -> None:
    # a level camera looking along world +y at the cup: Eq. (1)'s case
    t = look_at_extrinsic(np.array([0.1, -1.0, 1.2]), np.array([0.1, 0.0, 1.2]))
    eq1 = object_rotation_in_world(t, theta)
    found = object_rotation_from_axis(-eq1[:, 1], t)  # the sign of the axis does not matter
    assert found is not None
    np.testing.assert_allclose(found, eq1, atol=1e-9)
    np.testing.assert_allclose(found.T @ found, np.eye(3), atol=1e-12)
    assert np.linalg.det(found) == pytest.approx(1.0)


def test_an_axis_along_the_optical_axis_has_no_rotation() -> None:
    t = look_at_extrinsic(np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, 1.0]))  # looking straight down
    assert object_rotation_from_axis(np.array([0.0, 0.0, 1.0]), t) is None


def test_pipeline_orientation_is_checked() -> None:
    from robot_envs.perception import PipelineConfig

    with pytest.raises(ValueError, match="orientation must be one of 'image', 'depth'"):
        PipelineConfig(orientation="stereo")  # type: ignore[arg-type]


def _axis_errors(camera: str, orientation: str, seeds: range) -> list[float]:
    from robot_envs.scene import CupHandoverScene, SceneConfig
    from robot_envs.settings import CAMERAS

    scene = CupHandoverScene(SceneConfig(camera=CAMERAS[camera], orientation=orientation))  # type: ignore[arg-type]
    errors = []
    try:
        for seed in seeds:
            scene.reset(seed=seed)
            pose = scene.perceive(use_roi=False)
            if pose:
                cos = abs(float(pose.rotation[:, 1] @ scene.cup_rotation[:, 1]))
                errors.append(math.degrees(math.acos(min(1.0, cos))))
    finally:
        scene.close()
    return errors


def test_on_the_scene_depth_agrees_with_eq1_side_on_and_beats_it_from_above() -> None:
    pytest.importorskip("robosuite")
    seeds = range(2000, 2012)
    side_image, side_depth = _axis_errors("right", "image", seeds), _axis_errors("right", "depth", seeds)
    assert len(side_image) == len(side_depth) == len(seeds)
    assert max(side_depth) < 1.0 and np.median(side_depth) <= np.median(side_image) + 0.1
    above_image, above_depth = _axis_errors("oblique", "image", seeds), _axis_errors("oblique", "depth", seeds)
    assert len(above_depth) >= 6
    assert np.median(above_depth) < 3.0 < np.median(above_image)
    assert max(above_depth) < 10.0


def test_depth_edges_split_regions_of_one_colour_at_different_depths() -> None:
    pytest.importorskip("cv2")
    from robot_envs.perception import DarkCupDetector
    from robot_envs.perception.pipeline import behind_depth_edges

    depth = np.full((60, 80), 3.0)
    depth[10:50, 20:40] = 1.0  # a cup-shaped dark region in front...
    depth[15:45, 40:70] = 1.2  # ...touching a dark block 20 cm behind it
    rgb = np.full((60, 80, 3), 200, np.uint8)
    rgb[10:50, 20:40] = rgb[15:45, 40:70] = 10
    behind = behind_depth_edges(depth, 0.05)
    assert behind[30, 40] and not behind[30, 39]  # the far side of the edge is left out, the near side kept
    assert not behind[20:40, 45:65].any() and not behind[20:40, 25:35].any()  # nothing inside a flat region
    merged = DarkCupDetector(aspect_range=(1.3, 2.5)).detect(rgb)
    split = DarkCupDetector(aspect_range=(1.3, 2.5)).detect(rgb, where=~behind)
    assert not merged  # the bar makes the region too wide and too empty for a cup
    assert split and split.size == pytest.approx((40.0, 20.0), abs=1.0)
    no_depth = np.where(depth > 2.0, np.inf, depth)
    assert behind_depth_edges(no_depth, 0.05)[0, 0]  # a pixel without depth is never the cup's
    with pytest.raises(ValueError, match="where must be"):
        DarkCupDetector().detect(rgb, where=np.ones((3, 3), bool))


def test_the_self_filter_leaves_out_the_robots_own_gripper_and_arm(handover_scene) -> None:
    pytest.importorskip("robosuite")
    from robot_envs.perception import PipelineConfig
    from robot_envs.perception.camera import Frame, Roi
    from robot_envs.perception.geometry import project
    from robot_envs.perception.pipeline import _where
    from robot_envs.scene import SceneConfig
    from robot_envs.settings import CAMERAS

    scene = handover_scene(SceneConfig(camera=CAMERAS["oblique"], self_filter=True))
    scene.reset(seed=3)
    frame = scene.rgbd_renderer.render(None)
    mine = scene.robot_pixels(frame)
    import mujoco

    m = scene.sim.model._model
    palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "gripper0_right_hand_visual")
    u, v, _ = project(scene.sim.data._data.geom_xpos[palm], scene.intrinsics, scene.camera_to_world())
    assert mine[int(v), int(u)]  # the gripper's palm
    for link in ("robot0_forearm_col", "robot0_upperarm_col"):  # and the arm's links, drawn from the model
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, link)
        u, v, _ = project(scene.sim.data._data.geom_xpos[g], scene.intrinsics, scene.camera_to_world())
        assert mine[int(v), int(u)], link
    cu, cv, _ = scene.ground_truth_box()
    assert not mine[int(cv), int(cu)]  # the cup's centre is not the robot
    assert 0 < mine.mean() < 0.2
    from robot_envs.scene import HANDLE_BUMP_RATIO

    # with the robot's pixels gone, a one-sided bump is the cup's handle; without the filter it may be the gripper
    assert scene.cup_detector.bump_ratio == HANDLE_BUMP_RATIO
    assert handover_scene(SceneConfig(camera=CAMERAS["oblique"])).cup_detector.bump_ratio is None
    window = Frame(rgb=frame.rgb[100:300, 200:400], depth=frame.depth[100:300, 200:400], roi=Roi(200, 100, 200, 200))
    np.testing.assert_array_equal(scene.robot_pixels(window), mine[100:300, 200:400])  # a window: the same pixels
    plain = Frame(rgb=frame.rgb, depth=frame.depth, roi=Roi(0, 0, frame.rgb.shape[1], frame.rgb.shape[0]))
    with pytest.raises(ValueError, match="self_filter needs a camera with robot_pixels"):
        _where(plain, scene.intrinsics, scene.camera_to_world(), PipelineConfig(self_filter=True), scene.cup_detector, None)


def test_a_cups_centre_is_fitted_to_its_side_wall_below_its_rim() -> None:
    from robot_envs.perception.geometry import cylinder_centre

    rng = np.random.default_rng(0)
    radius, half, centre = 0.035, 0.055, np.array([0.05, -0.02, 1.2])
    tilt = np.radians(25.0)
    axis = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    e1 = np.cross(axis, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    # the half of the side wall a camera sees, up to the rim, plus the inside's bottom seen through the opening
    phi, h = rng.uniform(0.0, np.pi, 400), rng.uniform(-half, half, 400)
    wall = centre + np.outer(h, axis) + radius * (np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2))
    wall[np.argmax(h)] = centre + half * axis + radius * e1  # the rim's height is seen
    bottom = centre - 0.9 * half * axis + 0.5 * radius * rng.uniform(-1, 1, (60, 1)) * e1
    points = np.vstack([wall + rng.normal(0.0, 0.0005, wall.shape), bottom])
    start = centre + np.array([0.008, 0.006, -0.005])  # the box's estimate, some millimetres off
    found = cylinder_centre(points, -axis, start, radius, half)  # the axis's sign does not matter
    assert found is not None and np.linalg.norm(found - centre) < 0.0015
    assert cylinder_centre(points[:10], axis, start, radius, half) is None  # too few points to tell
    assert cylinder_centre(points + np.array([0.2, 0.0, 0.0]), axis, start, radius, half) is None  # elsewhere
