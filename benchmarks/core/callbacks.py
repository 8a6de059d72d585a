"""Callbacks the benchmark scripts share."""

from __future__ import annotations

import time
from typing import Any

from stable_baselines3.common.callbacks import EvalCallback


class GlobalStepEval(EvalCallback):
    """
    SB3's EvalCallback, evaluating every ``every`` global env steps whatever a callback step is worth (a step of
    parallel learners counts all their envs).

    :param every: Global env steps between evaluations
    :param eval_env: The evaluation env
    :param kwargs: Passed to ``EvalCallback`` (``n_eval_episodes``, ``callback_on_new_best``, ...)
    """

    def __init__(self, every: int, eval_env: Any, **kwargs: Any) -> None:
        super().__init__(eval_env, eval_freq=1, **kwargs)
        self.every = every
        self.next_eval = every
        #: ``time.perf_counter()`` at the first env step: the learners have started
        self.first_step: float | None = None

    def _on_step(self) -> bool:
        if self.first_step is None:
            self.first_step = time.perf_counter()
        if self.num_timesteps < self.next_eval:
            return True
        self.next_eval += self.every
        return super()._on_step()
