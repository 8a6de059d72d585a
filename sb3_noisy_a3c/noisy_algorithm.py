"""Noise handling shared by the noisy on-policy algorithms (NoisyA3C, NoisyPPO)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import RolloutBufferSamples
from stable_baselines3.common.utils import update_learning_rate
from stable_baselines3.common.vec_env import VecEnv

from sb3_noisy_a3c.common.saved_by import SAVED_BY_KEY, check_saved_by, class_name
from sb3_noisy_a3c.common.validation import check_choice
from sb3_noisy_a3c.noisy.layers import NoiseConfig
from sb3_noisy_a3c.parallel import check_parallel_options, prepare_learners
from sb3_noisy_a3c.parallel.common import LR_SCALINGS, UPDATE_MODES, lr_factor
from sb3_noisy_a3c.parallel.payload import pickle_env
from sb3_noisy_a3c.parallel.split import WORKER_ENVS, split_plan
from sb3_noisy_a3c.policies import NoiseDraw, NoisyActorCriticPolicy

NOISE_RESAMPLE: tuple[str, ...] = ("rollout", "step")
SUPPORTED_ACTION_SPACES: tuple[type[spaces.Space], ...] = (
    spaces.Discrete,
    spaces.MultiDiscrete,
    spaces.MultiBinary,
    spaces.Box,
)


class NoisyAlgorithmMixin:
    """
    Mixin for SB3 on-policy algorithms with noisy policies.

    - Noise is drawn once at the start of each rollout (``noise_resample="rollout"``, as in
      NoisyNet-A3C) and held fixed while acting and during that rollout's gradient step(s);
      ``"step"`` draws a new sample before every environment step, keeps every draw of the rollout,
      and the update evaluates each sample under the draw that chose its action
      (:meth:`_rollout_batches`; algorithms whose ``train`` uses it set ``learns_on_step_noise``).
    - SB3's eval mode during rollouts does not touch the noise (it is an explicit switch).
    - Mean |sigma| of every noisy layer is recorded under ``noise/``.
    - Unknown policy names and Dict observations with a non-Dict policy raise a ValueError.

    Put it first in the bases: ``class NoisyPPO(NoisyAlgorithmMixin, PPO)``.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]]
    logger: Any
    observation_space: spaces.Space
    noise_resample: str
    lr_scaling: str
    lr_schedule: Any
    n_workers: int
    update: str
    worker_threads: int | None
    worker_envs: str
    _current_progress_remaining: float
    rollout_buffer: RolloutBuffer
    device: th.device
    #: Whether ``train`` evaluates each sample under its own step's noise (:meth:`_rollout_batches`)
    learns_on_step_noise: ClassVar[bool] = False
    #: With ``noise_resample="step"``: the rollout's noise draws and the draw of each (step, env)
    _step_noise: tuple[list[NoiseDraw], np.ndarray] | None = None

    def _init_noisy_options(
        self,
        env: Any,
        policy_kwargs: dict[str, Any],
        noise_resample: str,
        n_workers: int,
        update: str,
        worker_threads: int | None,
        worker_envs: str,
        lr_scaling: str,
        update_modes: tuple[str, ...] | None = None,
    ) -> None:
        """
        The checks and settings the noisy algorithms share, before SB3's constructor runs: the noise settings of
        ``policy_kwargs`` (a ``ValueError`` names the accepted values), the noise's resampling, the parallel
        learners, the learning-rate scaling and the action space.

        :param env: The environment (its action space is checked)
        :param policy_kwargs: The policy's keyword arguments (only the noise settings are read)
        :param noise_resample: ``"rollout"`` or ``"step"``
        :param n_workers: Learners
        :param update: How the learners combine their gradients
        :param worker_threads: Torch threads per learner, or None
        :param worker_envs: ``"copy"`` or ``"split"``
        :param lr_scaling: How the averaged learners' learning rate follows the global batch
        :param update_modes: The update modes the algorithm supports (None: every mode)
        """
        NoiseConfig(**{k: v for k, v in policy_kwargs.items() if k in NoiseConfig.__dataclass_fields__})
        self._init_noise_options(noise_resample)
        check_parallel_options(n_workers, update, worker_threads, update_modes or UPDATE_MODES)
        self.n_workers, self.update, self.worker_threads = n_workers, update, worker_threads
        check_choice("worker_envs", worker_envs, WORKER_ENVS)
        self.worker_envs = worker_envs
        self._init_lr_scaling(lr_scaling)
        self._parallel: Any = None  # the running parallel mechanism, if any (never saved)
        #: After parallel training: the weights checksum of every replica, by rank (all equal)
        self.replica_checksums: list[str] = []
        self._check_action_space(env)

    def _check_learners_can_start(self, policy: str | type[BasePolicy]) -> None:
        """
        After SB3's constructor: Hogwild learners have a CPU model, the policy fits the observation space, and with
        several learners the env reaches them and ``worker_envs`` can split it; then the learners' start-up is prepared.

        :param policy: The policy as given
        """
        if self.n_workers > 1 and self.update == "async" and self.device.type != "cpu":
            raise ValueError(
                f"update='async' (Hogwild) needs the model in CPU shared memory, but device is {self.device}; "
                "use device='cpu', or update='averaged' for GPUs"
            )
        self._check_policy_for_space(policy)
        env = getattr(self, "env", None)
        if self.n_workers > 1 and env is not None:
            pickle_env(env)  # an env that cannot reach the workers fails here, not in a worker
            split_plan(self)  # so does an impossible worker_envs="split"
        prepare_learners(self.n_workers)

    def _init_noise_options(self, noise_resample: str) -> None:
        check_choice("noise_resample", noise_resample, NOISE_RESAMPLE)
        self.noise_resample = noise_resample

    def _init_lr_scaling(self, lr_scaling: str) -> None:
        check_choice("lr_scaling", lr_scaling, LR_SCALINGS)
        self.lr_scaling = lr_scaling

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """SB3's ``_update_learning_rate``, its schedule times :func:`~sb3_noisy_a3c.parallel.common.lr_factor`
        (1 but while averaged learners on copies of the envs run: the rate follows the global batch, ``lr_scaling``)."""
        # a model saved before lr_scaling existed keeps the rate of one learner
        parallel = getattr(self, "_parallel", None)  # NoisyRecurrentPPO runs one learner
        factor = lr_factor(getattr(self, "lr_scaling", "none"), getattr(parallel, "batch_factor", 1))
        rate = factor * self.lr_schedule(self._current_progress_remaining)
        self.logger.record("train/learning_rate", rate)
        for optimizer in optimizers if isinstance(optimizers, list) else [optimizers]:
            update_learning_rate(optimizer, rate)

    def _get_policy_from_name(self, policy_name: str) -> type[BasePolicy]:
        if policy_name in self.policy_aliases:
            return self.policy_aliases[policy_name]
        raise ValueError(
            f"Unknown policy {policy_name!r} for {type(self).__name__}; "
            f"registered names: {', '.join(self.policy_aliases)} (or pass a policy class)"
        )

    def _check_policy_for_space(self, policy: str | type[BasePolicy]) -> None:
        """Dict observations need a MultiInput policy: say so before SB3 fails deep inside."""
        space = getattr(self, "observation_space", None)  # absent while SB3's load() rebuilds the model
        if isinstance(space, spaces.Dict) and isinstance(policy, str) and "MultiInput" not in policy:
            multi = [name for name in self.policy_aliases if "MultiInput" in name]
            raise ValueError(
                f"{policy} cannot take a Dict observation space; use {' or '.join(multi)} "
                f"(observation keys: {', '.join(space.spaces)})"
            )

    def _check_action_space(self, env: Any) -> None:
        """A ValueError naming the accepted action spaces (SB3 only asserts)."""
        space = getattr(env, "action_space", None)
        if space is not None and not isinstance(space, SUPPORTED_ACTION_SPACES):
            accepted = ", ".join(cls.__name__ for cls in SUPPORTED_ACTION_SPACES)
            raise ValueError(f"{type(self).__name__} supports {accepted} action spaces, got {space}")

    @property
    def noisy_policy(self) -> NoisyActorCriticPolicy | None:
        """The policy if it has noisy layers, else ``None`` (plain SB3 policies are accepted)."""
        policy = getattr(self, "policy", None)  # set by the algorithm's _setup_model
        return policy if isinstance(policy, NoisyActorCriticPolicy) else None

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        policy = self.noisy_policy
        if policy is None:
            return self._rollout_loop(env, callback, rollout_buffer, n_rollout_steps)
        if self.noise_resample == "rollout":
            # One noise sample per rollout, kept for the gradient step that follows
            policy.sample_noise()
        else:
            policy.set_noise(True)
        step = self.noise_resample == "step"
        policy.resample_noise_each_forward = step
        self._step_noise = None
        policy.recorded_draws = [] if step and self.learns_on_step_noise else None
        try:
            complete = self._rollout_loop(env, callback, rollout_buffer, n_rollout_steps)
            if complete and policy.recorded_draws is not None:
                self._step_noise = _draws_by_position(policy.recorded_draws, rollout_buffer)
            return complete
        finally:
            policy.resample_noise_each_forward = False
            policy.recorded_draws = None

    def _rollout_batches(
        self, batch_size: int | None
    ) -> Iterator[tuple[RolloutBufferSamples, contextlib.AbstractContextManager[None]]]:
        """
        The batches of ``rollout_buffer.get(batch_size)``, each with the context in which to evaluate it:
        with ``noise_resample="step"``, each sample passes through the noisy layers with the draw that
        chose its action (the gradient is that of the policy that acted); otherwise the rollout's one
        draw, already in place (a context that does nothing).

        :param batch_size: Samples per batch (None: the whole rollout)
        """
        buffer, policy, noise = self.rollout_buffer, self.noisy_policy, self._step_noise
        if policy is None or noise is None:
            for data in buffer.get(batch_size):
                yield data, contextlib.nullcontext()
            return
        draws, draw_of = noise
        size = buffer.buffer_size * buffer.n_envs
        # the permutation get() draws next from numpy's generator, looked at without drawing it
        state = np.random.get_state()
        order = np.random.permutation(size)
        np.random.set_state(state)
        flat = draw_of.swapaxes(0, 1).reshape(-1)  # the buffer's flattened order (env-major, swap_and_flatten)
        step = size if batch_size is None else batch_size
        for start, data in zip(range(0, size, step), buffer.get(batch_size), strict=True):
            draw = th.as_tensor(flat[order[start : start + step]], device=self.device)
            yield data, policy.per_sample_noise(draws, draw)

    def _rollout_loop(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int) -> bool:
        """The loop that fills the buffer: SB3's, unless the algorithm has a faster one for ``env``."""
        return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)  # type: ignore[misc]

    def save(self, path: Any, exclude: Any = None, include: Any = None) -> None:
        """SB3's ``save``, with the saving class named in the file's data (``load`` of another class then says so)."""
        setattr(self, SAVED_BY_KEY, class_name(type(self)))
        super().save(path, exclude, include)  # type: ignore[misc]

    @classmethod
    def load(cls, path: Any, *args: Any, **kwargs: Any) -> Any:
        """
        SB3's ``load``, refusing a file another algorithm saved (SB3 builds the calling class from any file, with
        the other algorithm's settings, or fails on a bare ``AssertionError``): the error names the class that saved
        it. Files of this class and of its SB3 base (``A2C`` for ``NoisyA3C``, ``PPO`` for ``NoisyPPO``) load.
        See :meth:`~stable_baselines3.common.base_class.BaseAlgorithm.load` for the arguments.
        """
        check_saved_by(cls, path)
        return super().load(path, *args, **kwargs)  # type: ignore[misc]

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_step_noise"]  # type: ignore[misc]  # the rollout's, not the model's

    def _record_noise(self) -> None:
        policy = self.noisy_policy
        if policy is None:
            return
        for name, value in policy.noise_sigma_means().items():
            self.logger.record(f"noise/sigma_mean_{name.replace('.', '_')}", value)


def _draws_by_position(recorded: list[tuple[NoiseDraw, int]], buffer: RolloutBuffer) -> tuple[list[NoiseDraw], np.ndarray]:
    """
    The draw of each (step, env) of a full rollout, from the policy's draws in the order it acted: each
    forward pass acted for the next ``batch`` envs of the step (all of them, or one group of a pipelined
    rollout, groups in env order).

    :param recorded: (draw, batch size) of every forward pass of the rollout
    :param buffer: The rollout's buffer
    :return: The draws and an array (n_steps, n_envs) of draw indices
    """
    sizes = [batch for _, batch in recorded]
    expected = buffer.buffer_size * buffer.n_envs
    if sum(sizes) != expected:
        raise RuntimeError(f"the policy acted for {sum(sizes)} samples in a rollout of {expected}")
    draw_of = np.repeat(np.arange(len(sizes)), sizes).reshape(buffer.buffer_size, buffer.n_envs)
    return [draw for draw, _ in recorded], draw_of
