import math

import pytest
import torch as th
from torch import nn

from sb3_noisy_a3c.noisy import NoiseConfig, NoisyLinear, kaiming_std, replace_linear_layers, scale_noise

KINDS = [("independent", "deepmind"), ("factorized", "deepmind"), ("independent", "kaiming"), ("factorized", "kaiming")]


@pytest.mark.parametrize(("noise_type", "noise_init"), KINDS)
def test_shapes_and_buffers(noise_type, noise_init):
    layer = NoisyLinear(7, 3, noise_type=noise_type, noise_init=noise_init)
    assert layer(th.randn(5, 7)).shape == (5, 3)
    params = dict(layer.named_parameters())
    buffers = dict(layer.named_buffers())
    assert set(params) == {"weight_mu", "weight_sigma", "bias_mu", "bias_sigma"}
    assert set(buffers) == {"weight_epsilon", "bias_epsilon"}
    # epsilon is saved with the state dict
    assert {"weight_epsilon", "bias_epsilon"} <= set(layer.state_dict())


def test_deepmind_independent_init():
    th.manual_seed(0)
    p = 50
    layer = NoisyLinear(p, 400, noise_type="independent", noise_init="deepmind")
    bound = math.sqrt(3 / p)
    assert layer.weight_mu.abs().max() <= bound
    assert layer.weight_mu.abs().max() > 0.95 * bound  # spans the interval
    assert th.allclose(layer.weight_sigma, th.full_like(layer.weight_sigma, 0.017))
    assert th.allclose(layer.bias_sigma, th.full_like(layer.bias_sigma, 0.017))


def test_deepmind_factorized_init():
    th.manual_seed(0)
    p = 64
    layer = NoisyLinear(p, 300, noise_type="factorized", noise_init="deepmind")
    assert layer.weight_mu.abs().max() <= 1 / math.sqrt(p)
    assert th.allclose(layer.weight_sigma, th.full_like(layer.weight_sigma, 0.5 / math.sqrt(p)))
    layer2 = NoisyLinear(p, 3, noise_type="factorized", noise_init="deepmind", sigma_init=0.25)
    assert th.allclose(layer2.weight_sigma, th.full_like(layer2.weight_sigma, 0.25 / math.sqrt(p)))


@pytest.mark.parametrize("negative_slope", [0.0, 0.2])
def test_kaiming_epsilon_matches_eq9(negative_slope):
    """Eq. (9): eps_w ~ N(0, theta^2), theta = sqrt(2 / ((1 + c^2) f)); eps_b ~ N(0, 1)."""
    th.manual_seed(0)
    fan_in = 32
    layer = NoisyLinear(fan_in, 64, noise_type="independent", noise_init="kaiming", negative_slope=negative_slope)
    theta = math.sqrt(2 / ((1 + negative_slope**2) * fan_in))
    assert kaiming_std(fan_in, negative_slope) == pytest.approx(theta)
    w, b = [], []
    for _ in range(200):
        layer.sample_noise()
        w.append(layer.weight_epsilon.clone())
        b.append(layer.bias_epsilon.clone())
    w_all, b_all = th.stack(w), th.stack(b)
    assert w_all.mean().item() == pytest.approx(0.0, abs=0.01 * theta)
    assert w_all.std().item() == pytest.approx(theta, rel=0.02)
    assert b_all.std().item() == pytest.approx(1.0, rel=0.03)
    # sigma_w is drawn from a Kaiming normal too
    assert layer.weight_sigma.std().item() == pytest.approx(theta, rel=0.1)


def test_independent_deepmind_epsilon_standard_normal():
    th.manual_seed(1)
    layer = NoisyLinear(20, 50, noise_type="independent", noise_init="deepmind")
    draws = []
    for _ in range(100):
        layer.sample_noise()
        draws.append(layer.weight_epsilon.clone())
    eps = th.stack(draws)
    assert eps.std().item() == pytest.approx(1.0, rel=0.02)
    # each weight gets its own draw: entries are uncorrelated
    corr = th.corrcoef(eps.reshape(100, -1).T[:50])
    off_diag = corr[~th.eye(50, dtype=th.bool)]
    assert off_diag.abs().mean() < 0.12


@pytest.mark.parametrize("noise_init", ["deepmind", "kaiming"])
def test_factorized_epsilon_is_rank_one(noise_init):
    th.manual_seed(0)
    layer = NoisyLinear(16, 12, noise_type="factorized", noise_init=noise_init)
    for _ in range(5):
        layer.sample_noise()
        assert th.linalg.matrix_rank(layer.weight_epsilon).item() == 1
        # the bias noise is the output vector f(eps_out): its outer product structure holds
        ratio = layer.weight_epsilon / layer.bias_epsilon.unsqueeze(1)
        assert th.allclose(ratio, ratio[0].expand_as(ratio), atol=1e-4)


def test_factorized_statistics():
    """E[f(x)^2] = E|x| = sqrt(2/pi) for x ~ N(0, 1), so Var(eps_ij) = 2/pi."""
    th.manual_seed(0)
    layer = NoisyLinear(40, 40, noise_type="factorized", noise_init="deepmind")
    draws = []
    for _ in range(400):
        layer.sample_noise()
        draws.append(layer.weight_epsilon.clone())
    var = th.stack(draws).var().item()
    assert var == pytest.approx(2 / math.pi, rel=0.05)
    x = th.tensor([-4.0, -1.0, 0.0, 0.25, 9.0])
    assert th.allclose(scale_noise(x), th.tensor([-2.0, -1.0, 0.0, 0.5, 3.0]))


@pytest.mark.parametrize(("noise_type", "noise_init"), KINDS)
def test_gradients_reach_mu_and_sigma(noise_type, noise_init):
    layer = NoisyLinear(5, 4, noise_type=noise_type, noise_init=noise_init)
    layer(th.randn(8, 5)).pow(2).sum().backward()
    for name in ("weight_mu", "weight_sigma", "bias_mu", "bias_sigma"):
        grad = getattr(layer, name).grad
        assert grad is not None and grad.abs().sum() > 0, name
    assert not layer.weight_epsilon.requires_grad


def test_noise_off_equals_plain_linear():
    layer = NoisyLinear(6, 3)
    x = th.randn(4, 6)
    plain = nn.Linear(6, 3)
    with th.no_grad():
        plain.weight.copy_(layer.weight_mu)
        plain.bias.copy_(layer.bias_mu)
    layer.remove_noise()
    assert th.allclose(layer(x), plain(x))
    layer.set_noise(True)
    assert not th.allclose(layer(x), plain(x))
    expected = x @ (layer.weight_mu + layer.weight_sigma * layer.weight_epsilon).T + (
        layer.bias_mu + layer.bias_sigma * layer.bias_epsilon
    )
    assert th.allclose(layer(x), expected, atol=1e-6)


def test_train_eval_do_not_switch_noise():
    layer = NoisyLinear(6, 3)
    x = th.randn(4, 6)
    out = layer(x)
    layer.eval()
    assert layer.noise_enabled
    assert th.allclose(layer(x), out)
    layer.remove_noise()
    layer.train()
    assert not layer.noise_enabled


def test_noise_changes_only_on_sample():
    layer = NoisyLinear(6, 3)
    x = th.randn(4, 6)
    a, b = layer(x), layer(x)
    assert th.equal(a, b)
    layer.sample_noise()
    assert not th.allclose(layer(x), a)


def test_generator_reproducible():
    layer = NoisyLinear(6, 3)
    layer.sample_noise(th.Generator().manual_seed(3))
    first = layer.weight_epsilon.clone()
    layer.sample_noise(th.Generator().manual_seed(3))
    assert th.equal(first, layer.weight_epsilon)


def test_to_moves_buffers_and_dtype():
    layer = NoisyLinear(6, 3).to(th.float64)
    assert layer.weight_epsilon.dtype == th.float64
    layer.sample_noise()
    assert layer(th.randn(2, 6, dtype=th.float64)).dtype == th.float64


def test_state_dict_round_trip():
    a = NoisyLinear(6, 3, noise_type="factorized")
    b = NoisyLinear(6, 3, noise_type="factorized")
    b.load_state_dict(a.state_dict())
    x = th.randn(2, 6)
    assert th.equal(a(x), b(x))


def test_replace_linear_layers():
    net = nn.Sequential(nn.Linear(4, 8), nn.Tanh(), nn.Sequential(nn.Linear(8, 2)))
    assert replace_linear_layers(net, NoiseConfig("factorized", "deepmind")) == 2
    assert isinstance(net[0], NoisyLinear) and isinstance(net[2][0], NoisyLinear)
    assert net(th.randn(3, 4)).shape == (3, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"noise_type": "gaussian"}, "independent, factorized"),
        ({"noise_init": "xavier"}, "deepmind, kaiming"),
        ({"sigma_init": -0.1}, ">= 0"),
        ({"sigma_init": float("nan")}, ">= 0"),
        ({"negative_slope": -1.0}, ">= 0"),
    ],
)
def test_bad_configuration(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NoisyLinear(4, 2, **kwargs)


def test_bad_sizes():
    with pytest.raises(ValueError, match=">= 1"):
        NoisyLinear(0, 2)


@pytest.mark.parametrize("noise_type", ["independent", "factorized"])
def test_per_sample_noise_matches_each_draw(noise_type):
    layer = NoisyLinear(5, 3, noise_type=noise_type, noise_init="kaiming")
    draws = []
    for _ in range(3):
        layer.sample_noise()
        draws.append((layer.weight_epsilon.clone(), layer.bias_epsilon.clone()))
    x, index = th.randn(7, 5), th.tensor([2, 0, 1, 2, 2, 0, 1])
    layer.use_sample_noise(th.stack([w for w, _ in draws]), th.stack([b for _, b in draws]), index)
    out = layer(x)
    layer.use_sample_noise(None, None, None)
    for i, d in enumerate(index.tolist()):
        weight = layer.weight_mu + layer.weight_sigma * draws[d][0]
        expected = x[i] @ weight.T + layer.bias_mu + layer.bias_sigma * draws[d][1]
        th.testing.assert_close(out[i], expected)
