"""Env steps until the mean of the last 100 training episodes reaches 195 on CartPole-v0.

NoisyA3C (improved preset, packaged hyperparameters) against SB3 A2C with its defaults (8 envs)
and SB3 PPO with rl-zoo's CartPole hyperparameters, the same seeds, in one run.

    python -m benchmarks.cartpole_steps --seeds 100 101 102 103 104

The seeds default to 100-104, held out from the seeds 0-15 on which the packaged CartPole-v0
hyperparameters were tuned.

Writes benchmarks/results/cartpole_steps.{json,md,png}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env

from sb3_noisy_a3c.common.callbacks import EpisodeRecorder
from sb3_noisy_a3c.common.envs import required_reward_threshold
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.experiments import build_model
from sb3_noisy_a3c.report import RunResult, plot_curves, steps_counting_budget

RESULTS_DIR = Path(__file__).resolve().parent / "results"
ENV_ID = "CartPole-v0"
#: The reward boundary: the env's registered ``reward_threshold`` (195)
THRESHOLD = required_reward_threshold(ENV_ID)


def _noisy_a3c(seed: int) -> BaseAlgorithm:
    model, _ = build_model(ENV_ID, "improved-indep", seed)
    return model


def _a2c(seed: int) -> BaseAlgorithm:
    return A2C("MlpPolicy", make_vec_env(ENV_ID, n_envs=8, seed=seed), seed=seed)


def _ppo(seed: int) -> BaseAlgorithm:
    # rl-baselines3-zoo hyperparams/ppo.yml, CartPole-v1 block
    return PPO(
        "MlpPolicy",
        make_vec_env(ENV_ID, n_envs=8, seed=seed),
        n_steps=32,
        batch_size=256,
        gae_lambda=0.8,
        gamma=0.98,
        n_epochs=20,
        ent_coef=0.0,
        learning_rate=lambda p: 1e-3 * p,
        clip_range=lambda p: 0.2 * p,
        seed=seed,
    )


ALGORITHMS: dict[str, Callable[[int], BaseAlgorithm]] = {
    "NoisyA3C (improved-indep)": _noisy_a3c,
    "SB3 A2C (defaults, 8 envs)": _a2c,
    "SB3 PPO (rl-zoo CartPole)": _ppo,
}


def run(seeds: list[int], max_steps: int, out_dir: Path) -> dict[str, Any]:
    origin = provenance()  # of the code as it starts, whatever is edited while it runs
    results: dict[str, list[dict[str, Any]]] = {}
    curves: list[RunResult] = []
    for name, make in ALGORITHMS.items():
        results[name] = []
        for seed in seeds:
            model = make(seed)
            recorder = EpisodeRecorder(THRESHOLD, window=100, stop=True)
            start = time.perf_counter()
            model.learn(max_steps, callback=recorder)
            wall = time.perf_counter() - start
            results[name].append({"seed": seed, "steps": recorder.solved_at, "seconds": recorder.solved_time, "wall_s": wall})
            curves.append(
                RunResult(
                    name,
                    ENV_ID,
                    seed,
                    model.num_timesteps,
                    wall,
                    THRESHOLD,
                    recorder.solved_at,
                    recorder.solved_time,
                    float("nan"),
                    float("nan"),
                    recorder.episodes,
                )
            )
            print(f"{name:>28} seed {seed}: {recorder.solved_at or 'not reached'} steps ({wall:.1f} s)", flush=True)
    summary = {}
    for name, runs in results.items():
        summary[name] = {
            **steps_counting_budget([r["steps"] for r in runs], max_steps),
            "median_seconds": statistics.median([r["seconds"] or r["wall_s"] for r in runs]),
        }
    base = summary["SB3 A2C (defaults, 8 envs)"]["median_steps"]
    for s in summary.values():
        s["ratio_to_a2c"] = s["median_steps"] / base
    record: dict[str, Any] = {
        "provenance": origin,
        "env_id": ENV_ID,
        "threshold": THRESHOLD,
        "window": 100,
        "max_steps": max_steps,
        "seeds": seeds,
        "summary": summary,
        "runs": results,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "cartpole_steps.json").write_text(json.dumps(record, indent=1))
    lines = [
        f"# Env steps to a mean of {THRESHOLD:g} over the last 100 training episodes, {ENV_ID}",
        "",
        "| algorithm | median steps | range | reached | ratio to SB3 A2C | median seconds |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in summary.items():
        lines.append(
            f"| {name} | {s['median_steps']:,.0f} | {s['min_steps']:,.0f} to {s['max_steps']:,.0f} | "
            f"{s['reached']}/{s['runs']} | {s['ratio_to_a2c']:.2f} | {s['median_seconds']:.1f} |"
        )
    lines += [
        "",
        f"Runs that never reached it count as {max_steps:,} steps (the budget).",
        "",
        "## How it was run",
        "",
        provenance_markdown(record["provenance"]),
    ]
    (out_dir / "cartpole_steps.md").write_text("\n".join(lines))
    plot_curves(curves, out_dir / "cartpole_steps.png", f"{ENV_ID}: training return until the boundary is reached")
    print("\n".join(lines))
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102, 103, 104])
    parser.add_argument("--max-steps", type=int, default=200_000)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1: the tiny MLPs run fastest)")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")
    run(args.seeds, args.max_steps, args.out)


if __name__ == "__main__":
    main()
