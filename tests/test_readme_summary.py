"""The README's results summary is what ``python -m benchmarks.readme_summary`` writes from the committed results.

A failure here means the result files changed (or the README's section was edited by hand): run
``python -m benchmarks.readme_summary`` and commit the README.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from benchmarks import readme_summary
from benchmarks.core.paths import RESULTS_DIR


def test_readme_summary_is_current() -> None:
    problem = readme_summary.check()
    assert problem is None, problem


def test_check_catches_a_stale_section(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    readme = tmp_path / "README.md"
    text = readme_summary.README.read_text()
    section = text[text.index(readme_summary.START) : text.index(readme_summary.END)]
    assert "| `noisy-gae-async` |" in section  # the section the check compares holds the suite's table
    readme.write_text(text.replace(section, section.replace("| `noisy-gae-async` |", "| `noisy-gae` |")))
    assert readme_summary.check(readme) is not None
    assert readme_summary.main(["--check", "--readme", str(readme)]) == 1
    assert "stale" in capsys.readouterr().err
    assert readme_summary.main(["--readme", str(readme)]) == 0  # rewritten: current again, the rest unchanged
    assert readme.read_text() == text
    assert readme_summary.main(["--check", "--readme", str(readme)]) == 0


def test_a_readme_without_markers_is_refused(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("# a README\n")
    assert "markers" in (readme_summary.check(readme) or "")
    assert readme_summary.main(["--readme", str(readme)]) == 1
    assert readme.read_text() == "# a README\n"


def test_seed_ranges() -> None:
    assert readme_summary._seeds([102, 100, 101, 103, 104]) == "100-104"
    assert readme_summary._seeds([0, 2]) == "0, 2"
    assert readme_summary._seeds([105, 106, 7]) == "7, 105-106"


def _copy_results(tmp_path: Path) -> Path:
    """The result files the summary reads, under ``tmp_path`` (the campaigns' archives linked, not copied)."""
    results = tmp_path / "results"
    for folder in (readme_summary.SUITE, readme_summary.HELDOUT):
        (results / folder).mkdir(parents=True)
        shutil.copy(RESULTS_DIR / folder / "aggregate.json", results / folder)
        (results / folder / "runs.tar.xz").symlink_to(RESULTS_DIR / folder / "runs.tar.xz")
    for name in (readme_summary.ATARI, readme_summary.HANDOVER):
        (results / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(RESULTS_DIR / name, results / name)
    for _, runs in readme_summary.HANDOVER_AGENTS:
        for run in runs:
            (results / readme_summary.HANDOVER_RUNS / run).mkdir(parents=True)
            shutil.copy(
                RESULTS_DIR / readme_summary.HANDOVER_RUNS / run / "training.json",
                results / readme_summary.HANDOVER_RUNS / run,
            )
    return results


def _edit(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


def test_the_numbers_come_from_the_files(tmp_path: Path) -> None:
    results = _copy_results(tmp_path)
    assert readme_summary.summary(results) == readme_summary.summary()  # the copy reads the same

    def suite(data: dict) -> None:
        data["groups"]["all"]["presets"]["noisy-gae-async"]["iqm"]["point"] = 0.123456

    def atari(data: dict) -> None:
        next(iter(data.values()))["latest"]["median"] = 9.876

    def handover(data: dict) -> None:
        for cell in data["cells"]:
            if cell["controller"] == readme_summary.REFERENCE and cell["behaviour"] == "on_cue":
                cell["metrics"]["success_rate"] = 0.5

    _edit(results / readme_summary.SUITE / "aggregate.json", suite)
    _edit(results / readme_summary.ATARI, atari)
    _edit(results / readme_summary.HANDOVER, handover)
    text = readme_summary.summary(results)
    assert "| `noisy-gae-async` | the package's recommended preset | 0.123 [" in text
    assert "| 9.88 [" in text
    assert "| proportional reference (no learning) | - | 50 % |" in text
    assert "does not match the agents (50 % at" in text
