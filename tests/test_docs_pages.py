"""The docs pages stay readable and their figures stay true.

- No page is longer than 3,000 words (its Markdown source, whitespace-split, plus the result files it includes).
- Every page is in the nav of ``mkdocs.yml``, and every page the nav names exists.
- Snippet includes (``--8<-- "benchmarks/results/....md"``) point at committed report files.
- Every number in a docs table (a line starting with ``|``; not the header, not a column of settings or of the
  paper's own claims) is found in a result file under
  ``benchmarks/results/`` (its ``.md`` reports and ``.json`` summaries; the per-run logs under ``runs/`` are not
  read). The files searched, most specific first: those named by a ``<!-- figures: PATH[@COMMIT] ... -->``
  comment above the table (``@COMMIT``: the file as it was at that commit, for a dated note that quotes a result
  since replaced), else those the row names, else those its section names, else those its page names, else every
  result file (only the first of these that names a file is searched). A table without
  benchmark figures (a config's defaults, the paper's own table) says so with ``<!-- figures: none (why) -->``.
  A number matches a result's number when it is the same, or that number rounded to the digits shown.
- The pages of the Notes section carry their date in their file name and title.
"""

from __future__ import annotations

import bisect
import functools
import itertools
import re
import subprocess
from pathlib import Path

import pytest
import yaml

from benchmarks.core.store import glob_runs, run_bytes, run_exists

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
RESULTS = ROOT / "benchmarks" / "results"
MAX_WORDS = 3000

INCLUDE = re.compile(r'^\s*--8<--\s+"([^"]+)"\s*$')
FIGURES = re.compile(r"^\s*<!--\s*figures:\s*(.*?)\s*-->\s*$")
HEADING = re.compile(r"^#{1,6} ")
SEPARATOR = re.compile(r"^\|[\s\-:|]+\|?\s*$")
RESULT_REF = re.compile(r"benchmarks/results/[\w./{},<>*@+-]*[\w/}]")
#: a number as the docs write it: 34,384, -19.79, 0.39x, 63.6k, 5e-3 (not a part of a name: v1, x86_64, 0a780d2)
DOC_NUMBER = re.compile(r"(?<![\w.])(-?)(\d{1,3}(?:,\d{3})+(?!\d|,\d)|\d+)(\.\d+)?(e-?\d+)?(k\b)?")
RESULT_NUMBER = re.compile(r"(?<![\d.])(\d+)(\.\d+)?(?:[eE]([-+]?\d+))?(k\b)?")


def _pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


def _nav_files(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    if isinstance(node, list):
        return [f for item in node for f in _nav_files(item)]
    if isinstance(node, dict):
        return [f for value in node.values() for f in _nav_files(value)]
    return []


def _include_lines(spec: str) -> list[str]:
    """The lines a snippet include brings in: ``path``, or ``path:start:end`` (1-based, inclusive)."""
    path, _, lines = spec.partition(":")
    text = (ROOT / path).read_text().split("\n")
    if lines:
        start, _, end = lines.partition(":")
        text = text[int(start or 1) - 1 : int(end) if end else None]
    return text


def _words(page: Path) -> int:
    count = 0
    for line in page.read_text().split("\n"):
        include = INCLUDE.match(line)
        if include:
            count += sum(len(x.split()) for x in _include_lines(include.group(1)))
        else:
            count += len(line.split())
    return count


def test_every_page_is_at_most_3000_words() -> None:
    long = {str(p.relative_to(DOCS)): w for p in _pages() if (w := _words(p)) > MAX_WORDS}
    assert not long, f"pages over {MAX_WORDS} words (split them; lab notes go under docs/notes/): {long}"


def test_every_page_is_in_the_nav_and_every_nav_entry_exists() -> None:
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    nav = set(_nav_files(config["nav"]))
    pages = {str(p.relative_to(DOCS)) for p in _pages()}
    assert sorted(pages - nav) == [], "pages missing from the nav of mkdocs.yml"
    assert sorted(nav - pages) == [], "nav entries without a page"


def test_includes_point_at_committed_reports() -> None:
    bad = []
    for page in _pages():
        for n, line in enumerate(page.read_text().split("\n"), 1):
            include = INCLUDE.match(line)
            if not include:
                continue
            path = include.group(1).partition(":")[0]
            if not (path.startswith("benchmarks/results/") and path.endswith(".md")) or "/runs/" in path:
                bad.append(f"{page.relative_to(ROOT)}:{n}: {path} (include report .md files only)")
            elif not (ROOT / path).is_file():
                bad.append(f"{page.relative_to(ROOT)}:{n}: {path} does not exist")
    assert not bad, "\n".join(bad)


# --- figures ------------------------------------------------------------------------------------------------


def _is_result_file(path: Path) -> bool:
    return path.suffix in (".md", ".json") and "runs" not in path.relative_to(RESULTS).parts[:-1]


def _result_files_below(folder: Path) -> list[Path]:
    """The result files below ``folder``, loose or packed in a campaign's archive (``benchmarks.core.store``)."""
    return [p for p in glob_runs(folder, "**") if _is_result_file(p)]


@functools.cache
def _all_result_files() -> tuple[Path, ...]:
    return tuple(_result_files_below(RESULTS))


def _parse_results(text: str) -> tuple[list[float], dict[float, int]]:
    """The absolute values of the numbers in a result file, sorted, and the most digits each is written with."""
    text = re.sub(r"(\d),(?=\d{3}(?!\d))", r"\1", text)
    digits: dict[float, int] = {}
    for m in RESULT_NUMBER.finditer(text):
        decimals = len(m.group(2)) - 1 if m.group(2) else 0
        value = float(m.group(1) + (m.group(2) or "") + (f"e{m.group(3)}" if m.group(3) else ""))
        if m.group(3):
            decimals -= int(m.group(3))
        if m.group(4):
            value, decimals = value * 1000, decimals - 3
        digits[value] = max(digits.get(value, decimals), decimals)
    return sorted(digits), digits


@functools.cache
def _result_numbers(path: Path, commit: str = "") -> tuple[list[float], dict[float, int]]:
    if commit:
        rel = path.relative_to(ROOT).as_posix()
        proc = subprocess.run(["git", "show", f"{commit}:{rel}"], cwd=ROOT, capture_output=True, text=True)
        if proc.returncode != 0:
            if not (ROOT / ".git").exists():
                pytest.skip("no git history to read a result file's earlier version from")
            raise AssertionError(f"git show {commit}:{rel} failed: {proc.stderr.strip()}")
        return _parse_results(proc.stdout)
    return _parse_results(run_bytes(path).decode(errors="replace"))


def _expand(ref: str) -> list[str]:
    m = re.search(r"\{([^{}]*)\}", ref)
    if not m:
        return [ref]
    return list(itertools.chain.from_iterable(_expand(ref[: m.start()] + o + ref[m.end() :]) for o in m.group(1).split(",")))


def _files_named(refs: list[str]) -> list[tuple[Path, str]]:
    """The result files (and the commit to read them at) that references such as ``benchmarks/results/x.md``,
    ``benchmarks/results/defaults/`` or ``benchmarks/results/x.{md,json}`` name."""
    found: dict[tuple[Path, str], None] = {}
    for ref in refs:
        ref, _, commit = ref.partition("@")
        for name in _expand(ref):
            name = re.split(r"[<*]", name)[0].rstrip("/.+") if re.search(r"[<*]", name) else name.rstrip("/.+")
            path = ROOT / name
            if re.search(r"[<*]", ref) and not path.is_dir():
                path = path.parent
            if commit:
                found[(path, commit)] = None
            elif path.is_dir():
                found.update(((p, ""), None) for p in _result_files_below(path))
            else:
                stem = path.with_suffix("") if path.suffix in (".md", ".json", ".png", ".csv", ".jsonl") else path
                for suffix in (".md", ".json"):
                    candidate = stem.with_name(stem.name + suffix)
                    if run_exists(candidate):
                        found[(candidate, "")] = None
    return list(found)


def _strip(line: str) -> str:
    """A table row without what holds no figure: code spans, link targets, math, comments."""
    line = re.sub(r"<!--.*?-->", " ", line)
    line = re.sub(r"`[^`]*`", " ", line)
    line = re.sub(r"\]\([^)]*\)", "]", line)
    return re.sub(r"\$[^$]*\$", " ", line)


def _doc_numbers(row: str):
    """(text, absolute value, digits after the point) of each number in a table row."""
    text = _strip(row)
    for m in DOC_NUMBER.finditer(text):
        before = text[: m.start()]
        if not m.group(1) and before.endswith("-") and before[:-1][-1:].isalnum():
            continue  # the end of a range (seeds 100-104) or a name (CartPole-v1-8envs)
        if re.match(r"[A-Za-z_]*\d", text[m.end() :]):
            continue  # a commit hash or a name (0a780d2, 2x2)
        decimals = len(m.group(3)) - 1 if m.group(3) else 0
        value = float(m.group(2).replace(",", "") + (m.group(3) or "") + (m.group(4) or ""))
        if m.group(4):
            decimals -= int(m.group(4)[1:])
        if m.group(5):
            value, decimals = value * 1000, decimals - 3
        yield m.group(0), value, decimals


def _matches(value: float, decimals: int, sources: list[tuple[Path, str]]) -> bool:
    tolerance = 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-12
    for path, commit in sources:
        values, digits = _result_numbers(path, commit)
        i = bisect.bisect_left(values, value - tolerance)
        for r in values[i : bisect.bisect_right(values, value + tolerance)]:
            if abs(r - value) <= 1e-9 * max(1.0, value) or digits[r] > decimals:
                return True
    return False


#: header cells of columns that hold no measurement of ours: a config's defaults, the paper's own figures
SETTINGS_COLUMN = re.compile(r"^(default|defaults|settings in short|the paper's claim)$")


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def _tables(page: Path):
    """(line number, row, marker, references of the row, its section and its page, settings columns) of every
    table body row outside code blocks."""
    lines = page.read_text().split("\n")
    sections, start, fence = [], 0, False
    for i, line in enumerate([*lines, "# end"]):
        if line.lstrip().startswith("```"):
            fence = not fence
        if not fence and HEADING.match(line):
            sections.append((start, i))
            start = i
    section_refs = {s: RESULT_REF.findall("\n".join(lines[s:e])) for s, e in sections}
    page_refs = RESULT_REF.findall("\n".join(lines))
    marker, fence, in_table = None, False, False
    settings: set[int] = set()
    for i, line in enumerate(lines):
        if line.lstrip().startswith("```"):
            fence = not fence
        if fence:
            continue
        figures = FIGURES.match(line)
        if figures:
            marker = figures.group(1)
            continue
        if line.startswith("|"):
            if not in_table:  # the header row: numbers there name things; some columns hold settings
                in_table = True
                settings = {k for k, cell in enumerate(_cells(line)) if SETTINGS_COLUMN.match(cell.lower())}
                continue
            if SEPARATOR.match(line):
                continue
            section = max(s for s, _ in sections if s <= i)
            row = "|".join(c for k, c in enumerate(_cells(line)) if k not in settings)
            yield i + 1, row, marker, [RESULT_REF.findall(line), section_refs[section], page_refs]
        elif in_table or line.strip():
            marker, in_table = None, False  # a table ends; a marker holds only for the table right below it


def _rel(page: Path) -> str:
    return str(page.relative_to(ROOT)) if page.is_relative_to(ROOT) else str(page)


def _figure_problems(page: Path) -> list[str]:
    problems = []
    for n, row, marker, refs in _tables(page):
        if marker is not None and marker.startswith("none"):
            continue
        if marker is not None:
            scopes = [_files_named(marker.split())]
            where = f"the files of its figures comment ({marker})"
        else:  # the files the row names, else those of its section, else of its page; else every result file
            named = [
                (files, name) for files, name in zip(map(_files_named, refs), ("row", "section", "page"), strict=True) if files
            ]
            if named:
                scopes, where = [named[0][0]], f"the result files its {named[0][1]} names"
            else:
                scopes, where = [[(p, "") for p in _all_result_files()]], "any result file"
        for text, value, decimals in _doc_numbers(row):
            if not any(_matches(value, decimals, sources) for sources in scopes):
                problems.append(f"{_rel(page)}:{n}: {text} is in none of {where}: {row.strip()[:160]}")
    return problems


def test_doc_figures_match_their_result_files() -> None:
    problems = [p for page in _pages() if "api" not in page.relative_to(DOCS).parts for p in _figure_problems(page)]
    why = "figures in docs tables that no result file holds (take them from the file, or include it)"
    assert not problems, why + ":\n" + "\n".join(problems)


def test_the_figure_check_catches_a_changed_figure(tmp_path: Path) -> None:
    report = RESULTS / "cartpole_steps.md"
    values, _ = _result_numbers(report)
    assert 34384 in values  # the committed report's median steps of NoisyA3C
    sources = _files_named(["benchmarks/results/cartpole_steps.md"])
    assert _matches(34384, 0, sources) and _matches(34400, -2, sources)  # 34,384 and 34.4k
    assert not _matches(34385, 0, sources)
    page = tmp_path / "page.md"
    page.write_text("## x\n\n`benchmarks/results/cartpole_steps.md`:\n\n| a | b |\n|---|---|\n| NoisyA3C | 34,385 |\n")
    assert len(_figure_problems(page)) == 1
    page.write_text("## x\n\n`benchmarks/results/cartpole_steps.md`:\n\n| a |\n|---|\n| NoisyA3C 34,384 and 88.8k |\n")
    assert _figure_problems(page) == []
    page.write_text("| option | default |\n|---|---|\n| `--seed` | 34,385 |\n")  # a settings column
    assert _figure_problems(page) == []
    page.write_text("<!-- figures: none (a config table) -->\n| a | b |\n|---|---|\n| x | 34,385 |\n")
    assert _figure_problems(page) == []


def test_notes_are_dated() -> None:
    notes = [p for p in (DOCS / "notes").glob("*.md") if p.name != "index.md"]
    assert notes, "the Notes section has no pages"
    for page in notes:
        date = re.match(r"(\d{4}-\d{2}-\d{2})-", page.name)
        assert date, f"{page.name}: a notes page's name starts with its date (YYYY-MM-DD-...)"
        title = next(line for line in page.read_text().split("\n") if line.startswith("# "))
        assert date.group(1) in title, f"{page.name}: its title carries its date ({title})"
