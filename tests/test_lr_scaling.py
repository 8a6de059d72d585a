"""lr_scaling: the learning rate of averaged learners on copies of the envs follows their global batch."""

import io
import multiprocessing

import pytest
from stable_baselines3.common.env_util import make_vec_env

from sb3_noisy_a3c import NoisyA3C, NoisyPPO
from sb3_noisy_a3c.parallel.common import LR_SCALINGS, lr_factor

pytestmark = pytest.mark.timeout(180)
TINY = dict(net_arch=[16])


def test_the_factor_of_each_rule():
    assert [lr_factor(s, 4) for s in LR_SCALINGS] == [1.0, 4.0, 2.0]
    assert [lr_factor(s, 1) for s in LR_SCALINGS] == [1.0, 1.0, 1.0]  # nothing to follow


@pytest.mark.parametrize("algo", [NoisyA3C, NoisyPPO])
def test_an_unknown_rule_is_refused_with_the_accepted_ones(algo):
    with pytest.raises(ValueError, match="Unknown lr_scaling 'quadratic'; accepted values: none, linear, sqrt"):
        algo("NoisyMlpPolicy", "CartPole-v1", lr_scaling="quadratic")


def test_one_learner_keeps_its_rate_and_the_rule_is_saved():
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_steps=8, learning_rate=1e-3, lr_scaling="linear", seed=0)
    model.learn(64)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    buffer = io.BytesIO()
    model.save(buffer)
    buffer.seek(0)
    assert NoisyA3C.load(buffer).lr_scaling == "linear"


@pytest.mark.parametrize(
    ("worker_envs", "lr_scaling", "factor"),
    [("copy", "linear", 2.0), ("copy", "sqrt", 2**0.5), ("split", "linear", 1.0)],
)
def test_averaged_learners_step_at_the_scaled_rate(worker_envs, lr_scaling, factor):
    env = make_vec_env("CartPole-v1", n_envs=4, seed=0)
    model = NoisyA3C(
        "NoisyMlpPolicy",
        env,
        n_workers=2,
        n_steps=8,
        learning_rate=1e-3,
        worker_envs=worker_envs,
        lr_scaling=lr_scaling,
        seed=0,
        policy_kwargs=TINY,
    )
    model.learn(512)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(factor * 1e-3)
    # the other learner stepped at the same rate: the replicas end identical (else learn() raises)
    assert len(set(model.replica_checksums)) == 1
    assert model.lr_scaling == lr_scaling and not multiprocessing.active_children()


def test_averaged_ppo_learners_on_copies_follow_the_rule():
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0)
    model = NoisyPPO(
        "NoisyMlpPolicy", env, n_workers=2, n_steps=32, batch_size=32, n_epochs=1, learning_rate=1e-3, lr_scaling="linear"
    )
    model.learn(256)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(2e-3)
    assert len(set(model.replica_checksums)) == 1
