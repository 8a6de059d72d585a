"""The handover benchmark's metrics, report and learning curve on synthetic episodes (no simulator)."""

from __future__ import annotations

import csv

import pytest

from benchmarks.handover_rl import plot_training, write_report
from robot_envs.metrics import PEAK_LIMIT_N, behaviour_metrics, handover_metrics, target_met
from sb3_noisy_a3c.common.provenance import provenance


def _row(seed: int, outcome: str, t: float, grasp: float | None, force: float) -> dict:
    return {"seed": seed, "outcome": outcome, "t": t, "time_to_grasp": grasp, "peak_force": force, "wall_s": 2.0, "ticks": 40}


def test_metrics_follow_handover_sims_definitions():
    rows = [
        _row(0, "success", 20.0, 17.0, 15.0),
        _row(1, "success", 30.0, 27.0, 19.0),
        _row(2, "timeout", 38.0, None, 0.5),
        _row(3, "hand_contact", 12.0, None, 4.0),
    ]
    m = handover_metrics(rows)
    assert m["success_rate"] == 0.5
    assert m["mean_accumulated_time_s"] == pytest.approx(25.0)  # successful episodes only
    assert m["failure_timeout"] == 0.25 and m["failure_hand_contact"] == 0.25 and m["failure_drop"] == 0.0
    assert m["time_to_grasp_mean_s"] == pytest.approx(22.0)
    assert m["peak_force_max_n"] == 19.0
    assert m["control_ticks_per_s"] == pytest.approx(20.0)


def _behaviour_row(seed: int, outcome: str, holder: str, pull: float | None = None, opened: float | None = None) -> dict:
    delay = None if pull is None or opened is None else opened - pull
    row = {**_row(seed, outcome, 20.0, 10.0, 15.0), "behaviour": "x", "reason": "", "hand_contact": False}
    return {**row, "pull_t": pull, "hand_back_t": opened, "open_delay": delay, "holder": holder}


def test_behaviour_metrics_and_targets():
    never = [_behaviour_row(s, "timeout", "both" if s % 2 else "operator") for s in range(4)]
    m = behaviour_metrics(never)
    assert m["holder_at_end"] == {"operator": 2, "both": 2} and m["pulls"] == 0 and m["open_delay_max_s"] is None
    assert target_met("never", m) and not target_met("on_cue", m)
    pulled = [
        _behaviour_row(0, "timeout", "operator", pull=5.0, opened=5.4),
        _behaviour_row(1, "timeout", "operator", pull=3.0),
    ]
    m = behaviour_metrics(pulled)
    assert m["pulls"] == 2 and m["opened_after_pull"] == 1 and m["open_delay_max_s"] == pytest.approx(0.4)
    assert not target_met("pull_back", m)  # one pull never opened
    assert target_met("pull_back", behaviour_metrics(pulled[:1]))
    strong = behaviour_metrics([{**_behaviour_row(0, "success", "gripper"), "peak_force": PEAK_LIMIT_N + 1}])
    assert strong["success_rate"] == 1.0 and not target_met("on_cue", strong)
    with pytest.raises(ValueError, match="no target"):
        target_met("juggles", m)


def test_report_compares_each_agent_with_the_scripted_controller(tmp_path):
    scripted = [_row(s, "success", 20.0, 10.0, 15.0) for s in range(4)]
    agent = [_row(s, "success", 22.0, 11.5, 16.0) for s in range(3)] + [_row(3, "timeout", 38.0, None, 1.0)]
    result = {
        "episodes": 4,
        "seeds": [0, 1, 2, 3],
        "controllers": {"scripted": handover_metrics(scripted), "NoisyA3C seed 0": handover_metrics(agent)},
        "per_episode": {"scripted": scripted, "NoisyA3C seed 0": agent},
        "provenance": provenance(),
    }
    write_report(result, tmp_path)
    text = (tmp_path / "evaluation.md").read_text()
    assert "| NoisyA3C seed 0 | 75% |" in text
    assert "NoisyA3C seed 0: success 75%, time to grasp 1.15 x the scripted one" in text
    assert (tmp_path / "evaluation.json").exists()


def test_learning_curve_is_written(tmp_path):
    path = tmp_path / "training.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["timesteps", "wall_s", "return", "length", "success"])
        writer.writeheader()
        for i in range(30):
            writer.writerow({"timesteps": 700 * i, "wall_s": i, "return": i - 5, "length": 700, "success": float(i > 10)})
    plot_training({"seed 0": path, "seed 1": path}, tmp_path / "training.png")
    assert (tmp_path / "training.png").stat().st_size > 10_000
    empty = tmp_path / "empty.csv"
    empty.write_text("timesteps,wall_s,return,length,success\n")
    with pytest.raises(ValueError, match="holds no finished episode"):
        plot_training({"seed 0": empty}, tmp_path / "x.png")
