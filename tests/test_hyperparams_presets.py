import pytest
from torch import nn

from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.common.hyperparams import default_hyperparams_file, load_hyperparams, split_hyperparams
from sb3_noisy_a3c.experiments import build_model
from sb3_noisy_a3c.noisy import NoisyLinear
from sb3_noisy_a3c.presets import LADDERS, PRESETS, get_preset


@pytest.mark.parametrize("algo", ["noisy_a3c", "noisy_ppo"])
def test_packaged_files_have_the_zoo_blocks(algo):
    for env_id in ("default", "atari", "CartPole-v0"):
        block = load_hyperparams(env_id, algo=algo)
        assert "policy" in block and "n_envs" in block
    assert default_hyperparams_file(algo).exists()


def test_fallbacks():
    assert load_hyperparams("Pendulum-v1") == load_hyperparams("default")
    assert load_hyperparams("BreakoutNoFrameskip-v4", atari=True)["policy"] == "NoisyCnnPolicy"


def test_policy_kwargs_string_is_parsed(tmp_path):
    f = tmp_path / "h.yml"
    f.write_text(
        "E-v0:\n  policy: NoisyMlpPolicy\n  learning_rate: lin_0.001\n"
        '  policy_kwargs: "dict(net_arch=[32], activation_fn=nn.ReLU, sigma_init=0.5)"\n'
    )
    block = load_hyperparams("E-v0", f)
    assert block["policy_kwargs"] == {"net_arch": [32], "activation_fn": nn.ReLU, "sigma_init": 0.5}
    assert block["learning_rate"](0.5) == pytest.approx(0.0005)
    run, kwargs = split_hyperparams(block)
    assert run == {"policy": "NoisyMlpPolicy"} and "learning_rate" in kwargs


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("E-v0: [1, 2\n", "not valid YAML"),
        ("- 1\n- 2\n", "must map env ids"),
        ("Other-v0: {n_envs: 2}\n", "no block for 'E-v0'"),
        ("E-v0: 3\n", "must be a mapping"),
        ("E-v0: {policy_kwargs: \"__import__('os').system('true')\"}\n", "is not accepted"),
        ('E-v0: {policy_kwargs: "dict(net_arch=[32]"}\n', "cannot parse"),
        ("E-v0: {learning_rate: lin_fast}\n", "linear schedule"),
    ],
)
def test_malformed_files(tmp_path, content, message):
    f = tmp_path / "h.yml"
    f.write_text(content)
    with pytest.raises(ValueError, match=message):
        load_hyperparams("E-v0", f)


def test_zoo_only_keys_are_reported():
    with pytest.raises(ValueError, match="callback"):
        split_hyperparams({"callback": "x", "n_steps": 5})
    # rl-zoo's normalize is a run setting: the trainers wrap the envs in VecNormalize
    assert split_hyperparams({"normalize": True, "n_steps": 5}) == ({"normalize": True}, {"n_steps": 5})


def test_missing_file():
    with pytest.raises(ValueError, match="does not exist"):
        load_hyperparams("E-v0", "/nonexistent/file.yml")


def test_preset_names():
    assert list(PRESETS) == ["a3c", "a3c-gae", "noisynet-indep", "noisynet-fact", "improved-indep", "improved-fact"]
    with pytest.raises(ValueError, match="accepted names: a3c, a3c-gae, noisynet-indep"):
        get_preset("improved")


@pytest.mark.parametrize("name", list(PRESETS))
def test_presets_build_the_variant(name):
    preset = get_preset(name)
    model, run = build_model("CartPole-v0", name, seed=0)
    assert isinstance(model, NoisyA3C)
    assert model.advantage == preset.advantage
    noisy = [m for m in model.policy.modules() if isinstance(m, NoisyLinear)]
    assert bool(noisy) == preset.noisy
    if preset.noisy:
        assert model.policy.noise_config.noise_type == preset.policy_kwargs["noise_type"]
        assert model.policy.noise_config.noise_init == preset.policy_kwargs["noise_init"]
    if preset.advantage == "nstep":
        assert model.gae_lambda == 1.0 and model.normalize_advantage is False
    else:  # the paper's lambda and standardisation, which the constructor's defaults leave out
        assert model.normalize_advantage == "running" and model.gae_lambda == 0.95
    assert model.ent_coef == 0.01
    assert run["n_envs"] == model.n_envs


def test_presets_keep_the_paper_settings_where_the_yaml_is_silent():
    from sb3_noisy_a3c.presets import get_preset

    _, kwargs = get_preset("improved-indep").apply("NoisyMlpPolicy", {})
    assert kwargs["ent_coef"] == 0.01 and kwargs["normalize_advantage"] == "running" and kwargs["gae_lambda"] == 0.95
    block = {"normalize_advantage": False, "ent_coef": 0.02, "gae_lambda": 0.9}
    _, kwargs = get_preset("improved-indep").apply("NoisyCnnPolicy", block)
    assert kwargs["ent_coef"] == 0.02 and kwargs["gae_lambda"] == 0.9  # a YAML block's tuning
    assert kwargs["normalize_advantage"] == "running"  # the variant's: standardised GAE
    _, kwargs = get_preset("a3c").apply("MlpPolicy", {})
    assert kwargs["ent_coef"] == 0.01 and kwargs["normalize_advantage"] is False


@pytest.mark.parametrize("name", list(PRESETS))
def test_presets_define_their_variant_on_atari_too(name):
    preset = get_preset(name)
    model, _ = build_model("BreakoutNoFrameskip-v4", name, seed=0, n_envs=2)
    try:
        assert model.advantage == preset.advantage and model.update == preset.update
        if preset.advantage == "nstep":
            assert model.gae_lambda == 1.0 and model.normalize_advantage is False
        else:  # the atari block's normalize_advantage: False is its default, not the variant's
            assert model.normalize_advantage == "running" and model.gae_lambda == 0.95
    finally:
        model.env.close()
    # without a preset, the package's Atari default stays unstandardised
    assert load_hyperparams("BreakoutNoFrameskip-v4", atari=True)["normalize_advantage"] is False


def test_the_callers_overrides_win_over_the_preset():
    overrides = dict(n_workers=2, update="async", normalize_advantage=False, policy_kwargs=dict(net_arch=[8]))
    model, _ = build_model("CartPole-v0", "improved-indep", seed=0, overrides=overrides, n_envs=1)
    assert model.update == "async" and model.normalize_advantage is False
    assert model.policy_kwargs["net_arch"] == [8] and model.policy.noise_config.noise_init == "kaiming"


def test_make_env_in_subprocesses_and_bad_vec_env():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from sb3_noisy_a3c.common.envs import make_env

    env = make_env("CartPole-v0", 2, seed=0, vec_env="subproc")
    try:
        assert isinstance(env, SubprocVecEnv)
        assert env.reset().shape == (2, 4)
    finally:
        env.close()
    with pytest.raises(ValueError, match=r"vec_env must be one of \['dummy', 'subproc'\]"):
        make_env("CartPole-v0", 2, seed=0, vec_env="ray")


def test_registered_env_imports_the_entry_points_module():
    import pickle

    from sb3_noisy_a3c.common.envs import RegisteredEnv

    maker = pickle.loads(pickle.dumps(RegisteredEnv("CartPole-v0")))
    assert maker.module == "gymnasium.envs.classic_control.cartpole"
    env = maker()
    try:
        assert env.spec is not None and env.spec.id == "CartPole-v0"
    finally:
        env.close()


def _variant(preset_name: str) -> dict:
    """What a preset sets on the packaged CartPole-v0 block: policy, advantage, its scale, noise, update."""
    from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams

    run, kwargs = split_hyperparams(load_hyperparams("CartPole-v0"))
    policy, out = get_preset(preset_name).apply(run["policy"], kwargs)
    noise = out["policy_kwargs"]
    return {
        "policy": policy,
        "advantage": (out["advantage"], out["gae_lambda"]),
        "scale": out["normalize_advantage"],
        "noise": (noise.get("noise_type"), "noisy" in policy.lower()),
        "init": noise.get("noise_init"),
        "update": out["update"],
    }


@pytest.mark.parametrize("noise_type", list(LADDERS))
def test_each_rung_of_a_ladder_changes_one_thing(noise_type):
    ladder = LADDERS[noise_type]
    # what each rung changes, by the name of the setting (the noise rung turns on noise and picks its init)
    expected = [{"advantage"}, {"scale"}, {"policy", "noise", "init"}, {"init"}, {"update"}]
    for below, rung, changed in zip(ladder[:-1], ladder[1:], expected, strict=True):
        a, b = _variant(below.name), _variant(rung.name)
        assert {k for k in a if a[k] != b[k]} == changed, (below.name, rung.name)
        assert rung.change  # every table can say what the rung changes
    # the ladder runs from the paper's standard A3C to its improved A3C
    assert _variant(ladder[0].name) == _variant("a3c")
    top = "improved-indep" if noise_type == "independent" else "improved-fact"
    assert _variant(ladder[-1].name) == _variant(top)


def test_unknown_presets_list_the_ladders_too():
    with pytest.raises(ValueError, match=r"accepted names: a3c, .*ladder-averaged-fact"):
        get_preset("ladder-best")


def test_the_recommended_preset_is_the_clis_default_candidate():
    from sb3_noisy_a3c.cli import build_parser
    from sb3_noisy_a3c.presets import ALL_PRESETS, PACKAGE_PRESETS, RECOMMENDED_PRESET

    assert RECOMMENDED_PRESET in PACKAGE_PRESETS and RECOMMENDED_PRESET in ALL_PRESETS
    assert RECOMMENDED_PRESET not in PRESETS  # the paper's six stay six
    assert build_parser().parse_args(["compare"]).candidate == RECOMMENDED_PRESET
    model, _ = build_model("LunarLander-v3", RECOMMENDED_PRESET, seed=0)
    # the ladder's ladder-kaiming rung with GAE's advantages as they are (docs/modules/presets.md) ...
    assert model.advantage == "gae" and model.normalize_advantage is False and model.update == "async"
    # ... unless a block was tuned with a scale: the CartPole blocks' running scale stays
    assert build_model("CartPole-v0", RECOMMENDED_PRESET, seed=0)[0].normalize_advantage == "running"
    _, kwargs = get_preset(RECOMMENDED_PRESET).apply("NoisyMlpPolicy", {"normalize_advantage": "batch"})
    assert kwargs["normalize_advantage"] == "batch"
    _, kwargs = get_preset("improved-indep").apply("NoisyMlpPolicy", {"normalize_advantage": "batch"})
    assert kwargs["normalize_advantage"] == "running"  # a paper preset's scale defines its variant
    assert model.policy.noise_config.noise_type == "independent"
    assert model.policy.noise_config.noise_init == "kaiming"
    rung = get_preset("ladder-kaiming")
    preset = get_preset(RECOMMENDED_PRESET)
    assert (preset.noisy, preset.advantage, preset.update, preset.policy_kwargs) == (
        rung.noisy,
        rung.advantage,
        rung.update,
        rung.policy_kwargs,
    )
