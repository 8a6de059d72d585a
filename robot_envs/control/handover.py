"""The force-triggered handover state machine of the cup handover, driving the stepped servo.

Paper: Sec. IV, Fig. 9-10 (first contact, grip once the wrist force exceeds 3 N, impedance control that zeroes
Fz, 2 s of zero force means the operator has let go, transfer to the target at 2 cm/s); the servo phases run
the stepped servo of :mod:`robot_envs.control.servo` (Sec. III-A, Eq. 6-8, Table I).

The paper's let-go rule alone cannot tell an operator who let go from one who keeps holding: the impedance
control drives Fz to zero in both cases. With ``let_go.load_force`` and ``probe_distance`` set, the let-go also needs
evidence a holding hand cannot give: the cup's weight on the wrist along gravity, then a small lift that meets no
resistance. A carry that meets resistance against its motion before the touch-down yields back to impedance, and
an operator who pulls the cup back gets it (HAND_BACK).

Plain Python and numpy, independent of any simulator: the caller feeds one tick of measurements (time, object
estimate, gripper position, wrist force, gripper state) and gets back a displacement of the gripper set-point
and a gripper command.

Units: SI throughout, metres, seconds, newtons. Positions and forces are 3-vectors in the world frame, axis
order (x, y, z).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import numpy as np

from robot_envs.control.servo import AXIS_NAMES, ServoConfig, ServoOutput, ServoStatus, SteppedServo
from robot_envs.validation import (
    as_vec3,
    check_field_types,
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
    HAND_BACK = "hand_back"  # the cup left the grip (pulled back, or slipped out): open, back off, track it again


#: World axis that points up (against gravity): forces and positions are world-frame (x, y, z), z up
UP_AXIS = 2


class GripperCommand(str, Enum):
    OPEN = "open"
    CLOSE = "close"


@dataclass(frozen=True)
class ForceConfig:
    """
    The wrist force of the handover (Sec. IV): the unloaded baseline (CALIBRATE), the contact and grip thresholds
    over it (the phases before the grip) and the safety limit (every phase). Forces are the force the environment
    exerts on the end effector, in the world frame (N).

    :param baseline_ticks: Ticks averaged, holding still with no contact, to measure the unloaded wrist force
        (the Panda's sensor reads about 5 N with nothing touching it, the UR5e's about 1.5 N)
    :param force_baseline: A known unloaded force vector (N) instead of measuring it; ``None`` to measure
    :param baseline_spread: Largest deviation of one calibration sample from their mean (N); a wider spread
        means the reading was not steady (something touched the gripper) and calibration starts over
    :param touch_force: Contact force over the baseline (N) that counts as first contact: the gripper stops
        creeping in and waits for the grip threshold. Not given by the paper
    :param grip_force: Contact force over the baseline (N) at which the gripper closes; paper Sec. IV: 3 N
    :param force_limit: Wrist force magnitude (N, raw reading) that stops the arm (latched SAFETY_STOP)
    """

    baseline_ticks: int = 10
    force_baseline: tuple[float, float, float] | None = None
    baseline_spread: float = 0.5
    touch_force: float = 0.5
    grip_force: float = 3.0
    force_limit: float = 30.0

    def __post_init__(self) -> None:
        check_field_types(self)
        check_int("baseline_ticks", self.baseline_ticks, minimum=1)
        if self.force_baseline is not None:
            fb = tuple(self.force_baseline)
            if len(fb) != 3 or not all(is_finite_number(v) for v in fb):
                raise ValueError(f"force_baseline must be a finite 3-vector in newtons or None to measure it, got {fb}")
        for name in ("baseline_spread", "touch_force", "grip_force", "force_limit"):
            check_positive(name, getattr(self, name))
        if self.touch_force >= self.grip_force:
            raise ValueError(f"touch_force ({self.touch_force} N) must be below grip_force ({self.grip_force} N)")
        if self.grip_force >= self.force_limit:
            raise ValueError(f"grip_force ({self.grip_force} N) must be below force_limit ({self.force_limit} N)")


@dataclass(frozen=True)
class GraspConfig:
    """
    Where and how the gripper takes the cup (CONTACT, GRIP) and lets it go (PLACE, HAND_BACK).

    :param grasp_tolerance: Largest distance (m) between the gripper and the cup's tracking point at which the
        gripper may close, so that it never closes on the operator's hand
    :param grasp_slack: An estimate up to this much further along the approach than ``grasp_tolerance`` (m) still
        counts as in the grasp zone: a force along the approach means the cup is at the palm, and an estimate ahead
        of it is one the camera could not update while the operator pushed the cup into the hidden fingers. 0
        (default): a sphere of ``grasp_tolerance``
    :param press_after: In CONTACT, once the force has stayed below the grip threshold this long (s), the gripper
        presses on along the approach (an operator who holds the cup still and does not push it in); in SEEK_CONTACT
        (the stepped servo's), once the gripper has been in the grasp zone this long without a touch, it creeps on
        toward the cup (the operator's push ended short of the palm)
    :param press_speed: Speed of that press and creep (m/s)
    :param press_distance: How far each presses at most (m); 0 (default): neither, the arm holds for the operator's
        push as in the paper
    :param close_time: Time (s) to wait for the fingers to close when the gripper does not report its state
    :param open_time: Time (s) to wait for the fingers to open when the gripper does not report its state
    """

    grasp_tolerance: float = 0.015
    grasp_slack: float = 0.0
    press_after: float = 1.0
    press_speed: float = 0.005
    press_distance: float = 0.0
    close_time: float = 0.5
    open_time: float = 0.5

    def __post_init__(self) -> None:
        check_field_types(self)
        check_positive("grasp_tolerance", self.grasp_tolerance)
        check_positive("press_speed", self.press_speed)
        for name in ("grasp_slack", "press_after", "press_distance", "close_time", "open_time"):
            check_non_negative(name, getattr(self, name))


@dataclass(frozen=True)
class LetGoConfig:
    """
    IMPEDANCE: the admittance that zeroes Fz while the operator holds the cup, and the test that they let go.

    :param stiffness: K of the admittance law (N/m); 0 (default) leaves the set-point wherever the force is
        zero, so Fz goes to zero; K > 0 pulls it back toward the grip position and leaves F = K * offset
    :param damping: B of the admittance law (N s/m): the set-point moves at (Fz - K * offset) / B
    :param impedance_max_speed: Largest set-point speed under admittance (m/s)
    :param release_band: |Fz| (N, over the baseline) that counts as zero for the let-go test (and for HAND_BACK's
        ``free_time``)
    :param release_time: How long |Fz| must stay in the band to mean the operator has let go (s); paper: 2 s.
        With ``load_force`` / ``probe_distance`` set this is one input of the let-go test, not the whole of it
    :param load_force: Least downward contact force along gravity (N, over the baseline) that means the gripper
        carries the cup's weight, i.e. nothing else holds it up; it must last ``load_time`` before the let-go is
        probed. A holding hand carries (most of) the weight itself. ``None`` (default): the paper's rule alone.
        The scene's 0.15 kg cup weighs 1.5 N
    :param load_time: How long the weight must stay on the wrist (s)
    :param probe_distance: Once Fz is quiet and the weight is on the wrist, the gripper lifts the cup by this much
        (m, straight up) at ``probe_speed``; a holding hand resists the lift, a released cup follows it. 0
        (default): no probe
    :param probe_speed: Speed of that lift (m/s)
    :param probe_force: A change of the contact force by this much (N) during the lift means a hand still holds the
        cup: the lift is undone and the let-go test starts over
    """

    stiffness: float = 0.0
    damping: float = 200.0
    impedance_max_speed: float = 0.05
    release_band: float = 0.5
    release_time: float = 2.0
    load_force: float | None = None
    load_time: float = 0.5
    probe_distance: float = 0.0
    probe_speed: float = 0.01
    probe_force: float = 1.0

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("damping", "impedance_max_speed", "release_band", "probe_speed", "probe_force"):
            check_positive(name, getattr(self, name))
        for name in ("stiffness", "release_time", "load_time", "probe_distance"):
            check_non_negative(name, getattr(self, name))
        if self.load_force is not None:
            check_positive("load_force", self.load_force, "force in newtons (or None)")


@dataclass(frozen=True)
class HandBackConfig:
    """
    When the cup goes back to the operator (a pull or a lost grip under impedance) and how (HAND_BACK: open, yield,
    back off).

    :param pull_force: Under impedance, a force of at least this much (N) pulling the gripper along the approach
        (away from the robot, +Fz: the gripper approaches along the approach axis' positive direction) for
        ``pull_time`` means the operator takes the cup back: the gripper opens (HAND_BACK); ``None`` disables it
    :param pull_time: How long the pull must last (s)
    :param lost_grip_time: Under impedance, the gripper reporting its fingers closed on nothing
        (``gripper_empty`` of :meth:`HandoverController.step`) this long (s) means the cup has left the grip
        without a pull the wrist felt (it slipped out of the fingertips while the operator moved it): the gripper
        opens, backs off and tracks the cup again (HAND_BACK); ``None`` disables it
    :param yield_damping: In HAND_BACK, while the fingers open (``open_time``), the set-point follows the pull at
        Fz / this (N s/m), so that the force does not build up against the operator
    :param yield_max_speed: Largest set-point speed of that yield (m/s), and of the velocity mode's yield while the
        fingers close (:attr:`VelocityConfig.grip_yield_damping`)
    :param yield_lead: How far that yield's set-point may run ahead of the measured gripper along the approach (m,
        counted from where HAND_BACK began): the arm lags its set-point, and a set-point ahead of it drives the palm
        after the cup and the opening fingers into it. 0 (default): the set-point follows the gripper as the
        operator's pull moves it, and ``yield_damping`` only caps that follow
    :param free_time: In HAND_BACK, once Fz has stayed within the let-go's ``release_band`` this long (s), the
        fingers have let go of the cup: the retreat starts then, without waiting out ``open_time``, and the yield's
        lead is taken back. ``None``: wait for the fingers (``open_time`` or the gripper's report)
    :param retreat_distance: In HAND_BACK, once the fingers are open, the gripper backs off by this much against
        the approach (m) before it tracks the cup again
    :param retreat_speed: Speed of that retreat (m/s)
    """

    pull_force: float | None = 3.0
    pull_time: float = 0.1
    lost_grip_time: float | None = 0.25
    yield_damping: float = 50.0
    yield_max_speed: float = 0.1
    yield_lead: float = 0.0
    free_time: float | None = 0.1
    retreat_distance: float = 0.05
    retreat_speed: float = 0.05

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("yield_damping", "yield_max_speed", "retreat_speed"):
            check_positive(name, getattr(self, name))
        for name in ("pull_time", "yield_lead", "retreat_distance"):
            check_non_negative(name, getattr(self, name))
        if self.pull_force is not None:
            check_positive("pull_force", self.pull_force, "force in newtons (or None)")
        for name in ("free_time", "lost_grip_time"):
            if getattr(self, name) is not None:
                check_non_negative(name, getattr(self, name), "time in seconds (or None)")


@dataclass(frozen=True)
class CarryConfig:
    """
    CARRY and its touch-down: the transfer to the target once the operator has let go (Sec. IV: 2 cm/s).

    :param carry_speed: Speed of the transfer to the target (m/s); paper Sec. IV: 2 cm/s
    :param place_tolerance: Distance to the target (m) at which the cup counts as placed
    :param place_height: The carry first goes to this height above the target (m), then straight down onto it,
        so that a touch-down (``place_force``) happens above the target and not on the way; 0 for a straight line
    :param place_force: Where the touch-down is expected (``touch_zone``: on the last leg straight down onto the
        target, the whole carry when ``place_height`` is 0, or near the target), a change of the contact force by
        this much (N) from its value when the carry began (the cup's weight) means the cup has touched down on the
        surface: the gripper opens there. ``None`` (default) opens at the target only
    :param touch_zone: The touch-down is expected on the last leg, or once the gripper is within
        ``place_height + touch_zone`` of the target (m): a cup gripped lower than estimated meets the table
        before the last leg
    :param carry_resist: Before the touch-down is expected, a contact force change of this much (N) against the
        carry's motion means something holds the cup back (an operator who has not let go): the carry stops and
        the controller goes back to impedance, without opening; ``None`` disables it
    """

    carry_speed: float = 0.02
    place_tolerance: float = 0.002
    place_height: float = 0.0
    place_force: float | None = None
    touch_zone: float = 0.03
    carry_resist: float | None = 2.0

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("carry_speed", "place_tolerance"):
            check_positive(name, getattr(self, name))
        for name in ("place_height", "touch_zone"):
            check_non_negative(name, getattr(self, name))
        for name in ("place_force", "carry_resist"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name), "force in newtons (or None)")


@dataclass(frozen=True)
class VelocityConfig:
    """
    The velocity mode's own limits (an agent sets the set-point's velocity, :class:`VelocityMode`): speed and
    separation monitoring, contacts away from the cup, the set-point's lead, the approach funnel, the wrist's yield
    while the fingers close. The other modes never read them.

    :param separation_gain: Speed and separation monitoring: the set-point moves at most at this gain times the
        perceived distance to the cup's tracking point (1/s: m/s per m), never slower than ``separation_floor``, so
        that a move that would meet the cup fast is slowed on the way in whatever the agent asks. The distance is
        the smaller of the gripper's and the set-point's (the arm lags its set-point by about 0.3 s of motion: a
        fast set-point is already closer than the gripper). ``None``: no limit
    :param separation_floor: The least speed limit of that monitoring (m/s), also the limit while the cup is not
        perceived at all
    :param contact_speed: While something other than the cup in the grasp zone touches the gripper (a contact force
        of at least ``touch_force`` outside the grasp zone), the agent keeps moving the set-point, at most this fast
        (m/s) and never further into the contact (the part of its move along the force into the obstacle is taken
        out, and so is a lead of the set-point over the gripper into it), to slide off or back away; the other
        modes hold. A contact inside the grasp zone starts CONTACT (the state machine presses on to the grip) in
        any phase before it
    :param setpoint_lead: The set-point never runs further than this from the measured gripper (m). The arm trails
        its set-point by a few cm (the sag under gravity, about 0.3 s of motion); an agent that keeps commanding
        into the edge of the workspace or an obstacle would otherwise integrate the set-point away without bound
    :param funnel_slope: The gripper comes near the cup only from the approach side. While the perceived tracking
        point is a lateral distance l off the gripper's approach line, the set-point advances along the approach no
        closer to it than ``(l - funnel_width) / funnel_slope`` (m): a funnel whose mouth widens by ``funnel_slope``
        m sideways per m back from the grasp point. Outside it the agent still moves sideways and back at will; a
        set-point already ahead of that bound is taken back to the gripper's level. A straight run at a cup offset
        sideways would otherwise sweep the open fingers into its side or into the operator's palm (which is not
        perceived). ``None``: no funnel
    :param funnel_width: The funnel's half-width at the grasp point (m)
    :param grip_yield_damping: While the fingers close (GRIP), the set-point follows the contact force at force /
        this (N s/m, at most the hand-back's ``yield_max_speed``), so that the wrist centres on a cup the fingers
        meet off-centre instead of pushing it against the operator's hand (a fast arrival closes with the cup up to
        ``grasp_tolerance`` off the fingers' midline, and the closing finger then meets a held cup: 34 N on the
        wrist within 0.25 s). ``None``: hold, as the other modes do
    """

    separation_gain: float | None = 0.5
    separation_floor: float = 0.01
    contact_speed: float = 0.01
    setpoint_lead: float = 0.1
    funnel_slope: float | None = 0.5
    funnel_width: float = 0.01
    grip_yield_damping: float | None = 50.0

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("separation_floor", "contact_speed"):
            check_positive(name, getattr(self, name), "speed in m/s")
        check_positive("setpoint_lead", self.setpoint_lead, "distance in metres")
        if self.separation_gain is not None:
            check_positive("separation_gain", self.separation_gain, "gain in 1/s (or None)")
        if self.funnel_slope is not None:
            check_positive("funnel_slope", self.funnel_slope, "sideways m per m of approach (or None)")
        check_positive("funnel_width", self.funnel_width, "distance in metres")
        if self.grip_yield_damping is not None:
            check_positive("grip_yield_damping", self.grip_yield_damping, "damping in N s/m (or None)")


@dataclass(frozen=True)
class HandoverConfig:
    """
    Settings of the handover state machine (Sec. IV), one sub-config per concern, grouped by the phase handlers
    that read them. SI units. A mapping (YAML, a gym env's ``config``) nests them the same way:
    ``{"episode": {"handover": {"force": {"grip_force": 3.0}}}}``.

    :param force: The wrist force: the unloaded baseline, the contact and grip thresholds (3 N), the safety limit
    :param grasp: The grasp zone, CONTACT's press, the fingers' close and open times
    :param let_go: IMPEDANCE: the admittance law and the let-go test (2 s of quiet Fz, the cup's weight, the probe)
    :param hand_back: The pull and the lost grip that give the cup back, and HAND_BACK's yield and retreat
    :param carry: CARRY: the transfer to the target (2 cm/s) and the touch-down
    :param velocity: The velocity mode's limits (:class:`VelocityMode`); the servo mode does not read them
    """

    force: ForceConfig = field(default_factory=ForceConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    let_go: LetGoConfig = field(default_factory=LetGoConfig)
    hand_back: HandBackConfig = field(default_factory=HandBackConfig)
    carry: CarryConfig = field(default_factory=CarryConfig)
    velocity: VelocityConfig = field(default_factory=VelocityConfig)

    def __post_init__(self) -> None:
        check_field_types(self)  # a mapping where a sub-config belongs fails here, naming the field


# the set-point's move before the grip: one strategy per mode, chosen by what the caller gives each tick


def _capped(displacement: np.ndarray, largest: float) -> np.ndarray:
    """``displacement`` scaled down (direction kept) so that its length is at most ``largest``."""
    length = float(np.linalg.norm(displacement))
    return displacement if length <= largest else displacement * (largest / length)


@dataclass(frozen=True)
class PreGripTick:
    """
    What a mode reads to move the set-point on one tick before the grip (TRACK, APPROACH, SEEK_CONTACT, CONTACT).
    World frame, SI units.

    :param servo: The stepped servo's output on this tick (its step in the servo's axes)
    :param frame: The servo's axes in the world (columns)
    :param gripper: The measured gripper position (m)
    :param obj: The perceived tracking point (m); ``None`` when perception did not find it
    :param contact: The wrist force minus the unloaded baseline (N)
    :param displacement: The agent's set-point displacement for this tick (m, servo axes); velocity mode only
    :param setpoint: The arm's current position set-point (m); ``None`` when the caller does not give it
    """

    servo: ServoOutput
    frame: np.ndarray
    gripper: np.ndarray
    obj: np.ndarray | None
    contact: np.ndarray
    displacement: np.ndarray | None = None
    setpoint: np.ndarray | None = None


class SetpointMode(Protocol):
    """How the set-point moves before the grip, and while the fingers close: what the controller delegates to."""

    #: Whether a touch away from the cup holds the arm, so that only SEEK_CONTACT's creep in Area1 meets the cup. A
    #: mode that keeps moving at a touch meets the cup in any phase before the grip, and goes back to TRACK from
    #: CONTACT when the touch is no longer at the cup
    holds_at_touch: bool

    def move(self, tick: PreGripTick) -> tuple[np.ndarray, str]:
        """
        The set-point's displacement on a tick the contact and grip decisions leave to the mode.

        :param tick: The tick's measurements and the servo's output
        :return: The displacement (m, world) and a note (``""``: the servo's status says what happens)
        """
        ...

    def grip_move(self, contact: np.ndarray) -> tuple[np.ndarray, str] | None:
        """
        The set-point's displacement while the fingers close (GRIP).

        :param contact: The wrist force minus the unloaded baseline (N)
        :return: The displacement (m, world) and a note, or ``None``: the arm holds
        """
        ...


class ServoMode:
    """
    The stepped servo moves the set-point (Sec. III-A): its own directions (automatic, Eq. 7) or an agent's flags,
    and its step (Eq. 8, Table I). A touch away from the cup holds the arm; the fingers close with the arm held.
    """

    holds_at_touch = True

    def move(self, tick: PreGripTick) -> tuple[np.ndarray, str]:
        """:param tick: The tick's measurements and the servo's output"""
        return tick.frame @ tick.servo.delta, ""

    def grip_move(self, contact: np.ndarray) -> tuple[np.ndarray, str] | None:
        """:param contact: The wrist force minus the unloaded baseline (N)"""
        return None


class VelocityMode:
    """
    Velocity mode: an agent sets the set-point's displacement each tick (``displacement`` of
    :meth:`HandoverController.step`), within the robot's own limits (:class:`VelocityConfig`): speed and separation
    monitoring, a slow move off a touch away from the cup and never into it, the set-point's lead over the gripper,
    the approach funnel, and the wrist's yield while the fingers close. The servo still runs for the phase it
    reports; its step is not taken.

    :param config: The velocity mode's limits
    :param servo: The servo's settings (control period, approach and lateral axes)
    :param touch_force: The contact force over the baseline that counts as a touch (N, :attr:`ForceConfig.touch_force`)
    :param yield_max_speed: The largest speed of the yield while the fingers close (m/s,
        :attr:`HandBackConfig.yield_max_speed`)
    """

    holds_at_touch = False

    def __init__(self, config: VelocityConfig, servo: ServoConfig, touch_force: float, yield_max_speed: float) -> None:
        self.config = config
        self.servo = servo
        self.touch_force = touch_force
        self.yield_max_speed = yield_max_speed

    def move(self, tick: PreGripTick) -> tuple[np.ndarray, str]:
        """:param tick: The tick's measurements, with the agent's ``displacement``"""
        assert tick.displacement is not None
        cfg, dt, frame = self.config, self.servo.dt, tick.frame
        obj, gripper, contact, setpoint = tick.obj, tick.gripper, tick.contact, tick.setpoint
        force = float(np.linalg.norm(contact))
        if force >= self.touch_force:
            # not into the contact (the force the obstacle exerts points out of it), and slowly
            delta, into = frame @ tick.displacement, -contact / force
            delta = _capped(delta - max(float(delta @ into), 0.0) * into, cfg.contact_speed * dt)
            if setpoint is not None:
                # a set-point that lags ahead of the gripper into the obstacle keeps pressing: take that lead back
                delta = delta - max(float((setpoint - gripper) @ into), 0.0) * into
            return delta, f"contact force {force:.2f} N away from the cup: moving at most {cfg.contact_speed:g} m/s"
        error = None
        if obj is not None:
            # from the nearer of the gripper and its set-point: the arm lags the set-point, which is where it goes
            error = obj - gripper if setpoint is None else min(obj - gripper, obj - setpoint, key=np.linalg.norm)
        delta = _capped(frame @ tick.displacement, self.separation_limit(error) * dt)
        if setpoint is not None:
            # an arm that cannot follow (its workspace's edge, an obstacle) is not pulled ever harder
            delta = gripper + _capped(setpoint + delta - gripper, cfg.setpoint_lead) - setpoint
        if obj is not None:
            delta = self.funnelled(delta, obj - gripper, None if setpoint is None else setpoint - gripper, frame)
        return delta, ""

    def grip_move(self, contact: np.ndarray) -> tuple[np.ndarray, str] | None:
        """:param contact: The wrist force minus the unloaded baseline (N)"""
        if self.config.grip_yield_damping is None:
            return None
        # the wrist complies while the fingers close: they centre it on the cup rather than push the cup
        velocity = _capped(contact / self.config.grip_yield_damping, self.yield_max_speed)
        return velocity * self.servo.dt, f"fingers closing: the wrist yields to {np.linalg.norm(contact):.1f} N"

    def separation_limit(self, error: np.ndarray | None) -> float:
        """
        Speed and separation monitoring: the closer the perceived cup, the slower the set-point may move (m/s).

        :param error: The perceived tracking point minus the gripper (or the set-point) (m); ``None``: not perceived
        """
        cfg = self.config
        if cfg.separation_gain is None:
            return float("inf")
        if error is None:
            return cfg.separation_floor
        return max(cfg.separation_floor, cfg.separation_gain * float(np.linalg.norm(error)))

    def funnelled(self, delta: np.ndarray, error: np.ndarray, lead: np.ndarray | None, frame: np.ndarray) -> np.ndarray:
        """
        The approach funnel (``funnel_slope``): the set-point's advance along the approach is bounded by how far the
        gripper is off the approach line once this move's sideways part is made.

        :param delta: The set-point's displacement so far (m, world)
        :param error: The perceived tracking point minus the gripper (m, world)
        :param lead: The set-point minus the gripper (m, world); ``None`` when not known
        :param frame: The servo's axes in the world (columns)
        """
        cfg = self.config
        if cfg.funnel_slope is None:
            return delta
        ax, lat = self.servo.approach_axis, list(self.servo.lateral_axes)
        e, d = frame.T @ error, frame.T @ delta
        off = float(np.linalg.norm(e[lat] - d[lat]))
        keep = (off - cfg.funnel_width) / cfg.funnel_slope  # the approach distance the set-point must keep
        lead_app = 0.0 if lead is None else float(frame[:, ax] @ lead)
        bound = float(e[ax]) - lead_app - keep
        if d[ax] <= bound:
            return delta
        # never forced back behind the gripper: a set-point beyond the bound comes back to the gripper's level at most
        d[ax] = min(float(d[ax]), max(bound, -max(lead_app, 0.0)))
        return frame @ d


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


@dataclass
class _ContactState:
    """CONTACT's state."""

    pressed: float = 0.0  # how far CONTACT has pressed on (m)
    crept: float = 0.0  # how far SEEK_CONTACT has crept on past the tracking point without contact (m)


@dataclass
class _LetGoState:
    """IMPEDANCE's state: the let-go test (quiet Fz, the cup's weight, the probe), the pull and the lost grip."""

    band_since: float | None = None  # since when |Fz| is within release_band
    load_since: float | None = None  # since when the cup's weight is on the wrist
    pull_since: float | None = None  # since when the operator pulls along the approach
    empty_since: float | None = None  # since when the gripper reports its fingers closed on nothing
    probe_ref: np.ndarray | None = None  # contact force when the let-go probe began; None: no probe
    probe_lift: float = 0.0  # how far the probe has lifted the set-point (m)
    probe_evidence: str = ""  # what the let-go test had seen when the probe began


@dataclass
class _CarryState:
    """CARRY's state."""

    descending: bool  # on the carry's last leg, straight down onto the target
    load: np.ndarray | None = None  # contact force when the carry began (the cup's weight)


@dataclass
class _HandBackState:
    """HAND_BACK's state."""

    yield_from: np.ndarray | None = None  # the gripper when HAND_BACK began
    yielded: float = 0.0  # how far HAND_BACK's yield has moved the set-point along the approach (m)
    free_since: float | None = None  # since when Fz is quiet in HAND_BACK
    opened: bool = False  # the fingers have let the cup go
    retreat: float = 0.0  # how far HAND_BACK has backed off (m)


@dataclass
class _Reading:
    """One tick's measurements and commands, checked, as the phase handlers read them."""

    t: float
    object_pos: Sequence[float] | np.ndarray | None
    gripper: np.ndarray
    raw: np.ndarray  # the wrist force as read (N)
    contact: np.ndarray | None  # raw minus the unloaded baseline (None before it is known)
    fz: float | None  # contact along fz_direction
    gripper_closed: bool | None
    gripper_empty: bool | None
    flags: Sequence[int] | np.ndarray | None
    displacement: np.ndarray | None
    setpoint: Sequence[float] | np.ndarray | None


#: What a phase handler returns: the set-point's displacement (m), a note, the servo's output where it ran
_Move = tuple[np.ndarray, str, ServoOutput | None]


class HandoverController:
    """
    The human-to-robot cup handover of Sec. IV as a state machine over per-tick measurements.

    Paper: Sec. IV, Fig. 9 (servo, then first contact in Area1) and Fig. 10 (3 N grip, Fz-zeroing impedance
    control, 2 s of zero force, transfer at 2 cm/s).

    Phases (see :class:`Phase`)::

        CALIBRATE -> TRACK <-> APPROACH <-> SEEK_CONTACT <-> CONTACT -> GRIP -> IMPEDANCE <-> CARRY -> PLACE -> DONE
        IMPEDANCE -> HAND_BACK -> TRACK (the operator pulled the cup back, or it slipped out of the fingers)
        any phase -> SAFETY_STOP (latched until reset())

    - CALIBRATE: hold still for ``force.baseline_ticks`` ticks and average the wrist force: the unloaded baseline.
    - TRACK / APPROACH / SEEK_CONTACT follow the :class:`SteppedServo` (X and Z first, then Y, paused while the
      cup moves); SEEK_CONTACT is the approach with |e_y| in Area1. A missing estimate holds still. The set-point's
      move is the mode's (:class:`ServoMode`: the servo's step; :class:`VelocityMode`: an agent's displacement).
    - CONTACT: the contact force (reading - baseline) exceeded ``force.touch_force``: the arm holds (after
      ``grasp.press_after`` without the grip threshold, it presses on by up to ``grasp.press_distance``; so does
      SEEK_CONTACT in the stepped servo's mode, in the grasp zone for ``press_after`` without a touch). Once it
      exceeds ``force.grip_force`` (3 N) and the gripper is within ``grasp.grasp_tolerance`` of the cup, GRIP closes
      the gripper.
    - IMPEDANCE (``let_go``): admittance along the approach axis, v = (Fz - K * offset) / B (Fz inside
      ``release_band`` counts as 0), zeroes Fz while the operator still holds the cup; |Fz| <= ``release_band`` for
      ``release_time`` (2 s) is the paper's let-go rule. With ``load_force`` set the cup's weight must also be on
      the wrist (downward, along gravity) for ``load_time``, and with ``probe_distance`` set a lift of that much
      must then meet no resistance (``probe_force``): a hand that holds the cup carries its weight and resists the
      lift, so it cannot pass for one that let go. A pull along the approach (``hand_back.pull_force`` for
      ``pull_time``) opens the gripper: HAND_BACK; so do fingers that the gripper reports closed on nothing for
      ``hand_back.lost_grip_time`` (the cup slipped out).
    - CARRY (``carry``) moves the cup in a straight line to ``target`` at ``carry_speed`` (2 cm/s); PLACE opens the
      gripper. Before the touch-down is expected (the last leg down onto the target, or within ``place_height +
      touch_zone`` of it), a force against the motion (``carry_resist``) stops the carry and goes back to
      IMPEDANCE with the gripper closed: something still holds the cup.
    - HAND_BACK (``hand_back``) opens the gripper, backs off by ``retreat_distance`` against the approach and goes
      to TRACK.
    - SAFETY_STOP: a raw wrist force above ``force.force_limit`` (or a non-finite reading) stops the arm; it holds
      and keeps its last gripper command until :meth:`reset`.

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
        self._handlers = self._phase_handlers()  # built once: step dispatches on every tick
        # the move before the grip, one strategy per mode; step picks one per tick (by its displacement argument)
        cfg = self.config
        self.servo_mode = ServoMode()
        self.velocity_mode = VelocityMode(
            cfg.velocity, self.servo.config, cfg.force.touch_force, cfg.hand_back.yield_max_speed
        )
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
        if self.config.force.force_baseline is not None:
            self._baseline: np.ndarray | None = np.asarray(self.config.force.force_baseline, dtype=float)
            self.phase = Phase.TRACK
        else:
            self._baseline = None
            self.phase = Phase.CALIBRATE
        self.safety_reason: str | None = None
        self._gripper = GripperCommand.OPEN
        self._since = 0.0  # time the current phase (or sub-condition) began
        self._grip_pos: np.ndarray | None = None
        self._last_t: float | None = None
        # each phase's own state, started afresh here (and, for HAND_BACK, each time it begins)
        self._contact = _ContactState()
        self._let_go = _LetGoState()
        self._carry = _CarryState(descending=self.config.carry.place_height == 0.0)
        self._back = _HandBackState()
        # GRIP's mode: the velocity mode's yield once an agent has set the set-point's velocity in this handover
        self._grip_mode: SetpointMode = self.servo_mode
        self._frame = np.eye(3)  # the servo's axes in the world (columns)
        self._origin = np.zeros(3)  # and its origin

    def set_frame(
        self,
        rotation: Sequence[Sequence[float]] | np.ndarray,
        origin: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
    ) -> None:
        """
        Turn the servo's axes in the world, e.g. to approach a tilted cup perpendicular to its axis: positions go
        into the servo in this frame and its displacements (and an agent's flags) come out of it. After the grip,
        Fz, the admittance and the yield act along the approach's horizontal part, so that the cup's weight on a
        tilted approach is not taken for the operator's push (an approach straight up or down keeps its own
        direction); the let-go's weight test and probe stay along gravity. :meth:`reset` sets the identity.

        :param rotation: A rotation matrix whose columns are the servo's x, y, z axes in the world
        :param origin: The frame's origin in the world (m). Turning the frame moves a still object's coordinates by
            its distance from the origin times the angle, which the servo would take for a move: put the origin
            where the object is (e.g. the middle of the region it moves in), and keep it fixed while the object moves
        """
        r = np.asarray(rotation, dtype=float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise ValueError(f"the servo frame must be a finite 3x3 rotation matrix, got shape {r.shape}")
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or float(np.linalg.det(r)) < 0.0:
            raise ValueError("the servo frame must be a rotation: orthonormal columns, determinant +1")
        self._frame = r.copy()
        self._origin = as_vec3(origin, "origin")

    @property
    def frame(self) -> np.ndarray:
        """The servo's axes in the world (columns); the identity unless :meth:`set_frame` turned them."""
        return self._frame.copy()

    @property
    def approach_direction(self) -> np.ndarray:
        """The servo's approach axis in the world (unit)."""
        return self._frame[:, self.servo.config.approach_axis].copy()

    @property
    def fz_direction(self) -> np.ndarray:
        """The direction of Fz in the world: the approach's horizontal part (the approach itself if it is vertical)."""
        a = self._frame[:, self.servo.config.approach_axis]
        h = a.copy()
        h[UP_AXIS] = 0.0
        n = float(np.linalg.norm(h))
        return a.copy() if n < 1e-6 else h / n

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
        displacement: Sequence[float] | np.ndarray | None = None,
        setpoint: Sequence[float] | np.ndarray | None = None,
        gripper_empty: bool | None = None,
    ) -> HandoverOutput:
        """
        One control tick.

        :param t: Time (s), non-decreasing
        :param object_pos: Estimated cup tracking point (m), or ``None`` / NaN when perception did not find it
        :param gripper_pos: Measured gripper position (m)
        :param force: Wrist force (N) the environment exerts on the end effector: a world-frame 3-vector, or a
            scalar Fz, the component along the servo's approach axis
        :param gripper_closed: Whether the fingers report closed; ``None`` when the gripper does not report
            (``grasp.close_time`` / ``open_time`` are then waited instead)
        :param flags: Agent mode: direction per axis in {-1, 0, +1} for the servo phases; ``None`` for automatic
        :param displacement: Velocity mode (not with ``flags``): the agent's own set-point displacement for this
            tick in the servo's axes (:meth:`set_frame`), m, in the servo phases. The servo still runs for the
            phase it reports (tracking, approaching, seeking contact) but its step is not taken; contact, grip,
            impedance, let-go and carry are the state machine's as in the other modes
        :param setpoint: Velocity mode: the arm's current position set-point (m), which the separation monitoring
            measures from as well as from the gripper (``velocity.separation_gain``); ``None``: the gripper only
        :param gripper_empty: Whether the gripper reports its fingers closed on nothing (its finger position past
            where any cup would stop them); ``None`` when it does not report (a lost grip then goes unnoticed)
        :return: The tick's :class:`HandoverOutput`
        """
        check_time(t, self._last_t)
        if displacement is not None:
            if flags is not None:
                raise ValueError("give flags (agent directions) or displacement (agent velocity), not both")
            displacement = np.asarray(displacement, dtype=float)
            if displacement.shape != (3,) or not np.all(np.isfinite(displacement)):
                raise ValueError(f"displacement must be a finite 3-vector in metres, got {displacement!r}")
        gripper = as_vec3(gripper_pos, "gripper_pos")
        raw = self._force_vector(force)
        if object_pos is not None and np.shape(object_pos) != (3,):
            raise ValueError(f"object_pos must be a 3-vector (x, y, z) in metres or None, got shape {np.shape(object_pos)}")
        self._last_t = t
        n_log = len(self.log)

        if self.phase is not Phase.SAFETY_STOP:
            if not np.all(np.isfinite(raw)):
                self._stop(t, f"wrist force reading not finite: {raw.tolist()}")
            elif float(np.linalg.norm(raw)) > self.config.force.force_limit:
                limit = self.config.force.force_limit
                self._stop(t, f"wrist force {np.linalg.norm(raw):.1f} N above the {limit:g} N limit")

        contact = None if self._baseline is None or not np.all(np.isfinite(raw)) else raw - self._baseline
        fz = None if contact is None else float(contact @ self.fz_direction)
        reading = _Reading(
            t, object_pos, gripper, raw, contact, fz, gripper_closed, gripper_empty, flags, displacement, setpoint
        )
        delta, note, servo_out = self._handlers[self.phase](reading)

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
            contact_force=reading.contact,
            fz=reading.fz,
            servo=servo_out,
        )

    # phases: one handler each (:attr:`_handlers`), reading the tick and returning the set-point's move

    def _phase_handlers(self) -> dict[Phase, Callable[[_Reading], _Move]]:
        return {
            Phase.SAFETY_STOP: self._on_safety_stop,
            Phase.CALIBRATE: self._on_calibrate,
            **{phase: self._on_pre_grip for phase in _PRE_GRIP},
            Phase.GRIP: self._on_grip,
            Phase.IMPEDANCE: self._on_impedance,
            Phase.HAND_BACK: self._on_hand_back,
            Phase.CARRY: self._on_carry,
            Phase.PLACE: self._on_place,
            Phase.DONE: self._on_done,
        }

    def _on_safety_stop(self, r: _Reading) -> _Move:
        return np.zeros(3), self.safety_reason or "", None  # latched: hold

    def _on_done(self, r: _Reading) -> _Move:
        return np.zeros(3), "", None

    def _on_calibrate(self, r: _Reading) -> _Move:
        note = self._calibrate(r.t, r.raw)
        r.contact = None if self._baseline is None else r.raw - self._baseline  # the baseline may be known now
        r.fz = None if r.contact is None else float(r.contact @ self.fz_direction)
        return np.zeros(3), note, None

    def _on_pre_grip(self, r: _Reading) -> _Move:
        # TRACK, APPROACH, SEEK_CONTACT, CONTACT: the contact and grip decisions first, then the mode's move (the
        # stepped servo's step, with an agent's flags or without; in velocity mode the agent's own move)
        assert r.contact is not None and r.fz is not None
        mode: SetpointMode = self.servo_mode if r.displacement is None else self.velocity_mode
        if r.displacement is not None:
            self._grip_mode = mode
        sp = None if r.setpoint is None else as_vec3(r.setpoint, "setpoint")
        force = float(np.linalg.norm(r.contact))
        obj = None if r.object_pos is None else np.asarray(r.object_pos, dtype=float)
        found = obj is not None and obj.shape == (3,) and bool(np.all(np.isfinite(obj)))
        in_zone = found and obj is not None and self._in_grasp_zone(obj - r.gripper)
        decided = self._contact_decision(r.t, force, found, in_zone, mode)
        if decided is not None:
            delta, note = decided
            return delta, note, None
        # the servo works in its own axes (set_frame): positions in, displacement out; it runs in every mode for the
        # phase it reports, and its step is the servo mode's move
        frame, origin = self._frame, self._origin
        obj_s = frame.T @ (obj - origin) if found and obj is not None else None
        out = self.servo.step(r.t, obj_s, frame.T @ (r.gripper - origin), r.flags)
        tick = PreGripTick(out, frame, r.gripper, obj if found else None, r.contact, r.displacement, sp)
        delta, note = mode.move(tick)
        if note:
            return delta, note, out
        if out.status is ServoStatus.NOT_FOUND:
            return delta, "object not found: holding", out
        note = self._follow_servo(r.t, out)
        if mode.holds_at_touch and in_zone and self.phase is Phase.SEEK_CONTACT:
            creep = self._creep(r.t)
            if creep is not None:  # in place of the servo's move along the approach, which holds it at the point
                a = self.approach_direction
                why = (
                    "creeping on toward it"
                    if np.any(creep)
                    else f"crept {self.config.grasp.press_distance * 1000:g} mm, holding"
                )
                return delta - float(delta @ a) * a + creep, f"at the cup without contact: {why}", out
        return delta, note, out

    def _creep(self, t: float) -> np.ndarray | None:
        # seeking first contact (Fig. 9): in the grasp zone for press_after with no contact (the operator's push
        # ended short of the palm), the gripper creeps on along the approach by up to press_distance per approach,
        # then holds there
        gcfg = self.config.grasp
        if t - self._since < gcfg.press_after - 1e-9 or gcfg.press_distance <= 0.0:
            return None
        # once crept by press_distance, it holds there (the servo would take it back to the tracking point)
        step = min(gcfg.press_speed * self.servo.config.dt, max(gcfg.press_distance - self._contact.crept, 0.0))
        self._contact.crept += step
        return step * self.approach_direction

    def _on_grip(self, r: _Reading) -> _Move:
        if r.gripper_closed or (r.gripper_closed is None and r.t - self._since >= self.config.grasp.close_time - 1e-9):
            self._enter_impedance(r.t, r.gripper, "gripper closed on the cup: impedance control zeroes Fz")
        elif r.contact is not None and (yielded := self._grip_mode.grip_move(r.contact)) is not None:
            return yielded[0], yielded[1], None
        return np.zeros(3), "", None

    def _on_impedance(self, r: _Reading) -> _Move:
        # the hand-back's cues first (a pull, a lost grip), then the let-go test and the admittance
        assert r.contact is not None and r.fz is not None
        handed = self._hand_back_cue(r.t, r.gripper, r.fz, r.gripper_empty)
        if handed is not None:
            return handed, "", None
        delta, note = self._let_go_test(r.t, r.gripper, r.contact, r.fz)
        return delta, note, None

    def _on_hand_back(self, r: _Reading) -> _Move:
        assert r.fz is not None
        return self._hand_back(r.t, r.gripper, r.fz, r.gripper_closed), "", None

    def _on_carry(self, r: _Reading) -> _Move:
        cfg, gripper, contact, carry = self.config.carry, r.gripper, r.contact, self._carry
        via = self.target + np.array([0.0, 0.0, cfg.place_height])
        if not carry.descending and float(np.linalg.norm(via - gripper)) <= cfg.place_tolerance:
            carry.descending = True  # above the target: straight down from here
        goal = self.target if carry.descending else via
        to_target = goal - gripper
        dist = float(np.linalg.norm(to_target))
        if carry.load is None and contact is not None:
            carry.load = contact.copy()
        change = None if contact is None or carry.load is None else contact - carry.load
        # against the motion: the force change opposes the direction the cup is carried in
        against = 0.0 if change is None or dist == 0.0 else -float(change @ to_target) / dist
        # where the table can be met: the last leg, or near the target
        expected = carry.descending or float(np.linalg.norm(self.target - gripper)) <= cfg.place_height + cfg.touch_zone
        touched = (
            expected
            and cfg.place_force is not None
            and change is not None
            and float(np.linalg.norm(change)) >= cfg.place_force
        )
        if not expected and cfg.carry_resist is not None and against >= cfg.carry_resist:
            # not the table (that is met on the last leg, along gravity): a hand still holds the cup
            self._carry = _CarryState(descending=cfg.place_height == 0.0)
            why = f"{against:.1f} N against the carry before the touch-down: the cup is held, back to impedance"
            self._enter_impedance(r.t, gripper, why)
        elif touched:
            assert contact is not None and carry.load is not None
            self._gripper = GripperCommand.OPEN
            moved = float(np.linalg.norm(contact - carry.load))
            self._go(r.t, Phase.PLACE, f"touch-down: contact force changed by {moved:.1f} N: opening the gripper")
        elif carry.descending and dist <= cfg.place_tolerance:
            self._gripper = GripperCommand.OPEN
            self._go(r.t, Phase.PLACE, f"at the target ({dist * 1000:.1f} mm): opening the gripper")
            return to_target, "", None  # the last, short correction onto the target
        else:
            # straight line at carry_speed, the last step ends on the target
            return to_target * min(1.0, cfg.carry_speed * self.servo.config.dt / dist), "", None
        return np.zeros(3), "", None

    def _on_place(self, r: _Reading) -> _Move:
        opened = r.gripper_closed is False
        if opened or (r.gripper_closed is None and r.t - self._since >= self.config.grasp.open_time - 1e-9):
            self._go(r.t, Phase.DONE, "gripper open: cup placed")
        return np.zeros(3), "", None

    def _calibrate(self, t: float, raw: np.ndarray) -> str:
        cfg = self.config.force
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

    def _contact_decision(
        self, t: float, force: float, found: bool, in_zone: bool, mode: SetpointMode
    ) -> tuple[np.ndarray, str] | None:
        # the grip at grip_force in the grasp zone, CONTACT's hold and press, the first contact: the move and note
        # where they decide the tick, None where the mode moves
        fcfg, gcfg, holds = self.config.force, self.config.grasp, mode.holds_at_touch
        if not holds and self.phase is Phase.CONTACT and force >= fcfg.touch_force and not in_zone:
            # the cup left the grasp zone while the arm pressed (the operator moved it): back to the agent
            self._go(t, Phase.TRACK, f"contact force {force:.2f} N outside the grasp zone: the agent moves off")
        if force >= fcfg.touch_force:
            self.servo.hold()
        if force >= fcfg.grip_force:
            if in_zone:
                self._gripper = GripperCommand.CLOSE
                why = f"contact force {force:.2f} N over the baseline >= {fcfg.grip_force:g} N at the cup"
                self._go(t, Phase.GRIP, why)
                return np.zeros(3), ""
            where = "object not found" if not found else "gripper outside the grasp zone"
            if holds:
                return np.zeros(3), f"contact force {force:.2f} N but {where}: not closing, holding"
        if self.phase is Phase.CONTACT:
            if force < 0.5 * fcfg.touch_force:  # hysteresis against a force hovering at touch_force
                self._go(t, Phase.SEEK_CONTACT, f"contact force fell to {force:.2f} N: seeking contact again")
            elif t - self._since >= gcfg.press_after - 1e-9 and self._contact.pressed < gcfg.press_distance - 1e-12:
                # the operator does not push the cup in: press on gently toward the grip threshold
                step = min(gcfg.press_speed * self.servo.config.dt, gcfg.press_distance - self._contact.pressed)
                self._contact.pressed += step
                return step * self.approach_direction, "in contact: pressing on toward the grip threshold"
            return np.zeros(3), "in contact: holding for the grip threshold"
        if force >= fcfg.touch_force:
            if self.phase is Phase.SEEK_CONTACT or (not holds and in_zone):
                self._contact = _ContactState()
                self._go(t, Phase.CONTACT, f"first contact: force {force:.2f} N over the baseline and rising")
                return np.zeros(3), ""
            if holds:
                return np.zeros(3), f"contact force {force:.2f} N away from the cup: holding"
            # a mode that kept the agent held at a touch could never move off it again (the set-point frozen
            # against the obstacle): it keeps control, slowly
        return None

    def _follow_servo(self, t: float, out: ServoOutput) -> str:
        # the phase the servo's status means (tracking, approaching, seeking contact in Area1), and the tick's note
        scfg = self.servo.config
        e_app = abs(float(out.error[scfg.approach_axis]))
        if out.status is ServoStatus.APPROACHING:
            wanted = Phase.SEEK_CONTACT if e_app < scfg.area_bounds[0] else Phase.APPROACH
        else:
            wanted = Phase.TRACK
        if wanted is not self.phase:
            if wanted is Phase.TRACK:  # a new approach: its creep starts afresh
                self._contact = _ContactState()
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
        return "" if out.status is ServoStatus.APPROACHING else out.status.value

    def _in_grasp_zone(self, error: np.ndarray) -> bool:
        # within grasp_tolerance of the tracking point; an estimate up to grasp_slack ahead along the approach counts
        # as reached: the operator pushed the cup in while the fingers hid it from the camera
        grasp = self.config.grasp
        along = float(error @ self.approach_direction)
        shifted = error - self.approach_direction * min(max(along, 0.0), grasp.grasp_slack)
        return float(np.linalg.norm(shifted)) <= grasp.grasp_tolerance

    def _enter_impedance(self, t: float, gripper: np.ndarray, reason: str) -> None:
        self._grip_pos = gripper.copy()
        self._let_go.band_since = self._let_go.load_since = self._let_go.pull_since = self._let_go.empty_since = None
        self._let_go.probe_ref = None
        self._go(t, Phase.IMPEDANCE, reason)

    def _hand_back_cue(self, t: float, gripper: np.ndarray, fz: float, empty: bool | None) -> np.ndarray | None:
        # under impedance, the cues that give the cup back (HAND_BACK): the move where one did, else None
        cfg, lg = self.config.hand_back, self._let_go
        # the operator pulls the cup away along the approach: give it back rather than pull against them
        if cfg.pull_force is not None and fz >= cfg.pull_force:
            lg.pull_since = t if lg.pull_since is None else lg.pull_since
            if t - lg.pull_since >= cfg.pull_time - 1e-9:
                why = f"Fz {fz:.1f} N pulling along the approach for {cfg.pull_time:g} s: the operator takes the cup back"
                return self._give_back(t, gripper, why)
        else:
            lg.pull_since = None
        # the fingers closed on nothing: the cup slipped out; impedance on an empty gripper would wait forever
        if cfg.lost_grip_time is not None and empty:
            lg.empty_since = t if lg.empty_since is None else lg.empty_since
            if t - lg.empty_since >= cfg.lost_grip_time - 1e-9:
                why = f"the fingers closed on nothing for {cfg.lost_grip_time:g} s: the cup slipped out of the grip"
                return self._give_back(t, gripper, why)
        else:
            lg.empty_since = None
        return None

    def _let_go_test(self, t: float, gripper: np.ndarray, contact: np.ndarray, fz: float) -> tuple[np.ndarray, str]:
        # the let-go test (quiet Fz, the cup's weight, the probe) and, while it has not passed, the admittance
        cfg, lg = self.config.let_go, self._let_go
        fz_dir = self.fz_direction
        dt = self.servo.config.dt
        if lg.probe_ref is not None:
            return self._probe(t, contact)
        # the paper's rule (Sec. IV): |Fz| near zero for release_time
        if abs(fz) <= cfg.release_band:
            lg.band_since = t if lg.band_since is None else lg.band_since
        else:
            lg.band_since = None
        quiet = lg.band_since is not None and t - lg.band_since >= cfg.release_time - 1e-9
        # the cup's weight on the wrist, along gravity: while a hand holds the cup it carries the weight itself
        weight = -float(contact[UP_AXIS])
        if cfg.load_force is None or weight >= cfg.load_force:
            lg.load_since = t if lg.load_since is None else lg.load_since
        else:
            lg.load_since = None
        loaded = cfg.load_force is None or (lg.load_since is not None and t - lg.load_since >= cfg.load_time - 1e-9)
        if quiet and loaded:
            evidence = f"|Fz| <= {cfg.release_band:g} N for {cfg.release_time:g} s"
            if cfg.load_force is not None:
                evidence += f", the cup's weight ({weight:.1f} N) on the wrist"
            if cfg.probe_distance == 0.0:
                self._go(t, Phase.CARRY, f"{evidence}: the operator let go")
                return np.zeros(3), ""
            lg.probe_ref = contact.copy()
            lg.probe_lift = 0.0
            lg.probe_evidence = evidence
            return self._probe(t, contact)
        assert self._grip_pos is not None
        offset = float((gripper - self._grip_pos) @ fz_dir)
        # admittance: yield along the force until it is zero; the set-point speed is proportional to the force error.
        # Inside the band Fz counts as zero (Sec. IV): no creep on a small bias during a long hold
        push = 0.0 if abs(fz) <= cfg.release_band else fz
        speed = (push - cfg.stiffness * offset) / cfg.damping
        speed = max(-cfg.impedance_max_speed, min(cfg.impedance_max_speed, speed))
        return fz_dir * (speed * dt), ""

    def _give_back(self, t: float, gripper: np.ndarray, reason: str) -> np.ndarray:
        # open and go to HAND_BACK (which backs off and tracks the cup again); the probe's lift is undone
        self._gripper = GripperCommand.OPEN
        self._back = _HandBackState(yield_from=gripper.copy())
        self._go(t, Phase.HAND_BACK, reason)
        return self._undo_probe()

    def _probe(self, t: float, contact: np.ndarray) -> tuple[np.ndarray, str]:
        # lift the cup a little: a released cup follows at no extra force, a holding hand pulls back
        cfg, lg = self.config.let_go, self._let_go
        assert lg.probe_ref is not None
        change = float(np.linalg.norm(contact - lg.probe_ref))
        if change >= cfg.probe_force:
            lift = lg.probe_lift
            delta = self._undo_probe()
            lg.band_since = lg.load_since = None  # the let-go test starts over
            return delta, f"a {lift * 1000:.1f} mm lift met {change:.1f} N: the operator still holds the cup"
        if lg.probe_lift >= cfg.probe_distance - 1e-12:
            lg.probe_ref = None
            why = f"{lg.probe_evidence}, and a {cfg.probe_distance * 1000:g} mm lift met {change:.1f} N: the operator let go"
            self._go(t, Phase.CARRY, why)
            return np.zeros(3), ""
        step = min(cfg.probe_speed * self.servo.config.dt, cfg.probe_distance - lg.probe_lift)
        lg.probe_lift += step
        delta = np.zeros(3)
        delta[UP_AXIS] = step
        return delta, "probing the let-go: lifting the cup"

    def _undo_probe(self) -> np.ndarray:
        # back down by what the probe lifted, so that a holding operator is not left pulled on
        delta = np.zeros(3)
        delta[UP_AXIS] = -self._let_go.probe_lift
        self._let_go.probe_lift = 0.0
        self._let_go.probe_ref = None
        return delta

    def _hand_back(self, t: float, gripper: np.ndarray, fz: float, gripper_closed: bool | None) -> np.ndarray:
        # open (already commanded) and go with the pull while the fingers open; then back off along the approach,
        # away from the operator's hand, and start over
        cfg, back = self.config.hand_back, self._back
        scfg = self.servo.config
        fz_dir = self.fz_direction
        assert back.yield_from is not None
        delta = np.zeros(3)
        if not back.opened:
            # how far the yield's set-point leads the gripper along the approach since HAND_BACK began
            lead = back.yielded - float((gripper - back.yield_from) @ fz_dir)
            if abs(fz) <= self.config.let_go.release_band:  # Fz counts as zero as in the let-go test
                back.free_since = t if back.free_since is None else back.free_since
            else:
                back.free_since = None
            free = cfg.free_time is not None and back.free_since is not None and t - back.free_since >= cfg.free_time - 1e-9
            opening = self.config.grasp.open_time
            waited = gripper_closed is False or (gripper_closed is None and t - self._since >= opening - 1e-9)
            if free or waited:
                back.opened = True
                # take back what the set-point leads the gripper by: it would carry the open fingers on into the cup
                return -fz_dir * max(lead, 0.0)
            # admittance from the measured position: the set-point follows the pull but never runs further than
            # yield_lead ahead of where the gripper is
            speed = max(-cfg.yield_max_speed, min(cfg.yield_max_speed, fz / cfg.yield_damping))
            step = speed * scfg.dt
            step = min(step, max(cfg.yield_lead - lead, 0.0)) if step > 0 else max(step, min(-cfg.yield_lead - lead, 0.0))
            back.yielded += step
            delta = fz_dir * step
        elif back.retreat < cfg.retreat_distance - 1e-12:
            step = min(cfg.retreat_speed * scfg.dt, cfg.retreat_distance - back.retreat)
            back.retreat += step
            delta = -step * self.approach_direction
        else:
            self.servo.reset()
            self._grip_pos = None
            self._go(t, Phase.TRACK, "cup handed back and the gripper backed off: tracking the cup again")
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
            return self.fz_direction * float(arr)  # a scalar is Fz, along the approach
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
