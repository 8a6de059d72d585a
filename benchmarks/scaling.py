"""Parallel learners: env steps/s, and env steps and wall-clock to the reward threshold, K = 1 and 2.

Each task runs with its packaged YAML block and a preset (``--preset``: any named variant, the package's
recommended ``noisy-gae-async`` by default; each report names its preset; each layout sets the update), once
per learner layout, in one run:

    python -m benchmarks.scaling                                   # CartPole-v1, seeds 100-104
    python -m benchmarks.scaling --tasks CartPole-v1 LunarLander-v3 --threshold LunarLander-v3=0

Layouts (one change a row from K=1):

- ``K=1``: one learner on the block's ``n_envs`` envs;
- ``K=2 averaged, split``: two learners, each on half of those envs, averaging their gradients (the
  package's default, ``worker_envs="split"``): an update sees the same batch as K=1's;
- ``K=2 averaged, copy``: two learners, each on a copy of all the envs (the paper's layout: the global
  batch doubles, the hyperparameters stay those of one learner);
- ``K=2 averaged, copy, n_steps/2``: copies, each learner running half the block's ``n_steps``;
- ``K=2 averaged, copy, lr linear`` / ``lr sqrt``: copies with the learning rate following the doubled
  global batch (``lr_scaling``: the linear and the square-root rules);
- ``K=2 async, split`` / ``K=2 async, copy``: the same with Hogwild updates (the original A3C).

Measured:

- throughput: global env steps per second of wall-clock over a fixed budget, no evaluation, start-up excluded;
- time to threshold: wall-clock (start-up and evaluation included) and global env steps until the
  greedy policy's mean return over 10 evaluation episodes (10 envs stepped together) reaches the
  threshold (the env's registered one unless ``--threshold`` says otherwise), evaluated every
  ``--eval-every`` global steps; also the start-up (building the model and starting the learner
  processes, until the first env step) and the seconds after it. Every such run starts cold, as a
  script's first ``learn()`` does: the learners' fork server (which the package starts with the model
  and keeps for the process's later models) is stopped before it.

Writes benchmarks/results/scaling.{json,md} (the JSON after every layout); ``--resume`` keeps the layouts an
interrupted run of the same settings finished and runs the rest; ``--report`` rewrites the tables from the
JSON, training nothing.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.env_util import make_vec_env

from benchmarks.core import fmt, results_dir
from benchmarks.core.callbacks import GlobalStepEval
from sb3_noisy_a3c.common.envs import required_reward_threshold
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.experiments import build_model
from sb3_noisy_a3c.presets import ALL_PRESETS, RECOMMENDED_PRESET

RESULTS_DIR = results_dir()
PRESET = RECOMMENDED_PRESET
#: A median of a layout none of whose seeds reached the threshold
NOT_REACHED = "not reached"
#: What a resumed run must share with the one it continues
RESUME_SETTINGS: tuple[str, ...] = ("preset", "seeds", "budget", "eval_every", "throughput_steps")
CONFIGS: dict[str, dict[str, Any]] = {
    "K=1": {"n_workers": 1},
    "K=2 averaged, split": {"n_workers": 2, "update": "averaged", "worker_envs": "split"},
    "K=2 averaged, copy": {"n_workers": 2, "update": "averaged", "worker_envs": "copy"},
    # copies, each learner running 1/K of the rollout's steps: the global batch of K=1 again, in fewer
    # vectorised steps per learner, with a shorter n-step horizon (n_steps // 2)
    "K=2 averaged, copy, n_steps/2": {"n_workers": 2, "update": "averaged", "worker_envs": "copy", "n_steps": 0.5},
    # copies with the learning rate following the global batch (lr_scaling: x2 linear, x1.41 square root)
    "K=2 averaged, copy, lr linear": {"n_workers": 2, "update": "averaged", "worker_envs": "copy", "lr_scaling": "linear"},
    "K=2 averaged, copy, lr sqrt": {"n_workers": 2, "update": "averaged", "worker_envs": "copy", "lr_scaling": "sqrt"},
    "K=2 async, split": {"n_workers": 2, "update": "async", "worker_envs": "split"},
    "K=2 async, copy": {"n_workers": 2, "update": "async", "worker_envs": "copy"},
}
#: What each layout changes from the row above it
CHANGES: dict[str, str] = {
    "K=1": "one learner (with one learner, A3C is A2C)",
    "K=2 averaged, split": "two learners averaging gradients, each on half of the envs",
    "K=2 averaged, copy": "each learner on a copy of all the envs (global batch x2)",
    "K=2 averaged, copy, n_steps/2": "copies, each learner running half the block's n_steps (global batch of K=1)",
    "K=2 averaged, copy, lr linear": "copies, the learning rate x2 for the batch x2 (`lr_scaling='linear'`)",
    "K=2 averaged, copy, lr sqrt": "copies, the learning rate x1.41 for the batch x2 (`lr_scaling='sqrt'`)",
    "K=2 async, split": "Hogwild updates instead of averaged ones, each learner on half of the envs",
    "K=2 async, copy": "each Hogwild learner on a copy of all the envs",
}


def _model(task: str, config: dict[str, Any], seed: int, preset: str = PRESET) -> Any:
    config = dict(config)
    if isinstance(config.get("n_steps"), float):  # a fraction of the block's n_steps
        block, _ = build_model(task, preset, seed)
        config["n_steps"] = max(1, round(block.n_steps * config["n_steps"]))
    model, _ = build_model(task, preset, seed, overrides=config)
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


def throughput(task: str, config: dict[str, Any], seed: int, steps: int, preset: str = PRESET) -> dict[str, float]:
    """Global env steps per second once the learners run (no evaluation)."""
    model = _model(task, config, seed, preset)
    clock = _Clock()
    start = time.perf_counter()
    model.learn(steps, callback=clock)
    wall = time.perf_counter() - start
    (t0, n0), (t1, n1) = clock.marks
    return {"steady_steps_per_s": (n1 - n0) / (t1 - t0), "wall_s": wall, "steps": model.num_timesteps}


def stop_learner_server() -> None:
    """Stop multiprocessing's fork server, from which the learners fork, if it runs (the next model starts it)."""
    from multiprocessing import forkserver

    stop = getattr(forkserver._forkserver, "_stop", None)  # what CPython's own tests stop it with
    if callable(stop):
        stop()


def time_to_threshold(
    task: str, config: dict[str, Any], seed: int, budget: int, threshold: float, every: int, preset: str = PRESET
) -> dict[str, Any]:
    """Wall-clock and global env steps until the greedy policy's evaluation reaches ``threshold``."""
    stop_learner_server()  # a cold start: this run's model starts the server and waits for its imports
    start = time.perf_counter()  # building the model and starting the learners count
    model = _model(task, config, seed, preset)
    evaluation = GlobalStepEval(
        every,
        make_vec_env(task, n_envs=10, seed=seed + 5000),
        callback_on_new_best=StopTrainingOnRewardThreshold(threshold),
        n_eval_episodes=10,
        verbose=0,
    )
    model.learn(budget, callback=evaluation)
    wall = time.perf_counter() - start
    reached = evaluation.best_mean_reward >= threshold
    startup = (evaluation.first_step or start) - start
    return {
        "seed": seed,
        "reached": reached,
        "seconds": wall if reached else None,
        # building the model and starting the learner processes, until the first env step
        "startup_s": startup,
        "seconds_after_startup": wall - startup if reached else None,
        "steps": model.num_timesteps if reached else None,
        "best_eval": float(evaluation.best_mean_reward),
        "wall_s": wall,
    }


def _ratio(row: dict[str, Any], base: dict[str, Any], key: str) -> str:
    if row[key] is None or base[key] is None:
        return "-"
    return f"{row[key] / base[key]:.2f}"


def _layout_row(name: str, r: dict[str, Any], base: dict[str, Any]) -> str:
    """A layout's row of a task's table; ``base`` is K=1's result."""
    # runs measured before the start-up was recorded have no start-up columns
    startup = fmt(r.get("median_startup_s"), ".1f")
    timed = "median_startup_s" in r and "median_startup_s" in base
    after = fmt(r["median_seconds_after_startup"], ".1f", NOT_REACHED) if timed else "-"
    after_ratio = _ratio(r, base, "median_seconds_after_startup") if timed else "-"
    steps, seconds = fmt(r["median_steps"], ",.0f", NOT_REACHED), fmt(r["median_seconds"], ".1f", NOT_REACHED)
    return (
        f"| {name} | {CHANGES[name]} | {r['steps_per_s']:,.0f} | {r['steps_per_s'] / base['steps_per_s']:.2f} | "
        f"{r['reached']}/{len(r['runs'])} | {steps} | {_ratio(r, base, 'median_steps')} | "
        f"{seconds} | {_ratio(r, base, 'median_seconds')} | {startup} | "
        f"{after} | {after_ratio} |"
    )


def report(record: dict[str, Any]) -> str:
    """The Markdown tables of a run (``record`` as written to scaling.json)."""
    lines = ["# Parallel learners: throughput and time to threshold", ""]
    lines += [
        f"Preset `{record['preset']}` with each task's packaged YAML block. Throughput: global env steps per "
        f"second over {record['throughput_steps']:,} steps (seed {record['seeds'][0]}, no evaluation, start-up "
        "excluded). Time to threshold: wall-clock from building the model (start-up and evaluation included) "
        "and global env steps until the greedy policy's mean return over 10 evaluation episodes reaches "
        f"the threshold, evaluated every {record['eval_every']:,} global steps; medians over the seeds that "
        f"reached it, seeds {', '.join(map(str, record['seeds']))}, at most {record['budget']:,} steps a run.",
        "",
    ]
    for task, entry in record["tasks"].items():
        results = entry["results"]
        base = results["K=1"]
        lines += [
            f"## {task} (threshold {entry['threshold']:g}; {entry['n_envs']} envs x {entry['n_steps']} steps in all)",
            "",
            "| layout | what it changes | env steps/s | ratio to K=1 | reached | median env steps to threshold | "
            "ratio to K=1 | median seconds to threshold | ratio to K=1 | median start-up s | "
            "median seconds after start-up | ratio to K=1 |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        lines += [_layout_row(name, r, base) for name, r in results.items()]
        lines += ["", "Per seed (env steps / seconds to threshold, or the best evaluation when not reached):", ""]
        lines += ["| layout | " + " | ".join(f"seed {s}" for s in record["seeds"]) + " |"]
        lines += ["|---|" + "---|" * len(record["seeds"])]
        for name, r in results.items():
            cells = [
                f"{run['steps']:,} / {run['seconds']:.1f} s" if run["reached"] else f"best {run['best_eval']:.1f}"
                for run in r["runs"]
            ]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## How it was run", "", f"`{record['command']}`", "", provenance_markdown(record["provenance"])]
    # layouts kept from an interrupted run (--resume) were measured by an earlier run: say which
    earlier = [
        f"- {task}, {name}: commit `{r['provenance']['commit']}`, {r['provenance']['date']}, {r['provenance'].get('cpu', '?')}"
        for task, entry in record["tasks"].items()
        for name, r in entry["results"].items()
        if "provenance" in r and r["provenance"]["date"] != record["provenance"]["date"]
    ]
    if earlier:
        lines += ["", "Measured by an earlier run of the same command (`--resume`):", "", *earlier]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The command line (see the module's docstring)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=["CartPole-v1"], help="env ids with a packaged YAML block")
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102, 103, 104])
    parser.add_argument("--layouts", nargs="+", default=list(CONFIGS), choices=list(CONFIGS), metavar="LAYOUT")
    parser.add_argument(
        "--preset",
        default=PRESET,
        choices=sorted(ALL_PRESETS),
        help="the variant (default: the package's recommended one; its update is each layout's: with one learner, A2C's)",
    )
    parser.add_argument("--throughput-steps", type=int, default=100_000)
    parser.add_argument("--budget", type=int, default=300_000, help="max global env steps per threshold run")
    parser.add_argument("--eval-every", type=int, default=8192, help="global env steps between evaluations")
    parser.add_argument(
        "--threshold", nargs="+", default=[], metavar="TASK=VALUE", help="replace a task's registered reward threshold"
    )
    parser.add_argument("--out", type=Path, default=RESULTS_DIR)
    parser.add_argument("--report", action="store_true", help="rewrite scaling.md from scaling.json; train nothing")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="keep what an interrupted run with the same settings finished (OUT/scaling.json, saved after every layout)",
    )
    return parser


def parse_thresholds(items: list[str], tasks: list[str]) -> dict[str, float]:
    """
    ``--threshold TASK=VALUE ...`` as a mapping.

    :param items: The option's items
    :param tasks: ``--tasks``: every TASK must be one of them
    :raise ValueError: An item that is not ``TASK=VALUE`` with a number and one of ``tasks``
    """
    thresholds: dict[str, float] = {}
    for item in items:
        task, sep, value = item.partition("=")
        try:
            thresholds[task] = float(value)
        except ValueError:
            sep = ""
        if not sep or task not in tasks:
            raise ValueError(f"--threshold takes TASK=VALUE with TASK one of --tasks ({', '.join(tasks)}), got {item!r}")
    return thresholds


def measure_layout(
    task: str, name: str, seeds: list[int], args: argparse.Namespace, threshold: float, origin: dict[str, Any]
) -> dict[str, Any]:
    """
    One layout on one task: its throughput on the first seed, then its time to threshold on every seed.

    :param task: The env id
    :param name: The layout (a key of :data:`CONFIGS`)
    :param seeds: The seeds of the threshold runs
    :param args: The command line's ``preset``, ``throughput_steps``, ``budget`` and ``eval_every``
    :param threshold: The task's reward threshold
    :param origin: The run's provenance, kept with the result
    """
    config = CONFIGS[name]
    speed = throughput(task, config, seeds[0], args.throughput_steps, args.preset)
    runs = [time_to_threshold(task, config, seed, args.budget, threshold, args.eval_every, args.preset) for seed in seeds]
    seconds = [r["seconds"] for r in runs if r["reached"]]
    steps = [r["steps"] for r in runs if r["reached"]]
    result = {
        "config": config,
        "steps_per_s": speed["steady_steps_per_s"],
        "wall_s_with_startup": speed["wall_s"],
        "runs": runs,
        "reached": len(seconds),
        "median_seconds": statistics.median(seconds) if seconds else None,
        "median_steps": statistics.median(steps) if steps else None,
        "median_startup_s": statistics.median(r["startup_s"] for r in runs),
        "median_seconds_after_startup": (
            statistics.median(r["seconds_after_startup"] for r in runs if r["reached"]) if seconds else None
        ),
        "provenance": origin,
    }
    print(
        f"{task} {name:>20}: {speed['steady_steps_per_s']:,.0f} steps/s; reached {len(seconds)}/{len(runs)}, "
        f"median {result['median_seconds']} s, {result['median_steps']} steps",
        flush=True,
    )
    return result


def main(argv: list[str] | None = None) -> None:
    parser = build_parser()
    args = parser.parse_args(argv)
    if "K=1" not in args.layouts:
        parser.error("--layouts must include K=1 (every ratio is to it)")
    args.layouts = ["K=1", *(name for name in args.layouts if name != "K=1")]  # measured first: the base of the ratios
    try:
        thresholds = parse_thresholds(args.threshold, args.tasks)
    except ValueError as err:
        parser.error(str(err))
    if args.report:
        stored: dict[str, Any] = json.loads((args.out / "scaling.json").read_text())
        (args.out / "scaling.md").write_text(report(stored))
        print(report(stored))
        return
    warnings.filterwarnings("ignore", message=".*is out of date.*")

    record: dict[str, Any] = {
        "provenance": provenance(),
        "command": "python -m benchmarks.scaling " + " ".join(argv if argv is not None else sys.argv[1:]),
        "preset": args.preset,
        "seeds": args.seeds,
        "budget": args.budget,
        "eval_every": args.eval_every,
        "throughput_steps": args.throughput_steps,
        "tasks": {},
    }
    path = args.out / "scaling.json"
    finished: dict[str, Any] = {}
    if args.resume and path.exists():
        stored = json.loads(path.read_text())
        other = {key: stored.get(key) for key in RESUME_SETTINGS if stored.get(key) != record[key]}
        if other:
            parser.error(f"--resume: {path} was run with other settings ({other}); run without --resume or into another --out")
        finished = stored["tasks"]
    for task in args.tasks:
        threshold = thresholds.get(task, required_reward_threshold(task))
        probe = _model(task, {"n_workers": 1}, args.seeds[0], args.preset)
        entry: dict[str, Any] = {"threshold": threshold, "n_envs": probe.n_envs, "n_steps": probe.n_steps, "results": {}}
        record["tasks"][task] = entry
        done = finished.get(task, {})
        for name in args.layouts:
            if done.get("threshold") == threshold and name in done.get("results", {}):
                entry["results"][name] = done["results"][name]
                print(f"{task} {name:>20}: kept from {path}", flush=True)
                continue
            entry["results"][name] = measure_layout(task, name, args.seeds, args, threshold, record["provenance"])
            args.out.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(record, indent=1))  # each finished layout is kept (--resume)
    (args.out / "scaling.md").write_text(report(record))
    print(report(record))


if __name__ == "__main__":
    main()
