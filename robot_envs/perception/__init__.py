"""The camera pose pipeline of the paper's Sec. III-A: rotated box, depth, back-projection, orientation.

Paper: Sec. III-A, Fig. 1-2, Eq. (1)-(5).
"""

from robot_envs.perception.detector import BoxDetection, CupDetector, DarkCupDetector, NotFound
from robot_envs.perception.geometry import (
    CameraIntrinsics,
    ToolOffset,
    back_project,
    box_center_angle,
    extrinsic_matrix,
    image_angle,
    matrix_from_rpy,
    object_rotation_in_camera,
    object_rotation_in_world,
    project,
    ray_direction,
    rpy_from_matrix,
    silhouette_box_offset,
    surface_to_axis,
    tracking_point,
)
from robot_envs.perception.noise import SensorNoise
from robot_envs.perception.pipeline import CupPose, PipelineConfig, depth_at_center, estimate_pose, perceive, size_check
from robot_envs.perception.renderer import Frame, RenderQuality, RgbdRenderer, Roi, metric_depth

__all__ = [
    "BoxDetection",
    "CameraIntrinsics",
    "CupDetector",
    "CupPose",
    "DarkCupDetector",
    "Frame",
    "NotFound",
    "PipelineConfig",
    "RenderQuality",
    "RgbdRenderer",
    "Roi",
    "SensorNoise",
    "ToolOffset",
    "back_project",
    "box_center_angle",
    "depth_at_center",
    "estimate_pose",
    "extrinsic_matrix",
    "image_angle",
    "matrix_from_rpy",
    "metric_depth",
    "object_rotation_in_camera",
    "object_rotation_in_world",
    "perceive",
    "project",
    "ray_direction",
    "rpy_from_matrix",
    "silhouette_box_offset",
    "size_check",
    "surface_to_axis",
    "tracking_point",
]
