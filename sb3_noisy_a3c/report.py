"""Statistics, tables and figures of seeded runs: the one report pipeline of the CLI and the benchmarks.

:mod:`sb3_noisy_a3c.experiments` trains (one seeded run, a comparison of two presets); this module turns
runs into figures: steps to the reward threshold, Table III summaries and Markdown tables, smoothed
learning curves and Fig. 7-style plots, and the result files. ``noisy-a3c compare``,
``benchmarks/table3.py``, ``benchmarks/cartpole_steps.py`` and ``benchmarks/defaults.py`` share it.
The reward threshold comes from :func:`sb3_noisy_a3c.common.envs.reward_threshold`.
"""

from __future__ import annotations

import csv
import json
import math
import statistics
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown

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


#: Columns of a run's episode CSV (:func:`write_episodes`)
EPISODE_FIELDS: tuple[str, ...] = ("env_steps", "seconds", "return", "length")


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
    :param sampled_mean: Mean return of the final policy acting as in training (noise drawn at each episode's start,
        actions sampled; rl-zoo's evaluation of Atari), None where not measured
    :param sampled_std: Its standard deviation over the evaluation episodes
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
    sampled_mean: float | None = None
    sampled_std: float | None = None

    @property
    def train_last100(self) -> float | None:
        """The mean return of the last 100 training episodes (fewer if fewer ended; None without one): the score of
        Machado et al. (2018) and of rl-zoo's training curves."""
        return last_100_mean(self.episodes)


def last_100_mean(episodes: Sequence[tuple[int, float, float, int]], window: int = 100) -> float | None:
    """
    The mean return of the last ``window`` training episodes (fewer if fewer ended), None without one.

    :param episodes: (env steps, seconds, return, length) of the training episodes, in the order they ended
    :param window: How many of the last episodes count
    """
    if not episodes:
        return None
    return float(statistics.fmean(float(e[2]) for e in episodes[-window:]))


def steps_to_threshold(values: Sequence[float | None]) -> tuple[float | None, int, int]:
    """
    Steps to the reward threshold over seeds: the median of the runs that reached it, how many did, of how many.

    :param values: Each run's env steps at which the mean of its last 100 training episodes first reached
        the threshold (None: never)
    :return: (median or None when no run reached it, runs that reached it, runs)
    """
    reached = [v for v in values if v is not None]
    return (statistics.median(reached) if reached else None), len(reached), len(values)


def format_steps(median: float | None, reached: int, runs: int) -> str:
    """
    The Markdown cell of :func:`steps_to_threshold`: ``"29,360 (5/5)"`` or ``"not reached (0/5)"``.

    :param median: Median steps of the runs that reached the threshold (None: none did)
    :param reached: Runs that reached it
    :param runs: Runs
    """
    return f"{median:,.0f} ({reached}/{runs})" if median is not None else f"not reached (0/{runs})"


def steps_counting_budget(values: Sequence[int | None], budget: int) -> dict[str, Any]:
    """
    Steps to the threshold where a run that never reached it counts as the whole budget.

    :param values: Each run's steps to the threshold (None: never reached)
    :param budget: Env steps of a run
    :return: ``median_steps``, ``min_steps``, ``max_steps``, ``reached``, ``runs``
    """
    steps = [v if v is not None else budget for v in values]
    return {
        "median_steps": statistics.median(steps),
        "min_steps": min(steps),
        "max_steps": max(steps),
        "reached": sum(v is not None for v in values),
        "runs": len(values),
    }


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and population standard deviation over seeds (nan, nan for none, std 0 for one)."""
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
        score = mean_std([r.eval_mean for r in runs])
        median, reached, n_runs = steps_to_threshold([r.steps_to_threshold for r in runs])
        out[name] = {
            "seeds": [r.seed for r in runs],
            "score_mean": score[0],
            "score_std": score[1],
            "steps_median": median,
            "reached": reached,
            "runs": n_runs,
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
        return format_steps(s["steps_median"], s["reached"], s["runs"])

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


def smoothed_curve(episodes: Sequence[Sequence[float]], grid: np.ndarray, window: int = 20, axis: int = 0) -> np.ndarray:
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


def curve_band(curves: np.ndarray, rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Mean over seeds of smoothed curves with a band: the min-max over seeds, or with ``rng`` a 95 % percentile
    bootstrap interval of the mean (1,000 resamples of the seeds). NaN (a seed without a value there, e.g.
    before its first episode or after it stopped) is left out of each point.

    :param curves: One curve per seed, shape (seeds, points)
    :param rng: Random generator of the bootstrap; None for the min-max band
    :return: Mean, low, high
    """
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # grid points where no seed has a value
        mean = np.nanmean(curves, 0)
        if rng is None:
            return mean, np.nanmin(curves, 0), np.nanmax(curves, 0)
        if len(curves) < 2:
            return mean, mean, mean
        idx = rng.integers(0, len(curves), size=(1000, len(curves)))
        boot = np.nanmean(curves[idx], 1)
        low, high = np.nanpercentile(boot, [2.5, 97.5], axis=0)
        return mean, low, high


def threshold_line(ax: Any, threshold: float | None, label: bool = False, linewidth: float = 1.0) -> None:
    """
    The reward threshold as a dashed grey line (nothing when the env has none).

    :param ax: Matplotlib axes
    :param threshold: Reward threshold (:func:`sb3_noisy_a3c.common.envs.reward_threshold`)
    :param label: Give it the legend entry "reward boundary <threshold>"
    :param linewidth: Line width
    """
    if threshold is None:
        return
    extra = {"label": f"reward boundary {threshold:g}"} if label else {}
    ax.axhline(threshold, color="grey", linestyle="--", linewidth=linewidth, **extra)


def read_episodes(path: str | Path) -> list[tuple[float, ...]]:
    """
    A run's training episodes from a CSV with one header line and (env steps, seconds, return, length) rows,
    as :func:`write_episodes` writes them.

    :param path: CSV file
    """
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return [tuple(r) for r in data]


def write_episodes(episodes: Sequence[Sequence[float]], path: str | Path, header: Sequence[str] = EPISODE_FIELDS) -> None:
    """
    Write a run's training episodes as CSV, one row per episode.

    :param episodes: (env steps, seconds, return, length) per episode
    :param path: CSV file
    :param header: Column names
    """
    with Path(path).open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(episodes)


def plot_curves(results: Sequence[RunResult], path: str | Path, title: str | None = None) -> Path:
    """
    Fig. 7-style plot: smoothed training reward against env steps, mean over seeds with a min-max band
    and each seed as a thin line. Where runs have ended (e.g. stopped at the boundary), the mean is over
    the runs still going.

    :param results: Runs (one or more presets)
    :param path: PNG file to write
    :param title: Figure title
    """
    # imported when a figure is drawn: pyplot is slow to load, and the Agg backend must be chosen before it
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
        mean, low, high = curve_band(curves)
        (line,) = ax.plot(grid, mean, label=f"{preset} ({len(curves)} seeds)")
        ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.15)
        for curve in curves:
            ax.plot(grid, curve, color=line.get_color(), linewidth=0.5, alpha=0.5)
    threshold_line(ax, results[0].threshold, label=True)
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
