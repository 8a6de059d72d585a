"""Train presets on an environment over seeds and compare them (the CLI's main job).

The multi-seed, multi-environment harness with rliable statistics lives in
``benchmarks/``; this module holds the pieces both use: building a model from a preset and the
packaged hyperparameters, one seeded run with its learning curve, a Table III-style summary and
a Fig. 7-style plot.
"""

from __future__ import annotations

import csv
import importlib
import json
import math
import statistics
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sb3_noisy_a3c.a3c import NoisyA3C
from sb3_noisy_a3c.common.callbacks import EpisodeRecorder
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.presets import Preset, get_preset

#: What the paper reports (Table III and the abstract), shown beside our own figures
PAPER_TABLE3: dict[str, dict[str, Any]] = {
    "CartPole-v0": {
        "task": "Balancing a pole on a moving cart",
        "standard": 195.4,
        "improved": 223.1,
        "gain": 14.2,
        "steps_gain": -14.4,
        "max_score": 200.0,
    },
    "PongNoFrameskip-v4": {
        "task": "Paddle game where score determines the winner",
        "standard": 18.5,
        "improved": 21.7,
        "gain": 17.8,
        "max_score": 21.0,
    },
    "BreakoutNoFrameskip-v4": {
        "task": "Brick-breaking game, score by bricks broken",
        "standard": 430.0,
        "improved": 488.0,
        "gain": 13.5,
        "max_score": None,
    },
}


@dataclass
class RunResult:
    """
    One seeded training run.

    :param preset: Preset name
    :param env_id: Environment id
    :param seed: Seed
    :param timesteps: Env steps trained
    :param wall_s: Training wall-clock in seconds
    :param threshold: Reward boundary (the env's ``reward_threshold``), if any
    :param steps_to_threshold: Env steps at which the mean of the last 100 training episodes
        first reached the threshold (None if never)
    :param time_to_threshold: Seconds to that point
    :param eval_mean: Mean return of the final policy (mean weights, deterministic)
    :param eval_std: Its standard deviation over the evaluation episodes
    :param episodes: (env steps, seconds, return, length) of every training episode
    """

    preset: str
    env_id: str
    seed: int
    timesteps: int
    wall_s: float
    threshold: float | None
    steps_to_threshold: int | None
    time_to_threshold: float | None
    eval_mean: float
    eval_std: float
    episodes: list[tuple[int, float, float, int]] = field(default_factory=list)


def register_ale() -> bool:
    """Register ale-py's games with Gymnasium; False when ale-py is not installed."""
    try:
        import ale_py
    except ImportError:
        return False
    gym.register_envs(ale_py)
    return True


def is_atari(env_id: str) -> bool:
    """
    Whether ``env_id`` is an ALE game (registered by ale-py when it is installed).

    :param env_id: Gymnasium environment id
    """
    return register_ale() and "ale_py" in str(gym.spec(env_id).entry_point)


class RegisteredEnv:
    """
    A picklable ``gym.make(env_id)`` that first imports the module of the id's entry point, so that a subprocess
    (SB3's ``SubprocVecEnv`` starts them with forkserver or spawn) finds ids that importing a package registers,
    such as ``robot_envs/CupHandover-v0``.

    :param env_id: Gymnasium environment id
    """

    def __init__(self, env_id: str) -> None:
        entry = gym.spec(env_id).entry_point
        self.env_id = env_id
        self.module = entry.split(":")[0] if isinstance(entry, str) else None

    def __call__(self, **kwargs: Any) -> gym.Env:
        if self.module is not None:
            importlib.import_module(self.module)
        return gym.make(self.env_id, **kwargs)


#: Accepted names of ``make_env``'s ``vec_env``
VEC_ENVS: dict[str, type[DummyVecEnv] | type[SubprocVecEnv]] = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}


def make_env(env_id: str, n_envs: int, seed: int, evaluation: bool = False, vec_env: str = "dummy") -> Any:
    """
    Vectorised environments: the C++ Atari vector env with SB3's Atari preprocessing
    (:func:`~sb3_noisy_a3c.common.atari.make_atari_vec_env`) for ALE games, Monitor-wrapped copies otherwise.

    :param env_id: Gymnasium environment id
    :param n_envs: Number of copies
    :param seed: Seed of the first copy (copy i gets seed + i)
    :param evaluation: For ALE games, whole games with unclipped rewards (the true score)
    :param vec_env: ``"dummy"`` (all copies in this process) or ``"subproc"`` (one process per copy, as rl-zoo's
        ``--vec-env subproc``: for envs whose step costs more than the policy, such as the robot's); ALE games
        always use the C++ vector env, which has its own threads
    """
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {sorted(VEC_ENVS)}, got {vec_env!r}")
    if is_atari(env_id):
        from sb3_noisy_a3c.common.atari import make_atari_vec_env

        return make_atari_vec_env(env_id, n_envs=n_envs, seed=seed, evaluation=evaluation)
    return make_vec_env(RegisteredEnv(env_id), n_envs=n_envs, seed=seed, vec_env_cls=VEC_ENVS[vec_env])


def build_model(
    env_id: str,
    preset: str | Preset,
    seed: int,
    hyperparams_file: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    tensorboard_log: str | None = None,
    verbose: int = 0,
    n_envs: int | None = None,
    vec_env: str = "dummy",
) -> tuple[NoisyA3C, dict[str, Any]]:
    """
    A NoisyA3C model for ``env_id`` from the packaged rl-zoo hyperparameters and a preset.

    :param env_id: Gymnasium environment id
    :param preset: Preset (or its name) fixing noise and advantage
    :param seed: Seed of the environments and the model
    :param hyperparams_file: rl-zoo YAML file (default: the packaged ``noisy_a3c.yml``)
    :param overrides: Constructor keyword arguments that replace the YAML's
    :param tensorboard_log: TensorBoard folder
    :param verbose: Verbosity of the model
    :param n_envs: Environments per learner (default: the YAML's ``n_envs``)
    :param vec_env: ``"dummy"`` or ``"subproc"`` (see :func:`make_env`)
    :return: The model and the run settings (``n_envs``, ``n_timesteps``, ``policy``)
    """
    preset = get_preset(preset) if isinstance(preset, str) else preset
    run, kwargs = split_hyperparams(load_hyperparams(env_id, hyperparams_file, atari=is_atari(env_id)))
    kwargs.update(overrides or {})
    policy, kwargs = preset.apply(str(run.get("policy", "NoisyMlpPolicy")), kwargs)
    env = make_env(env_id, n_envs or int(run.get("n_envs", 1)), seed, vec_env=vec_env)
    model = NoisyA3C(policy, env, seed=seed, tensorboard_log=tensorboard_log, verbose=verbose, **kwargs)
    return model, run


def evaluate(model: BaseAlgorithm, env_id: str, n_episodes: int, seed: int) -> tuple[float, float]:
    """
    Mean and std of the return of the greedy policy on the mean weights.

    :param model: Trained model
    :param env_id: Environment id
    :param n_episodes: Number of evaluation episodes
    :param seed: Seed of the evaluation environment (distinct from training)
    """
    eval_env = make_env(env_id, 1, seed, evaluation=True)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=n_episodes, deterministic=True)
    eval_env.close()
    return float(mean), float(std)  # type: ignore[arg-type]  # floats unless return_episode_rewards


def run_one(
    env_id: str,
    preset: str,
    seed: int,
    timesteps: int | None = None,
    n_eval_episodes: int = 20,
    hyperparams_file: str | Path | None = None,
    stop_at_threshold: bool = False,
    progress_bar: bool = False,
    overrides: dict[str, Any] | None = None,
    n_envs: int | None = None,
) -> RunResult:
    """
    Train one preset with one seed, record its learning curve and evaluate it.

    :param env_id: Environment id
    :param preset: Preset name
    :param seed: Seed
    :param timesteps: Env steps (default: ``n_timesteps`` of the YAML block)
    :param n_eval_episodes: Evaluation episodes of the final policy
    :param hyperparams_file: rl-zoo YAML file
    :param stop_at_threshold: Stop once the mean of the last 100 episodes reaches the threshold
    :param progress_bar: Show SB3's progress bar
    :param overrides: Constructor arguments replacing the YAML's (e.g. ``n_workers``)
    :param n_envs: Environments per learner (default: the YAML's)
    """
    model, run = build_model(env_id, preset, seed, hyperparams_file, overrides=overrides, n_envs=n_envs)
    budget = int(timesteps if timesteps is not None else run.get("n_timesteps", 100_000))
    spec = gym.spec(env_id)
    threshold = spec.reward_threshold
    recorder = EpisodeRecorder(threshold, stop=stop_at_threshold)
    start = time.perf_counter()
    model.learn(budget, callback=recorder, progress_bar=progress_bar)
    wall = time.perf_counter() - start
    eval_mean, eval_std = evaluate(model, env_id, n_eval_episodes, seed + 10_000)
    train_env = model.get_env()
    if train_env is not None:
        train_env.close()
    return RunResult(
        preset=preset,
        env_id=env_id,
        seed=seed,
        timesteps=model.num_timesteps,
        wall_s=wall,
        threshold=threshold,
        steps_to_threshold=recorder.solved_at,
        time_to_threshold=recorder.solved_time,
        eval_mean=eval_mean,
        eval_std=eval_std,
        episodes=recorder.episodes,
    )


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    return statistics.fmean(values), statistics.pstdev(values) if len(values) > 1 else 0.0


def summarise(results: Sequence[RunResult], baseline: str, candidate: str) -> dict[str, Any]:
    """
    Table III figures from a set of runs: scores, improvement and steps to the reward boundary.

    :param results: Runs of both presets
    :param baseline: The standard preset's name
    :param candidate: The improved preset's name
    """
    by = {name: [r for r in results if r.preset == name] for name in (baseline, candidate)}
    out: dict[str, Any] = {}
    for name, runs in by.items():
        scores = [r.eval_mean for r in runs]
        reached = [r.steps_to_threshold for r in runs if r.steps_to_threshold is not None]
        out[name] = {
            "seeds": [r.seed for r in runs],
            "score_mean": (mean_std := _mean_std(scores))[0],
            "score_std": mean_std[1],
            "steps_median": statistics.median(reached) if reached else None,
            "reached": len(reached),
            "runs": len(runs),
            "wall_s": sum(r.wall_s for r in runs),
        }
    base, cand = out[baseline]["score_mean"], out[candidate]["score_mean"]
    out["score_gain_pct"] = 100.0 * (cand - base) / abs(base) if base else math.nan
    sb, sc = out[baseline]["steps_median"], out[candidate]["steps_median"]
    out["steps_change_pct"] = 100.0 * (sc - sb) / sb if sb and sc else None
    return out


def format_table(env_id: str, summary: dict[str, Any], baseline: str, candidate: str) -> str:
    """
    A Markdown Table III, our figures with the paper's claims beside them.

    :param env_id: Environment id
    :param summary: Output of :func:`summarise`
    :param baseline: The standard preset's name
    :param candidate: The improved preset's name
    """
    b, c = summary[baseline], summary[candidate]
    paper = PAPER_TABLE3.get(env_id, {})

    def steps(s: dict[str, Any]) -> str:
        return (
            f"{s['steps_median']:,.0f} ({s['reached']}/{s['runs']})"
            if s["steps_median"] is not None
            else f"not reached (0/{s['runs']})"
        )

    change = summary["steps_change_pct"]
    lines = [
        "| Environment | Task | Standard A3C score | Improved A3C score | Improvement | Steps to boundary, standard | "
        "Steps to boundary, improved | Change in steps |",
        "|---|---|---|---|---|---|---|---|",
        f"| {env_id} (measured) | {paper.get('task', '')} | {b['score_mean']:.1f} ± {b['score_std']:.1f} | "
        f"{c['score_mean']:.1f} ± {c['score_std']:.1f} | {summary['score_gain_pct']:+.1f} % | {steps(b)} | {steps(c)} | "
        f"{'n/a' if change is None else f'{change:+.1f} %'} |",
    ]
    if paper:
        steps_claim = f"{paper['steps_gain']:+.1f} %" if "steps_gain" in paper else ""
        lines.append(
            f"| {env_id} (paper) | {paper['task']} | {paper['standard']} | {paper['improved']} | {paper['gain']:+.1f} % | | | "
            f"{steps_claim} |"
        )
    notes = [
        f"Scores: mean ± std over seeds of the greedy policy's return (mean weights), {baseline} vs {candidate}.",
        "Steps to boundary: median env steps until the mean of the last 100 training episodes reached "
        "the reward threshold (runs that reached it / runs).",
    ]
    if paper.get("max_score") is not None and paper["improved"] > paper["max_score"]:
        notes.append(
            f"The paper's improved score {paper['improved']} exceeds the maximum possible score of {env_id} "
            f"({paper['max_score']:g}); it cannot be reproduced by any agent."
        )
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def smoothed_curve(
    episodes: Sequence[tuple[int, float, float, int]], grid: np.ndarray, window: int = 20, axis: int = 0
) -> np.ndarray:
    """
    Rolling mean of episode returns, interpolated on a grid of env steps (or seconds).

    :param episodes: (env steps, seconds, return, length) per episode
    :param grid: Points at which to evaluate the curve
    :param window: Episodes in the rolling mean
    :param axis: 0 to use env steps as x, 1 to use seconds
    """
    if not episodes:
        return np.full_like(grid, np.nan, dtype=float)
    x = np.array([e[axis] for e in episodes], dtype=float)
    r = np.array([e[2] for e in episodes], dtype=float)
    kernel = np.ones(min(window, len(r))) / min(window, len(r))
    smooth = np.convolve(r, kernel, mode="full")[: len(r)]
    smooth[: len(kernel)] = np.cumsum(r[: len(kernel)]) / np.arange(1, len(kernel) + 1)
    out = np.interp(grid, x, smooth)
    out[(grid < x[0]) | (grid > x[-1])] = np.nan  # no value outside the run
    return out


def plot_curves(results: Sequence[RunResult], path: str | Path, title: str | None = None) -> Path:
    """
    Fig. 7-style plot: smoothed training reward against env steps, mean over seeds with a min-max band
    and each seed as a thin line. Where runs have ended (e.g. stopped at the boundary), the mean is over
    the runs still going.

    :param results: Runs (one or more presets)
    :param path: PNG file to write
    :param title: Figure title
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    horizon = max(r.timesteps for r in results)
    grid = np.linspace(0, horizon, 300)
    for preset in dict.fromkeys(r.preset for r in results):
        curves = np.array([smoothed_curve(r.episodes, grid) for r in results if r.preset == preset])
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # grid points before a seed's first episode
            mean, low, high = np.nanmean(curves, 0), np.nanmin(curves, 0), np.nanmax(curves, 0)
        (line,) = ax.plot(grid, mean, label=f"{preset} ({len(curves)} seeds)")
        ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.15)
        for curve in curves:
            ax.plot(grid, curve, color=line.get_color(), linewidth=0.5, alpha=0.5)
    threshold = results[0].threshold
    if threshold is not None:
        ax.axhline(threshold, color="grey", linestyle="--", linewidth=1, label=f"reward boundary {threshold:g}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("training episode return (rolling mean of 20)")
    ax.set_title(title or results[0].env_id)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_results(results: Sequence[RunResult], summary: dict[str, Any], table: str, out_dir: str | Path) -> dict[str, Path]:
    """
    Write runs (CSV), learning curves and summary (JSON) and the Markdown table.

    :param results: The runs
    :param summary: Output of :func:`summarise`
    :param table: Output of :func:`format_table`
    :param out_dir: Folder to write into
    :return: The paths written, by kind
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs_csv = out / "runs.csv"
    fields = [f for f in RunResult.__dataclass_fields__ if f != "episodes"]
    with runs_csv.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for r in results:
            writer.writerow({k: v for k, v in asdict(r).items() if k != "episodes"})
    meta: dict[str, Any] = {
        "provenance": provenance(),
        "summary": summary,
        "runs": [asdict(r) for r in results],
    }
    summary_json = out / "summary.json"
    summary_json.write_text(json.dumps(meta, indent=1, default=str))
    table_md = out / "table3.md"
    table_md.write_text(table + "\n## How it was run\n\n" + provenance_markdown(meta["provenance"]))
    return {"runs": runs_csv, "summary": summary_json, "table": table_md}


def compare(
    env_id: str = "CartPole-v0",
    baseline: str = "a3c",
    candidate: str = "improved-indep",
    seeds: Sequence[int] = (100, 101, 102, 103, 104),
    timesteps: int | None = None,
    out_dir: str | Path = "noisy_a3c_results",
    n_eval_episodes: int = 20,
    hyperparams_file: str | Path | None = None,
    log: Any = print,
) -> tuple[list[RunResult], dict[str, Any], str, dict[str, Path]]:
    """
    Train the standard and the improved variant over seeds, print Table III and write a plot.

    :param env_id: Environment id
    :param baseline: Standard preset
    :param candidate: Improved preset
    :param seeds: Seeds (each preset runs every seed)
    :param timesteps: Env steps per run (default: the YAML's ``n_timesteps``)
    :param out_dir: Folder for CSV, JSON, Markdown and PNG
    :param n_eval_episodes: Evaluation episodes per run
    :param hyperparams_file: rl-zoo YAML file
    :param log: Function that prints progress lines
    :return: Runs, summary, Markdown table, paths written
    """
    results = []
    for preset in (baseline, candidate):
        get_preset(preset)
    for preset in (baseline, candidate):
        for seed in seeds:
            r = run_one(env_id, preset, seed, timesteps, n_eval_episodes, hyperparams_file)
            reached = f"{r.steps_to_threshold:,}" if r.steps_to_threshold is not None else "not reached"
            log(
                f"{preset:>15} seed {seed}: score {r.eval_mean:6.1f} ± {r.eval_std:5.1f}, "
                f"steps to boundary {reached}, {r.timesteps:,} steps in {r.wall_s:.1f} s"
            )
            results.append(r)
    summary = summarise(results, baseline, candidate)
    table = format_table(env_id, summary, baseline, candidate)
    paths = write_results(results, summary, table, out_dir)
    paths["plot"] = plot_curves(
        results, Path(out_dir) / f"{env_id}_reward_vs_steps.png", f"{env_id}: {candidate} vs {baseline}"
    )
    return results, summary, table, paths
