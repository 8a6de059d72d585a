"""K learners sharing one set of environments: the model's ``n_envs`` envs are split between them.

With ``worker_envs="split"`` the model's VecEnv is the *global* batch: learner k steps its own
``n_envs / K`` of those envs, so one averaged update sees ``n_steps * n_envs`` samples, as one
learner's does, and K learners reach the same update count in 1/K of the env stepping each. With
``"copy"`` every learner steps a copy of all ``n_envs`` envs (the paper's layout: the global batch
grows K-fold, and with it the env steps one update costs).
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    VecEnv,
    VecEnvWrapper,
    VecFrameStack,
    VecMonitor,
    VecNormalize,
    VecTransposeImage,
    unwrap_vec_normalize,
)

from sb3_noisy_a3c.common.atari import AtariVecEnv
from sb3_noisy_a3c.common.validation import check_choice
from sb3_noisy_a3c.parallel.payload import dumps_env

#: ``worker_envs`` values: split the model's envs between the learners, give each a copy of all, or
#: split when the envs can be split evenly and copy otherwise
WORKER_ENVS: tuple[str, ...] = ("auto", "split", "copy")


def unsplittable_reason(env: VecEnv, parts: int) -> str | None:
    """
    Why ``env`` cannot be split into ``parts`` equal shares, or None if it can.

    :param env: The model's VecEnv
    :param parts: Number of learners K
    """
    if env.num_envs % parts != 0:
        return f"its {env.num_envs} env(s) are not a multiple of n_workers={parts}"
    if isinstance(env, VecEnvWrapper):
        if isinstance(env, VecFrameStack) and hasattr(env.stacked_obs, "sub_stacked_observations"):
            return "VecFrameStack over a Dict observation space is not supported"
        if isinstance(env, VecMonitor) and env.results_writer is not None:
            return "a VecMonitor that writes a file would be written by every learner"
        if not isinstance(env, (VecTransposeImage, VecFrameStack, VecMonitor, VecNormalize)):
            return (
                f"{type(env).__name__} is not one of the wrappers that can be split "
                "(VecTransposeImage, VecFrameStack, VecMonitor, VecNormalize)"
            )
        return unsplittable_reason(env.venv, parts)
    if not isinstance(env, (DummyVecEnv, AtariVecEnv)):
        return f"{type(env).__name__} is neither a DummyVecEnv nor the package's AtariVecEnv"
    return None


def resolve_worker_envs(mode: str, env: VecEnv | None, n_workers: int, algorithm_reason: str | None = None) -> bool:
    """
    Whether the learners split the model's envs, or a ValueError for an impossible ``"split"``.

    :param mode: ``"auto"``, ``"split"`` or ``"copy"``
    :param env: The model's VecEnv (None: decided when an env is set)
    :param n_workers: Number of learners K
    :param algorithm_reason: Why the algorithm's own settings cannot be shared out, if they cannot
        (e.g. a PPO minibatch size that is not a multiple of K)
    :return: True to split, False to give each learner a copy of every env
    """
    check_choice("worker_envs", mode, WORKER_ENVS)
    if n_workers == 1 or mode == "copy" or env is None:
        return False
    reason = unsplittable_reason(env, n_workers) or algorithm_reason
    if reason is None:
        return True
    if mode == "split":
        raise ValueError(
            f"worker_envs='split' cannot split the environment between {n_workers} learners: {reason}. "
            "Pass a DummyVecEnv (make_vec_env) whose n_envs is a multiple of n_workers, or "
            "worker_envs='copy' (every learner steps a copy of all envs) or 'auto' (split when possible)."
        )
    return False


def _returning(env: gym.Env) -> Callable[[], gym.Env]:
    """A factory that returns ``env`` itself."""
    return lambda: env


def _share(env: VecEnv, part: int, parts: int) -> VecEnv:
    """Learner ``part``'s share of ``env``: a VecEnv of its ``num_envs / parts`` envs (objects shared with ``env``)."""
    if isinstance(env, VecEnvWrapper):
        inner = _share(env.venv, part, parts)
        if isinstance(env, VecTransposeImage):
            return VecTransposeImage(inner, skip=env.skip)
        if isinstance(env, VecFrameStack):
            order = "first" if env.stacked_obs.channels_first else "last"
            return VecFrameStack(inner, env.stacked_obs.n_stack, channels_order=order)
        if isinstance(env, VecMonitor):
            return VecMonitor(inner, None, env.info_keywords)
        if isinstance(env, VecNormalize):
            # SB3's own way to rebuild a VecNormalize around another VecEnv: its pickled state, then set_venv
            wrapper = VecNormalize.__new__(VecNormalize)
            wrapper.__setstate__(copy.deepcopy(env.__getstate__()))
            wrapper.set_venv(inner)
            return wrapper
        raise ValueError(f"cannot split {type(env).__name__}")
    size = env.num_envs // parts
    if isinstance(env, DummyVecEnv):
        # one factory per env, each returning that env (DummyVecEnv refuses one instance twice)
        mine = env.envs[part * size : (part + 1) * size]
        return DummyVecEnv([_returning(e) for e in mine])
    if isinstance(env, AtariVecEnv):
        # only the C++ games' settings travel (AtariVecEnv pickles its constructor's arguments), so a
        # share is an unstarted copy: the learner that unpickles it starts its own games
        kwargs = dict(env._init_kwargs)
        kwargs["n_envs"] = size
        kwargs["n_groups"] = min(int(kwargs["n_groups"]), size)
        share = AtariVecEnv.__new__(AtariVecEnv)
        share._init_kwargs = kwargs
        share.render_mode = None
        VecEnv.__init__(share, size, env.observation_space, env.action_space)
        return share
    raise ValueError(f"cannot split {type(env).__name__}")


def env_shares(env: VecEnv | None, parts: int) -> list[bytes]:
    """
    The model's envs split into ``parts`` equal shares, each pickled for the learner that steps it.

    Learner k takes envs ``k * n / parts`` to ``(k + 1) * n / parts - 1``. Each learner reseeds its
    share with its own seed, as it would a copy.

    :param env: The model's VecEnv (:func:`unsplittable_reason` must be None)
    :param parts: Number of learners K
    :return: One pickled VecEnv per learner, by rank
    """
    reason = "there is no environment" if env is None else unsplittable_reason(env, parts)
    if reason is not None or env is None:
        raise ValueError(f"cannot split the environment between {parts} learners: {reason}")
    return [dumps_env(_share(env, part, parts)) for part in range(parts)]


@contextlib.contextmanager
def learner_share(model: Any, env: VecEnv, overrides: dict[str, Any]) -> Iterator[None]:
    """
    Let the main process's model learn, as one of K learners, on its share of the envs; restore it after.

    SB3's ``set_env`` refuses a VecEnv with another ``n_envs``: this swaps the env, ``n_envs`` and the
    rollout buffer (same class and arguments, sized for the share), and the per-learner ``overrides``
    (e.g. PPO's minibatch size), then puts every one of them back. The next ``learn()`` resets the envs.

    :param model: The on-policy model (rank 0 of the averaged learners)
    :param env: Its share of the envs
    :param overrides: Attributes set on the model while it learns as one learner
    """
    saved = {name: getattr(model, name) for name in ("env", "n_envs", "rollout_buffer", "_vec_normalize_env", *overrides)}
    buffer = model.rollout_buffer
    model.env = env
    model._vec_normalize_env = unwrap_vec_normalize(env)  # SB3 reads the original observations from it
    model.n_envs = env.num_envs
    model.rollout_buffer = type(buffer)(
        model.n_steps,
        model.observation_space,
        model.action_space,
        device=model.device,
        gamma=model.gamma,
        gae_lambda=model.gae_lambda,
        n_envs=env.num_envs,
        **model.rollout_buffer_kwargs,
    )
    for name, value in overrides.items():
        setattr(model, name, value)
    model._last_obs = None
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(model, name, value)
        model._last_obs = None  # the model's own envs did not step meanwhile: start them fresh
        model._last_episode_starts = np.ones((model.n_envs,), dtype=bool)
        with contextlib.suppress(Exception):
            env.close()


def split_plan(model: Any) -> dict[str, Any] | None:
    """
    How the model's K learners share its envs: None if each steps a copy of all of them, else the
    attributes of each learner of the split (:meth:`_learner_overrides`).

    :param model: The model (``worker_envs``, ``n_workers``, ``env``)
    """
    # a model saved before worker_envs existed trained on copies
    mode = getattr(model, "worker_envs", "copy")
    overrides, reason = model._learner_overrides(model.n_workers)
    if not resolve_worker_envs(mode, model.env, model.n_workers, reason):
        return None
    return dict(overrides)
