"""Stepped servo controller and force-triggered handover state machine for the cup handover.

Paper: Sec. III-A, Eq. (6)-(8) and Table I (the stepped servo: error per axis, five step areas,
a step-size range per area reached by accelerating / decelerating the step, X and Z aligned
before the approach along Y, which pauses while the object moves), and Sec. IV, Fig. 9-10 (the
handover: first contact, grip once the wrist force exceeds 3 N, impedance control that zeroes
Fz, 2 s of zero force means the operator has let go, transfer to the target at 2 cm/s).

Everything here is plain Python and numpy, independent of any simulator: the caller feeds one
tick of measurements (time, object estimate, gripper position, wrist force, gripper state) and
gets back a displacement of the gripper set-point and a gripper command.

Units: SI throughout, metres, seconds, newtons (the paper's Table I millimetres appear in the
defaults converted to metres). Positions and forces are 3-vectors in the world frame, axis order
(x, y, z). The servo's step size ``S`` of Eq. (7)-(8) is a displacement per control tick; its
ranges are configured as speeds (m/s) so that they do not change meaning with the control period:
``S = speed * dt``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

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


def _finite(x: float) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _vec3(value: object, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector (x, y, z) in metres, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _check_time(t: float, last: float | None) -> None:
    if not _finite(t):
        raise ValueError(f"t must be a finite time in seconds, got {t!r}")
    if last is not None and t < last:
        raise ValueError(f"t must not decrease between ticks: got {t} after {last}; call reset() to start over")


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
        if not (_finite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a finite number of seconds > 0 (e.g. 0.05), got {self.dt}")
        bounds = tuple(self.area_bounds)
        if len(bounds) != 4 or not all(_finite(b) and b > 0 for b in bounds):
            raise ValueError(f"area_bounds must be four finite distances > 0 in metres (Table I), got {self.area_bounds}")
        if any(a >= b for a, b in itertools.pairwise(bounds)):
            raise ValueError(f"area_bounds must be strictly increasing, got {self.area_bounds}")
        ranges = tuple(self.speed_ranges)
        if len(ranges) != 5:
            raise ValueError(f"speed_ranges must hold one (StepMin, StepMax) pair per area, five in all, got {len(ranges)}")
        for i, pair in enumerate(ranges, start=1):
            if len(pair) != 2 or not all(_finite(v) for v in pair) or not (0 < pair[0] <= pair[1]):
                raise ValueError(
                    f"speed_ranges[Area{i}] must be (StepMin, StepMax) in m/s, 0 < StepMin <= StepMax, got {pair}"
                )
        for name in ("acc", "dec"):
            value = getattr(self, name)
            if not (_finite(value) and value > 0):
                raise ValueError(f"{name} must be a finite acceleration > 0 in m/s^2, got {value}")
        for name in ("deadband", "still_time"):
            value = getattr(self, name)
            if not (_finite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        for name in ("align_tolerance", "still_tolerance"):
            value = getattr(self, name)
            if not (_finite(value) and value > 0):
                raise ValueError(f"{name} must be a finite distance > 0 in metres, got {value}")
        if self.align_tolerance < self.deadband:
            raise ValueError(f"align_tolerance ({self.align_tolerance}) must be >= deadband ({self.deadband})")
        if self.approach_axis not in (0, 1, 2) or isinstance(self.approach_axis, bool):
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
        _check_time(t, self._last_t)
        gripper = _vec3(gripper_pos, "gripper_pos")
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
        aligned = all(abs(error[i]) <= cfg.align_tolerance for i in cfg.lateral_axes)
        if not aligned or moved:
            self._ready_since = None
        elif self._ready_since is None:
            self._ready_since = t
        ready = self._ready_since is not None and t - self._ready_since >= cfg.still_time - 1e-9
        if not aligned:
            status = ServoStatus.ALIGNING
        elif not ready:
            status = ServoStatus.WAITING
        else:
            status = ServoStatus.APPROACHING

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


class Phase(str, Enum):
    """Phases of the handover (Sec. IV, Fig. 9-10)."""

    CALIBRATE = "calibrate"  # hold still, measure the unloaded wrist force
    TRACK = "track"  # align X and Z with the cup; wait until it stays still
    APPROACH = "approach"  # step along Y toward the cup
    SEEK_CONTACT = "seek_contact"  # |e_y| in Area1: creep in, waiting for first contact
    CONTACT = "contact"  # contact force rising: hold, wait for the grip threshold
    GRIP = "grip"  # close the gripper
    IMPEDANCE = "impedance"  # admittance along the approach axis zeroes Fz while the operator holds the cup
    CARRY = "carry"  # the operator let go: carry the cup to the target at carry_speed
    PLACE = "place"  # at the target: open the gripper
    DONE = "done"
    SAFETY_STOP = "safety_stop"  # latched: the arm holds until reset()


class GripperCommand(str, Enum):
    OPEN = "open"
    CLOSE = "close"


@dataclass(frozen=True)
class HandoverConfig:
    """
    Settings of the handover state machine (Sec. IV). SI units; forces are the force the environment exerts
    on the end effector, in the world frame.

    :param baseline_ticks: Ticks averaged, holding still with no contact, to measure the unloaded wrist force
        (the Panda's sensor reads about 5 N with nothing touching it, the UR5e's about 1.5 N)
    :param force_baseline: A known unloaded force vector (N) instead of measuring it; ``None`` to measure
    :param baseline_spread: Largest deviation of one calibration sample from their mean (N); a wider spread
        means the reading was not steady (something touched the gripper) and calibration starts over
    :param touch_force: Contact force over the baseline (N) that counts as first contact: the gripper stops
        creeping in and waits for the grip threshold. Not given by the paper
    :param grip_force: Contact force over the baseline (N) at which the gripper closes; paper Sec. IV: 3 N
    :param force_limit: Wrist force magnitude (N, raw reading) that stops the arm (latched SAFETY_STOP)
    :param grasp_tolerance: Largest distance (m) between the gripper and the cup's tracking point at which the
        gripper may close, so that it never closes on the operator's hand
    :param close_time: Time (s) to wait for the fingers to close when the gripper does not report its state
    :param open_time: Time (s) to wait for the fingers to open when the gripper does not report its state
    :param stiffness: K of the admittance law (N/m); 0 (default) leaves the set-point wherever the force is
        zero, so Fz goes to zero; K > 0 pulls it back toward the grip position and leaves F = K * offset
    :param damping: B of the admittance law (N s/m): the set-point moves at (Fz - K * offset) / B
    :param impedance_max_speed: Largest set-point speed under admittance (m/s)
    :param release_band: |Fz| (N, over the baseline) that counts as zero for the let-go test
    :param release_time: How long |Fz| must stay in the band to mean the operator has let go (s); paper: 2 s
    :param carry_speed: Speed of the transfer to the target (m/s); paper Sec. IV: 2 cm/s
    :param place_tolerance: Distance to the target (m) at which the cup counts as placed
    :param place_height: The carry first goes to this height above the target (m), then straight down onto it,
        so that a touch-down (``place_force``) happens above the target and not on the way; 0 for a straight line
    :param place_force: During the carry, a change of the contact force by this much (N) from its value when the
        carry began (the cup's weight) means the cup has touched down on the surface: the gripper opens there.
        ``None`` (default) opens at the target only
    """

    baseline_ticks: int = 10
    force_baseline: tuple[float, float, float] | None = None
    baseline_spread: float = 0.5
    touch_force: float = 0.5
    grip_force: float = 3.0
    force_limit: float = 30.0
    grasp_tolerance: float = 0.015
    close_time: float = 0.5
    open_time: float = 0.5
    stiffness: float = 0.0
    damping: float = 200.0
    impedance_max_speed: float = 0.05
    release_band: float = 0.5
    release_time: float = 2.0
    carry_speed: float = 0.02
    place_tolerance: float = 0.002
    place_height: float = 0.0
    place_force: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.baseline_ticks, bool) or not isinstance(self.baseline_ticks, int) or self.baseline_ticks < 1:
            raise ValueError(f"baseline_ticks must be an integer >= 1, got {self.baseline_ticks!r}")
        if self.force_baseline is not None:
            fb = tuple(self.force_baseline)
            if len(fb) != 3 or not all(_finite(v) for v in fb):
                raise ValueError(f"force_baseline must be a finite 3-vector in newtons or None to measure it, got {fb}")
        positive = (
            *("baseline_spread", "touch_force", "grip_force", "force_limit", "grasp_tolerance", "damping"),
            *("impedance_max_speed", "release_band", "carry_speed", "place_tolerance"),
        )
        for name in positive:
            value = getattr(self, name)
            if not (_finite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("close_time", "open_time", "stiffness", "release_time", "place_height"):
            value = getattr(self, name)
            if not (_finite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.place_force is not None and not (_finite(self.place_force) and self.place_force > 0):
            raise ValueError(f"place_force must be a finite force > 0 in newtons, or None, got {self.place_force!r}")
        if self.touch_force >= self.grip_force:
            raise ValueError(f"touch_force ({self.touch_force} N) must be below grip_force ({self.grip_force} N)")
        if self.grip_force >= self.force_limit:
            raise ValueError(f"grip_force ({self.grip_force} N) must be below force_limit ({self.force_limit} N)")


@dataclass(frozen=True)
class Transition:
    """One phase change: when, from, to, why."""

    t: float
    src: Phase
    dst: Phase
    reason: str


@dataclass(frozen=True)
class HandoverOutput:
    """
    One tick of the handover.

    :param t: Time of the tick (s)
    :param phase: Phase after this tick
    :param delta: Displacement of the gripper set-point (m), world frame
    :param setpoint: Absolute set-point: gripper_pos + delta (m)
    :param gripper: Gripper command
    :param reason: Why the phase changed on this tick; otherwise why the arm holds (e.g. ``"object not
        found"``), or ``""``
    :param transitioned: Whether the phase changed on this tick
    :param contact_force: Wrist force minus the unloaded baseline (N), ``None`` while calibrating
    :param fz: Component of ``contact_force`` along the approach axis (N), the paper's Fz
    :param servo: The servo's output on ticks where it ran, else ``None``
    """

    t: float
    phase: Phase
    delta: np.ndarray
    setpoint: np.ndarray
    gripper: GripperCommand
    reason: str
    transitioned: bool
    contact_force: np.ndarray | None
    fz: float | None
    servo: ServoOutput | None = None


_PRE_GRIP = (Phase.TRACK, Phase.APPROACH, Phase.SEEK_CONTACT, Phase.CONTACT)


class HandoverController:
    """
    The human-to-robot cup handover of Sec. IV as a state machine over per-tick measurements.

    Paper: Sec. IV, Fig. 9 (servo, then first contact in Area1) and Fig. 10 (3 N grip, Fz-zeroing impedance
    control, 2 s of zero force, transfer at 2 cm/s).

    Phases (see :class:`Phase`)::

        CALIBRATE -> TRACK <-> APPROACH <-> SEEK_CONTACT <-> CONTACT -> GRIP -> IMPEDANCE -> CARRY -> PLACE -> DONE
        any phase -> SAFETY_STOP (latched until reset())

    - CALIBRATE: hold still for ``baseline_ticks`` ticks and average the wrist force: the unloaded baseline.
    - TRACK / APPROACH / SEEK_CONTACT follow the :class:`SteppedServo` (X and Z first, then Y, paused while the
      cup moves); SEEK_CONTACT is the approach with |e_y| in Area1. A missing estimate holds still.
    - CONTACT: the contact force (reading - baseline) exceeded ``touch_force``: the arm holds. Once it exceeds
      ``grip_force`` (3 N) and the gripper is within ``grasp_tolerance`` of the cup, GRIP closes the gripper.
    - IMPEDANCE: admittance along the approach axis, v = (Fz - K * offset) / B, zeroes Fz while the operator
      still holds the cup; |Fz| <= ``release_band`` for ``release_time`` (2 s) means the operator let go.
    - CARRY moves the cup in a straight line to ``target`` at ``carry_speed`` (2 cm/s); PLACE opens the gripper.
    - SAFETY_STOP: a raw wrist force above ``force_limit`` (or a non-finite reading) stops the arm; it holds and
      keeps its last gripper command until :meth:`reset`.

    :param target: Where the cup is carried (m), world frame
    :param config: Handover settings; ``None`` for the defaults
    :param servo: Servo settings; ``None`` for the defaults (its ``approach_axis`` is the axis of Fz)
    """

    def __init__(
        self,
        target: Sequence[float] | np.ndarray,
        config: HandoverConfig | None = None,
        servo: ServoConfig | None = None,
    ) -> None:
        self.config = config if config is not None else HandoverConfig()
        self.servo = SteppedServo(servo)
        self.target = _vec3(target, "target")
        self.reset()

    def reset(self, target: Sequence[float] | np.ndarray | None = None) -> None:
        """
        Start a new handover (also the only way out of SAFETY_STOP).

        :param target: A new carry target (m); ``None`` keeps the current one
        """
        if target is not None:
            self.target = _vec3(target, "target")
        self.servo.reset()
        self.log: list[Transition] = []
        self._samples: list[np.ndarray] = []
        if self.config.force_baseline is not None:
            self._baseline: np.ndarray | None = np.asarray(self.config.force_baseline, dtype=float)
            self.phase = Phase.TRACK
        else:
            self._baseline = None
            self.phase = Phase.CALIBRATE
        self.safety_reason: str | None = None
        self._gripper = GripperCommand.OPEN
        self._since = 0.0  # time the current phase (or sub-condition) began
        self._band_since: float | None = None
        self._grip_pos: np.ndarray | None = None
        self._carry_load: np.ndarray | None = None  # contact force when the carry began (the cup's weight)
        self._descending = self.config.place_height == 0.0  # the carry's last leg, straight down onto the target
        self._last_t: float | None = None

    @property
    def baseline(self) -> np.ndarray | None:
        """The unloaded wrist force (N), once measured or configured."""
        return None if self._baseline is None else self._baseline.copy()

    def step(
        self,
        t: float,
        object_pos: Sequence[float] | np.ndarray | None,
        gripper_pos: Sequence[float] | np.ndarray,
        force: Sequence[float] | np.ndarray | float,
        gripper_closed: bool | None = None,
        flags: Sequence[int] | np.ndarray | None = None,
    ) -> HandoverOutput:
        """
        One control tick.

        :param t: Time (s), non-decreasing
        :param object_pos: Estimated cup tracking point (m), or ``None`` / NaN when perception did not find it
        :param gripper_pos: Measured gripper position (m)
        :param force: Wrist force (N) the environment exerts on the end effector: a world-frame 3-vector, or a
            scalar Fz, the component along the servo's approach axis
        :param gripper_closed: Whether the fingers report closed; ``None`` when the gripper does not report
            (``close_time`` / ``open_time`` are then waited instead)
        :param flags: Agent mode: direction per axis in {-1, 0, +1} for the servo phases; ``None`` for automatic
        :return: The tick's :class:`HandoverOutput`
        """
        _check_time(t, self._last_t)
        gripper = _vec3(gripper_pos, "gripper_pos")
        raw = self._force_vector(force)
        if object_pos is not None and np.shape(object_pos) != (3,):
            raise ValueError(f"object_pos must be a 3-vector (x, y, z) in metres or None, got shape {np.shape(object_pos)}")
        self._last_t = t
        n_log = len(self.log)
        delta = np.zeros(3)
        note = ""
        servo_out: ServoOutput | None = None

        if self.phase is not Phase.SAFETY_STOP:
            if not np.all(np.isfinite(raw)):
                self._stop(t, f"wrist force reading not finite: {raw.tolist()}")
            elif float(np.linalg.norm(raw)) > self.config.force_limit:
                self._stop(t, f"wrist force {np.linalg.norm(raw):.1f} N above the {self.config.force_limit:g} N limit")

        contact = None if self._baseline is None or not np.all(np.isfinite(raw)) else raw - self._baseline
        ax = self.servo.config.approach_axis
        fz = None if contact is None else float(contact[ax])

        if self.phase is Phase.SAFETY_STOP:
            note = self.safety_reason or ""
        elif self.phase is Phase.CALIBRATE:
            note = self._calibrate(t, raw)
            contact = None if self._baseline is None else raw - self._baseline
            fz = None if contact is None else float(contact[ax])
        elif self.phase in _PRE_GRIP:
            assert contact is not None and fz is not None
            delta, note, servo_out = self._pre_grip(t, object_pos, gripper, contact, flags)
        elif self.phase is Phase.GRIP:
            if gripper_closed or (gripper_closed is None and t - self._since >= self.config.close_time - 1e-9):
                self._grip_pos = gripper.copy()
                self._band_since = None
                self._go(t, Phase.IMPEDANCE, "gripper closed on the cup: impedance control zeroes Fz")
        elif self.phase is Phase.IMPEDANCE:
            assert fz is not None
            delta = self._impedance(t, gripper, fz)
        elif self.phase is Phase.CARRY:
            via = self.target + np.array([0.0, 0.0, self.config.place_height])
            if not self._descending and float(np.linalg.norm(via - gripper)) <= self.config.place_tolerance:
                self._descending = True  # above the target: straight down from here
            goal = self.target if self._descending else via
            to_target = goal - gripper
            dist = float(np.linalg.norm(to_target))
            if self._carry_load is None and contact is not None:
                self._carry_load = contact.copy()
            touched = (
                self.config.place_force is not None
                and contact is not None
                and self._carry_load is not None
                and float(np.linalg.norm(contact - self._carry_load)) >= self.config.place_force
            )
            if touched:
                assert contact is not None and self._carry_load is not None
                self._gripper = GripperCommand.OPEN
                change = float(np.linalg.norm(contact - self._carry_load))
                self._go(t, Phase.PLACE, f"touch-down: contact force changed by {change:.1f} N: opening the gripper")
            elif self._descending and dist <= self.config.place_tolerance:
                delta = to_target  # the last, short correction onto the target
                self._gripper = GripperCommand.OPEN
                self._go(t, Phase.PLACE, f"at the target ({dist * 1000:.1f} mm): opening the gripper")
            else:
                # straight line at carry_speed, the last step ends on the target
                delta = to_target * min(1.0, self.config.carry_speed * self.servo.config.dt / dist)
        elif self.phase is Phase.PLACE:
            opened = gripper_closed is False
            if opened or (gripper_closed is None and t - self._since >= self.config.open_time - 1e-9):
                self._go(t, Phase.DONE, "gripper open: cup placed")

        transitioned = len(self.log) > n_log
        reason = self.log[-1].reason if transitioned else note
        return HandoverOutput(
            t=t,
            phase=self.phase,
            delta=delta,
            setpoint=gripper + delta,
            gripper=self._gripper,
            reason=reason,
            transitioned=transitioned,
            contact_force=contact,
            fz=fz,
            servo=servo_out,
        )

    # phases

    def _calibrate(self, t: float, raw: np.ndarray) -> str:
        cfg = self.config
        self._samples.append(raw.copy())
        if len(self._samples) < cfg.baseline_ticks:
            return "measuring the unloaded wrist force"
        samples = np.stack(self._samples)
        mean = samples.mean(axis=0)
        spread = float(np.max(np.linalg.norm(samples - mean, axis=1)))
        self._samples = []
        if spread > cfg.baseline_spread:
            return f"wrist force not steady during calibration (spread {spread:.2f} N): measuring again"
        self._baseline = mean
        self._go(t, Phase.TRACK, f"unloaded wrist force {np.linalg.norm(mean):.2f} N measured over {cfg.baseline_ticks} ticks")
        return ""

    def _pre_grip(
        self,
        t: float,
        object_pos: Sequence[float] | np.ndarray | None,
        gripper: np.ndarray,
        contact: np.ndarray,
        flags: Sequence[int] | np.ndarray | None,
    ) -> tuple[np.ndarray, str, ServoOutput | None]:
        cfg = self.config
        scfg = self.servo.config
        force = float(np.linalg.norm(contact))
        obj = None if object_pos is None else np.asarray(object_pos, dtype=float)
        found = obj is not None and obj.shape == (3,) and bool(np.all(np.isfinite(obj)))
        in_zone = found and obj is not None and float(np.linalg.norm(obj - gripper)) <= cfg.grasp_tolerance

        if force >= cfg.touch_force:
            self.servo.hold()
        if force >= cfg.grip_force:
            if in_zone:
                self._gripper = GripperCommand.CLOSE
                self._go(t, Phase.GRIP, f"contact force {force:.2f} N over the baseline >= {cfg.grip_force:g} N at the cup")
                return np.zeros(3), "", None
            where = "object not found" if not found else "gripper outside the grasp zone"
            return np.zeros(3), f"contact force {force:.2f} N but {where}: not closing, holding", None

        if self.phase is Phase.CONTACT:
            if force < 0.5 * cfg.touch_force:  # hysteresis against a force hovering at touch_force
                self._go(t, Phase.SEEK_CONTACT, f"contact force fell to {force:.2f} N: seeking contact again")
            return np.zeros(3), "in contact: holding for the grip threshold", None
        if force >= cfg.touch_force:
            if self.phase is Phase.SEEK_CONTACT:
                self._go(t, Phase.CONTACT, f"first contact: force {force:.2f} N over the baseline and rising")
                return np.zeros(3), "", None
            return np.zeros(3), f"contact force {force:.2f} N away from the cup: holding", None

        out = self.servo.step(t, obj if found else None, gripper, flags)
        if out.status is ServoStatus.NOT_FOUND:
            return out.delta, "object not found: holding", out
        e_app = abs(float(out.error[scfg.approach_axis]))
        if out.status is ServoStatus.APPROACHING:
            wanted = Phase.SEEK_CONTACT if e_app < scfg.area_bounds[0] else Phase.APPROACH
        else:
            wanted = Phase.TRACK
        if wanted is not self.phase:
            lateral = " and ".join(AXIS_NAMES[i] for i in scfg.lateral_axes)
            reasons = {
                Phase.TRACK: (
                    "object moved: approach paused"
                    if out.object_moved
                    else f"{lateral} not within {scfg.align_tolerance * 1000:g} mm: approach paused"
                    if out.status is ServoStatus.ALIGNING
                    else "waiting for the object to stay still"
                ),
                Phase.APPROACH: f"aligned and the object still for {scfg.still_time:g} s: approaching",
                Phase.SEEK_CONTACT: f"approach error {e_app * 1000:.1f} mm in Area1: seeking first contact",
            }
            self._go(t, wanted, reasons[wanted])
        note = "" if out.status is ServoStatus.APPROACHING else out.status.value
        return out.delta, note, out

    def _impedance(self, t: float, gripper: np.ndarray, fz: float) -> np.ndarray:
        cfg = self.config
        ax = self.servo.config.approach_axis
        if abs(fz) <= cfg.release_band:
            if self._band_since is None:
                self._band_since = t
            if t - self._band_since >= cfg.release_time - 1e-9:
                self._go(t, Phase.CARRY, f"|Fz| <= {cfg.release_band:g} N for {cfg.release_time:g} s: the operator let go")
                return np.zeros(3)
        else:
            self._band_since = None
        assert self._grip_pos is not None
        offset = float(gripper[ax] - self._grip_pos[ax])
        # admittance: yield along the force until it is zero; the set-point speed is proportional to the force error
        speed = (fz - cfg.stiffness * offset) / cfg.damping
        speed = max(-cfg.impedance_max_speed, min(cfg.impedance_max_speed, speed))
        delta = np.zeros(3)
        delta[ax] = speed * self.servo.config.dt
        return delta

    # helpers

    def _go(self, t: float, dst: Phase, reason: str) -> None:
        self.log.append(Transition(t, self.phase, dst, reason))
        self.phase = dst
        self._since = t

    def _stop(self, t: float, reason: str) -> None:
        self.safety_reason = reason
        self._go(t, Phase.SAFETY_STOP, reason)

    def _force_vector(self, force: Sequence[float] | np.ndarray | float) -> np.ndarray:
        arr = np.asarray(force, dtype=float)
        if arr.shape == ():
            vec = np.zeros(3)
            vec[self.servo.config.approach_axis] = float(arr)  # a scalar is Fz, along the approach axis
            return vec
        if arr.shape != (3,):
            raise ValueError(f"force must be a 3-vector (N) or a scalar Fz, got shape {arr.shape}")
        return arr


@dataclass
class TransitionLog:
    """Columns of a transition log, ready for plotting (Fig. 9-10)."""

    t: list[float] = field(default_factory=list)
    src: list[str] = field(default_factory=list)
    dst: list[str] = field(default_factory=list)
    reason: list[str] = field(default_factory=list)

    @classmethod
    def from_transitions(cls, transitions: Sequence[Transition]) -> TransitionLog:
        """:param transitions: ``HandoverController.log``"""
        log = cls()
        for tr in transitions:
            log.t.append(tr.t)
            log.src.append(tr.src.value)
            log.dst.append(tr.dst.value)
            log.reason.append(tr.reason)
        return log
