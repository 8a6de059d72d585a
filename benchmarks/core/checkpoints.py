"""Resumable training: SB3's ``CheckpointCallback`` files ``<prefix>_<steps>_steps.zip``, old ones pruned.

The newest one is found by :func:`sb3_noisy_a3c.common.callbacks.latest_checkpoint`. A run longer than a working
session goes on on another machine from its newest checkpoint set aside in one folder
(:func:`carry_checkpoint`, ``benchmarks/checkpoints/<name>/``, one file per unfinished run, replaced as it
advances; ignored by git, since an Atari checkpoint is about 20 MB: copy the folder to the next machine or keep it
on storage that outlives this one); :func:`restore_checkpoint` puts it back where the run looks for it. Beside it,
:func:`compact_checkpoint` writes a compact copy that git keeps (``benchmarks/carried/<name>/``, about 4 MB for
Atari): the weights in float16 and the optimizer's state left out (its settings kept), so that a run goes on even
where the full copy did not travel; a run resumed from it starts its optimizer's moments afresh, and says so
(:func:`is_compact`).
"""

from __future__ import annotations

import io
import json
import re
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import torch

#: The checkpoints of unfinished runs set aside for the next machine (one per run; not tracked by git)
CARRIED_DIR = Path(__file__).resolve().parent.parent / "checkpoints"
#: Their compact copies, tracked by git (one per run)
COMPACT_DIR = Path(__file__).resolve().parent.parent / "carried"
#: The entry that marks a compact checkpoint, with what it left out
COMPACT_ENTRY = "compact.json"


def compact_checkpoint(src: Path, dst: Path) -> Path:
    """
    Write a compact copy of SB3 checkpoint ``src`` at ``dst``: every floating-point tensor of ``policy.pth`` in
    float16, ``policy.optimizer.pth`` with its per-parameter state left out (its parameter groups, the learning
    rate among them, kept), every other entry as it is, and an entry :data:`COMPACT_ENTRY` that says so. SB3's
    ``load`` reads it as a checkpoint (the weights are cast back to float32; the optimizer starts its moments anew).

    :param src: An SB3 ``.zip`` checkpoint
    :param dst: Where to write the copy
    :return: ``dst``
    """
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for entry in zin.infolist():
            data = zin.read(entry.filename)
            if entry.filename == "policy.pth":
                state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
                data = _saved(_half(state))
            elif entry.filename.endswith(".optimizer.pth"):
                optimizer = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
                data = _saved({"state": {}, "param_groups": optimizer["param_groups"]})
            zout.writestr(entry.filename, data)
        note = {"weights": "float16", "optimizer_state": "left out (moments start afresh)", "source": src.name}
        zout.writestr(COMPACT_ENTRY, json.dumps(note))
    return dst


def _half(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    # float16 copies that keep the state dict's shared tensors shared (a features extractor shared by the actor and
    # the critic is saved under three names, one storage)
    halves: dict[tuple[int, torch.dtype, tuple[int, ...]], torch.Tensor] = {}
    out = {}
    for name, value in state.items():
        if not value.is_floating_point():
            out[name] = value
            continue
        key = (value.data_ptr(), value.dtype, tuple(value.shape))
        if key not in halves:
            halves[key] = value.half()
        out[name] = halves[key]
    return out


def _saved(obj: object) -> bytes:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


def is_compact(path: Path) -> bool:
    """Whether the checkpoint at ``path`` is a compact copy (:func:`compact_checkpoint`)."""
    with zipfile.ZipFile(path) as z:
        return COMPACT_ENTRY in z.namelist()


def _checkpoints(folder: Path, prefix: str) -> list[tuple[int, Path]]:
    pattern = re.compile(rf"{re.escape(prefix)}_(\d+)_steps\.zip")
    return sorted((int(m.group(1)), p) for p in folder.glob(f"{prefix}_*_steps.zip") if (m := pattern.fullmatch(p.name)))


def carry_checkpoint(
    folder: Path, name: str, carried: Path = CARRIED_DIR, prefix: str = "model", compact: Path | None = COMPACT_DIR
) -> Path | None:
    """
    Copy the newest checkpoint of ``folder`` to ``carried/name/``, replacing the one there, and its compact copy
    (:func:`compact_checkpoint`) to ``compact/name/``.

    :param folder: The run's checkpoint folder
    :param name: The run's name below ``carried`` (e.g. ``atari/pong_noisy-ppo_s0``)
    :param carried: The carried checkpoints' folder
    :param prefix: The checkpoints' ``name_prefix``
    :param compact: The compact copies' folder; None: none written
    :return: The carried file, or None when ``folder`` has no checkpoint
    """
    found = _checkpoints(folder, prefix) if folder.is_dir() else []
    if not found:
        return None
    newest = found[-1][1]
    copy = _replace(carried / name, newest, prefix, shutil.copy2)
    if compact is not None:
        _replace(compact / name, newest, prefix, compact_checkpoint)
    return copy


def _replace(target: Path, newest: Path, prefix: str, write: Callable[[Path, Path], object]) -> Path:
    # the newest checkpoint written once into target, every older one there removed
    target.mkdir(parents=True, exist_ok=True)
    copy = target / newest.name
    if not copy.exists():
        write(newest, copy)
    for _, old in _checkpoints(target, prefix):
        if old != copy:
            old.unlink()
    return copy


def restore_checkpoint(
    folder: Path, name: str, carried: Path = CARRIED_DIR, prefix: str = "model", compact: Path | None = COMPACT_DIR
) -> Path | None:
    """
    Put the carried checkpoint of run ``name`` into ``folder`` when it is newer than the run's own (or the run has
    none): a run started on a fresh machine goes on from where the last one carried it. The full copy is taken
    over the compact one of as many steps.

    :param folder: The run's checkpoint folder
    :param name: The run's name below ``carried``
    :param carried: The carried checkpoints' folder
    :param prefix: The checkpoints' ``name_prefix``
    :param compact: The compact copies' folder; None: not looked at
    :return: The checkpoint copied in, or None
    """
    found = [(steps, 1, p) for steps, p in _checkpoints(carried / name, prefix)] if (carried / name).is_dir() else []
    if compact is not None and (compact / name).is_dir():
        found += [(steps, 0, p) for steps, p in _checkpoints(compact / name, prefix)]
    if not found:
        return None
    own = _checkpoints(folder, prefix) if folder.is_dir() else []
    steps, _, path = max(found)
    if own and own[-1][0] >= steps:
        return None
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy2(path, folder / path.name)
    return folder / path.name


def drop_carried(name: str, carried: Path = CARRIED_DIR, compact: Path | None = COMPACT_DIR) -> None:
    """
    Remove the carried checkpoint of run ``name`` and its compact copy (a finished run needs none).

    :param name: The run's name below ``carried``
    :param carried: The carried checkpoints' folder
    :param compact: The compact copies' folder; None: left alone
    """
    shutil.rmtree(carried / name, ignore_errors=True)
    if compact is not None:
        shutil.rmtree(compact / name, ignore_errors=True)


def prune_checkpoints(folder: Path, keep: int, prefix: str = "model") -> None:
    """
    Delete all but the ``keep`` newest checkpoints of ``folder`` (the most steps).

    :param folder: The callback's ``save_path``
    :param keep: How many to keep (at least 1)
    :param prefix: The callback's ``name_prefix``
    """
    for _, path in _checkpoints(folder, prefix)[: -max(1, keep)]:
        path.unlink(missing_ok=True)
