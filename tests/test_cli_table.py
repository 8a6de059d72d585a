"""The command lines of issue 16's table, run through the installed entry point ``noisy-a3c``."""

import os
import subprocess
import sys

import pytest

from sb3_noisy_a3c.cli import MAIN_JOB_HINT
from sb3_noisy_a3c.presets import RECOMMENDED_PRESET
from tests.subprocesses import NOISY_A3C, run_cli


def _run(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return run_cli(*argv, timeout=timeout)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--env", "CartPole-v1", "--timesteps", "-5"], "-n/--n-timesteps must be an integer >= 1, got -5"),
        (["train", "--env", "CartPole-v1", "--n-workers", "0"], "--n-workers must be an integer >= 1, got 0"),
        (["train", "--env", "CartPole-v1", "--n-envs", "-2"], "--n-envs must be an integer >= 1, got -2"),
        (["eval", "model.zip", "--env", "CartPole-v1", "--episodes", "0"], "--episodes must be an integer >= 1, got 0"),
        (["eval", "/etc/passwd", "--env", "CartPole-v1"], "cannot load /etc/passwd: it is not a zip archive; accepted:"),
        # the package's own env id is accepted (found through its entry point) and the missing model is reported
        (["eval", "nowhere.zip", "--env", "robot_envs/CupHandover-v0"], "no saved model at nowhere.zip"),
    ],
)
def test_table_rows_fail_with_one_line(argv, message):
    """The table's rows through the installed entry point (the other values of each row: in-process, test_cli.py)."""
    result = _run(*argv)
    assert result.returncode == 2, result.stderr
    assert result.stderr == f"noisy-a3c: error: {message}" + result.stderr.split(message, 1)[1]
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr and result.stdout == ""


def test_bare_command_names_the_others_first():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([NOISY_A3C], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().rstrip("\n")
        second = proc.stdout.readline()  # the main job has started: compare's own first line
    finally:
        proc.kill()
        proc.wait()
    assert first == MAIN_JOB_HINT
    for name in ("train", "eval", "compare", "zoo", "--help"):
        assert name in first
    assert second.startswith(f"Training {RECOMMENDED_PRESET} and a3c on CartPole-v0")


@pytest.mark.expensive
def test_train_and_eval_the_robot_env(tmp_path):
    out = tmp_path / "robot"
    argv = ["train", "--env", "robot_envs/CupHandover-v0", "-n", "1", "--n-envs", "1", "--output", str(out)]
    result = _run(*argv, "--eval-episodes", "1", "--no-progress-bar", timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"saved {out}.zip" in result.stdout and "evaluation on robot_envs/CupHandover-v0:" in result.stdout
    result = _run("eval", f"{out}.zip", "--env", "robot_envs/CupHandover-v0", "--episodes", "1", timeout=300)
    assert result.returncode == 0 and "over 1 episodes" in result.stdout, result.stderr
