"""Registration of ``robot_envs/CupHandover-v0``, ``-v1`` and ``-v2`` with Gymnasium, by entry-point string.

Light: registering imports neither the environment nor robosuite; ``gymnasium.make`` imports
:mod:`robot_envs.gym_env` (and through it the simulator) only when it builds the env.

:func:`register_envs` runs when ``robot_envs`` is imported, and it is the package's ``gymnasium.envs`` entry point
(``pyproject.toml``), the plugin hook of Gymnasium releases before 1.0, which call it inside
``gymnasium.register``'s namespace ``robot_envs`` at ``import gymnasium``. Gymnasium 1.x no longer reads that
entry point; there, ``gym.make("robot_envs:robot_envs/CupHandover-v0")`` imports the package (light) and makes
the env in one call.
"""

from __future__ import annotations

# from the submodule, not the package: Gymnasium < 1.0 calls its plugins while `gymnasium` is still being imported
from gymnasium.envs.registration import register, registry

#: The environment's Gymnasium id: the agent picks the servo's directions
ENV_ID = "robot_envs/CupHandover-v0"
#: Where ``gymnasium.make`` finds the environment class (imported only when the env is made)
ENTRY_POINT = "robot_envs.gym_env:CupHandoverEnv"
#: The continuous-control task: the agent sets the gripper's velocity
VELOCITY_ENV_ID = "robot_envs/CupHandover-v1"
VELOCITY_ENTRY_POINT = "robot_envs.gym_env:CupHandoverVelocityEnv"
#: Continuous control with a person's moving hand, cups in any pose and late, lossy perception
V2_ENV_ID = "robot_envs/CupHandover-v2"
V2_ENTRY_POINT = "robot_envs.gym_env:CupHandoverV2Env"


def register_envs() -> None:
    """Register :data:`ENV_ID`, :data:`VELOCITY_ENV_ID` and :data:`V2_ENV_ID` unless registered already (a second
    call does nothing)."""
    for env_id, entry_point in ((ENV_ID, ENTRY_POINT), (VELOCITY_ENV_ID, VELOCITY_ENTRY_POINT), (V2_ENV_ID, V2_ENTRY_POINT)):
        if env_id not in registry:
            # the scene reports its own time limit as a truncation: no TimeLimit wrapper
            register(id=env_id, entry_point=entry_point)


__all__ = ["ENTRY_POINT", "ENV_ID", "V2_ENTRY_POINT", "V2_ENV_ID", "VELOCITY_ENTRY_POINT", "VELOCITY_ENV_ID", "register_envs"]
