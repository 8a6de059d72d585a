"""Resumable training: SB3's ``CheckpointCallback`` files ``<prefix>_<steps>_steps.zip``, old ones pruned.

The newest one is found by :func:`sb3_noisy_a3c.common.callbacks.latest_checkpoint`. A run longer than a working
session goes on on another machine from its newest checkpoint set aside in one folder
(:func:`carry_checkpoint`, ``benchmarks/checkpoints/<name>/``, one file per unfinished run, replaced as it
advances; ignored by git, since an Atari checkpoint is about 20 MB: copy the folder to the next machine or keep it
on storage that outlives this one); :func:`restore_checkpoint` puts it back where the run looks for it.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

#: The checkpoints of unfinished runs set aside for the next machine (one per run; not tracked by git)
CARRIED_DIR = Path(__file__).resolve().parent.parent / "checkpoints"


def _checkpoints(folder: Path, prefix: str) -> list[tuple[int, Path]]:
    pattern = re.compile(rf"{re.escape(prefix)}_(\d+)_steps\.zip")
    return sorted((int(m.group(1)), p) for p in folder.glob(f"{prefix}_*_steps.zip") if (m := pattern.fullmatch(p.name)))


def carry_checkpoint(folder: Path, name: str, carried: Path = CARRIED_DIR, prefix: str = "model") -> Path | None:
    """
    Copy the newest checkpoint of ``folder`` to ``carried/name/``, replacing the one there.

    :param folder: The run's checkpoint folder
    :param name: The run's name below ``carried`` (e.g. ``atari/pong_noisy-ppo_s0``)
    :param carried: The carried checkpoints' folder
    :param prefix: The checkpoints' ``name_prefix``
    :return: The carried file, or None when ``folder`` has no checkpoint
    """
    found = _checkpoints(folder, prefix) if folder.is_dir() else []
    if not found:
        return None
    target = carried / name
    target.mkdir(parents=True, exist_ok=True)
    newest = found[-1][1]
    copy = target / newest.name
    if not copy.exists():
        shutil.copy2(newest, copy)
    for _, old in _checkpoints(target, prefix):
        if old != copy:
            old.unlink()
    return copy


def restore_checkpoint(folder: Path, name: str, carried: Path = CARRIED_DIR, prefix: str = "model") -> Path | None:
    """
    Put the carried checkpoint of run ``name`` into ``folder`` when it is newer than the run's own (or the run has
    none): a run started on a fresh machine goes on from where the last one carried it.

    :param folder: The run's checkpoint folder
    :param name: The run's name below ``carried``
    :param carried: The carried checkpoints' folder
    :param prefix: The checkpoints' ``name_prefix``
    :return: The checkpoint copied in, or None
    """
    found = _checkpoints(carried / name, prefix) if (carried / name).is_dir() else []
    if not found:
        return None
    own = _checkpoints(folder, prefix) if folder.is_dir() else []
    steps, path = found[-1]
    if own and own[-1][0] >= steps:
        return None
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy2(path, folder / path.name)
    return folder / path.name


def drop_carried(name: str, carried: Path = CARRIED_DIR) -> None:
    """
    Remove the carried checkpoint of run ``name`` (a finished run needs none).

    :param name: The run's name below ``carried``
    :param carried: The carried checkpoints' folder
    """
    shutil.rmtree(carried / name, ignore_errors=True)


def prune_checkpoints(folder: Path, keep: int, prefix: str = "model") -> None:
    """
    Delete all but the ``keep`` newest checkpoints of ``folder`` (the most steps).

    :param folder: The callback's ``save_path``
    :param keep: How many to keep (at least 1)
    :param prefix: The callback's ``name_prefix``
    """
    for _, path in _checkpoints(folder, prefix)[: -max(1, keep)]:
        path.unlink(missing_ok=True)
