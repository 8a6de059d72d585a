"""The clipped Gaussian's likelihood (common/distributions.py) and the noisy policies' ``clipped_gaussian``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution

from sb3_noisy_a3c import NoisyA3C, NoisyPPO
from sb3_noisy_a3c.common.distributions import ClippedDiagGaussianDistribution


def _pair(mean: float, log_std: float) -> tuple[ClippedDiagGaussianDistribution, DiagGaussianDistribution]:
    mu, ls = th.tensor([[mean, -mean]], requires_grad=True), th.full((2,), log_std)
    clipped = ClippedDiagGaussianDistribution(2, np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    return clipped.proba_distribution(mu, ls), DiagGaussianDistribution(2).proba_distribution(mu, ls)


def test_inside_the_bounds_the_likelihood_is_the_gaussians():
    clipped, plain = _pair(0.3, -1.0)
    actions = th.tensor([[0.2, -0.9], [0.99, 0.0]])
    assert th.allclose(clipped.log_prob(actions), plain.log_prob(actions))


def test_past_a_bound_the_likelihood_is_the_tails_and_not_how_far_past():
    clipped, _ = _pair(0.5, np.log(0.5))
    normal = th.distributions.Normal(0.5, 0.5)
    tail_above = th.log(1 - normal.cdf(th.tensor(1.0)))  # axis 0: mean 0.5, bound 1
    tail_below = th.log(th.distributions.Normal(-0.5, 0.5).cdf(th.tensor(-1.0)))  # axis 1: mean -0.5, bound -1
    for actions in (th.tensor([[1.0, -1.0]]), th.tensor([[1.7, -4.0]]), th.tensor([[30.0, -1.2]])):
        assert clipped.log_prob(actions).item() == pytest.approx((tail_above + tail_below).item(), rel=1e-5)


def test_the_mean_far_past_a_bound_gets_no_push_from_clipped_samples_where_the_gaussians_walks_on():
    clipped, plain = _pair(4.0, -1.0)  # the mean 3 past the upper bound (std 0.37): every sample is clipped
    samples = th.tensor([[4.5, -4.5]])
    (grad_clipped,) = th.autograd.grad(clipped.log_prob(samples).sum(), clipped.distribution.mean)
    (grad_plain,) = th.autograd.grad(plain.log_prob(samples).sum(), plain.distribution.mean)
    assert th.all(th.isfinite(grad_clipped)) and grad_clipped.abs().max() < 1e-6
    assert grad_plain.abs().min() > 1.0  # (a - mu) / sigma^2: noise that moves the mean as much as inside
    far, _ = _pair(1e4, -5.0)  # no inf or NaN however far
    far_log_prob = far.log_prob(th.tensor([[1e4, -1e4]]))
    (grad_far,) = th.autograd.grad(far_log_prob.sum(), far.distribution.mean)
    assert th.isfinite(far_log_prob).all() and th.isfinite(grad_far).all()


@pytest.mark.parametrize("algo", [NoisyA3C, NoisyPPO])
def test_the_noisy_policies_learn_with_it_and_keep_it_when_saved(algo, tmp_path):
    kwargs = {"n_steps": 32, "batch_size": 32, "n_epochs": 2} if algo is NoisyPPO else {"n_steps": 8}
    model = algo("NoisyMlpPolicy", "Pendulum-v1", seed=0, policy_kwargs={"clipped_gaussian": True}, **kwargs)
    assert isinstance(model.policy.action_dist, ClippedDiagGaussianDistribution)
    model.learn(256)
    assert all(th.isfinite(p).all() for p in model.policy.parameters())
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model")
    assert loaded.policy.clipped_gaussian and isinstance(loaded.policy.action_dist, ClippedDiagGaussianDistribution)
    obs = np.zeros((1, 3), dtype=np.float32)
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize(
    ("env", "kwargs", "message"),
    [
        ("CartPole-v1", {}, "needs a one-dimensional Box action space, not Discrete"),
        (gym.make("Pendulum-v1"), {"use_sde": True}, "cannot go with use_sde or squash_output"),
    ],
)
def test_it_is_refused_where_nothing_is_clipped_or_another_distribution_is_asked(env, kwargs, message):
    with pytest.raises(ValueError, match=message):
        NoisyA3C("NoisyMlpPolicy", env, policy_kwargs={"clipped_gaussian": True}, **kwargs)


def test_an_unbounded_box_is_refused_with_the_reason():
    space = gym.spaces.Box(-np.inf, np.inf, (2,))
    with pytest.raises(ValueError, match="needs finite action bounds"):
        ClippedDiagGaussianDistribution.for_space(space)
