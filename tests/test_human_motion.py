"""A person's reach (robot_envs.hand.HumanMotion): minimum-jerk path, sway and tremor, the two offer modes."""

from __future__ import annotations

import types

import numpy as np
import pytest

from robot_envs.hand import HandScript, HumanMotion, Oscillation, minimum_jerk
from robot_envs.operator import OperatorConfig, ScriptedOperator

LOW, HIGH = np.array([-0.04, -0.14, 1.06]), np.array([0.16, 0.14, 1.26])
REST = np.array([0.30, 0.08, 1.00])
DT = 0.002


def _script(seed: int, motion: HumanMotion | None = None) -> HandScript:
    return HandScript.human(np.random.default_rng(seed), motion or HumanMotion(), LOW, HIGH, REST)


def _trace(script: HandScript, seconds: float) -> np.ndarray:
    out = []
    for _ in range(round(seconds / DT)):
        out.append(script.position())
        script.advance(DT)
    return np.array(out)


def test_minimum_jerk_profile() -> None:
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0 and minimum_jerk(0.5) == pytest.approx(0.5)
    assert minimum_jerk(-1.0) == 0.0 and minimum_jerk(2.0) == 1.0
    a = np.linspace(0.0, 1.0, 1001)
    s = np.array([minimum_jerk(x) for x in a])
    assert np.all(np.diff(s) >= 0)
    v = np.gradient(s, a)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3  # at rest at both ends
    assert v.max() == pytest.approx(1.875, abs=1e-3)  # the profile's peak speed, 15/8 of the mean


def test_the_reach_goes_from_rest_to_the_region_and_replays_by_seed() -> None:
    motion = HumanMotion(sway_amplitude=0.0, tremor_amplitude=0.0)
    a, b, c = _script(3, motion), _script(3, motion), _script(4, motion)
    ta, tb, tc = _trace(a, 4.0), _trace(b, 4.0), _trace(c, 4.0)
    np.testing.assert_array_equal(ta, tb)
    assert not np.allclose(ta, tc)
    np.testing.assert_allclose(ta[0], REST)
    end = ta[-1]
    assert np.all(end >= LOW) and np.all(end <= HIGH)
    assert np.allclose(ta[-200:], end)  # "hold_still": the hand stays at the handover location
    speed = np.linalg.norm(np.diff(ta, axis=0), axis=1) / DT
    moving = np.flatnonzero(speed > 1e-9)
    assert speed[moving[0]] < 0.01 and speed[moving[-1]] < 0.01  # starts and ends at rest
    duration = (moving[-1] - moving[0] + 1) * DT
    assert motion.reach_duration[0] - 0.01 <= duration <= motion.reach_duration[1] + 0.01
    assert speed.max() == pytest.approx(1.875 * np.linalg.norm(end - REST) / duration, rel=0.02)


def test_sway_and_tremor_stay_within_their_amplitudes() -> None:
    motion = HumanMotion()
    still, swaying = _trace(_script(5, HumanMotion(sway_amplitude=0.0, tremor_amplitude=0.0)), 5.0), _trace(_script(5), 5.0)
    deviation = np.abs(swaying - still)
    assert deviation.max() <= motion.sway_amplitude + motion.tremor_amplitude + 1e-12
    assert deviation.max() >= 0.5 * motion.sway_amplitude  # it does sway
    # the tremor is fast: over one 100 ms window the hand moves back and forth on every axis
    window = swaying[-50:] - still[-50:]
    sign_changes = (np.diff(np.sign(np.diff(window, axis=0)), axis=0) != 0).sum(axis=0)
    assert np.all(sign_changes >= 1)


def test_oscillation_draw_is_seeded_and_bounded() -> None:
    a = Oscillation.draw(np.random.default_rng(0), HumanMotion())
    b = Oscillation.draw(np.random.default_rng(0), HumanMotion())
    np.testing.assert_array_equal(a.offset(1.3), b.offset(1.3))
    assert np.all(a.frequency[0] >= 0.15) and np.all(a.frequency[0] <= 0.5)
    assert np.all(a.frequency[1] >= 8.0) and np.all(a.frequency[1] <= 12.0)


def test_simultaneous_mode_keeps_moving_inside_the_region() -> None:
    motion = HumanMotion(mode="simultaneous", sway_amplitude=0.0, tremor_amplitude=0.0)
    trace = _trace(_script(7, motion), 12.0)
    after_reach = trace[int((motion.start_delay[1] + motion.reach_duration[1]) / DT) :]
    assert np.ptp(after_reach, axis=0).max() > 0.01  # still moving after the reach
    assert np.all(after_reach >= LOW - 1e-12) and np.all(after_reach <= HIGH + 1e-12)


def test_hold_still_and_move_to_are_continuous() -> None:
    script = _script(11)
    _trace(script, 1.5)
    before = script.position()
    script.hold()
    np.testing.assert_allclose(script.position(), before, atol=1e-12)
    script.move_to(before + np.array([0.0, 0.0, 0.05]), 0.05)
    np.testing.assert_allclose(script.position(), before, atol=1e-12)
    trace = _trace(script, 3.0)
    # near the target, swaying about it: at most the offset then against the offset now
    sway = HumanMotion().sway_amplitude + HumanMotion().tremor_amplitude
    assert np.all(np.abs(trace[-1] - (before + np.array([0.0, 0.0, 0.05]))) <= 2 * sway + 1e-12)
    assert script.oscillating
    here = script.position()
    script.still()
    assert not script.oscillating
    np.testing.assert_allclose(script.position(), here, atol=1e-12)
    np.testing.assert_array_equal(_trace(script, 0.5), np.tile(here, (250, 1)))


def test_v1_paths_have_no_oscillation() -> None:
    script = HandScript.random(np.random.default_rng(0), LOW, HIGH, 3, (0.02, 0.06), (0.5, 2.0))
    assert not script.oscillating
    script.move_to(HIGH, 0.05)
    np.testing.assert_array_equal(script._segments[-1].p1, HIGH)  # the target exactly, as before


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "sometimes"}, "mode must be one of 'hold_still', 'simultaneous'"),
        ({"reach_duration": (2.0, 1.0)}, "reach_duration must be (min, max)"),
        ({"reach_duration": (0.0, 1.0)}, "reach_duration[0]"),
        ({"sway_amplitude": -0.01}, "sway_amplitude"),
        ({"wander": (0.01, -0.01, 0.0)}, "wander must be three distances"),
        ({"rest": (0.0, 0.0)}, "rest"),
    ],
)
def test_bad_motion_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        HumanMotion(**kwargs)


def _stub_scene(script: HandScript, motion: HumanMotion, touching: bool) -> types.SimpleNamespace:
    return types.SimpleNamespace(
        hand=script,
        config=types.SimpleNamespace(hand=types.SimpleNamespace(motion=motion)),
        gripper_touches_cup=touching,
        cup_grasped=False,
        eef_position=np.zeros(3),
        cup_position=np.ones(3),
    )


@pytest.mark.parametrize("mode", ["simultaneous", "hold_still"])
def test_the_operator_stops_a_moving_hand_at_the_first_touch(mode: str) -> None:
    motion = HumanMotion(mode=mode)
    script = _script(2, motion)
    _trace(script, 3.0)
    assert script.clock < script.end_time or mode == "hold_still"
    operator = ScriptedOperator(OperatorConfig(), approach_axis=0)
    operator.step(3.0, _stub_scene(script, motion, touching=True), np.random.default_rng(0), np.eye(3))
    assert script.clock >= script.end_time  # the path has ended: the offer follows once the gripper is near
    assert script.oscillating  # still swaying until the fingers close


def test_a_scene_with_a_person_reaches_from_rest_into_the_region() -> None:
    from robot_envs.scene import CupHandoverScene, HandConfig, SceneConfig

    motion = HumanMotion(start_delay=(0.2, 0.2))
    hand = HandConfig(motion=motion, tilt_range_deg=(-60.0, 60.0), yaw_range_deg=(-180.0, 180.0))
    scene = CupHandoverScene(SceneConfig(hand=hand), seed=0)
    try:
        scene.reset(seed=4)
        start = scene.cup_position
        assert np.linalg.norm(start - REST) <= motion.sway_amplitude * 2 + motion.tremor_amplitude * 2 + 0.005
        action = np.zeros(scene.action_spec[0].shape)
        for _ in range(round((0.2 + motion.reach_duration[1] + 0.2) * scene.control_freq)):
            scene.step(action)
        cup = scene.cup_position
        margin = motion.sway_amplitude + motion.tremor_amplitude + 0.01
        assert np.all(cup >= np.asarray(hand.region_low) - margin) and np.all(cup <= np.asarray(hand.region_high) + margin)
        assert abs(scene.cup_tilt_deg) <= 60.0 and abs(scene.cup_yaw_deg) <= 180.0
        assert not scene.gripper_touches_cup
    finally:
        scene.close()
