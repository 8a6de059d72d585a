"""A Kinect-like sensor noise model for rendered RGB-D frames.

A rendered frame is cleaner than a Kinect V2's: its depth is exact to float precision and its colour has no
sensor noise. This model adds both, so that the pipeline can be measured on frames that look more like the
real camera's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robot_envs.validation import check_field_types, check_non_negative


@dataclass(frozen=True)
class SensorNoise:
    """
    Depth noise growing with distance, depth quantisation, and pixel noise on the colour image.

    Depth: ``z_noisy = round((z + N(0, sigma(z)^2)) / depth_step) * depth_step`` with
    ``sigma(z) = depth_sigma_1m * z^2`` (metres; the quadratic growth of structured-light and time-of-flight
    sensors; the Kinect V2 is in the order of 1.5-3 mm at 1 m). Colour: ``rgb + N(0, rgb_sigma^2)`` per
    channel and pixel, clipped to 0..255.

    :param enabled: apply the model (off: frames pass unchanged)
    :param depth_sigma_1m: depth standard deviation at 1 m, metres (> = 0)
    :param depth_step: depth quantisation, metres (the Kinect reports millimetres); 0 for none
    :param rgb_sigma: colour noise standard deviation, in 0..255 units
    """

    enabled: bool = False
    depth_sigma_1m: float = 0.003
    depth_step: float = 0.001
    rgb_sigma: float = 3.0

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("depth_sigma_1m", "depth_step", "rgb_sigma"):
            check_non_negative(name, getattr(self, name))

    def depth_sigma(self, z: float | NDArray[np.float32]) -> float | NDArray[np.float32]:
        """Standard deviation of the depth noise at depth ``z`` metres."""
        return self.depth_sigma_1m * np.square(z)

    def apply(
        self, rgb: NDArray[np.uint8], depth: NDArray[np.float32], rng: np.random.Generator
    ) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """
        Noisy copies of a frame (the inputs are not modified).

        :param rgb: (H, W, 3) uint8 colour image
        :param depth: (H, W) metric depth along the optical axis, metres
        :param rng: the noise's random generator
        """
        if not self.enabled:
            return rgb, depth
        noisy_depth = depth
        if self.depth_sigma_1m > 0:
            noisy_depth = depth + rng.standard_normal(depth.shape, dtype=np.float32) * (self.depth_sigma_1m * depth * depth)
        if self.depth_step > 0:
            noisy_depth = np.round(noisy_depth / self.depth_step) * self.depth_step
        noisy_rgb = rgb
        if self.rgb_sigma > 0:
            noisy = rgb.astype(np.float32) + rng.standard_normal(rgb.shape, dtype=np.float32) * self.rgb_sigma
            noisy_rgb = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        return noisy_rgb, noisy_depth.astype(np.float32, copy=False)
