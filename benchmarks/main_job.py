"""The README's main job, timed: ``noisy-a3c`` with no arguments (train the recommended preset and standard A3C on
CartPole-v0 over five seeds, print the Table III comparison, write the plot), in a fresh process and a fresh
folder, as a new user runs it after the install.

::

    python -m benchmarks.main_job                       # writes benchmarks/results/main_job.{json,md}
    python -m benchmarks.main_job --out /tmp/mj -- compare -n 2000 --seeds 0     # other arguments after --

The wall-clock includes the interpreter's start and the imports; the machine should be quiet (nothing else
running), since the figure is the one the README states for 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.core import results_dir
from benchmarks.core.markdown import how_it_was_run
from sb3_noisy_a3c.common.provenance import provenance

RESULTS = results_dir()
NOISY_A3C = str(Path(sys.executable).with_name("noisy-a3c"))


def time_main_job(arguments: Sequence[str] = ()) -> dict[str, Any]:
    """
    Run ``noisy-a3c arguments...`` in a fresh temporary folder and time it.

    :param arguments: The command's arguments (none: the main job)
    :return: ``wall_s``, the exit code, the printed output's last lines, the arguments and the cores
    """
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        done = subprocess.run([NOISY_A3C, *arguments], cwd=folder, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - start
    return {
        "command": " ".join(["noisy-a3c", *arguments]),
        "wall_s": wall,
        "returncode": done.returncode,
        "output": done.stdout.strip().splitlines()[-20:],
        "stderr": done.stderr.strip().splitlines()[-10:] if done.returncode else [],
        "cores": os.cpu_count(),
    }


def markdown(result: dict[str, Any], info: dict[str, Any]) -> str:
    """The report: the command, its wall-clock and the table it printed."""
    lines = [
        "# The main job, timed",
        "",
        f"`{result['command']}` in a fresh process and folder on {result['cores']} cores: "
        f"**{result['wall_s']:.0f} s** (exit code {result['returncode']}), the interpreter's start and the imports "
        "included. What it printed last:",
        "",
        "```",
        *result["output"],
        "```",
        "",
    ]
    return "\n".join(lines) + how_it_was_run(info)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.main_job", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder of main_job.{json,md}")
    parser.add_argument("arguments", nargs="*", help="noisy-a3c's arguments, after -- (none: the main job)")
    args = parser.parse_args(argv)
    info = provenance()
    result = time_main_job(args.arguments)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "main_job.json").write_text(json.dumps({**result, "provenance": info}, indent=1) + "\n")
    (args.out / "main_job.md").write_text(markdown(result, info))
    print(f"{result['command']}: {result['wall_s']:.1f} s, exit code {result['returncode']}")
    if result["returncode"] != 0:
        raise SystemExit("\n".join(result["stderr"]))


if __name__ == "__main__":
    main()
