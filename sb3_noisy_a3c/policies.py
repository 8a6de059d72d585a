"""Noisy actor-critic policies: SB3's ActorCriticPolicy with NoisyNet heads.

The networks are SB3's own (``MlpExtractor``, ``NatureCNN``, ``CombinedExtractor``); after SB3
has built and orthogonally initialised them, the chosen ``nn.Linear`` layers are swapped for
:class:`~sb3_noisy_a3c.noisy.NoisyLinear`, which initialise themselves. ``ortho_init`` therefore
never touches a noisy layer's sigma; its mean weights are SB3's initialised ones (``mu_init="sb3"``,
the default) or NoisyNet's uniform ones (``mu_init="noisynet"``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from sb3_noisy_a3c.common.distributions import ClippedDiagGaussianDistribution
from sb3_noisy_a3c.noisy.layers import NoiseConfig, NoisyLinear
from sb3_noisy_a3c.noisy.utils import noisy_modules, replace_linear_layers, sample_noise, set_noise

#: Accepted ``mu_init`` values of the noisy policies
MU_INITS: tuple[str, ...] = ("noisynet", "sb3")
#: One noise draw of a policy: (epsilon_w, epsilon_b or None) of every noisy layer
NoiseDraw = list[tuple[th.Tensor, th.Tensor | None]]


class NoisyActorCriticPolicy(ActorCriticPolicy):
    """
    Actor-critic policy whose action and value heads (and optionally the hidden layers) are
    NoisyNet layers. All of :class:`~stable_baselines3.common.policies.ActorCriticPolicy`'s
    arguments are accepted and passed on unchanged.

    Paper: Sec. III-B and Fig. 4 (noise in the fully connected layers).

    :param observation_space: Observation space
    :param action_space: Action space (Discrete, MultiDiscrete, MultiBinary or Box)
    :param lr_schedule: Learning rate schedule
    :param noise_type: ``"independent"`` or ``"factorized"`` Gaussian noise
    :param noise_init: ``"deepmind"`` (Fortunato et al. 2018; the default: on the README's example it
        ended at 200 on 5 of 5 seeds, Kaiming on 4, see docs/modules/noisy_a3c.md, "Defaults") or
        ``"kaiming"`` (the paper, Eq. 9; the ``improved-*`` presets)
    :param sigma_init: Noise scale, ``None`` for the default of (noise_type, noise_init);
        see :class:`~sb3_noisy_a3c.noisy.NoiseConfig`
    :param negative_slope: ``c`` in Eq. (9)
    :param mu_init: Initial mean weights of the noisy layers: ``"sb3"`` (the default: the weights SB3
        gave the replaced layer; with ``ortho_init``, orthogonal with gain 0.01 for the action head and 1
        for the value head, so that the first policy is near uniform, as A2C's and PPO's are: on the
        README's example it ended at 200 on 5 of 5 seeds on each of two CPUs, NoisyNet's on 5 and on 2,
        see docs/modules/noisy_a3c.md, "Defaults") or ``"noisynet"`` (the noise initialisation's uniform
        mu, Fortunato et al. 2018: the presets and the packaged YAML blocks, which were measured with it)
    :param noisy_action_net: Make the action head noisy
    :param noisy_value_net: Make the value head noisy
    :param noisy_extractor: Also make every linear layer of the MLP extractor and of the
        features extractor (e.g. NatureCNN's fully connected layer) noisy
    :param channels_last: Keep the convolutions' weights and inputs in the channels-last memory
        format (NHWC), which oneDNN convolves faster: on 2 CPU cores NatureCNN's forward+backward
        on 80 Atari frames takes 19 ms instead of 31 ms. The results are the same up to float rounding.
    :param clipped_gaussian: Box actions only: learn from the likelihood of the action the env executes once
        SB3 has clipped it to the bounds (:class:`~sb3_noisy_a3c.common.distributions.ClippedDiagGaussianDistribution`),
        so that the Gaussian's mean does not walk past the bounds; ``False`` (the default) is SB3's Gaussian
    :param kwargs: Passed to :class:`~stable_baselines3.common.policies.ActorCriticPolicy`; with
        ``use_sde=True`` (Box actions) the noisy action head gives the mean of SB3's gSDE distribution,
        and gSDE's exploration matrix (resampled by SB3's ``reset_noise``) adds its state-dependent
        noise to the actions: both explorations at once
    """

    #: Features extractor used when ``features_extractor_class`` is not given
    default_features_extractor: type[BaseFeaturesExtractor] = FlattenExtractor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Any,
        *args: Any,
        noise_type: str = "independent",
        noise_init: str = "deepmind",
        sigma_init: float | None = None,
        negative_slope: float = 0.0,
        mu_init: str = "sb3",
        noisy_action_net: bool = True,
        noisy_value_net: bool = True,
        noisy_extractor: bool = False,
        channels_last: bool = True,
        clipped_gaussian: bool = False,
        **kwargs: Any,
    ) -> None:
        kwargs.setdefault("features_extractor_class", self.default_features_extractor)
        # Set before super().__init__, which calls _build()
        self.noise_config = NoiseConfig(noise_type, noise_init, sigma_init, negative_slope)
        if mu_init not in MU_INITS:
            raise ValueError(f"Unknown mu_init {mu_init!r}; accepted values: {', '.join(MU_INITS)}")
        self.mu_init = mu_init
        self.noisy_action_net = noisy_action_net
        self.noisy_value_net = noisy_value_net
        self.noisy_extractor = noisy_extractor
        self.channels_last = channels_last
        self.clipped_gaussian = clipped_gaussian
        self.resample_noise_each_forward = False
        #: While not None, every draw of ``resample_noise_each_forward`` with its batch size (see :meth:`record_draws`)
        self.recorded_draws: list[tuple[NoiseDraw, int]] | None = None
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        if self.clipped_gaussian:
            if self.use_sde or self.squash_output:
                raise ValueError("clipped_gaussian replaces SB3's Gaussian: it cannot go with use_sde or squash_output")
            # before SB3 builds the heads from it: the same heads, another likelihood
            self.action_dist = ClippedDiagGaussianDistribution.for_space(self.action_space)
        super()._build(lr_schedule)
        cfg, keep = self.noise_config, self.mu_init == "sb3"
        if self.noisy_extractor:
            replace_linear_layers(self.mlp_extractor, cfg, keep)
            for extractor in {self.features_extractor, self.pi_features_extractor, self.vf_features_extractor}:
                replace_linear_layers(extractor, cfg, keep)
        if self.noisy_action_net:
            if isinstance(self.action_net, nn.Linear):
                self.action_net = NoisyLinear.from_linear(self.action_net, cfg, keep)
            else:  # pragma: no cover - every SB3 distribution used here has a linear head
                replace_linear_layers(self.action_net, cfg, keep)
        if self.noisy_value_net:
            self.value_net = NoisyLinear.from_linear(self.value_net, cfg, keep)  # type: ignore[assignment]
        if self.channels_last:
            for conv in (m for m in self.modules() if isinstance(m, nn.Conv2d)):
                conv.to(memory_format=th.channels_last)  # type: ignore[call-overload]  # torch's stubs omit it
                conv.register_forward_pre_hook(_channels_last_input)
        # The optimizer built by SB3 holds the replaced layers' parameters: build it again
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            noise_type=self.noise_config.noise_type,
            noise_init=self.noise_config.noise_init,
            sigma_init=self.noise_config.sigma_init,
            negative_slope=self.noise_config.negative_slope,
            mu_init=self.mu_init,
            noisy_action_net=self.noisy_action_net,
            noisy_value_net=self.noisy_value_net,
            noisy_extractor=self.noisy_extractor,
            channels_last=self.channels_last,
            clipped_gaussian=self.clipped_gaussian,
        )
        return data

    # --- noise control -------------------------------------------------------------------
    def noisy_layers(self) -> list[tuple[str, NoisyLinear]]:
        """The noisy layers of the policy, by module name."""
        return noisy_modules(self)

    def sample_noise(self) -> None:
        """Draw a new epsilon in every noisy layer and switch the noise on."""
        sample_noise(self)

    def set_noise(self, enabled: bool) -> None:
        """
        Switch the noise of every noisy layer on or off (epsilon is kept).

        :param enabled: ``False`` makes the policy act on the mean weights
        """
        set_noise(self, enabled)

    def remove_noise(self) -> None:
        """Act on the mean weights until :meth:`set_noise` or :meth:`sample_noise` is called."""
        self.set_noise(False)

    def current_draw(self) -> NoiseDraw:
        """A copy of every noisy layer's epsilon (weights, bias), in :meth:`noisy_layers` order."""
        return [
            (layer.weight_epsilon.clone(), None if layer.bias_epsilon is None else layer.bias_epsilon.clone())
            for _, layer in self.noisy_layers()
        ]

    @contextmanager
    def per_sample_noise(self, draws: list[NoiseDraw], draw: th.Tensor) -> Iterator[None]:
        """
        Context in which sample ``i`` of a batch passes through the noisy layers with ``draws[draw[i]]``.

        :param draws: Noise draws (:meth:`current_draw`)
        :param draw: The draw of each sample, shape (batch,)
        """
        self.use_draws(draws, draw)
        try:
            yield
        finally:
            self.use_draws(None, None)

    def use_draws(self, draws: list[NoiseDraw] | None, draw: th.Tensor | None) -> None:
        """
        From the next forward pass on, sample ``i`` of a batch passes through the noisy layers with
        ``draws[draw[i]]`` (while the noise is on); ``None`` returns to the layers' own epsilon.

        :param draws: Noise draws (:meth:`current_draw`), or None
        :param draw: The draw of each sample, shape (batch,), or None
        """
        for k, (_, layer) in enumerate(self.noisy_layers()):
            if draws is None or draw is None:
                layer.use_sample_noise(None, None, None)
                continue
            bias = None if draws[0][k][1] is None else th.stack([d[k][1] for d in draws])  # type: ignore[misc]
            layer.use_sample_noise(th.stack([d[k][0] for d in draws]), bias, draw)

    @contextmanager
    def mean_weights(self) -> Iterator[None]:
        """Context in which the policy acts on the mean weights; the noise state is restored after."""
        layers = [layer for _, layer in self.noisy_layers()]
        before = [layer.noise_enabled for layer in layers]
        for layer in layers:
            layer.set_noise(False)
        try:
            yield
        finally:
            for layer, enabled in zip(layers, before, strict=True):
                layer.set_noise(enabled)

    def noise_sigma_means(self) -> dict[str, float]:
        """Mean |sigma| of every noisy layer, by module name."""
        return {name: layer.sigma_mean() for name, layer in self.noisy_layers()}

    # --- acting --------------------------------------------------------------------------
    def extract_features(  # type: ignore[override]
        self, obs: PyTorchObs, features_extractor: BaseFeaturesExtractor | None = None
    ) -> th.Tensor | tuple[th.Tensor, th.Tensor]:
        if self.channels_last and isinstance(obs, th.Tensor) and obs.dim() == 4:
            # one pass from uint8 NCHW to float NHWC: SB3's preprocess_obs then only scales, keeping NHWC
            obs = obs.to(dtype=th.float32, memory_format=th.channels_last)
        return super().extract_features(obs, features_extractor)

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        if self.resample_noise_each_forward:
            self.sample_noise()
        if deterministic:
            with self.mean_weights():
                return super().forward(obs, deterministic=True)
        actions, values, log_prob = super().forward(obs, deterministic=False)
        if self.resample_noise_each_forward and self.recorded_draws is not None:
            # kept so that the update evaluates each action under the draw that chose it
            self.recorded_draws.append((self.current_draw(), actions.shape[0]))
        return actions, values, log_prob

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # deterministic=True acts greedily on the mean weights; False keeps the current noise
        if deterministic:
            with self.mean_weights():
                return super()._predict(observation, deterministic=True)
        return super()._predict(observation, deterministic=False)


def _channels_last_input(module: nn.Module, args: tuple[Any, ...]) -> tuple[Any, ...] | None:
    """Forward pre-hook of a convolution: hand it an NHWC input (a no-op after the first one)."""
    x = args[0]
    if isinstance(x, th.Tensor) and x.dim() == 4 and not x.is_contiguous(memory_format=th.channels_last):
        return (x.contiguous(memory_format=th.channels_last), *args[1:])
    return None


class NoisyActorCriticCnnPolicy(NoisyActorCriticPolicy):
    """
    :class:`NoisyActorCriticPolicy` with SB3's ``NatureCNN`` features extractor (for images).
    Arguments as for :class:`NoisyActorCriticPolicy`.
    """

    default_features_extractor = NatureCNN


class NoisyMultiInputActorCriticPolicy(NoisyActorCriticPolicy):
    """
    :class:`NoisyActorCriticPolicy` with SB3's ``CombinedExtractor`` (for Dict observations).
    Arguments as for :class:`NoisyActorCriticPolicy`.
    """

    default_features_extractor = CombinedExtractor


NoisyMlpPolicy = NoisyActorCriticPolicy
NoisyCnnPolicy = NoisyActorCriticCnnPolicy
NoisyMultiInputPolicy = NoisyMultiInputActorCriticPolicy
