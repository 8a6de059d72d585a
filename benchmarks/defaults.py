"""Constructor defaults, as a new user calls them: NoisyA3C against SB3's A2C and PPO on tasks nobody tuned.

    python -m benchmarks.defaults                           # every task x NoisyA3C, A2C, PPO x 5 seeds (hours)
    python -m benchmarks.defaults --tasks CartPole-v0 --algos NoisyA3C A2C --jobs 2
    python -m benchmarks.defaults ablation                  # the one-change ladder of docs/modules/noisy_a3c.md
    python -m benchmarks.defaults report                    # tables and figures from the runs on disk

Every algorithm is built exactly as ``Algo("...MlpPolicy", env, seed=seed)``: no hyperparameter is passed,
so the table measures the constructor defaults (NoisyA3C's against SB3's). The tasks are CartPole-v0 and
CartPole-v1 with 1 and 8 environments, LunarLander-v3 and MountainCar-v0, at the budgets (and numbers of
environments) of rl-baselines3-zoo's A2C blocks; CartPole-v0 has no zoo block, so it runs at the README's
budget (100k steps, 1 env) and at 150k steps with 8 envs (see ``TASKS``).

Each run writes ``OUT/runs/TASK/ALGO/seedN.json`` (the greedy and the stochastic return of the final policy
over 20 evaluation episodes on a separate env, 100 on LunarLander-v3, the mean of the last 100 training
episodes, the env steps at which that mean first reached the task's threshold, every training episode,
provenance). Finished runs are
skipped when the command is run again, so a long sweep resumes where it stopped; ``--force`` reruns. From
the runs the script writes ``OUT/defaults.md`` (the table, the targets checked), ``OUT/defaults.json`` and
``OUT/defaults.png`` (training return against env steps, mean over seeds with a min-max band).

``ablation`` walks from the paper's settings (NoisyA3C's defaults up to 0.1: GAE lambda 0.95, entropy
0.01, advantages divided by their running RMS, Kaiming noise in both heads) to SB3 A2C's, one change a
step, on the README's example (CartPole-v0, 1 env, 100k steps), and writes ``OUT/ablation.md``;
``--task`` runs chosen steps on another task of the comparison (``OUT/ablation_TASK.md``), e.g.
``python -m benchmarks.defaults ablation --task LunarLander-v3 --rungs defaults+sb3-mu``.

Runs use one torch thread each; ``--jobs`` runs that many at once (the figures are env steps and returns,
not times, so parallel runs do not disturb them).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import time
import traceback
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.core import RunStore, results_dir
from benchmarks.core.figures import save_figure
from sb3_noisy_a3c.parallel.pool import worker_pool

RESULTS_DIR = results_dir("defaults")
EPISODE_HEADER = ("env_steps", "return")  # a run's episodes CSV
ALGOS: tuple[str, ...] = ("NoisyA3C", "A2C", "PPO")
N_EVAL_EPISODES = 20


@dataclass(frozen=True)
class Task:
    """
    One environment setting of the comparison.

    :param name: The task's name in tables and paths
    :param env_id: Gymnasium id
    :param n_envs: Environments (1 means the env id is passed as a string, as in the README)
    :param budget: Env steps per run
    :param threshold: Return at which the mean of the last 100 training episodes counts as solved
    :param source: Where the budget comes from
    :param n_eval_episodes: Episodes of each final evaluation (greedy and sampled)
    """

    name: str
    env_id: str
    n_envs: int
    budget: int
    threshold: float | None
    source: str
    n_eval_episodes: int = N_EVAL_EPISODES


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("CartPole-v0", "CartPole-v0", 1, 100_000, 195.0, "the README's example (rl-zoo has no CartPole-v0 block)"),
        Task("CartPole-v0-8envs", "CartPole-v0", 8, 150_000, 195.0, "issue target: solved within 150k with 8 envs"),
        Task("CartPole-v1", "CartPole-v1", 1, 500_000, 475.0, "rl-zoo a2c.yml CartPole-v1 (5e5)"),
        Task("CartPole-v1-8envs", "CartPole-v1", 8, 500_000, 475.0, "rl-zoo a2c.yml CartPole-v1 (5e5, 8 envs)"),
        # 100 evaluation episodes: the task's returns spread by ~100 between episodes, so 20 rank seeds by luck
        # (and "solved" is defined on a 100-episode mean)
        Task("LunarLander-v3", "LunarLander-v3", 8, 200_000, 200.0, "rl-zoo a2c.yml LunarLander-v3 (2e5, 8 envs)", 100),
        Task("MountainCar-v0", "MountainCar-v0", 16, 1_000_000, -110.0, "rl-zoo a2c.yml MountainCar-v0 (1e6, 16 envs)"),
    )
}


@dataclass(frozen=True)
class Rung:
    """
    One step of the ablation ladder: the previous step's settings with one change.

    :param name: Short label
    :param change: What this step changes, in words
    :param kwargs: NoisyA3C constructor arguments of this step (all of them, not only the change)
    :param policy: Policy name
    """

    name: str
    change: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    policy: str = "NoisyMlpPolicy"


#: The paper's settings, NoisyA3C's constructor defaults up to 0.1
PAPER_SETTINGS: dict[str, Any] = {
    "gae_lambda": 0.95,
    "ent_coef": 0.01,
    "normalize_advantage": "running",
    "policy_kwargs": {"noise_init": "kaiming", "noisy_value_net": True, "mu_init": "noisynet"},
}


def _step(prev: Rung, name: str, change: str, policy: str | None = None, **kwargs: Any) -> Rung:
    merged = {**prev.kwargs, **kwargs}
    if "policy_kwargs" in kwargs:
        merged["policy_kwargs"] = {**prev.kwargs.get("policy_kwargs", {}), **kwargs["policy_kwargs"]}
    return Rung(name, change, merged, policy or prev.policy)


def ablation_ladder() -> list[Rung]:
    """
    The ladder from the paper's settings to SB3 A2C's defaults, one change per step, then branches that
    each change one thing of a named step (``deepmind-init``, from which ``defaults+sb3-mu`` is the defaults, or ``paper``).
    """
    rungs = [Rung("paper", "NoisyA3C with the paper's settings (the defaults up to 0.1)", dict(PAPER_SETTINGS))]
    rungs.append(_step(rungs[-1], "ent-0", "entropy coefficient 0 (A2C's) instead of 0.01", ent_coef=0.0))
    rungs.append(
        _step(
            rungs[-1],
            "adv-raw",
            "advantages as they are (A2C's) instead of / running RMS",
            normalize_advantage=False,
        )
    )
    rungs.append(_step(rungs[-1], "lambda-1", "GAE lambda 1.0 (A2C's) instead of 0.95", gae_lambda=1.0))
    rungs.append(
        _step(
            rungs[-1],
            "deepmind-init",
            "noise initialisation: DeepMind's (sigma 0.017) instead of Kaiming: the defaults until the heads took SB3's means",
            policy_kwargs={"noise_init": "deepmind"},
        )
    )
    defaults = rungs[-1]
    rungs.append(_step(rungs[-1], "no-value-noise", "no noise in the value head", policy_kwargs={"noisy_value_net": False}))
    kwargs = {k: v for k, v in rungs[-1].kwargs.items() if k != "policy_kwargs"}
    rungs.append(Rung("no-noise", "no noise at all (SB3's MlpPolicy and init): SB3 A2C's update", kwargs, "MlpPolicy"))
    # branches: one change each from the step they name
    paper = rungs[0]
    rungs.append(
        _step(paper, "paper+adv-raw", "from paper: advantages as they are (entropy 0.01 kept)", normalize_advantage=False)
    )
    rungs.append(
        _step(
            defaults, "defaults+batch", "from deepmind-init: per-batch z-score of the advantages", normalize_advantage="batch"
        )
    )
    rungs.append(
        _step(
            defaults,
            "defaults+step-noise",
            "from deepmind-init: a new noise draw before every env step",
            noise_resample="step",
        )
    )
    rungs.append(
        _step(
            defaults,
            "defaults+sigma-4",
            "from deepmind-init: noise scale x4 (sigma 0.068 instead of 0.017)",
            policy_kwargs={"sigma_init": 0.068},
        )
    )
    rungs.append(
        _step(
            defaults,
            "defaults+fact",
            "from deepmind-init: factorised noise (NoisyNet-A3C's choice, sigma 0.5 / sqrt(inputs)) instead of independent",
            policy_kwargs={"noise_type": "factorized"},
        )
    )
    rungs.append(
        _step(
            defaults,
            "defaults+sb3-mu",
            "from deepmind-init: the heads' mean weights from SB3's orthogonal init (action gain 0.01, value 1): the defaults",
            policy_kwargs={"mu_init": "sb3"},
        )
    )
    rungs.append(
        _step(
            defaults,
            "defaults+lin-lr",
            "from deepmind-init: the learning rate decays linearly from 7e-4 to 0 over the call to learn()",
            learning_rate="lin_7e-4",  # rl-zoo's notation, read by the package's YAML parser
        )
    )
    sb3_mu = next(r for r in rungs if r.name == "defaults+sb3-mu")
    rungs.append(
        _step(
            sb3_mu,
            "sb3-mu+no-value-noise",
            "from defaults+sb3-mu (the defaults): no noise in the value head",
            policy_kwargs={"noisy_value_net": False},
        )
    )
    return rungs


def run_path(out: Path, task: str, algo: str, seed: int) -> Path:
    """A run's record (loose or packed, :class:`~benchmarks.core.RunStore`)."""
    return RunStore(out).record_path(task, algo, seed)


def build(algo: str, task: Task, seed: int, rung: Rung | None = None) -> Any:
    """
    The model as a new user builds it: the algorithm's constructor with the policy name, the env and the seed.

    :param algo: ``NoisyA3C``, ``A2C``, ``PPO``, or ``ablation`` (with ``rung``)
    :param task: The task
    :param seed: Seed of the env and the model
    :param rung: The ablation step (its keyword arguments go to NoisyA3C)
    """
    from stable_baselines3 import A2C, PPO
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_noisy_a3c import NoisyA3C
    from sb3_noisy_a3c.common.hyperparams import parse_value

    env: Any = task.env_id if task.n_envs == 1 else make_vec_env(task.env_id, n_envs=task.n_envs, seed=seed)
    if rung is not None:
        kwargs = {key: parse_value(key, value) for key, value in rung.kwargs.items() if key != "policy_kwargs"}
        return NoisyA3C(rung.policy, env, seed=seed, policy_kwargs=rung.kwargs.get("policy_kwargs"), **kwargs)
    if algo == "NoisyA3C":
        return NoisyA3C("NoisyMlpPolicy", env, seed=seed)
    if algo == "A2C":
        return A2C("MlpPolicy", env, seed=seed)
    if algo == "PPO":
        return PPO("MlpPolicy", env, seed=seed)
    raise ValueError(f"Unknown algorithm {algo!r}; accepted: {', '.join(ALGOS)}")


def do_run(out: Path, task_name: str, algo: str, seed: int, rung: Rung | None = None) -> dict[str, Any]:
    """
    Train one model, evaluate it and write its record (a record with the error if it failed).

    :param out: Output folder
    :param task_name: Key of :data:`TASKS`
    :param algo: Algorithm name (or the rung's name for the ablation)
    :param seed: Seed
    :param rung: Ablation step, if any
    """
    import torch as th
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    from sb3_noisy_a3c.common.callbacks import EpisodeRecorder
    from sb3_noisy_a3c.common.provenance import provenance
    from sb3_noisy_a3c.evaluation import evaluate_noise_per_episode
    from sb3_noisy_a3c.policies import NoisyActorCriticPolicy

    warnings.filterwarnings("ignore", message=".*is out of date.*")
    th.set_num_threads(1)
    task = TASKS[task_name]
    origin = provenance()  # the code the run starts from, not what the tree holds when it ends
    record: dict[str, Any] = {"task": task_name, "env_id": task.env_id, "algo": algo, "seed": seed, "budget": task.budget}
    if rung is not None:
        record["rung"] = {"name": rung.name, "change": rung.change, "kwargs": rung.kwargs, "policy": rung.policy}
    try:
        model = build(algo, task, seed, rung)
        recorder = EpisodeRecorder(task.threshold, window=100, stop=False)
        start = time.perf_counter()
        model.learn(task.budget, callback=recorder)
        wall = time.perf_counter() - start
        eval_env = make_vec_env(task.env_id, n_envs=1, seed=10_000 + seed)
        n_eval = task.n_eval_episodes
        greedy = evaluate_policy(model, eval_env, n_eval, deterministic=True, return_episode_rewards=True)[0]
        sampled = evaluate_policy(model, eval_env, n_eval, deterministic=False, return_episode_rewards=True)[0]
        if isinstance(model.policy, NoisyActorCriticPolicy):
            # after the two above, so that they are the same evaluations as in the runs before it existed
            per_episode = evaluate_noise_per_episode(model, eval_env, n_eval, return_episode_rewards=True)[0]
            record["sampled_per_episode"] = float(np.mean(per_episode))
        returns = [e[2] for e in recorder.episodes]
        record.update(
            timesteps=model.num_timesteps,
            wall_s=wall,
            greedy=float(np.mean(greedy)),
            greedy_std=float(np.std(greedy)),
            n_eval_episodes=n_eval,
            sampled=float(np.mean(sampled)),
            last100=float(np.mean(returns[-100:])) if returns else math.nan,
            steps_to_threshold=recorder.solved_at,
            provenance=origin,
        )
        episodes: list[list[float]] | None = [[e[0], e[2]] for e in recorder.episodes]
    except Exception as exc:  # a crash is recorded, reported as missing, and rerun next time
        record.update(error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
        episodes = None
    RunStore(out).save(record, task_name, algo, seed, episodes=episodes, header=EPISODE_HEADER, indent=None)
    return {**record, "episodes": episodes or []}


def _job(args: tuple[Path, str, str, int, Rung | None]) -> dict[str, Any]:
    return do_run(*args)


def run_all(jobs: Sequence[tuple[Path, str, str, int, Rung | None]], n_jobs: int, force: bool) -> None:
    """Run the jobs whose record is missing (or failed), ``n_jobs`` at a time, printing one line per run."""
    todo = []
    for job in jobs:
        if not force and RunStore(job[0]).finished(*job[1:4]) is not None:
            continue
        todo.append(job)
    print(f"{len(jobs) - len(todo)} of {len(jobs)} runs on disk; running {len(todo)}", flush=True)
    with worker_pool(n_jobs, maxtasksperchild=1) as pool:
        for r in pool.imap_unordered(_job, todo):
            if "error" in r:
                print(f"{r['task']:>18} {r['algo']:>15} seed {r['seed']}: FAILED {r['error']}", flush=True)
            else:
                print(
                    f"{r['task']:>18} {r['algo']:>15} seed {r['seed']}: greedy {r['greedy']:7.1f}, sampled "
                    f"{r['sampled']:7.1f}, last-100 {r['last100']:7.1f}, solved at {r['steps_to_threshold']} "
                    f"({r['wall_s']:.0f} s)",
                    flush=True,
                )


def load_runs(out: Path) -> list[dict[str, Any]]:
    """Every finished run under ``out/runs`` (loose or packed), with its episodes as (env steps, return) pairs."""
    store = RunStore(out)
    runs = [r for r in store.records() if r["status"] == "ok"]
    return [{**r, "episodes": [[e[0], e[1]] for e in store.episodes(r["task"], r["algo"], r["seed"])]} for r in runs]


def _fmt_steps(values: Sequence[int | None], budget: int) -> str:
    reached = [v for v in values if v is not None]
    if not reached:
        return f"not reached (0/{len(values)})"
    # runs that never reached it count as the budget in the median
    median = statistics.median([v if v is not None else budget for v in values])
    return f"{median / 1000:,.1f}k ({len(reached)}/{len(values)})"


def _sampled_per_episode(run: dict[str, Any]) -> float | None:
    """The stochastic return with a noise draw per episode; a policy without noise has no draw to renew, so
    its sampled return is that figure; None for a noisy run made before the measure existed."""
    if "sampled_per_episode" in run:
        return float(run["sampled_per_episode"])
    if run["algo"] in ("A2C", "PPO"):
        return float(run["sampled"])
    noisy = run.get("rung", {}).get("policy", "NoisyMlpPolicy").startswith("Noisy")
    return None if noisy else float(run["sampled"])


def summarise(runs: list[dict[str, Any]], tasks: Sequence[str], algos: Sequence[str]) -> dict[str, Any]:
    """Per task and algorithm: the seeds' greedy, sampled and last-100 returns and the steps to the threshold."""
    out: dict[str, Any] = {}
    for task in tasks:
        for algo in algos:
            rs = sorted((r for r in runs if r["task"] == task and r["algo"] == algo), key=lambda r: r["seed"])
            if not rs:
                continue
            out.setdefault(task, {})[algo] = {
                "seeds": [r["seed"] for r in rs],
                "greedy": [r["greedy"] for r in rs],
                "sampled": [r["sampled"] for r in rs],
                "sampled_per_episode": [_sampled_per_episode(r) for r in rs],
                "last100": [r["last100"] for r in rs],
                "steps_to_threshold": [r["steps_to_threshold"] for r in rs],
                "commits": sorted({r["provenance"]["commit"] for r in rs}),
            }
    return out


def check_targets(summary: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """The targets of the comparison, each with whether it holds and the figures behind it."""
    checks = []
    readme = summary.get("CartPole-v0", {}).get("NoisyA3C")
    if readme:
        ok = sum(g >= 195 for g in readme["greedy"])
        checks.append(
            (
                "README example: greedy >= 195 on every seed at 100k",
                ok == len(readme["greedy"]),
                f"{ok}/{len(readme['greedy'])} seeds",
            )
        )
    eight = summary.get("CartPole-v0-8envs", {})
    if "NoisyA3C" in eight and "A2C" in eight:
        budget = TASKS["CartPole-v0-8envs"].budget
        med = {
            a: statistics.median([s if s is not None else budget for s in eight[a]["steps_to_threshold"]])
            for a in ("NoisyA3C", "A2C")
        }
        missed = sum(s is None for s in eight["NoisyA3C"]["steps_to_threshold"])
        checks.append(
            (
                "8-env CartPole-v0: median steps to 195 <= A2C's, every seed within 150k",
                med["NoisyA3C"] <= med["A2C"] and missed == 0,
                f"NoisyA3C {med['NoisyA3C']:,.0f} vs A2C {med['A2C']:,.0f}, {missed} seeds not reached",
            )
        )
    for task, algos in summary.items():
        if "NoisyA3C" in algos and "A2C" in algos:
            # the final policy, greedy and sampled (one draw, and a draw per episode); the training mean is
            # shown beside them, not a target
            for metric in ("greedy", "sampled", "sampled_per_episode", "last100"):
                measured = [v for v in algos["NoisyA3C"].get(metric, []) if v is not None]
                if not measured:
                    continue
                worst_a2c = min(algos["A2C"][metric])
                worst = min(measured)
                label = f"{task}: every NoisyA3C seed >= A2C's worst seed ({metric.replace('_', ' ')})"
                if len(measured) < len(algos["NoisyA3C"][metric]):
                    label += f", {len(measured)} of {len(algos['NoisyA3C'][metric])} seeds measured"
                checks.append(
                    (
                        label if metric != "last100" else f"(not a target) {label}",
                        worst >= worst_a2c,
                        f"NoisyA3C worst {worst:.1f}, A2C worst {worst_a2c:.1f}",
                    )
                )
    return checks


def _eval_exceptions(summary: dict[str, Any]) -> str:
    other = [f"{TASKS[t].n_eval_episodes} on {t}" for t in summary if TASKS[t].n_eval_episodes != N_EVAL_EPISODES]
    return ", ".join(other) if other else "on every task"


def _fmt_returns(values: Sequence[float | None]) -> str:
    measured = [v for v in values if v is not None]
    if not measured:
        return "-"
    missing = "" if len(measured) == len(values) else f" ({len(measured)} of {len(values)} seeds)"
    return f"{statistics.fmean(measured):.1f} [{min(measured):.1f}, {max(measured):.1f}]{missing}"


def report_markdown(summary: dict[str, Any], checks: list[tuple[str, bool, str]], runs: list[dict[str, Any]]) -> str:
    lines = [
        "# Constructor defaults: NoisyA3C, SB3 A2C and SB3 PPO as a new user calls them",
        "",
        '`Algo("MlpPolicy" or "NoisyMlpPolicy", env, seed=s).learn(budget)`, nothing else passed. Returns: mean over '
        f"seeds [worst, best]; greedy = deterministic actions ({N_EVAL_EPISODES} episodes on a separate env, "
        f"{_eval_exceptions(summary)}; NoisyA3C "
        "acts on the mean weights), sampled = stochastic actions (NoisyA3C: with its last noise draw for every "
        "episode), per-episode draw = stochastic actions, NoisyA3C with a new noise draw for each episode "
        "(`evaluate_noise_per_episode`; A2C and PPO have no noise, so it is their sampled return; - where not "
        "measured), last-100 = "
        "mean of the last 100 training episodes. Steps: median env steps until the last-100 mean first reached the "
        "threshold (runs that never did count as the budget; reached/runs).",
        "",
        "| task | envs | budget | threshold | algorithm | greedy | sampled | per-episode draw | last-100 | "
        "steps to threshold |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for task_name, algos in summary.items():
        task = TASKS[task_name]
        for algo, s in algos.items():
            lines.append(
                f"| {task_name} | {task.n_envs} | {task.budget / 1000:,.0f}k | {task.threshold:g} | {algo} | "
                f"{_fmt_returns(s['greedy'])} | {_fmt_returns(s['sampled'])} | "
                f"{_fmt_returns(s['sampled_per_episode'])} | {_fmt_returns(s['last100'])} | "
                f"{_fmt_steps(s['steps_to_threshold'], task.budget)} |"
            )
    lines += ["", "## Per seed (greedy return)", "", "| task | algorithm | " + " | ".join(["seeds"]) + " |", "|---|---|---|"]
    for task_name, algos in summary.items():
        for algo, s in algos.items():
            per_seed = ", ".join(f"{seed}: {g:.1f}" for seed, g in zip(s["seeds"], s["greedy"], strict=True))
            lines.append(f"| {task_name} | {algo} | {per_seed} |")
    lines += ["", "## Targets", "", "| target | holds | figures |", "|---|---|---|"]
    lines += [f"| {name} | {'yes' if ok else 'NO'} | {fig} |" for name, ok, fig in checks]
    lines += ["", "## Budgets", ""]
    lines += [f"- {t.name}: {t.budget:,} steps, {t.n_envs} env(s); {t.source}" for t in TASKS.values() if t.name in summary]
    commits = sorted({r["provenance"]["commit"] for r in runs})
    prov = runs[0]["provenance"] if runs else {}
    lines += [
        "",
        "## How it was run",
        "",
        f"- command: `python -m benchmarks.defaults` (per run: `{prov.get('command', '')}`)",
        f"- commits: {', '.join(f'`{c}`' for c in commits)}",
        "- NoisyA3C's constructor defaults at its runs' commits equal the ablation's "
        f"{defaults_rung(sorted({r['provenance']['commit'] for r in runs if r['algo'] == 'NoisyA3C'}))}",
        f"- machine: `{prov.get('machine', '')}`, one torch thread per run",
        f"- versions: torch `{prov.get('torch', '')}`, stable-baselines3 `{prov.get('stable_baselines3', '')}`, "
        f"gymnasium `{prov.get('gymnasium', '')}`",
        f"- dates: {min(r['provenance']['date'] for r in runs) if runs else ''} to "
        f"{max(r['provenance']['date'] for r in runs) if runs else ''}",
    ]
    return "\n".join(lines) + "\n"


def plot(runs: list[dict[str, Any]], tasks: Sequence[str], algos: Sequence[str], path: Path, title: str) -> Path:
    """Training return against env steps, one panel per task: mean over seeds, min-max band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    from sb3_noisy_a3c.report import smoothed_curve

    tasks = [t for t in tasks if any(r["task"] == t for r in runs)]
    if not tasks:
        return path  # nothing to draw: no figure
    cols = min(3, len(tasks))
    rows = math.ceil(len(tasks) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.6 * rows), dpi=110, squeeze=False)
    for ax, task_name in zip(axes.flat, tasks, strict=False):
        task = TASKS[task_name]
        grid = np.linspace(0, task.budget, 200)
        for i, algo in enumerate(algos):
            rs = [r for r in runs if r["task"] == task_name and r["algo"] == algo]
            if not rs:
                continue
            curves = np.array([smoothed_curve([(s, 0.0, ret, 0) for s, ret in r["episodes"]], grid) for r in rs])
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, low, high = np.nanmean(curves, 0), np.nanmin(curves, 0), np.nanmax(curves, 0)
            color = f"C{i}"
            ax.plot(grid, mean, color=color, label=f"{algo} ({len(rs)} seeds)")
            ax.fill_between(grid, low, high, color=color, alpha=0.15)
        if task.threshold is not None:
            ax.axhline(task.threshold, color="grey", linestyle="--", linewidth=0.8)
        ax.set_title(f"{task_name} ({task.n_envs} env{'s' if task.n_envs > 1 else ''})", fontsize=10)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:g}k"))
        ax.set_xlabel("env steps")
        ax.set_ylabel("training return (rolling 20)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[len(tasks) :]:
        ax.axis("off")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)
    plt.close(fig)
    return path


def report(out: Path) -> str:
    """Write ``defaults.{md,json,png}`` from the comparison's runs on disk."""
    runs = [r for r in load_runs(out) if r["algo"] in ALGOS]
    summary = summarise(runs, list(TASKS), ALGOS)
    checks = check_targets(summary)
    text = report_markdown(summary, checks, runs)
    (out / "defaults.md").write_text(text)
    (out / "defaults.json").write_text(json.dumps({"summary": summary, "targets": checks}, indent=1))
    title = "Constructor defaults: training return (mean over seeds, min-max band)"
    plot(runs, list(TASKS), ALGOS, out / "defaults.png", title)
    return text


def ablation_report(out: Path) -> str:
    """Write ``ablation.{md,png}`` (CartPole-v0) and ``ablation_TASK.{md,png}`` (other tasks) from the runs on disk."""
    rungs = ablation_ladder()
    runs = [r for r in load_runs(out) if "rung" in r]
    if not runs:
        return f"no ablation runs in {out}"
    texts = []
    for task_name in ["CartPole-v0", *sorted({r["task"] for r in runs} - {"CartPole-v0"})]:
        texts.append(_ablation_task_report(out, rungs, [r for r in runs if r["task"] == task_name], task_name))
    return "\n".join(texts)


#: The commits that changed NoisyA3C's constructor defaults, newest first, with the rung those defaults equal
DEFAULTS_HISTORY: tuple[tuple[str, str], ...] = (("0753732", "defaults+sb3-mu"), ("a9c7875", "deepmind-init"))


def defaults_rung(commits: Sequence[str]) -> str:
    """
    The ablation rung that NoisyA3C's constructor defaults equal at the commits a comparison's runs name
    (from :data:`DEFAULTS_HISTORY`, asked of git), or a sentence saying it is not known.

    :param commits: The runs' commits (``-dirty`` allowed)
    """
    names = set()
    for commit in commits:
        name = "paper"
        for change, rung in DEFAULTS_HISTORY:
            ask = ["git", "merge-base", "--is-ancestor", change, commit.removesuffix("-dirty")]
            try:
                done = subprocess.run(ask, cwd=Path(__file__).resolve().parent, capture_output=True, check=False)
            except OSError:
                return "the defaults of their commits"
            if done.returncode not in (0, 1):  # 128: a commit git does not know
                return "the defaults of their commits"
            if done.returncode == 0:
                name = rung
                break
        names.add(name)
    return " / ".join(f"`{n}`" for n in sorted(names)) if names else "the defaults of their commits"


def _ablation_task_report(out: Path, rungs: list[Rung], runs: list[dict[str, Any]], task_name: str) -> str:
    task = TASKS[task_name]
    summary = summarise(runs, [task_name], [r.name for r in rungs]).get(task_name, {})
    thr = task.threshold
    comparison = summarise(load_runs(out), [task_name], ["NoisyA3C", "A2C"]).get(task_name, {})
    if task_name == "CartPole-v0":
        intro = (
            'CartPole-v0, 1 env, 100k steps (the README\'s example), `NoisyA3C(policy, "CartPole-v0", seed=s, **step)`; '
            "each row changes one thing from the row above (the branches: from the step they name)."
        )
        shown = rungs
    else:
        intro = (
            f"{task_name}, {task.n_envs} env(s), {task.budget:,} steps, `NoisyA3C(policy, env, seed=s, **step)`: the "
            "steps of the ladder run on this task (each changes one thing from the step it names), beside the "
            "comparison's NoisyA3C (the constructor defaults of its commits, = "
            f"{defaults_rung(comparison.get('NoisyA3C', {}).get('commits', []))}) and A2C runs."
        )
        shown = [r for r in rungs if r.name in summary]
    lines = [
        "# Ablation: from the paper's settings to SB3 A2C's defaults, one change per step",
        "",
        intro + " Returns: mean over seeds [worst, best].",
        "",
        f"| step | change | greedy | sampled | last-100 | seeds with greedy >= {thr:g} | steps to {thr:g} |",
        "|---|---|---|---|---|---|---|",
    ]

    def row(name: str, change: str, s: dict[str, Any]) -> str:
        good = sum(g >= (thr if thr is not None else math.inf) for g in s["greedy"])
        return (
            f"| {name} | {change} | {_fmt_returns(s['greedy'])} | {_fmt_returns(s['sampled'])} | "
            f"{_fmt_returns(s['last100'])} | {good}/{len(s['greedy'])} | {_fmt_steps(s['steps_to_threshold'], task.budget)} |"
        )

    for rung in shown:
        s = summary.get(rung.name)
        lines.append(row(rung.name, rung.change, s) if s else f"| {rung.name} | {rung.change} | not run | | | | |")
    for algo, call in (("NoisyA3C", '"NoisyMlpPolicy"'), ("A2C", '"MlpPolicy"')):
        if algo in comparison and not (algo == "NoisyA3C" and task_name == "CartPole-v0"):
            label = f"SB3 {algo}" if algo == "A2C" else algo
            lines.append(row(label, f"`{algo}({call}, env, seed=s)`, from the comparison", comparison[algo]))
    lines += ["", "## Settings of each step", ""]
    lines += [f"- {r.name}: `{r.policy}`, `{r.kwargs}`" for r in shown]
    if runs:
        extra = "" if task_name == "CartPole-v0" else f" --task {task_name} --rungs {' '.join(summary)}"
        lines += [
            "",
            "## How it was run",
            "",
            f"- command: `python -m benchmarks.defaults ablation{extra}`",
            f"- seeds: {', '.join(str(x) for x in sorted({r['seed'] for r in runs}))}",
            f"- commits: {', '.join(f'`{c}`' for c in sorted({r['provenance']['commit'] for r in runs}))}",
            f"- machine: `{runs[0]['provenance']['machine']}`, one torch thread per run",
        ]
    text = "\n".join(lines) + "\n"
    stem = "ablation" if task_name == "CartPole-v0" else f"ablation_{task_name}"
    (out / f"{stem}.md").write_text(text)
    a2c_runs = [r for r in load_runs(out) if r["task"] == task_name and r["algo"] == "A2C"]
    plot(
        [{**r, "algo": r["rung"]["name"]} for r in runs] + a2c_runs,
        [task_name],
        [r.name for r in shown] + ["A2C"],
        out / f"{stem}.png",
        f"Ablation on {task_name}",
    )
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", nargs="?", default="compare", choices=("compare", "ablation", "report"))
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS), help="tasks to run")
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS, help="algorithms to run")
    parser.add_argument("--rungs", nargs="+", default=None, help="ablation steps to run (default: all)")
    parser.add_argument(
        "--task", default="CartPole-v0", choices=list(TASKS), help="task of the ablation (default CartPole-v0)"
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4], help="seeds (default 0-4)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at once, one torch thread each (default 2)")
    parser.add_argument("--force", action="store_true", help="rerun runs already on disk")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help=f"output folder (default {RESULTS_DIR})")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.command == "compare":
        # the cheap tasks first, so that an interrupted sweep leaves whole tasks behind
        jobs = [(args.out, t, a, s, None) for t in args.tasks for a in args.algos for s in args.seeds]
        run_all(jobs, args.jobs, args.force)
    elif args.command == "ablation":
        rungs = ablation_ladder()
        names = [r.name for r in rungs]
        unknown = set(args.rungs or []) - set(names)
        if unknown:
            parser.error(f"unknown ablation steps {sorted(unknown)}; accepted: {', '.join(names)}")
        chosen = [r for r in rungs if args.rungs is None or r.name in args.rungs]
        run_all([(args.out, args.task, r.name, s, r) for r in chosen for s in args.seeds], args.jobs, args.force)
    if args.command in ("ablation", "report"):
        print(ablation_report(args.out))
    if args.command in ("compare", "report"):
        print(report(args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
