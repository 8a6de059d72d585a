"""NoisyPPO: SB3's PPO with NoisyNet policies (a few lines, thanks to the shared mixin)."""

from __future__ import annotations

from typing import Any, ClassVar

from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.type_aliases import GymEnv

from sb3_noisy_a3c.common.noisy_mixin import NoisyAlgorithmMixin
from sb3_noisy_a3c.noisy.layers import NoiseConfig
from sb3_noisy_a3c.policies import NoisyActorCriticCnnPolicy, NoisyActorCriticPolicy, NoisyMultiInputActorCriticPolicy


class NoisyPPO(NoisyAlgorithmMixin, PPO):
    """
    Proximal Policy Optimization with NoisyNet exploration.

    The noise is drawn once per rollout and held fixed through every epoch of that rollout's
    update, so the probability ratio compares the same perturbed network before and after.

    :param policy: Policy name (``NoisyMlpPolicy``, ``NoisyCnnPolicy``, ``NoisyMultiInputPolicy``,
        or SB3's names) or class
    :param env: The environment to learn from (if registered in Gymnasium, can be str)
    :param args: PPO's positional arguments, in PPO's order
    :param noise_resample: ``"rollout"`` or ``"step"`` (see :class:`~sb3_noisy_a3c.NoisyA3C`)
    :param kwargs: PPO's keyword arguments (``learning_rate``, ``n_steps``, ``policy_kwargs`` ...)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "NoisyMlpPolicy": NoisyActorCriticPolicy,
        "NoisyCnnPolicy": NoisyActorCriticCnnPolicy,
        "NoisyMultiInputPolicy": NoisyMultiInputActorCriticPolicy,
        **PPO.policy_aliases,
    }

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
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

    def train(self) -> None:
        super().train()
        self._record_noise()
