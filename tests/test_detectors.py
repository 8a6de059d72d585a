"""Detectors of a cup of any offered colour, and objects in view that look like it."""

import numpy as np
import pytest

pytest.importorskip("robosuite")
pytest.importorskip("cv2")

from robot_envs import CupConfig, SceneConfig
from robot_envs.perception import (
    ColourCupDetector,
    DarkCupDetector,
    NotFound,
    PipelineConfig,
    detector_for_colour,
    perceive,
)
from robot_envs.scene import Distractor, look_alikes

RED = (0.75, 0.08, 0.06, 1.0)
BLUE = (0.10, 0.20, 0.80, 1.0)
ORANGE = (0.90, 0.45, 0.05, 1.0)  # near the operator's skin in hue (24 degrees), told apart by its saturation
SHELF_CUP = np.array([0.45, -0.25, 1.20])  # the look-alike nearest the camera


def test_detector_for_colour_picks_by_the_cups_colour():
    assert isinstance(detector_for_colour(CupConfig().rgba), DarkCupDetector)
    red = detector_for_colour(RED)
    assert isinstance(red, ColourCupDetector) and red.hue_deg == pytest.approx(1.5, abs=0.5)
    assert detector_for_colour(BLUE).hue_deg == pytest.approx(231.4, abs=0.5)
    with pytest.raises(ValueError, match=r"no colour detector for a cup of rgb \(0.8, 0.8, 0.8\).*own CupDetector"):
        detector_for_colour((0.8, 0.8, 0.8, 1.0))


def test_bad_detector_and_distractor_settings_are_refused():
    with pytest.raises(ValueError, match="hue_tolerance_deg"):
        ColourCupDetector(hue_tolerance_deg=120.0)
    with pytest.raises(ValueError, match="unknown distractor shape 'cone'; accepted: box, cylinder, sphere"):
        Distractor("cone", (0.1,), (0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="a box takes 3 sizes"):
        Distractor("box", (0.1, 0.1), (0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="workspace must be"):
        PipelineConfig(workspace=((0.0, 0.0, 1.0), (0.1, -0.1, 1.2)))


def _finds_the_cup(scene, seeds=(2000, 2001, 2002), within: float = 0.003) -> None:
    for seed in seeds:
        scene.reset(seed=seed)
        pose = scene.perceive(use_roi=False)
        assert pose, pose.reason
        assert np.linalg.norm(pose.position - scene.cup_position) < within


@pytest.mark.parametrize("rgba", [RED, BLUE, ORANGE], ids=["red", "blue", "orange"])
def test_a_cup_of_another_colour_is_found_by_its_colour(rgba, handover_scene):
    scene = handover_scene(SceneConfig(cup=CupConfig(rgba=rgba)))
    assert isinstance(scene.cup_detector, ColourCupDetector)
    _finds_the_cup(scene)
    # the paper's dark-pixel rule does not see it
    missed = perceive(scene, detector=DarkCupDetector(), config=PipelineConfig(), use_roi=False)
    assert isinstance(missed, NotFound) and "dark" in missed.reason


def test_look_alikes_outside_the_operators_space_are_not_taken_for_the_cup(handover_scene):
    scene = handover_scene(SceneConfig(distractors=look_alikes()))
    for seed in (2000, 2001):
        scene.reset(seed=seed)
        # a cup-sized dark cylinder nearer the camera is the largest candidate: with no workspace, it is taken
        fooled = perceive(scene, detector=scene.cup_detector, config=PipelineConfig(), use_roi=False)
        assert fooled and np.linalg.norm(fooled.position - SHELF_CUP) < 0.01
        pose = scene.perceive(use_roi=False)
        assert pose and np.linalg.norm(pose.position - scene.cup_position) < 0.003
    # the cup out of view: nothing is found, and the look-alike is named as what was refused
    scene.set_hand_position((0.1, 0.0, 2.5))  # above the image
    missing = scene.perceive(use_roi=False)
    assert isinstance(missing, NotFound) and "outside the workspace" in missing.reason


@pytest.mark.expensive
def test_the_scripted_handover_succeeds_with_a_red_cup_among_look_alikes(handover_episode):
    import dataclasses

    from robot_envs.episode import EpisodeConfig, Outcome

    default = EpisodeConfig()
    scene = dataclasses.replace(default.scene, cup=CupConfig(rgba=RED), distractors=look_alikes(RED))
    episode = handover_episode(dataclasses.replace(default, scene=scene))
    assert episode.run(seed=11) is Outcome.SUCCESS, episode.outcome_reason


@pytest.mark.parametrize("max_value", [1, 60, 255])
def test_dark_mask_is_every_channel_below_the_threshold(max_value):
    rng = np.random.default_rng(max_value)
    rgb = rng.integers(0, 256, (37, 51, 3), dtype=np.uint8)
    rgb[:5, :5] = max_value - 1  # at the edge of the range
    mask = DarkCupDetector(max_value=max_value).mask(rgb[:, 3:])  # a non-contiguous view, as a window's crop is
    assert mask.dtype == np.uint8
    np.testing.assert_array_equal(mask, (rgb[:, 3:].max(axis=2) < max_value).astype(np.uint8))


@pytest.mark.parametrize("condition", ["grey-cup", "white-cup", "two-colour-cup", "grey-look-alikes"])
def test_a_cup_of_any_colour_is_found_by_its_shape_and_depth(condition, handover_scene):
    from robot_envs.perception import ShapeCupDetector, detector_for_colour
    from robot_envs.settings import CONDITIONS

    config = CONDITIONS[condition]
    with pytest.raises(ValueError, match="no colour detector"):
        detector_for_colour(config.cup.rgba)  # no colour rule tells it from the grey room
    scene = handover_scene(config)
    assert isinstance(scene.cup_detector, ShapeCupDetector)
    _finds_the_cup(scene)


def test_the_shape_detector_needs_the_operators_space():
    from robot_envs.episode import EpisodeConfig
    from robot_envs.perception import PipelineConfig, ShapeCupDetector
    from robot_envs.perception.camera import Frame, Roi
    from robot_envs.perception.geometry import CameraIntrinsics, look_at_extrinsic
    from robot_envs.perception.pipeline import _where

    frame = Frame(rgb=np.zeros((4, 4, 3), np.uint8), depth=np.ones((4, 4), np.float32), roi=Roi(0, 0, 4, 4))
    k = CameraIntrinsics(fx=4.0, fy=4.0, cx=2.0, cy=2.0, width=4, height=4)
    t = look_at_extrinsic(np.array([0.0, -1.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"PipelineConfig\.workspace must be set"):
        _where(frame, k, t, PipelineConfig(), ShapeCupDetector())
    inside = _where(frame, k, t, PipelineConfig(workspace=((-1.0, -0.1, 0.0), (1.0, 0.1, 2.0))), ShapeCupDetector())
    assert inside is not None and inside.all()  # every pixel's point, a metre in front, lies in the box
    # a grey cup's episode is accepted once it is found by its shape
    grey = SceneConfig(cup=CupConfig(rgba=(0.55, 0.55, 0.55, 1.0)))
    with pytest.raises(ValueError, match=r"scene\.cup\.rgba"):
        EpisodeConfig(scene=grey)
    EpisodeConfig(scene=SceneConfig(cup=grey.cup, detector="shape", depth_edge=0.05))
    with pytest.raises(ValueError, match="band_rgba must be a tuple of 4"):
        CupConfig(band_rgba=(1.0, 0.0, 0.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="band_rgba must be 4 numbers"):
        CupConfig(band_rgba=(1.0, 0.0, 0.0, 2.0))


def _dark_cup_image(bump: tuple[int, int] | None) -> np.ndarray:
    # a white image with a black upright body 26 px wide and 46 px tall, and a 7 px slab on its right over rows
    # bump[0]..bump[1] (a handle seen end-on, as thick as the opening keeps)
    rgb = np.full((120, 120, 3), 255, np.uint8)
    rgb[37:83, 47:73] = 0
    if bump is not None:
        rgb[bump[0] : bump[1], 73:80] = 0
    return rgb


@pytest.mark.parametrize("bump", [(47, 75), (44, 76)])  # the handle over 60 % and 70 % of the body's length
def test_a_handle_seen_end_on_is_left_out_of_the_body(bump):
    plain = DarkCupDetector().detect(_dark_cup_image(None))
    assert not isinstance(plain, NotFound)
    assert plain.size[1] == pytest.approx(26.0, abs=0.5) and plain.handle_side == 0
    found = DarkCupDetector(bump_ratio=1.15).detect(_dark_cup_image(bump))
    assert not isinstance(found, NotFound)
    length, width = found.size
    # the body's box, within a pixel (the bump tilts the region's principal axes by a few degrees)
    assert width == pytest.approx(26.0, abs=1.0) and length == pytest.approx(46.0, abs=1.0)
    np.testing.assert_allclose(found.center, plain.center, atol=1.0)
    assert found.handle_side != 0  # the slab is the handle: its side is known
    # without the bump rule, the slab is the body's: the box 7 px wider (or, over 60 % of it, too little filled)
    wide = DarkCupDetector().detect(_dark_cup_image(bump))  # off by default: a black gripper is such a bump too
    assert isinstance(wide, NotFound) or wide.size[1] == pytest.approx(33.0, abs=0.5)
    with pytest.raises(ValueError, match="bump_ratio must be above 1 or None"):
        DarkCupDetector(bump_ratio=1.0)
