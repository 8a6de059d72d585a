"""robot_envs/CupHandover-v1: the agent sets the gripper's velocity; the handover's state machine does the rest."""

from __future__ import annotations

import warnings
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from robot_envs import VELOCITY_ENV_ID
from robot_envs.control import (
    ForceConfig,
    HandoverConfig,
    HandoverController,
    Phase,
    PreGripTick,
    ServoConfig,
    ServoMode,
    VelocityConfig,
    VelocityMode,
)
from robot_envs.control.grasp import approach_direction, grasp_frame, servo_frame
from robot_envs.gym_env import (
    VELOCITY_OBS_DIM,
    VELOCITY_OBS_LAYOUT,
    CupHandoverVelocityEnv,
    CupHandoverVelocityEnvConfig,
    VelocityRewardConfig,
)


def _config(funnel_slope: float | None) -> CupHandoverVelocityEnvConfig:
    # CupHandover-v1's defaults with the approach funnel's slope set (None: no funnel)
    episode = CupHandoverVelocityEnvConfig().episode
    handover = replace(episode.handover, velocity=replace(episode.handover.velocity, funnel_slope=funnel_slope))
    return CupHandoverVelocityEnvConfig(episode=replace(episode, handover=handover))


#: A known unloaded wrist force of zero: no calibration ticks
ZERO = ForceConfig(force_baseline=(0.0, 0.0, 0.0))


def _controller(funnel_slope: float | None = 0.5) -> HandoverController:
    cfg = HandoverConfig(force=ZERO, velocity=VelocityConfig(funnel_slope=funnel_slope))
    return HandoverController((0.0, 0.3, 1.0), cfg, ServoConfig(approach_axis=0, still_time=0.0))


def test_velocity_mode_moves_the_setpoint_by_the_agents_displacement_in_the_servo_axes() -> None:
    axis = np.array([np.sin(np.radians(25.0)), 0.0, np.cos(np.radians(25.0))])
    frame = servo_frame(grasp_frame(approach_direction(axis, np.array([1.0, 0, 0])), axis, np.array([0, 1.0, 0])), 0)
    ctl = _controller(funnel_slope=None)  # the cup is off the approach line: no funnel here (its own test below)
    ctl.set_frame(frame)
    gripper, obj = np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.1, 1.05])
    wanted = np.array([0.004, -0.002, 0.001])  # servo axes, m per tick: not what the servo would step
    ctl.set_frame(frame)
    moved = []
    for k in range(10):
        out = ctl.step(0.05 * k, obj, gripper, np.zeros(3), displacement=wanted)
        if ctl.phase in (Phase.TRACK, Phase.APPROACH, Phase.SEEK_CONTACT):
            moved.append(out.delta)
    assert moved, ctl.phase
    for delta in moved:  # the agent's move, turned into the world by the servo's frame
        np.testing.assert_allclose(delta, frame @ wanted, atol=1e-12)


def test_velocity_mode_at_a_touch_away_from_the_cup_the_agent_moves_slowly_and_never_into_it() -> None:
    # a set-point frozen at a touch could never leave it: the agent keeps control, at contact_speed, along the
    # obstacle or away from it
    ctl = _controller()
    gripper, obj = np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.1, 1.05])
    for k in range(3):
        ctl.step(0.05 * k, obj, gripper, np.zeros(3), displacement=np.zeros(3))
    assert ctl.phase is Phase.TRACK
    largest = ctl.config.velocity.contact_speed * ctl.servo.config.dt
    push = np.array([-4.0, 0.0, 0.0])  # the obstacle pushes the gripper back along -x: it lies along +x
    for k, wanted in enumerate(([0.004, 0.003, 0.0], [0.004, 0.0, 0.0], [-0.004, 0.0, 0.0])):
        out = ctl.step(0.2 + 0.05 * k, obj, gripper, push, displacement=np.array(wanted))
        assert ctl.phase is Phase.TRACK, out.reason
        assert np.linalg.norm(out.delta) <= largest + 1e-12, out.delta
        assert out.delta[0] <= 1e-12, out.delta  # never further into the contact
    assert out.delta[0] == pytest.approx(-largest)  # backing off is allowed
    # the first move slid along the obstacle, in the agent's direction, slowly
    out = ctl.step(0.5, obj, gripper, push, displacement=np.array([0.004, 0.003, 0.0]))
    np.testing.assert_allclose(out.delta, [0.0, largest, 0.0], atol=1e-12)
    # a set-point that the arm lags by 8 mm into the obstacle (and 5 mm above, the sag) is taken back to the gripper
    # along the contact only
    lead = np.array([0.008, 0.0, 0.005])
    out = ctl.step(0.55, obj, gripper, push, displacement=np.zeros(3), setpoint=gripper + lead)
    np.testing.assert_allclose(out.delta, [-0.008, 0.0, 0.0], atol=1e-12)


def test_velocity_mode_a_touch_in_the_grasp_zone_starts_contact_and_one_outside_it_hands_back() -> None:
    ctl = _controller()
    gripper = np.array([0.0, 0.0, 1.0])
    for k in range(3):
        ctl.step(0.05 * k, gripper + np.array([0.3, 0.02, 0.0]), gripper, np.zeros(3), displacement=np.zeros(3))
    assert ctl.phase is Phase.TRACK  # not aligned for the servo's APPROACH: the agent's approach has no gate
    out = ctl.step(
        0.2, gripper + np.array([0.005, 0.0, 0.0]), gripper, np.array([-1.0, 0.0, 0.0]), displacement=np.ones(3) * 1e-3
    )
    assert ctl.phase is Phase.CONTACT and np.allclose(out.delta, 0.0), out.reason
    # the operator moves the cup out of the zone while the arm holds in contact: the agent has it again
    out = ctl.step(0.25, gripper + np.array([0.0, 0.05, 0.0]), gripper, np.array([-1.0, 0.0, 0.0]), displacement=np.zeros(3))
    assert ctl.phase is Phase.TRACK and "outside the grasp zone" in out.reason, out.reason


def _to_grip(ctl: HandoverController, gripper: np.ndarray, velocity: bool) -> float:
    # into the grasp zone and past the grip threshold; the time of the next tick
    cup = gripper + np.array([0.005, 0.0, 0.0])
    for k in range(3):
        ctl.step(0.05 * k, cup, gripper, np.zeros(3), displacement=np.zeros(3) if velocity else None)
    press = np.array([-4.0, 0.0, 0.0])
    for k in range(3, 6):
        ctl.step(0.05 * k, cup, gripper, press, displacement=np.zeros(3) if velocity else None)
        if ctl.phase is Phase.GRIP:
            return 0.05 * (k + 1)
    raise AssertionError(f"no grip: {ctl.phase}, {ctl.log}")


def test_velocity_mode_the_wrist_yields_while_the_fingers_close_and_the_servo_holds() -> None:
    # a finger that meets a held cup off-centre pushes on it: the wrist follows that force, at most yield_max_speed,
    # instead of holding the set-point while the force builds (the scripted servo's gated approach holds, as before)
    gripper = np.array([0.0, 0.0, 1.0])
    ctl = _controller()
    t = _to_grip(ctl, gripper, velocity=True)
    cfg, dt = ctl.config.velocity, ctl.servo.config.dt
    assert cfg.grip_yield_damping is not None
    squeeze = np.array([-1.0, 2.5, 0.0])  # 2.7 N: 5.4 cm/s at 50 N s/m
    out = ctl.step(t, gripper + np.array([0.005, 0.0, 0.0]), gripper, squeeze)
    assert ctl.phase is Phase.GRIP, out.reason
    np.testing.assert_allclose(out.delta, squeeze / cfg.grip_yield_damping * dt, atol=1e-12)
    out = ctl.step(t + 0.05, None, gripper, squeeze * 10.0)  # 27 N: capped at the largest yield speed
    assert np.linalg.norm(out.delta) == pytest.approx(ctl.config.hand_back.yield_max_speed * dt)
    np.testing.assert_allclose(out.delta / np.linalg.norm(out.delta), squeeze / np.linalg.norm(squeeze), atol=1e-12)
    holder = HandoverController((0.0, 0.3, 1.0), HandoverConfig(force=ZERO, velocity=VelocityConfig(grip_yield_damping=None)))
    t = _to_grip(holder, gripper, velocity=True)
    out = holder.step(t, None, gripper, squeeze)
    assert holder.phase is Phase.GRIP and np.allclose(out.delta, 0.0)
    servo = _controller()
    t = _to_grip(servo, gripper, velocity=False)
    out = servo.step(t, None, gripper, squeeze)
    assert servo.phase is Phase.GRIP and np.allclose(out.delta, 0.0)  # automatic mode: the set-point holds
    with pytest.raises(ValueError, match="grip_yield_damping"):
        VelocityConfig(grip_yield_damping=0.0)


def test_velocity_mode_slows_the_set_point_with_the_perceived_separation() -> None:
    # speed and separation monitoring: at most separation_gain x distance, never under separation_floor
    ctl = _controller()
    cfg, dt = ctl.config.velocity, ctl.servo.config.dt
    assert cfg.separation_gain is not None
    gripper = np.array([0.0, 0.0, 1.0])
    fast = np.array([0.0075, 0.0, 0.0])  # 0.15 m/s
    for k in range(3):
        ctl.step(0.05 * k, gripper + np.array([0.5, 0.0, 0.0]), gripper, np.zeros(3), displacement=np.zeros(3))

    def move(t: float, cup: list[float], setpoint: list[float] | None = None):
        # the agent asks for full speed; the cup and the set-point are given relative to the gripper
        sp = None if setpoint is None else gripper + np.array(setpoint)
        return ctl.step(t, gripper + np.array(cup), gripper, np.zeros(3), displacement=fast, setpoint=sp)

    out = move(0.2, [0.5, 0.0, 0.0])
    np.testing.assert_allclose(out.delta, fast, atol=1e-12)  # far: the agent's move, untouched
    out = move(0.25, [0.04, 0.0, 0.0])
    assert np.linalg.norm(out.delta) == pytest.approx(max(cfg.separation_floor, cfg.separation_gain * 0.04) * dt)
    # the arm lags its set-point: a set-point already closer to the cup than the gripper sets the limit
    out = move(0.3, [0.1, 0.0, 0.0], setpoint=[0.06, 0.0, 0.0])
    assert np.linalg.norm(out.delta) == pytest.approx(max(cfg.separation_floor, cfg.separation_gain * 0.04) * dt)
    # an arm that does not follow: the set-point stops setpoint_lead from the gripper instead of running away
    out = move(0.32, [0.5, 0.0, 0.0], setpoint=[0.098, 0.0, 0.0])
    np.testing.assert_allclose(out.delta, [cfg.setpoint_lead - 0.098, 0.0, 0.0], atol=1e-12)
    out = ctl.step(0.35, None, gripper, np.zeros(3), displacement=fast)  # no cup perceived: the floor
    assert np.linalg.norm(out.delta) == pytest.approx(cfg.separation_floor * dt)
    with pytest.raises(ValueError, match="separation_gain"):
        VelocityConfig(separation_gain=0.0)
    with pytest.raises(ValueError, match="contact_speed"):
        VelocityConfig(contact_speed=-1.0)
    unlimited = HandoverController((0.0, 0.3, 1.0), HandoverConfig(force=ZERO, velocity=VelocityConfig(separation_gain=None)))
    for k in range(3):
        unlimited.step(0.05 * k, gripper + np.array([0.04, 0.0, 0.0]), gripper, np.zeros(3), displacement=np.zeros(3))
    out = unlimited.step(0.2, gripper + np.array([0.04, 0.0, 0.0]), gripper, np.zeros(3), displacement=fast)
    np.testing.assert_allclose(out.delta, fast, atol=1e-12)  # no frame set: the servo's axes are the world's


def test_velocity_mode_comes_near_the_cup_only_through_the_approach_funnel() -> None:
    # the set-point advances along the approach (x here) no closer than (lateral offset - width) / slope
    ctl = _controller()
    cfg = ctl.config.velocity
    assert cfg.funnel_slope == 0.5 and cfg.funnel_width == 0.01
    gripper = np.array([0.0, 0.0, 1.0])
    for k in range(3):
        ctl.step(0.05 * k, gripper + np.array([0.5, 0.0, 0.0]), gripper, np.zeros(3), displacement=np.zeros(3))

    def move(t: float, cup: list[float], displacement: list[float], setpoint: list[float] | None = None) -> np.ndarray:
        sp = None if setpoint is None else gripper + np.array(setpoint)
        out = ctl.step(t, gripper + np.array(cup), gripper, np.zeros(3), displacement=np.array(displacement), setpoint=sp)
        return out.delta

    # 6 cm to the side, 10 cm ahead: on the funnel's wall, no advance; sideways and back are the agent's own
    np.testing.assert_allclose(move(0.2, [0.10, 0.06, 0.0], [0.002, 0.0, 0.0]), [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(move(0.25, [0.10, 0.06, 0.0], [0.0, 0.002, 0.0]), [0.0, 0.002, 0.0], atol=1e-12)
    np.testing.assert_allclose(move(0.3, [0.10, 0.06, 0.0], [-0.002, 0.0, 0.0]), [-0.002, 0.0, 0.0], atol=1e-12)
    # a move that also closes the side offset may advance as far as the offset it leaves allows
    delta = move(0.35, [0.10, 0.0605, 0.0], [0.002, 0.001, 0.0])
    np.testing.assert_allclose(delta, [0.10 - (0.0595 - 0.01) / 0.5, 0.001, 0.0], atol=1e-9)  # 1 mm of the 2 asked
    # inside the funnel (1 cm off the line) the move is untouched
    np.testing.assert_allclose(move(0.4, [0.10, 0.01, 0.0], [0.002, 0.0, 0.0]), [0.002, 0.0, 0.0], atol=1e-12)
    # a set-point already 3 cm ahead of the gripper past the wall comes back to the gripper's level, no further
    delta = move(0.45, [0.10, 0.06, 0.0], [0.002, 0.0, 0.0], setpoint=[0.03, 0.0, 0.0])
    np.testing.assert_allclose(delta, [-0.03, 0.0, 0.0], atol=1e-12)
    free = HandoverController(
        (0.0, 0.3, 1.0),
        HandoverConfig(force=ZERO, velocity=VelocityConfig(funnel_slope=None)),
        ServoConfig(approach_axis=0, still_time=0.0),
    )
    for k in range(3):
        free.step(0.05 * k, gripper + np.array([0.5, 0.0, 0.0]), gripper, np.zeros(3), displacement=np.zeros(3))
    out = free.step(0.2, gripper + np.array([0.10, 0.06, 0.0]), gripper, np.zeros(3), displacement=np.array([0.002, 0.0, 0.0]))
    np.testing.assert_allclose(out.delta, [0.002, 0.0, 0.0], atol=1e-12)  # no funnel: straight in
    with pytest.raises(ValueError, match="funnel_slope"):
        VelocityConfig(funnel_slope=0.0)
    with pytest.raises(ValueError, match="funnel_width"):
        VelocityConfig(funnel_width=-0.01)


def test_velocity_mode_is_a_strategy_of_its_own() -> None:
    # the controller delegates the move before the grip to its mode: the agent's displacement, within the limits of
    # VelocityConfig, from the mode alone; the servo mode takes the servo's step and holds at a touch
    ctl = _controller()
    assert isinstance(ctl.velocity_mode, VelocityMode) and not ctl.velocity_mode.holds_at_touch
    assert isinstance(ctl.servo_mode, ServoMode) and ctl.servo_mode.holds_at_touch
    gripper, cup, move = np.array([0.0, 0.0, 1.0]), np.array([0.04, 0.0, 1.0]), np.array([0.0075, 0.0, 0.0])
    for k in range(4):
        out = ctl.step(0.05 * k, cup, gripper, np.zeros(3), displacement=move)
    assert out.servo is not None
    tick = PreGripTick(out.servo, np.eye(3), gripper, cup, np.zeros(3), move)
    mode = VelocityMode(VelocityConfig(), ctl.servo.config, touch_force=0.5, yield_max_speed=0.1)
    delta, note = mode.move(tick)
    np.testing.assert_array_equal(delta, out.delta)  # 0.5 / s x 4 cm: 1 mm of the 7.5 asked
    assert note == "" and np.linalg.norm(delta) == pytest.approx(0.5 * 0.04 * 0.05)
    np.testing.assert_array_equal(ctl.servo_mode.move(tick)[0], out.servo.delta)
    assert ctl.servo_mode.grip_move(np.ones(3)) is None


def test_velocity_mode_refuses_flags_with_it_and_a_bad_displacement() -> None:
    ctl = _controller()
    with pytest.raises(ValueError, match="not both"):
        ctl.step(0.0, None, np.zeros(3), np.zeros(3), flags=(1, 0, 0), displacement=np.zeros(3))
    with pytest.raises(ValueError, match="finite 3-vector"):
        ctl.step(0.0, None, np.zeros(3), np.zeros(3), displacement=np.array([np.nan, 0.0, 0.0]))


def test_velocity_env_config_and_reward_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match="max_speed"):
        CupHandoverVelocityEnvConfig(max_speed=0.0)
    with pytest.raises(ValueError, match=r"VelocityRewardConfig\.success"):
        VelocityRewardConfig(success=float("nan"))


@pytest.fixture(scope="module")
def env():
    e = gym.make(VELOCITY_ENV_ID)
    yield e
    e.close()


def test_velocity_env_passes_the_checkers_and_refuses_a_bad_action(env) -> None:
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check(env.unwrapped, skip_render_check=True)
        sb3_check(env.unwrapped, warn=True)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert env.observation_space.shape == (VELOCITY_OBS_DIM,)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="3 finite velocities"):
        env.step(np.array([0.0, np.inf, 0.0]))


def test_velocity_env_observes_in_the_servo_axes_and_rewards_moving_toward_the_cup() -> None:
    # the moves are sideways: without the approach funnel, which would take back the set-point's lead along the
    # approach as the side offset grows (its own tests above)
    env = CupHandoverVelocityEnv(_config(None))
    u = env
    rc, lay = u.config.reward, VELOCITY_OBS_LAYOUT
    rewards = {}
    for sign in (1.0, -1.0):
        obs, _ = env.reset(seed=6)
        while u.episode.phase is not Phase.TRACK:
            obs, *_ = env.step(np.zeros(3, dtype=np.float32))
        got = []
        for _ in range(6):
            ep = u.episode
            err = obs[slice(*lay["error"])] * u.config.error_scale
            if obs[0] == 1.0:  # the pipeline's estimate, seen in the servo's axes
                np.testing.assert_allclose(err, ep.servo_frame.T @ (ep.estimate - ep.scene.eef_position), atol=1e-5)
            # lateral only, and slow enough (<= 0.064 m/s) for the separation monitoring to leave it alone
            action = 0.3 * sign * np.clip(err / 0.01, -1, 1) * np.array([0.0, 1.0, 1.0])
            setpoint = ep.setpoint
            obs, reward, *_ = env.step(action.astype(np.float32))
            np.testing.assert_allclose(ep.setpoint - setpoint, ep.servo_frame @ (action * u.max_displacement), atol=1e-12)
            np.testing.assert_allclose(obs[slice(*lay["velocity"])], action, atol=1e-6)
            got.append(reward - rc.time)
        rewards[sign] = got
    env.close()
    assert all(r > 0 for r in rewards[1.0]) and all(r < 0 for r in rewards[-1.0]), rewards
    assert max(abs(r) for r in rewards[1.0] + rewards[-1.0]) <= rc.progress * np.sqrt(3) + 1e-9


def test_a_failure_pays_the_time_left_so_that_ending_early_never_pays(env, monkeypatch) -> None:
    from robot_envs.episode import Outcome

    u = env.unwrapped
    rc = u.config.reward
    assert rc.failure_pays_time
    env.reset(seed=3)
    for _ in range(5):
        env.step(np.zeros(3, dtype=np.float32))
    ep = u.episode
    tick = ep.tick

    def tick_into_the_hand(*args, **kwargs):
        out = tick(*args, **kwargs)
        ep._end(Outcome.HAND_CONTACT, "the robot touched the operator's hand")
        return out

    monkeypatch.setattr(ep, "tick", tick_into_the_hand)
    _, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))  # no move: no progress term
    left = ep.scene.horizon - ep.scene.timestep
    assert terminated and not truncated and info["outcome"] == "hand_contact" and left > 1000
    assert reward == pytest.approx(rc.time + rc.hand_contact + rc.time * left)
    # what waiting out the time limit from here would have cost, without any failure
    assert reward < rc.time * (left + 1)


@pytest.mark.parametrize("funnel", [0.5, None])
def test_the_approach_funnel_keeps_a_straight_run_off_the_operators_palm(funnel: float | None) -> None:
    # evaluation seed 1032: the cup tilted by 33 degrees, the operator's palm between the gripper and the grasp point.
    # Straight at the grasp point (the proportional reference), the open fingers meet the palm within 3 s; with the
    # funnel the gripper goes round to the approach side first and closes on the cup
    from benchmarks.handover_eval import ProportionalPolicy

    config = _config(funnel)
    env = CupHandoverVelocityEnv(config)
    policy = ProportionalPolicy(config)
    try:
        obs, _ = env.reset(seed=1032, options={"operator": "on_cue"})
        ep = env.episode
        assert ep is not None and abs(ep.scene.cup_tilt_deg) > 30
        terminated = truncated = False
        while not (terminated or truncated) and ep.phase not in (Phase.GRIP, Phase.IMPEDANCE):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        if funnel is None:
            assert terminated and info["outcome"] == "hand_contact" and ep.t < 5.0
        else:
            assert not (terminated or truncated) and ep.phase in (Phase.GRIP, Phase.IMPEDANCE) and not ep.hand_contact
    finally:
        env.close()


@pytest.mark.expensive
@pytest.mark.parametrize("seed", range(4))
def test_a_proportional_velocity_policy_completes_the_handover(seed: int) -> None:
    # the action = the observed error, scaled: the task is solvable through its action space and observations.
    # Gain: full speed at 6 cm of error. At 3 cm the loop (perception every 2 ticks, the arm lagging its set-point)
    # swings laterally by +-6 cm and succeeds on 4-5 of seeds 0-7 with the controllers on every substep or every
    # 5th; at 6 cm on 8 of 8 with either, and on 14 of 16 (seeds 0-15) with the default controller hold
    env = CupHandoverVelocityEnv()
    try:
        obs, _ = env.reset(seed=seed)
        done, info, total = False, {}, 0.0
        while not done:
            err = obs[slice(*VELOCITY_OBS_LAYOUT["error"])] * env.config.error_scale
            action = np.clip(err / 0.06, -1, 1) if obs[0] == 1.0 else np.zeros(3)
            if np.abs(err[1:]).max() > 0.01:
                action[0] = 0.0  # lateral first, then the approach
            obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
            total += reward
            done = terminated or truncated
        assert info["outcome"] == "success" and terminated and total > 0, info
    finally:
        env.close()
