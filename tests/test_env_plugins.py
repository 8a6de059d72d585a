"""Env ids of namespaces that a package registers through its ``gymnasium.envs`` entry point."""

from __future__ import annotations

import subprocess
import textwrap
from pathlib import Path

import pytest

from tests.subprocesses import run_python

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str, path: Path | None = None) -> subprocess.CompletedProcess[str]:
    # a fresh interpreter: the registry of this one has robot_envs (and maybe the toy namespace) registered
    return run_python(textwrap.dedent(code), extra_path=[path] if path else [], timeout=120)


@pytest.fixture
def toy_plugin(tmp_path: Path) -> Path:
    """A distribution on ``sys.path`` whose ``gymnasium.envs`` entry point registers ``toyns/Toy-v0``."""
    (tmp_path / "toyplugin.py").write_text(
        textwrap.dedent(
            """
            import gymnasium as gym

            CALLS = []

            def register_envs():
                CALLS.append(1)
                gym.register("toyns/Toy-v0", entry_point="gymnasium.envs.classic_control:CartPoleEnv",
                             max_episode_steps=50, reward_threshold=40.0)
            """
        )
    )
    info = tmp_path / "toyplugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toyplugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[gymnasium.envs]\ntoyns = toyplugin:register_envs\n")
    return tmp_path


def test_namespace_registered_by_its_entry_point(toy_plugin: Path) -> None:
    result = _run(
        """
        import gymnasium as gym
        from sb3_noisy_a3c.common.envs import env_spec, make_env, reward_threshold
        import toyplugin

        try:
            gym.spec("toyns/Toy-v0")
        except gym.error.NamespaceNotFound:
            print("not registered before")
        assert env_spec("toyns/Toy-v0").max_episode_steps == 50
        assert reward_threshold("toyns/Toy-v0") == 40.0
        env = make_env("toyns/Toy-v0", n_envs=2, seed=0)
        assert env.reset().shape == (2, 4)
        env_spec("toyns/Toy-v0")
        print("calls", len(toyplugin.CALLS))
        """,
        toy_plugin,
    )
    assert result.returncode == 0, result.stderr
    assert "not registered before" in result.stdout
    assert "calls 1" in result.stdout  # registered once, not on every lookup


def test_unknown_namespace_keeps_gymnasiums_error(toy_plugin: Path) -> None:
    result = _run(
        """
        import gymnasium as gym
        from sb3_noisy_a3c.common.envs import env_spec
        try:
            env_spec("nosuchns/Toy-v0")
        except gym.error.NamespaceNotFound as exc:
            print("refused:", exc)
        """,
        toy_plugin,
    )
    assert result.returncode == 0, result.stderr
    assert "refused:" in result.stdout and "nosuchns" in result.stdout


def test_module_prefix_form(toy_plugin: Path) -> None:
    result = _run(
        """
        from sb3_noisy_a3c.common.envs import env_spec
        print(env_spec("robot_envs:robot_envs/CupHandover-v0").entry_point)
        try:
            env_spec("no_such_module:CartPole-v1")
        except ModuleNotFoundError as exc:
            print("refused:", exc)
        """,
        toy_plugin,
    )
    assert result.returncode == 0, result.stderr
    assert "robot_envs.gym_env:CupHandoverEnv" in result.stdout
    assert "refused:" in result.stdout


def test_robot_env_without_importing_robot_envs() -> None:
    """The installed package declares its entry point (pyproject.toml), so its id resolves on its own."""
    result = _run(
        """
        import sys
        from sb3_noisy_a3c.common.envs import env_spec
        spec = env_spec("robot_envs/CupHandover-v0")
        print(spec.entry_point, "robosuite" in sys.modules)
        """
    )
    assert result.returncode == 0, (
        f"{result.stderr}\n(an install older than pyproject.toml's entry point? reinstall with pip install -e .)"
    )
    # registered without loading the simulator
    assert result.stdout.split() == ["robot_envs.gym_env:CupHandoverEnv", "False"]
