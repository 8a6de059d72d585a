"""Argument checks shared by the configs and controllers of ``robot_envs``.

Plain Python and numpy, no simulator: the controllers, the hand script and the perception geometry use them
and stay importable without robosuite, mujoco or OpenCV. Each check raises a ``ValueError`` that names the
argument, says what is accepted and shows what was given.

Numbers are real numbers that are not booleans (``True`` is an ``int`` in Python, and a flag passed where a
count or a distance belongs is a mistake); numpy scalars count as numbers.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

T = TypeVar("T")


class ConfigTypeError(TypeError, ValueError):
    """A config field of the wrong type: a ``TypeError``, and a ``ValueError`` for code that catches bad settings as such."""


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


def _dataclass_in(annotation: Any) -> type | None:
    """The dataclass an annotation names (``SceneConfig``, ``SceneConfig | None``), None for any other type."""
    if isinstance(annotation, type) and dataclasses.is_dataclass(annotation):
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        found = [a for a in typing.get_args(annotation) if isinstance(a, type) and dataclasses.is_dataclass(a)]
        return found[0] if len(found) == 1 else None
    return None


def _is_tuple(annotation: Any) -> bool:
    """Whether an annotation is a tuple type (or a tuple type or None)."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return any(_is_tuple(a) for a in typing.get_args(annotation))
    return annotation is tuple or typing.get_origin(annotation) is tuple


def _type_error(annotation: Any, value: Any) -> str | None:
    """What is wrong with ``value`` for ``annotation``, in words, or None when it fits (or the type is not checked)."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = [_type_error(a, value) for a in args if a is not type(None)]
        return None if any(e is None for e in errors) else errors[0]
    if origin is typing.Literal:
        return None if value in args else f"one of {', '.join(map(repr, args))}"
    if annotation is bool:
        return None if isinstance(value, (bool, np.bool_)) else "True or False"
    if annotation is int:
        ok = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
        return None if ok else "an integer"
    if annotation is float:
        return None if is_finite_number(value) else "a finite number"
    if annotation is str:
        return None if isinstance(value, str) else "a string"
    if annotation is tuple or origin is tuple:
        if not isinstance(value, tuple):
            return "a tuple" + (f" of {len(args)}" if args and args[-1] is not Ellipsis else "")
        if len(args) == 2 and args[1] is Ellipsis:
            items = [(args[0], v) for v in value]
        elif args:
            if len(value) != len(args):
                return f"a tuple of {len(args)}"
            items = list(zip(args, value, strict=True))
        else:
            items = []
        for item_type, item in items:
            error = _type_error(item_type, item)
            if error is not None:
                return f"a tuple of {error.removeprefix('a ').removeprefix('an ')}s"
        return None
    expected = _dataclass_in(annotation)
    if expected is not None:
        return None if isinstance(value, expected) else f"a {expected.__name__}"
    return None  # types this check does not know (arrays, callables): the config's own checks judge them


def check_field_types(config: object) -> None:
    """
    Every field of a config dataclass holds a value of its declared type: a number where a ``float`` is
    declared (finite, not a bool), an integer for ``int``, ``True``/``False`` for ``bool``, a tuple of the declared
    length and item types, one of the values of a ``Literal``, another config dataclass where one is declared
    (``EpisodeConfig(scene={"horizon": 10})`` fails here, naming the field, not later inside the simulator).
    Call it first in ``__post_init__``: the value checks that follow can then compare and compute.

    :param config: A dataclass instance
    :raises ConfigTypeError: The first field whose value does not fit, with what is accepted and what was given
    """
    hints = typing.get_type_hints(type(config))
    for item in dataclasses.fields(config):  # type: ignore[arg-type]
        value = getattr(config, item.name)
        error = _type_error(hints.get(item.name), value)
        if error is not None:
            hint = ""
            if isinstance(value, Mapping) and _dataclass_in(hints.get(item.name)) is not None:
                hint = "; a mapping of its fields is accepted by the env's config argument"
            raise ConfigTypeError(
                f"{type(config).__name__}.{item.name} must be {error}, got {type(value).__name__} {value!r}{hint}"
            )


def field_paths(cls: type, key: str, prefix: str = "", depth: int = 4) -> list[str]:
    """
    Where a field named ``key`` lives in a config dataclass and the configs nested in it, as dotted paths:
    ``field_paths(CupHandoverEnvConfig, "horizon")`` -> ``["episode.scene.horizon"]``.

    :param cls: A config dataclass
    :param key: The field's name
    :param prefix: The path of ``cls`` itself
    :param depth: How many levels of nesting to search
    """
    found: list[str] = []
    hints = typing.get_type_hints(cls)
    for item in dataclasses.fields(cls):
        if item.name == key and prefix:
            found.append(f"{prefix}{key}")
        nested = _dataclass_in(hints.get(item.name))
        if nested is not None and depth > 0:
            found += field_paths(nested, key, f"{prefix}{item.name}.", depth - 1)
    return found


def config_from(name: str, value: object, cls: type[T], base: T | None = None) -> T:
    """
    A config dataclass from what a user passes (``gym.make(..., config=...)``, rl-zoo's ``--env-kwargs``):
    ``None`` gives the defaults, an instance of ``cls`` is taken as it is, and a mapping of ``cls``'s field
    names sets those fields of the defaults, every other field keeping its default. A nested mapping sets fields
    of the nested config's default (``{"episode": {"perceive_every": 2}}`` changes the env's own episode in that
    one field); lists become tuples where a field is a tuple, as YAML writes them.

    :param name: The argument's name, for error messages
    :param value: None, a ``cls`` or a mapping
    :param cls: The config dataclass
    :param base: The config whose fields a mapping changes (default: ``cls()``)
    :raises TypeError: Anything else, or a field of the wrong type (the config's own check)
    :raises ValueError: A key that is not a field of the config it is given for (the message lists that config's
        fields and says where a field of that name lives, as a path from ``cls``: a key one level off,
        ``{"episode": {"handover": {"grip_force": 3}}}``, is named ``episode.handover.force.grip_force``), or a bad
        value (the config's own check)
    """
    return _config_from(name, value, cls, base, cls, "")


def _config_from(name: str, value: object, cls: type[T], base: T | None, root: type, path: str) -> T:
    """:func:`config_from` for the config at ``path`` (dotted, ``""`` for ``root``) of the user's ``root`` config."""
    if value is None:
        return base if base is not None else cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(
            f"{name} must be a {cls.__name__}, a mapping of its fields or None, got {type(value).__name__} {value!r}"
        )
    fields = {item.name for item in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = [key for key in value if key not in fields]
    if unknown:
        # searched from the root: a key misplaced at any level is named by the path the user writes
        top = {item.name for item in dataclasses.fields(root)}
        found = [p for key in unknown for p in ([key] if path and key in top else []) + field_paths(root, key)]
        hint = f" (it is {' or '.join(found)})" if found else ""
        raise ValueError(
            f"{name}: {cls.__name__} has no field {', '.join(map(repr, unknown))}{hint}; "
            f"its fields: {', '.join(sorted(fields))}"
        )
    start = base if base is not None else cls()
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for key, item in value.items():
        nested = _dataclass_in(hints.get(key))
        if nested is not None and isinstance(item, Mapping):
            default = getattr(start, key)
            item = _config_from(
                f"{name}.{key}", item, nested, default if isinstance(default, nested) else None, root, f"{path}{key}."
            )
        elif isinstance(item, list) and _is_tuple(hints.get(key)):
            item = tuple(tuple(x) if isinstance(x, list) else x for x in item)
        kwargs[key] = item
    return dataclasses.replace(start, **kwargs)  # type: ignore[type-var]


__all__ = [
    "ConfigTypeError",
    "as_vec3",
    "check_field_types",
    "check_finite",
    "check_int",
    "check_non_negative",
    "check_positive",
    "check_time",
    "config_from",
    "field_paths",
    "is_finite_number",
]
