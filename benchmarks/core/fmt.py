"""Table cells: one formatter for numbers that may be missing."""

from __future__ import annotations

from typing import Any


def fmt(value: Any, spec: str, missing: str = "-") -> str:
    """
    ``value`` formatted with ``spec`` (``format(value, spec)``), or ``missing`` for ``None`` or NaN.

    :param value: A number, or ``None``
    :param spec: A format spec, e.g. ``".1f"``
    :param missing: The cell of a missing value
    """
    if value is None or (isinstance(value, float) and value != value):
        return missing
    return format(value, spec)
