"""The camera only observes: the scene is laid out in world coordinates, and any camera that sees the operator works."""

import dataclasses

import numpy as np
import pytest

pytest.importorskip("robosuite")
pytest.importorskip("cv2")

from benchmarks.table2 import rotation_angle_deg
from robot_envs import CameraConfig, SceneConfig
from robot_envs.episode import EpisodeConfig
from robot_envs.scene import LEFT_CAMERA as LEFT
from robot_envs.scene import UPRIGHT_CUP_IN_WORLD

RIGHT = CameraConfig()  # the default, at the robot's right side (-y)


def _episode_config(camera: CameraConfig) -> EpisodeConfig:
    """The default episode with this camera."""
    default = EpisodeConfig()
    return dataclasses.replace(default, scene=dataclasses.replace(default.scene, camera=camera))


@pytest.fixture(scope="module")
def scenes(handover_scene):
    return {"right": handover_scene(SceneConfig(camera=RIGHT)), "left": handover_scene(SceneConfig(camera=LEFT))}


def test_the_layout_does_not_depend_on_the_camera(scenes):
    for seed in (3, 40):
        right, left = scenes["right"], scenes["left"]
        right.reset(seed=seed)
        left.reset(seed=seed)
        np.testing.assert_allclose(left.cup_position, right.cup_position, atol=1e-12)
        np.testing.assert_allclose(left.cup_rotation, right.cup_rotation, atol=1e-12)
        np.testing.assert_allclose(left.hand_position, right.hand_position, atol=1e-12)
    # upright, the cup's axis is world +z and its handle points away from the robot (+x)
    np.testing.assert_array_equal(UPRIGHT_CUP_IN_WORLD[:, 1], [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(UPRIGHT_CUP_IN_WORLD[:, 2], [1.0, 0.0, 0.0])


def test_the_configs_camera_pose_is_the_scenes(scenes):
    for name, cam in (("right", RIGHT), ("left", LEFT)):
        np.testing.assert_allclose(cam.extrinsic, scenes[name].camera_to_world(), atol=1e-9)


@pytest.mark.parametrize(
    ("position", "look_at", "reason"),
    [
        ((0.05, -0.3, 1.30), (0.05, 0.0, 1.30), "only 0.11 m in front of the camera"),
        ((0.05, -0.95, 1.30), (0.05, -2.0, 1.30), "behind the camera"),
        ((0.05, -0.95, 1.30), (0.9, 0.0, 1.30), "outside the 640x480 image"),
    ],
)
def test_a_camera_that_does_not_see_the_operator_is_refused(position, look_at, reason):
    with pytest.raises(ValueError, match="does not see the whole operator region") as info:
        SceneConfig(camera=CameraConfig(position=position, look_at=look_at))
    assert reason in str(info.value) and "Move or turn the camera" in str(info.value)


def test_the_pipeline_finds_the_cup_and_its_side_from_either_camera(scenes):
    for name, side in (("right", 1), ("left", -1)):
        scene = scenes[name]
        for seed in (2000, 2001, 2002, 2003):
            scene.reset(seed=seed)
            pose = scene.perceive(use_roi=False)
            assert pose, pose.reason
            assert pose.box.handle_side == side  # the handle shows on the axis's right from the front, left from behind
            assert np.linalg.norm(pose.position - scene.cup_position) < 0.005
            axis = float(pose.rotation[:, 1] @ scene.cup_rotation[:, 1])
            assert np.degrees(np.arccos(min(1.0, axis))) < 2.0
            # the turn about the cup's own axis (+-20 degrees) is not seen; half a turn would be
            assert rotation_angle_deg(pose.rotation, scene.cup_rotation) < 25.0


def test_the_robot_tracks_the_cup_alike_from_either_camera(handover_episode):
    # with the cup laid out from the camera, the left camera put the operator's hand into the robot at the first tick
    paths = {}
    for name, camera in (("right", RIGHT), ("left", LEFT)):
        episode = handover_episode(_episode_config(camera))
        episode.reset(seed=3)
        ticks = [episode.tick() for _ in range(100)]  # 5 s at 20 Hz: tracking the moving cup
        assert not episode.done and not episode.hand_contact
        assert all(k.found for k in ticks)
        paths[name] = np.array([k.gripper_pos for k in ticks])
    # the camera only observes: the two estimates differ by the views' sub-millimetre errors, which the stepped
    # servo turns into different steps now and then (measured 6.7 mm with robosuite's controllers on every physics
    # substep, 10.8 mm with the scene's default hold; the arm lags its set-point by up to 3.5 cm either way)
    assert np.abs(paths["left"] - paths["right"]).max() < 0.015


@pytest.mark.expensive
@pytest.mark.parametrize("camera", ["right", "left"])
def test_the_scripted_handover_succeeds_with_the_camera_on_either_side(camera, handover_episode):
    from robot_envs.episode import Outcome

    episode = handover_episode(_episode_config(RIGHT if camera == "right" else LEFT))
    assert episode.run(seed=11) is Outcome.SUCCESS, episode.outcome_reason
    assert not episode.hand_contact
