import json
import subprocess
import sys
import zipfile

import pytest

from sb3_noisy_a3c.cli import build_parser, main
from sb3_noisy_a3c.presets import RECOMMENDED_PRESET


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
        (["train", "--env", "CartPole-v1", "--hyperparams", "n_steps"], "key:value (or key=value)"),
        (["train", "--env", "CartPole-v1", "--timesteps", "0"], "-n/--n-timesteps must be an integer >= 1, got 0"),
        (["train", "--env", "CartPole-v1", "--n-envs", "0"], "--n-envs must be an integer >= 1, got 0"),
        (["eval", "model.zip", "--env", "CartPole-v1", "--episodes", "-1"], "--episodes must be an integer >= 1, got -1"),
        (["train", "--env", "CartPole-v1", "-params", "n_envs:0"], "n_envs (of -params or the YAML block) must be"),
        (["train", "--env", "CartPole-v1", "--eval-freq", "0"], "--eval-freq must be an integer >= 1, or -1 for off"),
        (["train", "--env", "CartPole-v1", "--save-freq", "-3"], "--save-freq must be an integer >= 1, or -1 for off"),
        (["train", "--env", "CartPole-v1", "--num-threads", "0"], "--num-threads must be an integer >= 1, or -1"),
        (["train", "--env", "CartPole-v1", "--log-interval", "0"], "--log-interval must be an integer >= 1, or -1"),
        (["train", "--env", "CartPole-v1", "--eval-episodes", "-1"], "--eval-episodes must be an integer >= 0"),
        (["train", "--env", "CartPole-v1", "--seed", "-1"], "--seed must be an integer >= 0, got -1"),
        (["train", "--env", "CartPole-v1", "--device", "gpu"], "--device must be auto or a torch device"),
        (["train", "--env", "CartPole-v1", "--gym-packages", "no_such_module"], "cannot import 'no_such_module'"),
        (["train", "--env", "CartPole-v1", "--env-kwargs", "max_episode_steps"], "--env-kwargs takes key:value"),
        (["train", "--env", "CartPole-v1", "-i", "nowhere.zip"], "no saved model at nowhere.zip (-i)"),
        (["compare", "--threads", "0"], "--threads must be an integer >= 1, got 0"),
        (["compare", "--timesteps", "0"], "-n/--timesteps must be an integer >= 1, got 0"),
        (["compare", "--seeds", "1", "-2"], "--seeds must be an integer >= 0, got -2"),
        (["eval", "x.zip", "--env", "CartPole-v1", "--seed", "-4"], "--seed must be an integer >= 0, got -4"),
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
        (["train", "--env", "CartPole-v1", "--algo", "dqn"], "invalid choice: 'dqn'; accepted values: noisy_a3c, noisy_ppo"),
        (["eval", "x.zip", "--env", "CartPole-v1", "--algo", "dqn"], "invalid choice: 'dqn'"),
        (["train", "--env", "CartPole-v1", "--preset", "best"], "invalid choice: 'best'; accepted values: a3c, a3c-gae"),
        (["compare", "--candidate", "best"], "invalid choice: 'best'; accepted values: a3c"),
        (["train", "--env", "CartPole-v1", "--vec-env", "ray"], "invalid choice: 'ray'; accepted values: dummy, subproc"),
        (["train", "--env", "CartPole-v1", "--update", "sync"], "invalid choice: 'sync'; accepted values: averaged, async"),
        (["train", "--env", "CartPole-v1", "-n", "many"], "argument -n/--n-timesteps/--timesteps: invalid int value"),
        (["zoo", "tune"], "invalid choice: 'tune'; accepted values: train, enjoy, optimize, record-video"),
    ],
)
def test_unknown_names_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"noisy-a3c {argv[0]}: error: ") and message in err and err.endswith("--help)")
    assert "\n" not in err


def test_every_option_has_help():
    parser = build_parser()
    for name, sub in parser._subparsers._group_actions[0].choices.items():  # type: ignore[union-attr]
        for action in sub._actions:
            assert action.help, f"noisy-a3c {name} {action.option_strings or action.dest} has no help"


def test_rl_zoo_spellings_and_old_aliases(tmp_path, capsys):
    """-n, -f, -params, --env-kwargs, --eval-freq, --save-freq, -i: rl-zoo's names; --timesteps, --hyperparams kept."""
    argv = ["train", "--env", "CartPole-v1", "-n", "200", "-f", str(tmp_path), "-params", "n_envs:2", "n_steps:4"]
    argv += ["--hyperparams", "policy_kwargs=dict(net_arch=[8])", "--eval-freq", "100", "--save-freq", "100"]
    argv += ["--eval-episodes", "1", "--no-progress-bar", "--num-threads", "1", "--log-interval", "5", "--device", "cpu"]
    assert main(argv) == 0
    saved = tmp_path / "noisy_a3c" / "CartPole-v1_0.zip"
    assert f"saved {saved}" in capsys.readouterr().out
    assert (tmp_path / "noisy_a3c" / "CartPole-v1_0_eval" / "evaluations.npz").exists()
    assert (tmp_path / "noisy_a3c" / "CartPole-v1_0_checkpoints" / "rl_model_200_steps.zip").exists()
    from sb3_noisy_a3c import NoisyA3C

    first = NoisyA3C.load(saved)
    assert first.n_envs == 2 and first.n_steps == 4 and first.policy_kwargs["net_arch"] == [8]
    out = tmp_path / "continued"
    argv = ["train", "--env", "CartPole-v1", "-i", str(saved), "--timesteps", "40", "--output", str(out)]
    assert main([*argv, "--eval-episodes", "1", "--no-progress-bar"]) == 0
    assert NoisyA3C.load(out).num_timesteps > first.num_timesteps  # continued, not restarted
    # --env-kwargs reach gym.make: episodes cut at 5 steps score at most 5
    assert (
        main(["eval", str(out) + ".zip", "--env", "CartPole-v1", "--episodes", "2", "--env-kwargs", "max_episode_steps:5"])
        == 0
    )
    assert "evaluation on CartPole-v1: 5.00 ± 0.00" in capsys.readouterr().out
    assert main([*argv, "-params", "n_steps:8"]) == 2
    assert "-i/--trained-agent continues the saved model" in capsys.readouterr().err


def test_eval_refuses_a_model_of_another_env(tmp_path, capsys):
    out = tmp_path / "m"
    argv = ["train", "--env", "CartPole-v1", "-n", "8", "--output", str(out), "-params", "n_envs:1", "n_steps:4"]
    assert main([*argv, "--eval-episodes", "1", "--no-progress-bar"]) == 0
    assert main(["eval", str(out) + ".zip", "--env", "Acrobot-v1"]) == 2
    err = capsys.readouterr().err
    assert "was trained on observations" in err and "pass the env the model was trained on" in err


def test_eval_of_a_file_that_is_not_a_model(tmp_path, capsys):
    bogus = tmp_path / "model.zip"
    bogus.write_text("not a zip")
    assert main(["eval", str(bogus), "--env", "CartPole-v1"]) == 2
    assert "it is not a zip archive; accepted: a model saved by noisy-a3c train" in capsys.readouterr().err
    archive = tmp_path / "other.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("hello.txt", "not a model")
    assert main(["eval", str(archive), "--env", "CartPole-v1"]) == 2
    assert "not a Stable-Baselines3 save" in capsys.readouterr().err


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
    assert {r["preset"] for r in summary["runs"]} == {"a3c", RECOMMENDED_PRESET}
    table = (tmp_path / "table3.md").read_text()
    assert table.split("\n## How it was run")[0].strip() in printed
    assert "- commit: `" in table and "- command: `" in table


def test_compare_spreads_its_runs_over_processes_with_the_same_results(tmp_path, capsys):
    from sb3_noisy_a3c.experiments import compare

    common = dict(env_id="CartPole-v1", seeds=[0, 1], timesteps=400, n_eval_episodes=2, log=lambda line: None)
    serial, _, _, _ = compare(**common, out_dir=tmp_path / "serial", jobs=1)
    pooled, _, _, _ = compare(**common, out_dir=tmp_path / "pooled", jobs=2)
    assert [(r.preset, r.seed) for r in pooled] == [(r.preset, r.seed) for r in serial]  # the tasks' order
    for a, b in zip(serial, pooled, strict=True):  # each run's seed fixes it, whatever process trains it
        untimed = [(e[0], *e[2:]) for e in a.episodes]  # (env steps, return, length): the wall-clock differs
        assert a.eval_mean == b.eval_mean and untimed == [(e[0], *e[2:]) for e in b.episodes]
    with pytest.raises(ValueError, match="jobs and threads must be at least 1"):
        compare(**common, out_dir=tmp_path / "bad", jobs=0)
    assert main(["compare", "--env", "CartPole-v1", "--jobs", "-1"]) == 2
    assert "--jobs must be an integer >= 0, got -1" in capsys.readouterr().err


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


def test_a_normalised_block_trains_saves_and_evaluates_with_its_statistics(tmp_path, capsys):
    out = tmp_path / "model"
    argv = ["train", "--env", "Pendulum-v1", "--timesteps", "200", "--output", str(out), "--eval-episodes", "1"]
    assert main([*argv, "--no-progress-bar", "--hyperparams", "normalize=True", "n_steps=4"]) == 0
    printed = capsys.readouterr().out
    stats = tmp_path / "model_vecnormalize.pkl"
    assert f"saved {stats}" in printed and stats.exists()
    assert main(["eval", str(out) + ".zip", "--env", "Pendulum-v1", "--episodes", "1"]) == 0
    assert f"observations normalised with {stats}" in capsys.readouterr().out
    # continuing the model (-i) takes its statistics along
    assert main([*argv[:-4], "--output", str(tmp_path / "more"), "-i", str(out) + ".zip", "--no-progress-bar"]) == 0
    assert (tmp_path / "more_vecnormalize.pkl").exists()
    assert main([*argv, "--hyperparams", "normalize=3"]) == 2
    assert "normalize must be true, false or a dict of VecNormalize arguments, got 3" in capsys.readouterr().err
