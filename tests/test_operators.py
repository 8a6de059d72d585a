"""The handover against the operator's behaviours: lets go on cue, holds 5 s / 15 s, never lets go, pulls the cup
back, moves it again during the approach; selected by config and by the env's ``reset(options=...)``."""

from __future__ import annotations

import numpy as np
import pytest

from robot_envs import HandConfig, SceneConfig
from robot_envs.control import HandoverConfig, Phase
from robot_envs.episode import OPERATOR_BEHAVIOURS, EpisodeConfig, HandoverEpisode, OperatorConfig, Outcome
from robot_envs.gym_env import CupHandoverEnv

LIMIT = HandoverConfig().force.force_limit  # 30 N, the peak force bound too


def _config(horizon: int, moves: int = 0) -> EpisodeConfig:
    # no move of the hand before the offer: the cheapest episode with every phase after the grip
    return EpisodeConfig(scene=SceneConfig(horizon=horizon, hand=HandConfig(n_moves=moves, tilt_range_deg=(-20.0, 20.0))))


@pytest.fixture(scope="module")
def episode(handover_episode):
    return handover_episode(_config(horizon=1800))


def _phases(ep: HandoverEpisode) -> list[Phase]:
    return [tr.dst for tr in ep.controller.log]


def test_behaviour_is_validated_with_the_accepted_values() -> None:
    assert OPERATOR_BEHAVIOURS == ("on_cue", "hold_5s", "hold_15s", "never", "pull_back", "move_again")
    with pytest.raises(
        ValueError,
        match="must be one of 'on_cue', 'hold_5s', 'hold_15s', 'never', 'pull_back', 'move_again', got str 'sometimes'",
    ):
        OperatorConfig(behaviour="sometimes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="pull_delay"):
        OperatorConfig(pull_delay=(1.0, 0.5))
    rng = np.random.default_rng(0)
    assert OperatorConfig(behaviour="hold_15s").hold_time(rng) == 15.0
    assert OperatorConfig(behaviour="never").hold_time(rng) == float("inf")
    assert 0.3 <= OperatorConfig().hold_time(rng) <= 1.2


def test_default_time_limit_leaves_room_for_a_15_s_hold() -> None:
    scene = EpisodeConfig().scene
    assert scene.horizon / scene.control_freq >= 120.0


def test_never_letting_go_is_not_taken_for_a_let_go(handover_episode) -> None:
    # the paper's rule alone (2 s of quiet Fz) started the carry with the cup in the operator's hand: a drop
    ep = handover_episode(_config(horizon=900))
    ep.reset(seed=3, behaviour="never")
    while not ep.done:
        ep.tick()
    assert ep.outcome is Outcome.TIMEOUT, ep.outcome_reason
    grip = next(tr.t for tr in ep.controller.log if tr.dst is Phase.GRIP)
    assert ep.t - grip > 20.0  # ten times the paper's 2 s wait, held under impedance
    assert ep.scene.hand_holds_cup  # the cup in both hands or back with the operator
    assert ep.phase is Phase.IMPEDANCE and Phase.CARRY not in _phases(ep)
    assert not ep.hand_contact and ep.peak_force <= LIMIT


# the 15 s hold is the longest episode of the file: in the expensive run, the 5 s hold keeps the rule in the default one
@pytest.mark.parametrize(
    ("behaviour", "hold"), [("hold_5s", 5.0), pytest.param("hold_15s", 15.0, marks=pytest.mark.expensive)]
)
def test_a_hold_then_the_handover_succeeds(episode, behaviour: str, hold: float) -> None:
    episode.reset(seed=3, behaviour=behaviour)
    while not episode.done:
        episode.tick()
    assert episode.outcome is Outcome.SUCCESS, episode.outcome_reason
    grip = next(tr.t for tr in episode.controller.log if tr.dst is Phase.GRIP)
    let_go = next(k.t for k in episode.ticks if not k.hand_holds_cup)
    carry = next(tr for tr in episode.controller.log if tr.dst is Phase.CARRY)
    assert hold <= let_go - grip <= hold + 0.6  # the operator's wait starts once both fingers touch the cup
    assert let_go < carry.t  # the carry waited for the real let-go, not for the paper's 2 s
    assert "weight" in carry.reason and "lift" in carry.reason
    assert not episode.hand_contact and episode.peak_force <= LIMIT


@pytest.mark.expensive  # one of the longest episodes of the file; test_each_behaviour_meets_its_target covers it too
def test_the_cup_moved_again_during_the_approach_is_still_taken(episode) -> None:
    episode.reset(seed=3, behaviour="move_again")
    start = None
    while not episode.done:
        k = episode.tick()
        if start is None and episode.move_again_t is not None:
            start = k.cup_pos.copy()
    assert start is not None  # the operator did move the cup again
    assert episode.outcome is Outcome.SUCCESS, episode.outcome_reason
    grip = next(k for k in episode.ticks if k.phase is Phase.GRIP)
    assert np.linalg.norm(grip.cup_pos - start) > 0.005  # taken where it went, not where it was
    assert not episode.hand_contact and episode.peak_force <= LIMIT


def test_a_pull_back_gets_the_cup_back_within_a_second(episode) -> None:
    episode.reset(seed=3, behaviour="pull_back")
    while not episode.done and not (episode.hand_back_t is not None and episode.phase is Phase.TRACK):
        episode.tick()
    assert episode.pull_t is not None and episode.hand_back_t is not None, episode.outcome_reason
    assert 0.0 <= episode.hand_back_t - episode.pull_t <= 1.0
    assert Phase.CARRY not in _phases(episode)
    assert episode.scene.hand_holds_cup and not episode.scene.cup_grasped  # back with the operator
    assert not episode.hand_contact and episode.peak_force <= LIMIT


def test_after_a_hand_back_a_detection_far_from_the_cup_is_not_taken_for_it(episode, monkeypatch) -> None:
    import dataclasses

    from scipy.spatial.transform import Rotation

    from robot_envs.perception.pipeline import CupPose

    with pytest.raises(ValueError, match="regain_gate_speed"):
        EpisodeConfig(regain_gate_speed=0.0)
    real, seen = episode.scene.perceive, []
    monkeypatch.setattr(episode.scene, "perceive", lambda **kw: seen.append(real(**kw)) or seen[-1])
    episode.reset(seed=3, behaviour="pull_back")
    while not episode.done and episode.hand_back_t is None:
        episode.tick()
    poses = [p for p in seen if isinstance(p, CupPose)]
    assert poses and episode.phase is Phase.HAND_BACK, episode.outcome_reason
    # next to the open fingers the camera now reports a "cup" where a dark part of the arm's wrist is: 25 cm back
    # toward the robot, its axis 45 degrees off (what the agents' pull-back replays showed)
    offset = np.array([-0.24, -0.05, 0.08])
    tilt = Rotation.from_rotvec([0.0, np.radians(45.0), 0.0]).as_matrix()
    ghost = dataclasses.replace(poses[-1], position=episode.scene.cup_position + offset, rotation=tilt @ poses[-1].rotation)
    monkeypatch.setattr(episode.scene, "perceive", lambda **_: ghost)
    before = episode.grasp_orientation.copy()
    t0, gate, speed = episode.t, episode.config.jump_gate, episode.config.regain_gate_speed
    while not episode.done and episode.t - t0 < 1.0:
        k = episode.tick()
        assert not k.found and np.all(np.isnan(k.estimate)), k.t  # not taken for the cup
    turned = Rotation.from_matrix(episode.grasp_orientation @ before.T).magnitude()
    assert np.degrees(turned) < 1.0  # and the wrist did not turn to it
    # the gate grows while the cup stays unseen: a cup that went far is found again
    while not episode.done and not episode.ticks[-1].found and episode.t - t0 < 4.0:
        episode.tick()
    assert episode.ticks[-1].found
    assert episode.t - t0 >= (np.linalg.norm(offset) - gate) / speed - 0.5


def test_the_gripper_opening_tells_a_held_cup_from_fingers_closed_on_nothing(episode, monkeypatch) -> None:
    from robot_envs.scene import CupHandoverScene

    episode.reset(seed=3, behaviour="never")
    while not episode.done and episode.phase is not Phase.IMPEDANCE:
        episode.tick()
    for _ in range(10):  # the fingers settle on the cup
        episode.tick()
    diameter = 2.0 * episode.config.scene.cup.radius
    assert episode.phase is Phase.IMPEDANCE and episode.scene.cup_grasped
    assert diameter <= episode.scene.finger_gap <= diameter + 0.01  # the pads on the cup's body
    assert episode.scene.finger_closure < episode.config.empty_closure
    # the gripper now reports its fingers closed on nothing (the cup slipped out): open, back off, track again
    monkeypatch.setattr(CupHandoverScene, "finger_gap", property(lambda self: 0.3 * diameter))
    t0 = episode.t
    while not episode.done and episode.phase is Phase.IMPEDANCE:
        episode.tick()
    assert episode.phase is Phase.HAND_BACK, episode.outcome_reason
    assert "closed on nothing" in episode.controller.log[-1].reason
    assert episode.t - t0 == pytest.approx(HandoverConfig().hand_back.lost_grip_time + 0.05, abs=1e-6)  # the tick that saw it
    monkeypatch.undo()
    # the fingers closed past where any part of the cup would stop them (their tips slid past each other)
    episode.reset(seed=3, behaviour="never")
    while not episode.done and episode.phase is not Phase.IMPEDANCE:
        episode.tick()
    monkeypatch.setattr(CupHandoverScene, "finger_closure", property(lambda self: 0.7))
    while not episode.done and episode.phase is Phase.IMPEDANCE:
        episode.tick()
    assert episode.phase is Phase.HAND_BACK and "closed on nothing" in episode.controller.log[-1].reason
    monkeypatch.undo()
    # closed in free air, the pads come far closer than any cup would let them
    episode.reset(seed=3, behaviour="never")
    scene = episode.scene
    action = np.zeros(scene.action_dim)
    action[-1] = 1.0
    for _ in range(40):
        scene.step(action)
    assert scene.finger_gap < 0.5 * diameter


def test_env_reset_options_pick_the_operator() -> None:
    env = CupHandoverEnv()
    try:
        _, info = env.reset(seed=1, options={"operator": "never"})
        assert info["operator"] == "never" and env.episode is not None and env.episode.behaviour == "never"
        _, info = env.reset(seed=1)
        assert info["operator"] == "on_cue"  # the config's behaviour again
        with pytest.raises(ValueError, match="accepted: on_cue"):
            env.reset(seed=1, options={"operator": "sometimes"})
        with pytest.raises(ValueError, match="unknown reset options"):
            env.reset(seed=1, options={"operater": "never"})
    finally:
        env.close()


@pytest.mark.expensive
@pytest.mark.parametrize("behaviour", OPERATOR_BEHAVIOURS)
@pytest.mark.parametrize("seed", [11, 23])
def test_each_behaviour_meets_its_target(behaviour: str, seed: int, handover_episode) -> None:
    ep = handover_episode(_config(horizon=2400, moves=1))
    ep.reset(seed=seed, behaviour=behaviour)
    while not ep.done:
        ep.tick()
    assert ep.peak_force <= LIMIT
    if behaviour == "never":
        assert ep.outcome is Outcome.TIMEOUT and ep.scene.hand_holds_cup, ep.outcome_reason
    elif behaviour == "pull_back":
        assert ep.pull_t is not None and ep.hand_back_t is not None and ep.hand_back_t - ep.pull_t <= 1.0
        assert not ep.hand_contact and ep.outcome is not Outcome.DROP, ep.outcome_reason
    else:
        assert ep.outcome is Outcome.SUCCESS, ep.outcome_reason
