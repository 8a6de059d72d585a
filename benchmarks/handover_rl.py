"""NoisyA3C (improved, independent noise) on the cup handover, compared with the scripted controller.

Paper: Sec. III-A (A3C makes the robot's servo decisions) and Sec. IV. Metrics as in HandoverSim
(NVlabs/handover-sim): success rate, mean accumulated time of the successful episodes, failure rates for hand
contact, object drop and timeout (plus the safety stop), and the time to grasp and the peak contact force.

    python -m benchmarks.handover_rl train --steps 1000000 --minutes 25   # model.zip, training.{json,png}, Monitor CSVs
    python -m benchmarks.handover_rl train --steps 1000000 --resume       # continue from the latest checkpoint
    python -m benchmarks.handover_rl plot [--agents DIR ...]      # training.png from the runs' Monitor CSVs
    python -m benchmarks.handover_rl evaluate --episodes 100      # scripted and trained, seeds 1000-1099
    python -m benchmarks.handover_rl evaluate --episodes 100 --scripted-only
    python -m benchmarks.handover_rl evaluate --agent-part 0/2 &  python -m benchmarks.handover_rl evaluate --agent-part 1/2
    python -m benchmarks.handover_rl evaluate --episodes 100 --reuse-scripted --merge-parts 2
    python -m benchmarks.handover_rl actions --env v1 --models DIR ...   # where greedy Gaussian means lie
    python -m benchmarks.handover_rl online --env v1 --models DIR ... --learning-rates 0 0.001   # frozen or learning

Both controllers run the same seeded episodes of ``robot_envs/CupHandover-v0`` (the env's default settings:
one move of the hand, perception every 4 control ticks, success once the operator has let go and the robot
holds the cup alone; the carry and the place that follow are the state machine's alone). The scripted
controller is the stepped servo's automatic mode (Eq. 7); the agent picks the direction flags. Writes
benchmarks/results/handover_rl/{evaluation.json,evaluation.md,training.json,training.png}; the training episodes
go to SB3's Monitor CSVs (``<i>.monitor.csv``, with the outcome; read them with
``stable_baselines3.common.results_plotter.load_results``) and its checkpoints to ``checkpoints/``. Runs made
before kept their episodes in ``training.csv``, which ``plot`` still reads.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import statistics
import time
from collections import Counter, deque
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from benchmarks.core import fmt, results_dir
from benchmarks.core.figures import save_figure
from benchmarks.core.handover import ALGO_NAMES, ALGOS, ENVS, EVAL_SEED, algo_class, load_training
from robot_envs import ENV_ID
from robot_envs.episode import Outcome
from robot_envs.gym_env import CupHandoverEnv, CupHandoverV2Env, CupHandoverVelocityEnv, HandoverEnvBase
from robot_envs.metrics import handover_metrics, outcome_row
from sb3_noisy_a3c.common.callbacks import latest_checkpoint
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown

RESULTS = results_dir("handover_rl")
PRESET = "improved-indep"

#: Keys of the env's ``info`` that SB3's Monitor writes beside each episode's return, length and time
MONITOR_KEYWORDS: tuple[str, ...] = ("outcome",)
#: ``name_prefix`` of the CheckpointCallback's models (``checkpoints/model_<steps>_steps.zip``)
CHECKPOINT_PREFIX = "model"


def make_handover_env(env: str) -> HandoverEnvBase:
    """The env of a task with its default settings (``v0``, ``v1`` or ``v2``, see :data:`ENVS`)."""
    if env not in ENVS:
        raise ValueError(f"unknown task {env!r}; accepted: {', '.join(ENVS)}")
    return {"v0": CupHandoverEnv, "v1": CupHandoverVelocityEnv, "v2": CupHandoverV2Env}[env]()


def preset_of(env: str, algo: str) -> str | None:
    """NoisyA3C's preset on a task: the one v0's agents were trained with, the recommended one on v1."""
    if algo != "noisy_a3c":
        return None
    from sb3_noisy_a3c.presets import RECOMMENDED_PRESET

    return PRESET if env == "v0" else RECOMMENDED_PRESET


def default_out(env: str, algo: str) -> Path:
    """A run's folder: :data:`RESULTS` for v0's NoisyA3C (the runs made before), ``RESULTS/<env>_<algo>`` otherwise."""
    return RESULTS if (env, algo) == ("v0", "noisy_a3c") else RESULTS / f"{env}_{algo}"


def build_agent(
    env: str,
    algo: str,
    seed: int,
    vec_env: str,
    monitor_dir: Path,
    monitor_kwargs: dict[str, Any],
    policy_kwargs: dict[str, Any] | None = None,
    hyperparams: dict[str, Any] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """
    A fresh model of ``algo`` on the task ``env`` from the packaged YAML block of the task.

    :param policy_kwargs: Merged into the block's ``policy_kwargs`` (e.g. ``{"clipped_gaussian": True}``)
    :param hyperparams: Constructor arguments that replace the block's (parsed values, see :func:`parse_hyperparams`)
    :return: The model and the block's run settings (``n_envs``, ``n_timesteps``, ``policy``)
    """
    from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
    from sb3_noisy_a3c.experiments import build_model

    env_id = ENVS[env]
    preset = preset_of(env, algo)
    run, kwargs = split_hyperparams(load_hyperparams(env_id, algo=algo))
    merged = {**kwargs.get("policy_kwargs", {}), **(policy_kwargs or {})}
    if preset is not None:
        overrides = {**({"policy_kwargs": merged} if policy_kwargs else {}), **(hyperparams or {})}
        return build_model(
            env_id, preset, seed, overrides=overrides, vec_env=vec_env, monitor_dir=monitor_dir, monitor_kwargs=monitor_kwargs
        )
    from sb3_noisy_a3c import NoisyPPO
    from sb3_noisy_a3c.common.envs import make_env

    kwargs["policy_kwargs"] = merged
    kwargs.update(hyperparams or {})
    venv = make_env(
        env_id, int(run.get("n_envs", 1)), seed, vec_env=vec_env, monitor_dir=monitor_dir, monitor_kwargs=monitor_kwargs
    )
    return NoisyPPO(str(run.get("policy", "NoisyMlpPolicy")), venv, seed=seed, **kwargs), run


def training_logs(out: Path, resume: bool) -> tuple[dict[str, Any], Path | None]:
    """
    Where a training run logs: SB3's Monitor CSVs (``out/<i>.monitor.csv``, one per scene, with the episode's
    outcome) and the CheckpointCallback's models (``out/checkpoints``), so that SB3's
    ``results_plotter.load_results(out)`` and ``rl_zoo3.plots`` read the run.

    :param out: Folder of the run
    :param resume: Continue from the latest checkpoint, appending to the Monitor CSVs (when there is one)
    :return: ``make_env``'s ``monitor_kwargs`` and the checkpoint to continue from (None: a fresh run)
    """
    latest = latest_checkpoint(out / "checkpoints", CHECKPOINT_PREFIX) if resume else None
    return {"info_keywords": MONITOR_KEYWORDS, "override_existing": latest is None}, latest


def parse_hyperparams(items: list[str], algo: str) -> dict[str, Any]:
    """
    rl-zoo's ``--hyperparams key:value ...``: constructor arguments of ``algo`` that replace the YAML block's.

    :param items: ``"key:value"`` strings; a value is read as YAML, then in the block's notations
        (``lin_0.001`` is a linear schedule)
    :param algo: The algorithm whose constructor takes them (:data:`ALGOS`)
    :raises ValueError: An item without ``:``, a key the constructor does not take, ``policy_kwargs`` (it has
        its own option), a run setting (``n_envs``, ``n_timesteps``, ``policy``) or a value that does not parse
    """
    import inspect

    import yaml

    from sb3_noisy_a3c.common.hyperparams import RUN_KEYS, parse_value

    # the constructor's arguments, less those the run sets itself
    own = ("self", "policy", "env", "policy_kwargs", "seed", "device", "_init_setup_model")
    accepted = [name for name in inspect.signature(algo_class(algo).__init__).parameters if name not in own]
    parsed: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition(":")
        if not sep or not key:
            raise ValueError(f"--hyperparams takes key:value items (learning_rate:lin_0.001), got {item!r}")
        if key in (*RUN_KEYS, "policy_kwargs", "seed"):
            raise ValueError(f"{key} cannot be set with --hyperparams (--policy-kwargs, --seed, --steps and the YAML set it)")
        if key not in accepted:
            raise ValueError(f"{algo} takes no hyperparameter {key!r}; accepted: {', '.join(accepted)}")
        try:
            parsed[key] = parse_value(key, yaml.safe_load(text))
        except yaml.YAMLError as exc:
            raise ValueError(f"--hyperparams {item!r}: the value is not YAML ({exc})") from None
    return parsed


class TrainingProgress(BaseCallback):
    """
    A training run's progress line every ``log_every`` finished episodes (steps, episodes, minutes, and the last
    episodes' mean return, success and outcomes); stops the run at the first step after its wall-clock budget.

    :param start: ``time.perf_counter()`` at the run's start
    :param minutes: The wall-clock budget (``None``: none)
    :param log_every: Finished episodes between progress lines, and the episodes they average
    """

    def __init__(self, start: float, minutes: float | None, log_every: int) -> None:
        super().__init__()
        self.start, self.minutes, self.log_every = start, minutes, log_every
        self.recent: deque[tuple[float, bool, str]] = deque(maxlen=log_every)
        self.finished = 0

    def _on_step(self) -> bool:
        if self.minutes is not None and time.perf_counter() - self.start > 60 * self.minutes:
            return False
        for info in self.locals["infos"]:
            ep = info.get("episode")
            if ep is not None:
                outcome = str(info.get("outcome"))
                self.recent.append((float(ep["r"]), outcome == Outcome.SUCCESS.value, outcome))
                self.finished += 1
                if self.finished % self.log_every == 0:
                    self._print_progress()
        return True

    def _print_progress(self) -> None:
        recent = self.recent
        print(
            f"{self.num_timesteps} steps, {self.finished} episodes, "
            f"{(time.perf_counter() - self.start) / 60:.1f} min: "
            f"last {self.log_every} mean return {statistics.fmean(r[0] for r in recent):.2f}, "
            f"success {statistics.fmean(r[1] for r in recent):.0%} "
            f"({dict(Counter(r[2] for r in recent))})",
            flush=True,
        )


def train(
    steps: int | None,
    seed: int,
    out: Path,
    minutes: float | None = None,
    vec_env: str = "subproc",
    log_every: int = 20,
    resume: bool = False,
    env: str = "v0",
    algo: str = "noisy_a3c",
    policy_kwargs: dict[str, Any] | None = None,
    hyperparams: list[str] | None = None,
) -> dict[str, Any]:
    """
    Train an agent on the handover with the packaged zoo hyperparameters; save the model and its logs.

    The episodes go to SB3's Monitor CSVs in ``out`` and a checkpoint to ``out/checkpoints`` every 2,500
    updates of the vectorised env (10k steps with 4 scenes), so that a long run can be cut short and continued.

    :param steps: Env steps of the whole run (default: the YAML's ``n_timesteps``)
    :param seed: Seed of the model and the training envs
    :param out: Folder of the model, the Monitor CSVs, the checkpoints and ``training.json``
    :param minutes: A wall-clock budget: training stops at the first update after it (``None``: no budget)
    :param vec_env: ``"subproc"`` (one process per scene: the scenes step in parallel while the small policy
        network stays in this process) or ``"dummy"``
    :param log_every: Print a progress line every this many finished episodes
    :param resume: Continue from the latest checkpoint in ``out/checkpoints`` up to ``steps`` (the envs start
        anew from ``seed``); without one, or when False, start a fresh run
    :param env: The task, ``v0`` (the servo's directions) or ``v1`` (the gripper's velocity)
    :param algo: ``noisy_a3c`` (:func:`preset_of` the task) or ``noisy_ppo``
    :param policy_kwargs: Merged into the YAML block's ``policy_kwargs`` (a resumed run keeps its saved ones)
    :param hyperparams: rl-zoo's ``key:value`` items that replace the block's constructor arguments
        (:func:`parse_hyperparams`; a resumed run keeps its saved ones)
    """
    import torch as th
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.monitor import load_results

    cls = algo_class(algo)
    overrides = parse_hyperparams(list(hyperparams or []), algo)  # refused before any env starts
    record = provenance()  # before the run: the code that ran, whatever is edited meanwhile
    if vec_env == "subproc":
        th.set_num_threads(1)  # a [64, 64] MLP: the cores belong to the scenes' processes
    out.mkdir(parents=True, exist_ok=True)
    monitor_kwargs, latest = training_logs(out, resume)
    model, run = build_agent(env, algo, seed, vec_env, out, monitor_kwargs, policy_kwargs, overrides)
    if latest is not None:
        model = cls.load(latest, env=model.get_env(), device=model.device)
        print(f"continuing from {latest} ({model.num_timesteps} steps)", flush=True)
    first_step = int(model.num_timesteps)
    total = int(steps if steps is not None else run["n_timesteps"])
    start = time.perf_counter()
    # a checkpoint every 10k steps with 4 envs: a long run can be cut short and continued
    checkpoint = CheckpointCallback(2500, str(out / "checkpoints"), name_prefix=CHECKPOINT_PREFIX)
    progress = TrainingProgress(start, minutes, log_every)
    model.learn(total - model.num_timesteps, callback=[checkpoint, progress], reset_num_timesteps=latest is None)
    wall = time.perf_counter() - start
    model.save(out / "model.zip")
    train_env = model.get_env()
    if train_env is not None:
        train_env.close()  # flushes the Monitor files
    done = int(model.num_timesteps)
    episodes = load_results(str(out))
    success = (episodes["outcome"] == Outcome.SUCCESS.value).to_numpy(float) if len(episodes) else None
    summary = {
        "env_id": ENVS[env],
        "algo": algo,
        "preset": preset_of(env, algo),
        "seed": seed,
        "policy_kwargs": policy_kwargs,
        "hyperparams": list(hyperparams or []),
        "n_envs": model.n_envs,
        "vec_env": vec_env,
        "timesteps": done,
        "timesteps_asked": total,
        "budget_minutes": minutes,
        "wall_s": wall,
        "env_steps_per_s": (done - first_step) / wall,
        "episodes": len(episodes),
        "last_100_success": None if success is None else float(success[-100:].mean()),
        "resumed_from": None if latest is None else str(latest),
        "provenance": record,
    }
    (out / "training.json").write_text(json.dumps(summary, indent=2) + "\n")
    if len(episodes):
        plot_training({f"seed {seed}": out}, out / "training.png", f"{algo} on {ENVS[env]}")
    return summary


def training_curve(run: Path) -> tuple[Any, Any, Any]:
    """
    A run's training episodes in the order they finished: env steps, return and success (1 or 0).

    :param run: A folder of SB3 Monitor CSVs with the ``outcome`` column (what :func:`train` writes; env steps
        are the cumulated episode lengths, as ``results_plotter``'s ``X_TIMESTEPS``), or the ``training.csv``
        of the runs made before (``timesteps``, ``return``, ``success`` columns)
    """
    import numpy as np

    if run.is_dir():
        from stable_baselines3.common.monitor import get_monitor_files, load_results
        from stable_baselines3.common.results_plotter import X_TIMESTEPS, ts2xy

        if get_monitor_files(str(run)):
            df = load_results(str(run))
            steps, ret = ts2xy(df, X_TIMESTEPS)
            return steps.astype(float), ret.astype(float), (df["outcome"] == Outcome.SUCCESS.value).to_numpy(float)
        run = run / "training.csv"
    with open(run, newline="") as f:
        rows = list(csv.DictReader(f))
    return (
        np.array([float(r["timesteps"]) for r in rows]),
        np.array([float(r["return"]) for r in rows]),
        np.array([float(r["success"]) for r in rows]),
    )


def plot_training(runs: dict[str, Path], png_path: Path, what: str | None = None, window: int = 20) -> None:
    """
    Learning curves: the return and the success rate over a moving window of episodes, one line per run.

    :param runs: Label -> a run's folder (its Monitor CSVs, see :func:`training_curve`) or ``training.csv``
    :param png_path: Where to write the figure
    :param what: The agent and the task, for the title (default: v0's NoisyA3C)
    :param window: Episodes in the moving average
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    for label, path in runs.items():
        steps, ret, ok = training_curve(path)
        if not len(steps):
            raise ValueError(f"{path} holds no finished episode")
        k = min(window, len(steps))
        kernel = np.ones(k) / k
        (line,) = a.plot(steps[k - 1 :], np.convolve(ret, kernel, mode="valid"), label=label)
        a.plot(steps, ret, ".", alpha=0.25, color=line.get_color())
        b.plot(steps[k - 1 :], 100 * np.convolve(ok, kernel, mode="valid"), label=label)
    a.set(xlabel="env steps", ylabel="return", title=f"Return (dots: episodes, lines: mean of {window})")
    b.set(xlabel="env steps", ylabel="success (%)", title=f"Success over the last {window} episodes", ylim=(-2, 102))
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(f"{what or f'NoisyA3C ({PRESET}) on {ENV_ID}'}, training episodes (noisy policy)")
    fig.tight_layout()
    save_figure(fig, png_path, dpi=110)
    plt.close(fig)


def run_scripted(seeds: list[int], task: str = "v0") -> list[dict[str, Any]]:
    """The scripted controller (the servo's own directions) on the episodes of the task's env."""
    env = make_handover_env(task)
    rows = []
    try:
        for seed in seeds:
            t0 = time.perf_counter()
            env.reset(seed=seed)
            assert env.episode is not None
            while not env.episode.done:
                env.episode.tick(None)
            rows.append(outcome_row(env.episode, seed, time.perf_counter() - t0))
    finally:
        env.close()
    return rows


def run_agent(seeds: list[int], model_path: Path, task: str = "v0", algo: str = "noisy_a3c") -> list[dict[str, Any]]:
    """The trained agent (deterministic: the noise removed) on the same episodes of the task's env."""
    model = algo_class(algo).load(model_path, device="cpu")
    env = make_handover_env(task)
    rows = []
    try:
        for seed in seeds:
            t0 = time.perf_counter()
            obs, _ = env.reset(seed=seed)
            done = False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
            assert env.episode is not None
            rows.append(outcome_row(env.episode, seed, time.perf_counter() - t0))
    finally:
        env.close()
    return rows


def action_means(model: Any, env: Any, seeds: list[int], max_steps: int = 300) -> dict[str, Any]:
    """
    Where a greedy Gaussian policy puts its action means: per axis of a Box action space, the median and the
    largest distance of the mean from the middle of the bounds, in half-ranges (above 1: outside the bounds,
    where every action the policy samples is clipped to the same bound and that axis no longer explores),
    and the share of steps with the mean outside.

    :param model: A trained SB3 model of a Box action space (its policy's ``get_distribution`` gives the
        Gaussian; a noisy policy acts on its mean weights, as ``predict(deterministic=True)`` does)
    :param env: A gymnasium env of the same spaces
    :param seeds: Seeds of the episodes the greedy policy runs
    :param max_steps: Steps per episode at most
    :return: ``steps``, ``median``, ``max`` and ``outside`` (lists, one value per action axis)
    """
    import numpy as np
    import torch as th
    from gymnasium import spaces

    space = env.action_space
    if not isinstance(space, spaces.Box) or not (np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))):
        raise ValueError(f"action means need a Box action space with finite bounds, not {space}")
    middle, half = (space.high + space.low) / 2, (space.high - space.low) / 2
    policy = model.policy
    greedy = policy.mean_weights() if hasattr(policy, "mean_weights") else contextlib.nullcontext()
    scaled: list[Any] = []
    with greedy, th.no_grad():
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            for _ in range(max_steps):
                tensor, _ = policy.obs_to_tensor(obs)
                mean = policy.get_distribution(tensor).distribution.mean.cpu().numpy()[0]
                scaled.append(np.abs((mean - middle) / half))
                action = np.clip(mean, space.low, space.high)
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
    values = np.array(scaled)
    return {
        "steps": len(values),
        "median": np.median(values, axis=0).round(3).tolist(),
        "max": values.max(axis=0).round(3).tolist(),
        "outside": (values > 1).mean(axis=0).round(3).tolist(),
    }


def saved_model(path: Path, algo: str | None = None) -> tuple[Path, str]:
    """
    A saved model and its algorithm: ``path`` is a run's folder (its ``model.zip``) or a saved model (a
    checkpoint); the algorithm is ``algo``, else the one in the run's ``training.json``.
    """
    run = path if path.is_dir() else path.parent.parent if path.parent.name == "checkpoints" else path.parent
    zip_path = path / "model.zip" if path.is_dir() else path
    if not zip_path.exists():
        raise FileNotFoundError(f"no saved model at {zip_path}: give a run's folder or a model's .zip")
    if algo is None:
        _, training = load_training(run)
        if training is None or "algo" not in training:
            raise ValueError(f"no training.json with the algorithm in {run}: pass --algo ({', '.join(ALGOS)})")
        algo = str(training["algo"])
    algo_class(algo)  # an unknown name is refused with the accepted ones
    return zip_path, algo


def learning_check(
    zip_path: Path, algo: str, env: str, learning_rates: list[float], steps: int, seed: int, vec_env: str = "subproc"
) -> dict[str, Any]:
    """
    Whether a trained agent succeeds by itself or only while it goes on learning: the saved model trains again
    on fresh envs of the task (its YAML block's ``n_envs``, seeds from ``seed``), once per learning rate, and
    the outcomes of the episodes it finishes are counted. At a learning rate of 0 the updates change nothing
    (Adam's and RMSprop's steps scale with it), so those episodes are the frozen policy's, acting as in
    training (noise drawn per rollout, actions sampled); at the run's own rate they are what its training
    curve counted.

    :param zip_path: The saved model
    :param algo: Its algorithm (:data:`ALGOS`)
    :param env: The task (:data:`ENVS`)
    :param learning_rates: Constant learning rates, one training each
    :param steps: Env steps per training
    :param seed: Seed of the envs and the model's sampling
    :param vec_env: ``"subproc"`` or ``"dummy"``
    :return: Per learning rate (as a string): ``episodes``, ``success`` (share), ``outcomes`` (counts) and
        ``max_parameter_change`` (the largest change of a policy parameter: 0 when frozen)
    """
    import tempfile

    from stable_baselines3.common.monitor import load_results
    from stable_baselines3.common.utils import ConstantSchedule

    from sb3_noisy_a3c.common.envs import make_env
    from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams

    bad = [lr for lr in learning_rates if not lr >= 0]
    if bad:  # before any training runs
        raise ValueError(f"a learning rate must be >= 0, got {bad[0]}")
    run, _ = split_hyperparams(load_hyperparams(ENVS[env], algo=algo))
    rows: dict[str, Any] = {}
    for lr in learning_rates:
        with tempfile.TemporaryDirectory() as monitor_dir:
            venv = make_env(
                ENVS[env],
                int(run.get("n_envs", 1)),
                seed,
                vec_env=vec_env,
                monitor_dir=monitor_dir,
                monitor_kwargs={"info_keywords": MONITOR_KEYWORDS},
            )
            try:
                model = algo_class(algo).load(zip_path, env=venv, device="cpu")
                model.set_random_seed(seed)
                model.learning_rate = lr
                model.lr_schedule = ConstantSchedule(lr)
                before = [p.detach().clone() for p in model.policy.parameters()]
                model.learn(steps, reset_num_timesteps=True)
                change = max(
                    float((p.detach() - b).abs().max()) for p, b in zip(model.policy.parameters(), before, strict=True)
                )
            finally:
                venv.close()  # flushes the Monitor files
            episodes = load_results(monitor_dir)
        outcomes = Counter(str(o) for o in episodes["outcome"])
        rows[repr(lr)] = {
            "episodes": len(episodes),
            "success": outcomes[Outcome.SUCCESS.value] / len(episodes) if len(episodes) else None,
            "outcomes": dict(outcomes),
            "max_parameter_change": change,
        }
    return rows


def write_learning_check(rows: dict[str, dict[str, Any]], out: Path, steps: int, seed: int, record: dict[str, Any]) -> None:
    """``learning_check.json`` and ``learning_check.md``: one row per model and learning rate."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "learning_check.json").write_text(json.dumps({"models": rows, "provenance": record}, indent=2) + "\n")
    lines = [
        "# Does the agent succeed by itself, or only while it learns?",
        "",
        f"Each saved model trains again for {steps:,} env steps on fresh envs (seeds from {seed}), once per "
        "learning rate; at 0 the updates change nothing, so its episodes are the frozen policy's, acting as in "
        "training (noise drawn per rollout, sampled actions).",
        "",
        "| model | learning rate | episodes | success | outcomes | largest parameter change |",
        "|---|---|---|---|---|---|",
    ]
    for model, per_lr in rows.items():
        for lr, row in per_lr.items():
            share = fmt(row["success"], ".0%", "n/a")
            counts = ", ".join(f"{k} {v}" for k, v in sorted(row["outcomes"].items()))
            change = row["max_parameter_change"]
            lines.append(f"| {model} | {lr} | {row['episodes']} | {share} | {counts} | {change:.3g} |")
    lines += ["", provenance_markdown(record)]
    (out / "learning_check.md").write_text("\n".join(lines) + "\n")


def write_action_means(rows: dict[str, dict[str, Any]], out: Path, env: str, record: dict[str, Any]) -> None:
    """``action_means.json`` and ``action_means.md``: one row per model and action axis."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "action_means.json").write_text(json.dumps({"models": rows, "provenance": record}, indent=2) + "\n")
    lines = [
        f"# Where the greedy agents' action means lie on {ENVS[env]}",
        "",
        "Per action axis, the distance of the Gaussian's mean from the middle of the bounds in half-ranges: "
        "above 1 the mean is outside the bounds, every sampled action is clipped to the same bound and the "
        "axis no longer explores.",
        "",
        "| model | steps | median per axis | max per axis | share of steps outside, per axis |",
        "|---|---|---|---|---|",
    ]

    def per_axis(values: list[float], spec: str) -> str:
        return ", ".join(format(v, spec) for v in values)

    for name, r in rows.items():
        lines.append(
            f"| {name} | {r['steps']} | {per_axis(r['median'], '.2f')} | {per_axis(r['max'], '.2f')} "
            f"| {per_axis(r['outside'], '.0%')} |"
        )
    lines += ["", provenance_markdown(record)]
    (out / "action_means.md").write_text("\n".join(lines) + "\n")


def write_report(result: dict[str, Any], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [
        "# Cup handover: scripted controller vs trained agents",
        "",
        f"{result['episodes']} seeded episodes of `{result.get('env_id', ENV_ID)}` "
        f"(seeds {result['seeds'][0]}-{result['seeds'][-1]}), "
        "the same for every controller. Success: the operator let go and the robot holds the cup alone.",
        "",
        "| controller | success | mean accumulated time (s) | hand contact | drop | timeout | safety stop "
        "| time to grasp, mean / median (s) | peak force, mean / max (N) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in result["controllers"].items():
        lines.append(
            f"| {name} | {m['success_rate']:.0%} | {fmt(m['mean_accumulated_time_s'], '.1f', 'n/a')} "
            f"| {m['failure_hand_contact']:.0%} | {m['failure_drop']:.0%} | {m['failure_timeout']:.0%} "
            f"| {m['failure_safety_stop']:.0%} "
            f"| {fmt(m['time_to_grasp_mean_s'], '.2f', 'n/a')} / {fmt(m['time_to_grasp_median_s'], '.2f', 'n/a')} "
            f"| {m['peak_force_mean_n']:.1f} / {m['peak_force_max_n']:.1f} |"
        )
    lines += ["", "Speed of the evaluation (control ticks per wall-clock second, perception included):", ""]
    for name, m in result["controllers"].items():
        lines.append(f"- {name}: {m['control_ticks_per_s']:.0f} ticks/s, {m['wall_s'] / 60:.1f} min")
    scripted = result["controllers"].get("scripted")
    agents = [name for name in result["controllers"] if name != "scripted"]
    if scripted is not None and agents:
        lines += ["", "Against the targets (success >= 90 %, mean time to grasp within 20 % of the scripted one):", ""]
        for name in agents:
            m = result["controllers"][name]
            ratio = (
                m["time_to_grasp_mean_s"] / scripted["time_to_grasp_mean_s"]
                if m["time_to_grasp_mean_s"] and scripted["time_to_grasp_mean_s"]
                else None
            )
            lines.append(
                f"- {name}: success {m['success_rate']:.0%}, time to grasp {fmt(ratio, '.2f', 'n/a')} x the scripted one"
            )
    for name, tr in result.get("training", {}).items():
        lines += [
            "",
            f"Training of {name}: preset `{tr['preset']}`, seed {tr['seed']}, {tr['timesteps']} env steps in "
            f"{tr['wall_s'] / 60:.1f} min ({tr['env_steps_per_s']:.0f} steps/s, {tr.get('n_envs', '?')} scenes, "
            f"{tr.get('vec_env', 'dummy')}), {tr['episodes']} episodes; success over the last 100 training "
            f"episodes: {fmt(tr['last_100_success'], '.0%', 'n/a')}.",
        ]
    lines += ["", "## Provenance", ""]
    runs = {"scripted episodes": result.get("scripted_provenance")}
    runs.update({f"{name} episodes": prov for name, prov in result.get("agent_provenance", {}).items()})
    runs.update({f"{name} training": prov for name, prov in result.get("training_provenance", {}).items()})
    for what, prov in runs.items():
        if prov is not None:
            lines.append(f"- {what} run at commit `{prov['commit']}` ({prov['command']})")
    lines.append(provenance_markdown(result["provenance"]))
    (out / "evaluation.md").write_text("\n".join(lines))


def build_parser() -> argparse.ArgumentParser:
    """The command line: ``train``, ``plot``, ``evaluate``, ``actions`` and ``online``, each with ``--env`` and ``--out``."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_train = sub.add_parser("train", help="train an agent (NoisyA3C or NoisyPPO) and save the model")
    p_train.add_argument("--algo", choices=ALGOS, default="noisy_a3c")
    p_train.add_argument("--steps", type=int, default=None, help="env steps (default: the YAML's n_timesteps)")
    p_train.add_argument("--seed", type=int, default=0)
    p_train.add_argument("--minutes", type=float, default=None, help="wall-clock budget of the training")
    p_train.add_argument("--vec-env", choices=("subproc", "dummy"), default="subproc", help="one process per scene, or one")
    p_train.add_argument(
        "--policy-kwargs",
        default=None,
        help='merged into the YAML block\'s policy_kwargs, in its notation: "dict(clipped_gaussian=True)"',
    )
    p_train.add_argument(
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="constructor arguments that replace the YAML block's, as rl-zoo's: learning_rate:lin_0.001 ent_coef:0.01",
    )
    p_train.add_argument(
        "--resume", action="store_true", help="continue from the latest checkpoint in OUT/checkpoints up to --steps"
    )
    p_plot = sub.add_parser("plot", help="learning curves (training.png) from the training.csv of one or more runs")
    p_plot.add_argument("--agents", type=Path, nargs="+", default=None, help="folders of training runs; default: --out")
    p_eval = sub.add_parser("evaluate", help="scripted controller and trained agent on the same seeded episodes")
    p_eval.add_argument("--episodes", type=int, default=100)
    p_eval.add_argument("--scripted-only", action="store_true")
    p_eval.add_argument(
        "--reuse-scripted", action="store_true", help="take the scripted controller's episodes from evaluation.json"
    )
    p_eval.add_argument(
        "--agent-part",
        default=None,
        help="K/N: run only the agent, on every N-th seed from the K-th, into agent_partK.json (parallel runs)",
    )
    p_eval.add_argument("--merge-parts", type=int, default=None, help="take the agent's episodes from N agent_part files")
    p_eval.add_argument(
        "--agents",
        type=Path,
        nargs="+",
        default=None,
        help="folders of trained agents (model.zip, training.json, agent_part files); default: --out",
    )
    p_eval.add_argument("--model-dir", type=Path, default=None, help="the agent of --agent-part (default: --out)")
    p_act = sub.add_parser("actions", help="where greedy agents' Gaussian action means lie (v1)")
    p_act.add_argument(
        "--models", type=Path, nargs="+", required=True, help="runs' folders (model.zip) or saved models (checkpoints)"
    )
    p_act.add_argument("--algo", choices=ALGOS, default=None, help="default: the algorithm in the run's training.json")
    p_act.add_argument("--episodes", type=int, default=5, help="greedy episodes per model, evaluation seeds from 1000")
    p_act.add_argument("--max-steps", type=int, default=300, help="steps per episode at most")
    p_learn = sub.add_parser("online", help="does a trained agent succeed frozen, or only while it goes on learning?")
    p_learn.add_argument("--models", type=Path, nargs="+", required=True, help="runs' folders (model.zip) or saved models")
    p_learn.add_argument("--algo", choices=ALGOS, default=None, help="default: the algorithm in the run's training.json")
    p_learn.add_argument(
        "--learning-rates", type=float, nargs="+", default=[0.0], help="constant learning rates, one training each"
    )
    p_learn.add_argument("--steps", type=int, default=6000, help="env steps per training")
    p_learn.add_argument("--seed", type=int, default=EVAL_SEED, help="seed of the fresh envs (default: 1000)")
    for p in sub.choices.values():
        p.add_argument("--env", choices=tuple(ENVS), default="v0", help="v0: the servo's directions; v1: velocities")
        p.add_argument("--out", type=Path, default=None, help="default: RESULTS for v0's NoisyA3C, RESULTS/ENV_ALGO")
    return parser


def default_folder(command: str, env: str, algo: str) -> Path:
    """A command's ``--out`` by default: ``RESULTS/<env>_action_means``, ``RESULTS/<env>_learning_check``, else the run's."""
    if command == "actions":
        return RESULTS / f"{env}_action_means"
    if command == "online":
        return RESULTS / f"{env}_learning_check"
    return default_out(env, algo)


def _online(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    if args.steps < 1:
        parser.error(f"--steps must be an integer >= 1, got {args.steps}")
    bad = [lr for lr in args.learning_rates if not lr >= 0]
    if bad:
        parser.error(f"--learning-rates must be >= 0, got {bad}")
    record = provenance()
    checked = {}
    for path in args.models:
        try:
            zip_path, algo = saved_model(path, args.algo)
        except (FileNotFoundError, ValueError) as exc:
            parser.error(str(exc))
        checked[str(path)] = learning_check(zip_path, algo, args.env, args.learning_rates, args.steps, args.seed)
    write_learning_check(checked, args.out, args.steps, args.seed, record)
    print((args.out / "learning_check.md").read_text())


def _actions(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    record = provenance()
    env = make_handover_env(args.env)
    means = {}
    try:
        for path in args.models:
            zip_path, algo = saved_model(path, args.algo)
            model = algo_class(algo).load(zip_path, device="cpu")
            means[str(path)] = action_means(model, env, list(range(EVAL_SEED, EVAL_SEED + args.episodes)), args.max_steps)
    finally:
        env.close()
    write_action_means(means, args.out, args.env, record)
    print((args.out / "action_means.md").read_text())


def _train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    from sb3_noisy_a3c.common.hyperparams import parse_value

    try:
        extra = None if args.policy_kwargs is None else parse_value("policy_kwargs", args.policy_kwargs)
    except ValueError as exc:
        parser.error(str(exc))
    if extra is not None and not isinstance(extra, dict):
        parser.error(f"--policy-kwargs takes a dict, as the YAML's policy_kwargs (dict(a=1)), got {extra!r}")
    try:
        parse_hyperparams(args.hyperparams, args.algo)
    except ValueError as exc:
        parser.error(str(exc))
    summary = train(
        args.steps,
        args.seed,
        args.out,
        args.minutes,
        args.vec_env,
        resume=args.resume,
        env=args.env,
        algo=args.algo,
        policy_kwargs=extra,
        hyperparams=args.hyperparams,
    )
    print(json.dumps(summary, indent=2))


def _plot(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    runs = {load_training(folder)[0]: folder for folder in args.agents or [args.out]}
    plot_training(runs, args.out / "training.png")


def _agent_rows(
    args: argparse.Namespace, folder: Path, algo: str, seeds: list[int], record: dict[str, Any]
) -> tuple[list[dict[str, Any]], dict[str, Any]] | None:
    """
    An agent's episodes for ``evaluate`` and the provenance of the run that made them: merged from its
    ``agent_part`` files (``--merge-parts``), or run now (``record``); None when it has neither.
    """
    if args.merge_parts is not None:
        parts = [json.loads((folder / f"agent_part{k}.json").read_text()) for k in range(args.merge_parts)]
        rows = sorted((r for part in parts for r in part["rows"]), key=lambda r: r["seed"])
        if [r["seed"] for r in rows] != seeds:
            raise ValueError(f"the agent parts in {folder} hold seeds {[r['seed'] for r in rows]}, not {seeds}")
        return rows, parts[0]["provenance"]
    if not args.scripted_only and (folder / "model.zip").exists():
        return run_agent(seeds, folder / "model.zip", args.env, algo), record
    return None


def _evaluate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    record = provenance()  # before the run: the code that ran, whatever is edited meanwhile
    seeds = list(range(EVAL_SEED, EVAL_SEED + args.episodes))
    result: dict[str, Any] = {
        "env_id": ENVS[args.env],
        "episodes": len(seeds),
        "seeds": seeds,
        "controllers": {},
        "per_episode": {},
    }
    if args.agent_part is not None:
        k, n = (int(v) for v in args.agent_part.split("/"))
        model_dir = args.model_dir or args.out
        _, trained = load_training(model_dir)
        algo = (trained or {}).get("algo", "noisy_a3c")
        rows = run_agent(seeds[k::n], model_dir / "model.zip", args.env, algo)
        (model_dir / f"agent_part{k}.json").write_text(json.dumps({"provenance": record, "rows": rows}, indent=2) + "\n")
        return
    previous = args.out / "evaluation.json"
    if args.reuse_scripted and previous.exists() and json.loads(previous.read_text())["seeds"] == seeds:
        old = json.loads(previous.read_text())
        result["scripted_provenance"] = old.get("scripted_provenance", old["provenance"])
        rows = old["per_episode"]["scripted"]
    else:
        rows = run_scripted(seeds, args.env)
        result["scripted_provenance"] = record
    result["controllers"]["scripted"], result["per_episode"]["scripted"] = handover_metrics(rows), rows
    result["agent_provenance"], result["training"], result["training_provenance"] = {}, {}, {}
    for folder in args.agents or [args.out]:
        label, training = load_training(folder)
        algo = (training or {}).get("algo", "noisy_a3c")
        agent = ALGO_NAMES[algo]
        name = f"{agent} {label}" if training else f"{agent} ({label})"
        found = _agent_rows(args, folder, algo, seeds, record)
        if found is None:
            continue
        rows, result["agent_provenance"][name] = found
        result["controllers"][name], result["per_episode"][name] = handover_metrics(rows), rows
        if training:
            result["training_provenance"][name] = training.pop("provenance", None)
            result["training"][name] = training
    result["provenance"] = record
    write_report(result, args.out)
    print((args.out / "evaluation.md").read_text())


def main() -> None:
    parser = build_parser()
    args = parser.parse_args()
    if args.out is None:
        args.out = default_folder(args.command, args.env, getattr(args, "algo", "noisy_a3c"))
    commands = {"online": _online, "actions": _actions, "train": _train, "plot": _plot, "evaluate": _evaluate}
    commands[args.command](args, parser)


if __name__ == "__main__":
    main()
