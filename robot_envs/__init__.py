"""robosuite-derived human-to-robot cup handover environments (paper Sec. III-A and IV)."""

from robot_envs.hand import HandScript
from robot_envs.scene import CameraConfig, CupConfig, CupHandoverScene, HandConfig, SceneConfig

__all__ = ["CameraConfig", "CupConfig", "CupHandoverScene", "HandConfig", "HandScript", "SceneConfig"]
