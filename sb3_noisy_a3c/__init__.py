"""sb3-noisy-a3c: asynchronous advantage actor-critic with NoisyNet exploration for Stable-Baselines3."""

from sb3_noisy_a3c.a3c import NoisyA3C, NonFiniteLossError
from sb3_noisy_a3c.common.atari import AtariVecEnv, make_atari_vec_env
from sb3_noisy_a3c.common.torch_layers import MinAtarCNN
from sb3_noisy_a3c.noisy import NoiseConfig, NoisyLinear
from sb3_noisy_a3c.policies import (
    NoisyActorCriticCnnPolicy,
    NoisyActorCriticPolicy,
    NoisyCnnPolicy,
    NoisyMlpPolicy,
    NoisyMultiInputActorCriticPolicy,
    NoisyMultiInputPolicy,
)
from sb3_noisy_a3c.ppo import NoisyPPO
from sb3_noisy_a3c.recurrent_ppo import NoisyMlpLstmPolicy, NoisyRecurrentActorCriticPolicy, NoisyRecurrentPPO
from sb3_noisy_a3c.version import __version__

__all__ = [
    "AtariVecEnv",
    "MinAtarCNN",
    "NoiseConfig",
    "NoisyA3C",
    "NoisyActorCriticCnnPolicy",
    "NoisyActorCriticPolicy",
    "NoisyCnnPolicy",
    "NoisyLinear",
    "NoisyMlpLstmPolicy",
    "NoisyMlpPolicy",
    "NoisyMultiInputActorCriticPolicy",
    "NoisyMultiInputPolicy",
    "NoisyPPO",
    "NoisyRecurrentActorCriticPolicy",
    "NoisyRecurrentPPO",
    "NonFiniteLossError",
    "__version__",
    "make_atari_vec_env",
]
