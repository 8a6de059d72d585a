"""The camera pose pipeline of the paper's Sec. III-A: rotated box, depth, back-projection, orientation.

Paper: Sec. III-A, Fig. 1-2, Eq. (1)-(5).

Layers: :mod:`~robot_envs.perception.geometry`, :mod:`~robot_envs.perception.noise` and
:mod:`~robot_envs.perception.camera` (the :class:`~robot_envs.perception.camera.Camera` protocol the pipeline
looks through) are plain numpy; :mod:`~robot_envs.perception.detector` and :mod:`~robot_envs.perception.pipeline`
add OpenCV, :mod:`~robot_envs.perception.renderer` adds mujoco. The package imports none of them until one of the
names below is used (PEP 562), so that ``import robot_envs.perception.geometry`` needs neither OpenCV nor mujoco.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from robot_envs.perception.camera import Camera, Frame, FrameRenderer, Roi
    from robot_envs.perception.detector import (
        BoxDetection,
        ColourCupDetector,
        CupDetector,
        DarkCupDetector,
        NotFound,
        RegionCupDetector,
        ShapeCupDetector,
        detector_for_colour,
    )
    from robot_envs.perception.geometry import (
        CameraIntrinsics,
        ToolOffset,
        back_project,
        box_center_angle,
        cylinder_axis,
        cylinder_centre,
        extrinsic_matrix,
        image_angle,
        look_at_extrinsic,
        matrix_from_rpy,
        object_rotation_from_axis,
        object_rotation_in_camera,
        object_rotation_in_world,
        point_map,
        project,
        ray_direction,
        rpy_from_matrix,
        silhouette_box_offset,
        surface_to_axis,
        tracking_point,
    )
    from robot_envs.perception.noise import SensorNoise
    from robot_envs.perception.pipeline import CupPose, PipelineConfig, depth_at_center, estimate_pose, perceive, size_check
    from robot_envs.perception.renderer import RenderQuality, RgbdRenderer, metric_depth

#: The submodule of each name the package exports, imported on first access
_MODULES: dict[str, tuple[str, ...]] = {
    "camera": ("Camera", "Frame", "FrameRenderer", "Roi"),
    "detector": (
        "BoxDetection",
        "ColourCupDetector",
        "CupDetector",
        "DarkCupDetector",
        "NotFound",
        "RegionCupDetector",
        "ShapeCupDetector",
        "detector_for_colour",
    ),
    "geometry": (
        "CameraIntrinsics",
        "ToolOffset",
        "back_project",
        "box_center_angle",
        "cylinder_axis",
        "cylinder_centre",
        "extrinsic_matrix",
        "image_angle",
        "look_at_extrinsic",
        "matrix_from_rpy",
        "object_rotation_from_axis",
        "object_rotation_in_camera",
        "object_rotation_in_world",
        "point_map",
        "project",
        "ray_direction",
        "rpy_from_matrix",
        "silhouette_box_offset",
        "surface_to_axis",
        "tracking_point",
    ),
    "noise": ("SensorNoise",),
    "pipeline": ("CupPose", "PipelineConfig", "depth_at_center", "estimate_pose", "perceive", "size_check"),
    "renderer": ("RenderQuality", "RgbdRenderer", "metric_depth"),
}
_LAZY: dict[str, str] = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "BoxDetection",
    "Camera",
    "CameraIntrinsics",
    "ColourCupDetector",
    "CupDetector",
    "CupPose",
    "DarkCupDetector",
    "Frame",
    "FrameRenderer",
    "NotFound",
    "PipelineConfig",
    "RegionCupDetector",
    "RenderQuality",
    "RgbdRenderer",
    "Roi",
    "SensorNoise",
    "ShapeCupDetector",
    "ToolOffset",
    "back_project",
    "box_center_angle",
    "cylinder_axis",
    "cylinder_centre",
    "depth_at_center",
    "detector_for_colour",
    "estimate_pose",
    "extrinsic_matrix",
    "image_angle",
    "look_at_extrinsic",
    "matrix_from_rpy",
    "metric_depth",
    "object_rotation_from_axis",
    "object_rotation_in_camera",
    "object_rotation_in_world",
    "perceive",
    "point_map",
    "project",
    "ray_direction",
    "rpy_from_matrix",
    "silhouette_box_offset",
    "size_check",
    "surface_to_axis",
    "tracking_point",
]
