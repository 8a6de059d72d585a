"""The declared dependencies match the imports: every third-party module the code imports is declared where the
code that imports it is installed from, and every declared package is imported or has a stated reason.

Imports are read from the source (every ``import`` statement); import names are mapped to distributions through
the installed metadata (``importlib.metadata.packages_distributions``), so a module that is not installed here is
left out.
"""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import re
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
OURS = {"sb3_noisy_a3c", "robot_envs", "benchmarks"}

#: Declared but imported by none of our modules, and why
NOT_IMPORTED = {
    "sb3-contrib": "the recurrent policies and buffers of the recurrent algorithm",
    "tqdm": "SB3's progress_bar=True",
    "rich": "SB3's progress_bar=True",
    "tensorboard": "SB3's logger writes TensorBoard files for tensorboard_log= and the CLI's --tensorboard-log",
    "h5py": "robosuite imports it without declaring it",
    "box2d": "LunarLander, built by gymnasium (benchmarks/defaults.py)",
    "pygame": "LunarLander's rendering, imported by gymnasium's Box2D envs",
    "minatar": "MinAtar's games (benchmarks/table3.py --budget medium), registered through its gymnasium entry point",
    "moviepy": "rl_zoo3's record_video (noisy-a3c zoo record-video) writes its MP4 through gymnasium's RecordVideo",
    "imageio-ffmpeg": "the ffmpeg binary behind moviepy's MP4 writer and imageio's MP4 reader",
}


def _name(requirement: str) -> str:
    """The normalised distribution name of a requirement string (PEP 503)."""
    return re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement).group(0)).lower()


def _declared(*groups: str) -> set[str]:
    """Distributions of the core dependencies and the named extras (``sb3-noisy-a3c[...]`` references skipped)."""
    requirements = list(PYPROJECT["project"]["dependencies"])
    for group in groups:
        requirements += PYPROJECT["project"]["optional-dependencies"][group]
    return {_name(r) for r in requirements if not r.startswith("sb3-noisy-a3c")}


def _imported(package: str) -> set[str]:
    """Top-level third-party modules that the sources of ``package`` import."""
    names: set[str] = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n not in OURS}


def _distributions(modules: set[str]) -> dict[str, set[str]]:
    installed = metadata.packages_distributions()
    return {m: {_name(d) for d in installed[m]} for m in modules if m in installed}


def test_the_reader_sees_imports_and_declarations() -> None:
    assert {"torch", "stable_baselines3", "gymnasium"} <= _imported("sb3_noisy_a3c")
    assert "robosuite" in _imported("robot_envs")
    assert {"torch", "stable-baselines3", "tensorboard"} <= _declared()


def test_every_import_is_declared() -> None:
    extras = tuple(g for g in PYPROJECT["project"]["optional-dependencies"] if g not in ("all", "dev"))
    where = {
        # the robot envs must work from the core and the robot extra alone
        "robot_envs": _declared("robot"),
        # the algorithms import the Atari and rl-zoo extras only where those are used
        "sb3_noisy_a3c": _declared(*extras),
        # benchmarks/sb3_suite.py runs SB3's test suite: a developer's tool, on the dev extra's pytest
        "benchmarks": _declared(*extras, "dev"),
    }
    undeclared = [
        f"{package} imports {module} ({', '.join(sorted(dists))})"
        for package, declared in where.items()
        for module, dists in _distributions(_imported(package)).items()
        if not dists & declared
    ]
    assert undeclared == [], "declare these in pyproject.toml: " + "; ".join(undeclared)


def test_every_declared_package_is_used() -> None:
    extras = tuple(g for g in PYPROJECT["project"]["optional-dependencies"] if g not in ("all", "dev"))
    used: set[str] = set()
    for package in OURS:
        for dists in _distributions(_imported(package)).values():
            used |= dists
    unused = sorted(_declared(*extras) - used - set(NOT_IMPORTED))
    # a package that nothing imports is either a stated need (NOT_IMPORTED) or should go (seaborn did: rliable's)
    assert unused == [], f"declared, imported by nothing, no reason given: {unused}"


def test_tensorboard_is_a_core_dependency() -> None:
    # --tensorboard-log and tensorboard_log= need it with no extra installed
    assert "tensorboard" in _declared()
