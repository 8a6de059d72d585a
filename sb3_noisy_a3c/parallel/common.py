"""What both parallel update mechanisms share: worker processes, their faults, threads and steps."""

from __future__ import annotations

import ast
import contextlib
import hashlib
import inspect
import io
import multiprocessing as mp
import os
import select
import signal
import socket
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing.context import ForkServerContext, SpawnContext
from pathlib import Path
from typing import Any

import cloudpickle
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, ProgressBarCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

from sb3_noisy_a3c.common.validation import check_choice, check_int
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm

UPDATE_MODES: tuple[str, ...] = ("averaged", "async")
#: ``lr_scaling`` values and the power of the batch factor each multiplies the learning rate by
_LR_EXPONENTS: dict[str, float] = {"none": 0.0, "linear": 1.0, "sqrt": 0.5}
#: ``lr_scaling`` values: how the learning rate follows an averaged update's global batch
LR_SCALINGS: tuple[str, ...] = tuple(_LR_EXPONENTS)
#: Seeds of worker k: ``seed + k * SEED_STRIDE`` (environments and noise), distinct for every worker
SEED_STRIDE = 10_007
#: How long stopping workers may take before they are killed (SIGINT must stop all within 10 s)
STOP_GRACE_S = 5.0
#: What the learners' fork server imports once, before any learner forks from it (``torch._dynamo``:
#: what every torch optimizer's first construction imports)
LEARNER_PRELOAD: tuple[str, ...] = ("torch", "torch._dynamo", "stable_baselines3", "sb3_noisy_a3c")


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


def _guarded_lines(path: str) -> list[tuple[int, int]] | None:
    """Line ranges of the ``if __name__ == "__main__":`` blocks of a script, or None if it cannot be read."""
    try:
        tree = ast.parse(Path(path).read_text(), filename=path)
    except (OSError, SyntaxError, ValueError):
        return None

    def is_main_test(test: ast.expr) -> bool:
        if not (isinstance(test, ast.Compare) and len(test.ops) == 1 and isinstance(test.ops[0], ast.Eq)):
            return False
        sides = [test.left, test.comparators[0]]
        names = [side for side in sides if isinstance(side, ast.Name) and side.id == "__name__"]
        constants = [side for side in sides if isinstance(side, ast.Constant) and side.value == "__main__"]
        return len(names) == 1 and len(constants) == 1

    return [
        (node.lineno, node.end_lineno or node.lineno)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and is_main_test(node.test)
    ]


def unguarded_main() -> str | None:
    """
    The main script's path when the caller runs this from the script's top level outside
    ``if __name__ == "__main__":``, else None. Every learner process runs the main script again, as
    multiprocessing's children do: a script that starts training at its top level would start it again
    in each learner, which multiprocessing refuses there, so the learners die at start-up.
    """
    path = getattr(sys.modules.get("__main__"), "__file__", None)
    if path is None:  # an interactive session or ``python -c``: nothing is run again
        return None
    frame = inspect.currentframe()
    while frame is not None and not (frame.f_code.co_name == "<module>" and frame.f_globals.get("__name__") == "__main__"):
        frame = frame.f_back
    if frame is None:  # the main script is not on the stack (a thread, a callback of an event loop)
        return None
    blocks = _guarded_lines(str(path))
    if blocks is None:  # no source to read: nothing to say
        return None
    line = frame.f_lineno
    return None if any(first <= line <= last for first, last in blocks) else str(path)


def check_main_guard() -> None:
    """Raise a RuntimeError, before any learner starts, where :func:`unguarded_main` finds the caller unguarded."""
    path = unguarded_main()
    if path is not None:
        raise RuntimeError(
            f"n_workers > 1 starts learner processes, and each runs the main script ({path}) again: this script "
            'calls learn() at its top level, outside `if __name__ == "__main__":`, so every learner would start '
            "training again (and multiprocessing stops it there). Put the code that builds and trains the model "
            "under that guard (as in the README), or use n_workers=1"
        )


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


def _rebuild_wrapper(cls: type[VecEnvWrapper], state: dict[str, Any]) -> VecEnvWrapper:
    """A VecEnv wrapper from its attributes, less the class members that SB3 caches on it."""
    wrapper = cls.__new__(cls)
    wrapper.__dict__.update(state)
    wrapper.class_attributes = dict(inspect.getmembers(cls))
    return wrapper


class _EnvPickler(cloudpickle.CloudPickler):
    """cloudpickle, plus SB3's VecEnv wrappers: they cache their class's members (an ABC's, which do
    not pickle), and VecNormalize pickles itself without the VecEnv it wraps (SB3 saves only its statistics)."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, VecEnvWrapper):
            state = {k: v for k, v in obj.__dict__.items() if k != "class_attributes"}
            return _rebuild_wrapper, (type(obj), state)
        return super().reducer_override(obj)


def dumps_env(env: Any) -> bytes:
    """
    A VecEnv as bytes, wrappers included (see :class:`_EnvPickler`).

    :param env: The VecEnv
    """
    buffer = io.BytesIO()
    _EnvPickler(buffer).dump(env)
    return buffer.getvalue()


def pickle_env(env: Any) -> bytes:
    """
    The training environment as bytes for the worker processes, or a ValueError before any starts.

    :param env: The model's VecEnv
    """
    try:
        return dumps_env(env)
    except Exception as exc:
        raise ValueError(
            f"The environment cannot be pickled to a worker process ({type(exc).__name__}: {exc}). "
            "With n_workers > 1, pass an env id, a DummyVecEnv of picklable environments (make_vec_env), "
            "or a VecEnv wrapper around one; SubprocVecEnv cannot be sent to workers."
        ) from None


def model_bytes(model: ParallelAlgorithm) -> bytes:
    """
    The model (weights, optimizer state, counters) as SB3 saves it, for building replicas.

    :param model: The model to copy
    """
    buffer = io.BytesIO()
    model.save(buffer)
    return buffer.getvalue()


def weights_checksum(policy: th.nn.Module) -> str:
    """
    SHA-256 of the policy's parameters and non-noise buffers, to check that replicas are identical.

    :param policy: The policy
    """
    digest = hashlib.sha256()
    for name, tensor in policy.state_dict().items():
        if not name.endswith("_epsilon"):  # every learner draws its own noise
            digest.update(name.encode())
            digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def write_payload(job: dict[str, Any]) -> str:
    """
    Write what the workers need to start (the algorithm's class, the model, the env) to a private file.

    The payload does not travel in the spawned process's arguments: those are written into the
    child's pipe by ``Process.start()``, which blocks for ever once the pipe is full if the child
    dies before reading it (the parent itself holds the pipe's read end until the write ends). A file
    is never a wait: a child that dies before reading it is simply seen dead.

    :param job: The payload; ``job["algorithm"]`` is the model's class (cloudpickle sends a class of
        an importable module by reference and one of ``__main__`` by value)
    :return: The file's path; the caller deletes it (:func:`remove_payload`)
    """
    fd, path = tempfile.mkstemp(prefix="noisy-a3c-", suffix=".payload")  # mode 0600
    with os.fdopen(fd, "wb") as file:
        cloudpickle.dump(job, file)
    return path


def read_payload(path: str) -> dict[str, Any]:
    """
    A worker's start-up payload, written by :func:`write_payload`.

    :param path: The file's path
    """
    with open(path, "rb") as file:
        job: dict[str, Any] = cloudpickle.load(file)
    return job


def remove_payload(path: str | None) -> None:
    """
    Delete a payload file (once every worker has started or stopped).

    :param path: The file's path, or None
    """
    if path is not None:
        with contextlib.suppress(OSError):
            os.unlink(path)


def build_replica(job: dict[str, Any], rank: int, device: str) -> ParallelAlgorithm:
    """
    A learner's replica, in a worker process: the model from ``job["model"]``, rebuilt with the
    caller's class (``job["algorithm"]``, so a subclass runs in every learner), on its own copy of the
    environments, with its own seeds (environments and noise) and no logging.

    :param job: What the main process sent: ``algorithm``, ``model``, ``env`` (bytes: a copy of the
        model's envs; or a list of bytes: each learner's share of them, by rank), ``overrides`` (the
        attributes of one learner of a split, see :mod:`~sb3_noisy_a3c.parallel.split`), ``seed``, ``threads``
    :param rank: The learner's rank (its seeds are ``seed + rank * SEED_STRIDE``)
    :param device: Torch device of the replica
    """
    set_worker_threads(job["threads"])
    env_bytes = job["env"][rank] if isinstance(job["env"], list) else job["env"]
    env = cloudpickle.loads(env_bytes)
    model: ParallelAlgorithm = job["algorithm"].load(io.BytesIO(job["model"]), env=env, device=device)
    for name, value in job.get("overrides", {}).items():
        setattr(model, name, value)
    model._last_obs = None  # this learner's own environments start fresh
    model.set_random_seed(job["seed"] + rank * SEED_STRIDE)
    model.set_logger(null_logger())
    return model


def null_logger() -> Logger:
    """A logger that writes nothing: workers other than the main one do not log."""
    return Logger(folder=None, output_formats=[])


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


def set_worker_threads(threads: int) -> None:
    """
    Set the torch thread count of a worker process.

    :param threads: Threads for intra-op parallelism
    """
    th.set_num_threads(threads)
    with contextlib.suppress(RuntimeError):  # only settable before the first parallel op
        th.set_num_interop_threads(1)
