"""How a result was made: commit, command, machine, versions (recorded beside every result file)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from sb3_noisy_a3c.version import __version__


def git_commit() -> str:
    """The commit of the checkout the package runs from, ``-dirty`` with uncommitted changes, else ``unknown``."""
    root = Path(__file__).resolve().parent.parent.parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True).stdout
        # results written by earlier benchmark runs do not make the code dirty
        status = ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!benchmarks/results"]
        dirty = subprocess.run(status, cwd=root, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit.strip() + ("-dirty" if dirty.strip() else "")


def _command() -> str:
    """The command line as typed: ``python -m benchmarks.NAME ...`` for a module run."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    program = f"-m {spec.name.removesuffix('.__main__')}" if spec is not None else sys.argv[0]
    return " ".join(["python", program, *sys.argv[1:]])


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere), or ``unknown``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def provenance() -> dict[str, Any]:
    """A record of the commit, command line, machine and library versions."""
    import gymnasium
    import stable_baselines3
    import torch

    return {
        "sb3_noisy_a3c": __version__,
        "commit": git_commit(),
        "command": _command(),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, {platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        # float results differ between CPUs (other kernels, other rounding): seeded runs repeat on the same one
        "cpu": f"{cpu_model()}, torch kernels {torch.backends.cpu.get_cpu_capability()}",
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
    }


def provenance_markdown(info: dict[str, Any]) -> str:
    """The provenance record as a Markdown list."""
    return "\n".join(f"- {key}: `{value}`" for key, value in info.items()) + "\n"
