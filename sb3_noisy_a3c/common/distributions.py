"""A Gaussian policy's likelihood of the action the env executes, once SB3 has clipped it to the bounds."""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution, sum_independent_dims


class ClippedDiagGaussianDistribution(DiagGaussianDistribution):
    """
    SB3's diagonal Gaussian, with the log-likelihood of the clipped action (the clipped action policy gradient,
    Fujita and Maeda 2018): SB3 clips a sampled action to the Box's bounds before the env steps, so every
    sample at or past a bound acts the same, and its likelihood is that of the whole tail past the bound,
    ``log Phi((low - mu) / sigma)`` or ``log Phi((mu - high) / sigma)`` per axis. The plain Gaussian's
    likelihood there still depends on how far past the bound the sample lies: with the mean outside the
    bounds its gradient is noise with no pull back, and the mean walks on past them (where the axis no
    longer explores). Inside the bounds both are the same. Sampling, the mode and the entropy are the
    Gaussian's.

    :param action_dim: Dimension of the action space
    :param low: Lower bounds of the action space (finite)
    :param high: Upper bounds of the action space (finite)
    """

    def __init__(self, action_dim: int, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__(action_dim)
        self.low = th.as_tensor(low, dtype=th.float32)
        self.high = th.as_tensor(high, dtype=th.float32)

    @classmethod
    def for_space(cls, action_space: spaces.Space) -> ClippedDiagGaussianDistribution:
        """
        The distribution of a Box action space with finite bounds.

        :param action_space: The policy's action space
        :raises ValueError: Another space, or a Box with an infinite bound (nothing is clipped there)
        """
        if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
            raise ValueError(f"clipped_gaussian needs a one-dimensional Box action space, not {action_space}")
        if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
            raise ValueError(f"clipped_gaussian needs finite action bounds (SB3 clips to them), not {action_space}")
        return cls(int(action_space.shape[0]), action_space.low, action_space.high)

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        mean, std = self.distribution.mean, self.distribution.stddev
        low, high = self.low.to(actions), self.high.to(actions)
        # log_ndtr is finite for any finite argument, so the branches th.where leaves out carry no NaN gradient
        below = th.special.log_ndtr((low - mean) / std)
        above = th.special.log_ndtr((mean - high) / std)
        log_prob = th.where(actions <= low, below, th.where(actions >= high, above, self.distribution.log_prob(actions)))
        return sum_independent_dims(log_prob)
