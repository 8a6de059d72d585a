"""benchmarks/cartpole_steps.py: both criteria measured on the same runs, which stop once both are met."""

from __future__ import annotations

import json

import pytest

import benchmarks.cartpole_steps as cs


def test_a_run_measures_both_criteria_and_stops_when_both_are_met(tmp_path, monkeypatch):
    # a threshold a few updates reach, so that both criteria are met well inside the budget
    monkeypatch.setattr(cs, "required_reward_threshold", lambda env_id: 30.0)
    algorithms = {k: v for k, v in cs.ALGORITHMS["CartPole-v1"].items() if "1 learner" in k or k.startswith("SB3 A2C")}
    monkeypatch.setitem(cs.ALGORITHMS, "CartPole-v1", algorithms)
    record = cs.run("CartPole-v1", [3], 60_000, 1024, tmp_path)
    for name, (run,) in record["runs"].items():
        assert run["steps"] is not None and run["greedy_steps"] is not None, name
        # stopped at the later of the two, within one rollout (at most 16 envs x 8 steps here)
        assert max(run["steps"], run["greedy_steps"]) <= run["timesteps"] <= max(run["steps"], run["greedy_steps"]) + 128
        assert record["summary"][name]["training"]["reached"] == 1
        assert record["summary"][name]["greedy"]["reached"] == 1
    text = (tmp_path / "cartpole_v1_steps.md").read_text()
    assert "## Training criterion" in text and "## Greedy criterion" in text
    assert json.loads((tmp_path / "cartpole_v1_steps.json").read_text())["eval_every"] == 1024
    assert (tmp_path / "cartpole_v1_steps.png").stat().st_size > 5_000


def test_without_greedy_evaluation_only_the_training_criterion_is_reported(tmp_path, monkeypatch):
    monkeypatch.setattr(cs, "required_reward_threshold", lambda env_id: 30.0)
    monkeypatch.setitem(cs.ALGORITHMS, "CartPole-v0", {"SB3 A2C (defaults, 8 envs)": cs._a2c_v0})
    record = cs.run("CartPole-v0", [3], 40_000, 0, tmp_path)
    (run,) = record["runs"]["SB3 A2C (defaults, 8 envs)"]
    assert run["steps"] is not None and run["greedy_steps"] is None
    assert list(record["summary"]["SB3 A2C (defaults, 8 envs)"]) == ["training"]
    assert "Greedy criterion" not in (tmp_path / "cartpole_steps.md").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--eval-every", "-1"], "--eval-every must be >= 0"),
        (["--max-steps", "0"], "--max-steps must be >= 1"),
        (["--env", "CartPole-v2"], "invalid choice"),
    ],
)
def test_the_cli_refuses_bad_input(argv, message, capsys):
    with pytest.raises(SystemExit):
        cs.main(argv)
    assert message in capsys.readouterr().err
