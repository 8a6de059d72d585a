"""Optuna search spaces of ``noisy_a3c`` and ``noisy_ppo`` for rl_zoo3's ``-optimize``.

Each sampler calls rl_zoo3's own sampler of the parent algorithm (``sample_a2c_params`` for NoisyA3C,
``sample_ppo_params`` for NoisyPPO), so the two search spaces stay rl_zoo3's, then adds the noise options
of :class:`~sb3_noisy_a3c.policies.NoisyActorCriticPolicy` (``noise_type``, ``noise_init``, ``sigma_init``)
to the ``policy_kwargs`` that rl_zoo3's sampler built.
"""

from __future__ import annotations

from typing import Any

#: Choices of the noise options (the policy's accepted values)
NOISE_TYPES: tuple[str, ...] = ("independent", "factorized")
NOISE_INITS: tuple[str, ...] = ("deepmind", "kaiming")
#: Log-uniform range of ``sigma_init``, around the defaults of both noise types (0.017 independent,
#: 0.5 factorized, Fortunato et al. 2018)
SIGMA_INIT_RANGE: tuple[float, float] = (0.005, 1.0)


def _sample_noise(trial: Any, params: dict[str, Any]) -> dict[str, Any]:
    """
    Add the noise options to ``params["policy_kwargs"]`` (creating it when the parent sampler set none).

    :param trial: The Optuna trial
    :param params: The parent sampler's hyperparameters
    """
    noise_type = trial.suggest_categorical("noise_type", list(NOISE_TYPES))
    noise_init = trial.suggest_categorical("noise_init", list(NOISE_INITS))
    sigma_init = trial.suggest_float("sigma_init", *SIGMA_INIT_RANGE, log=True)
    policy_kwargs = dict(params.get("policy_kwargs") or {})
    policy_kwargs.update(noise_type=noise_type, noise_init=noise_init, sigma_init=sigma_init)
    return {**params, "policy_kwargs": policy_kwargs}


def sample_noisy_a3c_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    rl_zoo3's A2C search space, the advantage normalisation (which NoisyA3C takes, as A2C does) and the
    noise options.

    :param trial: The Optuna trial
    :param n_actions: Number of actions (rl_zoo3's sampler signature)
    :param n_envs: Number of envs (rl_zoo3's sampler signature)
    :param additional_args: rl_zoo3's extra arguments
    """
    from rl_zoo3.hyperparams_opt import sample_a2c_params

    params = sample_a2c_params(trial, n_actions, n_envs, additional_args)
    params["normalize_advantage"] = trial.suggest_categorical("normalize_advantage", [False, True])
    return _sample_noise(trial, params)


def sample_noisy_ppo_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    rl_zoo3's PPO search space and the noise options.

    :param trial: The Optuna trial
    :param n_actions: Number of actions (rl_zoo3's sampler signature)
    :param n_envs: Number of envs (rl_zoo3's sampler signature)
    :param additional_args: rl_zoo3's extra arguments
    """
    from rl_zoo3.hyperparams_opt import sample_ppo_params

    return _sample_noise(trial, sample_ppo_params(trial, n_actions, n_envs, additional_args))


def convert_noisy_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    A stored trial's raw Optuna parameters as constructor hyperparameters (rl_zoo3's ``-optimize`` then
    ``--trial-id``/``load_trial``): rl_zoo3's on-policy conversion, then the noise options into ``policy_kwargs``.

    :param params: ``study.trials[i].params``
    """
    from rl_zoo3.hyperparams_opt import convert_onpolicy_params

    raw = dict(params)
    noise = {key: raw.pop(key) for key in ("noise_type", "noise_init", "sigma_init") if key in raw}
    hyperparams = convert_onpolicy_params(raw)
    hyperparams["policy_kwargs"] = {**hyperparams.get("policy_kwargs", {}), **noise}
    return hyperparams


#: rl_zoo3's tables, keyed as ``--algo``
SAMPLERS = {"noisy_a3c": sample_noisy_a3c_params, "noisy_ppo": sample_noisy_ppo_params}
CONVERTERS = {"noisy_a3c": convert_noisy_params, "noisy_ppo": convert_noisy_params}
