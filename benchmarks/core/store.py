"""The run store: one schema for every campaign's per-run files, loose while it runs, packed once it is done.

A campaign keeps each run as ``ROOT/runs/<task>/<candidate>/seed<N>.json`` (the run's record: its settings, its
``status``, ``"ok"`` or ``"failed"`` with the ``error``, its results and provenance) beside an optional
``seed<N>.csv`` (its training episodes, one row each). ``<task>`` may hold a ``/`` (``MinAtar/Breakout-v1``).

Once a campaign is done, ``python -m benchmarks.core pack ROOT`` puts its per-run files into one
``ROOT/runs.tar.xz`` (sorted members, zeroed times: the same files give the same bytes) and deletes the loose
ones, so that the tracked results stay small. Everything here reads through the archive as if the files were
loose, and a loose file wins over its packed copy (an append-only ``.jsonl`` log is the packed part followed by
the loose one, :func:`log_text`): a campaign resumed after packing skips the runs the archive
holds and writes the new ones loose, and packing again merges them.
"""

from __future__ import annotations

import argparse
import csv
import fnmatch
import functools
import io
import json
import lzma
import os
import tarfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ARCHIVE = "runs.tar.xz"

#: What ``pack`` takes by default (relative to the campaign's folder): the run store's files, the per-run
#: monitors of Atari and handover runs, and per-episode logs
DEFAULT_PATTERNS = ("runs/**", "*/monitor.csv", "*/training.csv", "*.jsonl")


@functools.lru_cache(maxsize=8)
def _members(archive: str, mtime_ns: int, size: int) -> dict[str, bytes]:
    # the whole archive read once (xz has no random access); keyed by its stamp so that a repack is seen
    del mtime_ns, size
    with tarfile.open(archive, "r:xz") as tar:
        return {m.name: tar.extractfile(m).read() for m in tar.getmembers() if m.isfile()}  # type: ignore[union-attr]


def _archive_members(archive: Path) -> dict[str, bytes]:
    stat = archive.stat()
    return _members(str(archive), stat.st_mtime_ns, stat.st_size)


def _packed(path: Path) -> tuple[Path, str] | None:
    """The archive that holds ``path`` and its member name, or None."""
    path = Path(os.path.abspath(path))
    for parent in path.parents:
        archive = parent / ARCHIVE
        if archive.is_file():
            name = path.relative_to(parent).as_posix()
            if name in _archive_members(archive):
                return archive, name
    return None


def run_exists(path: Path) -> bool:
    """Whether ``path`` exists, loose or in its campaign's archive."""
    return path.exists() or _packed(path) is not None


def run_bytes(path: Path) -> bytes:
    """
    The content of ``path``: the loose file, else its copy in the campaign's archive.

    :raise FileNotFoundError: In neither
    """
    if path.exists():
        return path.read_bytes()
    found = _packed(path)
    if found is None:
        raise FileNotFoundError(f"{path}: neither a file nor a member of a {ARCHIVE} in a folder above it")
    archive, name = found
    return _archive_members(archive)[name]


def run_text(path: Path) -> str:
    """:func:`run_bytes` as text (UTF-8)."""
    return run_bytes(path).decode()


def log_text(path: Path) -> str:
    """
    An append-only log (JSON lines): its packed part, then the lines appended to the loose file since it was packed.

    :param path: The log; empty text when it is in neither place
    """
    found = _packed(path)
    packed = _archive_members(found[0])[found[1]].decode() if found else ""
    return packed + (path.read_text() if path.exists() else "")


def _matches(name: str, pattern: str) -> bool:
    """A relative POSIX path against a glob pattern part by part (``*`` stays within a part, ``**`` spans parts)."""
    parts, pats = name.split("/"), pattern.split("/")
    if "**" not in pats:
        return len(parts) == len(pats) and all(fnmatch.fnmatchcase(a, b) for a, b in zip(parts, pats, strict=True))
    head, tail = pats[: pats.index("**")], pats[pats.index("**") + 1 :]
    if len(parts) < len(head) + len(tail):
        return False
    ok_head = all(fnmatch.fnmatchcase(a, b) for a, b in zip(parts[: len(head)], head, strict=True))
    ok_tail = all(fnmatch.fnmatchcase(a, b) for a, b in zip(parts[len(parts) - len(tail) :], tail, strict=True))
    return ok_head and ok_tail


def _loose(folder: Path, pattern: str) -> list[Path]:
    """The loose files below ``folder`` matching ``pattern`` (pathlib's ``**`` of Python 3.11 yields folders only)."""
    if "**" not in pattern.split("/"):
        return [p for p in folder.glob(pattern) if p.is_file()]
    return [p for p in folder.rglob("*") if p.is_file() and _matches(p.relative_to(folder).as_posix(), pattern)]


def glob_runs(folder: Path, pattern: str) -> list[Path]:
    """
    The files below ``folder`` that match ``pattern`` (relative, ``/``-separated; ``*`` within one folder name,
    ``**`` across folders), loose or packed, sorted.

    :param folder: A campaign's folder, or a folder inside it
    :param pattern: E.g. ``"runs/*/*/seed*.json"``
    """
    folder = Path(os.path.abspath(folder))
    found = set(_loose(folder, pattern))
    for parent in (folder, *folder.parents):
        archive = parent / ARCHIVE
        if not archive.is_file():
            continue
        prefix = folder.relative_to(parent).as_posix()
        for name in _archive_members(archive):
            rel = name if prefix == "." else name[len(prefix) + 1 :] if name.startswith(prefix + "/") else None
            if rel is not None and _matches(rel, pattern):
                found.add(parent / name)
    return sorted(found)


def read_episodes_csv(path: Path) -> list[tuple[float, ...]]:
    """
    A run's training episodes from a CSV with one header line (loose or packed), one tuple of floats per row.

    :param path: The CSV
    """
    data = np.loadtxt(io.StringIO(run_text(path)), delimiter=",", skiprows=1, ndmin=2)
    return [tuple(float(v) for v in row) for row in data]


class RunStore:
    """
    A campaign's runs, one record and one optional episodes CSV each, under ``root/runs`` (see the module).

    :param root: The campaign's folder
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def record_path(self, task: str, candidate: str, seed: int) -> Path:
        """The record of one run (``runs/<task>/<candidate>/seed<N>.json``)."""
        return self.root / "runs" / task / candidate / f"seed{seed}.json"

    def episodes_path(self, task: str, candidate: str, seed: int) -> Path:
        """The episodes CSV of one run, beside its record."""
        return self.record_path(task, candidate, seed).with_suffix(".csv")

    @staticmethod
    def _normalised(record: dict[str, Any]) -> dict[str, Any]:
        # records written before the store had a status said a failure by their "error" alone
        record.setdefault("status", "failed" if "error" in record else "ok")
        return record

    def load(self, task: str, candidate: str, seed: int) -> dict[str, Any] | None:
        """The run's record, or None when it has none (loose or packed)."""
        path = self.record_path(task, candidate, seed)
        return self._normalised(json.loads(run_text(path))) if run_exists(path) else None

    def finished(self, task: str, candidate: str, seed: int) -> dict[str, Any] | None:
        """The run's record if it finished (status ``"ok"``), else None: what a resumed campaign skips."""
        record = self.load(task, candidate, seed)
        return record if record is not None and record["status"] == "ok" else None

    def save(
        self,
        record: dict[str, Any],
        task: str,
        candidate: str,
        seed: int,
        episodes: Sequence[Sequence[float]] | None = None,
        header: Sequence[str] = (),
        indent: int | None = 1,
    ) -> Path:
        """
        Write a run's record (loose), and its episodes CSV when given.

        :param record: The record; ``status`` is set from ``error`` when missing
        :param task: Task of the run
        :param candidate: Candidate (preset, algorithm, rung)
        :param seed: Seed
        :param episodes: One row of floats per episode, or None for no CSV
        :param header: The CSV's column names
        :param indent: JSON indent (None: one line)
        :return: The record's path
        """
        path = self.record_path(task, candidate, seed)
        path.parent.mkdir(parents=True, exist_ok=True)
        if episodes is not None:
            with self.episodes_path(task, candidate, seed).open("w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow(header)
                writer.writerows(episodes)
        path.write_text(json.dumps(self._normalised(dict(record)), indent=indent))
        return path

    def episodes(self, task: str, candidate: str, seed: int) -> list[tuple[float, ...]]:
        """The run's episodes: its CSV, else the ``episodes`` list an older record held inline, else none."""
        csv_path = self.episodes_path(task, candidate, seed)
        if run_exists(csv_path):
            return read_episodes_csv(csv_path)
        record = self.load(task, candidate, seed)
        return [tuple(map(float, e)) for e in (record or {}).get("episodes", [])]

    def records(self) -> list[dict[str, Any]]:
        """Every record of the campaign (loose or packed), in path order, with ``status`` normalised."""
        paths = [p for p in glob_runs(self.root, "runs/**") if p.suffix == ".json"]
        return [self._normalised(json.loads(run_text(p))) for p in paths]


def take_out(path: Path) -> Path:
    """
    Make ``path`` a loose file again, for a script that rewrites it: its packed copy (a log's packed part followed
    by its loose one) is written loose and dropped from the archive. Nothing happens to a file that is not packed.

    :param path: A file of a campaign
    :return: ``path``
    """
    found = _packed(path)
    if found is None:
        return path
    archive, name = found
    text = log_text(path).encode() if path.suffix == ".jsonl" else run_bytes(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text)
    members = {k: v for k, v in _archive_members(archive).items() if k != name}
    _write_archive(archive, members)
    return path


def _write_archive(archive: Path, members: dict[str, bytes]) -> None:
    """Write (or, with no member, delete) an archive: sorted members, zeroed times, xz at its highest preset."""
    if not members:
        archive.unlink(missing_ok=True)
        return
    partial = archive.with_name(ARCHIVE + ".partial")
    with lzma.open(partial, "wb", preset=9) as xz, tarfile.open(fileobj=xz, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for name in sorted(members):
            tar.addfile(_tar_info(name, len(members[name])), io.BytesIO(members[name]))
    partial.replace(archive)


def _tar_info(name: str, size: int) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.size, info.mtime, info.mode, info.uid, info.gid = size, 0, 0o644, 0, 0
    return info


def pack(folder: Path, patterns: Iterable[str] = DEFAULT_PATTERNS) -> tuple[Path, int]:
    """
    Move the loose files of ``folder`` that match ``patterns`` into ``folder/runs.tar.xz``, merged with what it
    already holds (a loose file replaces its packed copy), then delete them and the folders they leave empty.

    :param folder: A campaign's folder
    :param patterns: Globs relative to ``folder`` (see :func:`glob_runs`)
    :return: The archive and how many loose files went into it
    """
    folder = Path(os.path.abspath(folder))
    archive = folder / ARCHIVE
    loose = sorted(
        {p for pattern in patterns for p in _loose(folder, pattern) if p.name not in (ARCHIVE, ARCHIVE + ".partial")}
    )
    if not loose:
        return archive, 0
    members = dict(_archive_members(archive)) if archive.is_file() else {}
    for path in loose:
        name = path.relative_to(folder).as_posix()
        # a log (JSON lines) is appended to its packed part; any other file replaces its packed copy
        members[name] = members.get(name, b"") + path.read_bytes() if path.suffix == ".jsonl" else path.read_bytes()
    _write_archive(archive, members)
    for path in loose:
        path.unlink()
    for directory in sorted({d for p in loose for d in p.parents if folder in d.parents}, key=lambda d: -len(d.parts)):
        if directory.is_dir() and not any(directory.iterdir()):
            directory.rmdir()
    return archive, len(loose)


def unpack(folder: Path) -> int:
    """
    Write every member of ``folder/runs.tar.xz`` back as a loose file (existing loose files are kept) and delete the
    archive: for working on a campaign's files by hand.

    :param folder: A campaign's folder
    :return: How many files were written
    """
    archive = Path(folder) / ARCHIVE
    written = 0
    for name, data in _archive_members(archive).items():
        path = Path(folder) / name
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            written += 1
    archive.unlink()
    return written


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.core", description="Pack a finished campaign's per-run files into one archive."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p_pack = sub.add_parser("pack", help=f"move per-run files into FOLDER/{ARCHIVE}")
    p_pack.add_argument("folders", type=Path, nargs="+", metavar="FOLDER")
    p_pack.add_argument(
        "--glob", action="append", help=f"what to pack, relative to FOLDER (default: {' '.join(DEFAULT_PATTERNS)})"
    )
    p_unpack = sub.add_parser("unpack", help=f"write FOLDER/{ARCHIVE}'s files back as loose files")
    p_unpack.add_argument("folders", type=Path, nargs="+", metavar="FOLDER")
    args = parser.parse_args(argv)
    for folder in args.folders:
        if not folder.is_dir():
            parser.error(f"{folder} is not a folder")
        if args.command == "pack":
            archive, n = pack(folder, args.glob or DEFAULT_PATTERNS)
            print(
                f"{folder}: {n} files packed into {archive.name} ({archive.stat().st_size / 1e6:.2f} MB)"
                if n
                else f"{folder}: nothing to pack"
            )
        else:
            if not (folder / ARCHIVE).is_file():
                parser.error(f"{folder} has no {ARCHIVE}")
            print(f"{folder}: {unpack(folder)} files written")
