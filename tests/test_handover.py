"""The handover wired into the scene (perception, servo, state machine, operator) and its Gymnasium env."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

from robot_envs import ENV_ID, HandConfig, SceneConfig
from robot_envs.control import CarryConfig, ForceConfig, GraspConfig, HandoverConfig, Phase, ServoConfig
from robot_envs.episode import EpisodeConfig, OperatorConfig, Outcome
from robot_envs.gym_env import OBS_DIM, OBS_LAYOUT, PHASES, CupHandoverEnv, CupHandoverEnvConfig, RewardConfig

# one move of the hand: a shorter episode than the default three, the same phases
SHORT = SceneConfig(horizon=1200, hand=HandConfig(n_moves=1, tilt_range_deg=(-20.0, 20.0)))


@pytest.fixture(scope="module")
def episode(handover_episode):
    return handover_episode(EpisodeConfig(scene=SHORT))


@pytest.mark.parametrize("seed", [pytest.param(3, marks=pytest.mark.expensive), 11])  # one episode per default run
def test_scripted_handover_succeeds(episode, seed):
    assert episode.run(seed=seed) is Outcome.SUCCESS, episode.outcome_reason
    phases = [tr.dst for tr in episode.controller.log]
    for phase in (Phase.TRACK, Phase.APPROACH, Phase.SEEK_CONTACT, Phase.GRIP, Phase.IMPEDANCE, Phase.CARRY, Phase.DONE):
        assert phase in phases
    assert phases.index(Phase.APPROACH) < phases.index(Phase.GRIP) < phases.index(Phase.CARRY) < phases.index(Phase.DONE)
    # the operator let go (after a random delay) before the controller concluded so from 2 s of zero force
    let_go = next(k.t for k in episode.ticks if not k.hand_holds_cup)
    carry = next(tr.t for tr in episode.controller.log if tr.dst is Phase.CARRY)
    grip = next(tr.t for tr in episode.controller.log if tr.dst is Phase.GRIP)
    assert grip < let_go < carry
    assert episode.time_to_grasp == pytest.approx(grip)
    assert not episode.hand_contact
    assert 3.0 <= episode.peak_force < HandoverConfig().force.force_limit
    assert episode.scene._check_success()


def test_scripted_episode_is_reproducible(episode):
    episode.reset(seed=5)
    first = [episode.tick().gripper_pos for _ in range(40)]
    episode.reset(seed=5)
    second = [episode.tick().gripper_pos for _ in range(40)]
    np.testing.assert_allclose(first, second, atol=1e-9)


def test_safety_stop_triggers_and_holds(handover_episode):
    # the squeeze of the closing fingers against the operator's grip (about 13 N) passes an 8 N limit
    cfg = EpisodeConfig(
        scene=SceneConfig(horizon=1200, hand=HandConfig(n_moves=0, tilt_range_deg=(0.0, 0.0))),
        handover=HandoverConfig(grasp=GraspConfig(grasp_tolerance=0.025), force=ForceConfig(force_limit=8.0)),
    )
    ep = handover_episode(cfg)
    assert ep.run(seed=0) is Outcome.SAFETY_STOP
    assert "above the 8 N limit" in ep.outcome_reason
    assert ep.controller.phase is Phase.SAFETY_STOP
    # latched: the arm holds still and keeps its gripper command
    before = ep.ticks[-1]
    out = ep.controller.step(ep.t, ep.estimate, ep.scene.eef_position, np.zeros(3))
    assert out.phase is Phase.SAFETY_STOP
    np.testing.assert_array_equal(out.delta, np.zeros(3))
    assert (out.gripper.value == "close") == (before.finger > 0)


def test_episode_config_validation():
    with pytest.raises(ValueError, match="approach_axis must be 0"):
        EpisodeConfig(servo=ServoConfig(approach_axis=1))
    with pytest.raises(ValueError, match=r"servo\.dt"):
        EpisodeConfig(servo=ServoConfig(dt=0.1, approach_axis=0))
    with pytest.raises(ValueError, match="perceive_every"):
        EpisodeConfig(perceive_every=0)
    with pytest.raises(ValueError, match="end_at"):
        EpisodeConfig(end_at="carry")  # type: ignore[arg-type]
    for fraction in (0.0, 1.0):
        with pytest.raises(ValueError, match="empty_gap must be a fraction of the cup's diameter"):
            EpisodeConfig(empty_gap=fraction)
    with pytest.raises(ValueError, match="empty_closure"):
        EpisodeConfig(empty_closure=0.0)
    with pytest.raises(ValueError, match="release_delay"):
        OperatorConfig(release_delay=(2.0, 1.0))
    with pytest.raises(ValueError, match="place_force"):
        CarryConfig(place_force=-1.0)


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID)
    yield e
    e.close()


def test_env_passes_the_checkers(env):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check(env.unwrapped, skip_render_check=True)
        sb3_check(env.unwrapped, warn=True)
    assert env.action_space == gym.spaces.MultiDiscrete([3, 3, 3])
    assert env.observation_space.shape == (OBS_DIM,)


def test_env_reset_reproduces_and_observes_perception(env):
    a, _ = env.reset(seed=4)
    b, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    assert a[OBS_LAYOUT["phase"][0] + PHASES.index(Phase.CALIBRATE)] == 1.0
    ep = env.unwrapped.episode
    for _ in range(12):
        obs, *_ = env.step(np.ones(3, dtype=np.int64))
    assert obs[0] == 1.0  # the camera found the cup
    cfg = env.unwrapped.config
    err = obs[slice(*OBS_LAYOUT["error"])] * cfg.error_scale
    np.testing.assert_allclose(err, ep.estimate - ep.scene.eef_position, atol=1e-6)
    fine = obs[slice(*OBS_LAYOUT["error_fine"])]
    np.testing.assert_allclose(fine, np.tanh(err / cfg.fine_scale), atol=1e-5)
    # the estimate is the pipeline's, close to (not equal to) the ground truth grasp point
    truth = ep.scene.cup_position + np.array([ep.config.grasp_depth, 0, 0]) - ep.scene.eef_position
    assert 0 < np.abs(err - truth).max() < 0.02


def test_env_sign_policy_completes_the_handover():
    # the agent's flags = the sign of the observed error: the env is solvable through its action space
    env = CupHandoverEnv()
    try:
        obs, _ = env.reset(seed=2)
        total, done, info = 0.0, False, {}
        while not done:
            err = obs[slice(*OBS_LAYOUT["error"])] * env.config.error_scale
            action = (np.where(np.abs(err) > 5e-4, np.sign(err), 0) + 1).astype(np.int64)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            done = terminated or truncated
        assert terminated and not truncated
        assert info["outcome"] == "success"
        assert info["time_to_grasp"] is not None
        assert total > 0
    finally:
        env.close()


def test_env_progress_reward_rates_each_flag():
    # once the cup is seen, flags toward it earn progress on every moving axis and flags away from it lose it
    env = CupHandoverEnv()
    try:
        rc = env.config.reward
        rewards = {}
        for sign in (1, -1):
            obs, _ = env.reset(seed=6)
            while env.episode is not None and env.episode.phase is not Phase.TRACK:
                obs, *_ = env.step(np.ones(3, dtype=np.int64))
            got = []
            for _ in range(6):
                err = obs[slice(*OBS_LAYOUT["error"])]
                flags = sign * np.sign(err) * (np.arange(3) != 0)  # y and z only: x is gated until aligned
                obs, reward, *_ = env.step((flags + 1).astype(np.int64))
                got.append(reward - rc.time)
            rewards[sign] = got
        assert all(r > 0 for r in rewards[1][1:]), rewards
        assert all(r < 0 for r in rewards[-1][1:]), rewards
        assert max(abs(r) for r in rewards[1] + rewards[-1]) <= 3 * rc.progress + 1e-9
    finally:
        env.close()


def test_env_config_validation():
    with pytest.raises(ValueError, match="progress_scale"):
        RewardConfig(progress_scale=0.0)
    with pytest.raises(ValueError, match=r"RewardConfig\.time"):
        RewardConfig(time=float("nan"))
    with pytest.raises(ValueError, match="fine_scale"):
        CupHandoverEnvConfig(fine_scale=-1.0)
    with pytest.raises(ValueError, match="render_mode"):
        CupHandoverEnv(render_mode="human")
