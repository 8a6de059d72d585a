"""What the pose pipeline needs of a camera: rendered RGB-D frames, the intrinsics and the camera's pose.

The pipeline (:func:`robot_envs.perception.pipeline.perceive`) takes any object with the :class:`Camera`
protocol; the handover scene is one (its renderer is :class:`~robot_envs.perception.renderer.RgbdRenderer`), a
recorded sequence or a real RGB-D camera can be another. This module is plain numpy: it knows no simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from robot_envs.perception.geometry import CameraIntrinsics, FloatArray


@dataclass(frozen=True)
class Roi:
    """
    A window of the full image, in pixels: columns ``[u0, u0 + width)``, rows ``[v0, v0 + height)``.

    :param u0: first column
    :param v0: first row (counted from the image's top)
    :param width: window width
    :param height: window height
    """

    u0: int
    v0: int
    width: int
    height: int

    @classmethod
    def around(cls, center: tuple[float, float], half_size: float, intrinsics: CameraIntrinsics) -> Roi:
        """A square window of half side ``half_size`` around ``center``, clipped to the image."""
        u0 = max(0, int(np.floor(center[0] - half_size)))
        v0 = max(0, int(np.floor(center[1] - half_size)))
        u1 = min(intrinsics.width, int(np.ceil(center[0] + half_size)))
        v1 = min(intrinsics.height, int(np.ceil(center[1] + half_size)))
        return cls(u0, v0, max(1, u1 - u0), max(1, v1 - v0))


@dataclass
class Frame:
    """
    A rendered RGB-D frame (or window of one).

    :param rgb: (h, w, 3) uint8 colour, row 0 at the top
    :param depth: (h, w) float32 metric depth along the optical axis, metres, row 0 at the top
    :param roi: the window of the full image this frame covers
    """

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    roi: Roi


class FrameRenderer(Protocol):
    """
    Renders RGB-D frames of one fixed camera, the full image or a window of it.

    ``roi`` is the window the pipeline asks for next (``None``: the full frame); the pipeline sets it around a
    detection and clears it when the cup is lost.
    """

    roi: Roi | None

    def render(self, roi: Roi | None = None) -> Frame:
        """
        The frame now: the full image, or only ``roi`` at the full image's pixel scale.

        :param roi: the window to render; ``None``: the full image
        """
        ...

    def invalidate_roi(self) -> None:
        """Render the full frame next time."""
        ...


class Camera(Protocol):
    """The camera the pose pipeline looks through: its renderer, its intrinsics and its pose in the world."""

    @property
    def rgbd_renderer(self) -> FrameRenderer:
        """The camera's RGB-D renderer."""
        ...

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """The full image's intrinsics."""
        ...

    def camera_to_world(self) -> FloatArray:
        """Eq. (2): the camera's extrinsic matrix now (4x4, OpenCV axes: x right, y down, z forward)."""
        ...


class SelfFilteringCamera(Camera, Protocol):
    """A camera on a robot that knows where its own parts are (``PipelineConfig.self_filter``)."""

    def robot_pixels(self, frame: Frame) -> NDArray[np.bool_]:
        """
        The pixels of ``frame`` that show the robot itself (from its model and joint state, not from the image).

        :param frame: A rendered frame or window (its depth tells the robot from what is in front of it)
        """
        ...


__all__ = ["Camera", "Frame", "FrameRenderer", "Roi", "SelfFilteringCamera"]
