"""The paper's average-gradient parallelisation (Sec. III-B, Fig. 5) over ``torch.distributed``.

K learners, each with its own environments (distinct seeds), its own noise sample and a replica of
the policy, collect a rollout and compute gradients; the gradients are averaged by an all-reduce and
every replica takes the same optimizer step, so the weights stay identical: the same result as "the
main process averages the gradients, updates and broadcasts the weights", with one collective per
update instead of two.

On one machine the main process is rank 0 and spawns ranks 1..K-1 over loopback. Under ``torchrun``
(``env://`` rendezvous) every process is launched by torchrun and joins the same way.
"""

from __future__ import annotations

import os
import queue
import time
from collections.abc import Sequence
from datetime import timedelta
from typing import Any

import cloudpickle
import torch as th
import torch.distributed as dist
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_noisy_a3c.parallel.callbacks import GlobalProgressBar, GlobalSteps
from sb3_noisy_a3c.parallel.common import SEED_STRIDE, LearnArgs, WorkerError, base_seed
from sb3_noisy_a3c.parallel.payload import build_replica, null_logger, read_payload, weights_checksum
from sb3_noisy_a3c.parallel.pool import LearnerPool, learner_envs, learner_job
from sb3_noisy_a3c.parallel.processes import (
    STOP_GRACE_S,
    deferred_sigint,
    free_port,
    learner_context,
    report_failure,
    threads_per_worker,
    worker_guard,
)
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm, Reduced
from sb3_noisy_a3c.parallel.split import learner_share, split_plan

#: The keys of a finished episode (SB3's Monitor) that travel inside the gradient messages
EPISODE_KEYS: tuple[str, ...] = ("r", "l", "t")
#: Seconds a collective may wait for a peer (a peer that dies closes its socket sooner)
COLLECTIVE_TIMEOUT_S = 120.0
#: Seconds the spawned workers may take to start (import torch, build envs and the replica)
STARTUP_TIMEOUT_S = 120.0
#: Seconds rank 0 may take to join the group once every learner has said it is ready (they join at
#: once): a learner that dies in between is named within this, not after a collective timeout
JOIN_TIMEOUT_S = 10.0


def torchrun_world() -> tuple[int, int] | None:
    """``(rank, world_size)`` when this process was launched by torchrun with several processes, else None."""
    if "TORCHELASTIC_RUN_ID" not in os.environ and "MASTER_ADDR" not in os.environ:
        return None
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world < 2:
        return None
    return int(os.environ["RANK"]), world


def _backend(device: th.device, world: int) -> str:
    # NCCL needs one GPU per rank; otherwise gloo (CPU tensors, also fine next to a GPU model)
    if device.type == "cuda" and th.cuda.device_count() >= world:
        return "nccl"
    return "gloo"


class AveragedContext:
    """
    One learner's part in the all-reduce (a :class:`~sb3_noisy_a3c.parallel.protocol.ParallelContext`):
    the algorithm's ``train`` calls :meth:`reduce_gradients` and :meth:`optimizer_step`.

    Every all-reduce message has the same layout, ``[gradients..., statistics..., stop flag]``, so
    that the end-of-training message (:meth:`announce_stop`) meets the peers' gradient messages.

    :param rank: This learner's rank (0 logs, runs callbacks and saves)
    :param world: Number of learners
    :param n_statistics: Scalars averaged with every gradient message (the algorithm's ``gradient_statistics``)
    :param episode_slots: Finished episodes each learner can send inside one gradient message
    :param batch_factor: Learners' rollouts per averaged update relative to one learner's batch: the
        world size for copies of the envs, 1 for a split (what ``lr_scaling`` follows)
    """

    def __init__(self, rank: int, world: int, n_statistics: int = 0, episode_slots: int = 0, batch_factor: int = 1) -> None:
        self.rank = rank
        self.world = world
        self.batch_factor = batch_factor
        self.n_statistics = n_statistics
        #: Finished episodes (``r``, ``l``, ``t``) each learner sends inside every gradient message;
        #: more wait for the next message, and episodes with other keys go by ``all_gather_object``
        self.episode_slots = episode_slots
        #: Set when some learner has announced the end of training (rank 0's callbacks stopped it)
        self.peers_stopped = False
        #: The step counter of this learner, which also carries episodes between learners
        self.steps: GlobalSteps | None = None
        self._sent = 0  # episodes of the outbox in the message being reduced

    @property
    def _region(self) -> int:
        """Floats of one learner's episode region: a count, then ``r, l, t`` per slot."""
        return 1 + len(EPISODE_KEYS) * self.episode_slots

    def _episode_block(self) -> tuple[list[float], float]:
        """The episode part of this learner's message (zeros in the other learners' regions), and
        1.0 if some episode needs ``all_gather_object`` (keys other than ``r``, ``l``, ``t``)."""
        block = [0.0] * (self.world * self._region)
        outbox = self.steps.outbox if self.steps is not None else []
        if any(set(ep) - set(EPISODE_KEYS) for ep in outbox):
            self._sent = 0
            return block, 1.0
        sent = outbox[: self.episode_slots]
        self._sent = len(sent)
        offset = self.rank * self._region
        block[offset] = float(len(sent))
        for i, ep in enumerate(sent):
            start = offset + 1 + len(EPISODE_KEYS) * i
            block[start : start + len(EPISODE_KEYS)] = [float(ep[k]) for k in EPISODE_KEYS]
        return block, 0.0

    def _flat(self, params: Sequence[th.Tensor], statistics: Sequence[float], flag: float) -> th.Tensor:
        if len(statistics) != self.n_statistics:
            raise ValueError(f"expected {self.n_statistics} statistics to average, got {len(statistics)}")
        grads = [p.grad if p.grad is not None else th.zeros_like(p) for p in params]
        device, dtype = params[0].device, params[0].dtype
        block, by_object = self._episode_block()
        tail = th.tensor([*statistics, *block, by_object, flag], device=device, dtype=dtype)
        return th.cat([g.detach().reshape(-1) for g in grads] + [tail])

    def _tail_size(self) -> int:
        return self.n_statistics + self.world * self._region + 2

    def reduce_gradients(self, params: Sequence[th.Tensor], statistics: Sequence[float] = ()) -> Reduced:
        """
        Replace every gradient by its mean over the learners (Fig. 5); the same message carries
        every learner's finished episodes to rank 0.

        :param params: The policy's parameters, in the same order on every learner
        :param statistics: Scalars to average too (``n_statistics`` of them)
        :return: The averaged statistics, and whether a learner announced the end of training (no
            step is taken then)
        """
        flat = self._flat(params, statistics, 0.0)
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        if flat[-1].item() > 0:
            self.peers_stopped = True
            return Reduced(stopped=True)
        n_grads = flat.numel() - self._tail_size()
        tail = flat[n_grads:].tolist()
        means = tuple(v / self.world for v in tail[: self.n_statistics])
        self._receive_episodes(tail[self.n_statistics : -2], by_object=tail[-2] > 0)
        flat = flat[:n_grads] / self.world
        offset = 0
        for p in params:
            n = p.numel()
            if p.grad is None:
                p.grad = th.zeros_like(p)
            p.grad.copy_(flat[offset : offset + n].view_as(p))
            offset += n
        return Reduced(stopped=False, means=means)

    def optimizer_step(self, optimizer: th.optim.Optimizer, params: Sequence[th.Tensor]) -> None:
        """
        Every replica takes the same step with the same averaged gradients.

        :param optimizer: The replica's optimizer
        :param params: The policy's parameters (unused: the optimizer holds them)
        """
        with deferred_sigint():  # a Ctrl-C never leaves half-updated weights
            optimizer.step()

    def _receive_episodes(self, block: list[float], by_object: bool) -> None:
        """Rank 0 takes the other learners' episodes from the reduced message; every learner drops what it sent."""
        if self.steps is None:
            return
        self.steps.outbox = self.steps.outbox[self._sent :]
        if self.rank == 0:
            for rank in range(1, self.world):
                offset = rank * self._region
                for i in range(round(block[offset])):
                    start = offset + 1 + len(EPISODE_KEYS) * i
                    values = block[start : start + len(EPISODE_KEYS)]
                    self.steps.inbox.append({"r": values[0], "l": round(values[1]), "t": values[2]})
        if by_object:
            self._exchange_episodes()

    def _exchange_episodes(self) -> None:
        """Send this learner's finished episodes to rank 0 with ``all_gather_object`` (any keys)."""
        if self.steps is None:
            return
        gathered: list[Any] = [None] * self.world
        dist.all_gather_object(gathered, self.steps.outbox)
        self.steps.outbox = []
        if self.rank == 0:
            self.steps.inbox.extend(ep for rank, episodes in enumerate(gathered) if rank != 0 for ep in episodes)

    def announce_stop(self, params: Sequence[th.Tensor]) -> None:
        """
        Tell the other learners, which wait in :meth:`reduce_gradients`, that training has ended.

        :param params: The policy's parameters (for the size of the message)
        """
        flat = self._flat(params, [0.0] * self.n_statistics, 1.0)
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        self.peers_stopped = True


class _RecordedStop(CallbackList):
    """SB3's CallbackList that remembers whether a callback stopped training (``stopped``)."""

    stopped = False

    def _on_step(self) -> bool:
        going_on = super()._on_step()
        self.stopped = self.stopped or not going_on
        return going_on


def _callbacks(ctx: AveragedContext, callback: MaybeCallback, progress_bar: bool) -> _RecordedStop:
    ctx.steps = GlobalSteps(ctx.world, lambda: ctx.peers_stopped)
    items: list[BaseCallback] = [ctx.steps]
    if ctx.rank == 0:
        if isinstance(callback, list):
            items.extend(callback)
        elif isinstance(callback, BaseCallback):
            items.append(callback)
        elif callback is not None:
            items.append(ConvertCallback(callback))
        if progress_bar:
            items.append(GlobalProgressBar(ctx.world))
    return _RecordedStop(items)


def _context(model: ParallelAlgorithm, rank: int, world: int, split: bool = False) -> AveragedContext:
    # one rollout ends at most one episode per env and step; the learners agree on the largest count
    # (under torchrun each process built its own model), so that every message has the same size
    slots = th.tensor([model.n_steps * model.n_envs], dtype=th.int64)
    dist.all_reduce(slots, op=dist.ReduceOp.MAX)
    # a split's averaged batch is the one learner's settings describe; copies average K of them
    factor = 1 if split else world
    return AveragedContext(rank, world, len(model.gradient_statistics), int(slots.item()), factor)


def _run_rank(model: ParallelAlgorithm, ctx: AveragedContext, args: LearnArgs) -> None:
    model._parallel = ctx
    try:
        callbacks = _callbacks(ctx, args.callback, args.progress_bar)
        model._learn_in_process(
            args.total_timesteps,
            callback=callbacks,
            log_interval=args.log_interval,
            tb_log_name=args.tb_log_name,
            reset_num_timesteps=args.reset_num_timesteps,
        )
        # a callback that stops the last rollout, on the step that reaches the total, skips its update while
        # the peers wait in theirs: the step count alone does not tell
        stopped_early = callbacks.stopped or model.num_timesteps < model._total_timesteps
        if stopped_early and not ctx.peers_stopped:
            ctx.announce_stop(list(model.policy.parameters()))
        # every replica must hold the same weights after the same averaged steps
        checksums: list[Any] = [None] * ctx.world
        dist.all_gather_object(checksums, weights_checksum(model.policy))
        model.replica_checksums = checksums
        if len(set(checksums)) != 1:
            raise WorkerError(f"the replicas' weights differ after training (checksums {checksums})")
    finally:
        model._parallel = None


def _join_group(device: th.device, port: int, rank: int, world: int, timeout_s: float = COLLECTIVE_TIMEOUT_S) -> None:
    """
    Join the process group of the ``world`` learners.

    :param device: The replica's device (chooses the backend)
    :param port: The rendezvous port on 127.0.0.1
    :param rank: This learner's rank
    :param world: Number of learners
    :param timeout_s: Seconds the join may wait for the others; collectives then get
        ``COLLECTIVE_TIMEOUT_S``, where torch can change a group's timeout (else the join waits that long too)
    """
    set_timeout = getattr(dist.distributed_c10d, "_set_pg_timeout", None)  # torch >= 2.3, private
    if not callable(set_timeout):
        timeout_s = COLLECTIVE_TIMEOUT_S
    dist.init_process_group(
        _backend(device, world),
        init_method=f"tcp://127.0.0.1:{port}",
        rank=rank,
        world_size=world,
        timeout=timedelta(seconds=timeout_s),
    )
    if callable(set_timeout) and timeout_s != COLLECTIVE_TIMEOUT_S:
        set_timeout(timedelta(seconds=COLLECTIVE_TIMEOUT_S))


def _worker_main(
    rank: int,
    payload: str,
    status_queue: Any,
    error_queue: Any,
    main_pid: int,
    environ: dict[str, str],
    world: int,
    port: int,
) -> None:
    """Entry point of a learner process (rank >= 1, started by :meth:`LearnerPool.start`); ``payload`` is the
    path of its start-up file."""
    worker_guard(rank, error_queue, main_pid, environ)
    try:
        job = read_payload(payload)
        model = build_replica(job, rank, job["device"])
        status_queue.put(("ready", rank))
        _join_group(model.device, port, rank, world)
        try:
            _run_rank(model, _context(model, rank, world, split=isinstance(job["env"], list)), job["args"])
        finally:
            dist.destroy_process_group()
    except BaseException as exc:
        report_failure(rank, error_queue, exc)
        raise SystemExit(1) from None


def _wait_ready(pool: LearnerPool) -> None:
    """Wait until every spawned learner has said it is ready (on ``pool.messages``), or raise a :class:`WorkerError`."""
    ready: set[int] = set()
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while len(ready) < len(pool.learners):
        try:
            _, rank = pool.messages.get(timeout=0.2)
            ready.add(rank)
        except queue.Empty:
            pass
        failures = pool.failures()
        for rank, proc in pool.learners.items():
            if rank in failures or (not proc.is_alive() and rank not in ready):
                raise WorkerError(failures.get(rank) or f"worker {rank} (pid {proc.pid}) stopped before it was ready")
        if time.monotonic() > deadline:
            raise WorkerError(f"workers {sorted(set(pool.learners) - ready)} did not start within {STARTUP_TIMEOUT_S:.0f} s")


def _diagnose(pool: LearnerPool) -> str | None:
    # give a dying worker a moment to report and exit, then name it
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        failures = pool.failures()
        if failures:
            return "; ".join(failures.values())
        time.sleep(0.1)
    return None


def learn_averaged(model: ParallelAlgorithm, args: LearnArgs) -> None:
    """
    Train ``model`` with ``model.n_workers`` learners averaging their gradients.

    Under torchrun this process is one of the learners; otherwise it is rank 0 and spawns the others.

    :param model: The model; its weights are rank 0's, identical to every replica's
    :param args: ``learn()``'s arguments; callbacks, logging and the progress bar are rank 0's
    """
    launched = torchrun_world()
    if launched is not None:
        _learn_under_torchrun(model, *launched, args)
        return
    world = model.n_workers
    seed = base_seed(model)
    overrides = split_plan(model)
    envs = learner_envs(model, overrides)
    # the other learners run no callbacks, log nothing and show no progress bar
    quiet = LearnArgs(args.total_timesteps, None, args.log_interval, "worker", args.reset_num_timesteps, False)
    job = learner_job(model, envs, overrides, seed, device=str(model.device), args=quiet)
    port = free_port()
    pool = LearnerPool(learner_context(), job, "noisy-a3c-learner")
    previous_threads = th.get_num_threads()
    initialised = False
    try:
        pool.start(_worker_main, range(1, world), world, port)
        _wait_ready(pool)
        pool.remove_payload()  # every learner has read it
        th.set_num_threads(threads_per_worker(world, model.worker_threads))
        _join_group(model.device, port, 0, world, JOIN_TIMEOUT_S)  # the others are waiting in theirs
        initialised = True
        if isinstance(envs, bytes):
            _run_rank(model, _context(model, 0, world), args)
        else:
            own = cloudpickle.loads(envs[0])  # a copy: the caller's envs stay as they were
            own.seed(seed)
            with learner_share(model, own, overrides or {}):
                _run_rank(model, _context(model, 0, world, split=True), args)
    except (RuntimeError, ConnectionError) as exc:
        if isinstance(exc, WorkerError):
            raise
        reason = _diagnose(pool)
        if reason is None:
            raise
        raise WorkerError(f"averaged-gradient training failed: {reason}") from exc
    finally:
        if initialised:
            dist.destroy_process_group()
        pool.close(grace_s=STOP_GRACE_S if initialised else 0.0)
        th.set_num_threads(previous_threads)


def _learn_under_torchrun(model: ParallelAlgorithm, rank: int, world: int, args: LearnArgs) -> None:
    created = not dist.is_initialized()
    if created:
        dist.init_process_group(
            _backend(model.device, world), init_method="env://", timeout=timedelta(seconds=COLLECTIVE_TIMEOUT_S)
        )
    try:
        # every process built its own model: start all replicas from rank 0's weights (noise stays own)
        with th.no_grad():
            for name, tensor in model.policy.state_dict().items():
                if not name.endswith("_epsilon"):
                    dist.broadcast(tensor, src=0)
        if rank > 0:
            seed = model.seed if model.seed is not None else 0
            model.set_random_seed(seed + rank * SEED_STRIDE)
            model._last_obs = None
            model.set_logger(null_logger())
        _run_rank(model, _context(model, rank, world), args)
    finally:
        if created:
            dist.destroy_process_group()
