"""Wall-clock helpers of the speed benchmarks."""

from __future__ import annotations

import time
from typing import Any


def clocked(method: Any, clock: dict[str, float], name: str) -> Any:
    """
    ``method`` wrapped so that each call adds its wall-clock seconds to ``clock[name]``.

    :param method: A callable (e.g. a model's bound ``train``)
    :param clock: The totals, seconds
    :param name: The key of ``clock`` the calls add to (it must be there)
    """

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            clock[name] += time.perf_counter() - start

    return wrapper


def timed_ms(fn: Any, repeats: int) -> float:
    """
    Mean wall-clock of ``fn()`` in ms, after two calls that let oneDNN pick its kernels.

    :param fn: What to time, called without arguments
    :param repeats: Timed calls
    """
    fn()
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1000
