"""Argument checks shared by the configs and controllers of ``robot_envs``.

Plain Python and numpy, no simulator: the controllers, the hand script and the perception geometry use them
and stay importable without robosuite, mujoco or OpenCV. Each check raises a ``ValueError`` that names the
argument, says what is accepted and shows what was given.

Numbers are real numbers that are not booleans (``True`` is an ``int`` in Python, and a flag passed where a
count or a distance belongs is a mistake); numpy scalars count as numbers.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import NDArray


def is_finite_number(value: object) -> bool:
    """
    Whether ``value`` is a finite real number: an ``int`` or ``float`` (numpy's included), not a ``bool``.

    :param value: Anything
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return False
    return math.isfinite(value)


def check_finite(name: str, value: object) -> None:
    """
    A finite real number.

    :param name: The argument's name, for the error message
    :param value: The value to check
    """
    if not is_finite_number(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def check_positive(name: str, value: object, quantity: str = "number") -> None:
    """
    A finite real number > 0.

    :param name: The argument's name, for the error message
    :param value: The value to check
    :param quantity: What it is, with its unit, for the error message (e.g. ``"distance in metres"``)
    """
    if not (is_finite_number(value) and value > 0):  # type: ignore[operator]
        raise ValueError(f"{name} must be a finite {quantity} > 0, got {value!r}")


def check_non_negative(name: str, value: object, quantity: str = "number") -> None:
    """
    A finite real number >= 0.

    :param name: The argument's name, for the error message
    :param value: The value to check
    :param quantity: What it is, with its unit, for the error message
    """
    if not (is_finite_number(value) and value >= 0):  # type: ignore[operator]
        raise ValueError(f"{name} must be a finite {quantity} >= 0, got {value!r}")


def check_int(name: str, value: object, minimum: int) -> None:
    """
    An integer (numpy's included, not a ``bool``) >= ``minimum``.

    :param name: The argument's name, for the error message
    :param value: The value to check
    :param minimum: The smallest accepted value
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def as_vec3(value: object, name: str) -> NDArray[np.float64]:
    """
    A finite 3-vector (x, y, z) in metres, as a float array.

    :param value: Anything ``np.asarray`` turns into three numbers
    :param name: The argument's name, for the error message
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector (x, y, z) in metres, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_time(t: object, last: float | None) -> None:
    """
    A controller's tick time: a finite number of seconds, not before the previous tick's.

    :param t: This tick's time (s)
    :param last: The previous tick's time (s), ``None`` on the first tick
    """
    if not is_finite_number(t):
        raise ValueError(f"t must be a finite time in seconds, got {t!r}")
    if last is not None and t < last:  # type: ignore[operator]
        raise ValueError(f"t must not decrease between ticks: got {t} after {last}; call reset() to start over")


__all__ = ["as_vec3", "check_finite", "check_int", "check_non_negative", "check_positive", "check_time", "is_finite_number"]
