"""Table III and the ablations of Fig. 7 and 8: presets x environments x seeds, with honest statistics.

    python -m benchmarks.table3 --budget quick      # CartPole-v0, all six presets, 5 seeds (minutes)
    python -m benchmarks.table3 --budget paper      # + Pong and Breakout at 10M steps (days, see --help)

Every run writes its own JSON (result, provenance) and CSV (its training episodes) under
``OUT/runs/ENV/PRESET/seedN.*``; finished runs are skipped when the command is run again, and a run that
crashed leaves a record with its error, which the table reports as missing. From the runs, the script
writes ``OUT/runs.csv``, then, reading that CSV back, ``OUT/table3.md`` (Table III beside the paper's
claims, improvement with a 95 % bootstrap interval, steps to the reward threshold), ``OUT/aggregate.json``
(rliable: IQM, mean and median with stratified bootstrap intervals, probability of improvement) and the
Fig. 7 / Fig. 8 style plots ``OUT/fig7.png`` and ``OUT/fig8.png`` (smoothed return against env steps and
against wall-clock, mean over seeds with a 95 % bootstrap band, one column per environment).

The presets run as the paper has them: ``a3c``, ``a3c-gae`` and the DeepMind NoisyNet variants with
asynchronous Hogwild learners, the improved ones with averaged gradients, K = ``--workers`` learners each
(default 2). Every learner gets ``n_envs / K`` of the environments of the packaged hyperparameters, so
that an update sees the same number of samples whatever K.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
import traceback
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_noisy_a3c.common.envs import is_atari, reward_threshold
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.experiments import run_one
from sb3_noisy_a3c.presets import ALL_PRESETS, LADDERS, PRESETS, get_preset
from sb3_noisy_a3c.report import (
    PAPER_TABLE3,
    curve_band,
    format_steps,
    mean_std,
    read_episodes,
    smoothed_curve,
    steps_to_threshold,
    threshold_line,
    write_episodes,
)

RESULTS_DIR = Path(__file__).resolve().parent / "results" / "table3"
BASELINE, CANDIDATE = "a3c", "improved-indep"
#: Presets of each figure, as in the paper's Experiment 1 (Fig. 7) and Experiment 2 (Fig. 8)
FIGURES = {
    "fig7": ("a3c", "noisynet-indep", "improved-indep"),
    "fig8": ("a3c", "a3c-gae", "noisynet-fact", "improved-fact"),
}
#: Score normalisation for the aggregate statistics: (random, reference) per environment. CartPole-v0:
#: (0, 200), its maximum; Atari: random and human scores of Badia et al. 2020 (Agent57), Table H.4.
NORMALISATION = {
    "CartPole-v0": (0.0, 200.0),
    "PongNoFrameskip-v4": (-20.7, 14.6),
    "BreakoutNoFrameskip-v4": (1.7, 30.5),
}


@dataclass(frozen=True)
class Budget:
    """
    A named set of runs.

    :param envs: Environment ids
    :param seeds: Seeds (each preset runs every seed)
    :param timesteps: Env steps per run, by environment
    :param expected: What it costs on this machine (2 cores)
    :param bootstrap_reps: Bootstrap resamples of rliable's confidence intervals
    """

    envs: tuple[str, ...]
    seeds: tuple[int, ...]
    timesteps: dict[str, int]
    expected: str
    bootstrap_reps: int = 5000


BUDGETS: dict[str, Budget] = {
    "smoke": Budget(
        ("CartPole-v0",), (100,), {"CartPole-v0": 600}, "seconds (for the tests)", bootstrap_reps=200
    ),  # 200 resamples: its CIs are of one seed, and 5000 cost 40 s here
    "quick": Budget(
        ("CartPole-v0",),
        (100, 101, 102, 103, 104),
        {"CartPole-v0": 100_000},
        "about 5 minutes on 2 cores (30 runs of 100k steps)",
    ),
    "paper": Budget(
        ("CartPole-v0", "PongNoFrameskip-v4", "BreakoutNoFrameskip-v4"),
        (100, 101, 102),
        {"CartPole-v0": 100_000, "PongNoFrameskip-v4": 10_000_000, "BreakoutNoFrameskip-v4": 10_000_000},
        "about 170 hours on 2 cores: 36 Atari runs of 10M steps at roughly 600 env steps/s (SB3's A2C rate "
        "on this machine), about 4.6 h each; on a 16-core or GPU machine, run seeds in parallel",
    ),
}


def run_path(out: Path, env_id: str, preset: str, seed: int) -> Path:
    return out / "runs" / env_id / preset / f"seed{seed}"


def do_run(out: Path, env_id: str, preset: str, seed: int, timesteps: int, workers: int) -> dict[str, Any]:
    """
    One run, unless its record says it finished; a crash leaves a record with the error.

    :return: The run's record
    """
    base = run_path(out, env_id, preset, seed)
    record_file = base.with_suffix(".json")
    if record_file.exists():
        previous: dict[str, Any] = json.loads(record_file.read_text())
        if previous.get("status") == "ok" and previous.get("timesteps_budget") == timesteps:
            return previous
    base.parent.mkdir(parents=True, exist_ok=True)
    run, _ = split_hyperparams(load_hyperparams(env_id, atari=is_atari(env_id)))
    n_envs = max(1, int(run.get("n_envs", 1)) // workers)
    record: dict[str, Any] = {
        "env_id": env_id,
        "preset": preset,
        "seed": seed,
        "timesteps_budget": timesteps,
        "workers": workers,
        "update": get_preset(preset).update,
        "n_envs_per_learner": n_envs,
        "provenance": provenance(),
    }
    try:
        result = run_one(env_id, preset, seed, timesteps, n_eval_episodes=20, overrides={"n_workers": workers}, n_envs=n_envs)
    except Exception as exc:  # recorded, reported as missing, retried on the next invocation
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
        record_file.write_text(json.dumps(record, indent=1))
        print(f"  FAILED {env_id} {preset} seed {seed}: {record['error']}", flush=True)
        return record
    summary = {k: v for k, v in asdict(result).items() if k != "episodes"}
    record.update(status="ok", **summary)
    write_episodes(result.episodes, base.with_suffix(".csv"))
    record_file.write_text(json.dumps(record, indent=1))
    return record


RUN_FIELDS = (
    "env_id",
    "preset",
    "seed",
    "status",
    "eval_mean",
    "eval_std",
    "steps_to_threshold",
    "time_to_threshold",
    "timesteps",
    "wall_s",
    "workers",
    "update",
    "error",
)


def write_runs_csv(records: list[dict[str, Any]], path: Path) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=RUN_FIELDS)
        writer.writeheader()
        for r in records:
            writer.writerow({k: r.get(k, "") for k in RUN_FIELDS})


def read_runs_csv(path: Path) -> list[dict[str, Any]]:
    def num(value: str) -> float | None:
        return float(value) if value not in ("", "None") else None

    rows = []
    with path.open() as fh:
        for row in csv.DictReader(fh):
            rows.append(
                {
                    **row,
                    "seed": int(row["seed"]),
                    "eval_mean": num(row["eval_mean"]),
                    "steps_to_threshold": num(row["steps_to_threshold"]),
                }
            )
    return rows


def bootstrap_gain(base: list[float], cand: list[float], reps: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """
    Relative improvement of the mean score, 100 (mean(cand) - mean(base)) / |mean(base)|, with a 95 %
    percentile bootstrap interval (seeds resampled within each preset).
    """
    rng = np.random.default_rng(seed)
    b, c = np.asarray(base), np.asarray(cand)
    point = 100 * (c.mean() - b.mean()) / abs(b.mean())
    bs = rng.choice(b, size=(reps, len(b))).mean(1)
    cs = rng.choice(c, size=(reps, len(c))).mean(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        gains = 100 * (cs - bs) / np.abs(bs)
    gains = gains[np.isfinite(gains)]
    low, high = np.percentile(gains, [2.5, 97.5])
    return float(point), float(low), float(high)


def _steps(runs: list[dict[str, Any]]) -> str:
    return format_steps(*steps_to_threshold([r["steps_to_threshold"] for r in runs]))


def table3_markdown(rows: list[dict[str, Any]], budget: Budget) -> str:
    lines = [
        "| Environment | Task | Standard A3C score | Improved A3C score | Improvement (95 % CI) | "
        "Steps to threshold, standard | Steps to threshold, improved | Missing runs |",
        "|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for env_id in budget.envs:
        paper = PAPER_TABLE3.get(env_id, {})
        ok = {
            p: [r for r in rows if r["env_id"] == env_id and r["preset"] == p and r["status"] == "ok"]
            for p in (BASELINE, CANDIDATE)
        }
        missing = 2 * len(budget.seeds) - len(ok[BASELINE]) - len(ok[CANDIDATE])  # crashed or not run
        scores = {p: [r["eval_mean"] for r in ok[p]] for p in ok}

        def fmt(values: list[float]) -> str:
            if not values:
                return "missing"
            mean, std = mean_std(values)
            return f"{mean:.1f} ± {std:.1f} (n={len(values)})"

        gain = "n/a"
        if len(scores[BASELINE]) >= 2 and len(scores[CANDIDATE]) >= 2:
            g, lo, hi = bootstrap_gain(scores[BASELINE], scores[CANDIDATE])
            gain = f"{g:+.1f} % ({lo:+.1f} to {hi:+.1f})"

        has_threshold = reward_threshold(env_id) is not None  # CartPole's; the Atari games have none
        steps = {p: _steps(ok[p]) if has_threshold else "" for p in ok}

        lines.append(
            f"| {env_id} (measured) | {paper.get('task', '')} | {fmt(scores[BASELINE])} | {fmt(scores[CANDIDATE])} "
            f"| {gain} | {steps[BASELINE]} | {steps[CANDIDATE]} | {missing} |"
        )
        if paper:
            steps_claim = f"{paper['steps_gain']:+.1f} %" if "steps_gain" in paper else ""
            lines.append(
                f"| {env_id} (paper) | {paper['task']} | {paper['standard']} | {paper['improved']} | "
                f"{paper['gain']:+.1f} % | | {steps_claim} | |"
            )
            if paper.get("max_score") is not None and paper["improved"] > paper["max_score"]:
                notes.append(
                    f"The paper's improved score on {env_id}, {paper['improved']}, exceeds the game's maximum "
                    f"({paper['max_score']:g}): no agent can reach it."
                )
    thresholds = [t for t in dict.fromkeys(reward_threshold(e) for e in budget.envs) if t is not None]
    boundary = " / ".join(f"{t:g}" for t in thresholds) or "the reward threshold"
    notes += [
        f"Standard A3C = preset `{BASELINE}` (asynchronous updates, no noise, n-step returns); improved = "
        f"`{CANDIDATE}` (Kaiming independent noise, standardised GAE, averaged gradients).",
        "Score: mean ± std over seeds of the final greedy policy's mean return over 20 evaluation episodes "
        "(mean weights). Improvement: relative difference of the mean scores, with a 95 % percentile bootstrap "
        "interval over seeds.",
        "Steps to threshold: median global env steps until the mean of the last 100 training episodes of the "
        f"main learner reached {boundary} (runs that reached it / runs). The paper's -14.4 % is its claim for this "
        "column (abstract).",
        "Missing runs: runs that crashed or have not been run; they are not in the statistics.",
    ]
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def ablation_markdown(rows: list[dict[str, Any]], budget: Budget) -> str:
    """Every preset's score and steps to the threshold (the ablations of Fig. 7 and 8), from the CSV."""
    lines = [
        "| environment | preset | learners | score (mean ± std) | steps to threshold (median, reached) | missing |",
        "|---|---|---|---|---|---|",
    ]
    for env_id in budget.envs:
        for preset in ALL_PRESETS:
            ok = [r for r in rows if r["env_id"] == env_id and r["preset"] == preset and r["status"] == "ok"]
            if not ok and not any(r["env_id"] == env_id and r["preset"] == preset for r in rows):
                continue
            scores = [r["eval_mean"] for r in ok]
            score = "{:.1f} ± {:.1f}".format(*mean_std(scores)) if scores else "missing"
            steps = _steps(ok) if reward_threshold(env_id) is not None else ""
            lines.append(
                f"| {env_id} | {preset} | {get_preset(preset).update} | {score} | {steps} | {len(budget.seeds) - len(ok)} |"
            )
    return "\n".join(lines) + "\n"


def aggregate(rows: list[dict[str, Any]], budget: Budget) -> dict[str, Any]:
    """rliable's IQM, mean and median (stratified bootstrap CIs) and probabilities of improvement."""
    from rliable import library as rly
    from rliable import metrics

    presets = [p for p in ALL_PRESETS if any(r["preset"] == p and r["status"] == "ok" for r in rows)]
    scores: dict[str, np.ndarray] = {}
    for p in presets:
        columns = []
        for env_id in budget.envs:
            low, high = NORMALISATION[env_id]
            values = [
                (r["eval_mean"] - low) / (high - low)
                for r in rows
                if r["env_id"] == env_id and r["preset"] == p and r["status"] == "ok"
            ]
            columns.append(values)
        n = min(len(c) for c in columns)
        if n == 0:
            continue
        scores[p] = np.array([c[:n] for c in columns]).T  # (runs, tasks)
    out: dict[str, Any] = {"normalisation": NORMALISATION, "presets": {}, "probability_of_improvement": {}}
    if not scores:
        return out

    def agg(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x), metrics.aggregate_median(x)])

    point, interval = rly.get_interval_estimates(scores, agg, reps=budget.bootstrap_reps)
    for p in scores:
        out["presets"][p] = {
            name: {"point": float(point[p][i]), "ci95": [float(interval[p][0][i]), float(interval[p][1][i])]}
            for i, name in enumerate(("iqm", "mean", "median"))
        }
    for p in scores:
        if p != BASELINE and BASELINE in scores:
            key = f"{p},{BASELINE}"
            prob, prob_ci = rly.get_interval_estimates(
                {key: (scores[p], scores[BASELINE])}, metrics.probability_of_improvement, reps=budget.bootstrap_reps
            )
            out["probability_of_improvement"][key] = {
                "point": float(prob[key]),
                "ci95": [float(prob_ci[key][0][0]), float(prob_ci[key][1][0])],
            }
    return out


def aggregate_markdown(agg: dict[str, Any]) -> str:
    lines = [
        "| preset | IQM (95 % CI) | mean (95 % CI) | median (95 % CI) | P(preset > a3c) (95 % CI) |",
        "|---|---|---|---|---|",
    ]
    for p, m in agg["presets"].items():
        poi = agg["probability_of_improvement"].get(f"{p},{BASELINE}")
        cells = [f"{m[k]['point']:.3f} ({m[k]['ci95'][0]:.3f} to {m[k]['ci95'][1]:.3f})" for k in ("iqm", "mean", "median")]
        poi_cell = f"{poi['point']:.2f} ({poi['ci95'][0]:.2f} to {poi['ci95'][1]:.2f})" if poi else ""
        lines.append(f"| {p} | {' | '.join(cells)} | {poi_cell} |")
    return "\n".join(lines) + (
        "\n\nScores normalised per environment as (score - random) / (reference - random): "
        "CartPole-v0 (0, 200); Atari random and human scores (Agent57, Badia et al. 2020). "
        "rliable stratified bootstrap, 5,000 resamples.\n"
    )


def plot_figure(out: Path, name: str, presets: tuple[str, ...], budget: Budget) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = budget.envs
    fig, axes = plt.subplots(2, len(envs), figsize=(5.2 * len(envs), 7.2), dpi=110, squeeze=False)
    rng = np.random.default_rng(0)
    for col, env_id in enumerate(envs):
        for row, axis in enumerate((0, 1)):  # 0: env steps, 1: wall-clock seconds
            ax = axes[row][col]
            for preset in presets:
                runs = []
                for seed in budget.seeds:
                    csv_file = run_path(out, env_id, preset, seed).with_suffix(".csv")
                    if csv_file.exists():
                        runs.append(read_episodes(csv_file))
                if not runs:
                    continue
                horizon = max(max(e[axis] for e in r) for r in runs if r)
                grid = np.linspace(0, horizon, 200)
                curves = np.array([smoothed_curve(r, grid, axis=axis) for r in runs])
                mean, low, high = curve_band(curves, rng)
                (line,) = ax.plot(grid, mean, label=f"{preset} ({len(runs)} seeds)")
                ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2)
            threshold_line(ax, reward_threshold(env_id))
            ax.set_title(env_id)
            ax.set_xlabel("environment steps" if axis == 0 else "wall-clock seconds")
            ax.set_ylabel("training return (rolling mean of 20 episodes)")
            ax.grid(alpha=0.3)
            ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{'Fig. 7' if name == 'fig7' else 'Fig. 8'} style: mean over seeds, 95 % bootstrap band")
    fig.tight_layout()
    path = out / f"{name}.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--budget",
        default="quick",
        help=f"one of {', '.join(BUDGETS)}: "
        + "; ".join(f"{k}: {', '.join(b.envs)}, seeds {len(b.seeds)}, {b.expected}" for k, b in BUDGETS.items()),
    )
    parser.add_argument(
        "--presets",
        nargs="+",
        default=list(PRESETS),
        help=f"the paper's six (default) or any of {', '.join(ALL_PRESETS)}; --presets ladder: the ablation ladders",
    )
    parser.add_argument("--envs", nargs="+", default=None, help="subset of the budget's environments")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="replace the budget's seeds")
    parser.add_argument("--timesteps", type=int, default=None, help="replace the budget's env steps per run")
    parser.add_argument("--workers", type=int, default=2, help="learner processes per run (K)")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR)
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")

    if args.budget not in BUDGETS:
        parser.error(f"unknown budget {args.budget!r}; accepted: {', '.join(BUDGETS)}")
    if "ladder" in args.presets:  # every rung of both ladders, bottom to top (the shared lower rungs once)
        rungs = [p.name for ladder in LADDERS.values() for p in ladder]
        args.presets = list(dict.fromkeys(n for name in args.presets for n in (rungs if name == "ladder" else [name])))
    for name in args.presets:
        if name not in ALL_PRESETS:
            parser.error(f"unknown preset {name!r}; accepted: ladder, {', '.join(ALL_PRESETS)}")
    budget = BUDGETS[args.budget]
    envs = tuple(args.envs) if args.envs else budget.envs
    for env_id in envs:
        if env_id not in NORMALISATION:
            parser.error(f"unknown environment {env_id!r}; accepted: {', '.join(NORMALISATION)}")
    seeds = tuple(args.seeds) if args.seeds else budget.seeds
    timesteps = {e: args.timesteps or budget.timesteps[e] for e in envs}
    budget = Budget(envs, seeds, timesteps, budget.expected, budget.bootstrap_reps)
    args.out.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    records = []
    for env_id in envs:
        for preset in args.presets:
            for seed in seeds:
                record = do_run(args.out, env_id, preset, seed, timesteps[env_id], args.workers)
                records.append(record)
                if record["status"] == "ok":
                    print(
                        f"{env_id} {preset:>15} seed {seed}: score {record['eval_mean']:6.1f}, steps to threshold "
                        f"{record['steps_to_threshold']}, {record['wall_s']:.1f} s",
                        flush=True,
                    )
    write_runs_csv(records, args.out / "runs.csv")
    rows = read_runs_csv(args.out / "runs.csv")  # the tables come from the CSV, not from memory
    table = table3_markdown(rows, budget)
    agg = aggregate(rows, budget)
    (args.out / "aggregate.json").write_text(json.dumps(agg, indent=1))
    figures = [
        plot_figure(args.out, name, tuple(p for p in presets if p in args.presets), budget)
        for name, presets in FIGURES.items()
    ]
    info = provenance()
    report = "\n".join(
        [
            f"# Table III, budget `{args.budget}`",
            "",
            table,
            "## Every preset (Fig. 7 and 8 ablations)",
            "",
            ablation_markdown(rows, budget),
            "## Aggregate statistics (rliable)",
            "",
            aggregate_markdown(agg),
            "## Runs",
            "",
            f"Presets {', '.join(args.presets)}; environments {', '.join(envs)}; seeds {', '.join(map(str, seeds))}; "
            "env steps "
            f"per run {', '.join(f'{e}: {n:,}' for e, n in timesteps.items())}; {args.workers} learner processes per run. "
            f"Per-run records: `runs/ENV/PRESET/seedN.json` and `.csv`; all runs: `runs.csv`. This invocation took "
            f"{time.perf_counter() - start:.0f} s (finished runs are skipped).",
            "",
            "## How it was run",
            "",
            provenance_markdown(info),
        ]
    )
    (args.out / "table3.md").write_text(report)
    print(report)
    print("figures:", ", ".join(str(f) for f in figures))
    return 0 if all(r["status"] == "ok" for r in records) else 1


if __name__ == "__main__":
    raise SystemExit(main())
