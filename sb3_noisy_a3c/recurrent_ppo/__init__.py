"""NoisyRecurrentPPO: sb3-contrib's RecurrentPPO with NoisyNet heads on its LSTM policies."""

from sb3_noisy_a3c.recurrent_ppo.policies import NoisyMlpLstmPolicy, NoisyRecurrentActorCriticPolicy
from sb3_noisy_a3c.recurrent_ppo.recurrent_ppo import NoisyRecurrentPPO

__all__ = ["NoisyMlpLstmPolicy", "NoisyRecurrentActorCriticPolicy", "NoisyRecurrentPPO"]
