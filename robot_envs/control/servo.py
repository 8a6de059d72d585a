"""The stepped servo of the cup handover: per axis, a step size set by the Table I area of the error.

Paper: Sec. III-A, Eq. (6)-(8) and Table I (error per axis, five step areas, a step-size range per area
reached by accelerating / decelerating the step, X and Z aligned before the approach along Y, which pauses
while the object moves).

Plain Python and numpy, independent of any simulator: the caller feeds one tick of measurements (time,
object estimate, gripper position) and gets back a displacement of the gripper set-point.

Units: SI throughout, metres, seconds (the paper's Table I millimetres appear in the defaults converted to
metres). Positions are 3-vectors in the world frame, axis order (x, y, z). The step size ``S`` of Eq. (7)-(8)
is a displacement per control tick; its ranges are configured as speeds (m/s) so that they do not change
meaning with the control period: ``S = speed * dt``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from robot_envs.validation import as_vec3, check_field_types, check_non_negative, check_positive, check_time, is_finite_number

#: The paper's Table I area bounds on |e| (mm): Area1 < 30, Area2 30-120, Area3 120-300, Area4 300-540, Area5 > 540
TABLE_I_BOUNDS_MM: tuple[float, float, float, float] = (30.0, 120.0, 300.0, 540.0)
#: The same bounds in metres, the unit of the API
TABLE_I_BOUNDS: tuple[float, float, float, float] = (0.030, 0.120, 0.300, 0.540)

#: Default step-speed range (StepMin, StepMax) per area in m/s. The paper does not give them; chosen so that the
#: gripper crosses Area5 at 10-15 cm/s and creeps through Area1 at 0.5-1 cm/s (Fig. 9: fast at first, slower close in).
DEFAULT_SPEED_RANGES: tuple[tuple[float, float], ...] = (
    (0.005, 0.010),  # Area1, |e| < 30 mm
    (0.010, 0.030),  # Area2, 30-120 mm
    (0.030, 0.060),  # Area3, 120-300 mm
    (0.060, 0.100),  # Area4, 300-540 mm
    (0.100, 0.150),  # Area5, > 540 mm
)

AXIS_NAMES: tuple[str, str, str] = ("x", "y", "z")


def area_of(abs_error: float, bounds: Sequence[float] = TABLE_I_BOUNDS) -> int:
    """
    The Table I area (1 to 5) of an absolute position error.

    Paper: Table I. A bound belongs to the area above it (|e| = 30 mm is Area2).

    :param abs_error: |e| of one axis (m)
    :param bounds: The four increasing area bounds (m)
    :return: The area number, 1 (closest) to 5 (farthest)
    """
    area = 1
    for bound in bounds:
        if abs_error >= bound:
            area += 1
    return area


def direction_flag(error: float, deadband: float = 0.0) -> int:
    """
    The direction flag of Eq. (7): +1 when the object is ahead of the gripper on the axis, -1 when behind.

    Paper: Eq. (7), flag = 1 if e > 0, else -1. Within the deadband (|e| <= deadband) the flag is 0: the axis
    is aligned and the gripper does not move, instead of dithering around the object.

    :param error: e = object - gripper on one axis (m), Eq. (6)
    :param deadband: Error treated as zero (m)
    :return: -1, 0 or +1
    """
    if abs(error) <= deadband:
        return 0
    return 1 if error > 0 else -1


def ramp_step(step: float, step_min: float, step_max: float, acc: float, dec: float) -> float:
    """
    One update of the step size toward its area's range.

    Paper: Eq. (8): S_next = S_pre + acc if S_pre < StepMin; S_pre - dec if S_pre > StepMax; S_pre otherwise.
    The increment is clipped at the far end of the range (a large ``acc`` does not jump past StepMax, nor a
    large ``dec`` below StepMin), so the step always lands in or moves toward the range.

    :param step: S_pre, the previous step (any unit, the same for every argument)
    :param step_min: StepMin of the current area
    :param step_max: StepMax of the current area
    :param acc: Increment when accelerating
    :param dec: Decrement when decelerating
    :return: S_next
    """
    tol = 1e-9 * step_max  # rounding in repeated increments must not count as outside the range
    if step < step_min - tol:
        return min(step + acc, step_max)
    if step > step_max + tol:
        return max(step - dec, step_min)
    return step


@dataclass(frozen=True)
class ServoConfig:
    """
    Settings of the stepped servo (Table I, Eq. 6-8). SI units.

    :param dt: Control period (s): one call of :meth:`SteppedServo.step` moves the set-point once
    :param area_bounds: The four bounds of |e| between Areas 1-5 (m); Table I: 30, 120, 300, 540 mm
    :param speed_ranges: (StepMin, StepMax) of each of the five areas as speeds (m/s); the step per tick is
        speed * dt. Not given by the paper; defaults in :data:`DEFAULT_SPEED_RANGES`
    :param acc: acc of Eq. (8) as an acceleration (m/s^2): the speed rises by acc * dt per tick. Not given
        by the paper
    :param dec: dec of Eq. (8) as a deceleration (m/s^2). Not given by the paper
    :param deadband: |e| at or below which an axis counts as reached and does not move (m)
    :param align_tolerance: |e| of each lateral axis (X and Z for a Y approach) at or below which the gripper
        counts as aligned with the object, so that the approach may start (m)
    :param still_tolerance: How far the object estimate may wander from where it came to rest and still count
        as not moving (m); above perception noise, below a deliberate move
    :param still_time: How long the object must stay still, with the gripper aligned, before the approach
        starts or resumes (s); paper Sec. IV: 2 s
    :param approach_axis: The axis of the approach (0 = x, 1 = y, 2 = z); the paper approaches along Y
    :param gate_agent: In agent mode (flags given), also hold the approach axis until aligned and still; with
        ``False`` the agent's approach flag is obeyed at once (to let an agent learn the ordering itself)
    """

    dt: float = 0.05
    area_bounds: tuple[float, float, float, float] = TABLE_I_BOUNDS
    speed_ranges: tuple[tuple[float, float], ...] = DEFAULT_SPEED_RANGES
    acc: float = 0.1
    dec: float = 0.2
    deadband: float = 0.0005
    align_tolerance: float = 0.005
    still_tolerance: float = 0.005
    still_time: float = 2.0
    approach_axis: int = 1
    gate_agent: bool = True

    def __post_init__(self) -> None:
        check_field_types(self)
        check_positive("dt", self.dt, "number of seconds (e.g. 0.05)")
        bounds = tuple(self.area_bounds)
        if len(bounds) != 4 or not all(is_finite_number(b) and b > 0 for b in bounds):
            raise ValueError(f"area_bounds must be four finite distances > 0 in metres (Table I), got {self.area_bounds}")
        if any(a >= b for a, b in itertools.pairwise(bounds)):
            raise ValueError(f"area_bounds must be strictly increasing, got {self.area_bounds}")
        ranges = tuple(self.speed_ranges)
        if len(ranges) != 5:
            raise ValueError(f"speed_ranges must hold one (StepMin, StepMax) pair per area, five in all, got {len(ranges)}")
        for i, pair in enumerate(ranges, start=1):
            if len(pair) != 2 or not all(is_finite_number(v) for v in pair) or not (0 < pair[0] <= pair[1]):
                raise ValueError(
                    f"speed_ranges[Area{i}] must be (StepMin, StepMax) in m/s, 0 < StepMin <= StepMax, got {pair}"
                )
        for name in ("acc", "dec"):
            check_positive(name, getattr(self, name), "acceleration in m/s^2")
        for name in ("deadband", "still_time"):
            check_non_negative(name, getattr(self, name))
        for name in ("align_tolerance", "still_tolerance"):
            check_positive(name, getattr(self, name), "distance in metres")
        if self.align_tolerance < self.deadband:
            raise ValueError(f"align_tolerance ({self.align_tolerance}) must be >= deadband ({self.deadband})")
        if isinstance(self.approach_axis, bool) or self.approach_axis not in (0, 1, 2):
            raise ValueError(f"approach_axis must be 0 (x), 1 (y) or 2 (z), got {self.approach_axis!r}")

    @property
    def lateral_axes(self) -> tuple[int, int]:
        """The two axes aligned before the approach (X and Z for the paper's Y approach)."""
        a, b = (i for i in range(3) if i != self.approach_axis)
        return a, b

    def step_range(self, area: int) -> tuple[float, float]:
        """(StepMin, StepMax) of an area as displacements per tick (m)."""
        lo, hi = self.speed_ranges[area - 1]
        return lo * self.dt, hi * self.dt


class ServoStatus(str, Enum):
    """What the servo did on a tick."""

    NOT_FOUND = "not_found"  # no object estimate: hold still
    ALIGNING = "aligning"  # lateral axes not yet aligned: the approach axis holds
    WAITING = "waiting_still"  # aligned, waiting for the object to stay still for still_time
    APPROACHING = "approaching"  # the approach axis moves


@dataclass(frozen=True)
class ServoOutput:
    """
    One tick of the stepped servo.

    :param delta: Displacement of the gripper set-point for this tick (m), world frame
    :param error: e = object - gripper per axis (m), Eq. (6); NaN when the object was not found
    :param flags: Direction flag per axis actually used (-1, 0, +1), Eq. (7)
    :param areas: Table I area (1-5) of |e| per axis; 0 when the object was not found
    :param step: Step magnitude per axis applied this tick (m), |delta|
    :param status: What the servo did (:class:`ServoStatus`)
    :param object_moved: Whether the object estimate moved beyond ``still_tolerance`` on this tick
    """

    delta: np.ndarray
    error: np.ndarray
    flags: tuple[int, int, int]
    areas: tuple[int, int, int]
    step: np.ndarray
    status: ServoStatus
    object_moved: bool


class SteppedServo:
    """
    The stepped servo of Sec. III-A: per axis, a step size that depends on the Table I area of the error.

    Paper: Eq. (6) (error), Table I (areas), Eq. (8) (step ramp), Eq. (7) (set-point update).

    Each tick (Eq. 6-8):

    1. e = object - gripper per axis (Eq. 6); the area of |e| picks (StepMin, StepMax) (Table I).
    2. The step S ramps toward that range by acc / dec (Eq. 8), starting from the step the axis made on the
       previous tick (zero after a pause), so the speed changes gradually.
    3. The set-point moves by flag * S (Eq. 7). Moving toward the object, the step is capped at |e| so the
       gripper never passes it.
    4. The lateral axes (X, Z) servo first; the approach axis (Y) holds until both are within
       ``align_tolerance`` and the object has stayed still (within ``still_tolerance``) for ``still_time``
       with the gripper aligned. Any move of the object pauses the approach and restarts that wait.

    Two modes: automatic (``flags=None``: the flag comes from the sign of e, Eq. 7) and agent (``flags`` given:
    an external policy picks each axis' direction in {-1, 0, +1}, the servo picks the step magnitude). With
    ``gate_agent`` (default) the approach-axis gate of point 4 applies to the agent too.

    :param config: Settings; ``None`` for the defaults
    """

    def __init__(self, config: ServoConfig | None = None) -> None:
        self.config = config if config is not None else ServoConfig()
        self.reset()

    def reset(self) -> None:
        """Forget the step sizes, the stillness timer and the time."""
        self._speed = np.zeros(3)  # |step| / dt of the previous tick per axis (m/s): S_pre of Eq. (8)
        self._anchor: np.ndarray | None = None  # where the object came to rest
        self._ready_since: float | None = None  # since when aligned and still
        self._last_t: float | None = None

    def hold(self) -> None:
        """Note that the gripper was held still this tick (by the caller): the next step ramps up from zero."""
        self._speed[:] = 0.0

    @property
    def speed(self) -> np.ndarray:
        """Speed of the previous tick's step per axis (m/s): S_pre / dt of Eq. (8)."""
        return self._speed.copy()

    def step(
        self,
        t: float,
        object_pos: Sequence[float] | np.ndarray | None,
        gripper_pos: Sequence[float] | np.ndarray,
        flags: Sequence[int] | np.ndarray | None = None,
    ) -> ServoOutput:
        """
        One control tick.

        :param t: Time (s), non-decreasing from call to call
        :param object_pos: Estimated object (tracking point D, Eq. 5) position (m), or ``None`` (or NaN) when
            perception did not find it: the servo then holds still
        :param gripper_pos: Measured gripper position (m)
        :param flags: ``None`` for the automatic mode; else the agent's direction per axis in {-1, 0, +1}
        :return: The tick's :class:`ServoOutput`
        """
        cfg = self.config
        check_time(t, self._last_t)
        gripper = as_vec3(gripper_pos, "gripper_pos")
        agent_flags = self._check_flags(flags)
        obj = None if object_pos is None else np.asarray(object_pos, dtype=float)
        if obj is not None and obj.shape != (3,):
            raise ValueError(f"object_pos must be a 3-vector (x, y, z) in metres or None, got shape {obj.shape}")
        self._last_t = t
        if obj is None or not np.all(np.isfinite(obj)):
            # no estimate: no made-up motion; the object may have moved meanwhile, so the stillness wait restarts
            self._speed[:] = 0.0
            self._anchor = None
            self._ready_since = None
            zeros = np.zeros(3)
            return ServoOutput(zeros, np.full(3, np.nan), (0, 0, 0), (0, 0, 0), zeros.copy(), ServoStatus.NOT_FOUND, False)

        error = obj - gripper  # Eq. (6)
        moved = self._update_stillness(t, obj)
        status = self._gate(t, error, moved)

        used = [0, 0, 0]
        areas = [0, 0, 0]
        delta = np.zeros(3)
        for i in range(3):
            areas[i] = area_of(abs(error[i]), cfg.area_bounds)
            if agent_flags is None:
                flag = direction_flag(error[i], cfg.deadband)  # Eq. (7)
                gated = True
            else:
                flag = agent_flags[i]
                gated = cfg.gate_agent
            if i == cfg.approach_axis and gated and status is not ServoStatus.APPROACHING:
                flag = 0  # X and Z first; pause while the object moves
            if flag == 0:
                self._speed[i] = 0.0
                continue
            lo, hi = cfg.speed_ranges[areas[i] - 1]
            speed = ramp_step(self._speed[i], lo, hi, cfg.acc * cfg.dt, cfg.dec * cfg.dt)  # Eq. (8)
            step = speed * cfg.dt
            if flag * error[i] > 0:
                step = min(step, abs(error[i]))  # do not pass the object
            used[i] = flag
            delta[i] = flag * step  # Eq. (7): x^{k+1} = x^k + flag * S
            self._speed[i] = step / cfg.dt
        return ServoOutput(
            delta=delta,
            error=error,
            flags=(used[0], used[1], used[2]),
            areas=(areas[0], areas[1], areas[2]),
            step=np.abs(delta),
            status=status,
            object_moved=moved,
        )

    def _gate(self, t: float, error: np.ndarray, moved: bool) -> ServoStatus:
        # point 4 of the class docstring: X and Z aligned, then the object still for still_time, before the approach
        cfg = self.config
        aligned = all(abs(error[i]) <= cfg.align_tolerance for i in cfg.lateral_axes)
        if not aligned or moved:
            self._ready_since = None
        elif self._ready_since is None:
            self._ready_since = t
        ready = self._ready_since is not None and t - self._ready_since >= cfg.still_time - 1e-9
        if not aligned:
            return ServoStatus.ALIGNING
        if not ready:
            return ServoStatus.WAITING
        return ServoStatus.APPROACHING

    def _update_stillness(self, t: float, obj: np.ndarray) -> bool:
        if self._anchor is None or float(np.linalg.norm(obj - self._anchor)) > self.config.still_tolerance:
            first = self._anchor is None
            self._anchor = obj.copy()
            return not first
        return False

    @staticmethod
    def _check_flags(flags: Sequence[int] | np.ndarray | None) -> tuple[int, int, int] | None:
        if flags is None:
            return None
        arr = np.asarray(flags)
        if arr.shape != (3,) or not all(float(f) in (-1.0, 0.0, 1.0) for f in arr):
            raise ValueError(f"flags must be three directions, each -1, 0 or +1 (None: automatic mode), got {flags!r}")
        return int(arr[0]), int(arr[1]), int(arr[2])
