"""The contract between an on-policy algorithm and the parallel learners, in both directions.

- :class:`ParallelAlgorithm` is what the drivers (:func:`~sb3_noisy_a3c.parallel.launch.learn_parallel`)
  need of the model: SB3's ``OnPolicyAlgorithm`` members they touch, plus ``_learn_in_process`` (SB3's
  own loop) and the parallel settings. NoisyA3C and NoisyPPO implement it; the workers rebuild the
  model with ``type(model)``, so a subclass runs in every learner.
- :class:`ParallelContext` is what the algorithm's ``train()`` calls while ``model._parallel`` is set:
  reduce the gradients before clipping, then take the optimizer step.

The package imports no algorithm: the algorithms import it.
"""

from __future__ import annotations

import io
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import VecEnv


@dataclass(frozen=True)
class Reduced:
    """
    The result of one gradient reduction.

    :param stopped: A learner announced the end of training: take no step and leave ``train()``
    :param means: The ``statistics`` passed to the reduction, averaged over the learners, in the same
        order (one learner's own values when nothing is averaged)
    """

    stopped: bool
    means: tuple[float, ...] = ()


class ParallelContext(Protocol):
    """What an algorithm's ``train()`` calls on ``model._parallel`` (averaged all-reduce or Hogwild)."""

    #: How many learners' rollouts one update's gradient is averaged over, relative to the batch one
    #: learner's settings describe: K for averaged learners on copies of the envs, 1 for a split (the
    #: global batch is one learner's) and for Hogwild (each learner steps on its own rollout)
    batch_factor: int

    def reduce_gradients(self, params: Sequence[th.Tensor], statistics: Sequence[float] = ()) -> Reduced:
        """
        Combine the gradients of ``params`` across learners, before clipping.

        :param params: The policy's parameters, in the same order on every learner
        :param statistics: Scalars to average with the gradients (as many as the algorithm's
            ``gradient_statistics`` names), e.g. PPO's KL estimate, so that every learner takes the
            same decision from them
        """
        ...

    def optimizer_step(self, optimizer: th.optim.Optimizer, params: Sequence[th.Tensor]) -> None:
        """
        Take the optimizer step with the (reduced, clipped) gradients of ``params``.

        :param optimizer: The replica's optimizer (it holds the current learning rate)
        :param params: The policy's parameters, in optimizer order
        """
        ...


class ParallelAlgorithm(Protocol):
    """What the parallel drivers use of a model; SB3's on-policy algorithms have most of it."""

    #: Names of the scalars the algorithm passes to every ``reduce_gradients`` call (fixed per class:
    #: every all-reduce message, including the end-of-training one, has the same size)
    gradient_statistics: ClassVar[tuple[str, ...]]
    n_workers: int
    update: str
    worker_threads: int | None
    worker_envs: str
    num_timesteps: int
    replica_checksums: list[str]
    _parallel: ParallelContext | None
    _n_updates: int
    _total_timesteps: int
    _last_obs: np.ndarray | dict[str, np.ndarray] | None

    @property
    def seed(self) -> int | None: ...

    @property
    def policy(self) -> BasePolicy: ...

    @property
    def env(self) -> VecEnv | None: ...

    @property
    def n_envs(self) -> int: ...
    @property
    def n_steps(self) -> int: ...

    @property
    def device(self) -> th.device: ...

    @property
    def logger(self) -> Logger: ...

    @property
    def ep_info_buffer(self) -> deque | None: ...

    def save(self, path: io.BytesIO) -> None: ...

    def set_random_seed(self, seed: int | None = None) -> None: ...

    def set_logger(self, logger: Logger) -> None: ...

    def dump_logs(self, iteration: int = 0) -> None: ...

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]: ...

    def _learner_overrides(self, n_workers: int) -> tuple[dict[str, Any], str | None]:
        """
        The attributes of one of ``n_workers`` learners that split the envs (e.g. PPO's minibatch
        size, shared out like the envs), and why they cannot be shared out, if they cannot.
        """
        ...

    def _learn_in_process(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int | None = 100,
        tb_log_name: str = "run",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Any:
        """SB3's learning loop in this process (a learner of K while ``_parallel`` is set)."""
        ...
