"""The README's Python snippets run as written, so that they cannot rot.

The default run executes every snippet with its training budgets cut to a few hundred steps (the only
change: the numbers passed to ``learn``); ``-m expensive`` runs them exactly as written.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
LEARN_BUDGET = re.compile(r"\.learn\(([\d_]+)")


def python_snippets() -> list[str]:
    """The README's ```python blocks, in order."""
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def shrink_budgets(code: str, steps: int = 200) -> str:
    """The snippet with every ``.learn(N`` budget replaced by ``steps``."""
    return LEARN_BUDGET.sub(f".learn({steps}", code)


def test_readme_has_the_snippets():
    snippets = python_snippets()
    assert len(snippets) >= 2
    assert 'NoisyA3C("NoisyMlpPolicy", "CartPole-v0", seed=0)' in snippets[0]
    assert all(LEARN_BUDGET.search(s) for s in snippets)


def test_shrink_budgets_only_touches_learn():
    code = 'm = NoisyA3C("NoisyMlpPolicy", "CartPole-v0", n_steps=5)\nm.learn(100_000, progress_bar=True)\nm.learn(7)'
    assert shrink_budgets(code, 3) == code.replace("100_000", "3").replace("learn(7)", "learn(3)")


def _run(code: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict:
    monkeypatch.chdir(tmp_path)  # the snippets save models in the working directory
    namespace: dict = {"__name__": "__main__"}
    exec(compile(code, str(README), "exec"), namespace)
    return namespace


@pytest.mark.parametrize("index", range(len(python_snippets())))
def test_readme_snippet_runs(index, tmp_path, monkeypatch):
    namespace = _run(shrink_budgets(python_snippets()[index]), tmp_path, monkeypatch)
    assert "NoisyA3C" in namespace


@pytest.mark.expensive
@pytest.mark.parametrize("index", range(len(python_snippets())))
def test_readme_snippet_runs_as_written(index, tmp_path, monkeypatch):
    namespace = _run(python_snippets()[index], tmp_path, monkeypatch)
    assert "NoisyA3C" in namespace


def test_the_main_jobs_time_is_the_one_measured():
    """The set-up's figure for the main job is benchmarks/results/main_job.json's (python -m benchmarks.main_job)."""
    import json

    result = json.loads((README.parent / "benchmarks" / "results" / "main_job.json").read_text())
    assert result["command"] == "noisy-a3c" and result["returncode"] == 0
    assert f"{result['wall_s']:.0f} s for the runs on 2 cores" in README.read_text()
