"""NoisyPPO through the parallel package: averaged gradients of every epoch's minibatches."""

import multiprocessing
import os
from pathlib import Path

import pytest
import torch as th
from stable_baselines3.common.callbacks import EvalCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.env_util import make_vec_env

from sb3_noisy_a3c import NoisyPPO
from sb3_noisy_a3c.parallel.payload import weights_checksum

pytestmark = pytest.mark.timeout(180)
TINY = dict(net_arch=[16])


class RecordingPPO(NoisyPPO):
    """A subclass with its own loss: every call leaves the learner's pid in $RECORD_DIR (and scales the loss)."""

    def _compute_loss(self, data, clip_range, clip_range_vf):
        loss, terms = super()._compute_loss(data, clip_range, clip_range_vf)
        with open(Path(os.environ["RECORD_DIR"]) / f"{os.getpid()}.{type(self).__name__}", "a") as file:
            file.write("x")
        return 0.5 * loss, terms


def _ppo(n_workers=2, cls=NoisyPPO, seed=0, **kwargs):
    env = make_vec_env("CartPole-v1", n_envs=4, seed=seed)
    options = dict(n_steps=32, batch_size=32, n_epochs=3, policy_kwargs=TINY) | kwargs
    return cls("NoisyMlpPolicy", env, n_workers=n_workers, update="averaged", seed=seed, **options)


@pytest.mark.parametrize(("worker_envs", "rollouts"), [("split", 8), ("copy", 4)])
def test_averaged_ppo_replicas_agree(worker_envs, rollouts):
    model = _ppo(worker_envs=worker_envs)
    before = weights_checksum(model.policy)
    # split: 1024 / (4 envs x 32 steps) = 8 rollouts (2 envs per learner); copy: 1024 / (2 x 4 x 32) = 4; 3 epochs each
    model.learn(1024)
    assert model.num_timesteps == 1024
    assert model._n_updates == rollouts * 3
    assert len(model.replica_checksums) == 2 and len(set(model.replica_checksums)) == 1
    assert model.replica_checksums[0] == weights_checksum(model.policy) != before
    assert not multiprocessing.active_children()


def test_the_target_kl_early_stop_is_decided_by_all_learners_together():
    # a tiny target_kl stops the epochs early, at a minibatch that differs between the learners' own
    # estimates: decided apart, one learner would leave the loop while the other waits in an all-reduce
    model = _ppo(target_kl=1e-4, n_epochs=10, batch_size=16)
    model.learn(1024)
    assert model._n_updates < 4 * 10  # the early stop happened
    assert len(set(model.replica_checksums)) == 1


def test_every_ppo_learner_runs_the_callers_subclass(tmp_path, monkeypatch):
    monkeypatch.setenv("RECORD_DIR", str(tmp_path))  # the spawned learner inherits it
    model = _ppo(cls=RecordingPPO)
    model.learn(512)
    learners = {int(path.stem): path.suffix[1:] for path in tmp_path.iterdir()}
    assert len(learners) == 2 and os.getpid() in learners
    assert set(learners.values()) == {"RecordingPPO"}
    assert len(set(model.replica_checksums)) == 1


def test_save_with_two_learners_load_and_continue(tmp_path):
    model = _ppo()
    model.learn(512)
    model.save(tmp_path / "k2")
    single = NoisyPPO.load(tmp_path / "k2", env=make_vec_env("CartPole-v1", n_envs=4, seed=1), n_workers=1)
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, single.policy.state_dict()[key]), key
    assert single.n_workers == 1
    single.learn(256)
    again = NoisyPPO.load(tmp_path / "k2", env=make_vec_env("CartPole-v1", n_envs=4, seed=2))
    assert again.n_workers == 2 and again._parallel is None
    again.learn(256, reset_num_timesteps=False)
    assert again.num_timesteps >= 512 + 256
    assert len(set(again.replica_checksums)) == 1


def test_async_ppo_is_refused_with_the_reason():
    with pytest.raises(ValueError, match=r"NoisyPPO does not support update='async'.*use update='averaged'"):
        NoisyPPO("NoisyMlpPolicy", "CartPole-v1", n_workers=2, update="async")


def test_a_loaded_ppo_model_cannot_be_switched_to_async(tmp_path):
    NoisyPPO("NoisyMlpPolicy", "CartPole-v1", n_steps=32, batch_size=32, policy_kwargs=TINY).save(tmp_path / "m")
    model = NoisyPPO.load(tmp_path / "m", env=make_vec_env("CartPole-v1", n_envs=2), n_workers=2, update="async")
    with pytest.raises(ValueError, match="does not support update='async'"):
        model.learn(256)
    assert not multiprocessing.active_children()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(n_workers=0), "n_workers must be an integer >= 1"),
        (dict(n_workers=True), "n_workers must be an integer >= 1"),
        (dict(n_workers=2, update="sync"), "Unknown update 'sync'; accepted values: averaged"),
        (dict(n_workers=2, worker_threads=0), "worker_threads must be an integer >= 1 or None"),
    ],
)
def test_bad_parallel_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NoisyPPO("NoisyMlpPolicy", "CartPole-v1", **kwargs)


def _cartpole_ppo(seed):
    """The packaged CartPole hyperparameters (noisy_ppo.yml) per learner, without their linear schedules."""
    return NoisyPPO(
        "NoisyMlpPolicy",
        make_vec_env("CartPole-v1", n_envs=8, seed=seed),
        n_steps=32,
        batch_size=256,
        gae_lambda=0.8,
        gamma=0.98,
        n_epochs=20,
        ent_coef=0.0,
        learning_rate=1e-3,
        clip_range=0.2,
        policy_kwargs=dict(noise_init="kaiming"),
        n_workers=2,
        update="averaged",
        seed=seed,
    )


@pytest.mark.timeout(300)
def test_averaged_ppo_with_two_learners_learns_cartpole_v1():
    """About 30 s here (2 cores): the early stop at a mean return of 475 comes early."""
    model = _cartpole_ppo(seed=0)
    stop = StopTrainingOnRewardThreshold(reward_threshold=475)
    evaluation = EvalCallback(
        make_vec_env("CartPole-v1", n_envs=1, seed=1234), callback_on_new_best=stop, eval_freq=250, n_eval_episodes=10
    )
    model.learn(200_000, callback=evaluation)
    assert evaluation.best_mean_reward >= 475
    assert len(set(model.replica_checksums)) == 1
