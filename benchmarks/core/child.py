"""Measurements in a fresh interpreter: a clean process per measurement, its result the last line it prints."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

CHECKOUT = Path(__file__).resolve().parent.parent.parent


def run_json_child(args: Sequence[str], env: Mapping[str, str] | None = None, what: str = "measurement") -> Any:
    """
    Run ``python <args>`` from the checkout in a new process and return the JSON of the last line of its stdout.

    :param args: The interpreter's arguments, e.g. ``["-m", "benchmarks.throughput", "--child", "ppo"]``
    :param env: Variables set on top of this process's environment
    :param what: What the child measures, for the error message
    :raise RuntimeError: The child failed or printed no JSON (its stderr's tail in the message)
    """
    command = [sys.executable, *args]
    done = subprocess.run(
        command, capture_output=True, text=True, check=False, cwd=CHECKOUT, env={**os.environ, **(env or {})}
    )
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        raise RuntimeError(
            f"{what} ({' '.join(command)}) exited with {done.returncode} and printed no result: {done.stderr[-2000:]}"
        )
    try:
        return json.loads(lines[-1])
    except json.JSONDecodeError as exc:
        raise RuntimeError(f"{what} ({' '.join(command)}) ended with {lines[-1]!r}, not a JSON line") from exc
