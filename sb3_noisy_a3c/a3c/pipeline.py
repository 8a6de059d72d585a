"""
A rollout that overlaps env stepping with the network's forward passes.

SB3's ``collect_rollouts`` alternates: the policy acts for all envs, then every env steps while the
learner waits. With the envs split into two groups that step in C++ threads (:class:`AtariVecEnv` with
``n_groups=2``), the learner computes the actions of one group while the other steps::

    act(A0) send(A0) | act(B0) send(B0) recv(A0) | act(A1) send(A1) recv(B0) | act(B1) ...

Every action is still taken by the current policy (nothing crosses the gradient step), the buffer gets
the same transitions in the same layout as SB3's loop, and timeouts are bootstrapped the same way.
On 2 CPU cores, one torch thread and one C++ thread per group overlap best (measured in
``benchmarks/throughput.py``).
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn


class GroupedVecEnv(Protocol):
    """A VecEnv whose envs form groups that step independently (e.g. :class:`AtariVecEnv`)."""

    num_envs: int
    groups: list[slice]

    def send_group(self, g: int, actions: np.ndarray) -> None: ...

    def recv_group(self, g: int) -> VecEnvStepReturn: ...


def supports_pipeline(env: Any) -> bool:
    """
    Whether ``env`` (the learner's own VecEnv, not a wrapper around it) can step in two groups.

    :param env: The training VecEnv
    """
    return hasattr(env, "send_group") and hasattr(env, "recv_group") and len(getattr(env, "groups", ())) == 2


class _HalfStep(NamedTuple):
    """One group's step: what its envs returned, and the actions (with their values and log-probabilities) they took."""

    obs: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    infos: list[dict[str, Any]]
    actions: np.ndarray
    values: th.Tensor
    log_probs: th.Tensor


class _GroupPipe:
    """
    The two groups' half-steps: act for one group's observations and send its actions, or receive its step.

    :param model: The on-policy algorithm
    :param env: The training VecEnv, with two groups
    """

    def __init__(self, model: Any, env: GroupedVecEnv) -> None:
        self.model = model
        self.env = env
        #: By group: the actions in flight, with their values and log-probabilities
        self.acted: list[tuple[np.ndarray, th.Tensor, th.Tensor]] = [None, None]  # type: ignore[list-item]

    def act_and_send(self, g: int, obs: np.ndarray) -> None:
        with th.no_grad():
            actions, values, log_probs = self.model.policy(th.as_tensor(obs, device=self.model.device))
        actions_np = actions.cpu().numpy()
        self.env.send_group(g, actions_np)
        self.acted[g] = (actions_np, values, log_probs)

    def recv(self, g: int) -> _HalfStep:
        obs, rewards, dones, infos = self.env.recv_group(g)
        return _HalfStep(obs, rewards, dones, infos, *self.acted[g])  # type: ignore[arg-type]  # Box observations


def _joined(a: _HalfStep, b: _HalfStep) -> _HalfStep:
    """The full step: group 0's envs, then group 1's (the VecEnv's order)."""
    return _HalfStep(
        np.concatenate([a.obs, b.obs]),
        np.concatenate([a.rewards, b.rewards]),
        np.concatenate([a.dones, b.dones]),
        [*a.infos, *b.infos],
        np.concatenate([a.actions, b.actions]),
        th.cat([a.values, b.values]),
        th.cat([a.log_probs, b.log_probs]),
    )


def _bootstrap_timeouts(model: Any, rewards: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
    """
    SB3's timeout handling (its issue #633): bootstrap a truncated episode with the value function.

    :param model: The on-policy algorithm (its policy and ``gamma``)
    :param rewards: The step's rewards, changed in place
    :param dones: The step's episode ends
    :param infos: The step's infos
    """
    policy = model.policy
    for idx, done in enumerate(dones):
        info = infos[idx]
        if done and info.get("terminal_observation") is not None and info.get("TimeLimit.truncated", False):
            terminal_obs = policy.obs_to_tensor(info["terminal_observation"])[0]
            with th.no_grad():
                rewards[idx] += model.gamma * policy.predict_values(terminal_obs)[0].item()


def collect_rollouts_pipelined(
    model: Any, env: GroupedVecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
) -> bool:
    """
    ``OnPolicyAlgorithm.collect_rollouts`` with the two groups of ``env`` overlapped (same contract).

    :param model: The on-policy algorithm (its policy, ``_last_obs``, ``_last_episode_starts``, ...)
    :param env: The training VecEnv, with two groups
    :param callback: Called after every full step (both groups), as in SB3
    :param rollout_buffer: Buffer to fill
    :param n_rollout_steps: Steps per env
    :return: False if the callback stopped training
    """
    policy = model.policy
    assert model._last_obs is not None, "No previous observation was provided"
    policy.set_training_mode(False)
    rollout_buffer.reset()
    callback.on_rollout_start()
    groups = env.groups
    last_obs: np.ndarray = model._last_obs  # a Box observation: the envs that support groups are Atari's
    pipe = _GroupPipe(model, env)
    pipe.act_and_send(0, last_obs[groups[0]])
    n_steps = 0
    while n_steps < n_rollout_steps:
        pipe.act_and_send(1, last_obs[groups[1]])  # while group 0 steps
        step_a = pipe.recv(0)
        last_step = n_steps + 1 == n_rollout_steps
        if not last_step:
            pipe.act_and_send(0, step_a.obs)  # while group 1 steps: the policy has not changed since the step began
        step_b = pipe.recv(1)
        new_obs, rewards, dones, infos, actions, values, log_probs = _joined(step_a, step_b)
        model.num_timesteps += env.num_envs

        callback.update_locals(locals())
        if not callback.on_step():
            if not last_step:
                # collect the step in flight (no C++ thread left running); its transition is not stored
                new_obs[groups[0]] = pipe.recv(0).obs
            model._last_obs = new_obs
            return False

        model._update_info_buffer(infos, dones)
        n_steps += 1
        _bootstrap_timeouts(model, rewards, dones, infos)
        if isinstance(model.action_space, spaces.Discrete):
            actions = actions.reshape(-1, 1)
        rollout_buffer.add(last_obs, actions, rewards, model._last_episode_starts, values, log_probs)
        last_obs = new_obs
        model._last_obs = new_obs
        model._last_episode_starts = dones

    with th.no_grad():
        values = policy.predict_values(th.as_tensor(new_obs, device=model.device))
    rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
    callback.update_locals(locals())
    callback.on_rollout_end()
    return True
