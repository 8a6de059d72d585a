"""What both parallel update mechanisms share: their options, settings and errors."""

from __future__ import annotations

import os
from dataclasses import dataclass

from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_noisy_a3c.common.validation import check_choice, check_int
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm

UPDATE_MODES: tuple[str, ...] = ("averaged", "async")

#: ``lr_scaling`` values and the power of the batch factor each multiplies the learning rate by
_LR_EXPONENTS: dict[str, float] = {"none": 0.0, "linear": 1.0, "sqrt": 0.5}

#: ``lr_scaling`` values: how the learning rate follows an averaged update's global batch
LR_SCALINGS: tuple[str, ...] = tuple(_LR_EXPONENTS)

#: Seeds of worker k: ``seed + k * SEED_STRIDE`` (environments and noise), distinct for every worker
SEED_STRIDE = 10_007


@dataclass(frozen=True)
class LearnArgs:
    """
    The arguments of ``learn()``, as the parallel mechanisms pass them on.

    :param total_timesteps: Env steps of all learners together
    :param callback: Callbacks, run by the main process
    :param log_interval: Updates between log dumps
    :param tb_log_name: TensorBoard run name
    :param reset_num_timesteps: As in SB3
    :param progress_bar: SB3's progress bar, counting all learners' steps
    """

    total_timesteps: int
    callback: MaybeCallback = None
    log_interval: int | None = 100
    tb_log_name: str = "NoisyA3C"
    reset_num_timesteps: bool = True
    progress_bar: bool = False


def check_parallel_options(
    n_workers: int, update: str, worker_threads: int | None, modes: tuple[str, ...] = UPDATE_MODES
) -> None:
    """
    Raise a ValueError for impossible parallel settings, before any process starts.

    :param n_workers: Number of learners
    :param update: ``"averaged"`` or ``"async"``
    :param worker_threads: Torch threads per learner, or None
    :param modes: The update modes the algorithm supports
    """
    check_int("n_workers", n_workers)
    check_choice("update", update, modes)
    check_int("worker_threads", worker_threads, allow_none=True)


def lr_factor(scaling: str, batch_factor: int) -> float:
    """
    The factor on the learning rate when an update averages ``batch_factor`` learners' batches:
    1 (``"none"``), ``batch_factor`` (``"linear"``: the step a K-times larger batch affords with
    SGD, Goyal et al. 2017) or its square root (``"sqrt"``: the gradient noise's scale).

    :param scaling: One of ``LR_SCALINGS``
    :param batch_factor: The context's ``batch_factor`` (1: nothing to scale)
    """
    check_choice("lr_scaling", scaling, LR_SCALINGS)
    return float(batch_factor) ** _LR_EXPONENTS[scaling]


def base_seed(model: ParallelAlgorithm) -> int:
    """
    The seed from which every learner's seeds derive: the model's, or a random one (torch's default
    seed is the same in every process, so unseeded workers would all draw the same noise).

    :param model: The model being trained
    """
    return int(model.seed) if model.seed is not None else int.from_bytes(os.urandom(4), "little")


class WorkerError(RuntimeError):
    """A parallel learner failed: it raised, was killed, or its peers lost contact with it."""
