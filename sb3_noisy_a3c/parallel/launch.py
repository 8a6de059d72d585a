"""The entry point of the algorithms into the parallel learners: which mechanism runs a ``learn()`` call."""

from __future__ import annotations

from sb3_noisy_a3c.parallel.averaged import learn_averaged, torchrun_world
from sb3_noisy_a3c.parallel.common import LearnArgs
from sb3_noisy_a3c.parallel.guard import check_main_guard
from sb3_noisy_a3c.parallel.hogwild import learn_async
from sb3_noisy_a3c.parallel.processes import start_learner_server
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm


def wants_parallel(model: ParallelAlgorithm) -> bool:
    """
    Whether ``model.learn()`` must go through :func:`learn_parallel`: several learners were asked for,
    or this process was launched by torchrun, and the model is not already one of the learners.

    :param model: The model being trained
    """
    return model._parallel is None and (model.n_workers > 1 or torchrun_world() is not None)


def prepare_learners(n_workers: int) -> None:
    """
    Called when a model is built: with several learners to start in this process (not under torchrun,
    whose processes are the learners), start their fork server now, so that its imports run while
    the caller goes on and ``learn()`` starts the learners in a fraction of a second.

    :param n_workers: The model's number of learners
    """
    if n_workers > 1 and torchrun_world() is None:
        start_learner_server()


def learn_parallel(model: ParallelAlgorithm, args: LearnArgs) -> None:
    """
    Train ``model`` with ``model.n_workers`` learners, by ``model.update``.

    :param model: The model (any algorithm implementing the protocol); the workers rebuild it with its class
    :param args: ``learn()``'s arguments
    """
    if model.update == "async" or torchrun_world() is None:
        check_main_guard()  # the processes this call starts would run the caller's script again
    if model.update == "async":
        if torchrun_world() is not None:
            raise ValueError("update='async' runs its workers itself; launch it with python, not torchrun")
        learn_async(model, args)
    else:
        learn_averaged(model, args)
