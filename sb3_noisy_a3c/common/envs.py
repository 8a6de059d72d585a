"""
Building environments by id: ALE registration, the picklable env factory and the vectorised envs.

The CLI, the experiment harness and the benchmarks build their envs here. This module sits on top of
:mod:`sb3_noisy_a3c.common.atari` (the fast Atari ``VecEnv``) and imports nothing above ``common/``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec, parse_env_id
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize, unwrap_vec_normalize

from sb3_noisy_a3c.common.atari import make_atari_vec_env, register_ale

__all__ = [
    "ENV_PLUGIN_GROUP",
    "VEC_ENVS",
    "RegisteredEnv",
    "env_spec",
    "is_atari",
    "load_env_plugin",
    "make_env",
    "monitor_t_start",
    "register_ale",
    "required_reward_threshold",
    "reward_threshold",
]


#: Entry-point group under which packages declare the function that registers their namespace's envs
#: (``robot_envs = "robot_envs.registration:register_envs"``): the plugin hook of Gymnasium before 1.0, which
#: Gymnasium 1.x no longer reads, so the package reads it for the ids it is given
ENV_PLUGIN_GROUP = "gymnasium.envs"


def load_env_plugin(namespace: str) -> bool:
    """
    Call the :data:`ENV_PLUGIN_GROUP` entry point named ``namespace``, which registers that namespace's envs.

    :param namespace: The part of an env id before its ``/`` (``robot_envs`` in ``robot_envs/CupHandover-v0``)
    :return: Whether an installed package declares that entry point
    """
    for entry_point in importlib.metadata.entry_points(group=ENV_PLUGIN_GROUP, name=namespace):
        entry_point.load()()
        return True
    return False


def env_spec(env_id: str) -> EnvSpec:
    """
    ``gym.spec(env_id)``, after registering what the id needs: ALE's games, the ``gymnasium.envs`` entry point
    of a namespace nobody has registered yet (so ``robot_envs/CupHandover-v0`` works without
    ``import robot_envs``), and the module of Gymnasium's ``"module:env_id"`` form.

    :param env_id: Gymnasium environment id, optionally ``"module:env_id"``
    :raise gymnasium.error.Error: The id is not registered (Gymnasium's message names close matches)
    :raise ModuleNotFoundError: The module of a ``"module:env_id"`` id does not exist
    """
    register_ale()
    module, sep, name = env_id.partition(":")
    if sep:
        importlib.import_module(module)
        env_id = name
    namespace = parse_env_id(env_id)[0]
    if namespace is not None and all(spec.namespace != namespace for spec in gym.registry.values()):
        load_env_plugin(namespace)
    return gym.spec(env_id)


def is_atari(env_id: str) -> bool:
    """
    Whether ``env_id`` is an ALE game (registered by ale-py when it is installed).

    :param env_id: Gymnasium environment id
    """
    return register_ale() and "ale_py" in str(env_spec(env_id).entry_point)


def reward_threshold(env_id: str) -> float | None:
    """
    The reward boundary of ``env_id``: its Gymnasium spec's ``reward_threshold`` (195 for CartPole-v0),
    None for envs registered without one (the Atari games).

    The one source of the threshold of the steps-to-threshold figures, their tables and their plots.

    :param env_id: Gymnasium environment id
    """
    threshold = env_spec(env_id).reward_threshold
    return None if threshold is None else float(threshold)


def required_reward_threshold(env_id: str) -> float:
    """
    :func:`reward_threshold`, for figures that need one: a ValueError for an env registered without it.

    :param env_id: Gymnasium environment id
    """
    threshold = reward_threshold(env_id)
    if threshold is None:
        raise ValueError(
            f"{env_id!r} is registered without a reward_threshold; accepted: an env that has one (CartPole-v0: 195)"
        )
    return threshold


def monitor_t_start(path: str | os.PathLike[str]) -> float | None:
    """
    The ``t_start`` in the header line of an SB3 Monitor CSV; None when the file is missing or has no header.

    A run that appends to its Monitor files measures its times from this start, as SB3's ``load_results`` adds
    it to every row's ``t`` and sorts by the sum.

    :param path: A ``*.monitor.csv`` file
    """
    try:
        with open(path) as fh:
            first = fh.readline()
    except FileNotFoundError:
        return None
    if not first.startswith("#"):
        return None
    try:
        return float(json.loads(first[1:])["t_start"])
    except (ValueError, KeyError, TypeError):
        return None


class RegisteredEnv:
    """
    A picklable ``gym.make(env_id)`` that first imports the module of the id's entry point, so that a subprocess
    (SB3's ``SubprocVecEnv`` starts them with forkserver or spawn) finds ids that importing a package registers,
    such as ``robot_envs/CupHandover-v0``.

    :param env_id: Gymnasium environment id
    """

    def __init__(self, env_id: str) -> None:
        entry = env_spec(env_id).entry_point
        self.env_id = env_id
        self.module = entry.split(":")[0] if isinstance(entry, str) else None

    def __call__(self, **kwargs: Any) -> gym.Env:
        if self.module is not None:
            importlib.import_module(self.module)
        return gym.make(self.env_id, **kwargs)


#: Accepted names of ``make_env``'s ``vec_env``
VEC_ENVS: dict[str, type[DummyVecEnv] | type[SubprocVecEnv]] = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}


def make_env(
    env_id: str,
    n_envs: int,
    seed: int,
    evaluation: bool = False,
    vec_env: str = "dummy",
    monitor_dir: str | Path | None = None,
    monitor_kwargs: dict[str, Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> VecEnv:
    """
    Vectorised environments: the C++ Atari vector env with SB3's Atari preprocessing
    (:func:`~sb3_noisy_a3c.common.atari.make_atari_vec_env`) for ALE games, Monitor-wrapped copies otherwise.

    :param env_id: Gymnasium environment id
    :param n_envs: Number of copies
    :param seed: Seed of the first copy (copy i gets seed + i)
    :param evaluation: For ALE games, whole games with unclipped rewards (the true score)
    :param vec_env: ``"dummy"`` (all copies in this process) or ``"subproc"`` (one process per copy, as rl-zoo's
        ``--vec-env subproc``: for envs whose step costs more than the policy, such as the robot's); ALE games
        always use the C++ vector env, which has its own threads
    :param monitor_dir: Folder of SB3's Monitor CSVs (``{i}.monitor.csv``, one per copy), as ``make_vec_env``'s;
        None: no file. Not for ALE games (see :class:`~sb3_noisy_a3c.common.callbacks.MonitorWriter`)
    :param monitor_kwargs: Further arguments of SB3's ``Monitor`` (e.g. ``info_keywords``, ``override_existing``).
        With ``override_existing=False`` (a resumed run) the rows are appended to the earlier run's files and
        timed on their clock
    :param env_kwargs: Keyword arguments of ``gym.make`` (rl-zoo's ``--env-kwargs``); not for ALE games, whose
        vector env takes none
    """
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {sorted(VEC_ENVS)}, got {vec_env!r}")
    if is_atari(env_id):
        if monitor_dir is not None or monitor_kwargs:
            raise ValueError(
                f"{env_id!r} runs on the C++ Atari vector env, which SB3's Monitor cannot wrap (and VecMonitor would "
                "log the clipped rewards of each life); accepted: monitor_dir=None, and for the true game scores "
                "the callback sb3_noisy_a3c.common.callbacks.MonitorWriter"
            )
        if env_kwargs:
            raise ValueError(
                f"{env_id!r} runs on the C++ Atari vector env, which takes no env_kwargs; accepted: env_kwargs=None"
            )
        return make_atari_vec_env(env_id, n_envs=n_envs, seed=seed, evaluation=evaluation)
    starts: list[float | None] = []
    if monitor_dir is not None and not (monitor_kwargs or {}).get("override_existing", True):
        # files of an earlier run: their clocks (Monitor's appended rows have no header line of their own)
        starts = [monitor_t_start(Path(monitor_dir) / f"{i}.{Monitor.EXT}") for i in range(n_envs)]
        if None in starts:  # a missing or headerless file: start every file anew
            monitor_kwargs = {**(monitor_kwargs or {}), "override_existing": True}
            starts = []
    env = make_vec_env(
        RegisteredEnv(env_id),
        n_envs=n_envs,
        seed=seed,
        vec_env_cls=VEC_ENVS[vec_env],
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
        monitor_kwargs=monitor_kwargs,
        env_kwargs=env_kwargs,
    )
    for i, start in enumerate(starts):
        # SB3's load_results adds the header's t_start to each row's t and sorts by it: keep one clock per file
        env.set_attr("t_start", start, indices=i)
    return env


#: Where the CLI keeps a model's ``VecNormalize`` statistics: ``<model path without .zip>`` + this suffix
VECNORMALIZE_SUFFIX = "_vecnormalize.pkl"


def evaluation_normalization(train_env: VecEnv | None, eval_env: VecEnv) -> VecEnv:
    """
    ``eval_env`` as the policy saw its training envs: under a ``VecNormalize`` of the training statistics
    (the same ``obs_rms`` object, frozen here: ``training=False``) and with the true rewards
    (``norm_reward=False``), when the training envs were normalised; ``eval_env`` itself otherwise.

    :param train_env: The model's training VecEnv (``model.get_env()``), or None
    :param eval_env: The evaluation VecEnv
    """
    train_norm = None if train_env is None else unwrap_vec_normalize(train_env)
    if train_norm is None:
        return eval_env
    wrapped = VecNormalize(
        eval_env,
        training=False,
        norm_obs=train_norm.norm_obs,
        norm_reward=False,
        clip_obs=train_norm.clip_obs,
        gamma=train_norm.gamma,
        epsilon=train_norm.epsilon,
        norm_obs_keys=train_norm.norm_obs_keys,
    )
    wrapped.obs_rms = train_norm.obs_rms
    return wrapped
