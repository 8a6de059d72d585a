"""The scripted operator of the handover episodes: the hand's offer, hold, let-go and the behaviours around them.

The hand follows its random path or a person's reach (:class:`~robot_envs.hand.HandScript`, ``HandConfig``; a
person moving on, :class:`~robot_envs.hand.HumanMotion`'s ``"simultaneous"`` mode, stops once a finger touches the
cup); once the path has ended and the gripper is at the cup, the operator pushes the cup into the gripper (first
contact, force rising); when the fingers have closed on it they hold still (a person stops swaying) and let go after
a delay, then withdraw. How long they hold, and what else they do, is the operator's behaviour
(:data:`OPERATOR_BEHAVIOURS`, :attr:`OperatorConfig.behaviour`). :class:`ScriptedOperator`
takes these decisions each tick; the episode (:class:`~robot_envs.episode.HandoverEpisode`) ticks it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np

from robot_envs.validation import check_field_types, check_positive

if TYPE_CHECKING:
    from robot_envs.scene import CupHandoverScene

#: What the simulated operator does once the robot has the cup in its fingers (or while it approaches)
OperatorBehaviour = Literal["on_cue", "hold_5s", "hold_15s", "never", "pull_back", "move_again"]
#: The accepted values of ``OperatorConfig.behaviour``:
#:
#: - ``"on_cue"``: lets go after ``release_delay`` (0.3-1.2 s), before the paper's 2 s let-go wait has passed
#: - ``"hold_5s"``, ``"hold_15s"``: keeps holding for 5 s or 15 s, then lets go
#: - ``"never"``: never lets go
#: - ``"pull_back"``: after the grip, pulls the cup back along the approach, away from the robot (once); when the
#:   robot has let go of it and comes again, hands it over on cue
#: - ``"move_again"``: while the gripper approaches, moves the cup once more to a new spot, then hands it over on cue
OPERATOR_BEHAVIOURS: tuple[str, ...] = get_args(OperatorBehaviour)
_HOLD_S = {"hold_5s": 5.0, "hold_15s": 15.0, "never": math.inf}


def check_behaviour(behaviour: object) -> str:
    """
    :param behaviour: An operator behaviour's name
    :return: The name, if it is one of :data:`OPERATOR_BEHAVIOURS`; otherwise a ``ValueError`` lists them
    """
    if not isinstance(behaviour, str) or behaviour not in OPERATOR_BEHAVIOURS:
        raise ValueError(f"unknown operator behaviour {behaviour!r}; accepted: {', '.join(OPERATOR_BEHAVIOURS)}")
    return behaviour


@dataclass(frozen=True)
class OperatorConfig:
    """
    The operator's part of the handover, after the hand's random path (``HandConfig``).

    :param behaviour: What the operator does, one of :data:`OPERATOR_BEHAVIOURS` (default ``"on_cue"``)

    :param offer_distance: The operator starts pushing the cup into the gripper once the grip site is within this
        distance of the cup's centre (m) and the hand's path has ended
    :param offer_speed: Speed of that push into the fingers, against the gripper's approach (m/s)
    :param offer_depth: How far the operator pushes at most (m)
    :param release_delay: (min, max) of the uniform delay between the fingers closing on the cup and the operator
        letting go (s) when the operator lets go on cue; below the controller's 2 s let-go wait
    :param pull_delay: ``"pull_back"``: (min, max) of the uniform delay between the fingers closing and the pull (s)
    :param pull_distance: ``"pull_back"``: how far the hand pulls the cup back along the approach (m)
    :param pull_speed: ``"pull_back"``: speed of that pull (m/s)
    :param move_again_distance: ``"move_again"``: the hand moves the cup again once the grip site comes within this
        distance of it (m), after the hand's path has ended and before the offer
    :param move_again_shift: ``"move_again"``: the move's largest displacement per world axis (m): uniform in
        [0, x] away from the robot and in [-y, y], [-z, z]
    :param move_again_speed: ``"move_again"``: speed of that move (m/s)
    """

    behaviour: OperatorBehaviour = "on_cue"
    offer_distance: float = 0.03
    offer_speed: float = 0.01
    offer_depth: float = 0.04
    release_delay: tuple[float, float] = (0.3, 1.2)
    pull_delay: tuple[float, float] = (0.5, 1.0)
    pull_distance: float = 0.08
    pull_speed: float = 0.04
    move_again_distance: float = 0.08
    move_again_shift: tuple[float, float, float] = (0.03, 0.06, 0.04)
    move_again_speed: float = 0.04

    def __post_init__(self) -> None:
        check_field_types(self)
        check_behaviour(self.behaviour)
        for name in ("offer_distance", "offer_speed", "offer_depth", "pull_distance", "pull_speed"):
            check_positive(name, getattr(self, name))
        for name in ("move_again_distance", "move_again_speed"):
            check_positive(name, getattr(self, name))
        for name in ("release_delay", "pull_delay"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi):
                raise ValueError(f"{name} must be (min, max) seconds with 0 <= min <= max, got {(lo, hi)}")
        if len(self.move_again_shift) != 3 or min(self.move_again_shift) < 0:
            raise ValueError(f"move_again_shift must be three distances >= 0 (m), got {self.move_again_shift}")

    def hold_time(self, rng: np.random.Generator, behaviour: str | None = None) -> float:
        """
        How long the operator holds the cup after the fingers closed on it before letting go (s; ``inf``: never).

        :param rng: Draws the on-cue delay
        :param behaviour: The behaviour; ``None`` for ``self.behaviour``
        """
        name = check_behaviour(self.behaviour if behaviour is None else behaviour)
        if name in _HOLD_S:
            return _HOLD_S[name]
        return float(rng.uniform(*self.release_delay))


class _State(str, Enum):
    PATH = "path"
    OFFER = "offer"
    HOLD = "hold"
    PULL = "pull"  # pulling the cup back (``"pull_back"``)
    RELEASED = "released"


class ScriptedOperator:
    """
    The operator's decisions, one tick at a time: offer the cup once the hand's path has ended and the gripper is
    near, hold it once the fingers have closed, then let go, pull it back or move it again as the behaviour says.

    :param config: The operator's settings
    :param approach_axis: The servo's approach axis (the operator pushes against it and pulls along it)
    """

    def __init__(self, config: OperatorConfig, approach_axis: int) -> None:
        self.config = config
        self.approach_axis = approach_axis
        self.reset(config.behaviour)

    def reset(self, behaviour: str) -> None:
        """
        Start an episode with this behaviour.

        :param behaviour: One of :data:`OPERATOR_BEHAVIOURS`
        """
        self.behaviour = check_behaviour(behaviour)
        self.state = _State.PATH
        self.release_at = math.inf
        self.pull_at = math.inf
        self.move_again_t: float | None = None  # when the operator moved the cup again during the approach
        self.pull_t: float | None = None  # when the operator began pulling the cup back

    def step(self, t: float, scene: CupHandoverScene, rng: np.random.Generator, servo_frame: np.ndarray) -> None:
        """
        One tick: move the hand (or let go) as the behaviour says.

        :param t: The episode's time (s)
        :param scene: The scene whose hand the operator moves
        :param rng: The episode's generator (the move's shift, the delays)
        :param servo_frame: The servo's axes in the world (columns): the offer pushes against its approach axis
        """
        cfg, ax = self.config, self.approach_axis
        if self.state is _State.PATH:
            ended = scene.hand.clock >= scene.hand.end_time
            gap = float(np.linalg.norm(scene.eef_position - scene.cup_position))
            if scene.cup_grasped:
                self._hold(t, scene, rng)
            elif not ended and self._touch_ends_path(scene):
                scene.hand.hold()  # a person moving on ("simultaneous") stops there once a finger touches the cup
            elif self.behaviour == "move_again" and self.move_again_t is None and ended and gap <= cfg.move_again_distance:
                # the gripper is on its way: the operator moves the cup once more (away from the robot or sideways)
                self.move_again_t = t
                span = np.asarray(cfg.move_again_shift)
                shift = rng.uniform(-span, span)
                shift[ax] = abs(shift[ax])  # never toward the gripper
                scene.hand.move_to(scene.hand.position() + shift, cfg.move_again_speed)
            elif ended and gap <= cfg.offer_distance:
                push = -cfg.offer_depth * servo_frame[:, ax]  # into the fingers, against the gripper's approach
                scene.hand.move_to(scene.hand.position() + push, cfg.offer_speed)
                self.state = _State.OFFER
        elif self.state is _State.OFFER:
            if scene.cup_grasped:
                self._hold(t, scene, rng)
        elif self.state is _State.HOLD:
            if t >= self.pull_at:
                pull = np.zeros(3)
                pull[ax] = cfg.pull_distance  # away from the robot, the cup in the gripper
                scene.hand.move_to(scene.hand.position() + pull, cfg.pull_speed)
                self.pull_at = math.inf
                self.pull_t = t
                self.state = _State.PULL
            elif t >= self.release_at:
                scene.release()
                self.state = _State.RELEASED
        elif self.state is _State.PULL and scene.hand.clock >= scene.hand.end_time:
            self.state = _State.PATH  # holds the cup where the pull ended; offers it when the robot comes

    @staticmethod
    def _touch_ends_path(scene: CupHandoverScene) -> bool:
        motion = scene.config.hand.motion
        return motion is not None and motion.mode == "simultaneous" and scene.gripper_touches_cup

    def _hold(self, t: float, scene: CupHandoverScene, rng: np.random.Generator) -> None:
        # the fingers have closed on the cup: hold still (no more sway), then pull back (once) or let go after the
        # behaviour's wait
        scene.hand.still()
        if self.behaviour == "pull_back" and self.pull_t is None:
            self.pull_at = t + float(rng.uniform(*self.config.pull_delay))
            self.release_at = math.inf
        else:
            self.release_at = t + self.config.hold_time(rng, self.behaviour)
        self.state = _State.HOLD


__all__ = ["OPERATOR_BEHAVIOURS", "OperatorBehaviour", "OperatorConfig", "ScriptedOperator", "check_behaviour"]
