"""robosuite-derived human-to-robot cup handover environments (paper Sec. III-A and IV).

Importing the package registers the Gymnasium environment ``robot_envs/CupHandover-v0``.
"""

import gymnasium

from robot_envs.hand import HandScript
from robot_envs.scene import CameraConfig, CupConfig, CupHandoverScene, HandConfig, SceneConfig

ENV_ID = "robot_envs/CupHandover-v0"

if ENV_ID not in gymnasium.registry:
    # the scene reports its own time limit as a truncation: no TimeLimit wrapper
    gymnasium.register(id=ENV_ID, entry_point="robot_envs.gym_env:CupHandoverEnv")

__all__ = ["ENV_ID", "CameraConfig", "CupConfig", "CupHandoverScene", "HandConfig", "HandScript", "SceneConfig"]
