"""The benchmark suite: MinAtar's CNN, the YAML blocks of the suite's tasks, the SB3 peers, the suite's statistics."""

import json

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecNormalize

from benchmarks import peers, table3
from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.common.envs import make_env
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
from sb3_noisy_a3c.common.torch_layers import MinAtarCNN
from sb3_noisy_a3c.noisy import NoisyLinear
from sb3_noisy_a3c.presets import LADDERS


def test_minatar_cnn_takes_channels_last_grids():
    space = spaces.Box(0.0, 1.0, (10, 10, 4), dtype=bool)
    net = MinAtarCNN(space)
    x = th.rand(3, 10, 10, 4)
    out = net(x)
    assert out.shape == (3, 128) and net.features_dim == 128
    # the same weights on the channels-first layout give the same features
    first = MinAtarCNN(spaces.Box(0.0, 1.0, (4, 10, 10)), channels_last=False)
    first.load_state_dict(net.state_dict())
    assert th.allclose(first(x.permute(0, 3, 1, 2)), out, atol=1e-6)


@pytest.mark.parametrize(
    ("space", "message"),
    [
        (spaces.Box(0.0, 1.0, (100,)), "needs a 3-D Box observation space"),
        (spaces.Discrete(3), "needs a 3-D Box observation space"),
        (spaces.Box(0.0, 1.0, (2, 2, 4)), "needs a grid of at least 3x3"),
    ],
)
def test_minatar_cnn_refuses_other_spaces(space, message):
    with pytest.raises(ValueError, match=message):
        MinAtarCNN(space)


def test_minatar_blocks_build_a_noisy_cnn_policy():
    run, kwargs = split_hyperparams(load_hyperparams("MinAtar/Breakout-v1"))
    assert run["policy"] == "NoisyCnnPolicy" and kwargs["policy_kwargs"]["features_extractor_class"] is MinAtarCNN
    env = make_env("MinAtar/Breakout-v1", 2, seed=0)
    model = NoisyA3C(run["policy"], env, seed=0, **kwargs)
    assert isinstance(model.policy.features_extractor, MinAtarCNN)
    assert isinstance(model.policy.action_net, NoisyLinear)
    model.learn(40)
    assert model.num_timesteps >= 40
    env.close()
    for game in ("Asterix", "Freeway", "Seaquest", "SpaceInvaders"):
        assert load_hyperparams(f"MinAtar/{game}-v1")["policy_kwargs"]["features_extractor_class"] is MinAtarCNN


def test_suite_blocks_follow_rl_zoos_a2c():
    lunar = load_hyperparams("LunarLander-v3")
    assert (lunar["n_envs"], lunar["gamma"], lunar["n_steps"], lunar["ent_coef"]) == (8, 0.995, 5, 1e-5)
    assert lunar["learning_rate"](1.0) == pytest.approx(8.3e-4)
    assert load_hyperparams("MountainCar-v0")["n_envs"] == 16


def test_peers_read_rl_zoos_blocks():
    a2c = peers.peer_settings("sb3-a2c", "LunarLander-v3")
    assert a2c.n_envs == 8 and a2c.kwargs["gamma"] == 0.995 and "rl-zoo's a2c.yml `LunarLander-v3` block" in a2c.source
    mc = peers.peer_settings("sb3-ppo", "MountainCar-v0")
    assert mc.normalize == {"gamma": 0.99} and "VecNormalize" in mc.source
    minatar = peers.peer_settings("sb3-ppo", "MinAtar/Breakout-v1")
    assert minatar.policy == "CnnPolicy" and minatar.kwargs["policy_kwargs"]["features_extractor_class"] is MinAtarCNN
    assert "`atari` block (rl-zoo has no MinAtar/Breakout-v1 block)" in minatar.source
    none = peers.peer_settings("sb3-ppo", "CartPole-v0")  # rl-zoo has no CartPole-v0 block
    assert none.kwargs == {} and none.n_envs == 16 and "SB3's defaults (rl-zoo has no ppo.yml block)" in none.source
    with pytest.raises(ValueError, match="Unknown peer 'sb3-dqn'; accepted: sb3-a2c, sb3-ppo"):
        peers.peer_settings("sb3-dqn", "CartPole-v1")


def test_normalize_accepts_rl_zoos_forms():
    from sb3_noisy_a3c.common.hyperparams import normalize_kwargs

    assert normalize_kwargs(True) == {"gamma": 0.99}
    assert normalize_kwargs(False) is None and normalize_kwargs(None) is None
    assert normalize_kwargs("{'norm_obs': True, 'norm_reward': False}", 0.9) == {
        "gamma": 0.9,
        "norm_obs": True,
        "norm_reward": False,
    }
    assert normalize_kwargs("dict(norm_obs=False, gamma=0.5)") == {"gamma": 0.5, "norm_obs": False}  # rl-zoo's other form
    with pytest.raises(ValueError, match="true, false or a dict of VecNormalize arguments, got 3"):
        normalize_kwargs(3)
    with pytest.raises(ValueError, match="VecNormalize takes no 'norm_action'; accepted: training, norm_obs"):
        normalize_kwargs({"norm_action": True})
    with pytest.raises(ValueError, match="normalize: cannot parse 'dict\\(norm_obs='"):
        normalize_kwargs("dict(norm_obs=")


def _spy_on_evaluate_policy(monkeypatch, module) -> dict:
    """Record the env that ``module``'s ``evaluate_policy`` is called with (under ``"env"``)."""
    seen = {}
    real = module.evaluate_policy

    def spy(model, env, **kwargs):
        seen["env"] = env
        return real(model, env, **kwargs)

    monkeypatch.setattr(module, "evaluate_policy", spy)
    return seen


def test_a_normalised_peer_is_evaluated_on_the_training_statistics(monkeypatch):
    seen = _spy_on_evaluate_policy(monkeypatch, peers)
    result, settings = peers.run_peer("MountainCar-v0", "sb3-a2c", 0, 400, n_eval_episodes=1)
    assert settings.normalize is not None and result.timesteps >= 400
    env = seen["env"]
    assert isinstance(env, VecNormalize) and not env.training and not env.norm_reward
    assert np.all(env.obs_rms.count > 1)  # the training envs' statistics, not a fresh VecNormalize's


def test_improvement_pairs_name_every_rung_and_the_peers():
    ladder = [table3.RUNG_ALIASES.get(p.name, p.name) for p in LADDERS["independent"]]
    assert ladder[0] == "a3c" and ladder[-1] == "improved-indep"  # the ends are the paper's presets
    pairs = table3.improvement_pairs([*ladder, "sb3-a2c", "sb3-ppo"], best="improved-indep")
    rungs = [(x, y) for x, y, why in pairs if why.startswith("rung")]
    assert rungs == list(zip(ladder[1:], ladder[:-1], strict=True))
    assert ("improved-indep", "sb3-a2c", "best preset over a peer") in pairs
    assert ("improved-indep", "sb3-ppo", "best preset over a peer") in pairs
    assert len({(x, y) for x, y, _ in pairs}) == len(pairs) and all(y != x for x, y, _ in pairs)


def test_the_ladders_end_rungs_run_as_the_papers_presets():
    ran = table3.expand_presets(["ladder", "ladder-a3c", "sb3-a2c"])
    assert ran[0] == "a3c" and "ladder-a3c" not in ran and "ladder-averaged" not in ran
    assert ran.count("a3c") == 1 and {"a3c-gae", "improved-indep", "improved-fact"} <= set(ran)
    assert len(ran) == 10 and ran[-1] == "sb3-a2c"  # 6 rungs of independent noise, 3 more of factorised, a peer


def test_normalisation_sources():
    rows = [{"env_id": "MinAtar/Breakout-v1", "status": "ok", "eval_mean": v} for v in (3.0, 7.5)]
    randoms = {"MinAtar/Breakout-v1": {"score": 0.5}, "CartPole-v1": {"score": 22.0}}
    assert table3.normalisation("CartPole-v0", rows, randoms)[:2] == (0.0, 200.0)
    assert table3.normalisation("CartPole-v1", rows, randoms)[:2] == (22.0, 475.0)
    low, high, how = table3.normalisation("MinAtar/Breakout-v1", rows, randoms)
    assert (low, high) == (0.5, 7.5) and "best final score" in how
    worse = [{"env_id": "MinAtar/Breakout-v1", "status": "ok", "eval_mean": 0.2}]  # no run beats random yet
    assert table3.normalisation("MinAtar/Breakout-v1", worse, randoms)[:2] == (0.5, 1.5)


def test_suite_smoke_writes_the_statistics_and_figures(tmp_path):
    argv = [
        "--budget",
        "medium",
        "--envs",
        "CartPole-v1",
        "MinAtar/Breakout-v1",
        "--presets",
        "a3c",
        "sb3-a2c",
        "--timesteps",
        "400",
        "--seeds",
        "100",
        "--workers",
        "1",
        "--reps",
        "100",
        "--out",
        str(tmp_path),
    ]
    assert table3.main(argv) == 0
    for name in ("table3.md", "aggregate.json", "curves.png", "profiles.png", "sample_efficiency.png", "random_scores.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    record = json.loads((tmp_path / "runs" / "MinAtar" / "Breakout-v1" / "sb3-a2c" / "seed100.json").read_text())
    assert record["status"] == "ok" and record["update"] == "sb3" and "`atari` block" in record["settings"]
    assert record["env_kwargs"] == {"max_episode_steps": table3.MINATAR_MAX_EPISODE_STEPS}
    agg = json.loads((tmp_path / "aggregate.json").read_text())
    assert set(agg["groups"]) == {"all", "classic control", "MinAtar"}
    assert set(agg["groups"]["all"]["presets"]) == {"a3c", "sb3-a2c"}
    assert "a3c,sb3-a2c" in agg["groups"]["all"]["probability_of_improvement"]
    report = (tmp_path / "table3.md").read_text()
    assert "## Collapsed runs" in report and "## How the peers were built" in report
    assert "With one learner, standard A3C is A2C" in report
    randoms = json.loads((tmp_path / "random_scores.json").read_text())
    assert 10 < randoms["CartPole-v1"]["score"] < 40  # a uniform random policy balances ~22 steps
    # every run records the three scores; the medium budget's statistics use the greedy one
    for preset in ("a3c", "sb3-a2c"):
        record = json.loads((tmp_path / "runs" / "CartPole-v1" / preset / "seed100.json").read_text())
        assert all(isinstance(record[k], float) for k in table3.SCORES), record
    assert "## Three scores" in report and "`eval_mean` (the statistics')" in report
    assert agg["score"] == "eval_mean"


def test_the_long_budget_claims_from_held_out_seeds_on_the_training_score():
    long = table3.BUDGETS["long"]
    assert long.score == "train_last100" and set(long.seeds).isdisjoint({*range(16), *range(100, 105)})
    rows = [
        {"env_id": "CartPole-v1", "preset": p, "seed": 200 + k, "status": "ok", "steps_to_threshold": None, **scores}
        for k in range(2)
        for p, scores in (
            ("a3c", {"train_last100": 100.0, "eval_mean": 500.0, "sampled_mean": 90.0}),
            ("improved-indep", {"train_last100": 300.0 + k, "eval_mean": 20.0, "sampled_mean": None}),
        )
    ]
    budget = table3.Budget(("CartPole-v1",), (200, 201), {"CartPole-v1": 1000}, "", score="train_last100")
    table = table3.table3_markdown(rows, budget)
    assert "100.0 ± 0.0 (n=2)" in table and "300.5 ± 0.5 (n=2)" in table  # the training score, not the greedy
    assert "Score (`train_last100`)" in table
    scores = table3.scores_markdown(rows, budget)
    assert "| CartPole-v1 | improved-indep | 300.5 (n=2) | 20.0 (n=2) | missing |" in scores
    normalised = table3.normalised_scores(rows, ("CartPole-v1",), {"CartPole-v1": {"score": 0.0}}, "train_last100")
    np.testing.assert_allclose(normalised["a3c"][:, 0], [100 / 475, 100 / 475])  # random 0 to the 475 threshold


def test_the_training_score_is_the_mean_of_the_last_100_episodes():
    from sb3_noisy_a3c.report import RunResult, last_100_mean

    episodes = [(i, 0.0, float(i), 1) for i in range(150)]
    assert last_100_mean(episodes) == pytest.approx(np.mean(range(50, 150)))
    assert last_100_mean(episodes[:3]) == pytest.approx(1.0) and last_100_mean([]) is None
    run = RunResult("a3c", "CartPole-v1", 0, 150, 1.0, 475.0, None, None, 0.0, 0.0, episodes)
    assert run.train_last100 == pytest.approx(99.5)


def test_a_sampled_evaluation_draws_the_noise_for_every_episode():
    from sb3_noisy_a3c.experiments import evaluate

    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", seed=0, n_steps=8)
    before = [layer.weight_epsilon.clone() for _, layer in model.policy.noisy_layers()]
    greedy = evaluate(model, "CartPole-v1", 4, seed=7)
    sampled = evaluate(model, "CartPole-v1", 4, seed=7, deterministic=False)
    assert sampled == evaluate(model, "CartPole-v1", 4, seed=7, deterministic=False)  # seeded
    assert greedy == evaluate(model, "CartPole-v1", 4, seed=7)
    after = [layer.weight_epsilon for _, layer in model.policy.noisy_layers()]
    assert all(th.equal(a, b) for a, b in zip(before, after, strict=True))  # the training noise is left as it was


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--presets", "sb3-dqn"], "unknown preset 'sb3-dqn'; accepted: ladder, a3c"),
        (["--envs", "Acrobot-v1"], "unknown environment 'Acrobot-v1'; accepted: CartPole-v0, CartPole-v1"),
        (["--workers", "0"], "--workers must be >= 1, got 0"),
        (["--reps", "3"], "--reps must be >= 10, got 3"),
        (["--budget", "quick", "--envs", "LunarLander-v3"], "budget 'quick' has no env steps for LunarLander-v3"),
    ],
)
def test_suite_refuses_bad_input(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit):
        table3.main([*argv, "--out", str(tmp_path)])
    assert message in capsys.readouterr().err


def test_sample_efficiency_curves_hold_their_last_value():
    held = table3._held(np.array([np.nan, 0.5, np.nan, 0.7, np.nan]))
    assert held.tolist() == [0.0, 0.5, 0.5, 0.7, 0.7]  # before the first episode: the random policy's 0


def test_report_writes_the_tables_from_the_runs_on_disk_and_runs_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(table3, "do_run", lambda *a: pytest.fail("--report must not train"))
    monkeypatch.setattr(table3, "random_scores", lambda out, envs: {"CartPole-v1": {"score": 22.0}})
    run = tmp_path / "runs" / "CartPole-v1" / "a3c" / "seed100.json"
    run.parent.mkdir(parents=True)
    fields = dict(env_id="CartPole-v1", preset="a3c", seed=100, status="ok", eval_mean=321.0, eval_std=0.0)
    run.write_text(json.dumps({**fields, "steps_to_threshold": None, "timesteps": 400, "wall_s": 1.0}))
    argv = ["--budget", "medium", "--envs", "CartPole-v1", "--presets", "a3c", "improved-indep", "--seeds", "100"]
    assert table3.main([*argv, "--report", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "table3.md").read_text()
    assert "| 321.0 ± 0.0 (n=1) | missing |" in report  # improved-indep has no run: missing, not trained


def test_the_relative_gain_from_a_zero_score_is_not_a_number():
    from benchmarks.table3 import bootstrap_gain

    gain, low, high = bootstrap_gain([0.0, 0.0, 0.0], [0.7, 0.0, 0.0], reps=200)
    assert np.isnan(gain) and np.isnan(low) and np.isnan(high)
    gain, low, high = bootstrap_gain([1.0, 2.0, 3.0], [2.0, 4.0, 6.0], reps=200)
    assert gain == pytest.approx(100.0) and low <= gain <= high


def test_a_normalised_block_builds_vecnormalize_and_evaluates_on_its_statistics(monkeypatch):
    from sb3_noisy_a3c import experiments

    model, run = experiments.build_model("MountainCar-v0", "a3c", 0, n_envs=2)  # the block: rl-zoo's normalize: true
    env = model.get_env()
    assert run["normalize"] is True and isinstance(env, VecNormalize) and env.gamma == 0.99 and env.norm_reward
    model.learn(64)
    seen = _spy_on_evaluate_policy(monkeypatch, experiments)
    experiments.evaluate(model, "MountainCar-v0", 1, 5)
    used = seen["env"]
    assert isinstance(used, VecNormalize) and not used.training and not used.norm_reward
    assert used.obs_rms is env.obs_rms and env.obs_rms.count > 64  # the training statistics


def test_a_collapsed_run_shows_its_training_mean_beside_its_greedy_score(tmp_path):
    from sb3_noisy_a3c.report import write_episodes

    budget = table3.Budget(("CartPole-v1",), (100, 101), {"CartPole-v1": 1000}, "")
    rows = [
        {"env_id": "CartPole-v1", "preset": "a3c", "seed": 100, "status": "ok", "eval_mean": 20.0},
        {"env_id": "CartPole-v1", "preset": "a3c", "seed": 101, "status": "ok", "eval_mean": 400.0},
    ]
    randoms = {"CartPole-v1": {"score": 22.0}}
    csv_file = table3.run_path(tmp_path, "CartPole-v1", "a3c", 100).with_suffix(".csv")
    csv_file.parent.mkdir(parents=True)
    # 150 episodes: only the last 100 (return 300) count
    write_episodes([(i, 0.0, 10.0 if i < 50 else 300.0, 10) for i in range(150)], csv_file)
    table = table3.collapse_markdown(rows, budget, randoms, tmp_path)
    assert "| a3c | 1 of 2 | CartPole-v1 seed 100 (20.0, training 300.0) |" in table
    # without the runs' folder (or without a CSV), the greedy score alone
    assert "CartPole-v1 seed 100 (20.0) |" in table3.collapse_markdown(rows, budget, randoms)
    csv_file.unlink()
    assert "CartPole-v1 seed 100 (20.0) |" in table3.collapse_markdown(rows, budget, randoms, tmp_path)


def test_the_statistics_repeat_when_made_again_from_the_same_runs():
    budget = table3.Budget(("CartPole-v1",), (100, 101, 102, 103), {"CartPole-v1": 1000}, "", bootstrap_reps=200)
    rng = np.random.default_rng(0)
    rows = [
        {"env_id": "CartPole-v1", "preset": p, "seed": s, "status": "ok", "eval_mean": float(rng.uniform(20, 500))}
        for p in ("a3c", "noisy-gae-async")
        for s in budget.seeds
    ]
    randoms = {"CartPole-v1": {"score": 22.0}}
    first, again = table3.aggregate(rows, budget, randoms), table3.aggregate(rows, budget, randoms)
    assert first == again
    iqm = first["groups"]["all"]["presets"]["a3c"]["iqm"]["ci95"]
    assert iqm[0] < iqm[1]  # a real interval, not a constant
