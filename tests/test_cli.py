import json
import subprocess
import sys

import pytest

from sb3_noisy_a3c.cli import main


def test_train_then_eval(tmp_path, capsys):
    out = tmp_path / "model"
    rc = main(
        [
            "train",
            "--env",
            "CartPole-v1",
            "--timesteps",
            "200",
            "--seed",
            "1",
            "--output",
            str(out),
            "--eval-episodes",
            "2",
            "--tensorboard-log",
            str(tmp_path / "tb"),
            "--hyperparams",
            "n_steps=4",
            "policy_kwargs=dict(net_arch=[8])",
        ]
    )
    assert rc == 0
    printed = capsys.readouterr().out
    assert f"saved {out}.zip" in printed
    assert "evaluation on CartPole-v1:" in printed and "over 2 episodes" in printed
    assert any((tmp_path / "tb").iterdir())
    assert main(["eval", str(out) + ".zip", "--env", "CartPole-v1", "--episodes", "2"]) == 0
    assert "± " in capsys.readouterr().out


def test_train_ppo_and_preset(tmp_path, capsys):
    assert (
        main(
            [
                "train",
                "--env",
                "CartPole-v0",
                "--algo",
                "noisy_ppo",
                "--timesteps",
                "256",
                "--output",
                str(tmp_path / "ppo"),
                "--eval-episodes",
                "1",
                "--no-progress-bar",
                "--hyperparams",
                "n_steps=32",
                "n_epochs=1",
            ]
        )
        == 0
    )
    assert main(["eval", str(tmp_path / "ppo.zip"), "--env", "CartPole-v0", "--episodes", "1"]) == 0
    assert (
        main(
            [
                "train",
                "--env",
                "CartPole-v0",
                "--preset",
                "a3c",
                "--timesteps",
                "64",
                "--output",
                str(tmp_path / "a3c"),
                "--eval-episodes",
                "1",
                "--no-progress-bar",
            ]
        )
        == 0
    )
    capsys.readouterr()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--env", "NoSuchEnv-v0", "--timesteps", "10"], "unknown environment id 'NoSuchEnv-v0'"),
        (["eval", "nowhere.zip", "--env", "CartPole-v1"], "no saved model at nowhere.zip"),
        (["train", "--env", "CartPole-v1", "--hyperparams", "n_steps"], "key=value"),
        (["train", "--env", "CartPole-v1", "--hyperparams", "n_steps=0"], "n_steps must be an integer >= 1"),
        (["train", "--env", "CartPole-v1", "--hyperparams", "bogus=1"], "bad hyperparameter"),
        (["compare", "--env", "NoSuchEnv-v0"], "unknown environment id"),
        (["train", "--env", "robot_envs/NoSuchEnv-v0"], "unknown environment id 'robot_envs/NoSuchEnv-v0'"),
        (["train", "--env", "CartPole-v1", "--algo", "noisy_ppo", "--n-workers", "2", "--update", "async"], "async"),
    ],
)
def test_errors_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("noisy-a3c: error:")
    assert message in err
    assert "\n" not in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--env", "CartPole-v1", "--algo", "dqn"], "unknown algorithm 'dqn'; accepted: noisy_a3c, noisy_ppo"),
        (["eval", "x.zip", "--env", "CartPole-v1", "--algo", "dqn"], "unknown algorithm 'dqn'"),
        (["train", "--env", "CartPole-v1", "--preset", "best"], "Unknown preset 'best'; accepted names: a3c, a3c-gae"),
        (["compare", "--candidate", "best"], "Unknown preset 'best'; accepted names: a3c"),
    ],
)
def test_unknown_names_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"noisy-a3c: error: {message}" or (err.startswith("noisy-a3c: error: ") and message in err)
    assert "\n" not in err


def test_eval_of_a_file_that_is_not_a_model(tmp_path, capsys):
    bogus = tmp_path / "model.zip"
    bogus.write_text("not a zip")
    assert main(["eval", str(bogus), "--env", "CartPole-v1"]) == 2
    assert "cannot load a" in capsys.readouterr().err


def test_malformed_conf_file(tmp_path, capsys):
    bad = tmp_path / "bad.yml"
    bad.write_text("CartPole-v1:\n  n_steps: [1, 2\n")
    assert main(["train", "--env", "CartPole-v1", "--conf-file", str(bad)]) == 2
    assert "is not valid YAML" in capsys.readouterr().err


def test_compare_writes_table_and_plot(tmp_path, capsys):
    rc = main(
        [
            "compare",
            "--env",
            "CartPole-v1",
            "--seeds",
            "0",
            "--timesteps",
            "400",
            "--eval-episodes",
            "2",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    printed = capsys.readouterr().out
    assert "| Environment | Task | Standard A3C score | Improved A3C score |" in printed
    assert (tmp_path / "CartPole-v1_reward_vs_steps.png").stat().st_size > 10_000
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert {r["preset"] for r in summary["runs"]} == {"a3c", "improved-indep"}
    table = (tmp_path / "table3.md").read_text()
    assert table.split("\n## How it was run")[0].strip() in printed
    assert "- commit: `" in table and "- command: `" in table


def test_module_entry_point():
    result = subprocess.run([sys.executable, "-m", "sb3_noisy_a3c", "--version"], capture_output=True, text=True)
    assert result.returncode == 0 and "noisy-a3c" in result.stdout


def test_train_ppo_with_averaged_learners(tmp_path, capsys):
    out = tmp_path / "ppo2"
    argv = ["train", "--env", "CartPole-v1", "--algo", "noisy_ppo", "--n-workers", "2", "--timesteps", "512"]
    argv += ["--hyperparams", "n_steps=128", "batch_size=64", "n_epochs=2", "--output", str(out)]
    assert main([*argv, "--eval-episodes", "1", "--no-progress-bar"]) == 0
    assert (tmp_path / "ppo2.zip").exists()
    capsys.readouterr()
