"""rl_zoo3 with noisy_a3c and noisy_ppo: -optimize's samplers, record-video and push-to-hub (network mocked)."""

import os
import socket
from pathlib import Path

import optuna
import pytest

from sb3_noisy_a3c import zoo
from sb3_noisy_a3c.zoo_samplers import SAMPLERS, convert_noisy_params
from tests.subprocesses import run_cli


def test_register_patches_every_table():
    import rl_zoo3
    import rl_zoo3.exp_manager
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.train

    from sb3_noisy_a3c import NoisyA3C, NoisyPPO

    zoo.register()
    for table in (rl_zoo3.ALGOS, rl_zoo3.train.ALGOS, rl_zoo3.exp_manager.ALGOS):
        assert table["noisy_a3c"] is NoisyA3C and table["noisy_ppo"] is NoisyPPO
    assert set(SAMPLERS) <= set(rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER)
    assert set(SAMPLERS) <= set(rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER)


@pytest.mark.parametrize(("algo", "parent_key"), [("noisy_a3c", "normalize_advantage"), ("noisy_ppo", "clip_range")])
def test_samplers_add_the_noise_options_to_the_parents_space(algo, parent_key):
    from sb3_noisy_a3c import NoisyA3C, NoisyPPO

    trial = optuna.trial.FixedTrial(
        {
            "n_steps": 32,
            "n_steps_pow": 5,
            "batch_size_pow": 5,
            "one_minus_gamma": 0.01,
            "one_minus_gae_lambda": 0.05,
            "learning_rate": 1e-3,
            "max_grad_norm": 0.5,
            "ent_coef": 1e-3,
            "clip_range": 0.2,
            "n_epochs": 1,
            "net_arch": "small",
            "activation_fn": "tanh",
            "normalize_advantage": True,
            "noise_type": "factorized",
            "noise_init": "kaiming",
            "sigma_init": 0.3,
        }
    )
    params = SAMPLERS[algo](trial, 2, 1, {})
    assert parent_key in params and params["gamma"] == pytest.approx(0.99)
    kwargs = params["policy_kwargs"]
    assert kwargs["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}  # rl_zoo3's sampler built it
    assert (kwargs["noise_type"], kwargs["noise_init"], kwargs["sigma_init"]) == ("factorized", "kaiming", 0.3)
    model = {"noisy_a3c": NoisyA3C, "noisy_ppo": NoisyPPO}[algo]("NoisyMlpPolicy", "CartPole-v1", **params)
    assert model.policy.noise_config.noise_type == "factorized"  # the policy took them
    stored = convert_noisy_params(dict(trial.params))  # load_trial's path from a study's raw parameters
    assert stored["policy_kwargs"]["sigma_init"] == 0.3 and stored["gamma"] == pytest.approx(0.99)


def test_zoo_optimize_runs_a_two_trial_study(tmp_path):
    argv = ["zoo", "optimize", "--env", "CartPole-v1", "-n", "128", "--n-trials", "2", "--sampler", "random"]
    argv += ["--pruner", "none", "--n-evaluations", "1", "--eval-episodes", "1", "-f", str(tmp_path), "--seed", "0"]
    argv += ["-params", "n_envs:1", "--n-jobs", "1"]
    result = run_cli(*argv, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Number of finished trials:  2" in result.stdout and "noise_type:" in result.stdout
    assert list((tmp_path / "noisy_a3c").glob("report_CartPole-v1_2-trials-128-random-none_*.csv"))


@pytest.fixture(scope="module")
def trained_log_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("zoo_logs")
    zoo.run("train", ["--env", "CartPole-v1", "-n", "64", "-f", str(folder), "--seed", "0", "--eval-freq", "-1"])
    return folder


def test_record_video_writes_a_playable_mp4(trained_log_folder):
    import imageio.v3 as iio

    zoo.run("record-video", ["--env", "CartPole-v1", "-f", str(trained_log_folder), "-n", "30", "--no-render"])
    videos = list((trained_log_folder / "noisy_a3c" / "CartPole-v1_1" / "videos").glob("*.mp4"))
    assert len(videos) == 1
    frames = iio.imread(videos[0])  # decoded with imageio-ffmpeg
    assert frames.shape[0] > 0 and frames.shape[-1] == 3


def test_push_to_hub_with_the_hub_client_mocked(trained_log_folder, tmp_path, monkeypatch):
    import huggingface_hub

    calls = []

    class FakeHfApi:
        """HfApi's three calls of rl_zoo3's package_to_hub, recorded instead of sent."""

        def __init__(self, *args, **kwargs):
            pass

        def create_repo(self, repo_id, **kwargs):
            calls.append(("create_repo", repo_id))
            return f"https://huggingface.co/{repo_id}"

        def snapshot_download(self, repo_id, local_dir, **kwargs):
            calls.append(("snapshot_download", repo_id))
            Path(local_dir).mkdir(parents=True, exist_ok=True)

        def upload_folder(self, repo_id, folder_path, commit_message, **kwargs):
            calls.append(("upload_folder", repo_id, sorted(os.listdir(folder_path)), commit_message))

    def no_network(*args, **kwargs):
        raise AssertionError("push-to-hub opened a network connection")

    monkeypatch.setattr(huggingface_hub, "HfApi", FakeHfApi)
    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.chdir(tmp_path)  # package_to_hub writes its copy of the repo under ./hub
    argv = ["--env", "CartPole-v1", "-f", str(trained_log_folder), "-orga", "someone", "-n", "10"]
    zoo.run("push-to-hub", [*argv, "--seed", "0", "-m", "noisy agent"])
    assert [c[0] for c in calls] == ["create_repo", "snapshot_download", "upload_folder"]
    _, repo_id, files, message = calls[-1]
    assert repo_id == "someone/noisy_a3c-CartPole-v1" and message == "noisy agent"
    assert {"README.md", "config.yml", "noisy_a3c-CartPole-v1.zip", "results.json"} <= set(files)
    assert "NoisyA3C" in (tmp_path / "hub" / "noisy_a3c-CartPole-v1" / "README.md").read_text()


@pytest.mark.expensive
def test_zoo_train_finds_the_packages_robot_env(tmp_path):
    """robot_envs/CupHandover-v0 is registered through its entry point before rl_zoo3 builds it."""
    argv = ["zoo", "train", "--env", "robot_envs/CupHandover-v0", "-n", "2", "-params", "n_envs:1", "n_steps:2"]
    result = run_cli(*argv, "-f", str(tmp_path), "--eval-freq", "-1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "noisy_a3c" / "robot_envs-CupHandover-v0_1" / "robot_envs-CupHandover-v0.zip").exists()
