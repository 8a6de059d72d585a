"""Evaluation of a noisy policy as the distribution it is: a fresh noise draw for every episode."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_noisy_a3c.common.validation import check_int
from sb3_noisy_a3c.policies import NoiseDraw, NoisyActorCriticPolicy


def evaluate_noise_per_episode(
    model: BaseAlgorithm,
    env: gym.Env | VecEnv,
    n_eval_episodes: int = 10,
    render: bool = False,
    callback: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
    reward_threshold: float | None = None,
    return_episode_rewards: bool = False,
    warn: bool = True,
) -> tuple[float, float] | tuple[list[float], list[int]]:
    """
    SB3's :func:`~stable_baselines3.common.evaluation.evaluate_policy` with stochastic actions, where every
    episode runs under its own noise draw of the noisy layers (each env of a ``VecEnv`` has its own draw,
    redrawn when its episode ends).

    ``evaluate_policy(model, env, deterministic=False)`` keeps the policy's current draw for all episodes,
    so it measures one sample of the parameter distribution; NoisyNet's policy is the whole distribution
    (the agent acts under a new draw for every rollout while it trains). ``deterministic=True`` acts on
    the mean weights. The model's noise (its epsilon and whether the noise is on) is as before afterwards.

    :param model: A model whose policy is a :class:`~sb3_noisy_a3c.policies.NoisyActorCriticPolicy`
    :param env: The evaluation env (a ``gym.Env`` is wrapped in a ``DummyVecEnv``)
    :param n_eval_episodes: Episodes to evaluate, shared among the envs as SB3 does
    :param render: Render the env
    :param callback: Called after every step with ``locals()`` and ``globals()``, as in SB3
    :param reward_threshold: Minimum expected mean reward (an AssertionError below it), as in SB3
    :param return_episode_rewards: Return the episodes' returns and lengths instead of their mean and std
    :param warn: Warn when the env is not wrapped in a ``Monitor``, as in SB3
    :return: ``(mean, std)`` of the returns, or the lists of returns and lengths
    """
    policy = model.policy
    if not isinstance(policy, NoisyActorCriticPolicy):
        raise TypeError(
            f"evaluate_noise_per_episode needs a noisy policy (a NoisyActorCriticPolicy, e.g. 'NoisyMlpPolicy'), "
            f"got {type(policy).__name__}; for other policies use SB3's evaluate_policy"
        )
    check_int("n_eval_episodes", n_eval_episodes, minimum=1)
    if not isinstance(env, VecEnv):
        single = env
        env = DummyVecEnv([lambda: single])
    with _noise_restored(policy):
        # sample i of the batch is env i's observation: it goes through env i's draw
        redraw_at_episode_end = _draw_per_episode(policy, env.num_envs, callback)
        result = evaluate_policy(
            model,
            env,
            n_eval_episodes=n_eval_episodes,
            deterministic=False,
            render=render,
            callback=redraw_at_episode_end,
            reward_threshold=reward_threshold,
            return_episode_rewards=return_episode_rewards,
            warn=warn,
        )
    if return_episode_rewards:
        returns, lengths = result
        return [float(r) for r in np.asarray(returns)], [int(n) for n in np.asarray(lengths)]
    mean, std = np.asarray(result[0]), np.asarray(result[1])
    return float(mean), float(std)


def _draw_per_episode(
    policy: NoisyActorCriticPolicy, n_envs: int, callback: Callable[[dict[str, Any], dict[str, Any]], None] | None
) -> Callable[[dict[str, Any], dict[str, Any]], None]:
    """
    Give each of ``n_envs`` envs its own noise draw (sample i of a batch goes through env i's), and return
    the ``evaluate_policy`` callback that redraws an env's noise when its episode ends.

    :param policy: The noisy policy
    :param n_envs: Envs of the evaluation VecEnv
    :param callback: The caller's callback, run first at every step
    """

    def fresh() -> NoiseDraw:
        policy.sample_noise()
        return policy.current_draw()

    draws = [fresh() for _ in range(n_envs)]
    env_draw = th.arange(n_envs, device=policy.device)

    def redraw_at_episode_end(locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        if callback is not None:
            callback(locals_, globals_)
        if locals_["done"]:
            draws[locals_["i"]] = fresh()
            policy.use_draws(draws, env_draw)

    policy.use_draws(draws, env_draw)
    return redraw_at_episode_end


@contextlib.contextmanager
def _noise_restored(policy: NoisyActorCriticPolicy) -> Iterator[None]:
    """
    Put the policy's noise back as it was when the block started: every noisy layer's epsilon and whether its
    noise is on, with no per-sample draws.

    :param policy: The noisy policy
    """
    layers = [layer for _, layer in policy.noisy_layers()]
    before_draw = policy.current_draw()
    before_enabled = [layer.noise_enabled for layer in layers]
    try:
        yield
    finally:
        policy.use_draws(None, None)
        for layer, (weight_eps, bias_eps), enabled in zip(layers, before_draw, before_enabled, strict=True):
            layer.weight_epsilon.copy_(weight_eps)
            if bias_eps is not None and layer.bias_epsilon is not None:
                layer.bias_epsilon.copy_(bias_eps)
            layer.set_noise(enabled)
