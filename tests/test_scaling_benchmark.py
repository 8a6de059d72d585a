"""benchmarks/scaling.py on a budget of a few thousand steps: the layouts, the report, bad arguments."""

import json
import multiprocessing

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


def test_an_interrupted_run_resumes_with_the_layouts_it_finished(tmp_path, monkeypatch):
    args = ["--seeds", "1", "--throughput-steps", "1024", "--budget", "2048", "--eval-every", "1024"]
    args += ["--threshold", "CartPole-v1=15", "--out", str(tmp_path)]
    scaling.main([*args, "--layouts", "K=1"])  # as a run stopped after its first layout leaves it
    first = json.loads((tmp_path / "scaling.json").read_text())["tasks"]["CartPole-v1"]["results"]["K=1"]
    measured = []
    real = scaling.time_to_threshold

    def counted(task, config, *rest):
        measured.append(config)
        return real(task, config, *rest)

    monkeypatch.setattr(scaling, "time_to_threshold", counted)
    scaling.main([*args, "--layouts", "K=2 averaged, split", "K=1", "--resume"])
    results = json.loads((tmp_path / "scaling.json").read_text())["tasks"]["CartPole-v1"]["results"]
    assert list(results) == ["K=1", "K=2 averaged, split"] and results["K=1"] == first
    assert measured == [scaling.CONFIGS["K=2 averaged, split"]]
    assert "Measured by an earlier run of the same command" in (tmp_path / "scaling.md").read_text()
    with pytest.raises(SystemExit):  # other settings are not resumed
        scaling.main([*args[:-2], "--out", str(tmp_path), "--budget", "4096", "--layouts", "K=1", "--resume"])


def test_the_default_preset_is_the_packages_recommended_one():
    from sb3_noisy_a3c.presets import RECOMMENDED_PRESET

    assert scaling.PRESET == RECOMMENDED_PRESET == "noisy-gae-async"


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
        (["--preset", "improved"], "'noisy-gae-async'"),  # the package's presets are accepted beside the paper's
    ],
)
def test_bad_arguments(argv, message, capsys):
    with pytest.raises(SystemExit):
        scaling.main(argv)
    assert message in capsys.readouterr().err


@pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(), reason="no fork server here")
def test_each_timed_run_starts_the_learners_fork_server_cold(monkeypatch):
    from multiprocessing import forkserver

    started = []
    real = scaling._model

    def recording(*args, **kwargs):
        started.append(forkserver._forkserver._forkserver_pid)  # the server as the run's model finds it
        return real(*args, **kwargs)

    monkeypatch.setattr(scaling, "_model", recording)
    config = scaling.CONFIGS["K=2 averaged, split"]
    after = []
    for seed in (1, 2):
        scaling.time_to_threshold("CartPole-v1", config, seed, 1024, 1e9, 512)
        after.append(forkserver._forkserver._forkserver_pid)
    assert None not in after  # each run's model started the server...
    assert started == [None, None]  # ...and the second found the first's stopped
