"""The grasp frame of the cup handover: the gripper's orientation for a perceived cup, and the servo's axes.

Paper: Eq. (3)-(5). The pipeline perceives the cup's orientation ``^w_o R`` (Eq. 3); at the grasp the gripper
frame takes the object's orientation, ``^w_s R = ^w_o R`` (Eq. 4), and the tracking point D lies along the
gripper's Z from the object's centre (Eq. 5, :func:`robot_envs.perception.geometry.tracking_point`). A cup is a
cylinder: any approach perpendicular to its axis reaches it, so the grasp frame keeps the perceived axis and
chooses, among the perpendicular approaches, the one nearest the robot's own forward direction, no further
from it than ``max_tilt_deg`` (within the arm's reach).

Plain numpy. Frames are rotation matrices whose columns are the frame's axes in the world.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _unit(v: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite 3-vector, got {arr.tolist() if arr.size <= 9 else arr.shape}")
    n = float(np.linalg.norm(arr))
    if n < 1e-9:
        raise ValueError(f"{name} must not be zero")
    return arr / n


def approach_direction(cup_axis: ArrayLike, forward: ArrayLike, max_tilt_deg: float = 45.0) -> FloatArray:
    """
    The approach perpendicular to the cup's axis nearest to ``forward``, turned back toward ``forward`` where it
    would deviate from it by more than ``max_tilt_deg``.

    :param cup_axis: The cup's axis in the world (object Y of Eq. 3; its sign does not matter)
    :param forward: The robot's preferred approach (the side grasp's world +x)
    :param max_tilt_deg: The largest angle between the approach and ``forward`` (degrees, 0-90): beyond it the
        wrist leaves its reach, and the grasp is no longer perpendicular to the axis
    :return: A unit vector, world frame
    """
    if not (0.0 <= max_tilt_deg <= 90.0):
        raise ValueError(f"max_tilt_deg must be within 0-90 degrees, got {max_tilt_deg}")
    c = _unit(cup_axis, "cup_axis")
    f = _unit(forward, "forward")
    a = f - float(f @ c) * c  # forward, less its component along the axis
    if float(np.linalg.norm(a)) < 1e-6:  # the axis along the approach: no perpendicular is nearer than another
        return f
    a = a / np.linalg.norm(a)
    angle = math.acos(max(-1.0, min(1.0, float(a @ f))))
    limit = math.radians(max_tilt_deg)
    if angle <= limit:
        return a
    # turn forward toward the perpendicular by the limit only (in the plane of the two)
    side = a - float(a @ f) * f
    side = side / np.linalg.norm(side)
    return math.cos(limit) * f + math.sin(limit) * side


def grasp_frame(approach: ArrayLike, cup_axis: ArrayLike, closing_hint: ArrayLike) -> FloatArray:
    """
    The gripper's orientation for the grasp (Eq. 4: the gripper frame takes the object's orientation): Z along the
    approach, X, the fingers' closing axis, perpendicular to the approach and to the cup's axis (the pads close on
    the cylinder's sides), on the side of ``closing_hint``; Y completes the right-handed frame.

    :param approach: The approach direction (unit or not), world
    :param cup_axis: The cup's axis, world
    :param closing_hint: The closing axis the gripper has now (its X), to pick the sign and, where the axis lies
        along the approach, the axis itself
    :return: The rotation ``[X, Y, Z]`` (columns), world frame
    """
    z = _unit(approach, "approach")
    hint = _unit(closing_hint, "closing_hint")
    x = np.cross(_unit(cup_axis, "cup_axis"), z)
    if float(np.linalg.norm(x)) < 1e-6:  # axis along the approach: keep the current closing axis, made orthogonal
        x = hint - float(hint @ z) * z
        if float(np.linalg.norm(x)) < 1e-6:
            raise ValueError("closing_hint must not lie along the approach")
    x = x / np.linalg.norm(x)
    if float(x @ hint) < 0.0:
        x = -x
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def servo_frame(grasp: ArrayLike, approach_axis: int) -> FloatArray:
    """
    The servo's axes for a grasp frame: the servo's approach axis along the gripper's Z, its lateral axes along
    the gripper's X and Y, in the cyclic order that keeps the frame right-handed.

    :param grasp: The grasp frame of :func:`grasp_frame`
    :param approach_axis: The servo's approach axis (0, 1 or 2)
    :return: The rotation whose column ``approach_axis`` is the approach (columns: the servo's x, y, z in the world)
    """
    g = np.asarray(grasp, dtype=np.float64)
    if approach_axis not in (0, 1, 2):
        raise ValueError(f"approach_axis must be 0, 1 or 2, got {approach_axis}")
    cols = np.empty((3, 3))
    # servo axis approach_axis <- gripper Z, the next (cyclically) <- gripper X, the one after <- gripper Y
    cols[:, approach_axis] = g[:, 2]
    cols[:, (approach_axis + 1) % 3] = g[:, 0]
    cols[:, (approach_axis + 2) % 3] = g[:, 1]
    return cols


__all__ = ["approach_direction", "grasp_frame", "servo_frame"]
