"""Helpers to find and insert noisy layers in any torch module."""

from __future__ import annotations

from torch import nn

from sb3_noisy_a3c.noisy.layers import NoiseConfig, NoisyLinear


def replace_linear_layers(module: nn.Module, config: NoiseConfig, keep_weights: bool = False) -> int:
    """
    Replace every ``nn.Linear`` inside ``module`` (recursively, in place) by a :class:`NoisyLinear`.

    :param module: The module to modify
    :param config: Noise type, initialisation and scale of the new layers
    :param keep_weights: The new layers' ``mu`` are the old layers' weights (see
        :meth:`NoisyLinear.from_linear`)
    :return: The number of layers replaced
    """
    count = 0
    for name, child in module.named_children():
        if isinstance(child, nn.Linear):
            setattr(module, name, NoisyLinear.from_linear(child, config, keep_weights))
            count += 1
        else:
            count += replace_linear_layers(child, config, keep_weights)
    return count


def noisy_modules(module: nn.Module) -> list[tuple[str, NoisyLinear]]:
    """
    The :class:`NoisyLinear` layers inside ``module``, with their qualified names.

    :param module: The module to search
    """
    return [(name, m) for name, m in module.named_modules() if isinstance(m, NoisyLinear)]


def sample_noise(module: nn.Module) -> None:
    """
    Draw new noise in every :class:`NoisyLinear` of ``module``.

    :param module: Any module (a policy, a network)
    """
    for _, layer in noisy_modules(module):
        layer.sample_noise()


def set_noise(module: nn.Module, enabled: bool) -> None:
    """
    Switch the noise of every :class:`NoisyLinear` of ``module`` on or off.

    :param module: Any module (a policy, a network)
    :param enabled: ``False`` makes the layers use their mean weights
    """
    for _, layer in noisy_modules(module):
        layer.set_noise(enabled)
