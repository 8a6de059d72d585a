"""K learners sharing the model's envs (worker_envs="split"): the shares, the equivalence, the errors."""

import multiprocessing

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecCheckNan,
    VecFrameStack,
    VecMonitor,
    VecNormalize,
)

from sb3_noisy_a3c import NoisyA3C, NoisyPPO
from sb3_noisy_a3c.parallel.split import env_shares, learner_share, resolve_worker_envs, split_plan, unsplittable_reason

pytestmark = pytest.mark.timeout(180)
TINY = dict(net_arch=[16])


def _ids(env):
    """Which gym env objects a DummyVecEnv (under its wrappers) steps."""
    while hasattr(env, "venv"):
        env = env.venv
    return [id(e) for e in env.envs]


def test_shares_are_the_model_envs_in_order_with_their_wrappers():
    env = VecNormalize(VecFrameStack(make_vec_env("CartPole-v1", n_envs=6, seed=0), 2), gamma=0.9)
    env.obs_rms.mean[:] = 3.0  # statistics the shares must carry
    shares = [cloudpickle.loads(b) for b in env_shares(env, 3)]
    assert [s.num_envs for s in shares] == [2, 2, 2]
    for share in shares:
        assert isinstance(share, VecNormalize) and isinstance(share.venv, VecFrameStack)
        assert share.gamma == 0.9 and np.all(share.obs_rms.mean == 3.0)
        assert share.returns.shape == (2,)
        assert share.observation_space == env.observation_space
        assert share.reset().shape == (2, 8)
    # the unpickled shares are copies; before pickling, each share holds the model's own env objects
    from sb3_noisy_a3c.parallel.split import _share

    owned = [_ids(_share(env, k, 3)) for k in range(3)]
    assert [i for ids in owned for i in ids] == _ids(env)


def test_vecmonitor_and_single_env_wrappers_survive_a_split():
    base = DummyVecEnv([lambda: Monitor(gym.make("CartPole-v1")) for _ in range(4)])
    shares = [cloudpickle.loads(b) for b in env_shares(VecMonitor(base), 2)]
    assert all(isinstance(s, VecMonitor) and s.num_envs == 2 for s in shares)


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda: make_vec_env("CartPole-v1", n_envs=3), "not a multiple of n_workers=2"),
        (lambda: VecCheckNan(make_vec_env("CartPole-v1", n_envs=4)), "VecCheckNan is not one of the wrappers"),
        (lambda: VecMonitor(make_vec_env("CartPole-v1", n_envs=4), filename="/tmp/x"), "written by every learner"),
    ],
)
def test_what_cannot_be_split_says_why(make, reason):
    env = make()
    assert reason in unsplittable_reason(env, 2)
    assert resolve_worker_envs("auto", env, 2) is False  # auto falls back to copies
    with pytest.raises(ValueError, match="worker_envs='split' cannot split") as info:
        resolve_worker_envs("split", env, 2)
    assert reason in str(info.value) and "worker_envs='copy'" in str(info.value)


def test_a_subprocess_vec_env_is_not_split():
    env = SubprocVecEnv([lambda: gym.make("CartPole-v1")] * 2, start_method="spawn")
    try:
        assert "neither a DummyVecEnv" in unsplittable_reason(env, 2)
    finally:
        env.close()


def test_constructor_refuses_an_impossible_split_and_unknown_modes():
    with pytest.raises(ValueError, match="its 1 env"):
        NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_workers=2, worker_envs="split")
    with pytest.raises(ValueError, match="accepted values: auto, split, copy"):
        NoisyA3C("NoisyMlpPolicy", "CartPole-v1", worker_envs="halves")
    with pytest.raises(ValueError, match="batch_size=48 is not a multiple of n_workers=5"):
        env = make_vec_env("CartPole-v1", n_envs=5)
        NoisyPPO("NoisyMlpPolicy", env, n_workers=5, n_steps=48, batch_size=48, worker_envs="split")
    # the default copies; "auto" copies one env, splits an even VecEnv, and PPO shares out its minibatches
    assert split_plan(NoisyA3C("NoisyMlpPolicy", make_vec_env("CartPole-v1", n_envs=4), n_workers=2)) is None
    assert split_plan(NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_workers=2, worker_envs="auto")) is None
    four = make_vec_env("CartPole-v1", n_envs=4)
    assert split_plan(NoisyA3C("NoisyMlpPolicy", four, n_workers=2, worker_envs="auto")) == {}
    ppo = NoisyPPO("NoisyMlpPolicy", four, n_workers=2, n_steps=32, batch_size=64, worker_envs="auto")
    assert split_plan(ppo) == {"batch_size": 32}


def test_learner_share_swaps_the_envs_and_puts_everything_back():
    model = NoisyPPO("NoisyMlpPolicy", make_vec_env("CartPole-v1", n_envs=4), n_steps=16, batch_size=32, seed=0)
    env, buffer = model.env, model.rollout_buffer
    share = cloudpickle.loads(env_shares(env, 2)[0])
    with learner_share(model, share, {"batch_size": 16}):
        assert model.env is share and model.n_envs == 2 and model.batch_size == 16
        assert model.rollout_buffer.n_envs == 2 and type(model.rollout_buffer) is type(buffer)
        model.learn(64)
    assert model.env is env and model.n_envs == 4 and model.batch_size == 32 and model.rollout_buffer is buffer
    model.learn(64, reset_num_timesteps=False)  # and the model learns on its own envs again


def _gradients(model, envs):
    """The gradient of Eq. (15) on envs ``envs`` of the model's last rollout (noise as it acted)."""
    buffer = model.rollout_buffer
    next(buffer.get(batch_size=None))  # flattens the buffer (its batches come in a random order)
    # flattened env-major (swap_and_flatten): sample (t, e) is row e * n_steps + t
    n_steps = buffer.buffer_size
    rows = (np.asarray(envs)[:, None] * n_steps + np.arange(n_steps)[None, :]).reshape(-1)
    part = buffer._get_samples(rows)
    model.policy.optimizer.zero_grad()
    loss, _ = model._compute_loss(part)
    loss.backward()
    return [p.grad.clone() for p in model.policy.parameters()]


def test_the_average_of_the_shares_gradients_is_one_learners_gradient():
    """Why a split keeps one learner's update: Eq. (15) is a mean over samples, so with equal shares
    the mean of the K learners' gradients is the gradient of the whole batch (with raw advantages, the
    default; a standardisation is each learner's own, over its share)."""
    model = NoisyA3C("NoisyMlpPolicy", make_vec_env("CartPole-v1", n_envs=4, seed=0), n_steps=8, seed=0, policy_kwargs=TINY)
    model.learn(32 * 3)  # three updates, then the last rollout is differentiated again
    whole = _gradients(model, [0, 1, 2, 3])
    halves = [_gradients(model, envs) for envs in ([0, 1], [2, 3])]
    for w, a, b in zip(whole, *halves, strict=True):
        assert th.allclose((a + b) / 2, w, atol=1e-6)
    assert not all(th.allclose(a, w, atol=1e-6) for w, a in zip(whole, halves[0], strict=True))  # the halves differ


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_split_learners_train_with_one_learners_batch(update):
    env = make_vec_env("CartPole-v1", n_envs=4, seed=0)
    model = NoisyA3C(
        "NoisyMlpPolicy", env, n_workers=2, update=update, n_steps=8, seed=0, worker_envs="split", policy_kwargs=TINY
    )
    model.learn(1024)
    assert 1024 <= model.num_timesteps <= 1024 + 2 * 2 * 8
    # split: every update is one of 2 x 2 envs x 8 steps = 32 samples, so 1024 / 32 = 32 updates
    # (async: each learner updates on its own 16 samples, 1024 / 16 = 64 updates in all)
    if update == "averaged":
        assert model._n_updates == 32
    else:  # the last updates of the two learners race the stop
        assert 60 <= model._n_updates <= 66
    assert len(model.ep_info_buffer) > 0
    assert not multiprocessing.active_children()


def test_split_ppo_learners_share_the_minibatches():
    env = make_vec_env("CartPole-v1", n_envs=4, seed=0)
    model = NoisyPPO("NoisyMlpPolicy", env, n_workers=2, n_steps=32, batch_size=64, n_epochs=2, seed=0, worker_envs="split")
    model.learn(256)
    assert model.num_timesteps == 256 and model.batch_size == 64
    assert model._n_updates == 2 * 2  # 256 / (4 envs x 32 steps) = 2 rollouts (one learner's count), 2 epochs
    assert len(set(model.replica_checksums)) == 1


@pytest.mark.parametrize("worker_envs", ["split", "copy"])
def test_wrapped_envs_reach_the_learners(worker_envs):
    """VecEnv wrappers (SB3's cache their class's members; VecNormalize pickles without its VecEnv) travel whole."""
    env = VecNormalize(VecFrameStack(make_vec_env("CartPole-v1", n_envs=4, seed=0), 2))
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=2, n_steps=8, seed=0, worker_envs=worker_envs, policy_kwargs=TINY)
    model.learn(512)
    assert model.num_timesteps >= 512 and len(set(model.replica_checksums)) == 1


@pytest.mark.parametrize(("info_keywords", "worker_envs"), [((), "split"), (("length",), "copy")])
def test_every_learners_episodes_reach_the_main_learner(info_keywords, worker_envs):
    """Episodes travel inside the gradient messages (r, l, t), or by all_gather_object with other keys."""
    from parallel_child import FixedLength

    class WithLength(FixedLength):
        def step(self, action):
            obs, reward, terminated, truncated, info = super().step(action)
            return obs, reward, terminated, truncated, {**info, "length": self.t}

    env = make_vec_env(
        WithLength, n_envs=4, seed=0, env_kwargs=dict(length=10), monitor_kwargs=dict(info_keywords=info_keywords)
    )
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=2, n_steps=8, seed=0, stats_window_size=1000, worker_envs=worker_envs)
    model.learn(2048)
    episodes = list(model.ep_info_buffer)
    # 2048 global steps of 10-step episodes: 204 episodes in all, less those cut by the last rollouts
    assert 200 - 8 <= len(episodes) <= 204
    assert all(ep["l"] == 10 and 0 <= ep["r"] <= 10 for ep in episodes), episodes[:3]
    assert (
        all(ep.get("length") == 10 for ep in episodes) if info_keywords else all(set(ep) == {"r", "l", "t"} for ep in episodes)
    )


def test_atari_vec_env_shares_start_their_own_games():
    from sb3_noisy_a3c import make_atari_vec_env

    env = make_atari_vec_env("BreakoutNoFrameskip-v4", n_envs=4, seed=0, n_groups=2)
    try:
        shares = [cloudpickle.loads(b) for b in env_shares(env, 2)]
        for share in shares:
            assert share.num_envs == 2 and len(share.groups) == 2
            assert share.observation_space == env.observation_space and share.action_space == env.action_space
            share.seed(1)
            assert share.reset().shape == (2, 4, 84, 84)
            share.close()
        assert unsplittable_reason(env, 3) is not None
    finally:
        env.close()


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_the_main_model_keeps_the_first_learners_normalisation_statistics(update):
    """Evaluation and save() in the main process see the statistics the policy learned on, not a fresh VecNormalize's."""
    env = VecNormalize(make_vec_env("CartPole-v1", n_envs=4, seed=0))
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=2, update=update, n_steps=8, seed=0, policy_kwargs=TINY)
    model.learn(1024)
    stats = model.get_vec_normalize_env()
    assert stats is env
    assert stats.obs_rms.count > 200 and np.all(stats.obs_rms.var != 1.0)  # one learner's 512 or so observations
