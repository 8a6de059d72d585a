"""benchmarks/scaling.py on a budget of a few thousand steps: the layouts, the report, bad arguments."""

import json

import pytest

from benchmarks import scaling

pytestmark = pytest.mark.timeout(300)


def test_a_small_run_writes_the_tables_and_the_report_rewrites_them(tmp_path):
    layouts = ["K=1", "K=2 averaged, split"]
    args = ["--layouts", *layouts, "--seeds", "1", "--throughput-steps", "2048", "--budget", "4096"]
    args += ["--eval-every", "2048", "--threshold", "CartPole-v1=15", "--out", str(tmp_path)]
    scaling.main(args)
    record = json.loads((tmp_path / "scaling.json").read_text())
    entry = record["tasks"]["CartPole-v1"]
    assert entry["threshold"] == 15 and entry["n_envs"] == 16
    assert list(entry["results"]) == layouts
    for result in entry["results"].values():
        assert result["steps_per_s"] > 0
        (run,) = result["runs"]
        assert run["reached"] == (run["best_eval"] >= 15)
        assert run["steps"] is None or run["steps"] <= 4096 + 16 * 8
        assert 0 < run["startup_s"] <= run["wall_s"]
        assert (run["seconds_after_startup"] is None) == (not run["reached"])
    text = (tmp_path / "scaling.md").read_text()
    assert "## CartPole-v1 (threshold 15" in text and "K=2 averaged, split" in text and "commit" in text
    (tmp_path / "scaling.md").unlink()
    scaling.main(["--report", "--out", str(tmp_path)])
    assert (tmp_path / "scaling.md").read_text() == text


def test_the_lr_layouts_ask_for_the_packages_rule():
    for name, rule in (("K=2 averaged, copy, lr linear", "linear"), ("K=2 averaged, copy, lr sqrt", "sqrt")):
        model = scaling._model("CartPole-v1", scaling.CONFIGS[name], 0)
        assert (model.n_workers, model.update, model.worker_envs, model.lr_scaling) == (2, "averaged", "copy", rule)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--threshold", "LunarLander-v3=0"], "TASK one of --tasks"),
        (["--threshold", "CartPole-v1=high"], "TASK=VALUE"),
        (["--layouts", "K=2 async, split"], "must include K=1"),
        (["--layouts", "K=3"], "invalid choice"),
    ],
)
def test_bad_arguments(argv, message, capsys):
    with pytest.raises(SystemExit):
        scaling.main(argv)
    assert message in capsys.readouterr().err
