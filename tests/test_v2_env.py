"""robot_envs/CupHandover-v2: a person's moving hand, cups in any pose, late and lossy perception."""

from __future__ import annotations

import types
from collections import deque
from dataclasses import replace

import numpy as np
import pytest

from robot_envs.episode import EpisodeConfig
from robot_envs.perception import NotFound
from robot_envs.settings import task_episode, v1_episode, v2_episode
from robot_envs.tracker import CupTracker


def test_v2_is_v1_with_a_person_any_pose_and_late_lossy_perception() -> None:
    v1, v2 = v1_episode(), v2_episode()
    assert task_episode("v2") == v2 and v2_episode("hold_still").scene.hand.motion.mode == "hold_still"  # type: ignore[union-attr]
    assert v2.scene.hand.motion is not None and v2.scene.hand.motion.mode == "simultaneous"
    assert v2.scene.hand.tilt_range_deg == (-60.0, 60.0) and v2.scene.hand.yaw_range_deg == (-180.0, 180.0)
    assert (v2.perception_latency, v2.perception_dropout) == (0.1, 0.05)
    assert replace(v2, scene=v1.scene, perception_latency=0.0, perception_dropout=0.0) == v1  # nothing else differs
    assert v1.scene.hand.motion is None and v1.perception_latency == 0.0 and v1.perception_dropout == 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"perception_latency": -0.1}, "perception_latency"), ({"perception_dropout": 1.0}, "perception_dropout must be")],
)
def test_bad_perception_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        EpisodeConfig(**kwargs)


def _tracker(latency: float, dropout: float) -> CupTracker:
    config = replace(EpisodeConfig(), perception_latency=latency, perception_dropout=dropout)
    tracker = CupTracker.__new__(CupTracker)
    tracker.config = config
    tracker._in_flight = deque()
    return tracker


def test_a_pass_arrives_after_the_latency_and_is_lost_at_the_dropout_rate() -> None:
    scene = types.SimpleNamespace(noise_rng=np.random.default_rng(0))
    late = _tracker(0.1, 0.0)
    poses = [NotFound(f"pass {i}") for i in range(6)]
    arrived = [late._arrived(0.05 * i, scene, pose) for i, pose in enumerate(poses)]  # a pass every 50 ms
    assert arrived[:2] == [None, None] and arrived[2:] == poses[:4]  # 0.1 s = two passes late
    assert _tracker(0.0, 0.0)._arrived(0.0, scene, poses[0]) is poses[0]
    lossy = _tracker(0.0, 0.3)
    lost = [isinstance(p := lossy._arrived(0.0, scene, poses[0]), NotFound) and "lost" in p.reason for _ in range(2000)]
    assert 0.25 < np.mean(lost) < 0.35


def test_the_v2_env_passes_the_checkers_and_observes_the_cups_motion() -> None:
    pytest.importorskip("robosuite")
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from robot_envs.gym_env import V2_OBS_DIM, V2_OBS_LAYOUT

    env = gym.make("robot_envs/CupHandover-v2")
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=5)
        assert obs.shape == (V2_OBS_DIM,) and env.observation_space.contains(obs)
        ages, speeds = [], []
        for _ in range(60):  # 3 s: the person reaches and moves on
            obs, _, terminated, truncated, _ = env.step(np.zeros(3, np.float32))
            ages.append(obs[V2_OBS_LAYOUT["estimate_age"][0]])
            speeds.append(np.linalg.norm(obs[slice(*V2_OBS_LAYOUT["cup_velocity"])]))
            assert env.observation_space.contains(obs) and not terminated and not truncated
        assert max(speeds) > 0.0  # the estimate moves with the person's hand
        assert min(ages) < 1.0  # detections arrive
    finally:
        env.close()


def test_the_feed_forward_policy_aims_ahead_of_a_moving_cup() -> None:
    from benchmarks.handover_eval import FeedForwardPolicy
    from robot_envs.gym_env import V2_OBS_DIM, V2_OBS_LAYOUT, CupHandoverV2EnvConfig

    cfg = CupHandoverV2EnvConfig()
    policy = FeedForwardPolicy(cfg, full_speed_at=0.02, lead=0.3)
    obs = np.zeros(V2_OBS_DIM, np.float32)
    obs[slice(*V2_OBS_LAYOUT["error"])] = np.array([0.002, 0.0, 0.0]) / cfg.error_scale
    obs[slice(*V2_OBS_LAYOUT["cup_velocity"])] = [0.0, 0.1, 0.0]  # 1.5 cm/s sideways (max_speed 0.15 m/s)
    np.testing.assert_allclose(policy.predict(obs)[0], 0.0)  # nothing perceived: no move
    obs[V2_OBS_LAYOUT["found"][0]] = 1.0
    action, _ = policy.predict(obs)
    # x: 2 mm / 2 cm; y: (0.3 s x 1.5 cm/s) / 2 cm ahead, plus the cup's own 0.1
    np.testing.assert_allclose(action, [0.1, 0.3 * 0.015 / 0.02 + 0.1, 0.0], atol=1e-6)


def test_the_person_s_offer_is_a_condition_of_v2_only() -> None:
    from robot_envs.settings import episode_for

    assert episode_for("v2", "hold-still").scene.hand.motion.mode == "hold_still"  # type: ignore[union-attr]
    assert episode_for("v2", "oblique").scene.hand.motion.mode == "simultaneous"  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="needs task v2, not 'v1'"):
        episode_for("v1", "hold-still")
