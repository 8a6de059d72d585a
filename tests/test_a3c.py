import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox, SimpleMultiObsEnv
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_noisy_a3c import NoisyA3C, NoisyLinear, NoisyPPO, NonFiniteLossError

TINY = dict(net_arch=[16])


def _params(model):
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


@pytest.mark.parametrize("algo", [NoisyA3C, NoisyPPO])
@pytest.mark.parametrize(
    "policy_kwargs", [dict(TINY, noise_type="factorized", noise_init="deepmind"), dict(TINY, noisy_extractor=True)]
)
def test_save_load_round_trip(tmp_path, algo, policy_kwargs):
    kwargs = dict(n_steps=8) if algo is NoisyA3C else dict(n_steps=16, batch_size=16, n_epochs=1)
    model = algo("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=policy_kwargs, seed=1, **kwargs)
    model.learn(64)
    before = _params(model)
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model")
    assert loaded.policy.noise_config == model.policy.noise_config
    assert loaded.policy.noisy_extractor == model.policy.noisy_extractor
    after = _params(loaded)
    assert before.keys() == after.keys()
    for key in before:
        assert th.equal(before[key], after[key]), key  # mu, sigma and epsilon buffers
    obs = np.array([0.01, 0.02, -0.03, 0.04], dtype=np.float32)
    assert model.predict(obs, deterministic=True)[0] == loaded.predict(obs, deterministic=True)[0]
    # loaded models keep training
    loaded.set_env(model.get_env())
    loaded.learn(32)


def test_the_callers_policy_kwargs_are_not_modified():
    kwargs = dict(net_arch=[8])
    NoisyA3C("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=kwargs)  # SB3 adds RMSprop to its own copy
    NoisyPPO("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=kwargs)
    assert kwargs == dict(net_arch=[8])


def test_get_set_parameters_round_trip():
    a = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=TINY, seed=0)
    b = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=TINY, seed=1)
    a.learn(40)
    b.set_parameters(a.get_parameters())
    for key, value in a.policy.state_dict().items():
        assert th.equal(value, b.policy.state_dict()[key]), key
    assert "policy.optimizer" in a.get_parameters()


def test_policy_save_load(tmp_path):
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=dict(TINY, sigma_init=0.3))
    model.policy.save(tmp_path / "policy.pth")
    policy = type(model.policy).load(tmp_path / "policy.pth")
    assert policy.noise_config.sigma_init == 0.3
    assert isinstance(policy.action_net, NoisyLinear)


@pytest.mark.parametrize("algo", [NoisyA3C, NoisyPPO])
def test_same_seed_same_run(algo):
    kwargs = dict(n_steps=8) if algo is NoisyA3C else dict(n_steps=32, batch_size=16, n_epochs=2)

    def run():
        model = algo("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=TINY, seed=7, **kwargs)
        model.learn(256)
        return _params(model)

    first, second = run(), run()
    for key in first:
        assert th.equal(first[key], second[key]), key


def test_different_seeds_differ():
    a = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=TINY, seed=1)
    b = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=TINY, seed=2)
    assert not th.equal(a.policy.action_net.weight_epsilon, b.policy.action_net.weight_epsilon)


def test_defaults():
    """GAE machinery and DeepMind's noise; lambda, entropy weight and advantage scale as SB3's A2C (see the docs)."""
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1")
    assert model.advantage == "gae" and model.gae_lambda == 1.0 and model.normalize_advantage is False
    assert model.ent_coef == 0.0
    assert model.policy.noise_config.noise_type == "independent"
    assert model.policy.noise_config.noise_init == "deepmind"
    with pytest.raises(ValueError, match="accepted values"):
        NoisyA3C("NoisyMlpPolicy", "CartPole-v1", normalize_advantage=None)
    standard = NoisyA3C("MlpPolicy", "CartPole-v1", advantage="nstep")
    assert standard.gae_lambda == 1.0 and standard.normalize_advantage is False
    assert not any(isinstance(m, NoisyLinear) for m in standard.policy.modules())
    standard.learn(20)


def test_running_standardisation():
    """'running' divides by the bias-corrected running RMS of the advantages; 'batch' is SB3's."""
    model = NoisyA3C(
        "NoisyMlpPolicy", "CartPole-v1", n_steps=4, policy_kwargs=TINY, advantage_ema=0.9, normalize_advantage="running"
    )
    a1, a2 = th.tensor([1.0, -3.0, 2.0]), th.tensor([0.5, 0.5, -0.5])
    rms1 = a1.pow(2).mean().sqrt()
    assert th.allclose(model._standardise(a1), a1 / rms1)
    avg = 0.9 * 0.1 * a1.pow(2).mean() + 0.1 * a2.pow(2).mean()
    assert th.allclose(model._standardise(a2), a2 / (avg / (1 - 0.9**2)).sqrt())
    model.normalize_advantage = "batch"
    out = model._standardise(a1)
    assert th.allclose(out.mean(), th.tensor(0.0), atol=1e-6) and th.allclose(out.std(), th.tensor(1.0), atol=1e-4)
    model.normalize_advantage = False
    assert th.equal(model._standardise(a1), a1)


def test_nstep_advantage_is_return_minus_value():
    """With lambda = 1 the advantage is the discounted n-step return minus V(s_t) (standard A3C)."""
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_steps=6, advantage="nstep", gamma=0.9, policy_kwargs=TINY, seed=0)
    model.learn(6)
    buf = model.rollout_buffer
    rewards, values, starts = buf.rewards[:, 0], buf.values[:, 0], buf.episode_starts[:, 0]
    assert not starts[1:].any(), "the check below assumes no episode ended in the rollout"
    last_value = buf.returns[-1, 0] - rewards[-1]  # R_T = r_T + gamma V(s_{T+1})
    ret, expected = last_value / 0.9, []
    for r in rewards[::-1]:
        ret = r + 0.9 * ret
        expected.append(ret)
    assert np.allclose(buf.returns[:, 0], expected[::-1], atol=1e-5)
    assert np.allclose(buf.advantages[:, 0], buf.returns[:, 0] - values, atol=1e-5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(n_steps=0), "n_steps must be an integer >= 1"),
        (dict(n_steps=2.5), "n_steps must be an integer >= 1"),
        (dict(gae_lambda=1.5), r"gae_lambda must be in \[0, 1\]"),
        (dict(gae_lambda=-0.1), r"gae_lambda must be in \[0, 1\]"),
        (dict(gamma=2.0), r"gamma must be in \[0, 1\]"),
        (dict(learning_rate=-1.0), "learning_rate must be a finite number > 0"),
        (dict(max_grad_norm=0.0), "max_grad_norm"),
        (dict(advantage="td"), "accepted values: gae, nstep"),
        (dict(advantage="nstep", gae_lambda=0.9), "n-step returns"),
        (dict(noise_resample="episode"), "accepted values: rollout, step"),
        (dict(normalize_advantage="global"), "accepted values: 'running', 'batch', False"),
        (dict(advantage_ema=1.0), r"advantage_ema must be a float in \[0, 1\)"),
        (dict(policy_kwargs=dict(noise_type="gaussian")), "accepted values: independent, factorized"),
        (dict(policy_kwargs=dict(noise_init="xavier")), "accepted values: deepmind, kaiming"),
        (dict(policy_kwargs=dict(sigma_init=-0.5)), "sigma_init must be a finite number >= 0"),
    ],
)
def test_bad_hyperparameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NoisyA3C("NoisyMlpPolicy", "CartPole-v1", **kwargs)


@pytest.mark.parametrize("algo", [NoisyA3C, NoisyPPO])
def test_unknown_policy_lists_names(algo):
    with pytest.raises(ValueError, match="NoisyMlpPolicy, NoisyCnnPolicy, NoisyMultiInputPolicy"):
        algo("NoisyFooPolicy", "CartPole-v1")


@pytest.mark.parametrize("algo", [NoisyA3C, NoisyPPO])
def test_dict_observations_need_multi_input(algo):
    with pytest.raises(ValueError, match="use NoisyMultiInputPolicy"):
        algo("NoisyMlpPolicy", SimpleMultiObsEnv())


def test_unsupported_action_space():
    class TupleEnv(IdentityEnv):
        def __init__(self):
            super().__init__(2)
            self.action_space = gym.spaces.Tuple((gym.spaces.Discrete(2), gym.spaces.Discrete(3)))

    with pytest.raises(ValueError, match="supports Discrete, MultiDiscrete, MultiBinary, Box action spaces"):
        NoisyA3C("NoisyMlpPolicy", TupleEnv())


class NaNRewardEnv(IdentityEnvBox):
    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        return obs, float("nan"), terminated, truncated, info


def test_nan_loss_raises_and_keeps_weights(tmp_path):
    model = NoisyA3C("NoisyMlpPolicy", NaNRewardEnv(), n_steps=4, policy_kwargs=TINY)
    before = {k: v.clone() for k, v in model.policy.named_parameters()}
    with pytest.raises(NonFiniteLossError, match="loss is not finite at update 1"):
        model.learn(8)
    for key, value in model.policy.named_parameters():  # mu and sigma untouched (epsilon was redrawn)
        assert th.equal(value, before[key]), key
    model.save(tmp_path / "still_saves")


def test_box_learning_smoke():
    model = NoisyA3C("NoisyMlpPolicy", IdentityEnvBox(ep_length=20), n_steps=8, policy_kwargs=TINY, seed=0)
    model.learn(200)
    mean, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=2)
    assert np.isfinite(mean)


def test_tensorboard_and_progress_bar(tmp_path):
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", policy_kwargs=TINY, tensorboard_log=str(tmp_path))
    model.learn(200, progress_bar=True, log_interval=1)
    runs = list(tmp_path.glob("NoisyA3C_*"))
    assert runs and any(p.name.startswith("events.out.tfevents") for p in runs[0].iterdir())


@pytest.mark.parametrize("advantage", ["gae", "nstep"])
def test_plain_policy_matches_sb3_a2c(advantage):
    """Without noise, NoisyA3C's update is SB3's A2C update: same seed, same weights, bit for bit."""
    from stable_baselines3 import A2C

    kwargs = dict(n_steps=5, gamma=0.97, ent_coef=0.01, vf_coef=0.5, seed=3, policy_kwargs=TINY)
    norm = "batch" if advantage == "gae" else False
    ours = NoisyA3C("MlpPolicy", "CartPole-v1", advantage=advantage, normalize_advantage=norm, **kwargs)
    ours.learn(100)  # before building the other model: both draw from torch's global generator
    theirs = A2C(
        "MlpPolicy",
        "CartPole-v1",
        gae_lambda=ours.gae_lambda,
        normalize_advantage=bool(norm),
        **kwargs,
    )
    theirs.learn(100)
    for (name, a), (_, b) in zip(ours.policy.state_dict().items(), theirs.policy.state_dict().items(), strict=True):
        assert th.equal(a, b), name
