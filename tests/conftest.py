"""Shared test set-up: headless MuJoCo, and the handover scenes and episodes built once per test process."""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date.*")

if TYPE_CHECKING:
    from robot_envs.episode import HandoverEpisode
    from robot_envs.scene import CupHandoverScene


def _shared(build: Callable[[Any], Any], default: Any) -> Iterator[Callable[..., Any]]:
    # one object per (hashable, frozen) config for the whole test process; each test resets it with its own seed
    cache: dict[Any, Any] = {}

    def get(config: Any = None) -> Any:
        key = default if config is None else config
        if key not in cache:
            cache[key] = build(key)
        return cache[key]

    yield get
    for value in cache.values():
        value.close()


@pytest.fixture(scope="session")
def handover_scene() -> Iterator[Callable[..., CupHandoverScene]]:
    """``handover_scene(config)``: the robosuite scene of a ``SceneConfig`` (None: the default), built once per process."""
    from robot_envs.scene import CupHandoverScene, SceneConfig

    yield from _shared(CupHandoverScene, SceneConfig())


@pytest.fixture(scope="session")
def handover_episode() -> Iterator[Callable[..., HandoverEpisode]]:
    """
    ``handover_episode(config)``: the handover episode of an ``EpisodeConfig`` (None: the default), built once per
    process (with its own scene: an episode may change its robot's start); a test starts it with
    ``reset(seed=...)`` or ``run(seed=...)``.
    """
    from robot_envs.episode import EpisodeConfig, HandoverEpisode

    yield from _shared(HandoverEpisode, EpisodeConfig())
