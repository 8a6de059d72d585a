"""Argument checks shared by the algorithms and the command line: each raises a ValueError that names
the argument, what was given and what is accepted (SB3 mostly asserts, deep inside)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any


def check_probability(name: str, value: float) -> None:
    """
    Raise a ValueError unless ``0 <= value <= 1``.

    :param name: Parameter name for the message
    :param value: The value to check
    """
    if not (_is_number(value) and 0.0 <= value <= 1.0):
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")


def check_positive(name: str, value: float, allow_zero: bool = False) -> None:
    """
    Raise a ValueError unless ``value`` is a finite number > 0 (>= 0 with ``allow_zero``).

    :param name: Parameter name for the message
    :param value: The value to check
    :param allow_zero: Accept 0
    """
    ok = _is_number(value) and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")


def check_int(name: str, value: Any, minimum: int = 1, allow_none: bool = False) -> None:
    """
    Raise a ValueError unless ``value`` is an integer (not a bool) ``>= minimum`` (or None with ``allow_none``).

    :param name: Parameter name for the message
    :param value: The value to check
    :param minimum: Smallest accepted value
    :param allow_none: Accept None
    """
    if allow_none and value is None:
        return
    # numbers.Integral: numpy's integers too (a space's sizes are numpy ints)
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}{' or None' if allow_none else ''}, got {value!r}")


def check_choice(name: str, value: Any, accepted: Iterable[Any]) -> None:
    """
    Raise a ValueError unless ``value`` is one of ``accepted``.

    :param name: Parameter name for the message
    :param value: The value to check
    :param accepted: The accepted values, listed in the message
    """
    accepted = tuple(accepted)
    if value not in accepted:
        raise ValueError(f"Unknown {name} {value!r}; accepted values: {', '.join(map(str, accepted))}")


def _is_number(value: Any) -> bool:
    # bool is an int to Python, but True is no learning rate; numbers.Real takes numpy's scalars too
    return isinstance(value, numbers.Real) and not isinstance(value, bool)
