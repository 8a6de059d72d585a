"""The docs cannot drift from the code: every module of both packages is on an API reference page, the site builds
with ``mkdocs build --strict``, and the built reference shows every name the packages export.

The module check reads the pages and the source tree only (default run); the build needs the ``dev`` extra's MkDocs
tools and is marked ``expensive`` (``pytest -m expensive tests/test_docs.py``).
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api"
PACKAGES = ("sb3_noisy_a3c", "robot_envs")
#: Modules without an API of their own: ``python -m`` entry and the version string
UNDOCUMENTED = {"sb3_noisy_a3c.__main__", "sb3_noisy_a3c.version"}
DIRECTIVE = re.compile(r"^::: ([\w.]+)", re.MULTILINE)


def _modules(packages: bool = False) -> set[str]:
    """The modules of both packages (with ``packages``: their packages too, whose ``__init__`` may only re-export)."""
    found = set()
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                if not packages:
                    continue
                parts = parts[:-1]
            if not any(p.startswith("_") for p in parts[1:]):
                found.add(".".join(parts))
    return found


def _documented() -> set[str]:
    return {m for page in API.glob("*.md") for m in DIRECTIVE.findall(page.read_text())}


def _exported(module: str) -> list[str]:
    """The names in a package's ``__all__``, read from its source."""
    path = ROOT / module.replace(".", "/") / "__init__.py"
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return [n for n in ast.literal_eval(node.value) if not n.startswith("__")]
    raise AssertionError(f"{module} has no __all__")


def test_every_module_is_on_an_api_page() -> None:
    documented = _documented()
    assert "sb3_noisy_a3c.a3c.a3c" in documented  # the reader sees the pages
    missing = sorted(_modules() - documented - UNDOCUMENTED)
    assert not missing, f"modules on no page of docs/api/ (add a '::: module' line): {missing}"
    unknown = sorted(documented - _modules(packages=True))
    assert not unknown, f"docs/api/ names modules that do not exist: {unknown}"


def test_api_pages_are_in_the_nav() -> None:
    nav = (ROOT / "mkdocs.yml").read_text()
    assert sorted(p.name for p in API.glob("*.md") if f"api/{p.name}" not in nav) == []


@pytest.mark.expensive  # about 10 s; CI builds the site with --strict in every run (.ci/run)
def test_docs_build_strict_and_show_every_export(tmp_path: Path) -> None:
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    html = "".join(p.read_text() for p in (site / "api").glob("*/index.html"))  # the generated pages
    anchors = set(re.findall(r'id="((?:sb3_noisy_a3c|robot_envs)[\w.]*)"', html))
    for package in ("sb3_noisy_a3c", "sb3_noisy_a3c.parallel", "sb3_noisy_a3c.noisy", "robot_envs", "robot_envs.control"):
        for name in _exported(package):
            assert any(a.endswith(f".{name}") for a in anchors), f"{package}.{name} is not in the API reference"
    for name in ("Camera", "CupPose", "PipelineConfig", "perceive", "DarkCupDetector", "SensorNoise", "RgbdRenderer"):
        assert any(a.endswith(f".{name}") for a in anchors), f"robot_envs.perception.{name} is not in the API reference"
    # the Sphinx roles of the docstrings are shown as code, not as ":class:"
    assert ":class:" not in html and ":mod:" not in html
