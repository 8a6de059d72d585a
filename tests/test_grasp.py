"""The grasp frame (approach perpendicular to the cup's axis) and the controller's turned servo axes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_envs.control import ForceConfig, GraspConfig, HandoverConfig, HandoverController, Phase, ServoConfig
from robot_envs.control.grasp import approach_direction, grasp_frame, servo_frame
from robot_envs.perception.geometry import ToolOffset, rot_y, tracking_point

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


def _tilted_axis(tilt_deg: float) -> np.ndarray:
    return rot_y(-math.radians(tilt_deg)) @ Z


@pytest.mark.parametrize("tilt", [-35.0, -10.0, 0.0, 20.0, 35.0])
def test_the_approach_is_perpendicular_to_the_cup_axis_and_nearest_forward(tilt: float) -> None:
    axis = _tilted_axis(tilt)
    a = approach_direction(axis, X)
    assert abs(float(a @ axis)) < 1e-12
    assert float(np.linalg.norm(a)) == pytest.approx(1.0)
    # the perpendicular nearest +x is +x turned by the tilt, in the x-z plane
    assert math.degrees(math.acos(float(a @ X))) == pytest.approx(abs(tilt), abs=1e-9)
    assert abs(a[1]) < 1e-12
    # the sign of the axis does not matter
    np.testing.assert_allclose(approach_direction(-axis, X), a, atol=1e-12)


def test_the_approach_stays_within_reach() -> None:
    a = approach_direction(_tilted_axis(60.0), X, max_tilt_deg=45.0)
    assert math.degrees(math.acos(float(a @ X))) == pytest.approx(45.0)
    # turned toward the perpendicular, not away from it
    assert np.sign(a[2]) == np.sign(approach_direction(_tilted_axis(60.0), X, 90.0)[2])
    # an axis along the approach: forward itself
    np.testing.assert_allclose(approach_direction(X, X), X)


@pytest.mark.parametrize("bad", [np.zeros(3), np.array([np.nan, 0, 1]), np.ones(2)])
def test_bad_axes_are_refused(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="cup_axis"):
        approach_direction(bad, X)
    with pytest.raises(ValueError, match="max_tilt_deg"):
        approach_direction(Z, X, max_tilt_deg=120.0)


@pytest.mark.parametrize("tilt", [-35.0, 0.0, 25.0])
def test_the_grasp_frame_closes_the_fingers_on_the_cups_sides(tilt: float) -> None:
    axis = _tilted_axis(tilt)
    a = approach_direction(axis, X)
    g = grasp_frame(a, axis, closing_hint=Y)
    np.testing.assert_allclose(g.T @ g, np.eye(3), atol=1e-12)
    assert np.linalg.det(g) == pytest.approx(1.0)
    np.testing.assert_allclose(g[:, 2], a, atol=1e-12)  # Z: the approach
    assert abs(float(g[:, 0] @ axis)) < 1e-12  # X, the closing axis, perpendicular to the cup's axis
    assert float(g[:, 0] @ Y) > 0.99  # on the hint's side
    # with no tilt it is the level side grasp: X along y, Y up, Z along +x
    if tilt == 0.0:
        np.testing.assert_allclose(g, np.column_stack([Y, Z, X]), atol=1e-12)


def test_eq5_tracking_point_lies_along_the_approach() -> None:
    axis = _tilted_axis(30.0)
    g = grasp_frame(approach_direction(axis, X), axis, Y)
    centre = np.array([0.1, 0.0, 1.2])
    d, _ = tracking_point(centre, g, ToolOffset(flange_to_gripper=0.0, gripper_to_object=-0.01))
    np.testing.assert_allclose(d - centre, 0.01 * g[:, 2], atol=1e-12)


def test_the_servo_frame_puts_the_approach_on_the_servos_approach_axis() -> None:
    g = grasp_frame(approach_direction(_tilted_axis(20.0), X), _tilted_axis(20.0), Y)
    for ax in (0, 1, 2):
        f = servo_frame(g, ax)
        np.testing.assert_allclose(f[:, ax], g[:, 2])
        assert np.linalg.det(f) == pytest.approx(1.0)
    np.testing.assert_allclose(servo_frame(np.column_stack([Y, Z, X]), 0), np.eye(3), atol=1e-12)


def _controller(grasp: GraspConfig | None = None) -> HandoverController:
    force = ForceConfig(force_baseline=(0.0, 0.0, 0.0))
    cfg = HandoverConfig(force=force) if grasp is None else HandoverConfig(force=force, grasp=grasp)
    return HandoverController((0.0, 0.3, 1.0), cfg, ServoConfig(approach_axis=0, still_time=0.0))


def test_a_turned_servo_moves_along_the_turned_axes() -> None:
    tilt = 30.0
    axis = _tilted_axis(tilt)
    frame = servo_frame(grasp_frame(approach_direction(axis, X), axis, Y), 0)
    ctl = _controller()
    ctl.set_frame(frame)
    gripper = np.array([0.0, 0.0, 1.0])
    obj = gripper + 0.2 * frame[:, 0]  # straight ahead along the turned approach: aligned already
    moved = np.zeros(3)
    for k in range(40):
        out = ctl.step(0.05 * k, obj, gripper + moved, np.zeros(3))
        moved = moved + out.delta
    assert ctl.phase in (Phase.APPROACH, Phase.SEEK_CONTACT)
    # every displacement lies along the turned approach: no lateral motion in world x-z
    assert float(np.linalg.norm(moved)) > 0.05
    np.testing.assert_allclose(moved / np.linalg.norm(moved), frame[:, 0], atol=1e-9)


def test_fz_is_the_horizontal_part_of_a_tilted_approach() -> None:
    axis = _tilted_axis(35.0)
    frame = servo_frame(grasp_frame(approach_direction(axis, X), axis, Y), 0)
    ctl = _controller()
    ctl.set_frame(frame)
    np.testing.assert_allclose(ctl.fz_direction, X, atol=1e-12)
    # the cup's weight alone (straight down) reads no Fz
    out = ctl.step(0.0, None, np.zeros(3), np.array([0.0, 0.0, -1.5]))
    assert out.fz == pytest.approx(0.0, abs=1e-12)
    ctl.reset()
    np.testing.assert_allclose(ctl.frame, np.eye(3))


@pytest.mark.parametrize("bad", [np.eye(2), np.full((3, 3), np.nan), 2.0 * np.eye(3), np.diag([1.0, 1.0, -1.0])])
def test_the_servo_frame_must_be_a_rotation(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="servo frame"):
        _controller().set_frame(bad)


def _seek_contact(ctl: HandoverController, obj: np.ndarray, gripper: np.ndarray) -> float:
    # no force until the servo seeks contact (the gripper does not move: the set-point's steps are not applied)
    t = 0.0
    while ctl.phase is not Phase.SEEK_CONTACT:
        ctl.step(t, obj, gripper, np.zeros(3))
        t += 0.05
        assert t < 5.0, ctl.phase
    return t


def test_contact_presses_on_when_the_operator_does_not_push() -> None:
    ctl = _controller(GraspConfig(press_distance=0.01, press_after=0.5, press_speed=0.01))
    gripper = np.array([0.0, 0.0, 1.0])
    obj = gripper + np.array([0.005, 0.0, 0.0])
    t = _seek_contact(ctl, obj, gripper)
    ctl.step(t, obj, gripper, np.array([-0.8, 0.0, 0.0]))  # first contact (0.8 N >= touch 0.5 N)
    assert ctl.phase is Phase.CONTACT
    pressed = np.zeros(3)
    for _ in range(60):
        t += 0.05
        out = ctl.step(t, obj, gripper + pressed, np.array([-0.8, 0.0, 0.0]))
        pressed = pressed + out.delta
    # held for press_after, then pressed on along the approach, by press_distance at most
    assert pressed[0] == pytest.approx(0.01)
    assert np.allclose(pressed[1:], 0.0)
    # without press_distance (the paper's rule) it holds for the operator's push
    ctl = _controller()
    t = _seek_contact(ctl, obj, gripper)
    ctl.step(t, obj, gripper, np.array([-0.8, 0.0, 0.0]))
    assert ctl.phase is Phase.CONTACT
    outs = [ctl.step(t + 0.05 * k, obj, gripper, np.array([-0.8, 0.0, 0.0])) for k in range(1, 60)]
    assert all(np.allclose(o.delta, 0.0) for o in outs)


def test_seeking_contact_creeps_on_when_the_push_ended_short_of_the_palm() -> None:
    # the gripper at the tracking point, the operator's push over, no touch: it creeps on along the approach
    grasp = GraspConfig(grasp_tolerance=0.025, press_distance=0.01, press_after=0.5, press_speed=0.01)
    ctl = _controller(grasp)
    gripper = np.array([0.0, 0.0, 1.0])
    obj = gripper + np.array([0.005, 0.0, 0.0])
    t = _seek_contact(ctl, obj, gripper)
    moved, notes = np.zeros(3), []
    for _ in range(80):
        t += 0.05
        out = ctl.step(t, obj, gripper + moved, np.zeros(3))
        moved, notes = moved + out.delta, [*notes, out.reason]
    assert ctl.phase is Phase.SEEK_CONTACT
    # past the tracking point (5 mm ahead), by press_distance at most, and held there; the servo alone stops at it
    assert 0.005 + 0.005 < moved[0] <= 0.005 + 0.01 + 1e-9
    assert np.allclose(moved[1:], 0.0)
    assert any("creeping on" in n for n in notes)
    # first contact ends the creep: CONTACT holds
    out = ctl.step(t + 0.05, obj, gripper + moved, np.array([-0.8, 0.0, 0.0]))
    assert ctl.phase is Phase.CONTACT and np.allclose(out.delta, 0.0)
    # without press_distance (the paper's rule) the servo stops at the tracking point and waits
    ctl, moved = _controller(GraspConfig(grasp_tolerance=0.025)), np.zeros(3)
    t = _seek_contact(ctl, obj, gripper)
    for _ in range(80):
        t += 0.05
        moved = moved + ctl.step(t, obj, gripper + moved, np.zeros(3)).delta
    assert moved[0] <= 0.005 + 1e-6


# ---------------------------------------------------------------- in the scene


def _tilted_episode(tilt: float, orient: bool = True):
    from robot_envs.episode import EpisodeConfig, HandoverEpisode
    from robot_envs.scene import HandConfig, SceneConfig

    scene = SceneConfig(horizon=1200, hand=HandConfig(n_moves=0, tilt_range_deg=(tilt, tilt)))
    return HandoverEpisode(EpisodeConfig(scene=scene, orient_to_cup=orient))


@pytest.mark.parametrize("tilt", [-35.0, 35.0])
def test_the_gripper_turns_perpendicular_to_a_tilted_cup(tilt: float) -> None:
    ep = _tilted_episode(tilt)
    try:
        ep.reset(seed=4)
        for _ in range(40):
            ep.tick()
        true_axis = ep.scene.cup_rotation[:, 1]
        commanded = ep.grasp_orientation
        # the approach (grip-site Z) perpendicular to the cup's true axis, the fingers closing across it
        assert abs(math.degrees(math.asin(abs(float(commanded[:, 2] @ true_axis))))) < 3.0
        assert abs(float(commanded[:, 0] @ true_axis)) < math.sin(math.radians(3.0))
        # tilted by the cup's tilt, within the perception's error, and reached by the arm
        pitch = math.degrees(math.acos(float(commanded[:, 2] @ X)))
        assert pitch == pytest.approx(abs(tilt), abs=4.0)
        reached = ep.scene.eef_rotation[:, 2]
        assert math.degrees(math.acos(min(1.0, float(reached @ commanded[:, 2])))) < 5.0
        # the servo approaches along the gripper's Z; the controller moves in that frame
        np.testing.assert_allclose(ep.servo_frame[:, 0], commanded[:, 2])
        np.testing.assert_allclose(ep.controller.frame, ep.servo_frame)
        # the tracking point D (Eq. 5) lies grasp_depth past the estimated centre along the approach
        assert ep.estimate is not None and ep.cup_axis_estimate is not None
        assert float(np.linalg.norm(ep.estimate - ep.scene.cup_position)) < 0.03
    finally:
        ep.close()


def test_the_fixed_side_grasp_ignores_the_tilt() -> None:
    ep = _tilted_episode(35.0, orient=False)
    try:
        ep.reset(seed=4)
        for _ in range(40):
            ep.tick()
        np.testing.assert_allclose(ep.servo_frame, np.eye(3))
        assert ep.cup_axis_estimate is None
        assert float(ep.grasp_orientation[:, 2] @ X) > 0.99
    finally:
        ep.close()


@pytest.mark.expensive
@pytest.mark.parametrize("tilt", [-35.0, 35.0])
def test_a_cup_tilted_35_degrees_is_handed_over(tilt: float) -> None:
    from robot_envs.episode import Outcome

    ep = _tilted_episode(tilt)
    try:
        for seed in (1, 2):
            assert ep.run(seed=seed) is Outcome.SUCCESS, (seed, ep.outcome_reason)
            assert not ep.hand_contact
            assert ep.peak_force < 30.0
            assert ep.scene.cup_placed
    finally:
        ep.close()


def test_grasp_slack_accepts_an_estimate_ahead_along_the_approach_only() -> None:
    def grips(slack: float, error: np.ndarray) -> bool:
        ctl = _controller(GraspConfig(grasp_tolerance=0.025, grasp_slack=slack))
        gripper = np.array([0.0, 0.0, 1.0])
        t = _seek_contact(ctl, gripper + np.array([0.01, 0.0, 0.0]), gripper)
        ctl.step(t, gripper + error, gripper, np.array([-3.5, 0.0, 0.0]))  # 3.5 N along the approach
        return ctl.phase is Phase.GRIP

    ahead = np.array([0.04, 0.0, 0.0])  # the kept estimate 4 cm ahead: the operator pushed the hidden cup in
    assert not grips(0.0, ahead)
    assert grips(0.02, ahead)
    assert not grips(0.02, np.array([-0.04, 0.0, 0.0]))  # behind the gripper: no slack
    assert not grips(0.02, np.array([0.0, 0.04, 0.0]))  # beside it: no slack either
    assert not grips(0.02, np.array([0.07, 0.0, 0.0]))  # beyond tolerance + slack
