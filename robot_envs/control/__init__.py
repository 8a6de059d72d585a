"""Control logic of the cup handover: the stepped servo, the handover state machine that drives it, and the grasp
frame that turns both toward the perceived cup.

Paper: Sec. III-A, Eq. (6)-(8) and Table I (:mod:`robot_envs.control.servo`), Sec. IV, Fig. 9-10
(:mod:`robot_envs.control.handover`) and Eq. (3)-(5) (:mod:`robot_envs.control.grasp`).

Pure logic on plain Python and numpy: this package imports neither robosuite, nor mujoco, nor OpenCV, so that
the controllers run and are tested without a simulator. The scene's episode (:mod:`robot_envs.episode`) feeds
them its measurements.
"""

from robot_envs.control.grasp import approach_direction, grasp_frame, servo_frame
from robot_envs.control.handover import (
    CarryConfig,
    ForceConfig,
    GraspConfig,
    GripperCommand,
    HandBackConfig,
    HandoverConfig,
    HandoverController,
    HandoverOutput,
    LetGoConfig,
    Phase,
    PreGripTick,
    ServoMode,
    SetpointMode,
    Transition,
    TransitionLog,
    VelocityConfig,
    VelocityMode,
)
from robot_envs.control.servo import (
    AXIS_NAMES,
    DEFAULT_SPEED_RANGES,
    TABLE_I_BOUNDS,
    TABLE_I_BOUNDS_MM,
    ServoConfig,
    ServoOutput,
    ServoStatus,
    SteppedServo,
    area_of,
    direction_flag,
    ramp_step,
)

__all__ = [
    "AXIS_NAMES",
    "DEFAULT_SPEED_RANGES",
    "TABLE_I_BOUNDS",
    "TABLE_I_BOUNDS_MM",
    "CarryConfig",
    "ForceConfig",
    "GraspConfig",
    "GripperCommand",
    "HandBackConfig",
    "HandoverConfig",
    "HandoverController",
    "HandoverOutput",
    "LetGoConfig",
    "Phase",
    "PreGripTick",
    "ServoConfig",
    "ServoMode",
    "ServoOutput",
    "ServoStatus",
    "SetpointMode",
    "SteppedServo",
    "Transition",
    "TransitionLog",
    "VelocityConfig",
    "VelocityMode",
    "approach_direction",
    "area_of",
    "direction_flag",
    "grasp_frame",
    "ramp_step",
    "servo_frame",
]
