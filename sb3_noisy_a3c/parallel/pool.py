"""Process pools that end with the command: the learners of one parallel ``learn()`` call (either update
mechanism), and a pool for independent runs (the main job's seeds, the benchmarks' sweeps)."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from multiprocessing.context import ForkServerContext, SpawnContext
from multiprocessing.pool import Pool
from multiprocessing.process import BaseProcess
from types import FrameType
from typing import Any

from sb3_noisy_a3c.parallel.payload import model_bytes, pickle_env, remove_payload, write_payload
from sb3_noisy_a3c.parallel.processes import (
    STOP_GRACE_S,
    WorkerReport,
    describe_exit,
    drain_reports,
    exit_with_parent,
    stop_processes,
    threads_per_worker,
)
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm
from sb3_noisy_a3c.parallel.split import env_shares


def learner_envs(model: ParallelAlgorithm, overrides: dict[str, Any] | None) -> bytes | list[bytes]:
    """
    The envs the learners step, pickled: a copy of the model's envs for all of them, or each
    learner's share of them (by rank) when the model's envs are split.

    :param model: The model being trained
    :param overrides: The split's per-learner attributes (:func:`~sb3_noisy_a3c.parallel.split.split_plan`),
        or None for copies
    """
    return pickle_env(model.env) if overrides is None else env_shares(model.env, model.n_workers)


def learner_job(
    model: ParallelAlgorithm, envs: bytes | list[bytes], overrides: dict[str, Any] | None, seed: int, **extra: Any
) -> dict[str, Any]:
    """
    What every learner needs to build its replica (see :func:`~sb3_noisy_a3c.parallel.payload.build_replica`).

    :param model: The model being trained, as it is now (its weights, optimizer state and counters travel)
    :param envs: :func:`learner_envs`
    :param overrides: The split's per-learner attributes, or None
    :param seed: The base seed of every learner's seeds
    :param extra: What the update mechanism's learners need besides
    """
    return {
        "algorithm": type(model),  # the workers run the caller's class, subclasses included
        "env": envs,
        "overrides": overrides or {},
        "model": model_bytes(model),
        "seed": seed,
        "threads": threads_per_worker(model.n_workers, model.worker_threads),
        **extra,
    }


class LearnerPool:
    """
    The learner processes of one ``learn()`` call: the start-up file they read, the queues on which they
    talk to the main process, their start, the watch on how they end and their cleanup.

    Writes ``job`` to a payload file at once (:func:`~sb3_noisy_a3c.parallel.payload.write_payload`);
    :meth:`close` (in the caller's ``finally``) leaves no learner, file or queue thread behind.

    :param context: The multiprocessing context the learners start in (``learner_context()``)
    :param job: The learners' start-up payload (:func:`learner_job`)
    :param name: The learners' process name, before ``-<rank>``
    """

    def __init__(self, context: SpawnContext | ForkServerContext, job: dict[str, Any], name: str) -> None:
        self.context = context
        self.name = name
        #: The learners' messages to the main process (what they say is the update mechanism's)
        self.messages: Any = context.Queue()
        #: Where a failing learner reports its exception (:func:`~sb3_noisy_a3c.parallel.processes.report_failure`)
        self.errors: Any = context.Queue()
        self.payload: str | None = write_payload(job)
        self.learners: dict[int, BaseProcess] = {}
        self.reports: dict[int, WorkerReport] = {}

    def start(self, target: Callable[..., None], ranks: Iterable[int], *args: Any) -> None:
        """
        Start one learner per rank, each running
        ``target(rank, payload, messages, errors, main_pid, environ, *args)`` (``environ``: the main
        process's environment now, which ``worker_guard`` gives the learner).

        :param target: The learners' entry point
        :param ranks: Their ranks
        :param args: What every learner gets besides
        """
        main_pid, environ = os.getpid(), dict(os.environ)
        for rank in ranks:
            self.learners[rank] = self.context.Process(
                target=target,
                args=(rank, self.payload, self.messages, self.errors, main_pid, environ, *args),
                daemon=True,
                name=f"{self.name}-{rank}",
            )
        for proc in self.learners.values():
            proc.start()

    def failures(self) -> dict[int, str]:
        """Why each learner that failed (raised, was killed, exited with an error) stopped, in words, by rank."""
        drain_reports(self.errors, self.reports)
        reasons = {rank: describe_exit(rank, proc, self.reports) for rank, proc in self.learners.items()}
        return {rank: reason for rank, reason in reasons.items() if reason is not None}

    def running(self) -> list[str]:
        """The learners still running, as ``worker <rank> (pid <pid>)``."""
        return [f"worker {rank} (pid {proc.pid})" for rank, proc in self.learners.items() if proc.is_alive()]

    def remove_payload(self) -> None:
        """Delete the payload file, once every learner has read it (:meth:`close` does in any case)."""
        remove_payload(self.payload)
        self.payload = None

    def close(self, grace_s: float = STOP_GRACE_S) -> None:
        """
        End the learners (``grace_s`` to end on their own, then SIGTERM, then SIGKILL), delete the payload
        and close the queues without waiting on what no one will read.

        :param grace_s: Seconds the learners get to finish
        """
        stop_processes(list(self.learners.values()), grace_s=grace_s)
        self.remove_payload()
        for q in (self.messages, self.errors):
            q.close()
            q.cancel_join_thread()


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
