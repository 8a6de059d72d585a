"""Table III and the ablations of Fig. 7 and 8: presets x environments x seeds, with honest statistics.

    python -m benchmarks.table3 --budget quick      # CartPole-v0, all six presets, 5 seeds (minutes)
    python -m benchmarks.table3 --budget medium     # the suite: classic control and MinAtar, with SB3 peers (hours)
    python -m benchmarks.table3 --budget medium --report   # its tables and figures from the runs on disk so far
    python -m benchmarks.table3 --budget long       # the suite at rl-zoo's budgets, held-out seeds 200-204 (tens of hours)
    python -m benchmarks.table3 --budget paper      # + Pong and Breakout at 10M steps (days, see --help)

The suite (``medium``) is where the variants separate and nothing saturates: CartPole-v1, LunarLander-v3 and
MountainCar-v0 (the exploration test NoisyNet exists for), and MinAtar's five games (10x10 grids, the package's
:class:`~sb3_noisy_a3c.common.torch_layers.MinAtarCNN`); beside the presets run SB3's A2C and PPO
(``sb3-a2c``, ``sb3-ppo``: rl-zoo's hyperparameters where rl-zoo has them, see ``benchmarks/peers.py``) on the
same budget and evaluation.

Every run writes its own JSON (result, provenance) and CSV (its training episodes) under
``OUT/runs/ENV/PRESET/seedN.*``; finished runs are skipped when the command is run again, and a run that
crashed leaves a record with its error, which the table reports as missing. From the runs, the script
writes ``OUT/runs.csv``, then, reading that CSV back, ``OUT/table3.md`` (Table III beside the paper's
claims, improvement with a 95 % bootstrap interval, steps to the reward threshold), ``OUT/aggregate.json``
(rliable: IQM, mean and median with stratified bootstrap intervals, probability of improvement) and the
Fig. 7 / Fig. 8 style plots ``OUT/fig7.png`` and ``OUT/fig8.png`` (smoothed return against env steps and
against wall-clock, mean over seeds with a 95 % bootstrap band, one column per environment), and with more than
one environment rliable's performance profiles (``OUT/profiles.png``) and sample-efficiency curves (IQM of the
normalised training return against env steps, ``OUT/sample_efficiency.png``).

The presets run as the paper has them: ``a3c``, ``a3c-gae`` and the DeepMind NoisyNet variants with
asynchronous Hogwild learners, the improved ones with averaged gradients, K = ``--workers`` learners each
(default 2). Every learner gets ``n_envs / K`` of the environments of the packaged hyperparameters, so
that an update sees the same number of samples whatever K. The peers run as one process with all the envs.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import itertools
import json
import statistics
import time
import traceback
import warnings
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.core import RunStore, results_dir, run_exists
from benchmarks.core.figures import save_figure
from benchmarks.core.markdown import how_it_was_run
from benchmarks.core.store import read_episodes_csv
from benchmarks.peers import PEERS, is_minatar, peer_settings, run_peer
from sb3_noisy_a3c.common.envs import is_atari, make_env, reward_threshold
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
from sb3_noisy_a3c.common.provenance import provenance
from sb3_noisy_a3c.experiments import run_one
from sb3_noisy_a3c.presets import ALL_PRESETS, LADDERS, PRESETS, get_preset
from sb3_noisy_a3c.report import (
    EPISODE_FIELDS,
    PAPER_TABLE3,
    curve_band,
    format_steps,
    mean_std,
    smoothed_curve,
    steps_to_threshold,
    threshold_line,
)

RESULTS_DIR = results_dir("table3")
BASELINE, CANDIDATE = "a3c", "improved-indep"
#: Presets of each figure, as in the paper's Experiment 1 (Fig. 7) and Experiment 2 (Fig. 8)
FIGURES = {
    "fig7": ("a3c", "noisynet-indep", "improved-indep"),
    "fig8": ("a3c", "a3c-gae", "noisynet-fact", "improved-fact"),
}
#: The suite's classic-control tasks and MinAtar's games (minimal action sets)
CLASSIC: tuple[str, ...] = ("CartPole-v1", "LunarLander-v3", "MountainCar-v0")
MINATAR: tuple[str, ...] = tuple(f"MinAtar/{g}-v1" for g in ("Breakout", "SpaceInvaders", "Asterix", "Freeway", "Seaquest"))
ATARI: tuple[str, ...] = ("PongNoFrameskip-v4", "BreakoutNoFrameskip-v4")
ENVIRONMENTS: tuple[str, ...] = ("CartPole-v0", *CLASSIC, *MINATAR, *ATARI)
#: Fixed score normalisation (random, reference): CartPole-v0: (0, 200), its maximum; Atari: random and human
#: scores of Badia et al. 2020 (Agent57), Table H.4. The other environments are normalised by
#: :func:`normalisation` from a random policy measured here.
NORMALISATION = {
    "CartPole-v0": (0.0, 200.0),
    "PongNoFrameskip-v4": (-20.7, 14.6),
    "BreakoutNoFrameskip-v4": (1.7, 30.5),
}
#: MinAtar's games end only when the agent loses: an agent good enough could play one forever
MINATAR_MAX_EPISODE_STEPS = 10_000
#: Evaluation episodes where 20 are too few: LunarLander-v3's returns spread by ~100 between episodes
EVAL_EPISODES: dict[str, int] = {"LunarLander-v3": 100}
#: Episodes of the uniform random policy of :func:`random_score`
RANDOM_EPISODES = 100
#: A final score below this fraction of the way from random to the reference counts as a collapse
COLLAPSE_FRACTION = 0.1


def env_kwargs(env_id: str) -> dict[str, Any] | None:
    """``gym.make`` keyword arguments of the suite's envs: a time limit for MinAtar's games."""
    return {"max_episode_steps": MINATAR_MAX_EPISODE_STEPS} if is_minatar(env_id) else None


def eval_episodes(env_id: str) -> int:
    """Evaluation episodes of a run's final greedy policy."""
    return EVAL_EPISODES.get(env_id, 20)


def eval_envs(env_id: str) -> int:
    """
    Evaluation envs stepped together: 10 on the suite's tasks, whose greedy episodes can last 1,000 steps
    (a lander that hovers) or more; 1 on CartPole-v0 and Atari, as the paper's runs were evaluated.
    """
    return 10 if env_id in CLASSIC or env_id in MINATAR else 1


@dataclass(frozen=True)
class Budget:
    """
    A named set of runs.

    :param envs: Environment ids
    :param seeds: Seeds (each preset runs every seed)
    :param timesteps: Env steps per run, by environment
    :param expected: What it costs on this machine (2 cores)
    :param bootstrap_reps: Bootstrap resamples of rliable's confidence intervals
    :param env_seeds: Seeds of environments that run other seeds than ``seeds``
    :param presets: The presets (and peers) run when ``--presets`` is not given
    :param score: The run's score the tables and statistics use, a key of :data:`SCORES`
    """

    envs: tuple[str, ...]
    seeds: tuple[int, ...]
    timesteps: dict[str, int]
    expected: str
    bootstrap_reps: int = 5000
    env_seeds: dict[str, tuple[int, ...]] = field(default_factory=dict)
    presets: tuple[str, ...] = tuple(PRESETS)
    score: str = "eval_mean"

    def seeds_for(self, env_id: str) -> tuple[int, ...]:
        """The seeds of one environment."""
        return self.env_seeds.get(env_id, self.seeds)


#: A run's scores, by their key in its record: what each measures. Every run records all three; a budget's
#: tables and statistics use one (``Budget.score``)
SCORES: dict[str, str] = {
    "train_last100": "the mean return of the last 100 training episodes (the policy as it trained: noise on, actions "
    "sampled; Machado et al. 2018, rl-zoo's training curves)",
    "eval_mean": "the final greedy policy's mean return over 20 evaluation episodes (100 on LunarLander-v3; mean weights)",
    "sampled_mean": "the final policy's mean return over as many evaluation episodes acting as in training (a noisy "
    "policy's noise drawn for each episode, actions sampled; rl-zoo's evaluation of Atari)",
}

#: Seeds that no choice of the package has seen (its presets, YAML blocks and defaults were chosen on seeds 0-15
#: and 100-104): the ``long`` budget's claims come from them
HELD_OUT_SEEDS: tuple[int, ...] = (200, 201, 202, 203, 204)
#: The ``long`` budget's env steps per task: at least rl-zoo's own budget for its A2C or PPO agent on the task
LONG_TIMESTEPS: dict[str, int] = {
    "CartPole-v1": 200_000,
    "LunarLander-v3": 1_000_000,
    "MountainCar-v0": 1_000_000,
    **{e: 1_000_000 for e in MINATAR},
}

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
    "medium": Budget(
        (*CLASSIC, *MINATAR),
        (100, 101, 102, 103, 104),
        {e: 100_000 for e in (*CLASSIC, *MINATAR)},
        "about 3 hours on 2 cores: 120 runs of 100k steps, a3c and improved-indep (2 learners each) and the SB3 "
        "peers, 5 seeds on classic control and 3 on MinAtar (a training run takes 25-250 s here: SB3 PPO on MinAtar "
        "the longest); --presets ladder sb3-a2c sb3-ppo, every rung, takes about 2.5x that",
        bootstrap_reps=2000,
        env_seeds={e: (100, 101, 102) for e in MINATAR},
        presets=("a3c", "improved-indep", *PEERS),
    ),
    "long": Budget(
        (*CLASSIC, *MINATAR),
        HELD_OUT_SEEDS,
        LONG_TIMESTEPS,
        "tens of hours on 2 cores (200 runs of 200k-1M steps: a3c, the recommended preset, improved-indep and the SB3 "
        "peers, 5 held-out seeds on every task; not yet timed): the budgets where the best peer learns each task",
        bootstrap_reps=2000,
        presets=("a3c", "noisy-gae-async", "improved-indep", *PEERS),
        score="train_last100",
    ),
    "paper": Budget(
        ("CartPole-v0", "PongNoFrameskip-v4", "BreakoutNoFrameskip-v4"),
        (100, 101, 102),
        {"CartPole-v0": 100_000, "PongNoFrameskip-v4": 10_000_000, "BreakoutNoFrameskip-v4": 10_000_000},
        "about 170 hours on 2 cores: 36 Atari runs of 10M steps at roughly 600 env steps/s (SB3's A2C rate "
        "on this machine), about 4.6 h each; on a 16-core or GPU machine, run seeds in parallel",
    ),
}


def random_score(env_id: str, episodes: int = RANDOM_EPISODES, seed: int = 0, max_steps: int = 100_000) -> float:
    """
    Mean return of the uniform random policy (the low end of the score normalisation), over ``episodes`` episodes
    or, for games whose random episodes are long (Freeway: 2,500 steps), those finished within ``max_steps`` env
    steps (at least 10).

    :param env_id: Gymnasium environment id (not an ALE game: they have published random scores)
    :param episodes: Episodes
    :param seed: Seed of the envs (10 of them, seeds ``seed`` to ``seed + 9``) and of the actions
    :param max_steps: Env steps after which the episodes finished so far are enough
    """
    env = make_env(env_id, 10, seed, evaluation=True, env_kwargs=env_kwargs(env_id))
    env.action_space.seed(seed)
    returns: list[float] = []
    env.reset()
    steps = 0
    while len(returns) < episodes and not (steps >= max_steps and len(returns) >= 10):
        _, _, _, infos = env.step(np.array([env.action_space.sample() for _ in range(env.num_envs)]))
        steps += env.num_envs
        returns += [float(info["episode"]["r"]) for info in infos if "episode" in info]
    env.close()
    return float(np.mean(returns))


def random_scores(out: Path, envs: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """
    The random policy's score of every environment without a fixed normalisation, measured once and kept in
    ``OUT/random_scores.json`` (with its provenance).
    """
    path = out / "random_scores.json"
    known: dict[str, dict[str, Any]] = json.loads(path.read_text()) if path.exists() else {}
    missing = [e for e in envs if e not in NORMALISATION and e not in known]
    for env_id in missing:
        known[env_id] = {"score": random_score(env_id), "seed": 0, "provenance": provenance()}
    if missing:
        path.write_text(json.dumps(known, indent=1))
    return known


def normalisation(
    env_id: str, rows: list[dict[str, Any]], randoms: dict[str, dict[str, Any]], score: str = "eval_mean"
) -> tuple[float, float, str]:
    """
    (random, reference) of an environment's score normalisation, and where they come from: :data:`NORMALISATION`'s
    fixed pair; else the random policy measured here and the env's reward threshold; else, for envs without one
    (MinAtar), the best final score of any run of the suite on it (so normalised scores compare the suite's
    algorithms with each other, not with an outside reference).

    :param env_id: Environment id
    :param rows: The runs (``runs.csv``)
    :param randoms: :func:`random_scores`
    :param score: The runs' score (a key of :data:`SCORES`)
    """
    if env_id in NORMALISATION:
        low, high = NORMALISATION[env_id]
        return low, high, "fixed"
    low = float(randoms[env_id]["score"])
    threshold = reward_threshold(env_id)
    if threshold is not None:
        return low, threshold, "random policy (measured) to the reward threshold"
    best = max((r[score] for r in rows if r["env_id"] == env_id and r["status"] == "ok"), default=low + 1.0)
    # a game where no run beats the random policy yet would divide by ~0: one point is MinAtar's scoring unit
    return low, max(best, low + 1.0), "random policy (measured) to the best final score of the suite's runs (>= random + 1)"


@contextlib.contextmanager
def _seeded_bootstrap(seed: int = 0) -> Iterator[None]:
    # rliable's stratified bootstrap draws from NumPy's global generator (its random_state does not reach the
    # draws): seeded for each interval, so that a report made again from the same runs repeats its numbers; the
    # caller's global state is put back
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def run_path(out: Path, env_id: str, preset: str, seed: int) -> Path:
    """A run's files without their suffix (``.json`` record, ``.csv`` episodes), loose or packed (:class:`RunStore`)."""
    return RunStore(out).record_path(env_id, preset, seed).with_suffix("")


def do_run(out: Path, env_id: str, preset: str, seed: int, timesteps: int, workers: int) -> dict[str, Any]:
    """
    One run, unless its record says it finished; a crash leaves a record with the error.

    :return: The run's record
    """
    store = RunStore(out)
    previous = store.finished(env_id, preset, seed)
    if previous is not None and previous.get("timesteps_budget") == timesteps:
        return previous
    peer = preset in PEERS
    if peer:  # one process with all the envs
        built = peer_settings(preset, env_id)
        n_envs, workers, update, settings = built.n_envs, 1, "sb3", built.source
    else:
        run, _ = split_hyperparams(load_hyperparams(env_id, atari=is_atari(env_id)))
        n_envs, update, settings = max(1, int(run.get("n_envs", 1)) // workers), get_preset(preset).update, ""
    record: dict[str, Any] = {
        "env_id": env_id,
        "preset": preset,
        "seed": seed,
        "timesteps_budget": timesteps,
        "workers": workers,
        "update": update,
        "n_envs_per_learner": n_envs,
        "settings": settings,
        "env_kwargs": env_kwargs(env_id),
        "eval_episodes": eval_episodes(env_id),
        "eval_envs": eval_envs(env_id),
        "provenance": provenance(),
    }
    try:
        if peer:
            result, _ = run_peer(env_id, preset, seed, timesteps, eval_episodes(env_id), env_kwargs(env_id), eval_envs(env_id))
        else:
            result = run_one(
                env_id,
                preset,
                seed,
                timesteps,
                n_eval_episodes=eval_episodes(env_id),
                overrides={"n_workers": workers},
                n_envs=n_envs,
                env_kwargs=env_kwargs(env_id),
                n_eval_envs=eval_envs(env_id),
            )
    except Exception as exc:  # recorded, reported as missing, retried on the next invocation
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
        store.save(record, env_id, preset, seed)
        print(f"  FAILED {env_id} {preset} seed {seed}: {record['error']}", flush=True)
        return record
    summary = {k: v for k, v in asdict(result).items() if k != "episodes"}
    record.update(status="ok", train_last100=result.train_last100, **summary)
    store.save(record, env_id, preset, seed, episodes=result.episodes, header=EPISODE_FIELDS)
    return record


RUN_FIELDS = (
    "env_id",
    "preset",
    "seed",
    "status",
    "train_last100",
    "eval_mean",
    "eval_std",
    "sampled_mean",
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
                    **{key: num(row[key]) for key in SCORES if key in row},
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
    if b.mean() == 0:  # no relative change from a mean score of 0 (e.g. every seed of a game at 0)
        return float("nan"), float("nan"), float("nan")
    point = 100 * (c.mean() - b.mean()) / abs(b.mean())
    bs = rng.choice(b, size=(reps, len(b))).mean(1)
    cs = rng.choice(c, size=(reps, len(c))).mean(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        gains = 100 * (cs - bs) / np.abs(bs)
    gains = gains[np.isfinite(gains)]
    if gains.size == 0:
        return float(point), float("nan"), float("nan")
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
        missing = 2 * len(budget.seeds_for(env_id)) - len(ok[BASELINE]) - len(ok[CANDIDATE])  # crashed or not run
        scores = {p: [r[budget.score] for r in ok[p]] for p in ok}

        def fmt(values: list[float]) -> str:
            if not values:
                return "missing"
            mean, std = mean_std(values)
            return f"{mean:.1f} ± {std:.1f} (n={len(values)})"

        gain = "n/a"
        if len(scores[BASELINE]) >= 2 and len(scores[CANDIDATE]) >= 2:
            g, lo, hi = bootstrap_gain(scores[BASELINE], scores[CANDIDATE])
            if not np.isfinite(g):
                gain = "n/a (standard A3C's mean score is 0)"
            else:
                gain = f"{g:+.1f} %" + (f" ({lo:+.1f} to {hi:+.1f})" if np.isfinite(lo) else "")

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
        f"Score (`{budget.score}`): mean ± std over seeds of {SCORES[budget.score]}. Improvement: relative "
        "difference of the mean scores, with a 95 % percentile bootstrap interval over seeds.",
        "Steps to threshold: median global env steps until the mean of the last 100 training episodes of the "
        f"main learner reached {boundary} (runs that reached it / runs). The paper's -14.4 % is its claim for this "
        "column (abstract).",
        "Missing runs: runs that crashed or have not been run; they are not in the statistics.",
    ]
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def scores_markdown(rows: list[dict[str, Any]], budget: Budget) -> str:
    """
    Every preset's three scores per environment (:data:`SCORES`): the mean over its seeds, with how many; the
    statistics use the budget's one. Runs recorded before a score was measured count as missing for it.
    """
    keys = list(SCORES)
    head = " | ".join(f"`{k}`" + (" (the statistics')" if k == budget.score else "") for k in keys)
    lines = [f"| Environment | Preset | {head} |", "|---|---|" + "---|" * len(keys)]
    for env_id in budget.envs:
        for p in _algorithms([r for r in rows if r["env_id"] == env_id]):
            ok = [r for r in rows if r["env_id"] == env_id and r["preset"] == p and r["status"] == "ok"]
            cells = []
            for k in keys:
                values = [float(r[k]) for r in ok if r.get(k) is not None]
                cells.append(f"{statistics.fmean(values):.1f} (n={len(values)})" if values else "missing")
            lines.append(f"| {env_id} | {p} | " + " | ".join(cells) + " |")
    notes = [f"`{k}`: {text}." for k, text in SCORES.items()]
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def ablation_markdown(rows: list[dict[str, Any]], budget: Budget) -> str:
    """Every preset's score and steps to the threshold (the ablations of Fig. 7 and 8), from the CSV."""
    lines = [
        "| environment | preset | learners | score (mean ± std) | steps to threshold (median, reached) | missing |",
        "|---|---|---|---|---|---|",
    ]
    for env_id in budget.envs:
        for preset in (*ALL_PRESETS, *PEERS):
            ok = [r for r in rows if r["env_id"] == env_id and r["preset"] == preset and r["status"] == "ok"]
            if not ok and not any(r["env_id"] == env_id and r["preset"] == preset for r in rows):
                continue
            scores = [r[budget.score] for r in ok]
            score = "{:.1f} ± {:.1f}".format(*mean_std(scores)) if scores else "missing"
            steps = _steps(ok) if reward_threshold(env_id) is not None else ""
            update = "SB3, 1 process" if preset in PEERS else get_preset(preset).update
            missing = len(budget.seeds_for(env_id)) - len(ok)
            lines.append(f"| {env_id} | {preset} | {update} | {score} | {steps} | {missing} |")
    return "\n".join(lines) + "\n"


#: The groups of environments over which the suite's statistics aggregate
GROUPS: dict[str, tuple[str, ...]] = {"classic control": ("CartPole-v0", *CLASSIC), "MinAtar": MINATAR, "Atari": ATARI}


def _groups(envs: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """The budget's environments by group, and all of them together when they span more than one group."""
    groups = {name: tuple(e for e in envs if e in members) for name, members in GROUPS.items()}
    groups = {name: members for name, members in groups.items() if members}
    return {"all": envs, **groups} if len(groups) > 1 else {"all": envs}


def _algorithms(rows: list[dict[str, Any]]) -> list[str]:
    return [p for p in (*ALL_PRESETS, *PEERS) if any(r["preset"] == p and r["status"] == "ok" for r in rows)]


def normalised_scores(
    rows: list[dict[str, Any]], envs: tuple[str, ...], randoms: dict[str, dict[str, Any]], score: str = "eval_mean"
) -> dict[str, np.ndarray]:
    """
    Every algorithm's normalised final scores, shape (runs, tasks), for those that have runs on every env. rliable
    needs as many runs per task: with fewer seeds on some envs (MinAtar's 3 against 5), every task keeps its
    first ``n`` seeds, ``n`` the fewest.
    """
    scores: dict[str, np.ndarray] = {}
    for p in _algorithms(rows):
        columns = []
        for env_id in envs:
            low, high, _ = normalisation(env_id, rows, randoms, score)
            ok = sorted(
                (r for r in rows if r["env_id"] == env_id and r["preset"] == p and r["status"] == "ok"),
                key=lambda r: r["seed"],
            )
            columns.append([(r[score] - low) / (high - low) for r in ok])
        n = min(len(c) for c in columns)
        if n:
            scores[p] = np.array([c[:n] for c in columns]).T
    return scores


#: Rungs of the ladders that are presets of the paper (the same settings): the harness runs them once, under the
#: paper's names
RUNG_ALIASES: dict[str, str] = {
    "ladder-a3c": "a3c",
    "ladder-std": "a3c-gae",
    "ladder-averaged": "improved-indep",
    "ladder-averaged-fact": "improved-fact",
}


def expand_presets(names: list[str] | tuple[str, ...]) -> list[str]:
    """
    The presets to run: ``ladder`` stands for every rung of both ladders, bottom to top (the shared lower rungs
    once), and an end rung runs under its paper name (:data:`RUNG_ALIASES`); each name once, in order.
    """
    rungs = [p.name for ladder in LADDERS.values() for p in ladder]
    expanded = [n for name in names for n in (rungs if name == "ladder" else [name])]
    return list(dict.fromkeys(RUNG_ALIASES.get(n, n) for n in expanded))


def improvement_pairs(algorithms: list[str], best: str | None) -> list[tuple[str, str, str]]:
    """
    (X, Y, why) for the probabilities of improvement P(X > Y) the report gives: every rung of a ladder over the
    rung below it, every preset over ``a3c``, and the best preset over each SB3 peer (each pair once).
    """
    pairs: dict[tuple[str, str], str] = {}
    for ladder in LADDERS.values():
        for below, rung in itertools.pairwise(ladder):
            x, y = RUNG_ALIASES.get(rung.name, rung.name), RUNG_ALIASES.get(below.name, below.name)
            if x in algorithms and y in algorithms:
                pairs.setdefault((x, y), f"rung: {rung.change}")
    for p in algorithms:
        if p != BASELINE and p not in PEERS and BASELINE in algorithms:
            pairs.setdefault((p, BASELINE), "over standard A3C")
    if best is not None:
        for peer in PEERS:
            if peer in algorithms and peer != best:
                pairs.setdefault((best, peer), "best preset over a peer")
    return [(x, y, why) for (x, y), why in pairs.items()]


def aggregate(rows: list[dict[str, Any]], budget: Budget, randoms: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """
    rliable's IQM, mean, median and optimality gap (stratified bootstrap CIs) of the normalised scores, and
    probabilities of improvement (:func:`improvement_pairs`), for every group of environments (:data:`GROUPS`).
    """
    from rliable import library as rly
    from rliable import metrics

    randoms = randoms or {}
    out: dict[str, Any] = {
        "score": budget.score,
        "normalisation": {
            e: normalisation(e, rows, randoms, budget.score) for e in budget.envs if e in NORMALISATION or e in randoms
        },
        "groups": {},
    }

    def agg(x: np.ndarray) -> np.ndarray:
        return np.array(
            [
                metrics.aggregate_iqm(x),
                metrics.aggregate_mean(x),
                metrics.aggregate_median(x),
                metrics.aggregate_optimality_gap(x),
            ]
        )

    for group, envs in _groups(budget.envs).items():
        scores = normalised_scores(rows, envs, randoms, budget.score)
        entry: dict[str, Any] = {"envs": list(envs), "runs_per_task": {}, "presets": {}, "probability_of_improvement": {}}
        if not scores:
            out["groups"][group] = entry
            continue
        with _seeded_bootstrap():
            point, interval = rly.get_interval_estimates(scores, agg, reps=budget.bootstrap_reps)
        for p in scores:
            entry["runs_per_task"][p] = int(scores[p].shape[0])
            entry["presets"][p] = {
                name: {"point": float(point[p][i]), "ci95": [float(interval[p][0][i]), float(interval[p][1][i])]}
                for i, name in enumerate(("iqm", "mean", "median", "optimality_gap"))
            }
        ours = [p for p in scores if p not in PEERS]
        best = max(ours, key=lambda p: entry["presets"][p]["iqm"]["point"]) if ours else None
        entry["best_preset"] = best
        for x, y, why in improvement_pairs(list(scores), best):
            n = min(len(scores[x]), len(scores[y]))
            key = f"{x},{y}"
            with _seeded_bootstrap():
                prob, prob_ci = rly.get_interval_estimates(
                    {key: (scores[x][:n], scores[y][:n])}, metrics.probability_of_improvement, reps=budget.bootstrap_reps
                )
            entry["probability_of_improvement"][key] = {
                "point": float(prob[key]),
                "ci95": [float(prob_ci[key][0][0]), float(prob_ci[key][1][0])],
                "why": why,
            }
        out["groups"][group] = entry
    # the top-level figures of the first group, as before the suite (the tests and older readers use them)
    first: dict[str, Any] = next(iter(out["groups"].values()), {})
    out["presets"] = first.get("presets", {})
    out["probability_of_improvement"] = first.get("probability_of_improvement", {})
    return out


def aggregate_markdown(agg: dict[str, Any], budget: Budget | None = None) -> str:
    lines: list[str] = []
    for group, entry in agg.get("groups", {}).items():
        if not entry["presets"]:
            continue
        lines += [
            f"### {'All environments' if group == 'all' else group}: {', '.join(entry['envs'])}",
            "",
            "| algorithm | runs per task | IQM (95 % CI) | mean (95 % CI) | median (95 % CI) | optimality gap (95 % CI) |",
            "|---|---|---|---|---|---|",
        ]
        for p, m in entry["presets"].items():
            cells = [
                f"{m[k]['point']:.3f} ({m[k]['ci95'][0]:.3f} to {m[k]['ci95'][1]:.3f})"
                for k in ("iqm", "mean", "median", "optimality_gap")
            ]
            lines.append(f"| {p} | {entry['runs_per_task'][p]} | {' | '.join(cells)} |")
        if entry["probability_of_improvement"]:
            lines += ["", "| P(X > Y) | X | Y | 95 % CI | what X changes |", "|---|---|---|---|---|"]
            for key, v in entry["probability_of_improvement"].items():
                x, y = key.split(",")
                lines.append(f"| {v['point']:.2f} | {x} | {y} | {v['ci95'][0]:.2f} to {v['ci95'][1]:.2f} | {v['why']} |")
        if entry.get("best_preset"):
            lines.append(f"\nBest preset by IQM: `{entry['best_preset']}`.")
        lines.append("")
    norms = agg.get("normalisation", {})
    described = "; ".join(f"{e} ({lo:.1f}, {hi:.1f}: {how})" for e, (lo, hi, how) in norms.items())
    reps = budget.bootstrap_reps if budget is not None else 5000
    lines.append(
        "Scores normalised per environment as (score - random) / (reference - random): "
        f"{described or 'none'}. Fixed: CartPole-v0 (0, 200); Atari random and human scores (Agent57, Badia et al. 2020). "
        f"rliable stratified bootstrap, {reps:,} resamples. Optimality gap: the mean shortfall below a normalised "
        "score of 1 (lower is better)."
    )
    return "\n".join(lines) + "\n"


def collapse_markdown(
    rows: list[dict[str, Any]], budget: Budget, randoms: dict[str, dict[str, Any]], out: Path | None = None
) -> str:
    """
    Runs whose final greedy score ends below :data:`COLLAPSE_FRACTION` of the way from random to the reference,
    each with its last 100 training episodes' mean (the policy as it trained: noise on, actions sampled), read
    from the run's CSV under ``out``: a greedy score below a training mean that is above random is the greedy
    policy's, not a policy that has not learned.

    :param rows: The runs (``runs.csv``)
    :param budget: The budget
    :param randoms: The random policy's scores
    :param out: Results folder with the runs' CSVs; ``None``: greedy scores only
    """

    def training(env_id: str, preset: str, seed: int) -> str:
        csv_file = None if out is None else run_path(out, env_id, preset, seed).with_suffix(".csv")
        episodes = read_episodes_csv(csv_file) if csv_file is not None and run_exists(csv_file) else []
        return f", training {np.mean([e[2] for e in episodes[-100:]]):.1f}" if episodes else ""

    lines = [
        f"| algorithm | runs below {COLLAPSE_FRACTION:.0%} of the way from random to the reference (greedy score"
        f"{', last-100 training mean' if out is not None else ''}) | which |",
        "|---|---|---|",
    ]
    for p in _algorithms(rows):
        bad, total = [], 0
        for env_id in budget.envs:
            low, high, _ = normalisation(env_id, rows, randoms)
            for r in rows:
                if r["env_id"] == env_id and r["preset"] == p and r["status"] == "ok":
                    total += 1
                    if (r["eval_mean"] - low) / (high - low) < COLLAPSE_FRACTION:
                        bad.append(f"{env_id} seed {r['seed']} ({r['eval_mean']:.1f}{training(env_id, p, int(r['seed']))})")
        lines.append(f"| {p} | {len(bad)} of {total} | {', '.join(bad) or '-'} |")
    return "\n".join(lines) + "\n"


def _save(fig: Any, title: str, path: Path) -> Path:
    """Give a figure its title, save it (:func:`save_figure`) and close it."""
    import matplotlib.pyplot as plt

    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def plot_profiles(out: Path, rows: list[dict[str, Any]], budget: Budget, randoms: dict[str, dict[str, Any]]) -> Path | None:
    """rliable's performance profiles (fraction of runs above each normalised score), one panel per group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly

    groups = {g: envs for g, envs in _groups(budget.envs).items() if normalised_scores(rows, envs, randoms)}
    if not groups:
        return None
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 4.2), dpi=110, squeeze=False)
    taus = np.linspace(-0.25, 1.25, 61)
    for ax, (group, envs) in zip(axes[0], groups.items(), strict=True):
        scores = normalised_scores(rows, envs, randoms)
        with _seeded_bootstrap():
            profiles, cis = rly.create_performance_profile(scores, taus, reps=min(budget.bootstrap_reps, 1000))
        for p in scores:
            (line,) = ax.plot(taus, profiles[p], label=p)
            ax.fill_between(taus, cis[p][0], cis[p][1], color=line.get_color(), alpha=0.15)
        ax.set_title(f"{'all environments' if group == 'all' else group} ({len(envs)} tasks)")
        ax.set_xlabel("normalised score τ")
        ax.set_ylabel("fraction of runs with score > τ")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, "Performance profiles (rliable), 95 % stratified bootstrap bands", out / "profiles.png")


def _held(curve: np.ndarray) -> np.ndarray:
    """A curve whose gaps (NaN) hold the last value before them, and 0 (the random policy) before the first one."""
    held = curve.copy()
    last = 0.0
    for i, value in enumerate(held):
        if np.isnan(value):
            held[i] = last
        else:
            last = value
    return held


def plot_sample_efficiency(
    out: Path, rows: list[dict[str, Any]], budget: Budget, randoms: dict[str, dict[str, Any]], points: int = 20
) -> Path | None:
    """
    IQM over runs and tasks of the normalised training return (mean of the last 20 episodes) against the fraction
    of each task's budget, with rliable's stratified bootstrap band; one panel per group. Between episodes a run's
    curve holds its last value, and before its first episode it counts as the random policy (0).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly
    from rliable import metrics

    fractions = np.linspace(0.05, 1.0, points)
    groups = _groups(budget.envs)
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 4.2), dpi=110, squeeze=False)
    drawn = False
    for ax, (group, envs) in zip(axes[0], groups.items(), strict=True):
        curves: dict[str, np.ndarray] = {}
        for p in _algorithms(rows):
            per_task = []
            for env_id in envs:
                low, high, _ = normalisation(env_id, rows, randoms)
                grid = fractions * budget.timesteps[env_id]
                runs = []
                for seed in budget.seeds_for(env_id):
                    csv_file = run_path(out, env_id, p, seed).with_suffix(".csv")
                    if run_exists(csv_file):  # a finished run (its CSV may hold no episode: Freeway's last 2,500 steps)
                        episodes = read_episodes_csv(csv_file)
                        curve = smoothed_curve(episodes, grid) if episodes else np.full(len(grid), np.nan)
                        runs.append(_held((curve - low) / (high - low)))
                per_task.append(runs)
            n = min(len(r) for r in per_task)
            if n:
                curves[p] = np.array([r[:n] for r in per_task]).transpose(1, 0, 2)  # (runs, tasks, points)
        if not curves:
            continue
        drawn = True

        def iqm_curve(x: np.ndarray) -> np.ndarray:
            return np.array([metrics.aggregate_iqm(x[..., i]) for i in range(x.shape[-1])])

        with _seeded_bootstrap():
            point, interval = rly.get_interval_estimates(curves, iqm_curve, reps=min(budget.bootstrap_reps, 500))
        for p in curves:
            (line,) = ax.plot(fractions, point[p], label=f"{p} ({curves[p].shape[0]} runs/task)")
            ax.fill_between(fractions, interval[p][0], interval[p][1], color=line.get_color(), alpha=0.15)
        budgets = sorted({budget.timesteps[e] for e in envs})
        ax.set_xlabel("fraction of the budget (" + ", ".join(f"{b:,}" for b in budgets) + " env steps)")
        ax.set_ylabel("IQM of the normalised training return")
        ax.set_title(f"{'all environments' if group == 'all' else group}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if not drawn:
        plt.close(fig)
        return None
    title = "Sample efficiency: IQM over runs and tasks, 95 % stratified bootstrap band"
    return _save(fig, title, out / "sample_efficiency.png")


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
                for seed in budget.seeds_for(env_id):
                    csv_file = run_path(out, env_id, preset, seed).with_suffix(".csv")
                    if run_exists(csv_file) and (episodes := read_episodes_csv(csv_file)):  # a run may end no episode
                        runs.append(episodes)
                if not runs:
                    continue
                horizon = max(max(e[axis] for e in r) for r in runs)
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
            if ax.get_legend_handles_labels()[0]:  # a preset of the figure may have no run here
                ax.legend(loc="lower right", fontsize=8)
    title = {"fig7": "Fig. 7 style", "fig8": "Fig. 8 style"}.get(name, "Training curves")
    return _save(fig, f"{title}: mean over seeds, 95 % bootstrap band", out / f"{name}.png")


def write_report(
    out: Path,
    budget_name: str,
    budget: Budget,
    rows: list[dict[str, Any]],
    records: list[dict[str, Any]],
    randoms: dict[str, dict[str, Any]],
    agg: dict[str, Any],
    workers: int,
    start: float,
) -> str:
    """
    Write ``OUT/table3.md``: Table III, the ablations, rliable's statistics, the collapsed runs, how the peers
    were built, the runs and the provenance.

    :param out: The results folder
    :param budget_name: The budget's name (``--budget``)
    :param budget: The budget as run (its environments, seeds, env steps and presets)
    :param rows: The runs as read back from ``runs.csv``
    :param records: The runs' records (for the peers' settings)
    :param randoms: The random policy's scores
    :param agg: :func:`aggregate`'s statistics
    :param workers: Learner processes per preset run
    :param start: ``time.perf_counter()`` when the invocation started
    :return: The report's text
    """
    envs, presets, timesteps = budget.envs, budget.presets, budget.timesteps
    table = table3_markdown(rows, budget)
    peers_used = sorted({(r["preset"], r["env_id"], r.get("settings", "")) for r in records if r["preset"] in PEERS})
    info = provenance()
    report = "\n".join(
        [
            f"# Table III, budget `{budget_name}`",
            "",
            "With one learner, standard A3C is A2C (synchronous n-step actor-critic); "
            f"these runs use {workers} learner process(es) per preset run.",
            "",
            table,
            *(["## Three scores", "", scores_markdown(rows, budget)] if any("train_last100" in r for r in rows) else []),
            "## Every preset (Fig. 7 and 8 ablations)",
            "",
            ablation_markdown(rows, budget),
            "## Aggregate statistics (rliable)",
            "",
            aggregate_markdown(agg, budget),
            "## Collapsed runs",
            "",
            collapse_markdown(rows, budget, randoms, out),
            *(
                ["## How the peers were built", "", *(f"- {p} on {e}: {how}" for p, e, how in peers_used), ""]
                if peers_used
                else []
            ),
            "## Runs",
            "",
            f"Presets {', '.join(presets)}; environments {', '.join(envs)}; seeds "
            + "; ".join(f"{e}: {', '.join(map(str, budget.seeds_for(e)))}" for e in envs)
            + "; env steps per run "
            f"{', '.join(f'{e}: {n:,}' for e, n in timesteps.items())}; {workers} learner processes per preset run "
            "(the peers: one). MinAtar's episodes are cut at "
            f"{MINATAR_MAX_EPISODE_STEPS:,} steps. "
            f"Per-run records: `runs/ENV/PRESET/seedN.json` and `.csv`; all runs: `runs.csv`. This invocation took "
            f"{time.perf_counter() - start:.0f} s (finished runs are skipped).",
            "",
            how_it_was_run(info),
        ]
    )
    (out / "table3.md").write_text(report)
    return report


def build_parser() -> argparse.ArgumentParser:
    """The command line (see the module's docstring)."""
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
        default=None,
        help=f"the budget's (the paper's six; medium: a3c, improved-indep and the peers) or any of "
        f"{', '.join(ALL_PRESETS)}, and SB3's {', '.join(PEERS)}; --presets ladder: the ablation ladders",
    )
    parser.add_argument("--envs", nargs="+", default=None, help="subset of the budget's environments")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="replace the budget's seeds (every env)")
    parser.add_argument("--timesteps", type=int, default=None, help="replace the budget's env steps per run")
    parser.add_argument("--workers", type=int, default=2, help="learner processes per run of a preset (K)")
    parser.add_argument("--out", type=Path, default=None, help="results folder (default: benchmarks/results/table3[_BUDGET])")
    parser.add_argument("--reps", type=int, default=None, help="bootstrap resamples of the statistics (default: the budget's)")
    parser.add_argument(
        "--report",
        action="store_true",
        help="write the tables and figures from the runs on disk; run nothing (the rest count as missing)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")

    if args.budget not in BUDGETS:
        parser.error(f"unknown budget {args.budget!r}; accepted: {', '.join(BUDGETS)}")
    budget = BUDGETS[args.budget]
    presets = expand_presets(args.presets or budget.presets)
    for name in presets:
        if name not in ALL_PRESETS and name not in PEERS:
            parser.error(f"unknown preset {name!r}; accepted: ladder, {', '.join(ALL_PRESETS)}, {', '.join(PEERS)}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.reps is not None and args.reps < 10:
        parser.error(f"--reps must be >= 10, got {args.reps}")
    envs = tuple(args.envs) if args.envs else budget.envs
    for env_id in envs:
        if env_id not in ENVIRONMENTS:
            parser.error(f"unknown environment {env_id!r}; accepted: {', '.join(ENVIRONMENTS)}")
    missing_steps = [e for e in envs if args.timesteps is None and e not in budget.timesteps]
    if missing_steps:
        parser.error(f"budget {args.budget!r} has no env steps for {', '.join(missing_steps)}; pass --timesteps")
    seeds = {e: tuple(args.seeds) if args.seeds else budget.seeds_for(e) for e in envs}
    timesteps = {e: args.timesteps or budget.timesteps[e] for e in envs}
    first = seeds[envs[0]]
    budget = Budget(
        envs,
        first,
        timesteps,
        budget.expected,
        args.reps or budget.bootstrap_reps,
        {e: s for e, s in seeds.items() if s != first},
        tuple(presets),
    )
    out = args.out or (
        RESULTS_DIR if args.budget in ("smoke", "quick", "paper") else RESULTS_DIR.with_name(f"table3_{args.budget}")
    )
    out.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    randoms = random_scores(out, envs)
    records = []
    for env_id in envs:
        for preset in presets:
            for seed in seeds[env_id]:
                if args.report:
                    missing = {"env_id": env_id, "preset": preset, "seed": seed, "status": "missing"}
                    record = RunStore(out).load(env_id, preset, seed) or missing
                    records.append(record)
                    continue
                record = do_run(out, env_id, preset, seed, timesteps[env_id], args.workers)
                records.append(record)
                if record["status"] == "ok":
                    print(
                        f"{env_id} {preset:>15} seed {seed}: score {record['eval_mean']:6.1f}, steps to threshold "
                        f"{record['steps_to_threshold']}, {record['wall_s']:.1f} s",
                        flush=True,
                    )
    write_runs_csv(records, out / "runs.csv")
    rows = read_runs_csv(out / "runs.csv")  # the tables come from the CSV, not from memory
    agg = aggregate(rows, budget, randoms)
    (out / "aggregate.json").write_text(json.dumps(agg, indent=1))
    figures = [plot_figure(out, name, tuple(p for p in members if p in presets), budget) for name, members in FIGURES.items()]
    if len(envs) > 1:
        figures += [plot_figure(out, "curves", tuple(presets), budget)]
        figures += [
            f for f in (plot_profiles(out, rows, budget, randoms), plot_sample_efficiency(out, rows, budget, randoms)) if f
        ]
    report = write_report(out, args.budget, budget, rows, records, randoms, agg, args.workers, start)
    print(report)
    print("figures:", ", ".join(str(f) for f in figures))
    return 0 if args.report or all(r["status"] == "ok" for r in records) else 1


if __name__ == "__main__":
    raise SystemExit(main())
