"""The evaluation per operator behaviour and condition: cells on common seeds, resuming, the CLI's refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.handover_eval import SCRIPTED, main, report, summarise
from robot_envs.gym_env import CupHandoverEnvConfig
from robot_envs.settings import episode_for


def _row(controller: str, behaviour: str, condition: str, seed: int, outcome: str = "success", grasp: float = 10.0) -> dict:
    return {
        "controller": controller,
        "behaviour": behaviour,
        "condition": condition,
        "seed": seed,
        "outcome": outcome,
        "reason": "",
        "t": grasp + 3.0,
        "time_to_grasp": grasp if outcome == "success" else None,
        "peak_force": 15.0,
        "hand_contact": False,
        "pull_t": None,
        "hand_back_t": None,
        "open_delay": None,
        "holder": "gripper" if outcome == "success" else "operator",
        "wall_s": 5.0,
        "ticks": 100,
        "run": 0,
    }


def test_cells_compare_controllers_on_the_seeds_all_of_them_ran():
    rows = [_row(SCRIPTED, "on_cue", "right", s) for s in range(1000, 1004)]
    rows += [_row("runs/ppo", "on_cue", "right", s, grasp=6.0) for s in range(1000, 1003)]  # one seed short
    rows += [_row("runs/ppo", "on_cue", "right", 1001, outcome="timeout")]  # rerun: the later row counts
    cells = summarise(rows)
    assert [c["controller"] for c in cells] == [SCRIPTED, "runs/ppo"]  # the scripted controller first
    for c in cells:
        assert c["seeds"] == [1000, 1002] and c["metrics"]["episodes"] == 3
    agent = cells[1]["metrics"]
    assert agent["success_rate"] == pytest.approx(2 / 3)
    assert cells[1]["time_to_grasp"] == [6.0, 6.0]


def test_report_writes_the_table_the_figure_and_the_agents_verdict(tmp_path):
    rows = [_row(SCRIPTED, "on_cue", "right", s, grasp=10.0) for s in range(1000, 1003)]
    rows += [_row("runs/ppo", "on_cue", "right", s, grasp=7.0) for s in range(1000, 1003)]
    rows += [_row(SCRIPTED, "never", "red-cup", 1000, outcome="timeout")]
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"torn": ')
    (tmp_path / "runs.json").write_text(json.dumps([{"commit": "abc", "command": "python -m x", "date": "now"}]))
    result = report(tmp_path, "v1")
    assert len(result["cells"]) == 3
    text = (tmp_path / "evaluation.md").read_text()
    assert "| right | on_cue | scripted | 1000-1002 (3) | 100% |" in text
    assert "| red-cup | never | scripted | 1000-1000 (1) | 0% |" in text
    assert "0.70x the scripted servo's (3 episodes): target met" in text  # 7 s against 10 s, all successes
    assert (tmp_path / "evaluation.png").stat().st_size > 10_000
    # an agent that never grasps
    rows += [_row("runs/a3c", "on_cue", "right", s, outcome="timeout") for s in range(1000, 1003)]
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    report(tmp_path, "v1")
    assert "success 0%, no grasp (3 episodes): target not met" in (tmp_path / "evaluation.md").read_text()


def test_conditions_change_the_scene_and_keep_the_tasks_episode():
    red = episode_for("v1", "red-cup")
    assert red.scene.cup.rgba != episode_for("v1", "right").scene.cup.rgba
    assert red.perceive_every == 2 and red.end_at == "handover"
    left = episode_for("v0", "left")
    assert left.scene.camera.position[1] > 0  # the robot's other side
    assert left.perceive_every == CupHandoverEnvConfig().episode.perceive_every
    # v0 keeps the dynamics and frames its published agents were trained on
    assert left.scene.control_every == 1 and not left.window_while_hidden


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--conditions", "purple-cup"], "unknown condition 'purple-cup'; accepted: right, left"),
        (["run", "--behaviours", "juggles"], "juggles"),
        (["run", "--controllers", "no/such/run"], "nor a training run's folder with a model.zip"),
        (["run", "--episodes", "0"], "--episodes must be an integer >= 1"),
    ],
)
def test_the_cli_refuses_bad_input_with_what_is_accepted(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        main([*argv, "--out", str(tmp_path)])
    assert info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "runs.json").exists()  # nothing started


def test_report_without_episodes_says_what_to_run(capsys, tmp_path):
    with pytest.raises(SystemExit):
        main(["report", "--out", str(tmp_path)])
    assert "handover_eval run" in capsys.readouterr().err


def test_a_run_appends_episodes_and_a_second_run_resumes(tmp_path):
    pytest.importorskip("robosuite")
    argv = ["run", "--episodes", "1", "--behaviours", "on_cue", "--out", str(tmp_path)]
    main(argv)
    rows = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert [(r["controller"], r["behaviour"], r["condition"], r["seed"]) for r in rows] == [
        (SCRIPTED, "on_cue", "right", 1000)
    ]
    assert rows[0]["outcome"] == "success" and rows[0]["run"] == 0
    main(argv)  # nothing left to run: the episode is not run again
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 1
    assert len(json.loads((tmp_path / "runs.json").read_text())) == 2
    assert "| right | on_cue | scripted | 1000-1000 (1) | 100% |" in (tmp_path / "evaluation.md").read_text()


def test_rerun_runs_the_cells_again_and_keeps_their_earlier_episodes(tmp_path, monkeypatch):
    import benchmarks.handover_eval as he

    calls: list[tuple] = []

    class FakeRunner:
        def __init__(self, task: str) -> None:
            self.task = task

        def __call__(self, controller: str, condition: str, seed: int, behaviour: str) -> dict:
            calls.append((behaviour, seed))
            return _row(controller, behaviour, condition, seed, grasp=10.0 + len(calls))

        def close(self) -> None:
            pass

    monkeypatch.setattr(he, "Runner", FakeRunner)
    he.run("v1", [SCRIPTED], ["on_cue", "pull_back"], ["right"], 2, tmp_path)
    assert len(calls) == 4
    he.run("v1", [SCRIPTED], ["pull_back"], ["right"], 2, tmp_path)  # resumes: nothing to run
    assert len(calls) == 4
    he.run("v1", [SCRIPTED], ["pull_back"], ["right"], 2, tmp_path, rerun=True)
    assert calls[4:] == [("pull_back", 1000), ("pull_back", 1001)]
    rows = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert sorted((r["behaviour"], r["seed"], r["run"]) for r in rows) == [
        ("on_cue", 1000, 0),
        ("on_cue", 1001, 0),
        ("pull_back", 1000, 2),
        ("pull_back", 1001, 2),
    ]
    old = [json.loads(line) for line in (tmp_path / "episodes.superseded.jsonl").read_text().splitlines()]
    assert sorted((r["behaviour"], r["seed"], r["run"]) for r in old) == [("pull_back", 1000, 0), ("pull_back", 1001, 0)]


def test_a_sampled_agent_is_seeded_and_draws_its_noise_as_a_rollout_does(monkeypatch):
    import benchmarks.handover_eval as he

    assert he.agent_folder("runs/a+sampled") == (Path("runs/a"), True)
    assert he.agent_folder("runs/a") == (Path("runs/a"), False)
    with pytest.raises(ValueError, match=r"\+sampled"):
        he.check_controller("no/such/run+sampled")
    monkeypatch.setattr(he, "episode_row", lambda episode, seed, behaviour, wall: {"seed": seed})

    class Env:
        def reset(self, seed: int, options: dict) -> tuple:
            self.episode, self.steps = object(), 0
            return 0, {}

        def step(self, action: int) -> tuple:
            self.steps += 1
            return 0, 0.0, self.steps == 5, False, {}

    class Policy:
        def __init__(self) -> None:
            self.draws: list[int] = []

        def sample_noise(self) -> None:
            self.draws.append(model.calls)

    class Model:
        n_steps = 2

        def __init__(self) -> None:
            self.policy, self.seeds, self.modes, self.calls = Policy(), [], [], 0

        def set_random_seed(self, seed: int) -> None:
            self.seeds.append(seed)

        def predict(self, obs: int, deterministic: bool) -> tuple:
            self.modes.append(deterministic)
            self.calls += 1
            return 0, None

    model = Model()
    he.run_episode(Env(), model, 1007, "on_cue", sampled=True)
    assert model.seeds == [1007] and model.modes == [False] * 5
    assert model.policy.draws == [0, 2, 4]  # at the start and every n_steps, before the step's action
    model = Model()
    he.run_episode(Env(), model, 1007, "on_cue")
    assert model.seeds == [] and model.modes == [True] * 5 and model.policy.draws == []


def test_the_proportional_reference_runs_at_the_observed_grasp_point_and_only_on_v1(capsys):
    import numpy as np

    import benchmarks.handover_eval as he
    from robot_envs.gym_env import VELOCITY_OBS_DIM, VELOCITY_OBS_LAYOUT, CupHandoverVelocityEnvConfig

    cfg = CupHandoverVelocityEnvConfig()
    policy = he.ProportionalPolicy(cfg, full_speed_at=0.02)
    obs = np.zeros(VELOCITY_OBS_DIM, dtype=np.float32)
    obs[slice(*VELOCITY_OBS_LAYOUT["error"])] = np.array([0.01, -0.05, 0.3]) / cfg.error_scale  # metres -> obs
    action, _ = policy.predict(obs)
    np.testing.assert_allclose(action, np.zeros(3))  # no cup perceived: no move
    obs[VELOCITY_OBS_LAYOUT["found"][0]] = 1.0
    action, _ = policy.predict(obs)
    np.testing.assert_allclose(action, [0.5, -1.0, 1.0], atol=1e-6)  # error / 2 cm, clipped to the action's bounds
    assert action.dtype == np.float32
    he.check_controller(he.PROPORTIONAL, "v1")
    he.check_controller(he.PROPORTIONAL, "v2")
    with pytest.raises(ValueError, match="runs on task v1 and v2, not 'v0'"):
        he.check_controller(he.PROPORTIONAL, "v0")
    with pytest.raises(ValueError, match="runs on task v2, not 'v1'"):
        he.check_controller(he.FEED_FORWARD, "v1")
    with pytest.raises(SystemExit):
        main(["run", "--env", "v0", "--controllers", "proportional", "--episodes", "1"])
    assert "runs on task v1 and v2" in capsys.readouterr().err
    assert he.controller_name(he.PROPORTIONAL) == "proportional"


def test_a_report_made_in_another_directory_names_the_agents_as_their_run_did(tmp_path, monkeypatch):
    import benchmarks.handover_eval as he

    class FakeRunner:
        def __init__(self, task: str) -> None:
            pass

        def __call__(self, controller: str, condition: str, seed: int, behaviour: str) -> dict:
            return _row(controller, behaviour, condition, seed, grasp=7.0 if controller != SCRIPTED else 10.0)

        def close(self) -> None:
            pass

    monkeypatch.setattr(he, "Runner", FakeRunner)
    work, elsewhere, out = tmp_path / "work", tmp_path / "elsewhere", tmp_path / "out"
    agent = work / "runs" / "ppo_s2"
    agent.mkdir(parents=True)
    elsewhere.mkdir()
    (agent / "model.zip").write_bytes(b"")
    (agent / "training.json").write_text(json.dumps({"algo": "noisy_ppo", "seed": 2}))
    monkeypatch.chdir(work)
    he.run("v1", [SCRIPTED, "runs/ppo_s2"], ["on_cue"], ["right"], 2, out)
    assert "| NoisyPPO ppo_s2 (seed 2) |" in (out / "evaluation.md").read_text()
    monkeypatch.chdir(elsewhere)  # the relative run folder does not resolve here
    assert he.controller_name("runs/ppo_s2") == "ppo_s2"  # no guess at the algorithm
    report(out, "v1")
    text = (out / "evaluation.md").read_text()
    assert "| NoisyPPO ppo_s2 (seed 2) |" in text and "- NoisyPPO ppo_s2 (seed 2): success 100%" in text
    assert "- labels:" not in text  # not repeated in the provenance
