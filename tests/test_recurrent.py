"""NoisyRecurrentPPO: noisy heads on sb3-contrib's LSTM policy, on a partially observed CartPole."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import SimpleMultiObsEnv
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_noisy_a3c import NoisyLinear, NoisyRecurrentPPO
from sb3_noisy_a3c.recurrent_ppo import NoisyRecurrentActorCriticPolicy

SMALL = dict(lstm_hidden_size=8, net_arch=[8])


class MaskVelocity(gym.ObservationWrapper):
    """CartPole with the velocities hidden: only cart position and pole angle are observed."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return observation[[0, 2]].astype(np.float32)


def masked_cartpole(n_envs: int = 1, seed: int = 0):
    return make_vec_env("CartPole-v1", n_envs=n_envs, seed=seed, wrapper_class=MaskVelocity)


def small_model(**kwargs):
    return NoisyRecurrentPPO(
        "NoisyMlpLstmPolicy", masked_cartpole(), n_steps=16, batch_size=16, n_epochs=2, policy_kwargs=SMALL, seed=0, **kwargs
    )


def test_noisy_heads_on_the_lstm_policy():
    model = small_model()
    policy = model.policy
    assert isinstance(policy, NoisyRecurrentActorCriticPolicy)
    assert isinstance(policy.action_net, NoisyLinear) and isinstance(policy.value_net, NoisyLinear)
    assert isinstance(policy.lstm_actor, th.nn.LSTM)
    # the optimizer holds the noisy heads' and the LSTMs' parameters
    in_optimizer = {id(p) for group in policy.optimizer.param_groups for p in group["params"]}
    assert in_optimizer == {id(p) for p in policy.parameters()}
    assert NoisyRecurrentPPO.policy_aliases["NoisyMlpLstmPolicy"] is NoisyRecurrentActorCriticPolicy
    assert NoisyRecurrentPPO.policy_aliases["MlpLstmPolicy"] is RecurrentPPO.policy_aliases["MlpLstmPolicy"]


def test_noise_held_through_rollout_and_epochs():
    model = small_model()
    seen = []
    model.policy.action_net.register_forward_hook(lambda m, a, o: seen.append(m.weight_epsilon.clone()))
    model.learn(32)  # two rollouts, each followed by two epochs
    # one epsilon per rollout (acting and its update), a new one for the next rollout
    distinct = [eps for i, eps in enumerate(seen) if i == 0 or not th.equal(eps, seen[i - 1])]
    assert len(distinct) == 2
    assert len(seen) > 2 * 16


def test_noise_resample_step_draws_every_step():
    model = small_model(noise_resample="step")
    seen = []
    model.policy.action_net.register_forward_hook(lambda m, a, o: seen.append(m.weight_epsilon.clone()))
    model.learn(16)
    assert not th.equal(seen[0], seen[1])


def test_deterministic_prediction_uses_mean_weights():
    model = small_model()
    obs = model.env.reset()
    first, _ = model.predict(obs, deterministic=True)
    model.policy.sample_noise()
    second, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(first, second)
    with th.no_grad(), model.policy.mean_weights():
        layer = model.policy.action_net
        assert not layer.noise_enabled
    assert model.policy.action_net.noise_enabled  # restored


def test_save_load_round_trip(tmp_path):
    model = NoisyRecurrentPPO(
        "NoisyMlpLstmPolicy",
        masked_cartpole(),
        n_steps=16,
        batch_size=16,
        noise_resample="step",
        policy_kwargs={**SMALL, "sigma_init": 0.05},
    )
    model.learn(16)
    model.save(tmp_path / "model.zip")
    loaded = NoisyRecurrentPPO.load(tmp_path / "model.zip", env=masked_cartpole())
    assert isinstance(loaded.policy, NoisyRecurrentActorCriticPolicy)
    assert loaded.noise_resample == "step"
    assert loaded.policy.noise_config.sigma_init == 0.05
    a, b = model.policy.state_dict(), loaded.policy.state_dict()
    assert all(th.equal(a[k], b[k]) for k in a)
    obs = model.env.reset()
    episode_start = np.ones(1, dtype=bool)
    assert np.array_equal(
        model.predict(obs, episode_start=episode_start, deterministic=True)[0],
        loaded.predict(obs, episode_start=episode_start, deterministic=True)[0],
    )
    loaded.learn(16)  # and it trains on


def test_bad_noise_options():
    with pytest.raises(ValueError, match="noise_resample"):
        small_model(noise_resample="never")
    with pytest.raises(ValueError, match="noise_type"):
        NoisyRecurrentPPO("NoisyMlpLstmPolicy", masked_cartpole(), policy_kwargs=dict(noise_type="pink"))
    with pytest.raises(ValueError, match="NoisyMlpLstmPolicy"):
        NoisyRecurrentPPO("NoisyMlpPolicy", masked_cartpole())
    with pytest.raises(ValueError, match="MultiInputLstmPolicy"):
        NoisyRecurrentPPO("NoisyMlpLstmPolicy", SimpleMultiObsEnv())


@pytest.mark.expensive
def test_learns_masked_cartpole():
    # rl-zoo's RecurrentPPO settings for CartPoleNoVel-v1, shortened; a random policy scores about 22
    env = masked_cartpole(n_envs=8)
    model = NoisyRecurrentPPO(
        "NoisyMlpLstmPolicy",
        env,
        n_steps=32,
        batch_size=256,
        n_epochs=10,
        gamma=0.98,
        gae_lambda=0.8,
        learning_rate=1e-3,
        policy_kwargs=dict(lstm_hidden_size=32, net_arch=[32], ortho_init=False),
        seed=0,
    )
    model.learn(60_000)
    mean, _ = evaluate_policy(model, masked_cartpole(seed=100), n_eval_episodes=20)
    assert mean > 150, mean
