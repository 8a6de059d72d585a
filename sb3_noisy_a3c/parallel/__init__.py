"""Parallel learners: averaged gradients over torch.distributed, and asynchronous Hogwild A3C."""

from sb3_noisy_a3c.parallel.common import UPDATE_MODES, WorkerError

__all__ = ["UPDATE_MODES", "WorkerError"]
