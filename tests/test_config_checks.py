"""Bad configurations fail when they are built, naming the field and what is accepted (before any scene exists)."""

from __future__ import annotations

import re

import gymnasium as gym
import pytest
from stable_baselines3 import A2C, DQN, PPO

import robot_envs  # noqa: F401  (registers the envs)
from robot_envs.control import HandoverConfig
from robot_envs.episode import EpisodeConfig
from robot_envs.gym_env import CupHandoverEnvConfig, CupHandoverVelocityEnvConfig
from robot_envs.scene import CameraConfig, CupConfig, SceneConfig
from robot_envs.validation import config_from, field_paths
from sb3_noisy_a3c import NoisyA3C, NoisyPPO
from sb3_noisy_a3c.cli import DEFAULT_EVAL_EPISODES, eval_episodes, main

ENV_IDS = ("robot_envs/CupHandover-v0", "robot_envs/CupHandover-v1")


@pytest.fixture(autouse=True)
def _no_scene(monkeypatch):
    # a config check that comes too late would reach the scene: make that fail loudly instead of building one
    import robot_envs.episode

    def refuse(*args, **kwargs):
        raise AssertionError("a scene was built before the configuration was refused")

    monkeypatch.setattr(robot_envs.episode, "CupHandoverScene", refuse)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize(
    ("config", "error", "message"),
    [
        ({"horizon": -1}, ValueError, "has no field 'horizon' (it is episode.scene.horizon)"),
        ({"episode": {"scene": {"horizon": -1}}}, ValueError, "horizon must be an integer >= 1, got -1"),
        (3, TypeError, "config must be a CupHandover"),
        ({"error_clip": "big"}, TypeError, "error_clip must be a finite number, got str 'big'"),
        ({"episode": {"perceive_every": 2.5}}, TypeError, "EpisodeConfig.perceive_every must be an integer"),
        ({"episode": {"scene": {"camera": {"width": "640"}}}}, TypeError, "CameraConfig.width must be an integer"),
        ({"episode": {"scene": {"cup": {"rgba": [0.5, 0.5, 0.5, 1.0]}}}}, ValueError, "no colour detector for a cup"),
        ({"episode": {"scene": {"cup": {"rgba": [1.0, 1.0, 1.0]}}}}, TypeError, "CupConfig.rgba must be a tuple of 4"),
        ({"episode": {"end_at": "never"}}, TypeError, "end_at must be one of 'place', 'handover'"),
        ({"reward": {"success": float("nan")}}, TypeError, "success must be a finite number"),
        ({"episode": {"orient_to_cup": 1}}, TypeError, "orient_to_cup must be True or False"),
        # the handover's settings live in sub-configs: a flat key is named by where it lives now
        (
            {"episode": {"handover": {"grip_force": 3.0}}},
            ValueError,
            "HandoverConfig has no field 'grip_force' (it is episode.handover.force.grip_force)",
        ),
        (
            {"episode": {"handover": {"force": {"carry_speed": 0.01}}}},
            ValueError,
            "ForceConfig has no field 'carry_speed' (it is episode.handover.carry.carry_speed)",
        ),
        ({"funnel_slope": None}, ValueError, "(it is episode.handover.velocity.funnel_slope)"),
        ({"episode": {"handover": {"force": {"grip_force": 0.2}}}}, ValueError, "touch_force (0.5 N) must be below"),
        ({"episode": {"handover": {"velocity": 3}}}, TypeError, "HandoverConfig.velocity must be a VelocityConfig"),
    ],
)
def test_bad_env_config_fails_at_construction(env_id, config, error, message):
    with pytest.raises(error, match=re.escape(message)):
        gym.make(env_id, config=config)


def test_a_mapping_changes_only_its_fields_of_the_envs_own_defaults():
    config = config_from("config", {"episode": {"perceive_every": 3}, "max_speed": 0.1}, CupHandoverVelocityEnvConfig)
    default = CupHandoverVelocityEnvConfig()
    assert config.max_speed == 0.1 and config.episode.perceive_every == 3
    # the env's own episode (not EpisodeConfig's defaults) in every other field
    assert config.episode.scene == default.episode.scene and config.episode.orient_to_cup == default.episode.orient_to_cup
    assert config.episode.scene.horizon != EpisodeConfig().scene.horizon
    # YAML's lists become the tuples the configs declare
    moved = config_from("config", {"episode": {"scene": {"camera": {"position": [0.05, -0.9, 1.3]}}}}, CupHandoverEnvConfig)
    assert moved.episode.scene.camera.position == (0.05, -0.9, 1.3)
    assert field_paths(CupHandoverEnvConfig, "rgba") == ["episode.scene.cup.rgba"]
    assert field_paths(CupHandoverEnvConfig, "grip_force") == ["episode.handover.force.grip_force"]


def test_a_nested_mapping_sets_the_handovers_sub_configs() -> None:
    handover = {"force": {"grip_force": 4.0}, "velocity": {"funnel_slope": None}, "carry": {"place_height": 0.05}}
    config = config_from("config", {"episode": {"handover": handover}}, CupHandoverVelocityEnvConfig)
    got, default = config.episode.handover, CupHandoverVelocityEnvConfig().episode.handover
    assert got.force.grip_force == 4.0 and got.velocity.funnel_slope is None and got.carry.place_height == 0.05
    # every other field keeps the episode's own handover (handover_defaults), not HandoverConfig's
    assert got.force.touch_force == default.force.touch_force and got.carry.place_force == default.carry.place_force
    assert got.grasp == default.grasp != HandoverConfig().grasp and got.let_go == default.let_go


def test_configs_check_nested_types_and_the_cup_detector():
    with pytest.raises(TypeError, match=r"EpisodeConfig\.scene must be a SceneConfig, got dict"):
        EpisodeConfig(scene={"horizon": 10})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"CupHandoverEnvConfig\.episode must be a EpisodeConfig"):
        CupHandoverEnvConfig(episode=None)  # type: ignore[arg-type]
    # a grey cup is a valid scene (perceive() takes a detector of one's own) but not an episode, which uses
    # the detector of the cup's colour
    grey = SceneConfig(cup=CupConfig(rgba=(0.5, 0.5, 0.5, 1.0)))
    with pytest.raises(ValueError, match=r"scene\.cup\.rgba: no colour detector"):
        EpisodeConfig(scene=grey)
    with pytest.raises(ValueError, match="rgba must be 4 numbers"):
        CupConfig(rgba=(0.0, 0.0, 2.0, 1.0))
    with pytest.raises(TypeError, match=r"CameraConfig\.position must be a tuple of 3"):
        CameraConfig(position=(0.0, 1.0))  # type: ignore[arg-type]
    EpisodeConfig(scene=SceneConfig(cup=CupConfig(rgba=(0.9, 0.1, 0.1, 1.0))))  # a red cup has a detector


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("saves")
    PPO("MlpPolicy", "CartPole-v1", n_steps=16, batch_size=16).save(folder / "ppo")
    A2C("MlpPolicy", "CartPole-v1").save(folder / "a2c")
    DQN("MlpPolicy", "CartPole-v1", learning_starts=0, buffer_size=100).save(folder / "dqn")
    NoisyPPO("NoisyMlpPolicy", "CartPole-v1", n_steps=16, batch_size=16).save(folder / "noisy_ppo")
    NoisyA3C("NoisyMlpPolicy", "CartPole-v1").save(folder / "noisy_a3c")
    return folder


@pytest.mark.parametrize(
    ("cls", "file", "saver"),
    [
        (NoisyA3C, "ppo", "stable_baselines3.PPO"),
        (NoisyA3C, "dqn", "stable_baselines3.DQN"),
        (NoisyA3C, "noisy_ppo", "sb3_noisy_a3c.NoisyPPO"),
        (NoisyPPO, "a2c", "stable_baselines3.A2C"),
        (NoisyPPO, "noisy_a3c", "sb3_noisy_a3c.NoisyA3C"),
    ],
)
def test_load_of_another_class_names_the_class_that_saved_it(saved, cls, file, saver):
    expected = f"saved by {saver}, not by sb3_noisy_a3c.{cls.__name__}: load it with {saver.split('.')[-1]}.load"
    with pytest.raises(ValueError, match=re.escape(expected)):
        cls.load(saved / f"{file}.zip")


def test_load_takes_its_own_files_and_its_sb3_base_classes(saved):
    assert type(NoisyA3C.load(saved / "noisy_a3c.zip")) is NoisyA3C
    assert type(NoisyA3C.load(saved / "a2c.zip")) is NoisyA3C  # continues an SB3 A2C model
    assert type(NoisyPPO.load(saved / "noisy_ppo.zip")) is NoisyPPO
    assert type(NoisyPPO.load(saved / "ppo.zip")) is NoisyPPO
    with open(saved / "noisy_a3c.zip", "rb") as stream:  # a file object is read, rewound and loaded
        assert type(NoisyA3C.load(stream)) is NoisyA3C


def test_train_says_how_many_evaluation_episodes_and_how_to_skip(tmp_path, capsys):
    assert eval_episodes("robot_envs/CupHandover-v0", None) == 0
    assert eval_episodes("CartPole-v1", None) == DEFAULT_EVAL_EPISODES
    assert eval_episodes("robot_envs/CupHandover-v1", 4) == 4
    argv = ["train", "--env", "CartPole-v1", "-n", "8", "--output", str(tmp_path / "m"), "-params", "n_envs:1", "n_steps:4"]
    assert main([*argv, "--no-progress-bar", "--eval-episodes", "0"]) == 0
    out = capsys.readouterr().out
    assert "no closing evaluation (--eval-episodes 0)" in out and "evaluation on" not in out
    assert main([*argv, "--no-progress-bar", "--eval-episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "evaluating on CartPole-v1: 2 episodes of the greedy policy (--eval-episodes N changes it" in out
    assert "--eval-episodes 0 skips it" in out and "over 2 episodes" in out
    assert main([*argv, "--eval-episodes", "-1"]) == 2
    assert "--eval-episodes must be an integer >= 0" in capsys.readouterr().err
    assert main([*argv, "--eval-episodes", "0", "--eval-freq", "4"]) == 2
    assert "--eval-freq evaluates during training: it needs --eval-episodes >= 1" in capsys.readouterr().err


def test_named_settings_are_the_envs_defaults_and_put_a_task_in_a_condition():
    from robot_envs.settings import CAMERAS, CONDITIONS, episode_for, episode_with_moves, task_episode

    assert CupHandoverEnvConfig().episode == task_episode("v0") and CupHandoverVelocityEnvConfig().episode == task_episode(
        "v1"
    )
    oblique = episode_for("v1", "oblique")
    assert oblique.scene.camera == CAMERAS["oblique"] and oblique.perceive_every == task_episode("v1").perceive_every
    assert episode_for("v0", "red-cup").scene.cup == CONDITIONS["red-cup"].cup
    assert episode_for("v1", "oblique-depth").scene.orientation == "depth" and oblique.scene.orientation == "image"
    assert episode_with_moves(3, "fixed").scene.hand.n_moves == 3 and not episode_with_moves(3, "fixed").orient_to_cup
    for bad, message in [(("v3", "right"), "unknown task 'v3'"), (("v1", "upside-down"), "unknown condition")]:
        with pytest.raises(ValueError, match=message):
            episode_for(*bad)
    with pytest.raises(ValueError, match="unknown grasp"):
        episode_with_moves(1, "sideways")
