"""The force-triggered handover state machine of the cup handover, driving the stepped servo.

Paper: Sec. IV, Fig. 9-10 (first contact, grip once the wrist force exceeds 3 N, impedance control that zeroes
Fz, 2 s of zero force means the operator has let go, transfer to the target at 2 cm/s); the servo phases run
the stepped servo of :mod:`robot_envs.control.servo` (Sec. III-A, Eq. 6-8, Table I).

Plain Python and numpy, independent of any simulator: the caller feeds one tick of measurements (time, object
estimate, gripper position, wrist force, gripper state) and gets back a displacement of the gripper set-point
and a gripper command.

Units: SI throughout, metres, seconds, newtons. Positions and forces are 3-vectors in the world frame, axis
order (x, y, z).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from robot_envs.control.servo import AXIS_NAMES, ServoConfig, ServoOutput, ServoStatus, SteppedServo
from robot_envs.validation import (
    as_vec3,
    check_int,
    check_non_negative,
    check_positive,
    check_time,
    is_finite_number,
)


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
        check_int("baseline_ticks", self.baseline_ticks, minimum=1)
        if self.force_baseline is not None:
            fb = tuple(self.force_baseline)
            if len(fb) != 3 or not all(is_finite_number(v) for v in fb):
                raise ValueError(f"force_baseline must be a finite 3-vector in newtons or None to measure it, got {fb}")
        positive = (
            *("baseline_spread", "touch_force", "grip_force", "force_limit", "grasp_tolerance", "damping"),
            *("impedance_max_speed", "release_band", "carry_speed", "place_tolerance"),
        )
        for name in positive:
            check_positive(name, getattr(self, name))
        for name in ("close_time", "open_time", "stiffness", "release_time", "place_height"):
            check_non_negative(name, getattr(self, name))
        if self.place_force is not None:
            check_positive("place_force", self.place_force, "force in newtons (or None)")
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
        self.target = as_vec3(target, "target")
        self.reset()

    def reset(self, target: Sequence[float] | np.ndarray | None = None) -> None:
        """
        Start a new handover (also the only way out of SAFETY_STOP).

        :param target: A new carry target (m); ``None`` keeps the current one
        """
        if target is not None:
            self.target = as_vec3(target, "target")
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
        check_time(t, self._last_t)
        gripper = as_vec3(gripper_pos, "gripper_pos")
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
