"""Noise handling shared by the noisy on-policy algorithms (NoisyA3C, NoisyPPO)."""

from __future__ import annotations

from typing import Any, ClassVar

from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.vec_env import VecEnv

from sb3_noisy_a3c.common.validation import check_choice
from sb3_noisy_a3c.policies import NoisyActorCriticPolicy

NOISE_RESAMPLE: tuple[str, ...] = ("rollout", "step")
SUPPORTED_ACTION_SPACES: tuple[type[spaces.Space], ...] = (
    spaces.Discrete,
    spaces.MultiDiscrete,
    spaces.MultiBinary,
    spaces.Box,
)


class NoisyAlgorithmMixin:
    """
    Mixin for SB3 on-policy algorithms with noisy policies.

    - Noise is drawn once at the start of each rollout (``noise_resample="rollout"``, as in
      NoisyNet-A3C) and held fixed while acting and during that rollout's gradient step(s);
      ``"step"`` draws a new sample before every environment step.
    - SB3's eval mode during rollouts does not touch the noise (it is an explicit switch).
    - Mean |sigma| of every noisy layer is recorded under ``noise/``.
    - Unknown policy names and Dict observations with a non-Dict policy raise a ValueError.

    Put it first in the bases: ``class NoisyPPO(NoisyAlgorithmMixin, PPO)``.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]]
    logger: Any
    observation_space: spaces.Space
    noise_resample: str

    def _init_noise_options(self, noise_resample: str) -> None:
        check_choice("noise_resample", noise_resample, NOISE_RESAMPLE)
        self.noise_resample = noise_resample

    def _get_policy_from_name(self, policy_name: str) -> type[BasePolicy]:
        if policy_name in self.policy_aliases:
            return self.policy_aliases[policy_name]
        raise ValueError(
            f"Unknown policy {policy_name!r} for {type(self).__name__}; "
            f"registered names: {', '.join(self.policy_aliases)} (or pass a policy class)"
        )

    def _check_policy_for_space(self, policy: str | type[BasePolicy]) -> None:
        """Dict observations need a MultiInput policy: say so before SB3 fails deep inside."""
        space = getattr(self, "observation_space", None)  # absent while SB3's load() rebuilds the model
        if isinstance(space, spaces.Dict) and isinstance(policy, str) and "MultiInput" not in policy:
            multi = [name for name in self.policy_aliases if "MultiInput" in name]
            raise ValueError(
                f"{policy} cannot take a Dict observation space; use {' or '.join(multi)} "
                f"(observation keys: {', '.join(space.spaces)})"
            )

    def _check_action_space(self, env: Any) -> None:
        """A ValueError naming the accepted action spaces (SB3 only asserts)."""
        space = getattr(env, "action_space", None)
        if space is not None and not isinstance(space, SUPPORTED_ACTION_SPACES):
            accepted = ", ".join(cls.__name__ for cls in SUPPORTED_ACTION_SPACES)
            raise ValueError(f"{type(self).__name__} supports {accepted} action spaces, got {space}")

    @property
    def noisy_policy(self) -> NoisyActorCriticPolicy | None:
        """The policy if it has noisy layers, else ``None`` (plain SB3 policies are accepted)."""
        policy = getattr(self, "policy", None)  # set by the algorithm's _setup_model
        return policy if isinstance(policy, NoisyActorCriticPolicy) else None

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        policy = self.noisy_policy
        if policy is None:
            return self._rollout_loop(env, callback, rollout_buffer, n_rollout_steps)
        if self.noise_resample == "rollout":
            # One noise sample per rollout, kept for the gradient step that follows
            policy.sample_noise()
        else:
            policy.set_noise(True)
        policy.resample_noise_each_forward = self.noise_resample == "step"
        try:
            return self._rollout_loop(env, callback, rollout_buffer, n_rollout_steps)
        finally:
            policy.resample_noise_each_forward = False

    def _rollout_loop(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int) -> bool:
        """The loop that fills the buffer: SB3's, unless the algorithm has a faster one for ``env``."""
        return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)  # type: ignore[misc]

    def _record_noise(self) -> None:
        policy = self.noisy_policy
        if policy is None:
            return
        for name, value in policy.noise_sigma_means().items():
            self.logger.record(f"noise/sigma_mean_{name.replace('.', '_')}", value)
