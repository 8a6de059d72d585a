"""Learning tests on CartPole with fixed seeds and thresholds that leave a margin."""

import pytest
from stable_baselines3.common.callbacks import EvalCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.env_util import make_vec_env

from sb3_noisy_a3c import NoisyPPO
from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
from sb3_noisy_a3c.experiments import build_model


def _learn_until(model, env_id, budget, threshold=195.0, eval_freq=250):
    eval_env = make_vec_env(env_id, n_envs=1, seed=1234)
    stop = StopTrainingOnRewardThreshold(reward_threshold=threshold)
    callback = EvalCallback(
        eval_env, callback_on_new_best=stop, eval_freq=eval_freq, n_eval_episodes=10, deterministic=True, verbose=0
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


def _greedy_return(model, env_id: str, seed: int, episodes: int = 20) -> float:
    from stable_baselines3.common.evaluation import evaluate_policy

    mean, _ = evaluate_policy(model, make_vec_env(env_id, n_envs=1, seed=seed), episodes, deterministic=True)
    return float(mean)


@pytest.fixture
def one_thread():
    """The figures below were measured with one torch thread; more threads sum in another order."""
    import torch as th

    before = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(before)


def test_readme_example_learns_quickly(one_thread):
    """
    The README's first example reaches a greedy 195 within 40k steps (evaluated every 2.5k steps, 10 episodes).

    Measured (seeds 0 / 1 / 2, one thread): greedy 200 first at 25k / 10k / 10k steps. The greedy return at a
    fixed step count is not a stable figure at this budget: all three seeds dropped below 80 around 30k before
    holding 200 from 55k on, and a different CPU (other float rounding) moves where the dips fall. The first
    time the threshold is reached is what "learns quickly" means; the 100k claim is
    ``test_readme_example_solves_cartpole``. With 0.1's defaults (entropy 0.01, running advantage scale) the
    policy stayed near uniform (greedy 67.8 at 30k).
    """
    from sb3_noisy_a3c import NoisyA3C

    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v0", seed=0)
    best, steps = _learn_until(model, "CartPole-v0", budget=40_000, eval_freq=2_500)
    assert best >= 195.0, f"best greedy evaluation {best} within {steps} steps"


@pytest.mark.expensive
@pytest.mark.parametrize("seed", range(5))
def test_readme_example_solves_cartpole(seed, one_thread):
    """The README's first example as written: greedy return >= 195 at 100k steps (SB3 A2C's same call: 200)."""
    from sb3_noisy_a3c import NoisyA3C

    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v0", seed=seed)
    model.learn(100_000)
    assert _greedy_return(model, "CartPole-v0", seed=10_000 + seed) >= 195.0
