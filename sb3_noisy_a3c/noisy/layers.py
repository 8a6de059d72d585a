"""NoisyNet linear layer (Fortunato et al. 2018) with the paper's Kaiming variant.

Paper: Sec. III-B, Eq. (9): independent and factorized Gaussian noise in the fully
connected layers; sigma_w drawn from a Kaiming normal, sigma_b from a normal, and the
noise tensor epsilon_w redrawn from a Kaiming normal, epsilon_b from a normal.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_noisy_a3c.common.validation import check_int, check_positive

NoiseType = Literal["independent", "factorized"]
NoiseInit = Literal["deepmind", "kaiming"]

NOISE_TYPES: tuple[str, ...] = ("independent", "factorized")
NOISE_INITS: tuple[str, ...] = ("deepmind", "kaiming")

#: Default ``sigma_init`` per (noise_type, noise_init); see :class:`NoisyLinear`.
DEFAULT_SIGMA_INIT: dict[tuple[str, str], float] = {
    ("independent", "deepmind"): 0.017,  # Fortunato et al., Sec. 3.2: sigma_{i,j} = 0.017
    ("factorized", "deepmind"): 0.5,  # Fortunato et al., Sec. 3.2: sigma_0 = 0.5
    ("independent", "kaiming"): 1.0,  # gain on the std of Eq. (9)
    ("factorized", "kaiming"): 1.0,
}


def kaiming_std(fan_in: int, negative_slope: float = 0.0) -> float:
    """
    Standard deviation of the Kaiming normal distribution.

    Paper: Eq. (9), theta = sqrt(2 / ((1 + c^2) * f)), with ``c`` the negative slope of the
    following (leaky) ReLU and ``f`` the fan-in of the layer.

    :param fan_in: Number of inputs of the layer (``f``)
    :param negative_slope: Negative slope of the following activation (``c``)
    :return: The standard deviation
    """
    check_int("fan_in", fan_in)
    return math.sqrt(2.0 / ((1.0 + negative_slope**2) * fan_in))


def scale_noise(x: th.Tensor) -> th.Tensor:
    """
    The function f(x) = sgn(x) * sqrt(|x|) of factorized Gaussian noise (Fortunato et al., Eq. 11).

    :param x: Standard normal samples
    :return: f(x), element-wise
    """
    return x.sign() * x.abs().sqrt()


@dataclass(frozen=True)
class NoiseConfig:
    """
    How the noisy layers of a policy draw and initialise their noise.

    :param noise_type: ``"independent"`` (one epsilon per weight) or ``"factorized"``
        (outer product of two vectors, f(x) = sgn(x) sqrt|x|)
    :param noise_init: ``"deepmind"`` (Fortunato et al. 2018) or ``"kaiming"`` (the paper, Eq. 9)
    :param sigma_init: Noise scale; ``None`` takes the default of the pair (type, init):
        the initial sigma for deepmind-independent (0.017), sigma_0 for deepmind-factorized
        (sigma = sigma_0 / sqrt(p), 0.5), and a gain on the std of Eq. (9) for kaiming (1.0)
    :param negative_slope: ``c`` of Eq. (9), the negative slope of the activation after the layer
    """

    noise_type: str = "independent"
    noise_init: str = "deepmind"
    sigma_init: float | None = None
    negative_slope: float = 0.0

    def __post_init__(self) -> None:
        if self.noise_type not in NOISE_TYPES:
            raise ValueError(f"Unknown noise_type {self.noise_type!r}; accepted values: {', '.join(NOISE_TYPES)}")
        if self.noise_init not in NOISE_INITS:
            raise ValueError(f"Unknown noise_init {self.noise_init!r}; accepted values: {', '.join(NOISE_INITS)}")
        if self.sigma_init is not None:  # None: the initialisation's own default
            check_positive("sigma_init", self.sigma_init, allow_zero=True)
        check_positive("negative_slope", self.negative_slope, allow_zero=True)

    @property
    def sigma(self) -> float:
        """The noise scale in use (``sigma_init`` or the default of the pair type/init)."""
        if self.sigma_init is not None:
            return self.sigma_init
        return DEFAULT_SIGMA_INIT[(self.noise_type, self.noise_init)]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class NoisyLinear(nn.Module):
    """
    Linear layer y = (mu_w + sigma_w * eps_w) x + (mu_b + sigma_b * eps_b).

    ``mu`` and ``sigma`` are learned parameters; ``eps`` lives in buffers (saved with the state
    dict and moved by ``.to(device)``) and changes only when :meth:`sample_noise` is called.
    Whether the noise is applied is an explicit flag (:meth:`set_noise`, :meth:`remove_noise`),
    never ``train()``/``eval()``: SB3 puts the policy in eval mode while it collects rollouts.

    Initialisations, with p = ``in_features``:

    - deepmind, independent: mu ~ U(-sqrt(3/p), sqrt(3/p)), sigma = 0.017, eps ~ N(0, 1)
    - deepmind, factorized: mu ~ U(-1/sqrt(p), 1/sqrt(p)), sigma = sigma_0 / sqrt(p),
      eps_w = f(eps_out) f(eps_in)^T, eps_b = f(eps_out)
    - kaiming (the paper, Eq. 9): mu as deepmind for the noise type; with
      theta = sqrt(2 / ((1 + c^2) p)), sigma_w ~ N(0, (gain theta)^2) and
      sigma_b ~ N(0, (gain theta)^2), gain = ``sigma_init`` (default 1); independent:
      eps_w ~ N(0, theta^2) (a Kaiming normal), eps_b ~ N(0, 1); factorized: eps_w is the
      deepmind rank-1 matrix scaled by theta, eps_b = f(eps_out)

    :param in_features: Size of each input sample
    :param out_features: Size of each output sample
    :param noise_type: ``"independent"`` or ``"factorized"``
    :param noise_init: ``"deepmind"`` or ``"kaiming"``
    :param sigma_init: Noise scale (see :class:`NoiseConfig`); ``None`` for the default
    :param negative_slope: ``c`` in Eq. (9)
    :param bias: Whether the layer has a bias
    :param device: Device of the parameters
    :param dtype: Data type of the parameters
    """

    weight_epsilon: th.Tensor
    bias_epsilon: th.Tensor | None

    def __init__(
        self,
        in_features: int,
        out_features: int,
        noise_type: str = "independent",
        noise_init: str = "deepmind",
        sigma_init: float | None = None,
        negative_slope: float = 0.0,
        bias: bool = True,
        device: th.device | str | None = None,
        dtype: th.dtype | None = None,
    ) -> None:
        super().__init__()
        check_int("in_features", in_features)
        check_int("out_features", out_features)
        self.config = NoiseConfig(noise_type, noise_init, sigma_init, negative_slope)
        self.in_features = in_features
        self.out_features = out_features
        factory: dict[str, Any] = {"device": device, "dtype": dtype}
        self.weight_mu = nn.Parameter(th.empty(out_features, in_features, **factory))
        self.weight_sigma = nn.Parameter(th.empty(out_features, in_features, **factory))
        self.register_buffer("weight_epsilon", th.zeros(out_features, in_features, **factory))
        if bias:
            self.bias_mu: nn.Parameter | None = nn.Parameter(th.empty(out_features, **factory))
            self.bias_sigma: nn.Parameter | None = nn.Parameter(th.empty(out_features, **factory))
            self.register_buffer("bias_epsilon", th.zeros(out_features, **factory))
        else:
            self.bias_mu = self.bias_sigma = None
            self.register_buffer("bias_epsilon", None)
        # The switch is a plain attribute, not train()/eval(), so SB3's eval mode keeps the noise.
        self.noise_enabled = True
        #: Per-sample noise (:meth:`use_sample_noise`): stacked epsilons of several draws and each sample's draw
        self.sample_noise_bank: tuple[th.Tensor, th.Tensor | None, th.Tensor] | None = None
        self.reset_parameters()
        self.sample_noise()

    @classmethod
    def from_linear(cls, linear: nn.Linear, config: NoiseConfig, keep_weights: bool = False) -> NoisyLinear:
        """
        A noisy layer of the same shape, device and dtype as ``linear``.

        :param linear: The layer to replace
        :param config: Noise type, initialisation and scale
        :param keep_weights: Take ``mu`` from ``linear``'s weights and bias (e.g. SB3's orthogonal
            initialisation) instead of the noise initialisation's own; sigma is initialised as usual
        """
        layer = cls(
            linear.in_features,
            linear.out_features,
            noise_type=config.noise_type,
            noise_init=config.noise_init,
            sigma_init=config.sigma_init,
            negative_slope=config.negative_slope,
            bias=linear.bias is not None,
            device=linear.weight.device,
            dtype=linear.weight.dtype,
        )
        if keep_weights:
            with th.no_grad():
                layer.weight_mu.copy_(linear.weight)
                if linear.bias is not None and layer.bias_mu is not None:
                    layer.bias_mu.copy_(linear.bias)
        return layer

    @property
    def noise_type(self) -> str:
        return self.config.noise_type

    @property
    def noise_init(self) -> str:
        return self.config.noise_init

    @property
    def theta(self) -> float:
        """The std of Eq. (9) for this layer's fan-in (the Kaiming normal of eps_w)."""
        return kaiming_std(self.in_features, self.config.negative_slope)

    @th.no_grad()
    def reset_parameters(self) -> None:
        """Initialise mu and sigma as the configured initialisation prescribes."""
        p = self.in_features
        bound = math.sqrt(3.0 / p) if self.noise_type == "independent" else 1.0 / math.sqrt(p)
        self.weight_mu.uniform_(-bound, bound)
        if self.bias_mu is not None:
            self.bias_mu.uniform_(-bound, bound)

        if self.noise_init == "kaiming":
            # Eq. (9): sigma_w from a Kaiming normal, sigma_b from a normal of the same scale;
            # sigma_init is a gain on that std
            std = self.config.sigma * self.theta
            self.weight_sigma.normal_(0.0, std)
            if self.bias_sigma is not None:
                self.bias_sigma.normal_(0.0, std)
        else:
            sigma = self.config.sigma if self.noise_type == "independent" else self.config.sigma / math.sqrt(p)
            self.weight_sigma.fill_(sigma)
            if self.bias_sigma is not None:
                self.bias_sigma.fill_(sigma)

    @th.no_grad()
    def sample_noise(self, generator: th.Generator | None = None) -> None:
        """
        Draw a new epsilon and switch the noise on.

        :param generator: Optional torch generator (default: torch's global one, seeded by SB3)
        """
        w_eps, b_eps = self.weight_epsilon, self.bias_epsilon
        kwargs: dict[str, Any] = {"device": w_eps.device, "dtype": w_eps.dtype, "generator": generator}
        if self.noise_type == "independent":
            eps_w = th.randn(w_eps.shape, **kwargs)
            if self.noise_init == "kaiming":
                eps_w.mul_(self.theta)  # a Kaiming normal, Eq. (9)
            w_eps.copy_(eps_w)
            if b_eps is not None:
                b_eps.copy_(th.randn(b_eps.shape, **kwargs))
        else:
            eps_in = scale_noise(th.randn(self.in_features, **kwargs))
            eps_out = scale_noise(th.randn(self.out_features, **kwargs))
            eps_w = th.outer(eps_out, eps_in)
            if self.noise_init == "kaiming":
                eps_w.mul_(self.theta)
            w_eps.copy_(eps_w)
            if b_eps is not None:
                b_eps.copy_(eps_out)
        self.noise_enabled = True

    def set_noise(self, enabled: bool) -> None:
        """
        Switch the noise on (the current epsilon) or off (the mean weights mu).

        :param enabled: Whether to apply the noise in :meth:`forward`
        """
        self.noise_enabled = bool(enabled)

    def remove_noise(self) -> None:
        """Act on the mean weights; the current epsilon is kept for :meth:`set_noise`."""
        self.noise_enabled = False

    def effective_weight(self) -> th.Tensor:
        """The weight matrix used by :meth:`forward` in the current noise state."""
        if self.noise_enabled:
            return self.weight_mu + self.weight_sigma * self.weight_epsilon
        return self.weight_mu

    def effective_bias(self) -> th.Tensor | None:
        """The bias used by :meth:`forward` in the current noise state."""
        if self.bias_mu is None or self.bias_sigma is None:
            return None
        if self.noise_enabled:
            assert self.bias_epsilon is not None
            return self.bias_mu + self.bias_sigma * self.bias_epsilon
        return self.bias_mu

    def use_sample_noise(self, weight_eps: th.Tensor | None, bias_eps: th.Tensor | None, draw: th.Tensor | None) -> None:
        """
        Apply a different noise draw to each sample of the batch (while the noise is on), or stop (None).

        :param weight_eps: epsilon_w of every draw, shape (draws, out_features, in_features)
        :param bias_eps: epsilon_b of every draw, shape (draws, out_features), or None without bias
        :param draw: For each sample of the next batches, the index of its draw, shape (batch,)
        """
        self.sample_noise_bank = None if weight_eps is None or draw is None else (weight_eps, bias_eps, draw)

    def forward(self, x: th.Tensor) -> th.Tensor:
        if self.noise_enabled and self.sample_noise_bank is not None:
            return self._forward_per_sample(x)
        return F.linear(x, self.effective_weight(), self.effective_bias())

    def _forward_per_sample(self, x: th.Tensor) -> th.Tensor:
        """The forward pass with each sample's own draw: one matrix product per draw over its samples
        (a per-sample weight tensor would take batch x out x in memory)."""
        assert self.sample_noise_bank is not None
        weight_eps, bias_eps, draw = self.sample_noise_bank
        if x.dim() != 2 or x.shape[0] != draw.shape[0]:
            raise ValueError(f"per-sample noise for {draw.shape[0]} samples, got an input of shape {tuple(x.shape)}")
        order = th.argsort(draw, stable=True)
        draws, counts = th.unique_consecutive(draw[order], return_counts=True)
        parts = []
        for d, rows in zip(draws.tolist(), th.split(order, counts.tolist()), strict=True):
            weight = self.weight_mu + self.weight_sigma * weight_eps[d]  # the weights the action was chosen with
            bias = None
            if self.bias_mu is not None and self.bias_sigma is not None and bias_eps is not None:
                bias = self.bias_mu + self.bias_sigma * bias_eps[d]
            parts.append(F.linear(x[rows], weight, bias))
        return th.cat(parts)[th.argsort(order)]  # back in the samples' order

    def sigma_mean(self) -> float:
        """Mean |sigma| over weights and biases, the quantity logged under ``noise/``."""
        total = self.weight_sigma.detach().abs().sum()
        count = self.weight_sigma.numel()
        if self.bias_sigma is not None:
            total = total + self.bias_sigma.detach().abs().sum()
            count += self.bias_sigma.numel()
        return float(total / count)

    def extra_repr(self) -> str:
        return (
            f"in_features={self.in_features}, out_features={self.out_features}, bias={self.bias_mu is not None}, "
            f"noise_type={self.noise_type}, noise_init={self.noise_init}, sigma_init={self.config.sigma}"
        )
