"""sb3-contrib's recurrent (LSTM) actor-critic policy with NoisyNet action and value heads."""

from __future__ import annotations

from typing import Any

import torch as th
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from sb3_contrib.common.recurrent.type_aliases import RNNStates

from sb3_noisy_a3c.policies import NoisyActorCriticPolicy


class NoisyRecurrentActorCriticPolicy(NoisyActorCriticPolicy, RecurrentActorCriticPolicy):
    """
    :class:`~sb3_contrib.common.recurrent.policies.RecurrentActorCriticPolicy` (an LSTM between the
    features extractor and the MLP) whose action and value heads are NoisyNet layers, as in the
    recurrent NoisyNet-A3C of Fortunato et al. (2018).

    The noise options and controls are :class:`~sb3_noisy_a3c.policies.NoisyActorCriticPolicy`'s
    (``noise_type``, ``noise_init``, ``sigma_init``, ``noisy_extractor`` ..., ``sample_noise``,
    ``mean_weights``); the LSTM options (``lstm_hidden_size``, ``n_lstm_layers``, ``shared_lstm``,
    ``enable_critic_lstm``, ``lstm_kwargs``) and the rest are sb3-contrib's. The LSTMs themselves stay
    plain (``noisy_extractor`` makes the features extractor's and the MLP's linear layers noisy).
    ``deterministic=True`` acts on the mean weights.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule
    :param args: RecurrentActorCriticPolicy's positional arguments
    :param kwargs: The noise options of NoisyActorCriticPolicy and RecurrentActorCriticPolicy's options
    """

    def __init__(self, observation_space: Any, action_space: Any, lr_schedule: Any, *args: Any, **kwargs: Any) -> None:
        # NoisyActorCriticPolicy swaps the heads inside ActorCriticPolicy._build; sb3-contrib then adds
        # the LSTMs and builds the optimizer again over all the parameters
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        lstm = self.lstm_actor
        data.update(
            lstm_hidden_size=lstm.hidden_size,
            n_lstm_layers=lstm.num_layers,
            shared_lstm=self.shared_lstm,
            enable_critic_lstm=self.enable_critic_lstm,
            lstm_kwargs=self.lstm_kwargs,
        )
        return data

    def forward(  # type: ignore[override]
        self,
        obs: th.Tensor,
        lstm_states: RNNStates,
        episode_starts: th.Tensor,
        deterministic: bool = False,
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RNNStates]:
        if self.resample_noise_each_forward:
            self.sample_noise()
        if deterministic:
            with self.mean_weights():
                return RecurrentActorCriticPolicy.forward(self, obs, lstm_states, episode_starts, deterministic=True)
        return RecurrentActorCriticPolicy.forward(self, obs, lstm_states, episode_starts, deterministic=False)

    def _predict(  # type: ignore[override]
        self,
        observation: th.Tensor,
        lstm_states: tuple[th.Tensor, th.Tensor],
        episode_starts: th.Tensor,
        deterministic: bool = False,
    ) -> tuple[th.Tensor, tuple[th.Tensor, ...]]:
        # deterministic=True acts greedily on the mean weights; False keeps the current noise
        if deterministic:
            with self.mean_weights():
                return RecurrentActorCriticPolicy._predict(self, observation, lstm_states, episode_starts, True)
        return RecurrentActorCriticPolicy._predict(self, observation, lstm_states, episode_starts, False)


NoisyMlpLstmPolicy = NoisyRecurrentActorCriticPolicy
