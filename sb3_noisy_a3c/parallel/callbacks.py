"""Callbacks of parallel training: the global step count and the progress bar over all learners."""

from __future__ import annotations

from collections.abc import Callable

from stable_baselines3.common.callbacks import BaseCallback, ProgressBarCallback


class GlobalSteps(BaseCallback):
    """
    First callback of every learner in averaged mode: the K learners step in lockstep, so each step
    of one learner's ``n_envs`` environments is ``K * n_envs`` global steps. ``num_timesteps`` (and so
    ``learn(total_timesteps)``, the logger and every later callback) counts all learners' steps.

    It also carries finished episodes between learners: it collects this learner's
    (``outbox``, sent at the next all-reduce), and on rank 0 it appends the other learners' episodes
    (``inbox``) to this step's ``infos`` list, in place, as Monitor's ``{"episode": ...}`` entries, so that
    the later callbacks and SB3's episode statistics see every learner's episodes. SB3 reads only the
    first ``n_envs`` entries of ``infos`` for anything else.

    :param n_workers: Number of learners
    :param should_stop: Called at every step; training stops when it returns True
    """

    def __init__(self, n_workers: int, should_stop: Callable[[], bool]) -> None:
        super().__init__()
        self.n_workers = n_workers
        self.should_stop = should_stop
        self.outbox: list[dict[str, float]] = []
        self.inbox: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        assert self.model is not None
        self.model.num_timesteps += (self.n_workers - 1) * self.training_env.num_envs
        infos = self.locals.get("infos")
        if isinstance(infos, list):
            self.outbox.extend({k: float(v) for k, v in info["episode"].items()} for info in infos if "episode" in info)
            if self.inbox:
                infos.extend({"episode": ep} for ep in self.inbox)
                self.inbox = []
        return not self.should_stop()


class GlobalProgressBar(ProgressBarCallback):
    """SB3's progress bar, advancing by the steps of all learners.

    :param n_workers: Global env steps per step of the callback's ``training_env``: the number of
        learners in lockstep, each stepping that many envs (1 where ``training_env`` holds them all)
    """

    def __init__(self, n_workers: int) -> None:
        super().__init__()
        self.n_workers = n_workers

    def _on_step(self) -> bool:
        self.pbar.update(self.training_env.num_envs * self.n_workers)
        return True
