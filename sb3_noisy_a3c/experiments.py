"""Seeded runs: build a model from a preset, train one seed, compare two presets over seeds (the CLI's main job).

Statistics, tables and figures of the runs are :mod:`sb3_noisy_a3c.report`'s; envs are built by
:mod:`sb3_noisy_a3c.common.envs`. The multi-seed, multi-environment harness with rliable statistics lives
in ``benchmarks/``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecNormalize

from sb3_noisy_a3c.a3c import NoisyA3C
from sb3_noisy_a3c.common.callbacks import EpisodeRecorder
from sb3_noisy_a3c.common.envs import evaluation_normalization, is_atari, make_env, reward_threshold
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, normalize_kwargs, split_hyperparams
from sb3_noisy_a3c.evaluation import evaluate_noise_per_episode
from sb3_noisy_a3c.policies import NoisyActorCriticPolicy
from sb3_noisy_a3c.presets import RECOMMENDED_PRESET, Preset, get_preset
from sb3_noisy_a3c.report import RunResult, format_table, plot_curves, summarise, write_results

__all__ = ["RunResult", "build_model", "compare", "evaluate", "run_one"]


def build_model(
    env_id: str,
    preset: str | Preset,
    seed: int,
    hyperparams_file: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    tensorboard_log: str | None = None,
    verbose: int = 0,
    n_envs: int | None = None,
    vec_env: str = "dummy",
    monitor_dir: str | Path | None = None,
    monitor_kwargs: dict[str, Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[NoisyA3C, dict[str, Any]]:
    """
    A NoisyA3C model for ``env_id`` from the packaged rl-zoo hyperparameters and a preset (a block's
    ``normalize`` wraps the envs in SB3's ``VecNormalize``, as rl-zoo does).

    :param env_id: Gymnasium environment id
    :param preset: Preset (or its name) fixing noise and advantage
    :param seed: Seed of the environments and the model
    :param hyperparams_file: rl-zoo YAML file (default: the packaged ``noisy_a3c.yml``)
    :param overrides: Constructor keyword arguments that replace the YAML's and the preset's (e.g.
        ``update="async"``); ``policy_kwargs`` replaces the YAML's, and the preset's noise settings apply to it
    :param tensorboard_log: TensorBoard folder
    :param verbose: Verbosity of the model
    :param n_envs: Environments per learner (default: the YAML's ``n_envs``)
    :param vec_env: ``"dummy"`` or ``"subproc"`` (see :func:`~sb3_noisy_a3c.common.envs.make_env`)
    :param monitor_dir: Folder of SB3's Monitor CSVs of the training envs (None: no file)
    :param monitor_kwargs: Further arguments of SB3's ``Monitor`` (see :func:`~sb3_noisy_a3c.common.envs.make_env`)
    :param env_kwargs: Keyword arguments of ``gym.make`` (e.g. ``max_episode_steps``); not for ALE games
    :return: The model and the run settings (``n_envs``, ``n_timesteps``, ``policy``)
    """
    preset = get_preset(preset) if isinstance(preset, str) else preset
    run, kwargs = split_hyperparams(load_hyperparams(env_id, hyperparams_file, atari=is_atari(env_id)))
    overrides = dict(overrides or {})
    if "policy_kwargs" in overrides:  # the network replaces the YAML's; the preset's noise still applies
        kwargs["policy_kwargs"] = overrides.pop("policy_kwargs")
    policy, kwargs = preset.apply(str(run.get("policy", "NoisyMlpPolicy")), kwargs)
    kwargs.update(overrides)  # the caller's explicit choices win over the YAML and the preset
    n = n_envs or int(run.get("n_envs", 1))
    env = make_env(
        env_id, n, seed, vec_env=vec_env, monitor_dir=monitor_dir, monitor_kwargs=monitor_kwargs, env_kwargs=env_kwargs
    )
    normalize = normalize_kwargs(run.get("normalize", False), float(kwargs.get("gamma", 0.99)))
    if normalize is not None:  # rl-zoo's `normalize`: SB3's VecNormalize around the training envs
        env = VecNormalize(env, **normalize)
    model = NoisyA3C(policy, env, seed=seed, tensorboard_log=tensorboard_log, verbose=verbose, **kwargs)
    return model, run


def evaluate(
    model: BaseAlgorithm,
    env_id: str,
    n_episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    n_envs: int = 1,
    deterministic: bool = True,
) -> tuple[float, float]:
    """
    Mean and std of the return of the greedy policy on the mean weights, or of the policy acting as in training
    (under the training envs' ``VecNormalize`` statistics, frozen, when they had one; the true rewards).

    :param model: Trained model
    :param env_id: Environment id
    :param n_episodes: Number of evaluation episodes
    :param seed: Seed of the evaluation environment (distinct from training); copy i gets ``seed + i``
    :param env_kwargs: Keyword arguments of ``gym.make``, as in training
    :param n_envs: Evaluation envs stepped together (one batched forward pass a step; SB3's ``evaluate_policy``
        shares the episodes among them), for tasks whose episodes are long
    :param deterministic: ``True``: the greedy action on the mean weights; ``False``: actions sampled from the
        policy's distribution, a noisy policy's noise drawn afresh for every episode
        (:func:`~sb3_noisy_a3c.evaluation.evaluate_noise_per_episode`), seeded by ``seed``
    """
    # under the training envs' VecNormalize statistics, if they had one
    eval_env = evaluation_normalization(
        model.get_env(), make_env(env_id, n_envs, seed, evaluation=True, env_kwargs=env_kwargs)
    )
    if deterministic or not isinstance(model.policy, NoisyActorCriticPolicy):
        if not deterministic:
            model.set_random_seed(seed)
        mean, std = evaluate_policy(model, eval_env, n_eval_episodes=n_episodes, deterministic=deterministic)
    else:  # a noisy policy acts as in training: each episode under its own noise draw, actions sampled
        model.set_random_seed(seed)
        mean, std = evaluate_noise_per_episode(model, eval_env, n_eval_episodes=n_episodes)
    eval_env.close()
    return float(mean), float(std)  # type: ignore[arg-type]  # floats unless return_episode_rewards


def run_one(
    env_id: str,
    preset: str,
    seed: int,
    timesteps: int | None = None,
    n_eval_episodes: int = 20,
    hyperparams_file: str | Path | None = None,
    stop_at_threshold: bool = False,
    progress_bar: bool = False,
    overrides: dict[str, Any] | None = None,
    n_envs: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    n_eval_envs: int = 1,
) -> RunResult:
    """
    Train one preset with one seed, record its learning curve and evaluate it.

    :param env_id: Environment id
    :param preset: Preset name
    :param seed: Seed
    :param timesteps: Env steps (default: ``n_timesteps`` of the YAML block)
    :param n_eval_episodes: Evaluation episodes of the final policy
    :param hyperparams_file: rl-zoo YAML file
    :param stop_at_threshold: Stop once the mean of the last 100 episodes reaches the threshold
    :param progress_bar: Show SB3's progress bar
    :param overrides: Constructor arguments replacing the YAML's (e.g. ``n_workers``)
    :param n_envs: Environments per learner (default: the YAML's)
    :param env_kwargs: Keyword arguments of ``gym.make`` of the training and evaluation envs
    :param n_eval_envs: Evaluation envs stepped together (see :func:`evaluate`)
    """
    model, run = build_model(env_id, preset, seed, hyperparams_file, overrides=overrides, n_envs=n_envs, env_kwargs=env_kwargs)
    budget = int(timesteps if timesteps is not None else run.get("n_timesteps", 100_000))
    threshold = reward_threshold(env_id)
    recorder = EpisodeRecorder(threshold, stop=stop_at_threshold)
    start = time.perf_counter()
    model.learn(budget, callback=recorder, progress_bar=progress_bar)
    wall = time.perf_counter() - start
    eval_mean, eval_std = evaluate(model, env_id, n_eval_episodes, seed + 10_000, env_kwargs, n_eval_envs)
    sampled_mean, sampled_std = evaluate(model, env_id, n_eval_episodes, seed + 20_000, env_kwargs, n_eval_envs, False)
    train_env = model.get_env()
    if train_env is not None:
        train_env.close()
    return RunResult(
        preset=preset,
        env_id=env_id,
        seed=seed,
        timesteps=model.num_timesteps,
        wall_s=wall,
        threshold=threshold,
        steps_to_threshold=recorder.solved_at,
        time_to_threshold=recorder.solved_time,
        eval_mean=eval_mean,
        eval_std=eval_std,
        episodes=recorder.episodes,
        sampled_mean=sampled_mean,
        sampled_std=sampled_std,
    )


def _run_task(task: tuple[Any, ...]) -> RunResult:
    """One run of :func:`compare` on its own thread count (a pool worker's task)."""
    *arguments, threads = task
    th.set_num_threads(threads)
    return run_one(*arguments)


def compare(
    env_id: str = "CartPole-v0",
    baseline: str = "a3c",
    candidate: str = RECOMMENDED_PRESET,
    seeds: Sequence[int] = (100, 101, 102, 103, 104),
    timesteps: int | None = None,
    out_dir: str | Path = "noisy_a3c_results",
    n_eval_episodes: int = 20,
    hyperparams_file: str | Path | None = None,
    log: Any = print,
    jobs: int = 1,
    threads: int = 1,
) -> tuple[list[RunResult], dict[str, Any], str, dict[str, Path]]:
    """
    Train a standard and an improved variant over seeds, print Table III and write a plot.

    The runs are independent: with ``jobs > 1`` they go to that many worker processes
    (:func:`~sb3_noisy_a3c.parallel.pool.worker_pool`), each run on ``threads`` torch threads, and the results
    are the same as one after the other (each run's seed fixes it whatever process trains it).

    :param env_id: Environment id
    :param baseline: Standard preset
    :param candidate: Improved preset (default: the recommended one, :data:`~sb3_noisy_a3c.presets.RECOMMENDED_PRESET`)
    :param seeds: Seeds (each preset runs every seed)
    :param timesteps: Env steps per run (default: the YAML's ``n_timesteps``)
    :param out_dir: Folder for CSV, JSON, Markdown and PNG
    :param n_eval_episodes: Evaluation episodes per run
    :param hyperparams_file: rl-zoo YAML file
    :param log: Function that prints progress lines
    :param jobs: Worker processes the runs are spread over (1: one after the other, in this process)
    :param threads: Torch threads of each run
    :return: Runs, summary, Markdown table, paths written
    """
    for preset in (baseline, candidate):
        get_preset(preset)
    if jobs < 1 or threads < 1:
        raise ValueError(f"jobs and threads must be at least 1, got {jobs} and {threads}")
    tasks = [
        (env_id, p, seed, timesteps, n_eval_episodes, hyperparams_file, threads)
        for p in (baseline, candidate)
        for seed in seeds
    ]
    results = []

    def report(r: RunResult) -> None:
        reached = f"{r.steps_to_threshold:,}" if r.steps_to_threshold is not None else "not reached"
        log(
            f"{r.preset:>15} seed {r.seed}: score {r.eval_mean:6.1f} ± {r.eval_std:5.1f}, "
            f"steps to boundary {reached}, {r.timesteps:,} steps in {r.wall_s:.1f} s"
        )
        results.append(r)

    if jobs == 1:
        for task in tasks:
            report(_run_task(task))
    else:
        from sb3_noisy_a3c.parallel.pool import worker_pool

        with worker_pool(min(jobs, len(tasks))) as pool:
            for r in pool.imap(_run_task, tasks):  # in the tasks' order, each as soon as it and those before it end
                report(r)
    summary = summarise(results, baseline, candidate)
    table = format_table(env_id, summary, baseline, candidate)
    paths = write_results(results, summary, table, out_dir)
    paths["plot"] = plot_curves(
        results, Path(out_dir) / f"{env_id}_reward_vs_steps.png", f"{env_id}: {candidate} vs {baseline}"
    )
    return results, summary, table, paths
