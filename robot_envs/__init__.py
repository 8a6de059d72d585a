"""robosuite-derived human-to-robot cup handover environments (paper Sec. III-A and IV).

Importing the package registers the Gymnasium environment ``robot_envs/CupHandover-v0`` by entry-point string
and imports nothing heavy: the controllers (:mod:`robot_envs.control`), the hand script (:mod:`robot_envs.hand`)
and the perception geometry (:mod:`robot_envs.perception.geometry`) work without robosuite, mujoco or OpenCV.
The scene's names below are loaded on first use (PEP 562), which imports robosuite. Importing the package also
drops the five notices ``import robosuite`` logs about optional robosuite parts the scene does not use
(:mod:`robot_envs.logs`, where this is documented).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from robot_envs.logs import quiet_robosuite_notices
from robot_envs.registration import ENV_ID, VELOCITY_ENV_ID, register_envs

if TYPE_CHECKING:
    from robot_envs.hand import HandScript, HumanMotion
    from robot_envs.scene import CameraConfig, CupConfig, CupHandoverScene, HandConfig, SceneConfig

# before any robosuite import: robosuite logs its import notices while it is being imported
quiet_robosuite_notices()
register_envs()

#: Names loaded on first access, and the module each comes from
_LAZY: dict[str, str] = {
    "CameraConfig": "robot_envs.scene",
    "CupConfig": "robot_envs.scene",
    "CupHandoverScene": "robot_envs.scene",
    "HandConfig": "robot_envs.scene",
    "SceneConfig": "robot_envs.scene",
    "HandScript": "robot_envs.hand",
    "HumanMotion": "robot_envs.hand",
}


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
    "ENV_ID",
    "VELOCITY_ENV_ID",
    "CameraConfig",
    "CupConfig",
    "CupHandoverScene",
    "HandConfig",
    "HandScript",
    "HumanMotion",
    "SceneConfig",
]
