"""The C++ Atari vector env against SB3's Atari pipeline, and NoisyA3C's pipelined rollout on it."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_atari_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecFrameStack, VecTransposeImage

from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.common.atari import AtariVecEnv, make_atari_vec_env

pytest.importorskip("ale_py")

BREAKOUT = "BreakoutNoFrameskip-v4"


def _random_actions(env: AtariVecEnv, steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, env.action_space.n, (steps, env.num_envs))  # type: ignore[attr-defined]


def _play(
    env: AtariVecEnv, actions: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list[list[dict]]]:
    obs, rewards, dones, infos = [env.reset()], [], [], []
    for a in actions:
        o, r, d, i = env.step(a)
        obs.append(o)
        rewards.append(r)
        dones.append(d)
        infos.append(i)
    return obs, rewards, dones, infos


def test_spaces_and_frames_match_sb3_pipeline() -> None:
    ours = make_atari_vec_env(BREAKOUT, n_envs=2, seed=0, noop_max=0)
    sb3 = VecTransposeImage(VecFrameStack(make_atari_env(BREAKOUT, n_envs=2, seed=0, wrapper_kwargs={"noop_max": 0}), 4))
    assert ours.observation_space == sb3.observation_space  # (4, 84, 84) uint8, channel first
    assert ours.action_space == sb3.action_space
    obs, ref = ours.reset(), sb3.reset()
    assert obs.shape == ref.shape == (2, 4, 84, 84) and obs.dtype == ref.dtype == np.uint8
    for _ in range(8):
        actions = np.array([3, 2])
        obs, _, _, _ = ours.step(actions)
        ref, _, _, _ = sb3.step(actions)
    # same game, same newest frame up to the emulators' grayscale/resize rounding
    assert np.abs(obs[:, -1].astype(int) - ref[:, -1].astype(int)).mean() < 2.0
    assert (obs[:, -1] > 0).any()
    ours.close()
    sb3.close()


def test_scores_are_unclipped_sums_and_games_end_at_game_over() -> None:
    # SpaceInvaders pays 5 to 30 points per hit: clipping is visible
    train = make_atari_vec_env("SpaceInvadersNoFrameskip-v4", n_envs=2, seed=3)
    raw = make_atari_vec_env("SpaceInvadersNoFrameskip-v4", n_envs=2, seed=3, evaluation=True)
    actions = _random_actions(train, 1500)
    _, r_train, d_train, i_train = _play(train, actions)
    _, r_raw, d_raw, i_raw = _play(raw, actions)
    r_raw_a = np.array(r_raw)
    assert r_raw_a.max() > 1, "the raw rewards are game points"
    np.testing.assert_array_equal(np.array(r_train), np.sign(r_raw_a))  # clipped for training
    for env_i in range(2):
        games = [step[env_i]["episode"] for step in i_train if "episode" in step[env_i]]
        assert games, "a random player loses within 1500 steps"
        # raw env: done only at game over, each with the game's score = the sum of its raw rewards
        ends = [t for t, d in enumerate(d_raw) if d[env_i]]
        assert [i_raw[t][env_i]["episode"]["r"] for t in ends] == [g["r"] for g in games][: len(ends)]
        start = 0
        for t, game in zip(ends, games, strict=False):
            assert game["r"] == pytest.approx(r_raw_a[start : t + 1, env_i].sum())
            assert game["l"] == 4 * (t + 1 - start)  # emulator frames, as SB3's Monitor counts them
            start = t + 1
        # training env: more dones than games (one per life lost), the others carry no score
        n_dones = sum(bool(d[env_i]) for d in d_train)
        assert n_dones > len(games)
        lives_at_dones = [step[env_i]["lives"] for step in i_train if step[env_i]]
        assert max(lives_at_dones) >= 2
    train.close()
    raw.close()


def test_life_loss_reports_terminal_observation_and_clears_stack() -> None:
    env = make_atari_vec_env(BREAKOUT, n_envs=1, seed=1)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(2000):
        obs, _, dones, infos = env.step(rng.integers(0, 4, 1))
        if dones[0] and "episode" not in infos[0]:
            break
    else:
        pytest.fail("no life lost in 2000 random steps")
    assert infos[0]["terminal_observation"].shape == (4, 84, 84)
    assert infos[0]["TimeLimit.truncated"] is False
    assert not obs[0, :3].any() and obs[0, 3].any()  # a new episode starts from a cleared stack
    obs, *_ = env.step(np.array([1]))
    assert not obs[0, :2].any() and obs[0, 2].any() and obs[0, 3].any()
    env.close()


def test_seeding_reproduces_and_grouping_does_not_change_the_games() -> None:
    actions = _random_actions(make_atari_vec_env(BREAKOUT, n_envs=4, seed=0), 300)
    runs = [make_atari_vec_env(BREAKOUT, n_envs=4, seed=s, n_groups=g) for s, g in ((7, 2), (7, 1), (8, 2))]
    played = [_play(env, actions) for env in runs]
    for a, b in zip(played[0][0], played[1][0], strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, c) for a, c in zip(played[0][0], played[2][0], strict=True))
    for env in runs:
        env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"env_id": "CartPole-v1"}, "not an Atari game"),
        ({"env_id": "NoSuchGameNoFrameskip-v4"}, "Unknown environment"),
        ({"env_id": BREAKOUT, "n_envs": 0}, "n_envs must be an integer >= 1"),
        ({"env_id": BREAKOUT, "frame_stack": 0}, "frame_stack must be an integer >= 1"),
        ({"env_id": "Breakout-v4"}, "random number of frames"),
        ({"env_id": BREAKOUT, "n_envs": 1, "n_groups": 2}, "n_groups"),
    ],
)
def test_bad_input(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_atari_vec_env(**kwargs)


def _model(pipeline: bool, seed: int = 0) -> NoisyA3C:
    env = make_atari_vec_env(BREAKOUT, n_envs=4, seed=seed)
    return NoisyA3C("NoisyCnnPolicy", env, n_steps=5, seed=seed, pipeline=pipeline)


def test_pipelined_rollout_fills_the_buffer_like_sb3s_loop() -> None:
    """Same seed, same weights, same noise: the overlapped rollout collects the same transitions."""
    models = [_model(pipeline) for pipeline in (True, False)]
    buffers = []
    for model in models:
        model._setup_learn(20, callback=None)
        callback = model._init_callback(None)
        th.manual_seed(1)
        model.policy.sample_noise()  # the same noise in both
        with th.no_grad():  # one action with certainty: the two loops draw their samples in other orders
            head = model.policy.action_net
            head.weight_mu.zero_()
            head.weight_sigma.zero_()
            head.bias_mu.copy_(th.tensor([0.0, 50.0, 0.0, 0.0]))
            head.bias_sigma.zero_()
        assert model.collect_rollouts(model.env, callback, model.rollout_buffer, 5)
        buffers.append(model.rollout_buffer)
    a, b = buffers
    np.testing.assert_array_equal(a.observations, b.observations)
    np.testing.assert_allclose(a.values, b.values, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(a.episode_starts, b.episode_starts)
    np.testing.assert_allclose(a.returns, b.returns, rtol=1e-4, atol=1e-4)
    assert models[0].num_timesteps == models[1].num_timesteps == 20


def test_noisy_a3c_trains_on_atari_and_reports_true_scores() -> None:
    model = _model(pipeline=True)
    model.learn(1200)
    assert model.num_timesteps >= 1200
    assert len(model.ep_info_buffer) >= 1  # games of a random-ish player end within 300 steps per env
    scores = [ep["r"] for ep in model.ep_info_buffer]
    assert all(float(s).is_integer() and s >= 0 for s in scores)
    evaluation = make_atari_vec_env(BREAKOUT, n_envs=2, seed=100, evaluation=True)
    mean, _ = evaluate_policy(model, evaluation, n_eval_episodes=2, warn=True)
    assert mean >= 0
    evaluation.close()


def test_pickled_copy_is_a_fresh_working_env() -> None:
    import pickle

    env = make_atari_vec_env(BREAKOUT, n_envs=2, seed=0, n_groups=2)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.num_envs == 2 and len(copy.groups) == 2 and copy.observation_space == env.observation_space
    copy.seed(0)
    np.testing.assert_array_equal(copy.reset(), env.reset())
    env.close()
    copy.close()


def test_cli_trains_and_evaluates_an_atari_game_on_the_fast_env(tmp_path, capsys) -> None:
    from sb3_noisy_a3c.cli import main

    out = tmp_path / "breakout"
    argv = ["train", "--env", BREAKOUT, "--timesteps", "160", "--n-envs", "4", "--output", str(out), "--eval-episodes", "1"]
    assert main([*argv, "--no-progress-bar"]) == 0
    printed = capsys.readouterr().out
    assert f"saved {out}.zip" in printed and f"evaluation on {BREAKOUT}:" in printed
    model = NoisyA3C.load(str(out) + ".zip")
    assert model.policy.channels_last and not model.normalize_advantage  # the packaged atari block
