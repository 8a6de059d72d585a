"""Env building (common/envs.py), the report pipeline (report.py) and the SB3 logs the benchmarks write."""

from __future__ import annotations

import ast
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import load_results

from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.common.callbacks import EpisodeRecorder, MonitorWriter, latest_checkpoint
from sb3_noisy_a3c.common.envs import make_env, monitor_t_start, required_reward_threshold, reward_threshold
from sb3_noisy_a3c.report import curve_band, format_steps, steps_counting_budget, steps_to_threshold
from tests.subprocesses import run_python

ROOT = Path(__file__).resolve().parent.parent
#: What common/ must not import: everything built on top of it
ABOVE_COMMON = ("experiments", "cli", "report", "a3c", "ppo", "presets", "policies", "parallel", "zoo")


@pytest.mark.parametrize("module", ["atari", "envs", "callbacks", "hyperparams", "distributions"])
def test_common_imports_nothing_above_it(module):
    tree = ast.parse((ROOT / "sb3_noisy_a3c" / "common" / f"{module}.py").read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    upward = [n for n in names if n.startswith("sb3_noisy_a3c.") and n.split(".")[1] in ABOVE_COMMON]
    assert upward == [], f"common/{module}.py imports {upward}"


def test_cli_and_env_building_do_not_import_the_experiment_harness():
    code = (
        "import sys, sb3_noisy_a3c.cli, sb3_noisy_a3c.common.envs, benchmarks.throughput\n"
        "assert 'sb3_noisy_a3c.experiments' not in sys.modules, 'experiments imported'\n"
        "assert 'sb3_noisy_a3c.report' not in sys.modules, 'report imported'\n"
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr


def test_reward_threshold_comes_from_the_env_spec():
    assert reward_threshold("CartPole-v0") == 195.0 == required_reward_threshold("CartPole-v0")
    assert reward_threshold("CartPole-v1") == 475.0
    pytest.importorskip("ale_py")
    assert reward_threshold("PongNoFrameskip-v4") is None
    with pytest.raises(ValueError, match="registered without a reward_threshold; accepted: an env that has one"):
        required_reward_threshold("PongNoFrameskip-v4")


def test_steps_to_threshold_figures():
    assert steps_to_threshold([300, None, 100, 200]) == (200, 3, 4)
    assert format_steps(*steps_to_threshold([29_360.0, 40_000.0])) == "34,680 (2/2)"
    assert format_steps(*steps_to_threshold([None, None])) == "not reached (0/2)"
    assert steps_counting_budget([100, None, 50], 1000) == {
        "median_steps": 100,
        "min_steps": 50,
        "max_steps": 1000,
        "reached": 2,
        "runs": 3,
    }


def test_curve_band_min_max_and_bootstrap():
    curves = np.array([[0.0, 1.0, np.nan], [2.0, 3.0, 4.0], [4.0, 5.0, np.nan]])
    mean, low, high = curve_band(curves)
    np.testing.assert_array_equal(mean, [2.0, 3.0, 4.0])
    np.testing.assert_array_equal(low, [0.0, 1.0, 4.0])
    np.testing.assert_array_equal(high, [4.0, 5.0, 4.0])
    mean_b, low_b, high_b = curve_band(curves, np.random.default_rng(0))
    np.testing.assert_array_equal(mean_b, mean)
    assert np.all(low_b <= mean) and np.all(mean <= high_b) and low_b[0] < high_b[0]
    one = curve_band(curves[:1], np.random.default_rng(0))
    assert all(np.array_equal(x, curves[0], equal_nan=True) for x in one)


def test_table3_takes_the_threshold_from_the_env(monkeypatch):
    from benchmarks import table3

    rows = [
        {"env_id": "CartPole-v0", "preset": p, "status": "ok", "seed": 100, "eval_mean": 150.0, "steps_to_threshold": 1e4}
        for p in ("a3c", "improved-indep")
    ]
    budget = table3.Budget(("CartPole-v0",), (100,), {"CartPole-v0": 400}, "")
    assert "training episodes of the main learner reached 195 (runs" in table3.table3_markdown(rows, budget)
    monkeypatch.setattr(table3, "reward_threshold", lambda env_id: 150.0)
    assert "reached 150 (runs" in table3.table3_markdown(rows, budget)
    monkeypatch.setattr(table3, "reward_threshold", lambda env_id: None)
    table = table3.table3_markdown(rows, budget)
    assert "10,000 (1/1)" not in table and "reached the reward threshold (runs" in table
    assert "10,000 (1/1)" not in table3.ablation_markdown(rows, budget)


def test_make_env_writes_monitor_csvs_that_load_results_reads_and_appends_on_resume(tmp_path):
    def play(override: bool) -> None:
        env = make_env("CartPole-v1", 2, seed=0, monitor_dir=tmp_path, monitor_kwargs={"override_existing": override})
        env.reset()
        for _ in range(120):
            env.step(np.zeros(2, dtype=np.int64))  # always left: an episode ends within about 10 steps
        env.close()

    play(override=True)
    first = load_results(str(tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0.monitor.csv", "1.monitor.csv"]
    assert len(first) > 10 and set(first.columns) >= {"r", "l", "t"}
    start = monitor_t_start(tmp_path / "0.monitor.csv")
    assert start is not None
    play(override=False)  # a resumed run: rows appended, on the first run's clock
    both = load_results(str(tmp_path))
    assert len(both) == 2 * len(first) and monitor_t_start(tmp_path / "0.monitor.csv") == start
    assert both["t"].iloc[: len(first)].max() <= both["t"].iloc[len(first) :].min()  # the resumed rows come after
    play(override=True)
    assert len(load_results(str(tmp_path))) == len(first)


def test_make_env_refuses_monitor_dir_for_the_atari_vec_env(tmp_path):
    pytest.importorskip("ale_py")
    with pytest.raises(ValueError, match=r"Monitor cannot wrap.*MonitorWriter"):
        make_env("BreakoutNoFrameskip-v4", 2, seed=0, monitor_dir=tmp_path)


def test_monitor_writer_logs_what_the_episode_recorder_sees(tmp_path):
    model = NoisyA3C("NoisyMlpPolicy", make_env("CartPole-v1", 2, seed=0), n_steps=8, seed=0)
    recorder = EpisodeRecorder(stop=False)
    model.learn(600, callback=[recorder, MonitorWriter(tmp_path / "run")])
    df = load_results(str(tmp_path))
    assert (tmp_path / "run.monitor.csv").exists() and len(df) == len(recorder.episodes) > 5
    assert df["env_steps"].tolist() == [e[0] for e in recorder.episodes]
    assert df["r"].tolist() == [e[2] for e in recorder.episodes]
    model.learn(200, callback=MonitorWriter(tmp_path / "run", override_existing=False), reset_num_timesteps=False)
    more = load_results(str(tmp_path))
    assert len(more) > len(df) and more["env_steps"].is_monotonic_increasing


def test_latest_checkpoint(tmp_path):
    assert latest_checkpoint(tmp_path, "model") is None
    for steps in (900, 10_000, 2_000):
        (tmp_path / f"model_{steps}_steps.zip").write_bytes(b"")
    (tmp_path / "model_replay_buffer_20000_steps.pkl").write_bytes(b"")
    (tmp_path / "other_50000_steps.zip").write_bytes(b"")
    assert latest_checkpoint(tmp_path, "model") == tmp_path / "model_10000_steps.zip"


class _OutcomeEnv(gym.Wrapper):
    """CartPole whose info carries the handover env's ``outcome`` (a stand-in for the robot scene)."""

    def __init__(self) -> None:
        super().__init__(gym.make("CartPole-v1"))

    def step(self, action):  # type: ignore[no-untyped-def]
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["outcome"] = "success" if truncated else ("drop" if terminated else "running")
        return obs, reward, terminated, truncated, info


gym.register("OutcomeCartPole-v0", entry_point=f"{__name__}:_OutcomeEnv", max_episode_steps=60)


def test_handover_training_writes_monitor_csvs_and_checkpoints_and_resumes(tmp_path, monkeypatch, capsys):
    handover_rl = pytest.importorskip("benchmarks.handover_rl")
    monkeypatch.setitem(handover_rl.ENVS, "v0", "OutcomeCartPole-v0")  # the scene needs minutes; the logging does not
    first = handover_rl.train(600, 0, tmp_path, vec_env="dummy", log_every=5)
    df = load_results(str(tmp_path))
    assert len(df) == first["episodes"] > 5 and set(df["outcome"]) <= {"success", "drop"}
    assert (tmp_path / "model.zip").exists() and (tmp_path / "training.png").exists()
    assert first["resumed_from"] is None and first["timesteps"] >= 600
    # a checkpoint every 2,500 updates: make one by hand, as a run cut short leaves it
    NoisyA3C.load(tmp_path / "model.zip").save(tmp_path / "checkpoints" / f"model_{first['timesteps']}_steps")
    second = handover_rl.train(1200, 0, tmp_path, vec_env="dummy", resume=True)
    assert second["resumed_from"].endswith(f"model_{first['timesteps']}_steps.zip")
    assert 1200 <= second["timesteps"] < 1200 + 2 * first["timesteps"]
    both = load_results(str(tmp_path))
    assert len(both) == second["episodes"] > first["episodes"]
    steps, returns, success = handover_rl.training_curve(tmp_path)
    assert len(steps) == len(returns) == len(success) == len(both) and np.all(np.diff(steps) > 0)
    assert "continuing from" in capsys.readouterr().out


def test_handover_plot_still_reads_the_older_training_csv(tmp_path):
    handover_rl = pytest.importorskip("benchmarks.handover_rl")
    old = tmp_path / "old"
    old.mkdir()
    rows = "\n".join(f"{100 * i}.0,{i}.0,{i % 3}.0,100.0,{float(i % 2)}" for i in range(1, 30))
    (old / "training.csv").write_text("timesteps,wall_s,return,length,success\n" + rows + "\n")
    steps, returns, success = handover_rl.training_curve(old)
    assert steps[0] == 100.0 and returns[2] == 0.0 and success[1] == 0.0 and len(steps) == 29
    handover_rl.plot_training({"old": old}, tmp_path / "training.png")
    assert (tmp_path / "training.png").stat().st_size > 0


def test_atari_learning_writes_a_monitor_csv_of_true_scores_and_resumes(tmp_path, monkeypatch):
    pytest.importorskip("ale_py")
    from benchmarks import atari_learning

    # few updates of the CNN (its backward pass is what costs here): the logging is the same
    build = atari_learning.build_model
    monkeypatch.setattr(atari_learning, "build_model", lambda *a, **k: build(*a, **k, overrides={"n_steps": 50}))
    out = tmp_path / "breakout"
    argv = ["--env", "BreakoutNoFrameskip-v4", "--n-envs", "2", "--save-every", "200", "--out", str(out)]
    atari_learning.main([*argv, "--timesteps", "800", "--eval-episodes", "2"])
    df = load_results(str(out))
    summary = (out.with_suffix(".json")).read_text()
    assert len(df) >= 1 and f'"games": {len(df)}' in summary
    # the training wall-clock at each game, and the closing evaluation with sampled actions
    assert df["train_s"].is_monotonic_increasing and 0 < df["train_s"].iloc[-1] <= json.loads(summary)["wall_s"]
    assert len(json.loads(summary)["sampled_eval"]["scores"]) == 2
    assert all(float(s).is_integer() and s >= 0 for s in df["r"])  # whole games' unclipped scores
    assert latest_checkpoint(out / "checkpoints", "model") == out / "checkpoints" / "model_800_steps.zip"
    from benchmarks.core import pack

    pack(tmp_path)  # the campaign packed between two segments: the resumed run goes on after the packed games
    assert not (out / "monitor.csv").exists()
    atari_learning.main([*argv, "--timesteps", "1600", "--resume"])
    more = load_results(str(out))
    assert len(more) > len(df) and more["env_steps"].is_monotonic_increasing and more["env_steps"].iloc[-1] <= 1600
    assert more["env_steps"].iloc[: len(df)].tolist() == df["env_steps"].tolist()  # the first segment's games kept
    assert latest_checkpoint(out / "checkpoints", "model") == out / "checkpoints" / "model_1600_steps.zip"
    assert len(list((out / "checkpoints").glob("*.zip"))) == atari_learning.KEEP_CHECKPOINTS
    # a machine that only has the compact copy (git's): the run goes on from it and says so
    from benchmarks.core.checkpoints import compact_checkpoint

    full = out / "checkpoints" / "model_1600_steps.zip"
    compact_checkpoint(full, tmp_path / "compact.zip").replace(full)
    atari_learning.main([*argv, "--timesteps", "2000", "--resume"])
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["steps"] == 2000 and summary["compact_resumes"] == [1600] and summary["segments"] == 3
    assert "Resumed from compact checkpoints at 1,600 steps" in out.with_suffix(".md").read_text()


def test_atari_learning_builds_the_ppo_candidates_with_their_atari_blocks():
    pytest.importorskip("ale_py")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecFrameStack

    from benchmarks import atari_learning
    from sb3_noisy_a3c import NoisyPPO
    from sb3_noisy_a3c.common.atari import AtariVecEnv

    noisy, settings = atari_learning.build_candidate("PongNoFrameskip-v4", "noisy-ppo", 0, n_envs=2)
    peer, peer_settings = atari_learning.build_candidate("PongNoFrameskip-v4", "sb3-ppo", 0, n_envs=2)
    assert type(noisy) is NoisyPPO and type(peer) is PPO and "noisy_ppo.yml `atari` block" in settings
    assert isinstance(noisy.get_env(), AtariVecEnv) and isinstance(peer.get_env().venv, VecFrameStack)  # SB3 transposes
    assert "rl-zoo's ppo.yml `atari` block" in peer_settings and "make_atari_env" in peer_settings
    for model in (noisy, peer):  # rl-zoo's PPO settings for Atari on both
        assert (model.n_steps, model.n_epochs, model.batch_size) == (128, 4, 256)
        assert model.clip_range(1.0) == pytest.approx(0.1) and model.lr_schedule(0.5) == pytest.approx(1.25e-4)
    assert noisy.observation_space.shape == peer.observation_space.shape


def test_atari_ladder_rungs_change_one_thing_each_and_the_twin_drops_only_the_noise():
    pytest.importorskip("ale_py")
    from stable_baselines3.common.policies import ActorCriticCnnPolicy

    from benchmarks import atari_learning
    from sb3_noisy_a3c.policies import NoisyActorCriticPolicy

    first, *rest = atari_learning.ATARI_LADDER
    assert atari_learning.rung_settings(first.name) == ({}, first.change)  # the recommended preset as it is
    seen: set[str] = set()
    for rung in rest:
        kwargs, change = atari_learning.rung_settings(rung.name)
        # one change a rung (an optimiser comes with its learning rate), on top of every change below it
        assert change == rung.change and 1 <= len(rung.overrides) <= 2 and seen <= set(kwargs)
        seen |= set(rung.overrides)
    noisy, settings = atari_learning.build_candidate("PongNoFrameskip-v4", "atari-r1", 0, n_envs=2)
    plain, plain_settings = atari_learning.build_candidate("PongNoFrameskip-v4", "atari-r1-nonoise", 0, n_envs=2)
    assert isinstance(noisy.policy, NoisyActorCriticPolicy) and type(plain.policy) is ActorCriticCnnPolicy
    assert "rollouts of 20 steps" in settings and "no noise" in plain_settings
    for key in ("n_steps", "gae_lambda", "ent_coef", "vf_coef", "normalize_advantage", "advantage", "max_grad_norm"):
        assert getattr(noisy, key) == getattr(plain, key) == getattr(noisy, key), key
    assert noisy.n_steps == 20 and type(noisy.policy.optimizer) is type(plain.policy.optimizer)
    with pytest.raises(SystemExit, match="a rung of the Atari ladder"):
        atari_learning.check_candidate("atari-r99")


def test_atari_learning_stops_at_a_score_and_notes_where(monkeypatch):
    from benchmarks.atari_learning import _StopAt

    stopper = _StopAt(18.0, [17.0] * 99, clock=lambda: 12.5)
    stopper.num_timesteps = 4000  # type: ignore[misc]
    stopper.locals = {"infos": [{"episode": {"r": 17.0}}]}
    assert stopper._on_step() and stopper.reached is None  # 100 games, mean 17
    stopper.locals = {"infos": [{"episode": {"r": 21.0}}] * 30 + [{}]}
    assert stopper._on_step() is False  # mean of the last 100: 18.2
    assert stopper.reached == {"score": 18.0, "mean": pytest.approx(18.2), "steps": 4000, "wall_s": 12.5}
    watcher = _StopAt(None, [], clock=lambda: 0.0)
    watcher.locals = {"infos": [{"episode": {"r": 21.0}}] * 100}
    assert watcher._on_step() and watcher.reached is None  # no score: never stops


def test_a_resumed_monitor_csv_drops_the_games_after_its_checkpoint(tmp_path):
    from sb3_noisy_a3c.common.callbacks import truncate_monitor

    path = tmp_path / "monitor.csv"
    path.write_text('#{"t_start": 1.0}\nr,l,t,env_steps\n1.0,10,0.5,100\n2.0,10,0.6,200\n3.0,10,0.7,201\n')
    assert truncate_monitor(path, 200) == 1
    df = load_results(str(tmp_path))
    assert list(df["env_steps"]) == [100, 200] and list(df["r"]) == [1.0, 2.0]


def test_atari_learning_trains_the_sb3_peer_on_sb3s_pipeline_and_reports_over_seeds(tmp_path, capsys):
    pytest.importorskip("ale_py")
    from benchmarks import atari_learning

    argv = ["--envs", "BreakoutNoFrameskip-v4", "--candidates", "sb3-a2c", "--timesteps", "800", "--save-every", "400"]
    argv += ["--n-envs", "2", "--eval-episodes", "1"]  # a few whole games in 800 steps
    atari_learning.campaign([*argv, "--seeds", "0", "--root", str(tmp_path)])
    run = atari_learning.run_path("BreakoutNoFrameskip-v4", "sb3-a2c", 0, tmp_path)
    summary = json.loads(run.with_suffix(".json").read_text())
    assert summary["steps"] >= 800 and "make_atari_env" in summary["settings"] and summary["games"] >= 1
    df = load_results(str(run))
    assert all(float(s).is_integer() and s >= 0 for s in df["r"])  # Monitor under the AtariWrapper: true scores
    assert atari_learning.finished(run, 800)
    atari_learning.campaign([*argv, "--seeds", "0", "--root", str(tmp_path)])  # nothing left to run
    assert load_results(str(run)).equals(df)
    table = (tmp_path / "atari_learning.md").read_text()
    assert "| breakout | sb3-a2c | 0 (" in table and (tmp_path / "atari_learning.png").stat().st_size > 0
    with pytest.raises(
        SystemExit, match="unknown candidate 'nope'; accepted: sb3-a2c, sb3-ppo, noisy-ppo, a rung of the Atari ladder"
    ):
        atari_learning.main(["run", "--candidate", "nope"])
    with pytest.raises(SystemExit, match="not an ALE game"):
        atari_learning.main(["run", "--env", "CartPole-v1"])


def test_throughputs_ceiling_times_each_part_of_an_update_cycle_and_the_report_names_the_fraction_reached():
    pytest.importorskip("ale_py")
    from benchmarks import throughput

    ceiling = throughput.measure_ceiling("PongNoFrameskip-v4", n_envs=2, n_steps=2, seed=0, repeats=1)
    parts = ("rollout_forwards_ms", "rollout_forwards_overlapped_ms", "update_ms", "emulators_ms")
    assert all(ceiling[k] > 0 for k in parts) and ceiling["agent_steps_per_cycle"] == 4
    rounds = [
        {"candidate": "sb3-a2c", "steps_per_s": s, "share_env": 0.4, "share_inference": 0.2, "share_update": 0.4}
        for s in (100.0, 120.0, 110.0)
    ] + [
        {"candidate": "noisy-a3c", "steps_per_s": s, "share_env": 0.1, "share_inference": 0.5, "share_update": 0.4}
        for s in (200.0, 150.0, 160.0)
    ]
    fake = {**ceiling, "rollout_forwards_ms": 10.0, "rollout_forwards_overlapped_ms": 15.0, "update_ms": 10.0}
    fake["emulators_ms"] = 20.0
    summary = throughput.summarise([{**r, "peak_rss_mib": 400.0} for r in rounds] + [fake])
    assert summary["noisy-a3c"]["steps_per_s"] == 160.0 and summary["noisy-a3c"]["range"] == [150.0, 200.0]
    assert summary["ceiling"]["bounds"]["network"] == pytest.approx(1000 * 4 / 20)  # 200 steps/s
    assert summary["ceiling"]["bounds"]["network_and_emulators"] == pytest.approx(1000 * 4 / 40)
    table = throughput.format_table(summary, "PongNoFrameskip-v4", 2, 2, 3)
    assert "| noisy-a3c | 160 [150, 200] | 1.45 |" in table and "| 20.0 | 200 | 80% |" in table


def test_throughputs_arithmetic_limit_counts_the_policys_flops_for_both_update_styles():
    pytest.importorskip("ale_py")
    from benchmarks import throughput

    a2c = throughput.measure_arithmetic("PongNoFrameskip-v4", "a2c", n_envs=2, n_steps=2, seed=0, peak_size=256)
    ppo = throughput.measure_arithmetic("PongNoFrameskip-v4", "ppo", n_envs=2, n_steps=2, seed=0, peak_size=256)
    # NatureCNN: about 18.7 MFLOP forward per frame, about 49.5 forward and backward (no input gradient)
    assert 18e6 < a2c["flops_per_step"]["rollout"] < 19.5e6 and 48e6 < a2c["flops_per_step"]["update"] < 51e6
    assert ppo["flops_per_step"]["update"] == pytest.approx(4 * a2c["flops_per_step"]["update"], rel=0.01)
    assert a2c["peak_gflops"] > 0
    rounds = [
        {"candidate": "sb3-ppo", "steps_per_s": 100.0, "share_env": 0.1, "share_inference": 0.2, "share_update": 0.7},
        {"candidate": "noisy-ppo", "steps_per_s": 150.0, "share_env": 0.1, "share_inference": 0.2, "share_update": 0.7},
    ]
    fake = {**ppo, "peak_gflops": 60.0}
    summary = throughput.summarise([{**r, "peak_rss_mib": 400.0} for r in rounds] + [fake])
    flops = ppo["flops_per_step"]["total"]
    assert summary["noisy-ppo"]["share_of_peak"] == pytest.approx(150.0 * flops / 60e9)
    assert summary["arithmetic"]["limit_steps_per_s"] == pytest.approx(60e9 / flops)
    table = throughput.format_table(summary, "PongNoFrameskip-v4", 8, 128, 1)
    assert "| noisy-ppo | 150 [150, 150] | 1.50 |" in table and "Arithmetic limit: one agent step costs" in table


def test_the_foreach_rmsprop_of_the_atari_ablation_is_sb3s_step_exactly():
    import torch

    from benchmarks import atari_ablation

    result = atari_ablation.measure_optimizer(repeats=2, params=list(torch.nn.Conv2d(4, 8, 3).parameters()))
    assert result["equal_after_3_steps"] is True and result["loop_ms"] > 0 and result["foreach_ms"] > 0


def test_handover_rl_names_its_tasks_and_algorithms_and_refuses_others():
    from benchmarks import handover_rl

    tasks = {"v0": "robot_envs/CupHandover-v0", "v1": "robot_envs/CupHandover-v1", "v2": "robot_envs/CupHandover-v2"}
    assert tasks == handover_rl.ENVS
    assert handover_rl.default_out("v0", "noisy_a3c") == handover_rl.RESULTS  # the runs made before
    assert handover_rl.default_out("v1", "noisy_ppo") == handover_rl.RESULTS / "v1_noisy_ppo"
    assert handover_rl.preset_of("v0", "noisy_a3c") == "improved-indep" and handover_rl.preset_of("v1", "noisy_ppo") is None
    with pytest.raises(ValueError, match="unknown task 'v9'; accepted: v0, v1, v2"):
        handover_rl.make_handover_env("v9")
    with pytest.raises(ValueError, match="unknown algorithm 'ppo'; accepted: noisy_a3c, noisy_ppo"):
        handover_rl.algo_class("ppo")


def test_action_means_say_how_far_past_its_bounds_a_gaussian_policy_acts(tmp_path):
    import torch as th

    from benchmarks import handover_rl

    env = gym.make("Pendulum-v1")  # Box(-2, 2, (1,)): one axis, half-range 2
    model = NoisyA3C("NoisyMlpPolicy", env, seed=0)
    head = model.policy.action_net
    with th.no_grad():
        head.weight_mu.zero_()
        head.bias_mu.fill_(5.0)  # the mean at 5: 2.5 half-ranges from the middle, past the bound
    past = handover_rl.action_means(model, env, [0, 1], max_steps=20)
    assert past == {"steps": 40, "median": [2.5], "max": [2.5], "outside": [1.0]}
    with th.no_grad():
        head.bias_mu.fill_(-1.0)
    inside = handover_rl.action_means(model, env, [0], max_steps=20)
    assert inside["median"] == [0.5] and inside["outside"] == [0.0]
    handover_rl.write_action_means({"past": past, "inside": inside}, tmp_path, "v1", {"commit": "x"})
    assert "| past | 40 | 2.50 | 2.50 | 100% |" in (tmp_path / "action_means.md").read_text()
    with pytest.raises(ValueError, match="need a Box action space with finite bounds, not Discrete"):
        handover_rl.action_means(NoisyA3C("NoisyMlpPolicy", "CartPole-v1"), gym.make("CartPole-v1"), [0])


@pytest.mark.parametrize("algo", ["noisy_a3c", "noisy_ppo"])
def test_handover_training_merges_policy_kwargs_into_the_blocks(tmp_path, monkeypatch, algo):
    from benchmarks import handover_rl
    from sb3_noisy_a3c.common.distributions import ClippedDiagGaussianDistribution

    monkeypatch.setitem(handover_rl.ENVS, "v1", "Pendulum-v1")  # a Box task without a block of its own: the default
    model, _ = handover_rl.build_agent("v1", algo, 0, "dummy", tmp_path, {}, {"clipped_gaussian": True})
    assert isinstance(model.policy.action_dist, ClippedDiagGaussianDistribution)
    if algo == "noisy_a3c":  # the recommended preset's noise still applies to the merged kwargs
        assert model.policy.noise_config.noise_init == "kaiming"
    plain, _ = handover_rl.build_agent("v1", algo, 0, "dummy", tmp_path / "plain", {})
    assert not plain.policy.clipped_gaussian


@pytest.mark.parametrize(
    ("value", "message"), [("clipped_gaussian=True", "cannot parse"), ("[1, 2]", "takes a dict, as the YAML's")]
)
def test_handover_training_refuses_policy_kwargs_that_are_not_a_dict(value, message, monkeypatch, capsys):
    from benchmarks import handover_rl

    monkeypatch.setattr(sys, "argv", ["handover_rl", "train", "--env", "v1", "--policy-kwargs", value])
    with pytest.raises(SystemExit):
        handover_rl.main()
    assert message in capsys.readouterr().err


def test_a_saved_model_takes_its_algorithm_from_its_run_or_refuses_without_one(tmp_path):
    from benchmarks import handover_rl

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "model.zip").write_bytes(b"")
    (run / "checkpoints" / "model_10_steps.zip").write_bytes(b"")
    with pytest.raises(ValueError, match=r"no training.json with the algorithm in .*run: pass --algo"):
        handover_rl.saved_model(run)
    assert handover_rl.saved_model(run, "noisy_ppo") == (run / "model.zip", "noisy_ppo")
    (run / "training.json").write_text(json.dumps({"algo": "noisy_a3c", "seed": 0}))
    assert handover_rl.saved_model(run / "checkpoints" / "model_10_steps.zip") == (
        run / "checkpoints" / "model_10_steps.zip",
        "noisy_a3c",
    )
    with pytest.raises(FileNotFoundError, match=r"no saved model at .*missing\.zip"):
        handover_rl.saved_model(run / "missing.zip")
    with pytest.raises(ValueError, match="unknown algorithm 'a2c'"):
        handover_rl.saved_model(run, "a2c")


@pytest.mark.expensive
@pytest.mark.parametrize("algo", ["noisy_a3c", "noisy_ppo"])
def test_handover_rl_trains_and_evaluates_on_the_velocity_task(tmp_path, algo):
    from benchmarks import handover_rl

    out = tmp_path / algo
    steps = 64 if algo == "noisy_a3c" else 1024  # one update: 4 scenes x 16 steps, or x 256 for PPO
    summary = handover_rl.train(steps, 0, out, vec_env="dummy", env="v1", algo=algo)
    assert summary["algo"] == algo and summary["env_id"] == "robot_envs/CupHandover-v1" and (out / "model.zip").exists()
    rows = handover_rl.run_agent([1000], out / "model.zip", "v1", algo)
    assert rows[0]["seed"] == 1000 and rows[0]["outcome"] in {o.value for o in handover_rl.Outcome}


class _OutcomeCartPole(gym.Wrapper):
    # CartPole with the handover's ``outcome`` info at the end of an episode: "success" after 20 steps or more
    def __init__(self) -> None:
        super().__init__(gym.make("CartPole-v1"))
        self.steps = 0

    def reset(self, **kwargs):
        self.steps = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        if terminated or truncated:
            info["outcome"] = "success" if self.steps >= 20 else "drop"
        return obs, reward, terminated, truncated, info


def test_the_learning_check_counts_a_frozen_and_a_learning_agents_episodes(tmp_path, monkeypatch):
    from benchmarks import handover_rl

    if "tests/OutcomeCartPole-v0" not in gym.registry:
        gym.register("tests/OutcomeCartPole-v0", entry_point=_OutcomeCartPole)
    monkeypatch.setitem(handover_rl.ENVS, "v1", "tests/OutcomeCartPole-v0")  # no block of its own: n_envs 1
    NoisyA3C("NoisyMlpPolicy", _OutcomeCartPole(), seed=0).save(tmp_path / "model.zip")
    rows = handover_rl.learning_check(tmp_path / "model.zip", "noisy_a3c", "v1", [0.0, 0.01], 600, 3, vec_env="dummy")
    frozen, learning = rows["0.0"], rows["0.01"]
    assert frozen["max_parameter_change"] == 0.0 and learning["max_parameter_change"] > 0
    for row in (frozen, learning):
        assert row["episodes"] > 0 and sum(row["outcomes"].values()) == row["episodes"]
        assert row["success"] == row["outcomes"].get("success", 0) / row["episodes"]
    handover_rl.write_learning_check({"m": rows}, tmp_path, 600, 3, {"commit": "x"})
    assert "| m | 0.0 | " in (tmp_path / "learning_check.md").read_text()
    with pytest.raises(ValueError, match="a learning rate must be >= 0, got -1"):
        handover_rl.learning_check(tmp_path / "model.zip", "noisy_a3c", "v1", [-1.0], 10, 0, vec_env="dummy")


def test_handover_training_takes_rl_zoo_hyperparams_and_refuses_what_it_cannot_take(tmp_path, monkeypatch):
    from benchmarks import handover_rl

    parsed = handover_rl.parse_hyperparams(["learning_rate:lin_0.001", "ent_coef:0.01"], "noisy_a3c")
    assert parsed["ent_coef"] == 0.01 and parsed["learning_rate"](0.5) == pytest.approx(0.0005)
    monkeypatch.setitem(handover_rl.ENVS, "v1", "Pendulum-v1")
    model, _ = handover_rl.build_agent("v1", "noisy_ppo", 0, "dummy", tmp_path, {}, None, {"n_epochs": 3})
    assert model.n_epochs == 3
    for items, message in [
        (["learning_rate"], "takes key:value items"),
        (["n_envs:3"], "n_envs cannot be set with --hyperparams"),
        (["seed:3"], "seed cannot be set"),
        (["n_epochs:3"], "noisy_a3c takes no hyperparameter 'n_epochs'; accepted: learning_rate, n_steps"),
        (["gamma:[1"], "the value is not YAML"),
    ]:
        with pytest.raises(ValueError, match=message):
            handover_rl.parse_hyperparams(items, "noisy_a3c")
