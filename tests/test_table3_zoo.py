"""The Table III harness (benchmarks/table3.py) and the rl-zoo integration."""

import json

import pytest

from benchmarks import table3
from sb3_noisy_a3c import NoisyA3C, zoo
from sb3_noisy_a3c.presets import PRESETS


def _run(tmp_path, *extra):
    argv = [
        "--budget",
        "smoke",
        "--presets",
        "a3c",
        "improved-indep",
        "--timesteps",
        "400",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
        *extra,
    ]
    return table3.main(argv)


def test_harness_writes_every_artifact(tmp_path):
    assert _run(tmp_path) == 0
    for name in ("runs.csv", "table3.md", "aggregate.json", "fig7.png", "fig8.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    for preset in ("a3c", "improved-indep"):
        record = json.loads((tmp_path / "runs" / "CartPole-v0" / preset / "seed100.json").read_text())
        assert record["status"] == "ok" and record["timesteps"] >= 400
        assert "commit" in record["provenance"]
        episodes = (tmp_path / "runs" / "CartPole-v0" / preset / "seed100.csv").read_text().splitlines()
        assert episodes[0] == "env_steps,seconds,return,length" and len(episodes) > 5
    report = (tmp_path / "table3.md").read_text()
    assert "| CartPole-v0 (paper) | Balancing a pole on a moving cart | 195.4 | 223.1 | +14.2 % |" in report
    assert "exceeds the game's maximum (200)" in report
    assert set(json.loads((tmp_path / "aggregate.json").read_text())["presets"]) == {"a3c", "improved-indep"}


def test_table_is_generated_from_the_csv(tmp_path):
    assert _run(tmp_path) == 0
    csv_file = tmp_path / "runs.csv"
    lines = csv_file.read_text().splitlines()
    header = lines[0].split(",")
    col = header.index("eval_mean")
    edited = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        cells[col] = "123.4" if cells[header.index("preset")] == "a3c" else cells[col]
        edited.append(",".join(cells))
    csv_file.write_text("\n".join(edited) + "\n")
    rows = table3.read_runs_csv(csv_file)
    budget = table3.Budget(("CartPole-v0",), (100,), {"CartPole-v0": 400}, "")
    assert "| 123.4 ± 0.0 (n=1) |" in table3.table3_markdown(rows, budget)


def test_finished_runs_are_skipped(tmp_path):
    assert _run(tmp_path) == 0
    record = tmp_path / "runs" / "CartPole-v0" / "a3c" / "seed100.json"
    before = record.stat().st_mtime_ns
    assert _run(tmp_path) == 0
    assert record.stat().st_mtime_ns == before


def test_a_crashed_run_is_recorded_and_reported_missing(tmp_path, monkeypatch):
    real = table3.run_one

    def flaky(env_id, preset, *args, **kwargs):
        if preset == "improved-indep":
            raise RuntimeError("simulated crash")
        return real(env_id, preset, *args, **kwargs)

    monkeypatch.setattr(table3, "run_one", flaky)
    assert _run(tmp_path) == 1  # a failed run makes the command fail
    record = json.loads((tmp_path / "runs" / "CartPole-v0" / "improved-indep" / "seed100.json").read_text())
    assert record["status"] == "failed" and "simulated crash" in record["error"]
    report = (tmp_path / "table3.md").read_text()
    assert "| missing |" in report and report.count("| 1 |") >= 1  # one missing run
    monkeypatch.setattr(table3, "run_one", real)
    assert _run(tmp_path) == 0  # the crashed run is retried
    record = json.loads((tmp_path / "runs" / "CartPole-v0" / "improved-indep" / "seed100.json").read_text())
    assert record["status"] == "ok"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--budget", "huge"], "unknown budget 'huge'; accepted: smoke, quick, medium, long, paper"),
        (["--presets", "best"], "unknown preset 'best'; accepted: ladder, a3c, a3c-gae"),
        (["--envs", "Acrobot-v1"], "unknown environment 'Acrobot-v1'; accepted: CartPole-v0"),
    ],
)
def test_bad_names_list_the_accepted_ones(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit):
        table3.main([*argv, "--out", str(tmp_path)])
    assert message in capsys.readouterr().err


def test_presets_carry_the_papers_update_mechanism():
    assert {p.name: p.update for p in PRESETS.values()} == {
        "a3c": "async",
        "a3c-gae": "async",
        "noisynet-indep": "async",
        "noisynet-fact": "async",
        "improved-indep": "averaged",
        "improved-fact": "averaged",
    }


def test_zoo_arguments():
    args = zoo.zoo_argv("train", ["--env", "CartPole-v1"])
    assert args[:2] == ["--algo", "noisy_a3c"] and args[-2] == "--conf-file" and args[-1].endswith("noisy_a3c.yml")
    assert "--conf-file" not in zoo.zoo_argv("train", ["--algo", "noisy_a3c", "-conf", "mine.yml"])[:-2]
    assert zoo.zoo_argv("enjoy", ["--env", "CartPole-v1"]) == ["--algo", "noisy_a3c", "--env", "CartPole-v1"]
    with pytest.raises(ValueError, match="accepted: train, enjoy, optimize, record-video, push-to-hub"):
        zoo.zoo_argv("tune", [])
    optimize = zoo.zoo_argv("optimize", ["--env", "CartPole-v1", "--algo", "noisy_ppo"])
    assert optimize[-1] == "-optimize" and optimize[-2].endswith("noisy_ppo.yml")
    assert zoo.zoo_argv("optimize", ["--optimize-hyperparameters"]).count("-optimize") == 0
    # rl_zoo3's script names are accepted; record-video and push-to-hub take no --conf-file
    assert zoo.zoo_argv("record_video", ["--env", "CartPole-v1"]) == ["--algo", "noisy_a3c", "--env", "CartPole-v1"]
    assert zoo.zoo_argv("push_to_hub", ["-f", "logs"]) == ["--algo", "noisy_a3c", "-f", "logs"]


def test_zoo_train_then_enjoy(tmp_path):
    zoo.run("train", ["--env", "CartPole-v1", "-n", "300", "-f", str(tmp_path), "--seed", "0", "--eval-freq", "-1"])
    run_dir = tmp_path / "noisy_a3c" / "CartPole-v1_1"
    assert (run_dir / "CartPole-v1.zip").exists()
    assert (run_dir / "CartPole-v1" / "config.yml").exists() and (run_dir / "CartPole-v1" / "args.yml").exists()
    assert NoisyA3C.load(run_dir / "CartPole-v1.zip").num_timesteps >= 300
    zoo.run("enjoy", ["--env", "CartPole-v1", "-f", str(tmp_path), "--no-render", "-n", "50"])
