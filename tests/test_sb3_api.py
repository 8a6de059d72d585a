"""SB3's A2C API on NoisyA3C: gSDE, ``load(policy_kwargs=...)``, and the runner of SB3's own tests."""

import pytest
import torch as th
from stable_baselines3 import A2C

from benchmarks.sb3_suite import main as sb3_suite_main
from benchmarks.sb3_suite import make_stand_in
from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.policies import NoisyActorCriticPolicy
from tests.subprocesses import run_python


def _same_weights(a: th.nn.Module, b: th.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(th.equal(sa[k], sb[k]) for k in sa)


@pytest.mark.parametrize("sde_sample_freq", [-1, 4])
def test_use_sde_with_sb3_policy_is_a2c(sde_sample_freq):
    kwargs = dict(use_sde=True, sde_sample_freq=sde_sample_freq, n_steps=8, policy_kwargs=dict(net_arch=[16]), seed=1)
    ours = NoisyA3C("MlpPolicy", "Pendulum-v1", **kwargs).learn(64)
    theirs = A2C("MlpPolicy", "Pendulum-v1", **kwargs).learn(64)
    assert ours.use_sde and ours.sde_sample_freq == sde_sample_freq
    assert _same_weights(ours.policy, theirs.policy)


@pytest.mark.parametrize("bad", [-2, 1.5, True])
def test_bad_sde_sample_freq(bad):
    with pytest.raises(ValueError, match="sde_sample_freq must be an int >= -1"):
        NoisyA3C("MlpPolicy", "Pendulum-v1", use_sde=True, sde_sample_freq=bad)


def test_use_sde_needs_box_actions():
    with pytest.raises(ValueError, match="continuous actions"):
        NoisyA3C("MlpPolicy", "CartPole-v1", use_sde=True)


@pytest.mark.parametrize("policy", ["MlpPolicy", "NoisyMlpPolicy"])
@pytest.mark.parametrize("use_rms_prop", [True, False])
def test_load_with_the_policy_kwargs_it_was_built_with(tmp_path, policy, use_rms_prop):
    policy_kwargs = dict(net_arch=[16])
    model = NoisyA3C(policy, "CartPole-v1", policy_kwargs=policy_kwargs, use_rms_prop=use_rms_prop, seed=0)
    model.save(tmp_path / "model.zip")
    loaded = NoisyA3C.load(tmp_path / "model.zip", policy_kwargs=policy_kwargs)
    assert loaded.policy_kwargs == model.policy_kwargs  # the stored ones, optimizer included
    assert _same_weights(loaded.policy, model.policy)
    # the stored dict itself is accepted too, and a different one is refused as by SB3
    NoisyA3C.load(tmp_path / "model.zip", policy_kwargs=dict(model.policy_kwargs))
    with pytest.raises(ValueError, match="do not equal the stored policy kwargs"):
        NoisyA3C.load(tmp_path / "model.zip", policy_kwargs=dict(net_arch=[32]))


def test_load_refuses_a_missing_optimizer_that_was_not_the_default(tmp_path):
    policy_kwargs = dict(net_arch=[16], optimizer_class=th.optim.SGD, optimizer_kwargs=dict(momentum=0.5))
    NoisyA3C("MlpPolicy", "CartPole-v1", policy_kwargs=policy_kwargs).save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match="do not equal the stored policy kwargs"):
        NoisyA3C.load(tmp_path / "model.zip", policy_kwargs=dict(net_arch=[16]))


def test_sb3_suite_stand_ins():
    sb3 = make_stand_in("sb3")
    noisy = make_stand_in("noisy")
    assert sb3.__name__ == noisy.__name__ == "A2C"  # SB3's test ids, selected by -k "A2C or a2c"
    assert issubclass(sb3, NoisyA3C) and issubclass(noisy, NoisyA3C)
    assert sb3.policy_aliases["MlpPolicy"] is NoisyA3C.policy_aliases["MlpPolicy"]
    assert noisy.policy_aliases["MlpPolicy"] is NoisyActorCriticPolicy
    assert make_stand_in("a2c") is A2C


def test_sb3_suite_rebinds_a2c_for_later_imports():
    code = (
        "from benchmarks.sb3_suite import make_stand_in, rebind_a2c\n"
        "rebind_a2c(make_stand_in('noisy'))\n"
        "from stable_baselines3 import A2C\n"
        "from stable_baselines3.a2c import A2C as A2C2\n"
        "from sb3_noisy_a3c import NoisyA3C\n"
        "assert A2C is A2C2 and issubclass(A2C, NoisyA3C)\n"
        "assert type(A2C('MlpPolicy', 'CartPole-v1').policy).__name__ == 'NoisyActorCriticPolicy'\n"
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr


def test_sb3_suite_needs_sb3_tests_folder(tmp_path, capsys):
    with pytest.raises(SystemExit):
        sb3_suite_main([str(tmp_path)])
    assert "is not SB3's tests folder" in capsys.readouterr().err
