"""Env steps until CartPole's reward threshold: NoisyA3C against SB3's A2C and PPO, the same seeds, in one run.

Two criteria, measured on the same runs:

- **training**: the mean of the last 100 training episodes reaches the env's registered threshold (the
  paper's "reward boundary" of Fig. 7(c)). On CartPole-v1 (threshold 475, episodes of at most 500 steps) it
  needs at least 100 x 475 = 47,500 env steps of near-perfect play after the policy is learned, whatever
  the algorithm;
- **greedy**: the greedy policy's mean return over 10 evaluation episodes (10 envs stepped together, seeded
  ``seed + 5000``) reaches the threshold, evaluated every ``--eval-every`` global env steps (as
  ``benchmarks/scaling.py`` measures it).

A run trains until both are reached or the budget is spent.

::

    python -m benchmarks.cartpole_steps                      # CartPole-v0, the training criterion, seeds 100-104
    python -m benchmarks.cartpole_steps --env CartPole-v1    # both criteria, seeds 100-104

CartPole-v0: NoisyA3C (``improved-indep``, packaged hyperparameters, tuned on seeds 0-15), SB3 A2C with its
defaults (8 envs) and SB3 PPO with rl-zoo's CartPole-v1 settings; no greedy evaluation unless
``--eval-every`` asks for it. CartPole-v1: NoisyA3C with the package's recommended preset and its packaged
block, with one learner (A2C's update) and with two (the suite's layout, the envs split between them),
against SB3 A2C and SB3 PPO with rl-zoo's CartPole-v1 blocks (read from the installed ``rl_zoo3``).

Writes benchmarks/results/cartpole_steps.{json,md,png} (CartPole-v0) or cartpole_v1_steps.{json,md,png}.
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
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env

from benchmarks.core import fmt, results_dir
from benchmarks.core.callbacks import GlobalStepEval
from benchmarks.core.markdown import how_it_was_run
from benchmarks.peers import build_peer
from sb3_noisy_a3c.common.callbacks import EpisodeRecorder
from sb3_noisy_a3c.common.envs import required_reward_threshold
from sb3_noisy_a3c.common.provenance import provenance
from sb3_noisy_a3c.experiments import build_model
from sb3_noisy_a3c.presets import RECOMMENDED_PRESET
from sb3_noisy_a3c.report import RunResult, plot_curves, steps_counting_budget

RESULTS_DIR = results_dir()
ENVS = ("CartPole-v0", "CartPole-v1")
#: Greedy evaluation interval per env unless ``--eval-every`` is given (0: none, CartPole-v0's paper criterion)
EVAL_EVERY = {"CartPole-v0": 0, "CartPole-v1": 4096}
CRITERIA = ("training", "greedy")


def _a2c_v0(seed: int) -> BaseAlgorithm:
    return A2C("MlpPolicy", make_vec_env("CartPole-v0", n_envs=8, seed=seed), seed=seed)


def _ppo_v0(seed: int) -> BaseAlgorithm:
    # rl-baselines3-zoo hyperparams/ppo.yml, CartPole-v1 block, on CartPole-v0
    return PPO(
        "MlpPolicy",
        make_vec_env("CartPole-v0", n_envs=8, seed=seed),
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


def _noisy_a3c(env_id: str, preset: str, n_workers: int = 1) -> Callable[[int], BaseAlgorithm]:
    def make(seed: int) -> BaseAlgorithm:
        model, _ = build_model(env_id, preset, seed, overrides={"n_workers": n_workers} if n_workers > 1 else None)
        return model

    return make


def _peer(env_id: str, peer: str) -> Callable[[int], BaseAlgorithm]:
    def make(seed: int) -> BaseAlgorithm:
        return build_peer(env_id, peer, seed)[0]

    return make


#: The algorithms of each env's comparison; the first SB3 A2C one is the ratios' base
ALGORITHMS: dict[str, dict[str, Callable[[int], BaseAlgorithm]]] = {
    "CartPole-v0": {
        "NoisyA3C (improved-indep)": _noisy_a3c("CartPole-v0", "improved-indep"),
        "SB3 A2C (defaults, 8 envs)": _a2c_v0,
        "SB3 PPO (rl-zoo CartPole)": _ppo_v0,
    },
    "CartPole-v1": {
        f"NoisyA3C ({RECOMMENDED_PRESET}, 1 learner)": _noisy_a3c("CartPole-v1", RECOMMENDED_PRESET),
        f"NoisyA3C ({RECOMMENDED_PRESET}, 2 learners)": _noisy_a3c("CartPole-v1", RECOMMENDED_PRESET, n_workers=2),
        "SB3 A2C (rl-zoo CartPole-v1)": _peer("CartPole-v1", "sb3-a2c"),
        "SB3 PPO (rl-zoo CartPole-v1)": _peer("CartPole-v1", "sb3-ppo"),
    },
}


class _UntilBoth(BaseCallback):
    """Notes when the greedy evaluation first reaches the threshold; stops once both criteria are met."""

    def __init__(self, recorder: EpisodeRecorder, evaluation: GlobalStepEval | None, threshold: float) -> None:
        super().__init__()
        self.recorder = recorder
        self.evaluation = evaluation
        self.threshold = threshold
        self.greedy_at: int | None = None
        self.greedy_time: float | None = None
        self._start = time.perf_counter()

    def _on_step(self) -> bool:
        if self.evaluation is not None and self.greedy_at is None and self.evaluation.best_mean_reward >= self.threshold:
            self.greedy_at = self.num_timesteps
            self.greedy_time = time.perf_counter() - self._start
        greedy_done = self.evaluation is None or self.greedy_at is not None
        return not (self.recorder.solved_at is not None and greedy_done)


def train_once(
    name: str, make: Callable[[int], BaseAlgorithm], env_id: str, seed: int, max_steps: int, eval_every: int, threshold: float
) -> tuple[dict[str, Any], RunResult]:
    """
    One run: train until both criteria are met or the budget is spent.

    :param name: The algorithm's name (for the curves and the progress line)
    :param make: Builds its model from the seed
    :param env_id: The task
    :param seed: Seed of the envs and the model
    :param max_steps: Env steps at most
    :param eval_every: Global env steps between greedy evaluations (0: the training criterion only)
    :param threshold: The reward threshold
    :return: The run's row (steps and seconds to each criterion, where it stopped) and its training curve
    """
    model = make(seed)
    recorder = EpisodeRecorder(threshold, window=100, stop=False)
    evaluation = (
        GlobalStepEval(eval_every, make_vec_env(env_id, n_envs=10, seed=seed + 5000), n_eval_episodes=10, verbose=0)
        if eval_every > 0
        else None
    )
    until = _UntilBoth(recorder, evaluation, threshold)
    start = time.perf_counter()
    model.learn(max_steps, callback=CallbackList([c for c in (recorder, evaluation, until) if c is not None]))
    wall = time.perf_counter() - start
    row = {
        "seed": seed,
        "steps": recorder.solved_at,
        "seconds": recorder.solved_time,
        "greedy_steps": until.greedy_at,
        "greedy_seconds": until.greedy_time,
        "timesteps": model.num_timesteps,  # where the run stopped
        "wall_s": wall,
    }
    curve = RunResult(
        name,
        env_id,
        seed,
        model.num_timesteps,
        wall,
        threshold,
        recorder.solved_at,
        recorder.solved_time,
        float("nan"),
        float("nan"),
        recorder.episodes,
    )
    greedy = f", greedy {until.greedy_at or 'not reached'}" if evaluation is not None else ""
    print(f"{name:>40} seed {seed}: training {recorder.solved_at or 'not reached'}{greedy} ({wall:.1f} s)", flush=True)
    return row, curve


def summarise(results: dict[str, list[dict[str, Any]]], criteria: tuple[str, ...], max_steps: int) -> dict[str, Any]:
    """
    Per algorithm and criterion: the median steps (a run that never reached it counts as the budget), their
    range, how many reached it, the median seconds and the ratio of the median steps to SB3 A2C's.

    :param results: Per algorithm, its runs' rows (:func:`train_once`)
    :param criteria: ``("training",)`` or ``("training", "greedy")``
    :param max_steps: The budget of a run
    """
    summary: dict[str, dict[str, Any]] = {}
    for name, runs in results.items():
        summary[name] = {}
        for criterion in criteria:
            key = "steps" if criterion == "training" else "greedy_steps"
            seconds_key = "seconds" if criterion == "training" else "greedy_seconds"
            summary[name][criterion] = {
                **steps_counting_budget([r[key] for r in runs], max_steps),
                "median_seconds": statistics.median([r[seconds_key] or r["wall_s"] for r in runs]),
            }
    base_name = next(n for n in summary if n.startswith("SB3 A2C"))
    for s in summary.values():
        for criterion in criteria:
            s[criterion]["ratio_to_a2c"] = s[criterion]["median_steps"] / summary[base_name][criterion]["median_steps"]
    return summary


def markdown(record: dict[str, Any]) -> list[str]:
    """The report's lines, from a run's record alone (as :func:`run` writes it to the JSON)."""
    threshold, eval_every, max_steps = record["threshold"], record["eval_every"], record["max_steps"]
    env_id, summary, seeds = record["env_id"], record["summary"], record["seeds"]
    criteria = CRITERIA if eval_every > 0 else CRITERIA[:1]
    base_name = next(n for n in summary if n.startswith("SB3 A2C"))
    lines = [f"# Env steps to the reward threshold ({threshold:g}), {env_id}", ""]
    described = {
        "training": f"the mean of the last 100 training episodes reaches {threshold:g}",
        "greedy": (
            f"the greedy policy's mean return over 10 evaluation episodes reaches {threshold:g} (evaluated every "
            f"{eval_every:,} global env steps)"
        ),
    }
    for criterion in criteria:
        lines += [
            f"## {criterion.capitalize()} criterion: {described[criterion]}",
            "",
            f"| algorithm | median steps | range | reached | ratio to {base_name} | median seconds |",
            "|---|---|---|---|---|---|",
        ]
        for name, s in summary.items():
            c = s[criterion]
            lines.append(
                f"| {name} | {c['median_steps']:,.0f} | {c['min_steps']:,.0f} to {c['max_steps']:,.0f} | "
                f"{c['reached']}/{c['runs']} | {c['ratio_to_a2c']:.2f} | {c['median_seconds']:.1f} |"
            )
        lines.append("")
    lines += [f"Runs that never reached a threshold count as {max_steps:,} steps (the budget)."]
    if eval_every > 0:
        lines += [
            "Seconds include the greedy evaluations run until then; a run trains until both criteria are met. "
            f"On {env_id} the training criterion needs at least 100 x {threshold:g} env steps after the policy is "
            "learned, whatever the algorithm."
        ]
    lines += ["", "Per seed (training / greedy steps; - not reached):", ""]
    lines += ["| algorithm | " + " | ".join(f"seed {s}" for s in seeds) + " |", "|---|" + "---|" * len(seeds)]
    for name, runs in record["runs"].items():
        cells = [" / ".join(fmt(r[k], ",") for k in ("steps", "greedy_steps")[: len(criteria)]) for r in runs]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", how_it_was_run(record["provenance"])]
    return lines


def run(env_id: str, seeds: list[int], max_steps: int, eval_every: int, out_dir: Path) -> dict[str, Any]:
    """
    Train every algorithm of ``env_id``'s comparison on every seed; write the JSON, the table and the curves.

    :param env_id: One of :data:`ENVS`
    :param seeds: Seeds of the envs and the models
    :param max_steps: Env steps at most per run
    :param eval_every: Global env steps between greedy evaluations (0: the training criterion only)
    :param out_dir: Results folder
    """
    origin = provenance()  # of the code as it starts, whatever is edited while it runs
    threshold = required_reward_threshold(env_id)
    criteria = CRITERIA if eval_every > 0 else CRITERIA[:1]
    results: dict[str, list[dict[str, Any]]] = {}
    curves: list[RunResult] = []
    for name, make in ALGORITHMS[env_id].items():
        results[name] = []
        for seed in seeds:
            row, curve = train_once(name, make, env_id, seed, max_steps, eval_every, threshold)
            results[name].append(row)
            curves.append(curve)
    record: dict[str, Any] = {
        "provenance": origin,
        "env_id": env_id,
        "threshold": threshold,
        "window": 100,
        "eval_every": eval_every,
        "max_steps": max_steps,
        "seeds": seeds,
        "summary": summarise(results, criteria, max_steps),
        "runs": results,
    }
    stem = "cartpole_steps" if env_id == "CartPole-v0" else "cartpole_v1_steps"
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{stem}.json").write_text(json.dumps(record, indent=1))
    lines = markdown(record)
    (out_dir / f"{stem}.md").write_text("\n".join(lines) + "\n")
    plot_curves(curves, out_dir / f"{stem}.png", f"{env_id}: training return until the thresholds are reached")
    print("\n".join(lines))
    return record


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", choices=ENVS, default="CartPole-v0", help="the task (default CartPole-v0)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102, 103, 104])
    parser.add_argument("--max-steps", type=int, default=200_000, help="env steps at most per run")
    parser.add_argument(
        "--eval-every",
        type=int,
        default=None,
        help="global env steps between greedy evaluations, 0 for none (default: CartPole-v0 0, CartPole-v1 4096)",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1: the tiny MLPs run fastest)")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR)
    args = parser.parse_args(argv)
    eval_every = EVAL_EVERY[args.env] if args.eval_every is None else args.eval_every
    if eval_every < 0:
        parser.error(f"--eval-every must be >= 0 (0: no greedy evaluation), got {eval_every}")
    if args.max_steps < 1:
        parser.error(f"--max-steps must be >= 1, got {args.max_steps}")
    th.set_num_threads(args.threads)
    warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")
    run(args.env, args.seeds, args.max_steps, eval_every, args.out)


if __name__ == "__main__":
    main()
