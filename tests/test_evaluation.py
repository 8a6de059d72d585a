import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.evaluation import evaluate_noise_per_episode


def _model(seed: int = 0) -> NoisyA3C:
    # sigma large enough that two draws act differently
    return NoisyA3C(
        "NoisyMlpPolicy",
        "CartPole-v1",
        policy_kwargs=dict(net_arch=[16], sigma_init=2.0),
        seed=seed,
    )


def _weights_seen(model: NoisyA3C) -> list[th.Tensor]:
    """The action head's weight epsilon of every env's draw, stacked, as the forward pass sees it."""
    bank = model.policy.action_net.sample_noise_bank
    assert bank is not None
    return bank[0].clone()


def test_every_episode_acts_under_a_new_draw_and_matches_a_hand_written_loop():
    model = _model()
    seen: list[th.Tensor] = []

    def record(locals_, globals_):
        if locals_["done"]:
            seen.append(_weights_seen(model)[0])

    th.manual_seed(3)
    returns, lengths = evaluate_noise_per_episode(
        model, make_vec_env("CartPole-v1", n_envs=1, seed=5), 4, callback=record, return_episode_rewards=True
    )
    assert len(returns) == 4 and all(n == r for r, n in zip(returns, lengths, strict=True))
    # the draw in place when each episode ended: four different ones
    assert all(not th.equal(a, b) for i, a in enumerate(seen) for b in seen[i + 1 :])

    # the same thing written out: a fresh draw, then the episode with stochastic actions
    th.manual_seed(3)
    env = make_vec_env("CartPole-v1", n_envs=1, seed=5)
    obs = env.reset()
    hand: list[float] = []
    model.policy.sample_noise()
    total = 0.0
    while len(hand) < 4:
        action, _ = model.predict(obs, deterministic=False)
        obs, reward, done, _ = env.step(action)
        total += float(reward[0])
        if done[0]:
            hand.append(total)
            total = 0.0
            model.policy.sample_noise()
    assert returns == hand


def test_each_env_has_its_own_draw_and_the_models_noise_is_left_as_it_was():
    model = _model()
    model.policy.sample_noise()
    eps_before = model.policy.action_net.weight_epsilon.clone()
    model.policy.remove_noise()
    pairs: list[bool] = []

    def record(locals_, globals_):
        w = _weights_seen(model)
        pairs.append(not th.equal(w[0], w[1]))

    mean, std = evaluate_noise_per_episode(model, make_vec_env("CartPole-v1", n_envs=2, seed=1), 4, callback=record)
    assert np.isfinite(mean) and std >= 0
    assert pairs and all(pairs)
    layer = model.policy.action_net
    assert th.equal(layer.weight_epsilon, eps_before)
    assert not layer.noise_enabled and layer.sample_noise_bank is None


def test_a_fixed_draw_and_a_draw_per_episode_measure_different_things():
    # SB3's evaluate_policy keeps one draw for every episode: the returns of 8 episodes under one draw
    # spread less than under 8 draws when the draws decide the episode (a large sigma, no training)
    model = _model(seed=2)
    fixed, per_episode = [], []
    for s in range(3):
        th.manual_seed(s)
        model.policy.sample_noise()
        one_draw = evaluate_policy(model, make_vec_env("CartPole-v1", seed=s), 8, False, return_episode_rewards=True)
        fixed.append(np.std(one_draw[0]))
        draws = evaluate_noise_per_episode(model, make_vec_env("CartPole-v1", seed=s), 8, return_episode_rewards=True)
        per_episode.append(np.std(draws[0]))
    assert np.mean(per_episode) > np.mean(fixed)


def test_a_policy_without_noise_and_a_bad_count_are_refused():
    with pytest.raises(TypeError, match=r"needs a noisy policy.*NoisyMlpPolicy"):
        evaluate_noise_per_episode(A2C("MlpPolicy", "CartPole-v1"), gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="n_eval_episodes"):
        evaluate_noise_per_episode(_model(), gym.make("CartPole-v1"), 0)
