"""The operator's scripted hand: a randomised path of moves and pauses that can be paused, redirected or held still.

Two kinds of path: :meth:`HandScript.random`, straight moves at constant speed between pauses (the v1 operator),
and :meth:`HandScript.human`, a person's reach (:class:`HumanMotion`): from a rest pose along a minimum-jerk path
to a handover location, with a slow sway and a small tremor on top, holding still there or moving on until the
robot's fingers touch the cup. The hand is a MuJoCo mocap body; :class:`HandScript` only computes where it is at a
given time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_envs.validation import check_field_types, check_non_negative, check_positive

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]
#: How a path segment goes from its start to its end: at constant speed, or along a minimum-jerk profile
Profile = Literal["linear", "minimum_jerk"]
#: What the person does once the reach has ended (:attr:`HumanMotion.mode`): HandoverSim's two settings
OfferMode = Literal["hold_still", "simultaneous"]
OFFER_MODES: tuple[str, ...] = get_args(OfferMode)


def minimum_jerk(a: float) -> float:
    """
    The minimum-jerk profile of a point-to-point move (Flash and Hogan 1985): the fraction of the way covered at
    the fraction ``a`` of the move's time, with zero velocity and acceleration at both ends.

    :param a: Fraction of the move's duration, clipped to [0, 1]
    """
    a = min(max(a, 0.0), 1.0)
    return a**3 * (10.0 - 15.0 * a + 6.0 * a * a)


def _check_range(name: str, value: tuple[float, float], minimum: float = 0.0) -> None:
    lo, hi = value
    if not (minimum <= lo <= hi):
        raise ValueError(f"{name} must be (min, max) with {minimum} <= min <= max, got {value}")


@dataclass(frozen=True)
class HumanMotion:
    """
    How a person hands the cup over (:meth:`HandScript.human`): the hand rests, then reaches along a minimum-jerk
    path to a handover location drawn uniformly in ``HandConfig``'s region, swaying slowly and trembling a little
    all the while, until the robot's fingers have closed on the cup.

    :param mode: ``"hold_still"``: the hand stops at the handover location (HandoverSim's "hold still" setting);
        ``"simultaneous"``: it keeps moving there, slow minimum-jerk moves about the handover location, until a
        finger of the gripper touches the cup (HandoverSim's "simultaneous" setting)
    :param rest: Where the cup's centre is before the reach, world frame, metres (the operator's side of the table)
    :param start_delay: (min, max) of the uniform wait before the reach starts, seconds
    :param reach_duration: (min, max) of the reach's duration, seconds
    :param sway_amplitude: Largest amplitude of the slow sway per world axis, metres (each axis draws its own in
        [half, full])
    :param sway_frequency: (min, max) of the sway's frequency per axis, Hz
    :param tremor_amplitude: Largest amplitude of the tremor per world axis, metres
    :param tremor_frequency: (min, max) of the tremor's frequency per axis, Hz (physiological tremor: 8-12 Hz)
    :param wander: ``"simultaneous"``: the largest displacement of each further move from the handover location,
        per world axis, metres
    :param wander_duration: ``"simultaneous"``: (min, max) of each further move's duration, seconds
    :param wander_for: ``"simultaneous"``: how long the further moves last at most, seconds (then the hand holds)
    """

    mode: OfferMode = "hold_still"
    rest: Vec3 = (0.30, 0.08, 1.00)
    start_delay: tuple[float, float] = (0.0, 1.0)
    reach_duration: tuple[float, float] = (0.8, 1.6)
    sway_amplitude: float = 0.008
    sway_frequency: tuple[float, float] = (0.15, 0.5)
    tremor_amplitude: float = 0.001
    tremor_frequency: tuple[float, float] = (8.0, 12.0)
    wander: Vec3 = (0.04, 0.05, 0.04)
    wander_duration: tuple[float, float] = (1.2, 2.5)
    wander_for: float = 120.0

    def __post_init__(self) -> None:
        check_field_types(self)  # the mode among them
        for name in ("start_delay", "reach_duration", "sway_frequency", "tremor_frequency", "wander_duration"):
            _check_range(name, getattr(self, name))
        for name in ("reach_duration", "wander_duration"):
            check_positive(f"{name}[0]", getattr(self, name)[0], "duration in seconds")
        for name in ("sway_amplitude", "tremor_amplitude", "wander_for"):
            check_non_negative(name, getattr(self, name))
        if min(self.wander) < 0:
            raise ValueError(f"wander must be three distances >= 0 (m), got {self.wander}")


@dataclass(frozen=True)
class Oscillation:
    """
    A sum of sinusoids per world axis, the sway and tremor of :class:`HumanMotion`: ``offset(t)`` is
    ``sum_k amplitude[k] * sin(2 pi frequency[k] t + phase[k])``, each row of shape (3,).

    :param amplitude: (k, 3) amplitudes, metres
    :param frequency: (k, 3) frequencies, Hz
    :param phase: (k, 3) phases, radians
    """

    amplitude: FloatArray
    frequency: FloatArray
    phase: FloatArray

    @classmethod
    def draw(cls, rng: np.random.Generator, motion: HumanMotion) -> Oscillation:
        """
        The sway and tremor of one episode.

        :param rng: Draws amplitudes (half to full of the largest), frequencies and phases
        :param motion: The person's settings
        """
        largest = np.array([[motion.sway_amplitude], [motion.tremor_amplitude]])
        amplitude = largest * rng.uniform(0.5, 1.0, size=(2, 3))
        frequency = np.stack([rng.uniform(*motion.sway_frequency, size=3), rng.uniform(*motion.tremor_frequency, size=3)])
        return cls(amplitude, frequency, rng.uniform(0.0, 2.0 * math.pi, size=(2, 3)))

    def offset(self, t: float) -> FloatArray:
        """The displacement at time ``t`` (seconds), world frame, metres."""
        return np.asarray((self.amplitude * np.sin(2.0 * math.pi * self.frequency * t + self.phase)).sum(axis=0))


@dataclass(frozen=True)
class Segment:
    """
    One piece of the hand's path on the script's own clock: a straight move at constant speed, or a pause.

    :param start: script time at which the segment begins, seconds
    :param end: script time at which it ends, seconds
    :param p0: position at ``start``, world frame, metres
    :param p1: position at ``end`` (equal to ``p0`` for a pause)
    :param profile: ``"linear"``: constant speed; ``"minimum_jerk"``: :func:`minimum_jerk`
    """

    start: float
    end: float
    p0: FloatArray
    p1: FloatArray
    profile: Profile = "linear"

    def at(self, t: float) -> FloatArray:
        if self.end <= self.start:
            return self.p1.copy()
        a = min(max((t - self.start) / (self.end - self.start), 0.0), 1.0)
        if self.profile == "minimum_jerk":
            a = minimum_jerk(a)
        return self.p0 + a * (self.p1 - self.p0)


class HandScript:
    """
    A path of moves and pauses on a clock that advances only while the hand is not paused, plus an optional
    oscillation (a person's sway and tremor) on a clock of its own that redirecting the path does not reset.

    :param start: the hand's position at time 0, world frame, metres
    :param oscillation: added to the path until :meth:`still` (None: none)
    """

    def __init__(self, start: ArrayLike, oscillation: Oscillation | None = None) -> None:
        self._segments: list[Segment] = []
        self._start = np.asarray(start, dtype=np.float64).copy()
        self._clock = 0.0
        self._paused = False
        self._oscillation = oscillation
        self._motion_clock = 0.0

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        low: ArrayLike,
        high: ArrayLike,
        n_moves: int,
        speed_range: tuple[float, float],
        pause_range: tuple[float, float],
    ) -> HandScript:
        """
        A random path: start at a uniform point of the box ``[low, high]``, pause, then ``n_moves`` times move in a
        straight line to another uniform point and pause there; afterwards the hand stays at the last point.

        :param rng: the random generator (seeded by the env's ``reset(seed=...)``)
        :param low: lower corner of the box the hand's path stays in, world frame, metres
        :param high: upper corner of that box
        :param n_moves: number of straight moves, >= 0
        :param speed_range: (min, max) speed of a move, m/s
        :param pause_range: (min, max) duration of a pause, seconds
        """
        lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        script = cls(rng.uniform(lo, hi))
        script.append_pause(float(rng.uniform(*pause_range)))
        for _ in range(n_moves):
            script.append_move(rng.uniform(lo, hi), float(rng.uniform(*speed_range)))
            script.append_pause(float(rng.uniform(*pause_range)))
        return script

    @classmethod
    def human(
        cls, rng: np.random.Generator, motion: HumanMotion, low: ArrayLike, high: ArrayLike, rest: ArrayLike
    ) -> HandScript:
        """
        A person's offer (:class:`HumanMotion`): wait at ``rest``, reach along a minimum-jerk path to a handover
        location drawn uniformly in the box ``[low, high]``, and in ``"simultaneous"`` mode go on with slow
        minimum-jerk moves about it (inside the box) for ``motion.wander_for`` seconds; sway and tremor throughout.

        :param rng: the random generator (seeded by the env's ``reset(seed=...)``)
        :param motion: the person's settings
        :param low: lower corner of the handover region, world frame, metres
        :param high: upper corner of that box
        :param rest: where the hand starts
        """
        lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        script = cls(rest, Oscillation.draw(rng, motion))
        script.append_pause(float(rng.uniform(*motion.start_delay)))
        goal = rng.uniform(lo, hi)
        script.append_move_for(goal, float(rng.uniform(*motion.reach_duration)), "minimum_jerk")
        if motion.mode == "simultaneous":
            span = np.asarray(motion.wander)
            while script.end_time < motion.wander_for:
                target = np.clip(goal + rng.uniform(-span, span), lo, hi)
                script.append_move_for(target, float(rng.uniform(*motion.wander_duration)), "minimum_jerk")
        return script

    @property
    def clock(self) -> float:
        """The script's own time, seconds: simulation time during which the hand was not paused."""
        return self._clock

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def end_time(self) -> float:
        """Script time at which the path ends (the hand holds still afterwards)."""
        return self._segments[-1].end if self._segments else 0.0

    @property
    def moving(self) -> bool:
        """Whether the hand is moving now (not paused, inside a move segment)."""
        if self._paused:
            return False
        seg = self._segment_at(self._clock)
        return seg is not None and not np.array_equal(seg.p0, seg.p1)

    @property
    def oscillating(self) -> bool:
        """Whether a sway and tremor is added to the path (until :meth:`still`)."""
        return self._oscillation is not None

    def _offset(self) -> FloatArray:
        return np.zeros(3) if self._oscillation is None else self._oscillation.offset(self._motion_clock)

    def _last_point(self) -> FloatArray:
        return self._segments[-1].p1 if self._segments else self._start

    def _segment_at(self, t: float) -> Segment | None:
        for seg in self._segments:
            if seg.start <= t < seg.end:
                return seg
        return None

    def append_move(self, target: ArrayLike, speed: float) -> None:
        """Append a straight move to ``target`` at ``speed`` m/s (> 0)."""
        check_positive("speed", speed, "speed in m/s")
        p0 = self._last_point().copy()
        p1 = np.asarray(target, dtype=np.float64).copy()
        t0 = self.end_time
        self._segments.append(Segment(t0, t0 + float(np.linalg.norm(p1 - p0)) / speed, p0, p1))

    def append_move_for(self, target: ArrayLike, duration: float, profile: Profile = "linear") -> None:
        """
        Append a move to ``target`` that takes ``duration`` seconds (> 0).

        :param target: the path's end, world frame, metres
        :param duration: seconds
        :param profile: ``"linear"`` (constant speed) or ``"minimum_jerk"``
        """
        check_positive("duration", duration, "move duration in seconds")
        p0 = self._last_point().copy()
        t0 = self.end_time
        self._segments.append(Segment(t0, t0 + duration, p0, np.asarray(target, dtype=np.float64).copy(), profile))

    def append_pause(self, duration: float) -> None:
        """Append a pause of ``duration`` seconds (>= 0)."""
        check_non_negative("duration", duration, "pause in seconds")
        p = self._last_point().copy()
        t0 = self.end_time
        self._segments.append(Segment(t0, t0 + duration, p, p))

    def _path_position(self) -> FloatArray:
        t = self._clock
        seg = self._segment_at(t)
        if seg is not None:
            return seg.at(t)
        return self._last_point().copy() if t >= self.end_time else self._start.copy()

    def position(self) -> FloatArray:
        """The hand's position now: the path's, plus the sway and tremor while there is one."""
        return self._path_position() + self._offset() if self._oscillation is not None else self._path_position()

    def advance(self, dt: float) -> None:
        """Advance the script's clocks by ``dt`` seconds unless paused."""
        if not self._paused:
            self._clock += dt
            self._motion_clock += dt

    def pause(self) -> None:
        """Stop where the hand is; :meth:`resume` goes on along the same path."""
        self._paused = True

    def resume(self) -> None:
        """Go on along the path after :meth:`pause`."""
        self._paused = False

    def hold(self) -> None:
        """Drop the rest of the path: the hand stays where it is until told to move (swaying, if it does)."""
        self._start = self._path_position()
        self._segments = []
        self._clock = 0.0
        self._paused = False

    def still(self) -> None:
        """Drop the rest of the path and the sway and tremor: the hand stays exactly where it is now."""
        here = self.position()
        self._oscillation = None
        self.hold()
        self._start = here

    def move_to(self, target: ArrayLike, speed: float) -> None:
        """
        Drop the rest of the path and move in a straight line to ``target`` at ``speed`` m/s, then hold; a sway
        goes on about the path (the path aims at ``target`` less the sway's offset now, so the move starts where the
        hand is).
        """
        self.hold()
        self.append_move(np.asarray(target, dtype=np.float64) - self._offset(), speed)
