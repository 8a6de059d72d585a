"""Hyperparameters in rl-baselines3-zoo's YAML format (``sb3_noisy_a3c/hyperparams/*.yml``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from sb3_noisy_a3c.common.notation import parse_kwargs

HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
#: Keys of an rl-zoo block that describe the run, not the algorithm's constructor. ``env_wrapper``
#: and ``frame_stack`` of the ``atari`` block describe SB3's Atari pipeline, which the CLI builds;
#: ``normalize`` wraps the training envs in SB3's ``VecNormalize`` (:func:`normalize_kwargs`).
RUN_KEYS: tuple[str, ...] = ("n_envs", "n_timesteps", "policy", "env_wrapper", "frame_stack", "normalize")
#: rl-zoo keys this package does not interpret (they configure rl_zoo3's own wrappers)
ZOO_ONLY_KEYS: tuple[str, ...] = ("callback", "vec_env_wrapper", "n_eval_envs", "env_kwargs")


def default_hyperparams_file(algo: str = "noisy_a3c") -> Path:
    """
    The packaged YAML file of an algorithm.

    :param algo: ``noisy_a3c`` or ``noisy_ppo``
    """
    return HYPERPARAMS_DIR / f"{algo}.yml"


def _linear_schedule(initial: float) -> Any:
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    schedule.__qualname__ = f"lin_{initial}"
    return schedule


def parse_value(key: str, value: Any) -> Any:
    """
    Turn rl-zoo's string notations into Python values.

    ``"lin_0.001"`` becomes a linear schedule; a string of a ``*_kwargs`` key, such as ``policy_kwargs:
    "dict(net_arch=[64], activation_fn=nn.ReLU)"``, is read by :func:`~sb3_noisy_a3c.common.notation.parse_kwargs`:
    literals, ``dict(...)`` and the registry's class names, nothing that runs code.

    :param key: The hyperparameter's name (for error messages)
    :param value: The value read from YAML
    """
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            return _linear_schedule(float(value[4:]))
        except ValueError:
            raise ValueError(f"{key}: {value!r} is not a linear schedule 'lin_<float>'") from None
    if key.endswith("_kwargs") and isinstance(value, str):  # rl-zoo's notation, read as data (never eval)
        return parse_kwargs(key, value)
    return value


def load_hyperparams(
    env_id: str, path: str | Path | None = None, algo: str = "noisy_a3c", atari: bool = False
) -> dict[str, Any]:
    """
    The block of ``env_id`` in an rl-zoo YAML file, falling back on its ``atari`` block for ALE
    games (as rl-zoo does) and then on its ``default`` block.

    :param env_id: Gymnasium environment id
    :param path: YAML file (default: the packaged file of ``algo``)
    :param algo: Algorithm whose packaged file to read when ``path`` is None
    :param atari: Whether ``env_id`` is an ALE game
    :return: The hyperparameters with rl-zoo notations parsed; a noisy policy's ``policy_kwargs`` get
        ``mu_init="noisynet"`` unless the block sets it (the packaged files only)
    """
    file = Path(path) if path is not None else default_hyperparams_file(algo)
    try:
        content = yaml.safe_load(file.read_text())
    except FileNotFoundError:
        raise ValueError(f"Hyperparameter file {file} does not exist") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"Hyperparameter file {file} is not valid YAML: {exc}") from None
    if not isinstance(content, dict):
        raise ValueError(f"Hyperparameter file {file} must map env ids to blocks of hyperparameters")
    block = content.get(env_id)
    if block is None and atari:
        block = content.get("atari")
    if block is None:
        block = content.get("default")
    if block is None:
        raise ValueError(f"{file} has no block for {env_id!r} and no 'default' block; blocks: {', '.join(content)}")
    if not isinstance(block, dict):
        raise ValueError(f"{file}: the block of {env_id!r} must be a mapping, got {type(block).__name__}")
    hyperparams = {key: parse_value(key, value) for key, value in block.items()}
    if path is None and str(hyperparams.get("policy", "")).startswith("Noisy"):
        # the blocks were tuned with NoisyNet's uniform means, the policies' default before mu_init="sb3"
        policy_kwargs = dict(hyperparams.get("policy_kwargs") or {})
        policy_kwargs.setdefault("mu_init", "noisynet")
        hyperparams["policy_kwargs"] = policy_kwargs
    return hyperparams


def normalize_kwargs(value: Any, gamma: float = 0.99) -> dict[str, Any] | None:
    """
    rl-zoo's ``normalize``: ``VecNormalize``'s keyword arguments, or None for no normalisation.

    :param value: ``true``/``false``, or a dict of ``VecNormalize`` arguments (or its string,
        ``"dict(norm_obs=True, norm_reward=False)"`` or ``"{'norm_obs': True}"``, as rl-zoo's files write it)
    :param gamma: The discount of the return whose scale normalises the rewards (rl-zoo passes the block's
        ``gamma``), unless ``value`` sets it
    :raises ValueError: Another value, or an argument ``VecNormalize`` does not take
    """
    if isinstance(value, str):
        try:
            value = parse_kwargs("normalize", value)
        except ValueError as exc:
            raise ValueError(f"{exc}; normalize takes true, false or a dict of VecNormalize arguments") from None
    if value is True:
        value = {}
    if value is False or value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"normalize must be true, false or a dict of VecNormalize arguments, got {value!r}")
    import inspect

    from stable_baselines3.common.vec_env import VecNormalize

    accepted = [name for name in inspect.signature(VecNormalize.__init__).parameters if name not in ("self", "venv")]
    unknown = [key for key in value if key not in accepted]
    if unknown:
        raise ValueError(f"normalize: VecNormalize takes no {', '.join(map(repr, unknown))}; accepted: {', '.join(accepted)}")
    return {"gamma": gamma, **value}


def split_hyperparams(hyperparams: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """
    Separate the run settings (``n_envs``, ``n_timesteps``, ``policy``, ...) from the constructor's kwargs.

    :param hyperparams: One rl-zoo block, as returned by :func:`load_hyperparams`
    :return: (run settings, algorithm keyword arguments)
    """
    unsupported = [key for key in hyperparams if key in ZOO_ONLY_KEYS]
    if unsupported:
        raise ValueError(
            f"{', '.join(unsupported)}: rl-zoo wrapper settings are not handled by noisy-a3c train; run them through rl_zoo3"
        )
    run = {key: hyperparams[key] for key in RUN_KEYS if key in hyperparams}
    kwargs = {key: value for key, value in hyperparams.items() if key not in RUN_KEYS}
    return run, kwargs
