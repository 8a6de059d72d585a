"""NoisyRecurrentPPO: sb3-contrib's RecurrentPPO with NoisyNet heads, the noise handled as in NoisyPPO."""

from __future__ import annotations

from typing import Any, ClassVar

from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv

from sb3_noisy_a3c.noisy.layers import NoiseConfig
from sb3_noisy_a3c.noisy_algorithm import NoisyAlgorithmMixin
from sb3_noisy_a3c.recurrent_ppo.policies import NoisyRecurrentActorCriticPolicy


class NoisyRecurrentPPO(NoisyAlgorithmMixin, RecurrentPPO):
    """
    Recurrent PPO (sb3-contrib's ``RecurrentPPO``, an LSTM policy) with NoisyNet exploration.

    As in :class:`~sb3_noisy_a3c.NoisyPPO`, the noise is drawn once per rollout and held through every
    epoch of that rollout's update; ``predict(..., deterministic=True)`` acts on the mean weights.
    One learner (no ``n_workers``). ``"NoisyMlpLstmPolicy"`` is the noisy policy; sb3-contrib's
    ``MlpLstmPolicy``/``CnnLstmPolicy``/``MultiInputLstmPolicy`` are accepted for no noise.

    :param policy: Policy name or class
    :param env: The environment to learn from (if registered in Gymnasium, can be str)
    :param args: RecurrentPPO's positional arguments, in its order
    :param noise_resample: ``"rollout"`` or ``"step"`` (see :class:`~sb3_noisy_a3c.NoisyA3C`)
    :param kwargs: RecurrentPPO's keyword arguments (``n_steps``, ``batch_size``, ``policy_kwargs`` ...)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "NoisyMlpLstmPolicy": NoisyRecurrentActorCriticPolicy,
        **RecurrentPPO.policy_aliases,
    }

    def __init__(
        self,
        policy: str | type[RecurrentActorCriticPolicy],
        env: GymEnv | str,
        *args: Any,
        noise_resample: str = "rollout",
        **kwargs: Any,
    ) -> None:
        policy_kwargs = kwargs["policy_kwargs"] = dict(kwargs.get("policy_kwargs") or {})  # not the caller's dict
        NoiseConfig(**{k: v for k, v in policy_kwargs.items() if k in NoiseConfig.__dataclass_fields__})
        self._init_noise_options(noise_resample)
        self._check_action_space(env)
        setup = kwargs.pop("_init_setup_model", True)
        super().__init__(policy, env, *args, _init_setup_model=False, **kwargs)  # type: ignore[misc]
        self._check_policy_for_space(policy)
        if setup:
            self._setup_model()
