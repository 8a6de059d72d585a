"""The original asynchronous A3C (Mnih et al. 2016): Hogwild updates of a model in shared memory.

The policy's parameters and the optimizer's statistics (RMSprop's square averages, Adam's moments and
step counts) live in shared memory, as in ikostrikov/pytorch-a3c and pfrl. Each of K worker
processes copies the shared weights into its own replica, collects ``n_steps`` with its own
environments and noise sample, computes the gradient of Eq. (15) and applies it to the shared
weights with the shared optimizer, without a lock. Shared counters hold the global step count.

The counters and the stop flag are lock-free shared memory (one step counter per worker, each written
by its worker only): a worker killed by a signal while holding a lock would block every other process.
The main process does not learn: it runs the callbacks, evaluates and logs.

Each finished episode travels with the global step count at which it ended, and every report of a
worker with the count at which it was sent. The callbacks run for a global step only once every
worker has reported past it, so that each episode reaches them at the first callback step at or
after its end (as in one process), not at whichever step the main process happened to be at.
"""

from __future__ import annotations

import contextlib
import copy
import inspect
import queue
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_noisy_a3c.parallel.callbacks import GlobalProgressBar
from sb3_noisy_a3c.parallel.common import LearnArgs, WorkerError, base_seed
from sb3_noisy_a3c.parallel.payload import build_replica, read_payload
from sb3_noisy_a3c.parallel.pool import LearnerPool, learner_envs, learner_job
from sb3_noisy_a3c.parallel.processes import STOP_GRACE_S, learner_context, report_failure, worker_guard
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm, Reduced
from sb3_noisy_a3c.parallel.split import split_plan

#: Seconds between two looks of the main process at the workers
POLL_S = 0.05


def share_optimizer_state(optimizer: th.optim.Optimizer) -> list[dict[str, Any]]:
    """
    Create the optimizer's per-parameter statistics if they do not exist yet and move them to shared memory.

    A step with zero gradients creates them (RMSprop and Adam change nothing on a zero gradient; the
    weights are restored anyway and the step counts reset).

    :param optimizer: The policy's optimizer
    :return: The state of every parameter, in parameter order
    """
    params = [p for group in optimizer.param_groups for p in group["params"]]
    if any(not optimizer.state.get(p) for p in params):
        weights = [p.detach().clone() for p in params]
        grads = [p.grad for p in params]
        for p in params:
            p.grad = th.zeros_like(p)
        optimizer.step()
        with th.no_grad():
            for p, w, g in zip(params, weights, grads, strict=True):
                p.copy_(w)
                p.grad = g
        for p in params:
            step = optimizer.state[p].get("step")
            if isinstance(step, th.Tensor):
                step.zero_()
            elif step is not None:
                optimizer.state[p]["step"] = th.zeros(())
    states = []
    for p in params:
        state = optimizer.state[p]
        for key, value in list(state.items()):
            if isinstance(value, th.Tensor):
                state[key] = value.share_memory_()
            elif isinstance(value, (int, float)):  # an older optimizer's plain step count
                state[key] = th.tensor(float(value)).share_memory_()
        states.append(state)
    return states


def _constructor_defaults(optimizer: th.optim.Optimizer) -> dict[str, Any]:
    """
    The optimizer's ``defaults`` that its class's constructor accepts. ``load_state_dict`` (a worker loads the
    model's) adds torch's own flags, such as ``differentiable``, to ``defaults``, which optimizers written outside
    torch (SB3's ``RMSpropTFLike``, rl-zoo's Atari optimizer) do not take.
    """
    parameters = inspect.signature(type(optimizer).__init__).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return dict(optimizer.defaults)
    return {k: v for k, v in optimizer.defaults.items() if k in parameters}


class _HogwildStep:
    """A worker's optimizer step: its gradients go to the shared weights, through the shared optimizer
    (a :class:`~sb3_noisy_a3c.parallel.protocol.ParallelContext` that reduces nothing).

    :param local_optimizer: The replica's optimizer (holds the current learning rate)
    :param shared_params: The shared weights, in the replica's parameter order
    :param shared_states: The shared optimizer statistics, in the same order
    """

    #: Each worker steps on its own rollout: nothing for ``lr_scaling`` to follow
    batch_factor = 1

    def __init__(
        self, local_optimizer: th.optim.Optimizer, shared_params: Sequence[th.Tensor], shared_states: list[dict]
    ) -> None:
        self.local_optimizer = local_optimizer
        self.shared_params = shared_params
        self.optimizer = type(local_optimizer)(shared_params, **_constructor_defaults(local_optimizer))
        for param, state in zip(shared_params, shared_states, strict=True):
            self.optimizer.state[param] = state

    def reduce_gradients(self, params: Sequence[th.Tensor], statistics: Sequence[float] = ()) -> Reduced:
        return Reduced(stopped=False, means=tuple(statistics))  # each worker steps with its own gradient

    def optimizer_step(self, optimizer: th.optim.Optimizer, params: Sequence[th.Tensor]) -> None:
        for shared_group, local_group in zip(self.optimizer.param_groups, optimizer.param_groups, strict=True):
            shared_group["lr"] = local_group["lr"]
        for shared, local in zip(self.shared_params, params, strict=True):
            shared.grad = local.grad  # this process's view only; the data of `shared` is in shared memory
        self.optimizer.step()  # Hogwild: no lock

    def pull(self, policy: th.nn.Module) -> None:
        """Copy the shared weights into the replica (the noise buffers stay the replica's own)."""
        with th.no_grad():
            for shared, local in zip(self.shared_params, policy.parameters(), strict=True):
                local.copy_(shared)


class _StepCounter:
    """
    Global env steps: the count at the start plus one lock-free slot per worker.

    :param context: The multiprocessing context
    :param world: Number of workers
    :param start: Steps already taken before this call to learn()
    """

    def __init__(self, context: Any, world: int, start: int) -> None:
        self.start = start
        self.counts = context.RawArray("q", world)

    def total(self) -> int:
        return self.start + sum(self.counts)


#: A worker's report: (rank, global steps when sent, finished episodes with the global steps at their
#: end, training statistics, whether it is the worker's last)
Report = tuple[int, int, list[tuple[int, dict[str, float]]], dict[str, float], bool, dict[str, Any] | None]


def normalization_state(model: Any) -> dict[str, Any] | None:
    """
    The running statistics of the model's ``VecNormalize`` (observations, returns), or None without one.

    :param model: An SB3 model
    """
    wrapper = model.get_vec_normalize_env()
    if wrapper is None:
        return None
    return {"obs_rms": copy.deepcopy(wrapper.obs_rms), "ret_rms": copy.deepcopy(wrapper.ret_rms)}


def set_normalization_state(model: Any, state: dict[str, Any]) -> None:
    """
    Give the model's ``VecNormalize`` the statistics of :func:`normalization_state` (nothing without one).

    :param model: An SB3 model
    :param state: ``obs_rms`` and ``ret_rms``
    """
    wrapper = model.get_vec_normalize_env()
    if wrapper is not None:
        wrapper.obs_rms, wrapper.ret_rms = state["obs_rms"], state["ret_rms"]


class _WorkerHooks(BaseCallback):
    """Inside a worker: pull the shared weights before each rollout, count global steps, report to the main process."""

    def __init__(self, rank: int, hogwild: _HogwildStep, counter: Any, stop: Any, reports: Any, total: int) -> None:
        super().__init__()
        self.rank = rank
        self.hogwild = hogwild
        self.counter = counter
        self.stop = stop
        self.reports = reports
        self.total = total
        self.episodes: list[tuple[int, dict[str, float]]] = []

    def _on_rollout_start(self) -> None:
        self.report()
        assert self.model is not None
        self.hogwild.pull(self.model.policy)

    def report(self, final: bool = False) -> None:
        """
        Send the episodes finished since the last report and the last update's statistics (every
        rollout, even with nothing in it: the global step it carries lets the callbacks advance).

        :param final: Whether this is the worker's last report (rank 0's carries its VecNormalize statistics)
        """
        assert self.model is not None
        stats = {k: float(v) for k, v in self.model.logger.name_to_value.items() if k.startswith(("train/", "noise/"))}
        normalize = normalization_state(self.model) if final and self.rank == 0 else None
        # read after the episodes: every episode of this worker that ends later ends at a higher count
        self.reports.put((self.rank, self.counter.total(), self.episodes, stats, final, normalize))
        self.model.logger.name_to_value.clear()
        self.episodes = []

    def _on_step(self) -> bool:
        assert self.model is not None
        n = self.training_env.num_envs
        self.counter.counts[self.rank] += n  # this worker's own slot: no lock needed
        global_steps = self.counter.total()  # the step at which this step's episodes ended
        for info in self.locals.get("infos", []):
            if "episode" in info:
                self.episodes.append((global_steps, {k: float(info["episode"][k]) for k in ("r", "l", "t")}))
        self.model.num_timesteps = global_steps
        return not self.stop.value and global_steps < self.total


class _CallbackDriver:
    """
    In the main process: run the callbacks for the global steps that every worker has reported past,
    one ``on_step`` per ``K * n_envs`` global steps, each with the episodes that ended by its step.

    :param model: The main model (its ``num_timesteps`` is the callbacks' step count)
    :param callback: The callbacks
    :param world: Number of workers
    :param per_call: Global steps per ``on_step``
    """

    def __init__(self, model: ParallelAlgorithm, callback: BaseCallback, world: int, per_call: int) -> None:
        self.model = model
        self.callback = callback
        self.world = world
        self.per_call = per_call
        self.driven = model.num_timesteps  # global steps for which callbacks have run
        #: by worker: the global step up to which its finished episodes have arrived (None: it has stopped)
        self.reported: list[int | None] = [model.num_timesteps] * world
        self.pending: list[tuple[int, dict[str, float]]] = []  # (global step at its end, episode)
        self.running = True  # False once a callback asked to stop

    def receive(self, rank: int, step: int, episodes: list[tuple[int, dict[str, float]]], final: bool) -> None:
        """Take a worker's report (the queue keeps each worker's reports in order)."""
        self.pending.extend(episodes)
        self.reported[rank] = None if final else step

    def advance(self, global_steps: int) -> bool:
        """
        Run the callbacks up to ``global_steps``, or less if a worker's episodes may still be on their way.

        :param global_steps: The workers' global step count
        :return: False once a callback has asked to stop
        """
        horizon = min([global_steps, *(step for step in self.reported if step is not None)])
        self.pending.sort(key=lambda item: item[0])
        while self.running and self.driven + self.per_call <= horizon:
            self.driven += self.per_call
            self.model.num_timesteps = self.driven
            due = 0
            while due < len(self.pending) and self.pending[due][0] <= self.driven:
                due += 1
            # the workers' finished episodes reach the callbacks as Monitor's info["episode"]
            infos = [{"episode": episode} for _, episode in self.pending[:due]]
            del self.pending[:due]
            self.callback.update_locals({"infos": infos, "n_workers": self.world})
            self.running = self.callback.on_step()
        return self.running


def _worker_main(
    rank: int,
    payload: str,
    reports: Any,
    error_queue: Any,
    main_pid: int,
    environ: dict[str, str],
    shared_params: Sequence[th.Tensor],
    shared_states: list[dict],
    counter: Any,
    stop: Any,
) -> None:
    """Entry point of an asynchronous learner (see :meth:`LearnerPool.start`); ``payload`` is the path of its start-up file."""
    worker_guard(rank, error_queue, main_pid, environ)
    try:
        job = read_payload(payload)
        model = build_replica(job, rank, "cpu")
        hogwild = _HogwildStep(model.policy.optimizer, shared_params, shared_states)
        model._parallel = hogwild
        hooks = _WorkerHooks(rank, hogwild, counter, stop, reports, job["total_timesteps"])
        model._learn_in_process(
            # SB3 adds the current count when reset_num_timesteps is False; the hooks stop at the global total
            job["total_timesteps"] - model.num_timesteps,
            callback=hooks,
            log_interval=None,
            tb_log_name="worker",
            reset_num_timesteps=False,
        )
        hooks.report(final=True)  # the last update's statistics and episodes
    except BaseException as exc:
        report_failure(rank, error_queue, exc)
        raise SystemExit(1) from None
    finally:
        with contextlib.suppress(Exception):
            reports.close()
            reports.join_thread()


def _main_callbacks(args: LearnArgs, learners_per_call: int) -> list[Any]:
    """
    The callbacks the main process runs: the caller's, and the progress bar if asked for.

    :param args: ``learn()``'s arguments
    :param learners_per_call: Learners whose steps one ``on_step`` stands for (1 when they split the envs)
    """
    callback = args.callback
    items: list[Any] = list(callback) if isinstance(callback, list) else ([] if callback is None else [callback])
    if args.progress_bar:
        items.append(GlobalProgressBar(learners_per_call))  # on_step: per_call steps
    return items


def learn_async(model: ParallelAlgorithm, args: LearnArgs) -> None:
    """
    Train ``model`` with ``model.n_workers`` asynchronous Hogwild learners.

    :param model: The model; its policy and optimizer statistics move to shared memory
    :param args: ``learn()``'s arguments; the callbacks run in the main process, one ``on_step`` per
        ``K * n_envs`` global steps, and ``log_interval`` counts the updates of any worker
    """
    world = model.n_workers
    overrides = split_plan(model)
    envs = learner_envs(model, overrides)
    # global env steps per step of every learner: each steps a copy of the model's envs, or its share of them
    per_call = model.n_envs * world if overrides is None else model.n_envs
    items = _main_callbacks(args, world if overrides is None else 1)
    total_timesteps, cb = model._setup_learn(
        args.total_timesteps, items or None, args.reset_num_timesteps, args.tb_log_name, False
    )
    seed = base_seed(model)
    shared_states = share_optimizer_state(model.policy.optimizer)
    model.policy.share_memory()
    shared_params = list(model.policy.parameters())
    job = learner_job(model, envs, overrides, seed, total_timesteps=total_timesteps)
    context = learner_context()
    counter = _StepCounter(context, world, model.num_timesteps)
    stop = context.RawValue("b", 0)
    # as in averaged mode: one on_step per step of every learner (K x n_envs global steps)
    driver = _CallbackDriver(model, cb, world, per_call)
    cb.on_training_start(locals(), globals())
    pool = LearnerPool(context, job, "noisy-a3c-hogwild")
    try:
        pool.start(_worker_main, range(world), shared_params, shared_states, counter, stop)
        _follow(model, pool, counter, driver, total_timesteps, args.log_interval)
        stop.value = 1
        _wind_down(model, pool, counter, driver)
        model.num_timesteps = max(counter.total(), model.num_timesteps)
        cb.on_training_end()
    finally:
        stop.value = 1
        pool.close()


def _raise_failure(pool: LearnerPool) -> None:
    """Raise a :class:`WorkerError` naming the first learner that failed, if one has."""
    failures = pool.failures()
    if failures:
        raise WorkerError(f"asynchronous training failed: {next(iter(failures.values()))}")


def _follow(
    model: ParallelAlgorithm,
    pool: LearnerPool,
    counter: _StepCounter,
    driver: _CallbackDriver,
    total_timesteps: int,
    log_interval: int | None,
) -> None:
    """
    In the main process, while the learners train: take their reports, run the callbacks and log,
    until the global total is reached, a callback stops training or every learner has ended.

    :param model: The main model
    :param pool: The learners
    :param counter: The global step count
    :param driver: The callbacks' driver
    :param total_timesteps: Global steps to reach
    :param log_interval: Updates between log dumps, or None
    """
    updates = 0
    running = True
    while running:
        time.sleep(POLL_S)
        updates += _collect_reports(model, pool.messages, driver)
        global_steps = counter.total()
        running = driver.advance(global_steps)
        if log_interval is not None and updates >= log_interval:
            model.dump_logs(model._n_updates)
            updates = 0
        _raise_failure(pool)
        if global_steps >= total_timesteps or not pool.running():
            running = False


def _wind_down(model: ParallelAlgorithm, pool: LearnerPool, counter: _StepCounter, driver: _CallbackDriver) -> None:
    """
    Once the learners were told to stop: read their last reports while they finish and run the
    callbacks for the steps they took after the last poll, with their episodes.

    :param model: The main model
    :param pool: The learners
    :param counter: The global step count
    :param driver: The callbacks' driver
    """
    # keep reading while the workers finish: a worker blocks on exit until its reports are read
    deadline = time.monotonic() + STOP_GRACE_S
    while pool.running() and time.monotonic() < deadline:
        _collect_reports(model, pool.messages, driver)
        time.sleep(POLL_S)
    _collect_reports(model, pool.messages, driver)
    _raise_failure(pool)
    driver.advance(counter.total())
    late = pool.running()
    if late:  # stacklevel 3: the caller of learn_async
        warnings.warn(f"{', '.join(late)} did not stop within {STOP_GRACE_S:.0f} s and were terminated", stacklevel=3)


def _collect_reports(model: ParallelAlgorithm, report_queue: Any, driver: _CallbackDriver) -> int:
    """
    Move the workers' finished episodes into the main model's buffer and the callbacks' queue (the
    driver's), and their training statistics into the logger.

    :param model: The main model
    :param report_queue: The workers' reports (:class:`Report`)
    :param driver: The callbacks' driver (its callback hears of every rollout's end)
    :return: The number of updates reported
    """
    updates = 0
    stats: dict[str, list[float]] = {}
    while True:
        try:
            report: Report = report_queue.get_nowait()
        except (queue.Empty, OSError, ValueError):
            break
        rank, step, episodes, train_stats, final, normalize = report
        if normalize is not None:
            # the main model evaluates and saves with the statistics its policy learned on (rank 0's, as averaged)
            set_normalization_state(model, normalize)
        assert model.ep_info_buffer is not None
        model.ep_info_buffer.extend(episode for _, episode in episodes)
        driver.receive(rank, step, episodes, final)
        if train_stats:
            updates += 1
            for key, value in train_stats.items():
                stats.setdefault(key, []).append(value)
        if train_stats or episodes:
            driver.callback.on_rollout_end()
    model._n_updates += updates
    for key, values in stats.items():
        if key != "train/n_updates":
            model.logger.record(key, float(np.mean(values)))
    if updates:
        model.logger.record("train/n_updates", model._n_updates, exclude="tensorboard")
    return updates
