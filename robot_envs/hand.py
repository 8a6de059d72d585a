"""The operator's scripted hand: a randomised path of straight moves and pauses that can be paused,
redirected or held still.

The hand is a MuJoCo mocap body; :class:`HandScript` only computes where it is at a given time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_envs.validation import check_non_negative, check_positive

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Segment:
    """
    One piece of the hand's path on the script's own clock: a straight move at constant speed, or a pause.

    :param start: script time at which the segment begins, seconds
    :param end: script time at which it ends, seconds
    :param p0: position at ``start``, world frame, metres
    :param p1: position at ``end`` (equal to ``p0`` for a pause)
    """

    start: float
    end: float
    p0: FloatArray
    p1: FloatArray

    def at(self, t: float) -> FloatArray:
        if self.end <= self.start:
            return self.p1.copy()
        a = min(max((t - self.start) / (self.end - self.start), 0.0), 1.0)
        return self.p0 + a * (self.p1 - self.p0)


class HandScript:
    """
    A piecewise-linear path with pauses on a clock that advances only while the hand is not paused.

    :param start: the hand's position at time 0, world frame, metres
    """

    def __init__(self, start: ArrayLike) -> None:
        self._segments: list[Segment] = []
        self._start = np.asarray(start, dtype=np.float64).copy()
        self._clock = 0.0
        self._paused = False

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

    def append_pause(self, duration: float) -> None:
        """Append a pause of ``duration`` seconds (>= 0)."""
        check_non_negative("duration", duration, "pause in seconds")
        p = self._last_point().copy()
        t0 = self.end_time
        self._segments.append(Segment(t0, t0 + duration, p, p))

    def position(self) -> FloatArray:
        """The hand's position now."""
        t = self._clock
        seg = self._segment_at(t)
        if seg is not None:
            return seg.at(t)
        return self._last_point().copy() if t >= self.end_time else self._start.copy()

    def advance(self, dt: float) -> None:
        """Advance the script's clock by ``dt`` seconds unless paused."""
        if not self._paused:
            self._clock += dt

    def pause(self) -> None:
        """Stop where the hand is; :meth:`resume` goes on along the same path."""
        self._paused = True

    def resume(self) -> None:
        """Go on along the path after :meth:`pause`."""
        self._paused = False

    def hold(self) -> None:
        """Drop the rest of the path: the hand stays where it is until told to move."""
        here = self.position()
        self._start = here
        self._segments = []
        self._clock = 0.0
        self._paused = False

    def move_to(self, target: ArrayLike, speed: float) -> None:
        """Drop the rest of the path and move in a straight line to ``target`` at ``speed`` m/s, then hold."""
        self.hold()
        self.append_move(target, speed)
