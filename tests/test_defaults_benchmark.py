"""benchmarks/defaults.py on budgets of a few hundred steps: runs, resume, report, targets."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from benchmarks import defaults


@pytest.fixture
def tiny_tasks(monkeypatch):
    tasks = {name: replace(task, budget=300) for name, task in defaults.TASKS.items() if name.startswith("CartPole-v0")}
    monkeypatch.setattr(defaults, "TASKS", tasks)
    return tasks


def test_runs_report_and_targets(tiny_tasks, tmp_path):
    for algo in ("NoisyA3C", "A2C"):
        for seed in (0, 1):
            record = defaults.do_run(tmp_path, "CartPole-v0", algo, seed)
            assert "error" not in record, record.get("traceback")
            assert record["timesteps"] >= 300 and 8 <= record["greedy"] <= 200
    rung = defaults.ablation_ladder()[0]
    assert defaults.do_run(tmp_path, "CartPole-v0", rung.name, 0, rung)["rung"]["name"] == "paper"
    text = defaults.report(tmp_path)
    assert "| CartPole-v0 | 1 | 0k | 195 | NoisyA3C |" in text and "README example" in text
    assert (tmp_path / "defaults.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "defaults.json").read_text())
    assert set(saved["summary"]["CartPole-v0"]) == {"NoisyA3C", "A2C"}  # the ablation run is not in it
    assert "| paper |" in defaults.ablation_report(tmp_path)


def test_report_of_a_folder_without_ablation_runs(tiny_tasks, tmp_path, capsys):
    record = defaults.do_run(tmp_path, "CartPole-v0-8envs", "A2C", 5)
    assert "error" not in record, record.get("traceback")
    assert defaults.main(["report", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"no ablation runs in {tmp_path}" in out and "| CartPole-v0-8envs | 8 | 0k |" in out
    assert not (tmp_path / "ablation.png").exists() and (tmp_path / "defaults.png").exists()


def test_finished_runs_are_skipped_and_failures_rerun(tiny_tasks, tmp_path, capsys):
    path = defaults.run_path(tmp_path, "CartPole-v0", "A2C", 0)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"task": "CartPole-v0", "algo": "A2C", "seed": 0, "greedy": 1.0}))
    defaults.run_all([(tmp_path, "CartPole-v0", "A2C", 0, None)], 1, force=False)
    assert "1 of 1 runs on disk; running 0" in capsys.readouterr().out
    record = defaults.do_run(tmp_path, "CartPole-v0", "nope", 0)
    assert "Unknown algorithm 'nope'" in record["error"]


def test_targets_say_what_fails():
    summary = {
        "CartPole-v0": {
            "NoisyA3C": {
                "greedy": [200.0, 150.0],
                "sampled": [200.0, 190.0],
                "sampled_per_episode": [170.0, None],
                "last100": [190.0, 120.0],
                "steps_to_threshold": [None, None],
            },
            "A2C": {
                "greedy": [200.0, 180.0],
                "sampled": [200.0, 180.0],
                "sampled_per_episode": [200.0, 180.0],
                "last100": [190.0, 100.0],
                "steps_to_threshold": [None, None],
            },
        }
    }
    checks = {name: (ok, fig) for name, ok, fig in defaults.check_targets(summary)}
    assert checks["README example: greedy >= 195 on every seed at 100k"] == (False, "1/2 seeds")
    assert checks["CartPole-v0: every NoisyA3C seed >= A2C's worst seed (greedy)"][0] is False
    assert checks["CartPole-v0: every NoisyA3C seed >= A2C's worst seed (sampled)"][0] is True
    # a seed measured before the per-episode draw existed is left out, and the label says so
    assert checks["CartPole-v0: every NoisyA3C seed >= A2C's worst seed (sampled per episode), 1 of 2 seeds measured"] == (
        False,
        "NoisyA3C worst 170.0, A2C worst 180.0",
    )
    assert checks["(not a target) CartPole-v0: every NoisyA3C seed >= A2C's worst seed (last100)"][0] is True


def test_the_per_episode_draw_of_a_run():
    noisy = {"algo": "NoisyA3C", "sampled": 20.0}
    assert defaults._sampled_per_episode({**noisy, "sampled_per_episode": 30.0}) == 30.0
    assert defaults._sampled_per_episode(noisy) is None  # not measured
    # no noise to redraw: the sampled return is the measure
    assert defaults._sampled_per_episode({"algo": "A2C", "sampled": 20.0}) == 20.0
    assert defaults._sampled_per_episode({"algo": "no-noise", "sampled": 5.0, "rung": {"policy": "MlpPolicy"}}) == 5.0
    assert defaults._fmt_returns([1.0, None, 3.0]) == "2.0 [1.0, 3.0] (2 of 3 seeds)"
    assert defaults._fmt_returns([None]) == "-"


def test_bad_arguments():
    with pytest.raises(SystemExit):
        defaults.main(["compare", "--jobs", "0"])
    with pytest.raises(SystemExit):
        defaults.main(["ablation", "--rungs", "nope"])


@pytest.mark.skipif(not (Path(defaults.__file__).resolve().parents[1] / ".git").exists(), reason="needs the git history")
def test_the_comparison_names_the_defaults_its_commits_had():
    # aec5c11: after DeepMind's noise init became the default, before the heads took SB3's means
    assert defaults.defaults_rung(["aec5c116e44bd6b9505e79a39423226413546bce"]) == "`deepmind-init`"
    assert defaults.defaults_rung(["0753732", "b257eb8-dirty"]) == "`defaults+sb3-mu`"
    assert defaults.defaults_rung(["aec5c11", "0753732"]) == "`deepmind-init` / `defaults+sb3-mu`"
    assert defaults.defaults_rung(["0" * 40]) == "the defaults of their commits"
