"""The tests' one way to run a fresh interpreter or the command line: the checkout importable, MuJoCo headless."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The installed ``noisy-a3c`` script of this interpreter's environment
NOISY_A3C = str(Path(sys.executable).with_name("noisy-a3c"))


def child_env(extra_path: Sequence[str | Path] = (), env: Mapping[str, str | None] | None = None) -> dict[str, str]:
    """
    This process's environment with the checkout (and ``extra_path``) first on ``PYTHONPATH`` and ``MUJOCO_GL=egl``.

    :param extra_path: More folders to import from, after the checkout
    :param env: Variables to set; a value of None removes the variable
    """
    paths = [str(ROOT), *map(str, extra_path), os.environ.get("PYTHONPATH", "")]
    out = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in paths if p)}
    out.setdefault("MUJOCO_GL", "egl")
    for key, value in (env or {}).items():
        if value is None:
            out.pop(key, None)
        else:
            out[key] = value
    return out


def run_python(
    code: str,
    *args: str,
    extra_path: Sequence[str | Path] = (),
    env: Mapping[str, str | None] | None = None,
    cwd: str | Path = ROOT,
    timeout: float = 300,
    check: bool = False,
) -> subprocess.CompletedProcess[str]:
    """
    Run ``python -c code args...`` in a fresh interpreter and capture its output as text.

    :param code: The program
    :param args: Its command-line arguments (``sys.argv[1:]``)
    :param extra_path: Folders to import from besides the checkout
    :param env: Variables to set (None: remove)
    :param cwd: Where it runs (default: the checkout)
    :param timeout: Seconds before it is killed (``subprocess.TimeoutExpired``)
    :param check: Raise ``CalledProcessError`` (with its stderr) on a non-zero exit
    """
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=cwd,
        env=child_env(extra_path, env),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=check,
    )


def run_cli(
    *argv: str, env: Mapping[str, str | None] | None = None, cwd: str | Path | None = None, timeout: float = 300
) -> subprocess.CompletedProcess[str]:
    """
    Run the installed ``noisy-a3c argv...`` and capture its output as text.

    :param argv: Its arguments
    :param env: Variables to set (None: remove)
    :param cwd: Where it runs (default: here)
    :param timeout: Seconds before it is killed
    """
    return subprocess.run([NOISY_A3C, *argv], cwd=cwd, env=child_env(env=env), capture_output=True, text=True, timeout=timeout)
