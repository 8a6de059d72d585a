"""Parallel learners on CartPole-v0: agent steps/s and wall-clock to the reward threshold.

K = 1 (one process), K = 2 averaged gradients (the paper's), K = 2 asynchronous Hogwild (the original
A3C), each with the packaged CartPole-v0 hyperparameters (16 envs x 8 steps per learner), in one run:

    python -m benchmarks.scaling --seeds 100 101 102

- throughput: env steps per second of wall-clock over a fixed budget, no evaluation;
- time to threshold: wall-clock (and global env steps) until the greedy policy's mean return over 10
  evaluation episodes reaches 195, evaluated every 4,096 global steps (evaluation time included).

Writes benchmarks/results/scaling.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.env_util import make_vec_env

from sb3_noisy_a3c.common.envs import required_reward_threshold
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.experiments import build_model

RESULTS_DIR = Path(__file__).resolve().parent / "results"
ENV_ID = "CartPole-v0"
#: The reward boundary: the env's registered ``reward_threshold`` (195)
THRESHOLD = required_reward_threshold(ENV_ID)
EVAL_EVERY = 4096  # global env steps between evaluations
CONFIGS: dict[str, dict[str, Any]] = {
    "K=1": {"n_workers": 1},
    "K=2 averaged": {"n_workers": 2, "update": "averaged"},
    "K=2 async": {"n_workers": 2, "update": "async"},
}


def _model(config: dict[str, Any], seed: int) -> Any:
    model, _ = build_model(ENV_ID, "improved-indep", seed, overrides=config)
    return model


class _Clock(BaseCallback):
    """Time and global step count at the first and the last callback step (steady state, no start-up)."""

    def __init__(self) -> None:
        super().__init__()
        self.marks: list[tuple[float, int]] = []

    def _on_step(self) -> bool:
        mark = (time.perf_counter(), self.num_timesteps)
        if len(self.marks) < 2:
            self.marks.append(mark)
        else:
            self.marks[1] = mark
        return True


def throughput(config: dict[str, Any], seed: int, steps: int) -> dict[str, float]:
    model = _model(config, seed)
    clock = _Clock()
    start = time.perf_counter()
    model.learn(steps, callback=clock)
    wall = time.perf_counter() - start
    (t0, n0), (t1, n1) = clock.marks
    return {"steady_steps_per_s": (n1 - n0) / (t1 - t0), "wall_s": wall, "steps": model.num_timesteps}


def time_to_threshold(config: dict[str, Any], seed: int, budget: int) -> dict[str, Any]:
    model = _model(config, seed)
    per_call = model.n_envs * config["n_workers"]  # global steps per callback step, in every mode
    evaluation = EvalCallback(
        make_vec_env(ENV_ID, n_envs=1, seed=seed + 5000),
        callback_on_new_best=StopTrainingOnRewardThreshold(THRESHOLD),
        eval_freq=max(1, EVAL_EVERY // per_call),
        n_eval_episodes=10,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(budget, callback=evaluation)
    wall = time.perf_counter() - start
    reached = evaluation.best_mean_reward >= THRESHOLD
    return {
        "seed": seed,
        "reached": reached,
        "seconds": wall if reached else None,
        "steps": model.num_timesteps,
        "best_eval": float(evaluation.best_mean_reward),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102])
    parser.add_argument("--throughput-steps", type=int, default=100_000)
    parser.add_argument("--budget", type=int, default=300_000, help="max global env steps per threshold run")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")

    results: dict[str, Any] = {}
    for name, config in CONFIGS.items():
        speed = throughput(config, args.seeds[0], args.throughput_steps)
        runs = [time_to_threshold(config, seed, args.budget) for seed in args.seeds]
        seconds = [r["seconds"] for r in runs if r["reached"]]
        steps = [r["steps"] for r in runs if r["reached"]]
        results[name] = {
            "config": config,
            "steps_per_s": speed["steady_steps_per_s"],
            "wall_s_with_startup": speed["wall_s"],
            "runs": runs,
            "reached": len(seconds),
            "median_seconds": statistics.median(seconds) if seconds else None,
            "median_steps": statistics.median(steps) if steps else None,
        }
        print(
            f"{name:>13}: {speed['steady_steps_per_s']:,.0f} steps/s; threshold reached {len(seconds)}/{len(runs)}, "
            f"median {results[name]['median_seconds']} s, {results[name]['median_steps']} steps",
            flush=True,
        )
    base = results["K=1"]
    lines = [
        f"# Parallel learners on {ENV_ID}",
        "",
        f"Packaged hyperparameters (16 envs x 8 steps per learner), preset improved-indep. Steady-state throughput over "
        f"{args.throughput_steps:,} env steps (seed {args.seeds[0]}, no evaluation, start-up excluded); "
        f"time to threshold: wall-clock until "
        f"the greedy policy's mean return over 10 evaluation episodes reaches {THRESHOLD:g}, evaluated every "
        f"{EVAL_EVERY:,} global steps (evaluation included), seeds {', '.join(map(str, args.seeds))}.",
        "",
        "| learners | env steps/s (steady) | ratio to K=1 | wall-clock of the budget, start-up included | reached | "
        "median seconds to threshold | median env steps to threshold |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        med_s = f"{r['median_seconds']:.1f}" if r["median_seconds"] is not None else "not reached"
        med_n = f"{r['median_steps']:,.0f}" if r["median_steps"] is not None else "not reached"
        lines.append(
            f"| {name} | {r['steps_per_s']:,.0f} | {r['steps_per_s'] / base['steps_per_s']:.2f} | "
            f"{r['wall_s_with_startup']:.1f} s | {r['reached']}/{len(r['runs'])} | {med_s} | {med_n} |"
        )
    lines += ["", "## How it was run", "", provenance_markdown(provenance())]
    record = {
        "provenance": provenance(),
        "env_id": ENV_ID,
        "threshold": THRESHOLD,
        "eval_every": EVAL_EVERY,
        "results": results,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scaling.json").write_text(json.dumps(record, indent=1))
    (args.out / "scaling.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
