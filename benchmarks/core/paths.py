"""Where results go: ``benchmarks/results`` of the checkout, one folder (or file stem) per experiment."""

from __future__ import annotations

from pathlib import Path

RESULTS_DIR = Path(__file__).resolve().parent.parent / "results"


def results_dir(*parts: str) -> Path:
    """
    The default output folder of an experiment, ``benchmarks/results/<parts>`` (not created).

    :param parts: Folder names below ``benchmarks/results``; none for the folder itself
    """
    return RESULTS_DIR.joinpath(*parts)
