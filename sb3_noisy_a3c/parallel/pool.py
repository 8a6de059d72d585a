"""A process pool for independent runs (the main job's seeds, the benchmarks' sweeps): no worker outlives the command."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Iterator
from multiprocessing.pool import Pool
from types import FrameType

from sb3_noisy_a3c.parallel.processes import exit_with_parent


def _die_with_parent(parent: int) -> None:
    """
    Pool initializer: the worker exits when its parent process dies. Not by the kernel's PR_SET_PDEATHSIG,
    which signals when the parent *thread* ends: the pool spawns replacement workers (``maxtasksperchild``)
    from its worker-handler thread, which ends inside ``terminate()``; a replacement killed there while it
    waits on the task queue dies holding the queue's lock, and ``terminate()`` then waits for that lock forever.
    """
    exit_with_parent(parent, 1)  # also when the parent died before the worker started


@contextlib.contextmanager
def worker_pool(processes: int, maxtasksperchild: int | None = None) -> Iterator[Pool]:
    """
    A ``spawn`` pool whose workers end with the command: a SIGTERM to the command leaves through the
    pool's ``with`` block (which terminates the workers), and each worker watches its parent and exits
    when it dies, so a killed command leaves none behind either.

    :param processes: Worker processes
    :param maxtasksperchild: Tasks before a worker is replaced (None: never)
    """

    def leave(signum: int, frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, leave)
    try:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(
            processes, initializer=_die_with_parent, initargs=(os.getpid(),), maxtasksperchild=maxtasksperchild
        ) as pool:
            yield pool
    finally:
        signal.signal(signal.SIGTERM, previous)
