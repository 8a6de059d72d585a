"""NoisyNet layers and helpers."""

from sb3_noisy_a3c.noisy.layers import (
    NOISE_INITS,
    NOISE_TYPES,
    NoiseConfig,
    NoisyLinear,
    kaiming_std,
    scale_noise,
)
from sb3_noisy_a3c.noisy.utils import noisy_modules, replace_linear_layers, sample_noise, set_noise

__all__ = [
    "NOISE_INITS",
    "NOISE_TYPES",
    "NoiseConfig",
    "NoisyLinear",
    "kaiming_std",
    "noisy_modules",
    "replace_linear_layers",
    "sample_noise",
    "scale_noise",
    "set_noise",
]
