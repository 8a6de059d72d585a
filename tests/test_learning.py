"""Learning tests on CartPole with fixed seeds and thresholds that leave a margin."""

import pytest
from stable_baselines3.common.callbacks import EvalCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.env_util import make_vec_env

from sb3_noisy_a3c import NoisyPPO
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
from sb3_noisy_a3c.experiments import build_model


def _learn_until(model, env_id, budget, threshold=195.0):
    eval_env = make_vec_env(env_id, n_envs=1, seed=1234)
    stop = StopTrainingOnRewardThreshold(reward_threshold=threshold)
    callback = EvalCallback(
        eval_env, callback_on_new_best=stop, eval_freq=250, n_eval_episodes=10, deterministic=True, verbose=0
    )
    model.learn(budget, callback=callback)
    return callback.best_mean_reward, model.num_timesteps


def test_improved_noisy_a3c_solves_cartpole_v0():
    """The improved preset (Kaiming independent noise + GAE) with the packaged hyperparameters."""
    model, _ = build_model("CartPole-v0", "improved-indep", seed=0)
    best, steps = _learn_until(model, "CartPole-v0", budget=80_000)
    assert best >= 195.0, f"best mean evaluation reward {best} after {steps} steps"


@pytest.mark.expensive
def test_noisy_ppo_solves_cartpole_v0():
    run, kwargs = split_hyperparams(load_hyperparams("CartPole-v0", algo="noisy_ppo"))
    env = make_vec_env("CartPole-v0", n_envs=run["n_envs"], seed=0)
    model = NoisyPPO(run["policy"], env, seed=0, **kwargs)
    best, steps = _learn_until(model, "CartPole-v0", budget=100_000)
    assert best >= 195.0, f"best mean evaluation reward {best} after {steps} steps"
