"""Start-up of parallel learners: from building a model to its first updates, K = 1 and 2, per start method.

Each measurement runs in a fresh Python process, as a user's script does: it imports the package, then times
building ``NoisyA3C("NoisyMlpPolicy", CartPole-v1 x 16 envs, n_steps=8, worker_envs="split")`` and a
``learn()`` of two updates, twice in the same process (the first call is cold; the second is a later model of
the same script, which finds the learners' fork server running). Start methods of the learners:

- ``forkserver``: the package's (the model starts multiprocessing's fork server, which imports torch,
  ``torch._dynamo``, SB3 and the package; each learner forks from it);
- ``spawn``: each learner a spawned process that imports all of it itself, what the package did before
  (run by replacing the package's context with ``spawn`` in the measuring process).

    python -m benchmarks.learner_startup [--repeats 5]

Writes benchmarks/results/learner_startup.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

from benchmarks.core import results_dir, run_json_child
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown

RESULTS_DIR = results_dir()
METHODS = ("forkserver", "spawn")
LAYOUTS = (1, 2)
N_ENVS, N_STEPS = 16, 8


def _measure(n_workers: int, method: str) -> dict[str, list[float]]:
    """In this process: build and learn two updates, twice; seconds of each part."""
    import multiprocessing as mp

    from stable_baselines3.common.env_util import make_vec_env

    from sb3_noisy_a3c import NoisyA3C
    from sb3_noisy_a3c.parallel import averaged, launch

    if method == "spawn":
        averaged.learner_context = lambda: mp.get_context("spawn")
        launch.start_learner_server = lambda: None
    build, learn = [], []
    for _ in range(2):
        start = time.perf_counter()
        env = make_vec_env("CartPole-v1", n_envs=N_ENVS, seed=0)
        model = NoisyA3C("NoisyMlpPolicy", env, n_steps=N_STEPS, n_workers=n_workers, worker_envs="split", seed=0)
        built = time.perf_counter()
        model.learn(2 * N_ENVS * N_STEPS)
        build.append(built - start)
        learn.append(time.perf_counter() - built)
    return {"build_s": build, "learn_s": learn}


def _child(n_workers: int, method: str) -> dict[str, list[float]]:
    """:func:`_measure` in a fresh Python process, as a user's script starts."""
    args = ["-m", "benchmarks.learner_startup", "--child", str(n_workers), method]
    result: dict[str, list[float]] = run_json_child(args, what=f"start-up of {method} K={n_workers}")
    return result


def _table(record: dict[str, Any]) -> str:
    rows = record["results"]
    base = {
        call: statistics.median(r["build_s"][call] + r["learn_s"][call] for r in rows["forkserver K=1"]) for call in (0, 1)
    }
    lines = [
        "| start method | K | first model: build s | first learn() s | build + learn s | over K=1 s | "
        "second model: build + learn s | over K=1 s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method in METHODS:
        for k in LAYOUTS:
            runs = rows.get(f"{method} K={k}")
            if not runs:
                continue
            med = {key: [statistics.median(r[key][call] for r in runs) for call in (0, 1)] for key in ("build_s", "learn_s")}
            totals = [statistics.median(r["build_s"][c] + r["learn_s"][c] for r in runs) for c in (0, 1)]
            lines.append(
                f"| {method if k > 1 else '- (one process)'} | {k} | {med['build_s'][0]:.2f} | {med['learn_s'][0]:.2f} | "
                f"{totals[0]:.2f} | {totals[0] - base[0]:+.2f} | {totals[1]:.2f} | {totals[1] - base[1]:+.2f} |"
            )
    return "\n".join(lines)


def report(record: dict[str, Any]) -> str:
    """The Markdown report of a run's record."""
    info = record["provenance"]
    return (
        "# Start-up of parallel learners\n\n"
        f'NoisyA3C on CartPole-v1, {N_ENVS} envs x {N_STEPS} steps, `worker_envs="split"`: seconds to build the model and '
        "to `learn()` two updates, in a fresh Python process per measurement (the package already imported), "
        "the first model of the script and a second one in the same process; medians of "
        f"{record['repeats']} processes per row. K=1 runs in one process whatever the start method.\n\n"
        f"{_table(record)}\n\n## How it was run\n\n`{info['command']}`\n\n{provenance_markdown(info)}\n"
    )


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5, help="fresh processes per row (default 5)")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="folder for learner_startup.{json,md}")
    parser.add_argument("--child", nargs=2, metavar=("K", "METHOD"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:
        k, method = int(args.child[0]), args.child[1]
        print(json.dumps(_measure(k, method)), flush=True)
        return
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    record: dict[str, Any] = {"provenance": provenance(), "repeats": args.repeats, "results": {}}
    rows = [("forkserver", 1)] + [(method, 2) for method in METHODS]
    for _ in range(args.repeats):  # interleaved, so that a change in the machine's load hits every row
        for method, k in rows:
            record["results"].setdefault(f"{method} K={k}", []).append(_child(k, method))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "learner_startup.json").write_text(json.dumps(record, indent=2) + "\n")
    text = report(record)
    (args.out / "learner_startup.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
