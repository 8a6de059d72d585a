"""Resumable training: SB3's ``CheckpointCallback`` files ``<prefix>_<steps>_steps.zip``, old ones pruned.

The newest one is found by :func:`sb3_noisy_a3c.common.callbacks.latest_checkpoint`.
"""

from __future__ import annotations

import re
from pathlib import Path


def prune_checkpoints(folder: Path, keep: int, prefix: str = "model") -> None:
    """
    Delete all but the ``keep`` newest checkpoints of ``folder`` (the most steps).

    :param folder: The callback's ``save_path``
    :param keep: How many to keep (at least 1)
    :param prefix: The callback's ``name_prefix``
    """
    pattern = re.compile(rf"{re.escape(prefix)}_(\d+)_steps\.zip")
    found = sorted((int(m.group(1)), p) for p in folder.glob(f"{prefix}_*_steps.zip") if (m := pattern.fullmatch(p.name)))
    for _, path in found[: -max(1, keep)]:
        path.unlink(missing_ok=True)
