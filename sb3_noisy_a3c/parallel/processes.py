"""The learner processes' life: their start method, watchers, failure reports, threads and their stop."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import select
import signal
import socket
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.context import ForkServerContext, SpawnContext
from typing import Any

import torch as th

from sb3_noisy_a3c.parallel.guard import unguarded_main

#: How long stopping workers may take before they are killed (SIGINT must stop all within 10 s)
STOP_GRACE_S = 5.0

#: What the learners' fork server imports once, before any learner forks from it (``torch._dynamo``:
#: what every torch optimizer's first construction imports)
LEARNER_PRELOAD: tuple[str, ...] = ("torch", "torch._dynamo", "stable_baselines3", "sb3_noisy_a3c")


def _forkserver_preload() -> list[str] | None:
    """The fork server's preload list (Python's default: ``["__main__"]``), or None where there is no fork server."""
    if "forkserver" not in mp.get_all_start_methods():
        return None
    from multiprocessing import forkserver

    return list(getattr(forkserver._forkserver, "_preload_modules", ["__main__"]))


def learner_context() -> SpawnContext | ForkServerContext:
    """
    The multiprocessing context the learners start in: ``forkserver`` where the platform has one, else ``spawn``.

    A spawned learner imports torch, SB3 and this package, and its optimizer imports ``torch._dynamo``
    (5-8 s on 2 cores, before a step is taken); the fork server imports them once per process, from
    the model's construction on (:func:`start_learner_server`), and each learner forks from it in a
    fraction of a second. The server never runs a torch op, so its children may use OpenMP threads
    (a child forked from a process that has used them hangs in its first parallel region).
    """
    preload = _forkserver_preload()
    if preload is None:
        return mp.get_context("spawn")
    if preload == ["__main__"]:
        # Python's default, which would run the caller's main module in the server: the learners only
        # need what they import. (An already running server keeps what it has.)
        mp.set_forkserver_preload(list(LEARNER_PRELOAD))
    return mp.get_context("forkserver")


def start_learner_server() -> None:
    """
    Start the learners' fork server in the background (it imports :data:`LEARNER_PRELOAD` while the
    caller goes on), so that ``learn()`` finds it ready. Nothing where there is no fork server, and
    nothing inside a process that multiprocessing is still bootstrapping (a main module without the
    ``if __name__ == "__main__"`` guard, run again in a child).
    """
    context = learner_context()
    if context.get_start_method() != "forkserver" or getattr(mp.current_process(), "_inheriting", False):
        return
    if unguarded_main() is not None:  # learn() will refuse; no server for it
        return
    from multiprocessing import forkserver

    forkserver.ensure_running()


def exit_with_process(pid: int, exit_code: int, name: str = "process-watch", poll_s: float = 0.5) -> None:
    """
    Start a daemon thread that ends this process (``os._exit``) once process ``pid`` has exited, however
    it died (a SIGKILL too): the main process of a learner that forked from the fork server, whose
    parent is the server.

    :param pid: The process to outlive no longer than ``poll_s``
    :param exit_code: This process's exit status when it is gone
    :param name: The thread's name
    :param poll_s: Seconds between checks
    """
    try:
        handle = os.pidfd_open(pid)  # readable once the process has exited, reaped or not
    except ProcessLookupError:
        os._exit(exit_code)
    except (AttributeError, OSError):  # no pidfd (before Linux 5.3): probe the pid
        handle = None

    def gone() -> bool:
        if handle is not None:
            return bool(select.select([handle], [], [], poll_s)[0])
        time.sleep(poll_s)
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass
        return False

    def watch() -> None:
        while not gone():
            pass
        os._exit(exit_code)

    threading.Thread(target=watch, name=name, daemon=True).start()


def threads_per_worker(n_workers: int, requested: int | None = None) -> int:
    """
    Torch threads for each of ``n_workers`` processes, so that together they do not oversubscribe the cores.

    :param n_workers: Number of learner processes
    :param requested: An explicit thread count (``worker_threads``), which wins
    """
    if requested is not None:
        return requested
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, cores // n_workers)


def free_port() -> int:
    """A free TCP port on 127.0.0.1 for the process group's rendezvous."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class WorkerReport:
    """What a failed worker said before dying."""

    rank: int
    pid: int
    error: str


def describe_exit(rank: int, process: Any, reports: dict[int, WorkerReport]) -> str | None:
    """
    Why a worker stopped, in words, or None if it is still running or ended cleanly.

    :param rank: The worker's rank
    :param process: Its multiprocessing Process
    :param reports: Errors the workers sent before exiting, by rank
    """
    if rank in reports:
        return f"worker {rank} (pid {reports[rank].pid}) raised: {reports[rank].error}"
    code = process.exitcode
    if code is None or code == 0:
        return None
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"worker {rank} (pid {process.pid}) was killed by {name}"
    return f"worker {rank} (pid {process.pid}) exited with status {code}"


def drain_reports(queue: Any, reports: dict[int, WorkerReport]) -> None:
    """
    Move every error report waiting in ``queue`` into ``reports``.

    :param queue: The multiprocessing queue workers report on
    :param reports: Reports by rank, updated in place
    """
    while True:
        try:
            rank, pid, error = queue.get_nowait()
        except Exception:  # queue.Empty, or a queue already closed
            return
        reports[rank] = WorkerReport(rank, pid, error)


def stop_processes(processes: list[Any], grace_s: float = STOP_GRACE_S) -> None:
    """
    End worker processes: wait ``grace_s``, then SIGTERM, then SIGKILL; leaves none behind.

    :param processes: multiprocessing Processes
    :param grace_s: Seconds to wait before terminating
    """
    processes = [proc for proc in processes if proc.pid is not None]  # one that never started has nothing to stop
    deadline = time.monotonic() + grace_s
    for proc in processes:
        proc.join(timeout=max(0.0, deadline - time.monotonic()))
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=2.0)
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=2.0)


def exit_with_parent(parent: int, exit_code: int, name: str = "parent-watch", poll_s: float = 0.5) -> None:
    """
    Start a daemon thread that ends this process (``os._exit``) once its parent process ``parent`` is gone,
    however it died (a SIGKILL too). A process-level watch: the kernel's PR_SET_PDEATHSIG fires when the
    parent *thread* that spawned this process ends, which is not the same thing.

    :param parent: The parent's pid (``os.getppid()`` while it lives)
    :param exit_code: This process's exit status when orphaned
    :param name: The thread's name
    :param poll_s: Seconds between checks
    """

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(exit_code)

    threading.Thread(target=watch, name=name, daemon=True).start()


def worker_guard(rank: int, error_queue: Any, main_pid: int, environ: dict[str, str]) -> None:
    """
    Set up a worker process: take the main process's environment variables as they are now (a learner
    forked from the fork server has the server's, from when it started), ignore SIGINT (the main
    process stops the workers) and exit if the main process disappears, so that no worker outlives it.

    :param rank: The worker's rank (for messages)
    :param error_queue: Queue on which the worker reports a failure
    :param main_pid: The main process's pid (this process's parent, or the fork server's parent)
    :param environ: The main process's ``os.environ`` when it started the worker
    """
    if environ != os.environ:
        os.environ.clear()
        os.environ.update(environ)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if main_pid == os.getppid():
        exit_with_parent(main_pid, 3, name=f"worker-{rank}-parent-watch")
    else:
        exit_with_process(main_pid, 3, name=f"worker-{rank}-main-watch")


def report_failure(rank: int, error_queue: Any, exc: BaseException) -> None:
    """
    Send a worker's exception to the main process.

    :param rank: The worker's rank
    :param error_queue: The queue to send on
    :param exc: The exception
    """
    text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    with contextlib.suppress(Exception):
        error_queue.put((rank, os.getpid(), text))
        error_queue.close()
        error_queue.join_thread()


@contextlib.contextmanager
def deferred_sigint() -> Iterator[None]:
    """
    Hold a Ctrl-C (SIGINT) until the block ends, so that an optimizer step is never cut in half and
    the weights stay consistent. Outside the main thread it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[Any] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if received:
            raise KeyboardInterrupt


def set_worker_threads(threads: int) -> None:
    """
    Set the torch thread count of a worker process.

    :param threads: Threads for intra-op parallelism
    """
    th.set_num_threads(threads)
    with contextlib.suppress(RuntimeError):  # only settable before the first parallel op
        th.set_num_interop_threads(1)
