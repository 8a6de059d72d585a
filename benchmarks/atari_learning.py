"""Atari learning runs: the package's algorithms and SB3's on the same games and budget, curves and a table over seeds.

Candidates: a NoisyA3C preset (default: the recommended one) on the package's C++ vector env and ``atari`` block;
``noisy-ppo``, NoisyPPO with its packaged ``atari`` block (rl-zoo's PPO settings, noisy heads) on the same env;
the peers ``sb3-a2c`` and ``sb3-ppo``, SB3's A2C and PPO with rl-zoo's ``atari`` blocks (read from the installed
``rl_zoo3``) on SB3's own pipeline (``make_atari_env`` + ``VecFrameStack(4)``).

Three commands::

    # one run of one candidate
    python -m benchmarks.atari_learning run --env PongNoFrameskip-v4 --candidate noisy-ppo --seed 0 --stop-at 18
    # a queue of runs, each in its own process, each resumed from its latest checkpoint, finished ones skipped
    python -m benchmarks.atari_learning campaign --envs PongNoFrameskip-v4 BreakoutNoFrameskip-v4 \\
        --candidates noisy-gae-async sb3-a2c --seeds 0 1 2
    # the table and the curves of every run on disk
    python -m benchmarks.atari_learning report
    # before the machine goes: the newest checkpoint of every unfinished run into benchmarks/checkpoints/atari/
    # (not tracked by git: copy that folder to the next machine)
    python -m benchmarks.atari_learning carry

Every finished game's true (unclipped, whole-game) score goes to an SB3 Monitor CSV,
``benchmarks/results/atari/<game>_<candidate>_s<seed>/monitor.csv`` (with an ``env_steps`` column; read it with
``stable_baselines3.common.results_plotter.load_results``). Every ``--save-every`` steps the run writes its summary
(``<game>_<candidate>_s<seed>.{json,md,png}``) and a checkpoint (``.../checkpoints/``, not committed: the latest two
are kept), so a run cut short keeps its curve and ``--resume`` (which ``campaign`` always passes) goes on from
the latest checkpoint (or, on a fresh machine, from the one ``carry`` left in ``benchmarks/checkpoints/atari/``):
the games start anew from the seed, and the CSV's games that ended after the checkpoint
are dropped. ``--stop-at SCORE`` ends a run once the mean of its last 100 games reaches SCORE (``campaign`` passes
:data:`STOP_AT`, Pong's 18, unless ``--no-stop``): the agent steps and the training wall-clock at that point go to
the summary (``reached``) and are the run's figure. The Monitor CSV has a ``train_s`` column, the run's training
wall-clock (summed over segments) at each game's end, for curves against time. At the end of a run, the policy
plays ``--eval-episodes`` games with sampled actions (rl-zoo's protocol for Atari) on envs seeded ``seed + 10000``.
``report`` writes ``benchmarks/results/atari/atari_learning.{md,json,png}``: per game and candidate
the mean of the last 100 games at each checkpoint step (median over seeds, and each seed's), and the curves of
the mean of the last 100 games against agent steps (median over seeds, the seeds' range shaded).
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pandas
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_atari_env
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack

from benchmarks.core import (
    carry_checkpoint,
    drop_carried,
    fmt,
    is_compact,
    prune_checkpoints,
    restore_checkpoint,
    results_dir,
    run_exists,
    run_text,
)
from benchmarks.core.figures import save_figure
from benchmarks.core.markdown import how_it_was_run
from benchmarks.core.store import take_out
from sb3_noisy_a3c.common.callbacks import MonitorWriter, latest_checkpoint
from sb3_noisy_a3c.common.envs import is_atari, make_env
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, parse_value, split_hyperparams
from sb3_noisy_a3c.common.provenance import provenance
from sb3_noisy_a3c.experiments import build_model
from sb3_noisy_a3c.ppo import NoisyPPO
from sb3_noisy_a3c.presets import ALL_PRESETS, RECOMMENDED_PRESET, get_preset

RESULTS_DIR = results_dir()
ATARI_DIR = RESULTS_DIR / "atari"
#: The peers this script trains itself (SB3's A2C and PPO on SB3's Atari pipeline, rl-zoo's ``atari`` blocks)
PEERS = ("sb3-a2c", "sb3-ppo")
#: The first peer (the report's tables list the peers last)
PEER = PEERS[0]
#: NoisyPPO with its packaged ``atari`` block on the package's vector env
NOISY_PPO = "noisy-ppo"
#: Where ``campaign`` stops a run (mean of the last 100 games): Pong counts as solved at 18 (rl-zoo's and
#: the issue's mark; a game is won 21-x)
STOP_AT: dict[str, float] = {"PongNoFrameskip-v4": 18.0}
#: Suffix of a ladder rung's twin without noise (plain SB3 CnnPolicy, every other setting identical)
NO_NOISE = "-nonoise"


@dataclass(frozen=True)
class Rung:
    """
    One rung of the A3C-family ladder on Atari: the rung below it with one change.

    :param name: The candidate's name
    :param change: What it changes from the rung below, in words
    :param overrides: The change, as NoisyA3C keyword arguments (rl-zoo notations allowed: ``lin_7e-4``,
        ``policy_kwargs`` strings); ``n_envs`` sets the envs
    """

    name: str
    change: str
    overrides: dict[str, Any] = field(default_factory=dict)


#: The A3C-family ladder (one change per rung, each on top of the one before), from the recommended preset on the
#: package's ``atari`` block (rl-zoo's A2C settings with noisy heads); run on Pong's first 1-2M agent steps, tuning
#: seeds only. A rung's twin ``<name>-nonoise`` drops the noise and keeps everything else.
ATARI_LADDER: tuple[Rung, ...] = (
    Rung("atari-r0", f"{RECOMMENDED_PRESET} on the package's atari block: 16 envs, n_steps 5, RMSpropTFLike 7e-4"),
    Rung("atari-r1", "rollouts of 20 steps, not 5 (A3C's t_max in ikostrikov/pytorch-a3c)", {"n_steps": 20}),
    Rung("atari-r2", "the learning rate decays linearly to 0 over the budget", {"learning_rate": "lin_7e-4"}),
    Rung(
        "atari-r3",
        "Adam at 2.5e-4 decaying linearly (PPO's Atari optimiser), not RMSpropTFLike",
        {
            "learning_rate": "lin_2.5e-4",
            "policy_kwargs": "dict(optimizer_class=th.optim.Adam, optimizer_kwargs=dict(eps=1e-5))",
        },
    ),
    Rung("atari-r4", "value-loss weight 0.5, not 0.25", {"vf_coef": 0.5}),
    Rung("atari-r5", "advantages standardised in each rollout", {"normalize_advantage": True}),
    Rung("atari-r6", "32 envs, not 16", {"n_envs": 32}),
)
RUNGS: dict[str, Rung] = {r.name: r for r in ATARI_LADDER}


def rung_settings(name: str) -> tuple[dict[str, Any], str]:
    """
    The NoisyA3C keyword arguments of a ladder rung (every change up to it, parsed) and what the rung changed.

    :param name: A rung's name (:data:`ATARI_LADDER`), without the ``-nonoise`` suffix
    """
    kwargs: dict[str, Any] = {}
    for rung in ATARI_LADDER:
        kwargs.update({k: parse_value(k, v) for k, v in rung.overrides.items()})
        if rung.name == name:
            return kwargs, rung.change
    raise ValueError(f"unknown rung {name!r}; accepted: {', '.join(RUNGS)}")


#: Mean score of a uniformly random policy over whole games, for the plots (Mnih et al. 2015, Extended Data)
RANDOM_PLAY: dict[str, float] = {"BreakoutNoFrameskip-v4": 1.7, "PongNoFrameskip-v4": -20.7}
#: The report's table columns (agent steps); the budget is added
REPORT_STEPS = (500_000, 1_000_000)
#: Checkpoints kept per run (the newest), so that a run's folder stays a few tens of MB
KEEP_CHECKPOINTS = 2


def game_name(env_id: str) -> str:
    """``PongNoFrameskip-v4`` -> ``pong``."""
    return env_id.split("/")[-1].split("NoFrameskip")[0].split("-")[0].lower()


def run_path(env_id: str, candidate: str, seed: int, root: Path = ATARI_DIR) -> Path:
    """The run's folder (also its summary files' path without suffix)."""
    return root / f"{game_name(env_id)}_{candidate}_s{seed}"


def check_candidate(candidate: str) -> None:
    """Refuse a candidate that is neither a peer, NoisyPPO nor a preset, naming what is accepted."""
    rung = candidate.removesuffix(NO_NOISE)
    if candidate not in PEERS and candidate != NOISY_PPO and candidate not in ALL_PRESETS and rung not in RUNGS:
        raise SystemExit(
            f"unknown candidate {candidate!r}; accepted: {', '.join(PEERS)}, {NOISY_PPO}, a rung of the Atari ladder "
            f"({', '.join(RUNGS)}, each also with {NO_NOISE}) or a NoisyA3C preset ({', '.join(ALL_PRESETS)})"
        )


def check_env(env_id: str) -> None:
    """Refuse an env id that is not an ALE game."""
    try:
        atari = is_atari(env_id)
    except gymnasium.error.Error:  # an id gymnasium does not know
        atari = False
    if not atari:
        raise SystemExit(f"{env_id!r} is not an ALE game; accepted: ids such as PongNoFrameskip-v4 or ALE/Pong-v5")


def build_peer(env_id: str, seed: int, n_envs: int | None = None, peer: str = PEER) -> tuple[BaseAlgorithm, str]:
    """
    SB3's A2C or PPO with rl-zoo's ``atari`` block (read from the installed ``rl_zoo3``) on SB3's own Atari
    pipeline, ``VecFrameStack(make_atari_env(...), 4)``, whose Monitor sits under the AtariWrapper and so reports
    whole games' unclipped scores.

    :param env_id: ALE game id
    :param seed: Seed of the envs and the model
    :param n_envs: Envs (default: the block's)
    :param peer: One of :data:`PEERS`
    :return: The model and where its settings come from, in words
    """
    from benchmarks.peers import PEERS as PEER_CLASSES
    from benchmarks.peers import peer_settings

    settings = peer_settings(peer, env_id)
    algo_class, _ = PEER_CLASSES[peer]
    env = VecFrameStack(make_atari_env(env_id, n_envs=n_envs or settings.n_envs, seed=seed), n_stack=4)
    model = algo_class(settings.policy, env, seed=seed, **settings.kwargs)
    return model, settings.source + ", make_atari_env + VecFrameStack(4)"


def build_noisy_ppo(env_id: str, seed: int, n_envs: int | None = None) -> tuple[NoisyPPO, str]:
    """
    NoisyPPO with the packaged ``noisy_ppo.yml`` ``atari`` block (rl-zoo's PPO settings with noisy heads) on the
    package's C++ vector env (:func:`~sb3_noisy_a3c.common.envs.make_env`: SB3's Atari preprocessing, 4 frames).

    :param env_id: ALE game id
    :param seed: Seed of the envs and the model
    :param n_envs: Envs (default: the block's)
    :return: The model and its settings, in words
    """
    run, kwargs = split_hyperparams(load_hyperparams(env_id, algo="noisy_ppo", atari=True))
    env = make_env(env_id, n_envs or int(run.get("n_envs", 8)), seed)
    model = NoisyPPO(str(run.get("policy", "NoisyCnnPolicy")), env, seed=seed, **kwargs)
    return model, f"NoisyPPO, the package's noisy_ppo.yml `atari` block, {model.n_envs} envs"


def build_candidate(env_id: str, candidate: str, seed: int, n_envs: int | None = None) -> tuple[BaseAlgorithm, str]:
    """
    Any candidate's untrained model and its settings in words.

    :param env_id: ALE game id
    :param candidate: One of :data:`PEERS`, :data:`NOISY_PPO` or a NoisyA3C preset
    :param seed: Seed of the envs and the model
    :param n_envs: Envs (default: the candidate's block's)
    """
    if candidate in PEERS:
        return build_peer(env_id, seed, n_envs, candidate)
    if candidate == NOISY_PPO:
        return build_noisy_ppo(env_id, seed, n_envs)
    rung = candidate.removesuffix(NO_NOISE)
    if rung in RUNGS:
        overrides, change = rung_settings(rung)
        preset = get_preset(RECOMMENDED_PRESET)
        if candidate.endswith(NO_NOISE):  # the same settings, SB3's plain CnnPolicy
            preset = replace(preset, name=f"{preset.name}{NO_NOISE}", noisy=False)
        envs = overrides.pop("n_envs", None)  # a rung's envs, unless the caller gives them
        envs = n_envs or envs
        model, _ = build_model(env_id, preset, seed, overrides=overrides, n_envs=envs)
        noise = "no noise" if candidate.endswith(NO_NOISE) else "noisy heads"
        return model, f"NoisyA3C, Atari ladder rung {rung} ({noise}, {model.n_envs} envs): {change}"
    model, _ = build_model(env_id, candidate, seed, n_envs=n_envs)
    return model, f"NoisyA3C, preset {candidate}, the package's `atari` block, {model.n_envs} envs"


class _StopAt(BaseCallback):
    """
    Track the mean of the last 100 games; note the agent steps and training wall-clock at which it first reaches
    ``score`` and (``stop=True``) end the training there.
    """

    def __init__(self, score: float | None, games: list[float], clock: Any, stop: bool = True) -> None:
        super().__init__()
        self.score, self.clock, self.stop = score, clock, stop
        self.games = list(games)
        self.reached: dict[str, float] | None = None

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            episode = info.get("episode")
            if episode is not None:
                self.games.append(float(episode["r"]))
        if self.score is None or self.reached is not None or len(self.games) < 100:
            return True
        mean = float(np.mean(self.games[-100:]))
        if mean >= self.score:
            self.reached = {"score": self.score, "mean": mean, "steps": self.num_timesteps, "wall_s": self.clock()}
            return not self.stop
        return True


class _Saver(BaseCallback):
    """Every ``every`` env steps: save a checkpoint (keeping the newest :data:`KEEP_CHECKPOINTS`), then the results."""

    def __init__(self, every: int, folder: Path, save: Any, start: int = 0) -> None:
        super().__init__()
        self.every, self.folder, self.save = every, folder, save
        self.next = (start // every + 1) * every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next = (self.num_timesteps // self.every + 1) * self.every
            self.folder.mkdir(parents=True, exist_ok=True)
            self.model.save(self.folder / f"model_{self.num_timesteps}_steps.zip")
            prune_checkpoints(self.folder, KEEP_CHECKPOINTS)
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
    if not run_exists(path):
        return []
    # the file's own order (load_results sorts by time, which two games ending in one step may share)
    df = pandas.read_csv(io.StringIO(run_text(path)), comment="#")
    return [
        (int(steps), float(t), float(score), int(length))
        for steps, t, score, length in zip(df["env_steps"], df["t"], df["r"], df["l"], strict=True)
    ]


def read_clock(run: Path) -> np.ndarray | None:
    """The training wall-clock (s) at each game's end, from the Monitor CSV's ``train_s`` column (None without one)."""
    path = run / "monitor.csv"
    if not run_exists(path):
        return None
    df = pandas.read_csv(io.StringIO(run_text(path)), comment="#")
    return df["train_s"].to_numpy(dtype=float) if "train_s" in df else None


def write(out: Path, summary: dict[str, Any]) -> None:
    """The run's summary (json, md) and its curve (png), from its Monitor CSV."""
    episodes = read_games(out)
    steps = summary["steps"]
    marks = sorted({n for n in (*REPORT_STEPS, summary["budget"]) if n <= steps} | {steps})
    summary = {
        **summary,
        "games": len(episodes),
        "mean_last_100": last_mean(episodes),
        "mean_last_100_at": {n: last_mean(episodes, n) for n in marks},
    }
    out.with_suffix(".json").write_text(json.dumps(summary, indent=2))
    rate = summary["steps_per_s"]
    lines = [
        f"# {summary['candidate']} on {summary['env_id']}, seed {summary['seed']}: "
        f"{steps:,} of {summary['budget']:,} agent steps",
        "",
        f"{summary['settings']}.",
        "",
        f"Mean score of the last 100 games: **{summary['mean_last_100']}** ({len(episodes)} games, "
        f"{summary['wall_s'] / 3600:.2f} h of training, {rate or 0:.0f} agent steps/s; the wall-clock is that of "
        "a learning run on a machine that may have been doing other work, not a speed figure).",
        "",
        "| agent steps | mean of the last 100 games |",
        "|---|---|",
        *(f"| {n:,} | {fmt(value, '.2f')} |" for n, value in summary["mean_last_100_at"].items()),
    ]
    text = "\n".join(lines) + "\n\n" + how_it_was_run(summary["provenance"])
    if summary.get("segments", 1) > 1:
        text += f"\nTrained in {summary['segments']} segments (resumed from checkpoints); the provenance is the last one's.\n"
    if summary.get("compact_resumes"):
        at = ", ".join(f"{n:,}" for n in summary["compact_resumes"])
        text += f"Resumed from compact checkpoints at {at} steps: float16 weights, the optimizer's moments afresh.\n"
    out.with_suffix(".md").write_text(text)
    plot_run(out.with_suffix(".png"), summary, episodes)


def rolling_last_100(episodes: list[tuple[int, float, float, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Agent steps at each game's end and the mean of the last 100 games there."""
    x = np.array([e[0] for e in episodes], dtype=float)
    r = np.array([e[2] for e in episodes], dtype=float)
    if not len(r):
        return x, r
    cumulative = np.concatenate([[0.0], np.cumsum(r)])
    index = np.arange(1, len(r) + 1)
    start = np.maximum(0, index - 100)
    return x, (cumulative[index] - cumulative[start]) / (index - start)


def plot_run(path: Path, summary: dict[str, Any], episodes: list[tuple[int, float, float, int]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    if episodes:
        x, mean100 = rolling_last_100(episodes)
        ax.plot(x, [e[2] for e in episodes], ".", ms=2, alpha=0.25, color="tab:blue", label="game score")
        ax.plot(x, mean100, color="tab:blue", label=f"{summary['candidate']}, mean of the last 100 games")
    if summary["env_id"] in RANDOM_PLAY:
        ax.axhline(RANDOM_PLAY[summary["env_id"]], color="grey", lw=0.8, ls=":", label="random play")
    ax.set_xlabel("agent steps (4 frames each)")
    ax.set_ylabel("game score (unclipped)")
    ax.set_title(f"{summary['env_id']}, {summary['candidate']}, seed {summary['seed']}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def run(argv: Sequence[str] | None = None) -> None:
    """Train one candidate on one game with one seed (``run``'s command line)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.atari_learning run", description=run.__doc__)
    parser.add_argument("--env", default="BreakoutNoFrameskip-v4")
    parser.add_argument(
        "--candidate",
        "--preset",
        dest="candidate",
        default=RECOMMENDED_PRESET,
        help=f"a NoisyA3C preset, {NOISY_PPO}, or a peer ({', '.join(PEERS)})",
    )
    parser.add_argument("--timesteps", type=int, default=2_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save-every", type=int, default=100_000)
    parser.add_argument("--out", type=Path, default=None, help="output path without suffix (also the run's folder)")
    parser.add_argument(
        "--resume", action="store_true", help="continue from the latest checkpoint in OUT/checkpoints up to --timesteps"
    )
    parser.add_argument("--n-envs", type=int, default=None, help="games (per learner; default: the block's)")
    parser.add_argument(
        "--stop-at", type=float, default=None, help="end the run once the mean of the last 100 games reaches this score"
    )
    parser.add_argument(
        "--eval-episodes", type=int, default=10, help="games with sampled actions at the end of the run (0: none)"
    )
    args = parser.parse_args(argv)
    check_env(args.env)
    check_candidate(args.candidate)
    if args.timesteps <= 0 or args.save_every <= 0 or args.eval_episodes < 0:
        parser.error(
            f"--timesteps and --save-every must be positive and --eval-episodes >= 0, got {args.timesteps}, "
            f"{args.save_every} and {args.eval_episodes}"
        )
    out = args.out or run_path(args.env, args.candidate, args.seed)
    out.mkdir(parents=True, exist_ok=True)
    folder = out / "checkpoints"
    if args.resume:  # on a fresh machine, from the checkpoint carry set aside (benchmarks.core.checkpoints)
        restore_checkpoint(folder, carried_name(out))
    latest = latest_checkpoint(folder, "model") if args.resume else None
    model, settings = build_candidate(args.env, args.candidate, args.seed, args.n_envs)
    earlier: dict[str, Any] = {}
    compact_resumes: list[int] = []
    if latest is not None:  # the games start anew from the seed; the model goes on where it was saved
        model, earlier, compact_resumes = _resumed(model, latest, out)
    first_step = int(model.num_timesteps)
    if first_step >= args.timesteps or earlier.get("reached"):
        print(f"{out} has {first_step:,} of {args.timesteps:,} steps already (or reached its score)", flush=True)
        return
    info = provenance()  # of the code as it starts: later edits of the checkout do not change this run
    wall_before = float(earlier.get("wall_s", 0.0))
    steps_before = first_step if earlier else 0
    segments = int(earlier.get("segments", 0)) + 1
    start = time.perf_counter()

    def clock() -> float:
        return wall_before + time.perf_counter() - start

    stopper = _StopAt(args.stop_at, [g[2] for g in read_games(out) if g[0] <= first_step] if latest else [], clock)

    def save(steps: int, evaluation: dict[str, Any] | None = None) -> None:
        wall = clock()
        timed = steps - (first_step - steps_before)  # the steps that the summed wall-clock covers
        summary = {
            "env_id": args.env,
            "candidate": args.candidate,
            "seed": args.seed,
            "budget": args.timesteps,
            "steps": steps,
            "wall_s": wall,
            "steps_per_s": timed / wall if wall > 0 else None,
            "segments": segments,
            "compact_resumes": compact_resumes,
            "settings": settings,
            "stop_at": args.stop_at,
            "reached": stopper.reached,
            "sampled_eval": evaluation,
            "provenance": info,
        }
        write(out, summary)

    callbacks = [
        MonitorWriter(out / "monitor.csv", override_existing=latest is None, resume_at=first_step, clock=clock),
        _Saver(args.save_every, folder, save, first_step),
        stopper,
    ]
    model.learn(args.timesteps - first_step, callback=callbacks, reset_num_timesteps=latest is None)
    if not (folder / f"model_{model.num_timesteps}_steps.zip").exists():
        model.save(folder / f"model_{model.num_timesteps}_steps.zip")
        prune_checkpoints(folder, KEEP_CHECKPOINTS)
    save(model.num_timesteps)  # the training's figures first: the evaluation below is not training time
    evaluation = sampled_evaluation(model, args.env, args.candidate, args.seed, args.eval_episodes)
    save(model.num_timesteps, evaluation)
    print(out.with_suffix(".md").read_text(), flush=True)


def _resumed(model: BaseAlgorithm, latest: Path, out: Path) -> tuple[BaseAlgorithm, dict[str, Any], list[int]]:
    # the model loaded from its newest checkpoint; the run's summary as of that checkpoint (empty when the summary
    # was written after it: its wall-clock is not this one's); the steps it was resumed at from compact copies
    take_out(out / "monitor.csv")  # a packed campaign's games: loose again, for the writer to go on after them
    model = type(model).load(latest, env=model.get_env(), device=model.device)
    summary_file = out.with_suffix(".json")
    summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    compact = [int(n) for n in summary.get("compact_resumes", []) if n < model.num_timesteps]
    if is_compact(latest):  # float16 weights, the optimizer's moments afresh: the run says where
        compact.append(int(model.num_timesteps))
    earlier = summary if summary.get("steps") == model.num_timesteps else {}
    print(f"continuing from {latest} ({model.num_timesteps:,} steps)", flush=True)
    return model, earlier, compact


def sampled_evaluation(model: BaseAlgorithm, env_id: str, candidate: str, seed: int, episodes: int) -> dict[str, Any] | None:
    """
    The policy's score with sampled actions (rl-zoo's protocol for Atari), whole games, on 4 envs seeded
    ``seed + 10000`` with the candidate's own pipeline; None for ``episodes=0``.

    :param model: The trained model
    :param env_id: ALE game id
    :param candidate: The candidate (its pipeline: SB3's for the peers, the package's otherwise)
    :param seed: The run's seed
    :param episodes: Games to play
    """
    if episodes <= 0:
        return None
    from stable_baselines3.common.evaluation import evaluate_policy

    n_envs = min(4, episodes)
    env: VecEnv
    if candidate in PEERS:
        env = VecFrameStack(make_atari_env(env_id, n_envs=n_envs, seed=seed + 10_000), n_stack=4)
    else:
        env = make_env(env_id, n_envs, seed + 10_000)
    start = time.perf_counter()
    # whole games: the Monitor (SB3's under its AtariWrapper, or the package's env) reports the game's score
    scores, _ = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=False, return_episode_rewards=True)
    env.close()
    values = [float(v) for v in scores]  # type: ignore[union-attr]
    return {
        "episodes": episodes,
        "mean": float(np.mean(values)),
        "std": float(np.std(values)),
        "scores": values,
        "wall_s": time.perf_counter() - start,
    }


def carried_name(out: Path) -> str:
    """The name of a run's carried checkpoint: ``atari/<game>_<candidate>_s<seed>``."""
    return f"atari/{out.name}"


def carry(argv: Sequence[str] | None = None) -> None:
    """Set aside the newest checkpoint of every unfinished run in benchmarks/checkpoints/, drop finished runs' (``carry``)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.atari_learning carry", description=carry.__doc__)
    parser.add_argument("--root", type=Path, default=ATARI_DIR)
    args = parser.parse_args(argv)
    for summary in sorted(args.root.glob("*_s*.json")):
        out = summary.with_suffix("")
        data = json.loads(summary.read_text())
        if finished(out, int(data.get("budget", 0))):
            drop_carried(carried_name(out))
            continue
        copy = carry_checkpoint(out / "checkpoints", carried_name(out))
        print(f"{out.name}: {'carried ' + str(copy) if copy else 'no checkpoint here'}", flush=True)


def finished(out: Path, budget: int) -> bool:
    """Whether the run at ``out`` has reached ``budget`` steps, or the score it was to stop at."""
    summary = out.with_suffix(".json")
    if not summary.exists():
        return False
    data = json.loads(summary.read_text())
    return bool(data.get("steps", 0) >= budget or data.get("reached"))


def campaign(argv: Sequence[str] | None = None) -> None:
    """Run a queue of runs one after the other, each resumed from its latest checkpoint (``campaign``'s command line)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.atari_learning campaign", description=campaign.__doc__)
    parser.add_argument("--envs", nargs="+", default=["PongNoFrameskip-v4", "BreakoutNoFrameskip-v4"])
    parser.add_argument("--candidates", nargs="+", default=[RECOMMENDED_PRESET, PEER])
    parser.add_argument("--eval-episodes", type=int, default=10, help="games with sampled actions at each run's end")
    parser.add_argument("--no-stop", action="store_true", help=f"run every game to the budget (default: stop at {STOP_AT})")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=2_000_000)
    parser.add_argument("--save-every", type=int, default=100_000)
    parser.add_argument("--n-envs", type=int, default=None, help="games per learner (default: each block's)")
    parser.add_argument("--root", type=Path, default=ATARI_DIR)
    args = parser.parse_args(argv)
    for env_id in args.envs:
        check_env(env_id)
    for candidate in args.candidates:
        check_candidate(candidate)
    # seed by seed, so that every game and candidate has a first seed before any has a second
    queue = [(seed, env_id, c) for seed in args.seeds for env_id in args.envs for c in args.candidates]
    for seed, env_id, candidate in queue:
        out = run_path(env_id, candidate, seed, args.root)
        if finished(out, args.timesteps):
            continue
        command = [sys.executable, "-m", "benchmarks.atari_learning", "run", "--env", env_id, "--candidate", candidate]
        command += ["--seed", str(seed), "--timesteps", str(args.timesteps), "--save-every", str(args.save_every)]
        command += ["--out", str(out), "--resume"] + ([] if args.n_envs is None else ["--n-envs", str(args.n_envs)])
        command += ["--eval-episodes", str(args.eval_episodes)]
        if env_id in STOP_AT and not args.no_stop:
            command += ["--stop-at", str(STOP_AT[env_id])]
        print(" ".join(command), flush=True)
        code = subprocess.call(command)
        if code != 0:
            raise SystemExit(f"{' '.join(command)} exited with {code}; the queue stops here (its runs resume)")
    report(["--root", str(args.root)])


def load_runs(root: Path) -> list[dict[str, Any]]:
    """Every run's summary under ``root``, with its games."""
    runs = []
    for path in sorted(root.glob("*_s*.json")):
        summary = json.loads(path.read_text())
        if "candidate" in summary:
            folder = path.with_suffix("")
            runs.append({**summary, "episodes": read_games(folder), "clock": read_clock(folder)})
    return runs


def report(argv: Sequence[str] | None = None) -> None:
    """The table and the curves of every run under the results folder (``report``'s command line)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.atari_learning report", description=report.__doc__)
    parser.add_argument("--root", type=Path, default=ATARI_DIR)
    args = parser.parse_args(argv)
    runs = load_runs(args.root)
    if not runs:
        raise SystemExit(f"no runs in {args.root}; start some with `python -m benchmarks.atari_learning run`")
    games = sorted({r["env_id"] for r in runs})
    candidates = sorted({r["candidate"] for r in runs}, key=lambda c: (c in PEERS, c))
    marks = sorted({*REPORT_STEPS, *(r["budget"] for r in runs)})  # every run's budget: none hides another's
    table: dict[str, dict[str, Any]] = {}
    lines = [
        "# Atari learning runs: mean score of the last 100 games",
        "",
        "Median over seeds (each seed's in brackets) of the mean true score of the last 100 games finished by each",
        "budget; a run still under way counts only at the budgets it has reached. Written by",
        "`python -m benchmarks.atari_learning report` from the runs in this folder.",
        "",
        "| game | candidate | seeds (steps reached) | "
        + " | ".join(f"{n / 1e6:g}M" for n in marks)
        + " | at the steps reached | reached the stop score at (agent steps, training hours) | sampled-action evaluation |",
        "|---|---|---|" + "---|" * (len(marks) + 3),
    ]
    for env_id in games:
        for candidate in candidates:
            mine = sorted((r for r in runs if r["env_id"] == env_id and r["candidate"] == candidate), key=lambda r: r["seed"])
            if not mine:
                continue
            cells = []
            row: dict[str, Any] = {"seeds": {r["seed"]: r["steps"] for r in mine}, "at": {}}
            for n in marks:
                means = [last_mean(r["episodes"], n) for r in mine if r["steps"] >= n]
                values = [v for v in means if v is not None]
                row["at"][n] = {"median": float(np.median(values)) if values else None, "seeds": values}
                cells.append(_median_cell(values))
            row["reached"] = {r["seed"]: r.get("reached") for r in mine}
            row["sampled_eval"] = {r["seed"]: (r.get("sampled_eval") or {}).get("mean") for r in mine}
            table[f"{env_id}/{candidate}"] = row
            reached = ", ".join(f"{r['seed']} ({r['steps'] / 1e6:.2g}M)" for r in mine)
            latest = [v for v in (last_mean(r["episodes"]) for r in mine) if v is not None]
            row["latest"] = {"median": float(np.median(latest)) if latest else None, "seeds": latest}
            now = _median_cell(latest)
            lines.append(
                f"| {game_name(env_id)} | {candidate} | {reached} | " + " | ".join(cells) + f" | {now} | "
                f"{_reached_cell(mine)} | {_eval_cell(mine)} |"
            )
    lines += [
        "",
        "The stop score is the mean of the last 100 games at which a run ended (Pong: 18); training hours are the",
        "run's own wall-clock, summed over its segments, on a machine that may have been doing other work (the",
        "speed figures are benchmarks/results/throughput*.md). The sampled-action evaluation: mean score of the",
        "final policy over the run's closing games with sampled actions (rl-zoo's protocol for Atari).",
    ]
    lines += ["", "Settings of each candidate:", ""]
    for candidate in candidates:
        first = next(r for r in runs if r["candidate"] == candidate)
        lines.append(f"- `{candidate}`: {first['settings']}")
    lines += ["", "Commits of the runs (the provenance of each run's last segment):", ""]
    for r in runs:
        lines.append(
            f"- {game_name(r['env_id'])} {r['candidate']} seed {r['seed']}: `{r['provenance']['commit']}`, "
            f"{r['segments']} segment(s), {r['wall_s'] / 3600:.2f} h"
        )
    lines += ["", f"Machine: {runs[0]['provenance']['machine']}, {runs[0]['provenance'].get('cpu', '')}", ""]
    (args.root / "atari_learning.md").write_text("\n".join(lines))
    (args.root / "atari_learning.json").write_text(json.dumps(table, indent=2))
    plot_report(args.root / "atari_learning.png", runs, games, candidates)
    print("\n".join(lines), flush=True)


def _reached_cell(runs: list[dict[str, Any]]) -> str:
    """Per seed, where the run reached its stop score ("-" for none that did)."""
    cells = [
        f"{r['seed']}: {r['reached']['steps'] / 1e6:.2f}M, {r['reached']['wall_s'] / 3600:.2f} h"
        for r in runs
        if r.get("reached")
    ]
    return "; ".join(cells) or "-"


def _eval_cell(runs: list[dict[str, Any]]) -> str:
    """Median over seeds of the sampled-action evaluation (each seed's in brackets)."""
    means = [r["sampled_eval"]["mean"] for r in runs if r.get("sampled_eval")]
    return _median_cell(means)


def _median_cell(values: list[float]) -> str:
    """The median over seeds with each seed's value in brackets, or "-" for none."""
    return f"{np.median(values):.2f} [{', '.join(f'{v:.1f}' for v in values)}]" if values else "-"


def _band(curves: list[tuple[np.ndarray, np.ndarray]], end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """On a grid to ``end``: the min, median and max over seeds of curves given as (x, y), each from its first x."""
    grid = np.linspace(0, end, 200)
    stacked = np.array([np.where(grid >= x[0], np.interp(grid, x, y), np.nan) for x, y in curves])
    with warnings.catch_warnings():  # grid points before any seed's first game: NaN, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        return grid, np.nanmin(stacked, 0), np.nanmedian(stacked, 0), np.nanmax(stacked, 0)


def plot_report(path: Path, runs: list[dict[str, Any]], games: list[str], candidates: list[str]) -> None:
    """
    One column per game: per candidate the median over seeds of the mean of the last 100 games, seeds' range
    shaded, against agent steps (top) and against the runs' training hours (bottom; the runs with a ``train_s``
    column).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(games), figsize=(6 * len(games), 7.5), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for column, env_id in enumerate(games):
        for colour, candidate in zip(colours * 3, candidates, strict=False):
            mine = [r for r in runs if r["env_id"] == env_id and r["candidate"] == candidate and r["episodes"]]
            if not mine:
                continue
            label = f"{candidate} ({len(mine)} seed{'s' * (len(mine) > 1)})"
            by_steps = [rolling_last_100(r["episodes"]) for r in mine]
            timed = [(r["clock"] / 3600, rolling_last_100(r["episodes"])[1]) for r in mine if r.get("clock") is not None]
            panels = [(axes[0][column], by_steps, min(r["steps"] for r in mine))]
            if timed:
                panels.append((axes[1][column], timed, min(float(x[-1]) for x, _ in timed)))
            for ax, curves, end in panels:
                grid, low, mid, high = _band(curves, end)
                ax.plot(grid, mid, color=colour, label=label)
                if len(curves) > 1:
                    ax.fill_between(grid, low, high, color=colour, alpha=0.2)
        for row, xlabel in enumerate(("agent steps (4 frames each)", "training hours (2 CPU cores)")):
            ax = axes[row][column]
            if env_id in RANDOM_PLAY:
                ax.axhline(RANDOM_PLAY[env_id], color="grey", lw=0.8, ls=":", label="random play")
            ax.set_title(env_id)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("mean score of the last 100 games")
            ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


COMMANDS = {"run": run, "campaign": campaign, "report": report, "carry": carry}


def main(argv: Sequence[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in COMMANDS:
        COMMANDS[argv[0]](argv[1:])
    elif argv and argv[0] in ("-h", "--help"):
        print(__doc__)
    elif argv and not argv[0].startswith("-"):
        raise SystemExit(f"unknown command {argv[0]!r}; accepted: {', '.join(COMMANDS)} (run's options alone mean run)")
    else:  # the options of one run without the command, as before the commands existed
        run(argv)


if __name__ == "__main__":
    main()
