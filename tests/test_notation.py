"""rl-zoo's notation in YAML files is read as data: hostile strings are refused, every real block still loads."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch as th
import yaml
from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
from stable_baselines3.common.torch_layers import NatureCNN
from torch import nn

from sb3_noisy_a3c.common.hyperparams import HYPERPARAMS_DIR, load_hyperparams, normalize_kwargs, parse_value
from sb3_noisy_a3c.common.notation import MAX_LENGTH, named_classes, parse_kwargs, register_class
from sb3_noisy_a3c.common.torch_layers import MinAtarCNN

rl_zoo3 = pytest.importorskip("rl_zoo3")
ZOO_DIR = Path(rl_zoo3.__file__).resolve().parent / "hyperparams"

HOSTILE = [
    # calls of torch functions: the issue's own example wrote a file
    ("dict(net_arch=[th.save(th.zeros(1), 'written_by_yaml.pt')])", "a call of 'th.save'"),
    ("dict(x=th.load('model.pt', weights_only=False))", "a call of 'th.load'"),
    ("dict(x=torch.hub.load('a', 'b'))", "a call of 'torch.hub.load'"),
    ("th.manual_seed(0)", "a call of 'th.manual_seed'"),
    # __import__ and builtins
    ("__import__('os').system('touch pwned')", "a call of"),
    ("dict(x=__builtins__)", "'__builtins__' is not in the registry"),
    ("dict(x=eval('1'))", "a call of 'eval'"),
    ("open('/etc/passwd')", "a call of 'open'"),
    # attribute walks to os or builtins
    ("dict(x=th.os.system)", "'th.os.system' is not in the registry"),
    ("dict(x=nn.ReLU.__init__.__globals__)", "is not in the registry"),
    ("dict(x=().__class__.__base__.__subclasses__())", "a call of"),
    ("dict(x=().__class__)", "the attribute"),
    ("dict(x='a'.join)", "the attribute"),
    ("dict(x=nn.ReLU.mro)", "'nn.ReLU.mro' is not in the registry"),
    ("dict(x=th.nn.functional.relu)", "'th.nn.functional.relu' is not in the registry"),
    ("th", "'th' is not in the registry"),
    # lambdas, comprehensions and other code
    ("dict(activation_fn=lambda x: x)", "a lambda"),
    ("dict(net_arch=[n for n in range(3)])", "a comprehension"),
    ("dict(net_arch={n: n for n in [1]})", "a comprehension"),
    ("dict(net_arch=list(n for n in [1]))", "a call of 'list'"),
    ("dict(x=1 + 2)", "an operator"),
    ("dict(x=[1][0])", "a subscript"),
    ("dict(x=f'{th}')", "an f-string"),
    ("dict(x=(y := 1))", "an assignment expression"),
    ("dict(x=1 if True else 2)", "a conditional expression"),
    ("dict(**{'net_arch': [1]})", "'\\*\\*'"),
    ("dict([('a', 1)])", "positional arguments"),
    ("{**{'a': 1}}", "'\\*\\*' unpacking"),
    ("dict(x=-nn.ReLU)", "a sign before"),
    ("dict(x=b'bytes')", "the constant"),
    # very long or deeply nested input
    ("[" * 5000 + "]" * 5000, "longer than"),
    ("dict(x=" + "[" * 50 + "]" * 50 + ")", "nested deeper"),
    ("dict(x='" + "a" * (MAX_LENGTH + 1) + "')", "longer than"),
    ("dict(net_arch=[64]", "cannot parse"),
]


@pytest.mark.parametrize(("text", "message"), HOSTILE)
def test_hostile_strings_are_refused_with_what_was_met(text, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=message) as info:
        parse_value("policy_kwargs", text)
    assert any(word in str(info.value) for word in ("accepted", "longer than", "nested deeper", "cannot parse"))
    assert list(tmp_path.iterdir()) == []  # nothing was written


def test_the_issue_example_writes_nothing_through_a_conf_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    conf = tmp_path / "h.yml"
    conf.write_text("CartPole-v0:\n  policy_kwargs: \"dict(net_arch=[th.save(th.zeros(1), 'written_by_yaml.pt')])\"\n")
    with pytest.raises(ValueError, match=r"a call of 'th\.save'"):
        load_hyperparams("CartPole-v0", conf)
    assert not (tmp_path / "written_by_yaml.pt").exists()


def test_unknown_name_suggests_close_ones():
    with pytest.raises(ValueError, match=r"did you mean nn\.ReLU"):
        parse_kwargs("policy_kwargs", "dict(activation_fn=nn.Relu)")


def test_notation_reads_the_values_rl_zoo_writes():
    text = "dict(net_arch=dict(pi=[64, 64], vf=[64]), activation_fn=nn.Tanh, log_std_init=-2.5, ortho_init=False)"
    assert parse_kwargs("policy_kwargs", text) == {
        "net_arch": {"pi": [64, 64], "vf": [64]},
        "activation_fn": nn.Tanh,
        "log_std_init": -2.5,
        "ortho_init": False,
    }
    assert parse_kwargs("k", "dict(optimizer_class=th.optim.Adam, optimizer_kwargs=dict(eps=1e-5, betas=(0.9, 0.99)))") == {
        "optimizer_class": th.optim.Adam,
        "optimizer_kwargs": {"eps": 1e-5, "betas": (0.9, 0.99)},
    }
    assert parse_kwargs("k", "{'norm_obs': True, 'clip_obs': 10.0}") == {"norm_obs": True, "clip_obs": 10.0}
    names = named_classes()
    for name, cls in [("RMSpropTFLike", RMSpropTFLike), ("MinAtarCNN", MinAtarCNN), ("NatureCNN", NatureCNN)]:
        assert names[name] is cls
    assert names["torch.nn.ReLU"] is names["th.nn.ReLU"] is names["nn.ReLU"] is nn.ReLU


def test_register_class_adds_a_name_and_refuses_functions():
    class MyExtractor(NatureCNN):
        pass

    register_class("my_pkg.MyExtractor", MyExtractor)
    assert parse_kwargs("k", "dict(features_extractor_class=my_pkg.MyExtractor)") == {"features_extractor_class": MyExtractor}
    with pytest.raises(ValueError, match="must name a class"):
        register_class("relu", th.relu)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="identifiers joined by dots"):
        register_class("not a name", MyExtractor)


def test_normalize_strings_go_through_the_same_reader():
    expected = {"gamma": 0.99, "norm_obs": True, "norm_reward": False}
    assert normalize_kwargs("dict(norm_obs=True, norm_reward=False)") == expected
    with pytest.raises(ValueError, match=r"a call of 'th\.save'"):
        normalize_kwargs("dict(norm_obs=th.save(1, 'x'))")


def _string_kwargs(files):
    for file in files:
        for env_id, block in yaml.safe_load(file.read_text()).items():
            for key, value in block.items():
                if key.endswith("_kwargs") and isinstance(value, str):
                    yield file.name, env_id, key, value


ZOO_FILES = sorted(ZOO_DIR.glob("*.yml"))
OUR_FILES = sorted(HYPERPARAMS_DIR.glob("*.yml"))


@pytest.mark.parametrize("file", [f for f in ZOO_FILES if f.stem in ("a2c", "ppo")] + OUR_FILES, ids=lambda f: f.name)
def test_every_block_parses_to_the_objects_rl_zoo_would_build(file):
    # rl-zoo's own reading is Python's eval with these names in scope; ours reads the same string as data
    scope = {"dict": dict, "nn": nn, "th": th, "torch": th, "RMSpropTFLike": RMSpropTFLike, "MinAtarCNN": MinAtarCNN}
    found = list(_string_kwargs([file]))
    assert found or file.stem not in ("a2c", "ppo", "noisy_a3c")
    for _, env_id, key, value in found:
        assert parse_value(key, value) == eval(value, {"__builtins__": {}}, scope), (env_id, key)


def test_every_rl_zoo_file_of_every_algorithm_parses():
    found = list(_string_kwargs(ZOO_FILES))
    assert len(found) > 100  # rl-zoo 2.x: about 180 strings over its files
    for _, _, key, value in found:
        parse_value(key, value)  # no ValueError: every notation rl-zoo uses is accepted
