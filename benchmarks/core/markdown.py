"""The parts every report ends with."""

from __future__ import annotations

from typing import Any

from sb3_noisy_a3c.common.provenance import provenance_markdown


def how_it_was_run(info: dict[str, Any]) -> str:
    """
    A report's closing section: ``## How it was run`` and the run's provenance (commit, command, machine, versions).

    :param info: The run's provenance (:func:`sb3_noisy_a3c.common.provenance.provenance`)
    """
    return "## How it was run\n\n" + provenance_markdown(info)
