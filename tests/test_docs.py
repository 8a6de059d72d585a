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


# --- the handover state machine's defaults table ------------------------------------------------------------------

HANDOVER_PAGE = ROOT / "docs" / "modules" / "handover.md"
#: a default as the table writes it: a number with its unit, or None
DEFAULT_VALUE = re.compile(r"^(None|-?\d+(?:\.\d+)?)\s*(mm/s|mm|m/s|m|s|N·s/m|N/m|N|/s)?$")
UNIT_SCALE = {"mm": 1e-3, "mm/s": 1e-3}


def _handover_defaults_rows() -> list[tuple[list[str], list[str]]]:
    """(qualified field names, default cells) of every field row of the page's ``HandoverConfig`` defaults table."""
    text = HANDOVER_PAGE.read_text()
    section = text[text.index("## `HandoverConfig` defaults") :].split("\n## ", 1)[0]
    rows = []
    for line in section.split("\n"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")] if line.startswith("|") else []
        names = re.findall(r"`([a-z_]+\.[a-z_]+)`", cells[0]) if cells else []
        if names:
            rows.append((names, [v.strip() for v in cells[1].split(",")]))
    return rows


def _parsed_default(cell: str) -> float | None:
    m = DEFAULT_VALUE.match(cell)
    assert m, f"a default the check cannot read: {cell!r}"
    if m.group(1) == "None":
        return None
    return float(m.group(1)) * UNIT_SCALE.get(m.group(2) or "", 1.0)


def test_handover_defaults_table_is_the_configs() -> None:
    import dataclasses

    from robot_envs.control import HandoverConfig

    config = HandoverConfig()
    fields = {
        f"{group.name}.{item.name}": getattr(getattr(config, group.name), item.name)
        for group in dataclasses.fields(config)
        for item in dataclasses.fields(getattr(config, group.name))
    }
    rows = _handover_defaults_rows()
    named = [name for names, _ in rows for name in names]
    assert sorted(set(fields) - set(named)) == [], "fields of HandoverConfig missing from the defaults table"
    assert sorted(set(named) - set(fields)) == [], "the defaults table names fields HandoverConfig does not have"
    for names, cells in rows:
        values = cells if len(cells) == len(names) else cells * len(names) if len(cells) == 1 else None
        assert values is not None, f"{names}: {len(cells)} defaults for {len(names)} fields"
        for name, cell in zip(names, values, strict=True):
            value, want = _parsed_default(cell), fields[name]
            assert (value is None) == (want is None), f"{name}: the table says {cell}, the code {want}"
            if want is not None:
                assert value == pytest.approx(want), f"{name}: the table says {cell}, the code {want}"


def _top_level_keywords(text: str, start: int) -> set[str]:
    """The keyword names of the call whose argument list opens at ``text[start]`` (``(``), nested calls left out."""
    depth, keys, i = 0, set(), start
    while i < len(text):
        ch = text[i]
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
            if depth == 0:
                break
        elif depth == 1 and (m := re.match(r"([A-Za-z_]\w*)\s*=(?!=)", text[i:])) and not text[i - 1].isalnum():
            keys.add(m.group(1))
            i += m.end() - 1
        i += 1
    return keys


def test_no_flat_handover_config_in_docs() -> None:
    # HandoverConfig's fields live in sub-configs (force.grip_force, grasp.close_time, ...): a flat keyword fails
    import dataclasses

    from robot_envs.control import HandoverConfig

    config = HandoverConfig()
    flat = {item.name for group in dataclasses.fields(config) for item in dataclasses.fields(getattr(config, group.name))}
    assert _top_level_keywords("HandoverConfig(grip_force=3, grasp=GraspConfig(close_time=0.3))", 14) == {
        "grip_force",
        "grasp",
    }
    found = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        text = page.read_text()
        for m in re.finditer(r"\bHandoverConfig\(", text):
            keys = _top_level_keywords(text, m.end() - 1) & flat
            if keys:
                line = text.count("\n", 0, m.start()) + 1
                found.append(f"{page.relative_to(ROOT)}:{line}: HandoverConfig({', '.join(sorted(keys))}=...)")
    assert not found, "HandoverConfig built with the old flat fields:\n" + "\n".join(found)
