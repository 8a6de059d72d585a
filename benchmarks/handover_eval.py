"""The handover per operator behaviour and per cup and camera condition, for the scripted controller and trained
agents, on the same seeded episodes of ``robot_envs/CupHandover-v1`` (or v0).

Metrics as in HandoverSim (NVlabs/handover-sim): success, mean accumulated time of the successful episodes, hand
contact, drop, timeout, safety stop; plus time to grasp, peak contact force, the pull-back's opening delay and who
holds the cup at the end (:func:`robot_envs.metrics.behaviour_metrics`). Success is the task's: the operator
has let go and the robot holds the cup alone.

    python -m benchmarks.handover_eval run --episodes 100                                   # scripted, every behaviour
    python -m benchmarks.handover_eval run --episodes 100 --behaviours on_cue --conditions left red-cup look-alikes
    python -m benchmarks.handover_eval run --episodes 100 --controllers benchmarks/results/handover_rl/v1_noisy_ppo
    python -m benchmarks.handover_eval report                                              # tables and figure again

A cell is (controller, operator behaviour, condition). The behaviours are
:data:`~robot_envs.episode.OPERATOR_BEHAVIOURS`; the conditions are those of Table II
(:data:`robot_envs.settings.CONDITIONS`: the cameras ``right`` (the default scene), ``left`` and ``oblique``, the
``red-cup`` and ``blue-cup``, the black cup with ``look-alikes`` in view, the red cup with red ones), each put into
the task's default episode (camera, cup and objects in view; everything else the env's default). A controller is
``scripted`` (the stepped servo's automatic mode, Eq. 7, on the env's own episode), ``proportional`` (v1 only: the
velocity toward the observed grasp point, :class:`ProportionalPolicy`, a reference without learning) or a training
run's folder (its
``model.zip`` and ``training.json``, as ``benchmarks.handover_rl train`` writes them; the agent acts
deterministically: the mean action on the noisy layers' mean weights) or such a folder with ``+sampled`` appended
(the agent acts as in training: the noisy layers' noise drawn at the episode's start and every ``n_steps``, the
Gaussian action sampled; seeded by the episode's seed). Seeds 1000.. are never used in training.

Every episode is appended to ``OUT/episodes.jsonl`` as it ends, with the index of its run's provenance in
``OUT/runs.json``; a run skips the cells' seeds already there, so an interrupted run goes on where it stopped and
a later run adds cells; ``--rerun`` runs the named cells again after a change of the controller (their earlier
episodes move to ``OUT/episodes.superseded.jsonl``, the report names the run of every cell). ``--jobs N`` runs
N episodes at once in worker processes. ``report`` (also run at the end of ``run``) writes
``OUT/evaluation.{json,md,png}``. Default OUT: benchmarks/results/handover_eval/<task>.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.core import fmt, results_dir
from benchmarks.core.figures import save_figure
from benchmarks.core.handover import ALGO_NAMES, ENVS, EVAL_SEED, algo_class, load_training
from benchmarks.core.store import log_text, take_out
from robot_envs.episode import OPERATOR_BEHAVIOURS, HandoverEpisode, check_behaviour
from robot_envs.gym_env import (
    V2_OBS_LAYOUT,
    VELOCITY_OBS_LAYOUT,
    CupHandoverEnv,
    CupHandoverEnvConfig,
    CupHandoverV2Env,
    CupHandoverV2EnvConfig,
    CupHandoverVelocityEnv,
    CupHandoverVelocityEnvConfig,
    HandoverEnvBase,
)
from robot_envs.metrics import PEAK_LIMIT_N, TARGETS, behaviour_metrics, episode_row, target_met
from robot_envs.settings import CONDITIONS, episode_for
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.parallel.pool import worker_pool

RESULTS = results_dir("handover_eval")
SCRIPTED = "scripted"
#: v1 and v2: the reference velocity policy :class:`ProportionalPolicy` (no learning), within the robot's own limits
PROPORTIONAL = "proportional"
#: v2 only: :class:`FeedForwardPolicy`, the proportional policy with the cup's estimated velocity fed forward
FEED_FORWARD = "feed-forward"
#: The controllers that set velocities, and the tasks each runs on
VELOCITY_CONTROLLERS: dict[str, tuple[str, ...]] = {PROPORTIONAL: ("v1", "v2"), FEED_FORWARD: ("v2",)}
#: Appended to a run's folder: the agent samples its actions as in training (:func:`run_episode`)
SAMPLED = "+sampled"
DEFAULT_CONDITION = "right"
#: What the RL agents must reach on the default scene with the on-cue operator
RL_TARGET = {"success_rate": 0.95, "time_to_grasp_ratio": 0.8}


def make_env(task: str, condition: str) -> HandoverEnvBase:
    """The task's env with the condition's scene (:func:`episode_for`)."""
    episode = episode_for(task, condition)
    if task == "v2":
        return CupHandoverV2Env(CupHandoverV2EnvConfig(episode=episode))
    if task == "v1":
        return CupHandoverVelocityEnv(CupHandoverVelocityEnvConfig(episode=episode))
    return CupHandoverEnv(CupHandoverEnvConfig(episode=episode))


class ProportionalPolicy:
    """
    CupHandover-v1's reference policy, without learning: the velocity is the observed error (the pipeline's grasp point
    minus the grip site, servo axes) divided by ``full_speed_at``, clipped to the action's +-1, and zero while no cup
    is perceived. It runs straight at the grasp point, and the robot's own limits (separation, the approach funnel,
    the touch) shape the rest: what the task allows a policy that knows nothing of it.

    :param config: The env's config (the observation's scale)
    :param full_speed_at: The error (m) at which an axis commands full speed
    """

    def __init__(self, config: CupHandoverVelocityEnvConfig, full_speed_at: float = 0.02) -> None:
        self.scale = config.error_scale / full_speed_at
        self.found = VELOCITY_OBS_LAYOUT["found"][0]
        self.error = slice(*VELOCITY_OBS_LAYOUT["error"])

    def predict(self, observation: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3's ``predict``: the action for one observation."""
        if observation[self.found] < 0.5:
            return np.zeros(3, dtype=np.float32), None
        return np.clip(observation[self.error] * self.scale, -1.0, 1.0).astype(np.float32), None


class FeedForwardPolicy(ProportionalPolicy):
    """
    CupHandover-v2's strongest hand-written reference: :class:`ProportionalPolicy` aimed where the cup will be, with
    the cup's estimated velocity fed forward. The target is the observed grasp point moved ahead by the estimate's
    velocity times ``lead`` (the perception's latency and the arm's lag behind its set-point), and the command adds
    that velocity, so that a cup moving steadily is followed without a standing error.

    :param config: The env's config (the observation's scales)
    :param full_speed_at: The error (m) at which an axis commands full speed
    :param lead: How far ahead (s) the target is taken along the cup's estimated velocity
    """

    def __init__(self, config: CupHandoverV2EnvConfig, full_speed_at: float = 0.02, lead: float = 0.3) -> None:
        super().__init__(config, full_speed_at)
        self.velocity = slice(*V2_OBS_LAYOUT["cup_velocity"])
        self.ahead = lead * config.max_speed / config.error_scale  # a velocity of 1 (max_speed) in error units

    def predict(self, observation: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3's ``predict``: the action for one observation."""
        if observation[self.found] < 0.5:
            return np.zeros(3, dtype=np.float32), None
        velocity = observation[self.velocity]
        error = observation[self.error] + velocity * self.ahead
        return np.clip(error * self.scale + velocity, -1.0, 1.0).astype(np.float32), None


def agent_folder(controller: str) -> tuple[Path, bool]:
    """An agent controller's run folder and whether it samples its actions (``+sampled``)."""
    sampled = controller.endswith(SAMPLED)
    return Path(controller[: -len(SAMPLED)] if sampled else controller), sampled


def controller_name(controller: str) -> str:
    """``scripted``, or an agent's label from its run folder: ``NoisyPPO v1_noisy_ppo (seed 0)``, ``..., sampled``."""
    if controller in (SCRIPTED, *VELOCITY_CONTROLLERS):
        return controller
    folder, sampled = agent_folder(controller)
    _, training = load_training(folder)
    if training is None:  # no training.json here (another working directory): the folder's name says what it is
        return folder.name + (", sampled" if sampled else "")
    algo = training.get("algo", "noisy_a3c")
    seed = f" (seed {training['seed']})" if "seed" in training else ""
    return f"{ALGO_NAMES.get(algo, algo)} {folder.name}{seed}" + (", sampled" if sampled else "")


def check_controller(controller: str, task: str = "v1") -> None:
    """
    A ValueError unless ``controller`` is ``scripted``, ``proportional`` (v1 only) or a folder with a ``model.zip``
    (``+sampled`` appended or not).
    """
    if controller in VELOCITY_CONTROLLERS:
        tasks = VELOCITY_CONTROLLERS[controller]
        if task not in tasks:
            raise ValueError(f"controller {controller!r} sets velocities: it runs on task {' and '.join(tasks)}, not {task!r}")
        return
    if controller != SCRIPTED and not (agent_folder(controller)[0] / "model.zip").is_file():
        raise ValueError(
            f"controller {controller!r} is neither {SCRIPTED!r}, {' nor '.join(map(repr, VELOCITY_CONTROLLERS))} nor a "
            f"training run's folder with a model.zip (optionally followed by {SAMPLED!r})"
        )


def run_episode(
    env: HandoverEnvBase,
    model: Any | None,
    seed: int,
    behaviour: str,
    sampled: bool = False,
    on_tick: Callable[[HandoverEpisode], None] | None = None,
) -> dict[str, Any]:
    """
    One seeded episode of ``env``: the scripted controller when ``model`` is ``None``, else the agent's actions.

    :param env: The task's env
    :param model: A loaded SB3 model, or ``None``
    :param seed: The episode's seed
    :param behaviour: The operator's behaviour
    :param sampled: The agent acts as in training: noise drawn at the start and every ``n_steps`` steps (as a
        rollout draws it), actions sampled from the policy's distribution, all seeded by ``seed``. ``False``: the
        mean action on the mean weights
    :param on_tick: Called with the episode after every control tick (a video's frames)
    """
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=seed, options={"operator": behaviour})
    episode = env.episode
    assert episode is not None
    if model is None:
        while not episode.done:
            episode.tick(None)
            if on_tick is not None:
                on_tick(episode)
    else:
        if sampled:
            model.set_random_seed(seed)
        # a noisy policy draws its noise at the start and every n_steps (a model without n_steps: at the start only)
        draws = sampled and hasattr(model.policy, "sample_noise")
        redraw = int(getattr(model, "n_steps", 0))
        done, steps = False, 0
        while not done:
            if draws and (steps == 0 or (redraw > 0 and steps % redraw == 0)):
                model.policy.sample_noise()
            action, _ = model.predict(obs, deterministic=not sampled)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            steps += 1
            if on_tick is not None:
                on_tick(episode)
    return episode_row(episode, seed, behaviour, time.perf_counter() - t0)


def controller_model(controller: str, env: HandoverEnvBase, loaded: dict[Path, Any] | None = None) -> tuple[Any, bool]:
    """
    What drives ``env`` for ``controller`` (:func:`check_controller`'s names): ``None`` for the scripted
    controller, a reference policy, or a trained agent loaded from its folder; and whether it samples its actions.

    :param controller: The controller's name or run folder
    :param env: The task's env (a reference policy reads its scales)
    :param loaded: Agents loaded before, by folder (filled in here)
    """
    if controller == SCRIPTED:
        return None, False
    if controller == FEED_FORWARD:
        assert isinstance(env, CupHandoverV2Env) and isinstance(env.config, CupHandoverV2EnvConfig)
        return FeedForwardPolicy(env.config), False
    if controller == PROPORTIONAL:
        assert isinstance(env, CupHandoverVelocityEnv)
        return ProportionalPolicy(env.config), False
    folder, sampled = agent_folder(controller)
    cache = loaded if loaded is not None else {}
    if folder not in cache:
        _, training = load_training(folder)
        algo = (training or {}).get("algo", "noisy_a3c")
        cache[folder] = algo_class(algo).load(folder / "model.zip", device="cpu")
    return cache[folder], sampled


class Runner:
    """Keeps one env per condition and one model per controller (in the main process or in a worker)."""

    def __init__(self, task: str) -> None:
        self.task = task
        self.envs: dict[str, HandoverEnvBase] = {}
        self.models: dict[Path, Any] = {}

    def __call__(self, controller: str, condition: str, seed: int, behaviour: str) -> dict[str, Any]:
        if condition not in self.envs:
            self.envs[condition] = make_env(self.task, condition)
        env = self.envs[condition]
        model, sampled = controller_model(controller, env, self.models)
        row = run_episode(env, model, seed, behaviour, sampled)
        return {"controller": controller, "condition": condition, **row}

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
        self.envs.clear()


_RUNNER: Runner | None = None


def _work(job: tuple[str, str, str, int, str]) -> dict[str, Any]:
    # one episode in a worker process, which keeps its envs and models between episodes
    global _RUNNER
    task, controller, condition, seed, behaviour = job
    if _RUNNER is None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        _RUNNER = Runner(task)
    return _RUNNER(controller, condition, seed, behaviour)


def cell_key(row: dict[str, Any]) -> tuple[str, str, str]:
    """A row's cell: (controller, behaviour, condition)."""
    return row["controller"], row["behaviour"], row["condition"]


def load_rows(out: Path) -> list[dict[str, Any]]:
    """The episodes run so far (``OUT/episodes.jsonl``); a torn last line (an interrupted write) is dropped."""
    rows = []
    for line in log_text(out / "episodes.jsonl").splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def run(
    task: str,
    controllers: list[str],
    behaviours: list[str],
    conditions: list[str],
    episodes: int,
    out: Path,
    jobs: int = 1,
    command: str = "",
    rerun: bool = False,
) -> None:
    """
    Run the cells' missing episodes, appending each to ``OUT/episodes.jsonl``, then :func:`report`.

    :param task: ``v0`` or ``v1``
    :param controllers: ``scripted`` and run folders
    :param behaviours: Operator behaviours
    :param conditions: Names of :data:`robot_envs.settings.CONDITIONS`
    :param episodes: Seeds per cell (``EVAL_SEED``, ``EVAL_SEED + 1``, ...)
    :param out: The results folder
    :param jobs: Episodes at once, in worker processes
    :param command: The command line, for the provenance
    :param rerun: Run the cells' episodes again (after a change of the controller or the scene): their rows so far
        move to ``OUT/episodes.superseded.jsonl``, the other cells' rows stay
    """
    for controller in controllers:
        check_controller(controller, task)
    for behaviour in behaviours:
        check_behaviour(behaviour)
    for condition in conditions:
        episode_for(task, condition)  # a ValueError for an unknown condition
    out.mkdir(parents=True, exist_ok=True)
    for log in ("episodes.jsonl", "episodes.superseded.jsonl"):
        take_out(out / log)  # appended to and rewritten below: loose while the run goes on
    runs_path = out / "runs.json"
    runs = json.loads(runs_path.read_text()) if runs_path.exists() else []
    record = provenance()  # before the run: the code that ran, whatever is edited meanwhile
    if command:
        record["command"] = command
    # the labels as the run's working directory resolves them, so that a report made elsewhere names them alike
    record["labels"] = {c: controller_name(c) for c in controllers}
    runs.append(record)
    runs_path.write_text(json.dumps(runs, indent=1) + "\n")
    run_index = len(runs) - 1
    if rerun:
        cells = {(c, b, cond) for c in controllers for b in behaviours for cond in conditions}
        rows = load_rows(out)
        old = [r for r in rows if cell_key(r) in cells]
        if old:
            with (out / "episodes.superseded.jsonl").open("a") as f:
                f.writelines(json.dumps(r) + "\n" for r in old)
            kept = "".join(json.dumps(r) + "\n" for r in rows if cell_key(r) not in cells)
            tmp = out / "episodes.jsonl.tmp"
            tmp.write_text(kept)
            tmp.replace(out / "episodes.jsonl")
            print(f"{len(old)} earlier episodes of these cells moved to {out / 'episodes.superseded.jsonl'}", flush=True)
    done = {(*cell_key(r), r["seed"]) for r in load_rows(out)}
    seeds = range(EVAL_SEED, EVAL_SEED + episodes)
    # seed-major, so that an interrupted run has every cell's first seeds
    todo = [
        (task, c, cond, seed, b)
        for seed in seeds
        for cond in conditions
        for b in behaviours
        for c in controllers
        if (c, b, cond, seed) not in done
    ]
    print(f"{len(todo)} episodes to run ({len(done)} already in {out / 'episodes.jsonl'})", flush=True)

    def collect(row: dict[str, Any]) -> None:
        row["run"] = run_index
        with (out / "episodes.jsonl").open("a") as f:
            f.write(json.dumps(row) + "\n")
        brief = {k: row[k] for k in ("controller", "behaviour", "condition", "seed", "outcome", "wall_s")}
        print(json.dumps(brief), flush=True)

    if jobs == 1:
        runner = Runner(task)
        try:
            for job in todo:
                collect(runner(*job[1:]))
        finally:
            runner.close()
    elif todo:
        with worker_pool(jobs) as pool:
            for row in pool.imap_unordered(_work, todo):
                collect(row)
    report(out, task)


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """
    One entry per cell, on the seeds every controller of that (behaviour, condition) has run, so that the
    controllers are compared on the same episodes.
    """
    by_cell: dict[tuple[str, str, str], dict[int, dict[str, Any]]] = {}
    for r in rows:
        by_cell.setdefault(cell_key(r), {})[r["seed"]] = r  # a seed run twice: the later row
    groups: dict[tuple[str, str], list[tuple[str, dict[int, dict[str, Any]]]]] = {}
    for (controller, behaviour, condition), seeds in by_cell.items():
        groups.setdefault((behaviour, condition), []).append((controller, seeds))
    cells = []
    for (behaviour, condition), members in groups.items():
        common = sorted(set.intersection(*(set(seeds) for _, seeds in members)))
        if not common:
            continue
        for controller, seeds in members:
            chosen = [seeds[s] for s in common]
            m = behaviour_metrics(chosen)
            cells.append(
                {
                    "controller": controller,
                    "behaviour": behaviour,
                    "condition": condition,
                    "seeds": [common[0], common[-1]],
                    "metrics": m,
                    "target_met": target_met(behaviour, m),
                    "time_to_grasp": [r["time_to_grasp"] for r in chosen if r["time_to_grasp"] is not None],
                }
            )
    order_b = {b: i for i, b in enumerate(OPERATOR_BEHAVIOURS)}
    order_c = {c: i for i, c in enumerate(CONDITIONS)}

    def order(c: dict[str, Any]) -> tuple[int, int, bool, str]:
        condition, behaviour, controller = str(c["condition"]), str(c["behaviour"]), str(c["controller"])
        return order_c.get(condition, 99), order_b.get(behaviour, 99), controller != SCRIPTED, controller

    cells.sort(key=order)
    return cells


def rl_verdicts(cells: list[dict[str, Any]], name: Callable[[str], str] = controller_name) -> list[str]:
    """
    Each agent against :data:`RL_TARGET` on the default scene with the on-cue operator.

    :param cells: :func:`summarise`'s cells
    :param name: A controller's label
    """
    home = [c for c in cells if c["behaviour"] == "on_cue" and c["condition"] == DEFAULT_CONDITION]
    scripted = next((c for c in home if c["controller"] == SCRIPTED), None)
    lines = []
    for c in home:
        if c["controller"] in (SCRIPTED, *VELOCITY_CONTROLLERS) or scripted is None:
            continue
        m, s = c["metrics"], scripted["metrics"]
        ratio = (
            m["time_to_grasp_mean_s"] / s["time_to_grasp_mean_s"]
            if m["time_to_grasp_mean_s"] and s["time_to_grasp_mean_s"]
            else None
        )
        fast = ratio is not None and ratio <= RL_TARGET["time_to_grasp_ratio"]
        met = m["success_rate"] >= RL_TARGET["success_rate"] and fast
        speed = "no grasp" if ratio is None else f"mean time to grasp {ratio:.2f}x the scripted servo's"
        lines.append(
            f"- {name(c['controller'])}: success {m['success_rate']:.0%}, {speed} "
            f"({m['episodes']} episodes): target {'met' if met else 'not met'}"
        )
    return lines


def plot(cells: list[dict[str, Any]], path: Path, name: Callable[[str], str] = controller_name) -> None:
    """
    Success rate and time to grasp per cell, one colour per controller.

    :param cells: :func:`summarise`'s cells
    :param path: The PNG to write
    :param name: A controller's label
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(f"{c['behaviour']}\n{c['condition']}" for c in cells))
    controllers = list(dict.fromkeys(c["controller"] for c in cells))
    width = 0.8 / max(1, len(controllers))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(max(8.0, 1.1 * len(labels) + 2), 7), sharex=True)
    for k, controller in enumerate(controllers):
        xs, success, medians, spans = [], [], [], []
        for c in cells:
            if c["controller"] != controller:
                continue
            x = labels.index(f"{c['behaviour']}\n{c['condition']}") + (k - (len(controllers) - 1) / 2) * width
            xs.append(x)
            success.append(100.0 * c["metrics"]["success_rate"])
            grasp = c["time_to_grasp"]
            q = np.percentile(grasp, [25, 50, 75]) if grasp else np.full(3, np.nan)
            medians.append(q[1])
            spans.append((q[1] - q[0], q[2] - q[1]))
        label = name(controller)
        top.bar(xs, success, width=width, label=label)
        bottom.errorbar(xs, medians, yerr=np.array(spans).T if spans else None, fmt="o", capsize=3, label=label)
    top.set_ylabel("success (%)")
    top.set_ylim(0, 105)
    top.legend(fontsize=8, loc="lower left")
    bottom.set_ylabel("time to grasp (s)\nmedian, quartiles")
    bottom.set_xticks(range(len(labels)))
    bottom.set_xticklabels(labels, fontsize=8)
    for ax in (top, bottom):
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Cup handover per operator behaviour and condition")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def report(out: Path, task: str) -> dict[str, Any]:
    """``OUT/evaluation.{json,md,png}`` from ``OUT/episodes.jsonl`` and ``OUT/runs.json``."""
    rows = load_rows(out)
    if not rows:
        raise ValueError(f"no episodes in {out / 'episodes.jsonl'}: run `python -m benchmarks.handover_eval run` first")
    runs = json.loads((out / "runs.json").read_text())
    labels = {c: name for run in runs for c, name in run.get("labels", {}).items()}

    def name_of(controller: str) -> str:
        return labels.get(controller) or controller_name(controller)

    cells = summarise(rows)
    used_runs = sorted({r["run"] for r in rows})
    result = {"task": task, "env_id": ENVS[task], "cells": cells, "runs": [runs[i] for i in used_runs]}
    (out / "evaluation.json").write_text(json.dumps(result, indent=1) + "\n")
    plot(cells, out / "evaluation.png", name_of)
    lines = [
        f"# Cup handover per operator behaviour and condition: `{ENVS[task]}`",
        "",
        "The same seeded episodes for every controller of a row's behaviour and condition (the seeds all of them "
        "have run). Success: the operator has let go and the robot holds the cup alone. Conditions: the "
        f"camera, cup and objects in view of Table II's (`{DEFAULT_CONDITION}` is the default scene), in the task's "
        "default episode.",
        "",
        "| condition | operator | controller | seeds | success | mean accumulated time (s) | hand contact | drop "
        "| timeout | safety stop | time to grasp, mean / median (s) | peak force, mean / max (N) "
        "| pull -> open, max (s) | cup at the end | target met |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        m = c["metrics"]
        holders = ", ".join(f"{k} {v}" for k, v in sorted(m["holder_at_end"].items()))
        lines.append(
            f"| {c['condition']} | {c['behaviour']} | {name_of(c['controller'])} "
            f"| {c['seeds'][0]}-{c['seeds'][1]} ({m['episodes']}) | {m['success_rate']:.0%} "
            f"| {fmt(m['mean_accumulated_time_s'], '.1f', 'n/a')} | {m['hand_contact_any']:.0%} | {m['failure_drop']:.0%} "
            f"| {m['failure_timeout']:.0%} | {m['failure_safety_stop']:.0%} "
            f"| {fmt(m['time_to_grasp_mean_s'], '.2f', 'n/a')} / {fmt(m['time_to_grasp_median_s'], '.2f', 'n/a')} "
            f"| {m['peak_force_mean_n']:.1f} / {m['peak_force_max_n']:.1f} | {fmt(m['open_delay_max_s'], '.2f', 'n/a')} "
            f"| {holders} | {'yes' if c['target_met'] else 'no'} |"
        )
    lines += ["", f"Targets per behaviour, in every condition (and peak force <= {PEAK_LIMIT_N:g} N everywhere):", ""]
    lines += [f"- {name}: {text}" for name, text in TARGETS.items()]
    verdicts = rl_verdicts(cells, name_of)
    if verdicts:
        lines += [
            "",
            f"The agents against their target (on `{DEFAULT_CONDITION}` with the on-cue operator: success >= "
            f"{RL_TARGET['success_rate']:.0%}, mean time to grasp <= {RL_TARGET['time_to_grasp_ratio']:g}x the "
            "scripted servo's):",
            "",
            *verdicts,
        ]
    ticks = sum(r["ticks"] for r in rows)
    wall = sum(r["wall_s"] for r in rows)
    lines += [
        "",
        f"{len(rows)} episodes, {ticks} control ticks in {wall / 60:.1f} min of episode wall-clock "
        f"({ticks / wall:.0f} ticks/s, perception included; the machine's other load counts in it).",
        "",
        "![success and time to grasp per cell](evaluation.png)",
        "",
        "## Provenance",
        "",
    ]
    for i in used_runs:
        n = sum(r["run"] == i for r in rows)
        lines.append(f"- run {i}: {n} episodes, commit `{runs[i]['commit']}`, `{runs[i].get('command', '')}`")
    last = {k: v for k, v in runs[used_runs[-1]].items() if k != "labels"}  # the labels are the table's
    lines += ["", "Last run:", "", provenance_markdown(last)]
    (out / "evaluation.md").write_text("\n".join(lines) + "\n")
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="run the cells' missing episodes, then report")
    p_run.add_argument(
        "--controllers",
        nargs="+",
        default=[SCRIPTED],
        help=f"{SCRIPTED!r}, {PROPORTIONAL!r} (v1, v2: the reference velocity policy), {FEED_FORWARD!r} (v2: with the "
        f"cup's velocity fed forward) and training runs' folders (deterministic), a folder with {SAMPLED!r} appended: "
        "sampled actions",
    )
    p_run.add_argument(
        "--behaviours", nargs="+", default=list(OPERATOR_BEHAVIOURS), help=f"accepted: {', '.join(OPERATOR_BEHAVIOURS)}"
    )
    p_run.add_argument("--conditions", nargs="+", default=[DEFAULT_CONDITION], help=f"accepted: {', '.join(CONDITIONS)}")
    p_run.add_argument("--episodes", type=int, default=100, help="seeds per cell")
    p_run.add_argument("--jobs", type=int, default=1, help="episodes at once, in worker processes")
    p_run.add_argument(
        "--rerun",
        action="store_true",
        help="run the cells again (their earlier episodes move to episodes.superseded.jsonl)",
    )
    p_report = sub.add_parser("report", help="tables and figure from the episodes run so far")
    for p in (p_run, p_report):
        p.add_argument("--env", choices=tuple(ENVS), default="v1", help="the task (default v1)")
        p.add_argument("--out", type=Path, default=None, help="results folder (default: RESULTS/<env>)")
    args = parser.parse_args(argv)
    out = args.out or RESULTS / args.env
    if args.command == "report":
        try:
            report(out, args.env)
        except (ValueError, FileNotFoundError) as err:
            parser.error(str(err))
        print((out / "evaluation.md").read_text())
        return
    for name in ("episodes", "jobs"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be an integer >= 1, got {getattr(args, name)}")
    try:
        for controller in args.controllers:
            check_controller(controller, args.env)
        for behaviour in args.behaviours:
            check_behaviour(behaviour)
        for condition in args.conditions:
            episode_for(args.env, condition)
    except ValueError as err:
        parser.error(str(err))
    command = "python -m benchmarks.handover_eval " + " ".join(argv if argv is not None else sys.argv[1:])
    run(args.env, args.controllers, args.behaviours, args.conditions, args.episodes, out, args.jobs, command, args.rerun)
    print((out / "evaluation.md").read_text())


if __name__ == "__main__":
    main()
