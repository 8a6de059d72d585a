"""Every committed report is made again from the tracked data and says the same.

Each case copies a result folder (its reports, summaries and packed per-run files, ``benchmarks.core.store``) to a
temporary folder, runs the script's report command there, and compares each committed ``.md`` with the one made
again. Only what names the invocation may differ (its commit, command, date, machine and its own wall-clock);
figures are not drawn (they are made again by the same code from the same data, ``benchmarks.core.figures``).
Table III's cases take minutes each and are marked ``expensive``.
A report that fails here is stale (made by older code or from other data): run its command and commit the result.
"""

from __future__ import annotations

import importlib
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

#: lines that name the invocation rather than the results: provenance fields and the report's own wall-clock
INVOCATION = re.compile(
    r"^\s*[-*]?\s*(commit|command|date|dates|machine|cpu|python|torch|torch_threads|versions|host)\b\s*:|"
    r"This invocation took|^Machine:|^Commit:|^Command:|^Date:"
)


def _normalised(text: str) -> list[str]:
    lines = []
    for line in text.splitlines():
        if INVOCATION.search(line):
            continue
        # the report's wall-clock inside a sentence ("This invocation took 452 s ...") and tmp paths
        lines.append(re.sub(r"This invocation took \d+ s", "", line).replace(str(RESULTS), "RESULTS"))
    return lines


def _no_figures(monkeypatch: pytest.MonkeyPatch, module: object) -> None:
    """Figures are not drawn: the plotting entry points of the script return nothing."""
    for name in ("save_figure",):
        if hasattr(module, name):
            monkeypatch.setattr(module, name, lambda fig, path, **kwargs: path)
    for name in ("plot_figure", "plot_profiles", "plot_sample_efficiency", "plot", "plot_report", "plot_run"):
        if hasattr(module, name):
            monkeypatch.setattr(module, name, lambda *args, **kwargs: None)


def _table3_command(folder: str) -> list[str]:
    """The arguments the committed ``table3.md`` was made with (from its provenance), minus ``--out``/``--report``."""
    text = (RESULTS / folder / "table3.md").read_text()
    command = re.search(r"command: `python -m benchmarks\.table3 ([^`]*)`", text)
    assert command, f"{folder}/table3.md names no command"
    argv = command.group(1).split()
    if "--out" in argv:
        i = argv.index("--out")
        del argv[i : i + 2]
    return [a for a in argv if a != "--report"]


def _cli(module: str, argv: Callable[[Path], list[str]]) -> Callable[[Path, pytest.MonkeyPatch], None]:
    def run(out: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        mod = importlib.import_module(module)
        _no_figures(monkeypatch, mod)
        monkeypatch.setattr(sys, "argv", [module, *argv(out)])
        try:
            code = mod.main(argv(out))
        except SystemExit as exc:  # scripts that exit with their status
            code = exc.code
        assert code in (None, 0), f"{module} {' '.join(argv(out))} exited with {code}"

    return run


#: (result folder, how its reports are made again); the folder's committed .md files are compared
CASES: dict[str, Callable[[Path, pytest.MonkeyPatch], None]] = {
    **{
        folder: _cli("benchmarks.defaults", lambda out: ["report", "--out", str(out)])
        for folder in ("defaults", "defaults_epyc", "defaults_epyc_seeds5-9")
    },
    "atari": _cli("benchmarks.atari_learning", lambda out: ["report", "--root", str(out)]),
    "handover_eval/v1": _cli("benchmarks.handover_eval", lambda out: ["report", "--out", str(out)]),
    **{
        folder: _cli("benchmarks.scaling", lambda out: ["--report", "--out", str(out)])
        for folder in ("scaling_forkserver", "scaling_lr_seeds20", "scaling_lunar", "scaling_seeds20")
    },
    **{
        folder: _cli("benchmarks.table3", lambda out, folder=folder: [*_table3_command(folder), "--report", "--out", str(out)])
        for folder in ("table3", "table3_medium_heldout", "table3_medium")
    },
}


#: Table III's reports recompute rliable's bootstrap intervals (thousands of resamples per preset and task): minutes
#: each, so they run with ``-m expensive``
SLOW = ("table3", "table3_medium_heldout", "table3_medium")


@pytest.mark.parametrize("folder", [pytest.param(f, marks=pytest.mark.expensive) if f in SLOW else f for f in CASES])
def test_committed_reports_are_made_again_from_the_tracked_data(folder, tmp_path, monkeypatch):
    source = RESULTS / folder
    out = tmp_path / folder
    shutil.copytree(source, out, ignore=shutil.ignore_patterns("*.png"))
    committed = {p.name: p.read_text() for p in source.glob("*.md") if p.name != "README.md"}
    assert committed, f"{folder} holds no report"
    CASES[folder](out, monkeypatch)
    for name, text in committed.items():
        again = (out / name).read_text()
        assert _normalised(again) == _normalised(text), f"{folder}/{name} is stale: its report command makes another one"
