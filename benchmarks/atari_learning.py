"""One Atari learning run of NoisyA3C, with its learning curve and the mean score of the last 100 games.

Trains a preset (default: the improved NoisyA3C, ``improved-indep``) with the packaged ``atari``
hyperparameters on the C++ vector env, and records every finished game's true (unclipped) score::

    python -m benchmarks.atari_learning --env BreakoutNoFrameskip-v4 --timesteps 2000000 --seed 0

Partial results and a checkpoint of the model are written every ``--save-every`` steps: a run cut short
keeps its curve, and ``--resume`` continues it from the latest checkpoint. Writes
``benchmarks/results/atari_<game>_<preset>_s<seed>.{json,md,png}``; the games go to the SB3 Monitor CSV
``atari_<game>_<preset>_s<seed>/monitor.csv`` (true scores, with an ``env_steps`` column; read it with
``stable_baselines3.common.results_plotter.load_results``) and the checkpoints to ``.../checkpoints/``.
Runs made before kept their games in ``atari_<game>_<preset>_s<seed>.csv``. The reference points on the
plot are SB3 A2C with rl-zoo's Atari hyperparameters (16 envs, seed 0), measured on this project's
machine kind (see ``docs/benchmarks.md``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.common.callbacks import MonitorWriter, latest_checkpoint
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.experiments import build_model

RESULTS_DIR = Path(__file__).resolve().parent / "results"
#: SB3 A2C, rl-zoo Atari hyperparameters, seed 0, mean of the last 100 games (measured here)
REFERENCE: dict[str, dict[int, float]] = {"BreakoutNoFrameskip-v4": {100_000: 1.38, 1_000_000: 2.25, 2_000_000: 2.95}}
RANDOM_PLAY: dict[str, float] = {"BreakoutNoFrameskip-v4": 1.4, "PongNoFrameskip-v4": -20.7}


class _Saver(BaseCallback):
    """Write the results so far every ``every`` env steps."""

    def __init__(self, every: int, save: Any, start: int = 0) -> None:
        super().__init__()
        self.every, self.save, self.next = every, save, (start // every + 1) * every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.every
            self.save(self.num_timesteps)
        return True


def last_mean(episodes: list[tuple[int, float, float, int]], upto: int | None = None, n: int = 100) -> float | None:
    """Mean score of the last ``n`` games finished by ``upto`` env steps (all games when None)."""
    scores = [e[2] for e in episodes if upto is None or e[0] <= upto]
    return float(np.mean(scores[-n:])) if scores else None


def read_games(run: Path) -> list[tuple[int, float, float, int]]:
    """
    The games of a run from its Monitor CSV (:class:`~sb3_noisy_a3c.common.callbacks.MonitorWriter`'s):
    (env steps at the game's end, seconds, true score, length in frames), in the order they finished.

    :param run: The run's folder
    """
    path = run / "monitor.csv"
    if not path.exists():
        return []
    # the file's own order (load_results sorts by time, which two games ending in one step may share)
    df = pandas.read_csv(path, comment="#")
    return [
        (int(steps), float(t), float(score), int(length))
        for steps, t, score, length in zip(df["env_steps"], df["t"], df["r"], df["l"], strict=True)
    ]


def write(
    out: Path,
    env_id: str,
    preset: str,
    seed: int,
    budget: int,
    steps: int,
    wall: float,
    info: dict[str, Any],
    first_step: int = 0,
) -> None:
    episodes = read_games(out)
    checkpoints = {n: last_mean(episodes, n) for n in sorted({*REFERENCE.get(env_id, {}), steps}) if n <= steps}
    summary: dict[str, Any] = {
        "env_id": env_id,
        "preset": preset,
        "seed": seed,
        "budget": budget,
        "steps": steps,
        "wall_s": wall,
        "steps_per_s": (steps - first_step) / wall if wall > 0 else None,
        "games": len(episodes),
        "mean_last_100": last_mean(episodes),
        "mean_last_100_at": checkpoints,
        "reference_sb3_a2c": REFERENCE.get(env_id),
        "provenance": info,
    }
    out.with_suffix(".json").write_text(json.dumps(summary, indent=2))
    lines = [
        f"# {preset} on {env_id}, seed {seed}: {steps:,} of {budget:,} agent steps",
        "",
        f"Mean score of the last 100 games: **{summary['mean_last_100']}** ({len(episodes)} games, "
        f"{wall / 3600:.2f} h, {summary['steps_per_s'] or 0:.0f} agent steps/s).",
        "",
        "| agent steps | NoisyA3C, mean of last 100 games | SB3 A2C reference (seed 0) |",
        "|---|---|---|",
    ]
    for n, value in checkpoints.items():
        ref = REFERENCE.get(env_id, {}).get(n)
        lines.append(f"| {n:,} | {'-' if value is None else f'{value:.2f}'} | {'-' if ref is None else ref} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n\n## How it was run\n\n" + provenance_markdown(info))
    plot(out.with_suffix(".png"), env_id, preset, seed, episodes)


def plot(path: Path, env_id: str, preset: str, seed: int, episodes: list[tuple[int, float, float, int]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    if episodes:
        x = np.array([e[0] for e in episodes], dtype=float)
        r = np.array([e[2] for e in episodes], dtype=float)
        mean100 = np.array([r[max(0, i - 99) : i + 1].mean() for i in range(len(r))])
        ax.plot(x, r, ".", ms=2, alpha=0.25, color="tab:blue", label="game score")
        ax.plot(x, mean100, color="tab:blue", label=f"NoisyA3C ({preset}), mean of last 100")
    ref = REFERENCE.get(env_id)
    if ref:
        ax.plot(list(ref), list(ref.values()), "s--", color="tab:orange", label="SB3 A2C (rl-zoo), seed 0")
    if env_id in RANDOM_PLAY:
        ax.axhline(RANDOM_PLAY[env_id], color="grey", lw=0.8, ls=":", label="random play")
    ax.set_xlabel("agent steps (4 frames each)")
    ax.set_ylabel("game score (unclipped)")
    ax.set_title(f"{env_id}, seed {seed}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="BreakoutNoFrameskip-v4")
    parser.add_argument("--preset", default="improved-indep")
    parser.add_argument("--timesteps", type=int, default=2_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save-every", type=int, default=100_000)
    parser.add_argument("--out", type=Path, default=None, help="output path without suffix (also the run's folder)")
    parser.add_argument(
        "--resume", action="store_true", help="continue from the latest checkpoint in OUT/checkpoints up to --timesteps"
    )
    parser.add_argument("--n-envs", type=int, default=None, help="games per learner (default: the YAML's)")
    args = parser.parse_args(argv)
    game = args.env.split("/")[-1].split("NoFrameskip")[0].split("-")[0].lower()
    out = args.out or RESULTS_DIR / f"atari_{game}_{args.preset}_s{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    latest = latest_checkpoint(out / "checkpoints", "model") if args.resume else None
    model, _ = build_model(args.env, args.preset, args.seed, n_envs=args.n_envs)
    if latest is not None:  # the games start anew from the seed; the model goes on where it was saved
        model = NoisyA3C.load(latest, env=model.get_env(), device=model.device)
        print(f"continuing from {latest} ({model.num_timesteps:,} steps)", flush=True)
    first_step = int(model.num_timesteps)
    info = provenance()  # of the code as it starts: later edits of the checkout do not change this run
    start = time.perf_counter()

    def save(steps: int) -> None:
        wall = time.perf_counter() - start
        write(out, args.env, args.preset, args.seed, args.timesteps, steps, wall, info, first_step)

    callbacks = [
        MonitorWriter(out / "monitor.csv", override_existing=latest is None),
        CheckpointCallback(max(1, args.save_every // model.n_envs), str(out / "checkpoints"), name_prefix="model"),
        _Saver(args.save_every, save, first_step),
    ]
    model.learn(args.timesteps - first_step, callback=callbacks, reset_num_timesteps=latest is None)
    save(model.num_timesteps)
    print(out.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
