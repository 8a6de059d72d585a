"""The process pool of the benchmarks' sweeps: no worker outlives the command that started it."""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
from collections.abc import Iterator
from multiprocessing.pool import Pool
from types import FrameType

#: prctl option that has the kernel signal a process when its parent dies (Linux)
PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """Pool initializer: a SIGTERM from the kernel when the parent dies, however it dies (a SIGKILL too)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the parent died before the request was in place
        os._exit(1)


@contextlib.contextmanager
def worker_pool(processes: int, maxtasksperchild: int | None = None) -> Iterator[Pool]:
    """
    A ``spawn`` pool whose workers end with the command: a SIGTERM to the command leaves through the
    pool's ``with`` block (which terminates the workers), and each worker asks the kernel for a SIGTERM
    when its parent dies, so a killed command leaves none behind either.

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
