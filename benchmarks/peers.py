"""SB3's A2C and PPO as the peers of the benchmark suite (``benchmarks/table3.py``), on the suite's protocol.

A peer runs with rl-baselines3-zoo's hyperparameters for the task where the installed ``rl_zoo3`` has a block
for it (its own ``a2c.yml`` / ``ppo.yml``, read at run time, never copied: ``normalize`` builds SB3's
``VecNormalize`` as rl-zoo does, and the evaluation env shares its observation statistics), and otherwise with
SB3's constructor defaults and the same number of envs as the package's YAML block for the task. MinAtar's
games, which rl-zoo does not cover, take rl-zoo's ``atari`` block (its miniature Atari's closest) with the
features extractor of the package's block, :class:`~sb3_noisy_a3c.common.torch_layers.MinAtarCNN` (SB3's
``NatureCNN`` needs 36x36 images at least; MinAtar's are 10x10). Training envs, the episode record, the budget
and the evaluation (greedy actions, a separate env seeded ``seed + 10_000``) are the presets'
(:func:`sb3_noisy_a3c.experiments.run_one`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_noisy_a3c.common.callbacks import EpisodeRecorder
from sb3_noisy_a3c.common.envs import evaluation_normalization, is_atari, make_env, reward_threshold
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, normalize_kwargs, parse_value, split_hyperparams
from sb3_noisy_a3c.report import RunResult

#: Peer name -> (SB3 class, rl-zoo's file name)
PEERS: dict[str, tuple[type[BaseAlgorithm], str]] = {"sb3-a2c": (A2C, "a2c"), "sb3-ppo": (PPO, "ppo")}
#: Keys of an rl-zoo block that describe the run, not the constructor (the budget is the suite's; the Atari
#: pipeline of ``env_wrapper`` and ``frame_stack`` is what :func:`~sb3_noisy_a3c.common.envs.make_env` builds)
_RUN_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_wrapper", "frame_stack")


@dataclass(frozen=True)
class PeerSettings:
    """
    How a peer is built for one task.

    :param policy: SB3 policy name
    :param n_envs: Training envs
    :param kwargs: Constructor keyword arguments
    :param normalize: ``VecNormalize`` keyword arguments, None for no normalisation
    :param source: Where the settings come from, in words (for the report)
    """

    policy: str
    n_envs: int
    kwargs: dict[str, Any]
    normalize: dict[str, Any] | None
    source: str


def zoo_file(file_name: str) -> Path:
    """The installed ``rl_zoo3``'s hyperparameter file (``a2c`` or ``ppo``)."""
    try:
        import rl_zoo3
    except ImportError as exc:  # pragma: no cover - rl_zoo3 is in the [zoo] extra, which [all] installs
        raise ImportError('the peers read rl-zoo\'s hyperparameters: pip install "sb3-noisy-a3c[zoo]"') from exc
    return Path(rl_zoo3.__file__).resolve().parent / "hyperparams" / f"{file_name}.yml"


def is_minatar(env_id: str) -> bool:
    """Whether ``env_id`` is a MinAtar game (the ``MinAtar/`` namespace of the ``minatar`` package)."""
    return env_id.startswith("MinAtar/")


def zoo_block(file_name: str, env_id: str) -> tuple[dict[str, Any] | None, str]:
    """
    rl-zoo's block for ``env_id``: its own, else the ``atari`` block for ALE games (as rl-zoo falls back) and for
    MinAtar's miniature Atari games (rl-zoo has no MinAtar block; the Atari one is its closest), else None.

    :param file_name: ``a2c`` or ``ppo``
    :param env_id: Gymnasium environment id
    :return: The parsed block (or None) and its name in the file
    """
    content = yaml.safe_load(zoo_file(file_name).read_text())
    name = env_id if env_id in content else "atari" if is_atari(env_id) or is_minatar(env_id) else None
    if name is None or name not in content:
        return None, ""
    return {key: parse_value(key, value) for key, value in content[name].items()}, name


def peer_settings(peer: str, env_id: str) -> PeerSettings:
    """
    The policy, envs and constructor arguments of a peer on a task.

    :param peer: One of :data:`PEERS`
    :param env_id: Gymnasium environment id
    """
    if peer not in PEERS:
        raise ValueError(f"Unknown peer {peer!r}; accepted: {', '.join(PEERS)}")
    _, file_name = PEERS[peer]
    block, name = zoo_block(file_name, env_id)
    run, ours = split_hyperparams(load_hyperparams(env_id, atari=is_atari(env_id)))
    # the network the package's block gives the task where SB3's default one cannot take its observations
    network = {k: v for k, v in (ours.get("policy_kwargs") or {}).items() if k == "features_extractor_class"}
    named = ", ".join(f"{k}={getattr(v, '__name__', v)}" for k, v in network.items())
    if block is not None:
        kwargs = {k: v for k, v in block.items() if k not in _RUN_KEYS}
        if network and not is_atari(env_id):
            kwargs["policy_kwargs"] = {**(kwargs.get("policy_kwargs") or {}), **network}
        # rl-zoo's: the reward's scale is that of the block's discounted return
        normalize = normalize_kwargs(block.get("normalize", False), float(kwargs.get("gamma", 0.99)))
        source = f"rl-zoo's {file_name}.yml `{name}` block" + (" with VecNormalize" if normalize is not None else "")
        if name != env_id and not is_atari(env_id):
            source += f" (rl-zoo has no {env_id} block)"
        if network and not is_atari(env_id):
            source += f", {named}"
        return PeerSettings(str(block.get("policy", "MlpPolicy")), int(block.get("n_envs", 1)), kwargs, normalize, source)
    # no zoo block: SB3's defaults, with the package block's envs and network
    policy = "CnnPolicy" if "Cnn" in str(run.get("policy", "")) else "MlpPolicy"
    defaults: dict[str, Any] = {"policy_kwargs": network} if network else {}
    source = f"SB3's defaults (rl-zoo has no {file_name}.yml block), {run.get('n_envs', 1)} envs" + (
        f", {named}" if named else ""
    )
    return PeerSettings(policy, int(run.get("n_envs", 1)), defaults, None, source)


def build_peer(
    env_id: str, peer: str, seed: int, env_kwargs: dict[str, Any] | None = None
) -> tuple[BaseAlgorithm, PeerSettings, VecEnv]:
    """
    A peer's model on its training envs (wrapped in ``VecNormalize`` where its settings normalise), untrained.

    :param env_id: Gymnasium environment id
    :param peer: One of :data:`PEERS`
    :param seed: Seed of the envs and the model
    :param env_kwargs: Keyword arguments of ``gym.make`` of the training envs
    :return: The model, the settings it was built with and its training envs as built (before SB3's own wrappers)
    """
    settings = peer_settings(peer, env_id)
    algo_class, _ = PEERS[peer]
    env = make_env(env_id, settings.n_envs, seed, env_kwargs=env_kwargs)
    if settings.normalize is not None:
        env = VecNormalize(env, **settings.normalize)
    return algo_class(settings.policy, env, seed=seed, **settings.kwargs), settings, env


def run_peer(
    env_id: str,
    peer: str,
    seed: int,
    timesteps: int,
    n_eval_episodes: int = 20,
    env_kwargs: dict[str, Any] | None = None,
    n_eval_envs: int = 1,
) -> tuple[RunResult, PeerSettings]:
    """
    Train a peer with one seed, record its training episodes and evaluate its greedy policy.

    :param env_id: Gymnasium environment id
    :param peer: One of :data:`PEERS`
    :param seed: Seed of the envs and the model
    :param timesteps: Env steps
    :param n_eval_episodes: Evaluation episodes of the final policy
    :param env_kwargs: Keyword arguments of ``gym.make`` of the training and evaluation envs
    :param n_eval_envs: Evaluation envs stepped together (as :func:`sb3_noisy_a3c.experiments.evaluate`)
    :return: The run and the settings it used
    """
    model, settings, env = build_peer(env_id, peer, seed, env_kwargs)
    threshold = reward_threshold(env_id)
    recorder = EpisodeRecorder(threshold, stop=False)  # the Monitor's episodes: unnormalised returns
    start = time.perf_counter()
    model.learn(timesteps, callback=recorder)
    wall = time.perf_counter() - start
    # the training statistics, frozen, when the envs were normalised; the true rewards: the greedy policy, then the
    # policy acting as in training (actions sampled, rl-zoo's evaluation of Atari) on other seeds
    scores = []
    for offset, deterministic in ((10_000, True), (20_000, False)):
        eval_env = make_env(env_id, n_eval_envs, seed + offset, evaluation=True, env_kwargs=env_kwargs)
        eval_env = evaluation_normalization(env, eval_env)
        if not deterministic:
            model.set_random_seed(seed + offset)
        scores.append(evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, deterministic=deterministic))
        eval_env.close()
    (mean, std), (sampled_mean, sampled_std) = scores
    env.close()
    result = RunResult(
        preset=peer,
        env_id=env_id,
        seed=seed,
        timesteps=model.num_timesteps,
        wall_s=wall,
        threshold=threshold,
        steps_to_threshold=recorder.solved_at,
        time_to_threshold=recorder.solved_time,
        eval_mean=float(mean),  # type: ignore[arg-type]
        eval_std=float(std),  # type: ignore[arg-type]
        episodes=recorder.episodes,
        sampled_mean=float(sampled_mean),  # type: ignore[arg-type]
        sampled_std=float(sampled_std),  # type: ignore[arg-type]
    )
    return result, settings
