"""The handover scene: determinism, camera coverage, the hand and its release, the pipeline on rendered frames."""

import itertools
import math

import numpy as np
import pytest

pytest.importorskip("robosuite")
pytest.importorskip("cv2")

from robosuite.utils import camera_utils

from robot_envs import CameraConfig, CupConfig, CupHandoverScene, HandConfig, SceneConfig
from robot_envs.perception import CupPose, NotFound, Roi, SensorNoise, back_project, perceive, project


@pytest.fixture(scope="module")
def env(handover_scene):
    return handover_scene(SceneConfig())


def test_reset_is_deterministic_for_a_seed(env):
    def snapshot(seed):
        env.reset(seed=seed)
        start = (env.cup_position, env.cup_rotation, env.cup_tilt_deg, env.cup_yaw_deg, env.hand_position)
        for _ in range(10):
            env.step(np.zeros(env.action_dim))
        return start, (env.cup_position, env.hand_position, env.eef_position)

    a, b, c = snapshot(7), snapshot(8), snapshot(7)
    for x, y in zip(itertools.chain(*a), itertools.chain(*c), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a[0][0], b[0][0])


def test_camera_matches_robosuite_camera_utils(env):
    env.reset(seed=0)
    cam = env.config.camera
    np.testing.assert_allclose(env.camera_to_world(), camera_utils.get_camera_extrinsic_matrix(env.sim, cam.name), atol=1e-12)
    np.testing.assert_allclose(
        env.intrinsics.matrix, camera_utils.get_camera_intrinsic_matrix(env.sim, cam.name, cam.height, cam.width), atol=1e-9
    )
    # projection: robosuite's world-to-pixel matrix, before its rounding, gives our continuous coordinates
    full = camera_utils.get_camera_transform_matrix(env.sim, cam.name, cam.height, cam.width)
    points = env.cup_position + np.random.default_rng(0).uniform(-0.1, 0.1, (20, 3))
    ours = project(points, env.intrinsics, env.camera_to_world())
    homog = np.c_[points, np.ones(len(points))] @ full.T
    np.testing.assert_allclose(ours[:, :2], homog[:, :2] / homog[:, 2:3], atol=1e-9)
    # back-projection: robosuite's pixel-to-world on a constant depth map agrees with Eq. (2)
    pixels = np.array([[100, 200], [240, 320], [400, 50]])  # (row, column)
    depth = np.full((cam.height, cam.width, 1), 0.9)
    for row, col in pixels:
        w = camera_utils.transform_from_pixels_to_world(np.array([row, col]), depth, np.linalg.inv(full))
        np.testing.assert_allclose(back_project(col, row, 0.9, env.intrinsics, env.camera_to_world()), w, atol=1e-9)


def test_camera_sees_the_cup_everywhere_it_can_be(env):
    # the hand keeps the cup's centre in the box region_low..region_high: every corner of that box, with the cup's
    # extent around it, projects inside the image, in front of the camera
    hand, cup = env.config.hand, env.config.cup
    reach = math.hypot(cup.half_height, cup.radius + 0.03)
    corners = np.array(list(itertools.product(*zip(hand.region_low, hand.region_high, strict=True))))
    extents = np.array(list(itertools.product((-reach, reach), repeat=3)))
    uvz = project((corners[:, None, :] + extents[None]).reshape(-1, 3), env.intrinsics, env.camera_to_world())
    assert np.all(uvz[:, 2] > 0.3)
    assert np.all((uvz[:, 0] > 0) & (uvz[:, 0] < env.intrinsics.width) & (uvz[:, 1] > 0) & (uvz[:, 1] < env.intrinsics.height))
    for seed in range(20):
        env.reset(seed=seed)
        cx, cy, _ = env.ground_truth_box()
        assert 0 < cx < env.intrinsics.width and 0 < cy < env.intrinsics.height


def test_hand_moves_pauses_and_releases_the_cup(env):
    env.reset(seed=3)
    zero = np.zeros(env.action_dim)
    steps = int(env.config.hand.pause_range[1] * env.control_freq) + 40  # past the first pause, into the first move
    start = env.cup_position
    for _ in range(steps):
        env.step(zero)
    moved = env.cup_position
    assert np.linalg.norm(moved - start) > 0.01
    # the weld keeps the cup where the hand holds it
    np.testing.assert_allclose(env.hand_rotation.T @ (env.cup_position - env.hand_position), [0, 0.067, 0], atol=2e-3)
    env.hand.pause()
    here = env.cup_position
    for _ in range(10):
        env.step(zero)
    assert np.linalg.norm(env.cup_position - here) < 2e-3
    assert env.hand_holds_cup
    hand_before = env.hand_position
    env.release()
    assert not env.hand_holds_cup
    for _ in range(10):
        env.step(zero)
    assert env.cup_position[2] < here[2] - 0.05  # nobody holds it: it falls
    assert np.linalg.norm(env.hand_position - hand_before) > 0.02  # the hand withdraws
    obs = env._get_observations()
    assert float(np.ravel(obs["hand_holds_cup"])[0]) == 0.0


def test_public_hand_geoms_and_cup_placed(env):
    import mujoco

    from robot_envs.scene import mat_to_quat

    env.reset(seed=3)
    m = env.sim.model._model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in env.hand_geom_ids]
    assert names == ["hand_palm", "hand_forearm"]
    assert not env.cup_placed and not env._check_success()  # in the operator's hand
    env.release()
    # stood upright on the target spot (object Y up), nobody holding it
    upright = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    addr = env._cup_qpos_addr
    env.sim.data._data.qpos[addr : addr + 3] = env.target_position
    env.sim.data._data.qpos[addr + 3 : addr + 7] = mat_to_quat(upright)
    env.sim.forward()
    assert env.cup_placed and env._check_success()
    env.sim.data._data.qpos[addr : addr + 3] = env.target_position + np.array([0.2, 0.0, 0.0])  # beside the spot
    env.sim.forward()
    assert not env.cup_placed


def test_pipeline_runs_on_any_camera(env):
    """The pipeline needs only the Camera protocol: a recorded frame gives the estimate the scene gives."""
    env.reset(seed=4)
    env.rgbd_renderer.invalidate_roi()
    frame = env.rgbd_renderer.render()

    class Recording:
        roi: Roi | None = None

        def render(self, roi: Roi | None = None):
            assert roi is None  # a recording has the full frame only
            return frame

        def invalidate_roi(self) -> None:
            self.roi = None

    class RecordedCamera:
        rgbd_renderer = Recording()
        intrinsics = env.intrinsics
        pose = env.camera_to_world()

        def camera_to_world(self):
            return self.pose

    pose = perceive(RecordedCamera(), use_roi=False)
    expected = env.perceive(use_roi=False)
    assert isinstance(pose, CupPose) and isinstance(expected, CupPose)
    np.testing.assert_array_equal(pose.position, expected.position)
    np.testing.assert_array_equal(pose.rotation, expected.rotation)
    with pytest.raises(ValueError, match="rng must be a numpy Generator when noise is enabled"):
        perceive(RecordedCamera(), noise=SensorNoise(enabled=True), use_roi=False)


def test_wrist_force_baseline_and_frames(env):
    env.reset(seed=1)
    zero = np.zeros(env.action_dim)
    for _ in range(20):
        env.step(zero)
    world = env.wrist_force("world")
    assert 1.0 < np.linalg.norm(world) < 2.5  # the gripper's own weight: about 1.5 N
    assert np.linalg.norm(env.wrist_force("eef")) == pytest.approx(np.linalg.norm(world))
    np.testing.assert_allclose(env.eef_rotation @ env.wrist_force("eef"), world, atol=1e-9)
    with pytest.raises(ValueError, match="frame"):
        env.wrist_force("base")  # type: ignore[arg-type]
    assert env.gripper_hand_distance > 0.05


def test_osc_moves_the_gripper(env):
    env.reset(seed=2)
    start = env.eef_position
    action = np.zeros(env.action_dim)
    action[0] = 0.5  # +x delta of the end effector
    for _ in range(20):
        env.step(action)
    assert env.eef_position[0] - start[0] > 0.05


def test_time_limit_is_a_truncation(env):
    env.reset(seed=0)
    old = env.horizon
    env.horizon = 3
    try:
        for i in range(3):
            _, _, done, info = env.step(np.zeros(env.action_dim))
            assert not done
            assert info["truncated"] == (i == 2)
        assert env.truncated
    finally:
        env.horizon = old


def test_roi_render_equals_the_full_frame_crop(env):
    env.reset(seed=4)
    full = env.rgbd_renderer.render()
    roi = Roi(250, 200, 120, 100)
    part = env.rgbd_renderer.render(roi)
    crop = full.rgb[200:300, 250:370].astype(int)
    assert np.mean(np.abs(part.rgb.astype(int) - crop) > 2) < 0.002
    np.testing.assert_allclose(part.depth, full.depth[200:300, 250:370], rtol=1e-4)
    # a window leaves nothing behind: the full frame and robosuite's own render are as before
    again = env.rgbd_renderer.render()
    np.testing.assert_array_equal(again.rgb, full.rgb)
    cam = env.config.camera
    robosuite_rgb = env.sim.render(cam.width, cam.height, camera_name=cam.name)[::-1]
    assert np.mean(np.abs(robosuite_rgb.astype(int) - full.rgb.astype(int)) > 2) < 0.002


@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noisy"])
def test_pipeline_on_rendered_frames(env, noise):
    for seed in range(100, 106):
        env.reset(seed=seed)
        pose = perceive(env, noise=SensorNoise(enabled=noise), rng=np.random.default_rng(seed), use_roi=False)
        assert isinstance(pose, CupPose), pose
        gx, gy, gtheta = env.ground_truth_box()
        assert math.hypot(pose.center[0] - gx, pose.center[1] - gy) < 1.5
        assert abs(pose.angle_deg - gtheta) < 1.5
        assert np.linalg.norm(pose.position - env.cup_position) < 0.005
        # the object's Y (cup axis) from Eq. (1), (3) against the ground truth
        assert pose.rotation[:, 1] @ env.cup_rotation[:, 1] > math.cos(math.radians(2.0))


def test_tracking_with_roi(env):
    env.reset(seed=9)
    zero = np.zeros(env.action_dim)
    first = env.perceive()
    assert isinstance(first, CupPose)
    assert env.rgbd_renderer.roi is not None
    for _ in range(5):
        for _ in range(4):
            env.step(zero)
        pose = env.perceive()
        assert isinstance(pose, CupPose), pose
        assert np.linalg.norm(pose.position - env.cup_position) < 0.006


@pytest.mark.parametrize(
    ("where", "expected"),
    [((1.3, 0.0, 1.2), "no cup-shaped"), ((0.05, 0.0, 2.6), "no cup-shaped")],
    ids=["beside the view", "above the view"],
)
def test_not_found_when_the_cup_is_out_of_view(env, where, expected):
    env.reset(seed=5)
    env.set_hand_position(where)
    u, v, _ = project(env.cup_position, env.intrinsics, env.camera_to_world())
    assert not (0 <= u < env.intrinsics.width and 0 <= v < env.intrinsics.height)
    result = env.perceive()
    assert isinstance(result, NotFound)
    assert not result
    assert expected in result.reason or "no dark region" in result.reason


def test_not_found_when_the_cup_is_partly_out_of_view(env):
    env.reset(seed=5)
    # the cup's centre 2 cm inside the image's right edge: half of it is cut off
    t = env.camera_to_world()
    depth = 0.9
    edge = back_project(env.intrinsics.width - 5.0, 300.0, depth, env.intrinsics, t)
    env.set_hand_position(edge - env.hand_rotation @ np.array([0.0, 0.067, 0.0]))
    result = env.perceive(noise=SensorNoise())
    assert isinstance(result, NotFound), result


def test_invalid_configs_raise():
    with pytest.raises(ValueError, match="camera size"):
        CameraConfig(width=0)
    with pytest.raises(ValueError, match="fovy"):
        CameraConfig(fovy_deg=0.0)
    with pytest.raises(ValueError, match="look_at"):
        CameraConfig(position=(0, 0, 1), look_at=(0, 0, 1))
    with pytest.raises(ValueError, match="radius"):
        CupConfig(radius=0.06)
    with pytest.raises(ValueError, match="region_low"):
        HandConfig(region_low=(1, 0, 0), region_high=(0, 0, 0))
    with pytest.raises(ValueError, match="arm_controller"):
        SceneConfig(arm_controller="TELEPORT")


def test_rotation_vector_is_scipys():
    from scipy.spatial.transform import Rotation

    from robot_envs.scene import rotation_vector

    rots = Rotation.random(500, random_state=0)
    for rot, vec in zip(rots.as_matrix(), rots.as_rotvec(), strict=True):
        np.testing.assert_allclose(rotation_vector(rot), vec, atol=1e-9)
    np.testing.assert_allclose(rotation_vector(np.eye(3)), 0.0, atol=1e-12)


def test_step_observations_are_the_state_the_step_ends_in(env):
    env.reset(seed=1)
    action = np.zeros(env.action_dim)
    action[0] = 0.5
    for _ in range(3):
        obs, *_ = env.step(action)
        np.testing.assert_array_equal(obs["robot0_eef_pos"], env.eef_position)
        np.testing.assert_array_equal(obs["cup_pos"], env.cup_position)


def test_gripper_grasps_and_carries_the_cup(handover_scene):
    # a scripted side grasp with OSC_POSE: the cup's size and friction suit the Robotiq 85
    from robot_envs.perception.geometry import rot_y
    from robot_envs.scene import rotation_vector

    scene = handover_scene(SceneConfig(hand=HandConfig(n_moves=0, tilt_range_deg=(0, 0), yaw_range_deg=(0, 0))))
    scene.reset(seed=0)
    scene.hand.hold()
    target_rot = rot_y(-math.pi / 2) @ scene.eef_rotation  # approach along +x, away from the robot
    cup = scene.cup_position

    def act(target, grip):
        a = np.zeros(scene.action_dim)
        a[:3] = np.clip((target - scene.eef_position) / 0.05 * 0.8, -1, 1)
        a[3:6] = np.clip(rotation_vector(target_rot @ scene.eef_rotation.T) / 0.5, -1, 1)
        a[6] = grip
        return a

    for _ in range(120):
        scene.step(act(cup - np.array([0.15, 0, 0]), -1))
    for _ in range(60):
        scene.step(act(cup, -1))
    assert np.linalg.norm(scene.eef_position - cup) < 0.01
    baseline = np.linalg.norm(scene.wrist_force())
    assert baseline < 2.5  # fingers open around the cup, nothing touching
    for _ in range(30):
        scene.step(act(cup, 1))
    assert scene.cup_grasped
    assert np.linalg.norm(scene.wrist_force()) > baseline + 3.0  # the operator still holds it: the wrist feels it
    scene.release()
    for _ in range(100):
        scene.step(act(cup + np.array([-0.1, 0, 0.05]), 1))
    assert scene.cup_grasped
    assert scene.cup_position[2] > cup[2] - 0.03  # carried, not dropped
    # after the release the wrist carries the cup's weight as well
    assert np.linalg.norm(scene.wrist_force()) == pytest.approx(baseline + 9.81 * scene.config.cup.mass, abs=0.6)


def test_osc_position_control_and_two_scenes_in_one_process(env):
    env.reset(seed=11)
    before = env.rgbd_renderer.render().rgb
    scene = CupHandoverScene(SceneConfig(arm_controller="OSC_POSITION"))
    try:
        scene.reset(seed=11)
        np.testing.assert_array_equal(scene.rgbd_renderer.render().rgb, before)  # same scene, other controller
        np.testing.assert_array_equal(env.rgbd_renderer.render().rgb, before)  # each renders in its own context
        scene.reset(seed=0)
        assert scene.action_dim == 4  # dx, dy, dz, grip
        start = scene.eef_position
        for _ in range(20):
            scene.step(np.array([0.5, 0.0, 0.0, -1.0]))
        assert scene.eef_position[0] - start[0] > 0.05
    finally:
        scene.close()
    np.testing.assert_array_equal(env.rgbd_renderer.render().rgb, before)


def test_not_found_when_occluded_or_without_depth(env):
    from robot_envs.perception import DarkCupDetector, Frame, PipelineConfig, depth_at_center, estimate_pose, size_check

    env.reset(seed=6)
    frame = env.rgbd_renderer.render()
    cfg = PipelineConfig()
    k, t = env.intrinsics, env.camera_to_world()

    def accept(box, frame=frame):
        z = depth_at_center(frame, box, cfg.depth_band, cfg.max_depth)
        return z.reason if isinstance(z, NotFound) else size_check(box, z, k, cfg)

    box = DarkCupDetector().detect(frame.rgb, accept=accept)
    assert not isinstance(box, NotFound)
    # an occluder (grey, like the wall) over the lower half of the cup
    occluded = frame.rgb.copy()
    u, v = (int(x) for x in box.center)
    occluded[v:, u - 40 : u + 40] = 128
    result = DarkCupDetector().detect(occluded, accept=accept)
    assert isinstance(result, NotFound), result
    # no depth return at the cup (beyond the range)
    far = Frame(rgb=frame.rgb, depth=np.full_like(frame.depth, 10.0), roi=frame.roi)
    result = estimate_pose(far, box, k, t, cfg)
    assert isinstance(result, NotFound)
    assert "no valid depth" in result.reason


def test_culled_render_is_the_same_image_with_the_gripper_in_view(env):
    # the window's frustum culling hides geoms that cannot reach its pixels: nothing else may change
    import dataclasses

    from robot_envs.perception import renderer as rmod

    env.reset(seed=3)
    action = np.zeros(env.action_dim)
    renderer = env.rgbd_renderer
    full_quality = renderer.quality
    assert full_quality.cull  # the scene's default
    hidden = []
    real_cull = rmod.cull_outside

    def counting(scn, win, k):
        hidden.append(real_cull(scn, win, k))
        return hidden[-1]

    try:
        rmod.cull_outside = counting
        for step in range(60):  # the gripper comes into the cup's window on its way there
            action[:3] = np.clip((env.cup_position - np.array([0.12, 0.0, 0.0]) - env.eef_position) / 0.05, -1, 1)
            env.step(action)
            if step % 15 != 14:
                continue
            pose = env.perceive()
            assert isinstance(pose, CupPose), pose
            tiles = [Roi(u, v, 160, 120) for u in range(0, 640, 160) for v in range(0, 480, 120)]
            for roi in [renderer.roi, None, *tiles]:
                culled = renderer.render(roi)
                renderer.quality = dataclasses.replace(full_quality, cull=False)
                try:
                    plain = renderer.render(roi)
                finally:
                    renderer.quality = full_quality
                np.testing.assert_array_equal(culled.rgb, plain.rgb)
                np.testing.assert_array_equal(culled.depth, plain.depth)
    finally:
        rmod.cull_outside = real_cull
    assert min(hidden) >= 1  # the windows left geoms out (the test compares something)
    assert np.linalg.norm(env.eef_position - env.cup_position) < 0.2  # and the gripper came close


def test_controller_hold_tracks_the_same_motion(handover_scene):
    # robosuite's controllers on every 5th physics substep (the default) against every substep
    paths = {}
    for every in (1, 5):
        scene = handover_scene(SceneConfig(control_every=every))
        scene.reset(seed=2)
        action = np.zeros(scene.action_dim)
        path = []
        for i in range(40):
            action[:3] = (0.5, -0.3, 0.2) if i < 20 else (-0.2, 0.4, -0.3)
            scene.step(action)
            path.append(scene.eef_position)
        paths[every] = np.array(path)
    moved = np.linalg.norm(paths[1][-1] - paths[1][0])
    assert moved > 0.05
    assert np.abs(paths[5] - paths[1]).max() < 0.003  # metres, over a path of several cm
    with pytest.raises(ValueError, match="control_every"):
        SceneConfig(control_every=0)
