import numpy as np
import pytest
import torch as th
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import (
    FakeImageEnv,
    IdentityEnv,
    IdentityEnvBox,
    IdentityEnvMultiBinary,
    IdentityEnvMultiDiscrete,
    SimpleMultiObsEnv,
)

from sb3_noisy_a3c import NoisyA3C, NoisyLinear, NoisyPPO
from sb3_noisy_a3c.policies import NoisyActorCriticCnnPolicy, NoisyActorCriticPolicy, NoisyMultiInputActorCriticPolicy

ACTION_ENVS = {
    "discrete": lambda: IdentityEnv(4),
    "multidiscrete": lambda: IdentityEnvMultiDiscrete(2),
    "multibinary": lambda: IdentityEnvMultiBinary(3),
    "box": lambda: IdentityEnvBox(),
}


def test_registered_names():
    for algo in (NoisyA3C, NoisyPPO):
        assert algo.policy_aliases["NoisyMlpPolicy"] is NoisyActorCriticPolicy
        assert algo.policy_aliases["NoisyCnnPolicy"] is NoisyActorCriticCnnPolicy
        assert algo.policy_aliases["NoisyMultiInputPolicy"] is NoisyMultiInputActorCriticPolicy


@pytest.mark.parametrize("space", list(ACTION_ENVS))
def test_heads_are_noisy_for_every_action_space(space):
    model = NoisyA3C("NoisyMlpPolicy", ACTION_ENVS[space](), n_steps=8, policy_kwargs=dict(net_arch=[16]), seed=0)
    assert isinstance(model.policy.action_net, NoisyLinear)
    assert isinstance(model.policy.value_net, NoisyLinear)
    names = {name for name, _ in model.policy.noisy_layers()}
    assert names == {"action_net", "value_net"}
    model.learn(64)


def test_noisy_extractor_option():
    model = NoisyA3C("NoisyMlpPolicy", IdentityEnv(3), policy_kwargs=dict(net_arch=[16, 16], noisy_extractor=True))
    names = {name for name, _ in model.policy.noisy_layers()}
    assert {"mlp_extractor.policy_net.0", "mlp_extractor.policy_net.2", "mlp_extractor.value_net.0"} <= names
    assert not any(isinstance(m, th.nn.Linear) for m in model.policy.modules())


def test_heads_can_be_plain():
    kwargs = dict(net_arch=[8], noisy_value_net=False)
    model = NoisyA3C("NoisyMlpPolicy", IdentityEnv(3), policy_kwargs=kwargs)
    assert isinstance(model.policy.action_net, NoisyLinear)
    assert isinstance(model.policy.value_net, th.nn.Linear)


def test_cnn_policy_noisy_fc_layer():
    env = FakeImageEnv(screen_height=40, screen_width=40, n_channels=1)
    model = NoisyA3C(
        "NoisyCnnPolicy",
        env,
        n_steps=4,
        policy_kwargs=dict(noisy_extractor=True, features_extractor_kwargs=dict(features_dim=32)),
    )
    assert isinstance(model.policy.features_extractor.linear[0], NoisyLinear)
    model.learn(16)


def test_multi_input_policy():
    model = NoisyA3C("NoisyMultiInputPolicy", SimpleMultiObsEnv(), n_steps=4, policy_kwargs=dict(net_arch=[16]))
    assert isinstance(model.policy.action_net, NoisyLinear)
    model.learn(16)


@pytest.mark.parametrize("noise_init", ["deepmind", "kaiming"])
@pytest.mark.parametrize("noise_type", ["independent", "factorized"])
def test_ortho_init_does_not_overwrite_noisy_init(noise_type, noise_init):
    th.manual_seed(0)
    model = NoisyA3C(
        "NoisyMlpPolicy",
        IdentityEnv(4),
        policy_kwargs=dict(net_arch=[64], noise_type=noise_type, noise_init=noise_init, ortho_init=True, mu_init="noisynet"),
    )
    head = model.policy.action_net
    p = head.in_features
    bound = np.sqrt(3 / p) if noise_type == "independent" else 1 / np.sqrt(p)
    # SB3 would give the action net orthogonal weights of gain 0.01: tiny and orthonormal rows
    assert head.weight_mu.abs().max() <= bound + 1e-6
    assert head.weight_mu.abs().max() > 0.5 * bound
    if noise_init == "deepmind":
        expected_sigma = 0.017 if noise_type == "independent" else 0.5 / np.sqrt(p)
        assert th.allclose(head.weight_sigma, th.full_like(head.weight_sigma, float(expected_sigma)))
    # the plain hidden layers did get SB3's orthogonal init (gain sqrt(2))
    w = model.policy.mlp_extractor.policy_net[0].weight
    gram = w.T @ w if w.shape[0] >= w.shape[1] else w @ w.T
    assert th.allclose(gram, 2 * th.eye(gram.shape[0]), atol=1e-4)


@pytest.mark.parametrize("noisy_extractor", [False, True])
def test_mu_init_sb3_keeps_sb3_weights(noisy_extractor):
    kwargs = dict(net_arch=[64], ortho_init=True, noisy_extractor=noisy_extractor)
    plain = A2C("MlpPolicy", IdentityEnv(4), seed=3, policy_kwargs=dict(net_arch=[64])).policy
    noisy = NoisyA3C("NoisyMlpPolicy", IdentityEnv(4), seed=3, policy_kwargs=dict(mu_init="sb3", **kwargs)).policy
    # the action head's means are SB3's orthogonal weights of gain 0.01: the first policy is near uniform
    w = noisy.action_net.weight_mu
    assert th.allclose(w @ w.T, 1e-4 * th.eye(4), atol=1e-8)
    assert th.allclose(noisy.value_net.weight_mu.norm(), th.tensor(1.0), atol=1e-5)
    assert th.allclose(noisy.action_net.weight_sigma, th.full_like(w, 0.017))
    if noisy_extractor:
        hidden = noisy.mlp_extractor.policy_net[0].weight_mu
        gram = hidden.T @ hidden if hidden.shape[0] >= hidden.shape[1] else hidden @ hidden.T
        assert th.allclose(gram, 2 * th.eye(gram.shape[0]), atol=1e-4)
    # the same seed gives SB3's plain policy the same hidden weights, and the heads the same means
    if not noisy_extractor:
        assert th.equal(plain.mlp_extractor.policy_net[0].weight, noisy.mlp_extractor.policy_net[0].weight)
        assert th.equal(plain.action_net.weight, noisy.action_net.weight_mu)
    with th.no_grad():
        noisy.set_noise(False)
        logits = noisy.action_net(th.randn(32, 64))
    assert logits.abs().max() < 0.1
    # saved and loaded with the option
    model = NoisyA3C("NoisyMlpPolicy", IdentityEnv(4), policy_kwargs=dict(mu_init="sb3"))
    assert model.policy._get_constructor_parameters()["mu_init"] == "sb3"


def test_the_plain_constructor_starts_from_sb3s_weights_and_the_tuned_settings_from_noisynets(tmp_path):
    # the default (docs/modules/noisy_a3c.md, "Defaults"): the heads' means are SB3's A2C's, seed for seed
    plain = A2C("MlpPolicy", IdentityEnv(4), seed=3).policy
    noisy = NoisyA3C("NoisyMlpPolicy", IdentityEnv(4), seed=3).policy
    assert noisy.mu_init == "sb3" and th.equal(plain.action_net.weight, noisy.action_net.weight_mu)
    assert NoisyPPO("NoisyMlpPolicy", IdentityEnv(4), seed=3).policy.mu_init == "sb3"
    # the presets and the packaged YAML blocks keep the NoisyNet means they were measured with, unless they say
    from sb3_noisy_a3c.common.hyperparams import load_hyperparams
    from sb3_noisy_a3c.presets import get_preset

    assert load_hyperparams("CartPole-v1")["policy_kwargs"]["mu_init"] == "noisynet"
    assert load_hyperparams("CartPole-v1", algo="noisy_ppo")["policy_kwargs"]["mu_init"] == "noisynet"
    own = tmp_path / "h.yml"
    own.write_text("E-v0:\n  policy: NoisyMlpPolicy\n")
    assert "policy_kwargs" not in load_hyperparams("E-v0", own)  # a user's own file: the policies' default
    _, kwargs = get_preset("improved-indep").apply("NoisyMlpPolicy", {})
    assert kwargs["policy_kwargs"]["mu_init"] == "noisynet"
    _, kwargs = get_preset("improved-indep").apply("NoisyMlpPolicy", {"policy_kwargs": {"mu_init": "sb3"}})
    assert kwargs["policy_kwargs"]["mu_init"] == "sb3"
    assert "mu_init" not in get_preset("a3c").apply("NoisyMlpPolicy", {})[1]["policy_kwargs"]


def test_mu_init_rejects_unknown_value():
    with pytest.raises(ValueError, match=r"mu_init.*noisynet, sb3"):
        NoisyA3C("NoisyMlpPolicy", IdentityEnv(4), policy_kwargs=dict(mu_init="zeros"))


def test_noise_is_on_during_rollouts_despite_eval_mode():
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_steps=5, policy_kwargs=dict(net_arch=[16]), seed=0)
    seen = []

    def spy(module, args, output):
        seen.append((module.training, module.noise_enabled, module.weight_epsilon.clone()))

    model.policy.action_net.register_forward_hook(spy)
    model.learn(20)  # 4 rollouts of 5 steps, each followed by one update
    acting = [s for s in seen if not s[0]]
    assert acting, "no forward pass in eval mode was seen"
    assert all(enabled for _, enabled, _ in acting)
    # one noise sample per rollout: 5 acting passes share it, the next rollout draws another
    eps = [e for _, _, e in seen]
    assert th.equal(eps[0], eps[4])
    assert not th.equal(eps[0], eps[-1])


def test_noise_held_for_the_update_of_its_rollout():
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_steps=5, policy_kwargs=dict(net_arch=[16]), seed=0)
    seen = []
    model.policy.action_net.register_forward_hook(lambda m, a, o: seen.append((m.training, m.weight_epsilon.clone())))
    model.learn(5)  # one rollout (5 eval-mode passes) then one update (train mode)
    train_eps = [e for training, e in seen if training]
    eval_eps = [e for training, e in seen if not training]
    assert len(train_eps) == 1
    assert all(th.equal(train_eps[0], e) for e in eval_eps)


def test_per_step_resampling():
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_steps=5, noise_resample="step", policy_kwargs=dict(net_arch=[16]))
    seen = []
    model.policy.action_net.register_forward_hook(lambda m, a, o: seen.append(m.weight_epsilon.clone()))
    model.learn(5)
    assert not th.equal(seen[0], seen[1])


def test_predict_deterministic_uses_mean_weights():
    model = NoisyA3C("NoisyMlpPolicy", IdentityEnvBox(), policy_kwargs=dict(net_arch=[8], sigma_init=5.0), seed=0)
    obs = np.array([0.3], dtype=np.float32)
    policy = model.policy
    with policy.mean_weights():
        mean_action = policy.get_distribution(policy.obs_to_tensor(obs)[0]).distribution.mean
    action, _ = model.predict(obs, deterministic=True)
    assert np.allclose(action, np.clip(mean_action.detach().numpy()[0], -1, 1), atol=1e-6)
    # the noise state is restored after predict, and the noisy mean differs from the mean-weight one
    assert all(layer.noise_enabled for _, layer in policy.noisy_layers())
    noisy_mean = policy.get_distribution(policy.obs_to_tensor(obs)[0]).distribution.mean
    assert not th.allclose(noisy_mean, mean_action)


def test_predict_stochastic_keeps_noise():
    model = NoisyA3C("NoisyMlpPolicy", IdentityEnv(6), policy_kwargs=dict(net_arch=[8], sigma_init=3.0), seed=0)
    obs = np.array(2)
    policy = model.policy
    t = policy.obs_to_tensor(obs)[0]
    noisy_logits = policy.get_distribution(t).distribution.logits
    with policy.mean_weights():
        mean_logits = policy.get_distribution(t).distribution.logits
    assert not th.allclose(noisy_logits, mean_logits)
    model.predict(obs, deterministic=False)
    assert all(layer.noise_enabled for _, layer in policy.noisy_layers())


def test_sigma_logged(tmp_path):
    from stable_baselines3.common.logger import configure

    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_steps=5, policy_kwargs=dict(net_arch=[8]))
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(500, log_interval=1)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    assert "noise/sigma_mean_action_net" in header
    assert "noise/sigma_mean_value_net" in header


@pytest.mark.parametrize("algo", [NoisyA3C, NoisyPPO])
def test_use_sde_with_noisy_heads(algo):
    # gSDE's distribution takes its mean from the noisy action head; its exploration matrix adds to it
    model = algo("NoisyMlpPolicy", IdentityEnvBox(), use_sde=True, n_steps=8, policy_kwargs=dict(net_arch=[8]), seed=0)
    assert isinstance(model.policy.action_net, NoisyLinear)
    assert model.policy.use_sde and model.policy.log_std.shape == (8, 1)
    model.learn(32)
    obs, _ = IdentityEnvBox().reset(seed=0)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_noisy_ppo_holds_noise_through_its_epochs():
    model = NoisyPPO("NoisyMlpPolicy", "CartPole-v1", n_steps=16, batch_size=8, n_epochs=3, policy_kwargs=dict(net_arch=[8]))
    seen = []
    model.policy.action_net.register_forward_hook(lambda m, a, o: seen.append((m.training, m.weight_epsilon.clone())))
    model.learn(16)  # one rollout, then 3 epochs x 2 minibatches
    train_eps = [e for training, e in seen if training]
    assert len(train_eps) == 6
    assert all(th.equal(train_eps[0], e) for _, e in seen)
    model.learn(16, reset_num_timesteps=False)
    assert not th.equal(seen[-1][1], train_eps[0])


class _LogProbGaps:
    """Mixin of the test algorithms below: the gap between each batch's log-probabilities before the update
    (under the noise the training step uses) and those recorded when the actions were chosen."""

    def _compute_loss(self, data, *args):
        if not getattr(self, "_checked", False):  # the first batch after a rollout: the weights that acted
            actions = data.actions.long().flatten()
            with th.no_grad():
                _, log_prob, _ = self.policy.evaluate_actions(data.observations, actions)
            self.gaps.append((log_prob - data.old_log_prob).abs().max().item())
            self._checked = True
        return super()._compute_loss(data, *args)

    def collect_rollouts(self, *args, **kwargs):
        self._checked = False
        return super().collect_rollouts(*args, **kwargs)


class _CheckedA3C(_LogProbGaps, NoisyA3C):
    gaps: list


class _CheckedPPO(_LogProbGaps, NoisyPPO):
    gaps: list


@pytest.mark.parametrize("noise_type", ["independent", "factorized"])
@pytest.mark.parametrize("algo", [_CheckedA3C, _CheckedPPO])
def test_step_resampling_learns_on_the_noise_that_chose_each_action(algo, noise_type):
    extra = dict(n_epochs=2, batch_size=24) if algo is _CheckedPPO else {}
    policy_kwargs = dict(net_arch=[16], noise_type=noise_type, noise_init="kaiming", noisy_extractor=True)
    env = make_vec_env("CartPole-v1", n_envs=3, seed=0)
    model = algo("NoisyMlpPolicy", env, n_steps=8, noise_resample="step", policy_kwargs=policy_kwargs, seed=0, **extra)
    model.gaps = []
    model.learn(3 * 8 * 3)
    assert len(model.gaps) == 3
    assert max(model.gaps) < 1e-5  # each sample evaluated under its own step's noise, not the last draw
