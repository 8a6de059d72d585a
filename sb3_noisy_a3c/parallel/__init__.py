"""Parallel learners for any on-policy algorithm that implements :class:`ParallelAlgorithm`: averaged
gradients over torch.distributed, and asynchronous Hogwild updates."""

from sb3_noisy_a3c.parallel.common import UPDATE_MODES, LearnArgs, WorkerError, check_parallel_options
from sb3_noisy_a3c.parallel.launch import learn_parallel, prepare_learners, wants_parallel
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm, ParallelContext, Reduced

__all__ = [
    "UPDATE_MODES",
    "LearnArgs",
    "ParallelAlgorithm",
    "ParallelContext",
    "Reduced",
    "WorkerError",
    "check_parallel_options",
    "learn_parallel",
    "prepare_learners",
    "wants_parallel",
]
