"""Features extractors beside SB3's own (``stable_baselines3.common.torch_layers``)."""

from __future__ import annotations

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["MinAtarCNN"]


class MinAtarCNN(BaseFeaturesExtractor):
    """
    The small CNN of MinAtar (Young and Tian 2019): one 3x3 convolution with 16 filters, stride 1, then a
    fully connected layer. SB3's ``NatureCNN`` needs 36x36 images at least; MinAtar's observations are 10x10
    grids of C boolean channels (one per object kind), channels last, which SB3 does not treat as images (it
    only transposes ``uint8`` Boxes), so this extractor takes them as they are.

    Use it with the noisy CNN policy: ``NoisyA3C("NoisyCnnPolicy", "MinAtar/Breakout-v1",
    policy_kwargs=dict(features_extractor_class=MinAtarCNN))``; with ``noisy_extractor=True`` its fully
    connected layer is noisy too.

    :param observation_space: A 3-D Box, (height, width, channels) with ``channels_last`` (MinAtar's layout),
        else (channels, height, width)
    :param features_dim: Units of the fully connected layer (MinAtar's network: 128)
    :param n_filters: Filters of the convolution (MinAtar's: 16)
    :param channels_last: Whether the channels are the observation's last axis
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        features_dim: int = 128,
        n_filters: int = 16,
        channels_last: bool = True,
    ) -> None:
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 3:
            shape = getattr(observation_space, "shape", None)
            raise ValueError(
                f"MinAtarCNN needs a 3-D Box observation space (height, width, channels), got {observation_space} "
                f"(shape {shape}); for flat observations use the Mlp policies"
            )
        if features_dim < 1 or n_filters < 1:
            raise ValueError(f"features_dim and n_filters must be >= 1, got {features_dim} and {n_filters}")
        height, width, channels = (
            observation_space.shape if channels_last else (*observation_space.shape[1:], observation_space.shape[0])
        )
        if min(height, width) < 3:
            raise ValueError(
                f"MinAtarCNN's 3x3 convolution needs a grid of at least 3x3, got {height}x{width} "
                f"(observation shape {observation_space.shape}, channels_last={channels_last})"
            )
        super().__init__(observation_space, features_dim)
        self.channels_last = channels_last
        self.cnn = nn.Sequential(nn.Conv2d(channels, n_filters, kernel_size=3, stride=1), nn.ReLU(), nn.Flatten())
        self.linear = nn.Sequential(nn.Linear(n_filters * (height - 2) * (width - 2), features_dim), nn.ReLU())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """
        :param observations: A batch of observations, as floats (SB3's ``preprocess_obs`` casts booleans)
        :return: The features, (batch, features_dim)
        """
        # (N, H, W, C) -> (N, C, H, W): a view whose strides are already channels-last memory
        x = observations.permute(0, 3, 1, 2) if self.channels_last else observations
        return self.linear(self.cnn(x))
