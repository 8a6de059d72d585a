"""One handover episode in the scene: the cup tracker, the stepped servo and the handover state machine driving the
arm, and the operator's scripted hand; the episode drives the arm and judges the outcome.

Paper: Sec. III-A (Eq. 6-8, Table I: the stepped servo) and Sec. IV, Fig. 9-10 (first contact, the 3 N grip,
Fz-zeroing impedance control, 2 s of zero force means the operator let go, transfer at 2 cm/s).

Frames. The paper's servo aligns X and Z and then approaches along Y (Fig. 9). In the scene the robot takes the
cup from the side, its gripper pointing along world +x, away from the robot (a side grasp: the cup's handle faces
away). So the paper's approach axis Y is world x here, and its lateral axes X and Z are world y and z:
:class:`EpisodeConfig` configures the servo with ``approach_axis=0``, and the paper's Fz is the world-x
component of the wrist force.

Each control tick (``dt = 1 / control_freq``):

1. perception (every ``perceive_every`` ticks before the grip, :class:`~robot_envs.tracker.CupTracker`): the
   cup's centre and axis from the camera
   (Eq. 1-3). The gripper orients to the cup (``orient_to_cup``): it approaches perpendicular to the perceived
   axis, on the perpendicular nearest world +x (the side grasp), its fingers closing on the cup's sides
   (:func:`~robot_envs.control.grasp.grasp_frame`, Eq. 4), and the servo's axes turn with it (the approach axis
   along the gripper's Z). The tracking point D of Eq. 5, ``grasp_depth`` past the cup's centre along that
   approach so that the cup sits in the fingers, is the servo's object position; a missing estimate is kept
   while the gripper is within ``keep_estimate_radius`` of it (the gripper hides the cup at the grasp),
   otherwise it is ``None`` and the arm holds;
2. the wrist force, negated into the force the environment exerts on the gripper (MuJoCo reports the reaction);
3. the :class:`~robot_envs.control.handover.HandoverController` tick on the measured grip site; its displacement moves
   the arm's set-point (``x_G^{k+1} = x_G^k + flag * S`` of Eq. 7, integrated, so that a hold holds against a
   push and the OSC's steady error under gravity is taken out); ``OSC_POSE`` tracks the set-point and the grasp
   orientation.
   The carry aims below the cup's standing height on the target; the gripper opens when the wrist feels the
   touch-down (``HandoverConfig.carry.place_force``). The two finger pads hold the cup like a hinge about their closing
   axis, so a tilted cup touches down rim first and swings upright on the table;
4. the operator (:class:`~robot_envs.operator.ScriptedOperator`): the hand follows its random path; once it has
   ended and the gripper is at the cup, the operator pushes the cup into the gripper (first contact, force
   rising); when the fingers have closed on it they hold still and let go after a delay, then withdraw. How long
   they hold, and what else they do, is the operator's behaviour (:data:`OPERATOR_BEHAVIOURS`,
   ``OperatorConfig.behaviour``): let go on cue (after 0.3-1.2 s), hold for 5 s or 15 s, never let go, pull the
   cup back once after the grip (and hand it over when the robot comes again), or move the cup once more while
   the gripper approaches.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Literal

import mujoco
import numpy as np

from robot_envs.control.handover import (
    CarryConfig,
    GraspConfig,
    GripperCommand,
    HandoverConfig,
    HandoverController,
    LetGoConfig,
    Phase,
)
from robot_envs.control.servo import ServoConfig
from robot_envs.operator import (
    OPERATOR_BEHAVIOURS,
    OperatorBehaviour,
    OperatorConfig,
    ScriptedOperator,
    check_behaviour,
)
from robot_envs.perception.detector import detector_for_colour
from robot_envs.perception.geometry import FloatArray
from robot_envs.scene import CupHandoverScene, HandConfig, SceneConfig, rotation_vector
from robot_envs.tracker import CupTracker
from robot_envs.validation import check_field_types, check_int, check_non_negative, check_positive

#: The phases after the fingers have closed on the cup: the perception pipeline is no longer needed
_HOLDING = (Phase.GRIP, Phase.IMPEDANCE, Phase.CARRY, Phase.PLACE, Phase.DONE)


def handover_defaults() -> HandoverConfig:
    """The handover state machine of the episodes: :class:`~robot_envs.control.HandoverConfig` with the settings below."""
    # grasp zone: the operator pushes the cup 1-2 cm into the fingers while the camera cannot see it; impedance
    # 0.3 s after the close command: the closing fingers squeeze the cup against the operator's grip, and holding
    # the arm still for 0.6 s let that squeeze pass the 30 N limit in 4 of 100 episodes
    # let-go: the cup's weight (1.5 N) on the wrist and a free 5 mm lift, besides the paper's 2 s of quiet Fz
    # press: an operator whose push ended before the grip threshold gets the cup pressed on by up to 15 mm
    # slack: the operator's push (up to 4 cm) moves the hidden cup toward the palm, ahead of the kept estimate
    return HandoverConfig(
        grasp=GraspConfig(grasp_tolerance=0.025, grasp_slack=0.02, press_distance=0.015, close_time=0.3, open_time=0.6),
        let_go=LetGoConfig(load_force=1.0, probe_distance=0.005),
        carry=CarryConfig(place_tolerance=0.003, place_height=0.04, place_force=4.0),
    )


@dataclass(frozen=True)
class EpisodeConfig:
    """
    Everything that configures :class:`HandoverEpisode`.

    :param scene: The scene (robot, camera, cup, the hand's random path, time limit). Default: the scene's defaults
        (the cup tilted by up to 35 degrees) with a 120 s time limit (the carry at 2 cm/s alone takes about 20 s, an
        operator may hold for 15 s)
    :param servo: The stepped servo (Table I, Eq. 6-8); its ``dt`` must be ``1 / scene.control_freq``, its
        ``approach_axis`` 0 (world x, the paper's Y: see the module docstring)
    :param handover: The handover state machine (grip at 3 N, impedance, let-go after 2 s of quiet Fz with the cup's
        weight on the wrist and a free lift, carry at 2 cm/s)
    :param operator: The operator's push, let-go and behaviour
    :param perceive_every: Run the camera pipeline every this many control ticks (1: every tick); the estimate is
        held in between. A pass costs about two ticks of physics (14 ms tracking, 67 ms on the full frame, on 2 CPU cores)
    :param grasp_depth: How far past the cup's estimated centre, along the approach, the grip site is servoed (m):
        the tracking point D of Eq. 5 with the grip site as the gripper frame
    :param orient_to_cup: Orient the gripper to the perceived cup and turn the servo's axes with it (the approach
        perpendicular to the cup's axis); ``False``: the fixed side grasp along world +x, whatever the tilt
    :param max_approach_tilt_deg: The approach deviates from world +x by at most this much (degrees), within the
        wrist's reach; a cup tilted further is grasped at this angle
    :param axis_gain: Weight of a new detection in the running estimate of the cup's axis (0-1; 1: the latest
        detection alone): the gripper's orientation follows the axis without the frame-to-frame noise
    :param carry_turn_rate: During the carry, the gripper turns from the grasp orientation back to the level side
        grasp at this rate (rad/s), so that the cup, turning with the fingers, arrives upright and the wrist stays
        clear of the table
    :param perception_latency: Each pass of the camera pipeline reaches the tracker this long after its frame was
        rendered (s; a real camera and detector take tens of milliseconds); 0: at once
    :param perception_dropout: The probability that a pass of the pipeline gives nothing (a frame or a detection
        lost), drawn from the scene's noise generator; 0: never
    :param keep_estimate_radius: A missing estimate is replaced by the last one while the gripper is within this
        distance of it (m): the fingers hide the cup at the grasp
    :param window_while_hidden: While the estimate is kept so (the gripper hides the cup), perception renders the
        window where the cup was last seen, not the full frame: on the CPU the full frame costs about four windows
        and finds a hidden cup no better (``False``: the full frame, as after any miss)
    :param arm_init_qpos: The arm's joint positions at reset (rad), ``None`` for robosuite's rest pose. The default
        is a UR5e configuration with the gripper already pointing along +x and the wrist above the tool: in the
        rest pose's wrist-down solution, a horizontal gripper cannot come lower than about 12 cm above the table
        without its wrist hitting the table, so it could not set the cup down
    :param ready_position: Where the grip site waits at the start, in the side-grasp orientation (m), world: behind
        the region the cup moves in (``HandConfig.region_low``), so that the gripper aligns before it approaches
    :param jump_gate: A detection further than this from the current estimate (m) is not taken for the cup
    :param regain_gate_speed: After a hand-back the cup is looked for afresh, but a detection is taken for it only
        within ``jump_gate`` of where it was last seen, a radius that grows at this speed (m/s) until the cup is
        found again: next to the open fingers a dark part of the arm's wrist, 25 cm back, was taken for the cup and
        the wrist turned 40 degrees to it in one tick, swinging the fingers into the operator's hand. The operator
        moves the cup a few cm/s (the pull: 4 cm/s). ``None``: any detection after a hand-back is taken
    :param settle_ticks: Ticks at reset (not part of the episode) for the arm to move from robosuite's rest pose
        (gripper pointing down) to ``ready_position`` and turn into the side-grasp orientation
    :param place_depth: The carry aims the cup's centre this far below its standing height on the target (m), so
        that it always touches down, whatever the errors of the estimate and of the grasp
    :param end_at: ``"place"``: the episode ends when the cup is placed (or fails); ``"handover"``: it ends
        successfully once the operator has let go and the controller starts the carry (the robot holds the cup)
    :param drop_distance: The cup counts as dropped when the operator does not hold it and it is further than
        this from the grip site before the gripper opens (m)
    :param empty_gap: The gripper reports its fingers closed on nothing when the finger pads' gap
        (:attr:`~robot_envs.scene.CupHandoverScene.finger_gap`, the gripper's opening) is below this fraction of
        the cup's diameter (the cup's size is the pipeline's too), or its finger joint has closed past
        ``empty_closure``: pads closed on the cup's body stop at its diameter plus their thickness (73 mm for the
        default 70 mm cup, the joint at 0.31 rad), on its rim at 42-49 mm (0.41-0.47 rad); on nothing the
        Robotiq 85's fingertips meet (16 mm, 0.49 rad) or slide past each other (27-40 mm, 0.66-0.73 rad). The
        controller then takes the cup for lost (``lost_grip_time``); ``None``: the gripper does not report
    :param empty_closure: The driven finger joint's reading (rad, :attr:`~robot_envs.scene.CupHandoverScene.
        finger_closure`) past which the fingers hold nothing (with ``empty_gap``)
    """

    scene: SceneConfig = field(default_factory=lambda: SceneConfig(horizon=2400))
    servo: ServoConfig = field(default_factory=lambda: ServoConfig(approach_axis=0, still_tolerance=0.01))
    handover: HandoverConfig = field(default_factory=handover_defaults)
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    perceive_every: int = 2
    grasp_depth: float = 0.01
    orient_to_cup: bool = True
    max_approach_tilt_deg: float = 45.0
    axis_gain: float = 0.5
    carry_turn_rate: float = 0.35
    perception_latency: float = 0.0
    perception_dropout: float = 0.0
    keep_estimate_radius: float = 0.06
    window_while_hidden: bool = True
    jump_gate: float = 0.05
    regain_gate_speed: float | None = 0.1
    arm_init_qpos: tuple[float, ...] | None = (-0.486, -0.842, 2.556, -1.68, 1.103, 1.596)
    ready_position: tuple[float, float, float] = (-0.12, 0.0, 1.16)
    settle_ticks: int = 40
    place_depth: float = 0.02
    end_at: Literal["place", "handover"] = "place"
    drop_distance: float = 0.06
    empty_gap: float | None = 0.5
    empty_closure: float = 0.55

    def __post_init__(self) -> None:
        check_field_types(self)
        if abs(self.servo.dt * self.scene.control_freq - 1.0) > 1e-9:
            raise ValueError(
                f"servo.dt ({self.servo.dt} s) must be 1 / scene.control_freq ({1 / self.scene.control_freq:g} s)"
            )
        if self.servo.approach_axis != 0:
            raise ValueError(
                f"servo.approach_axis must be 0: the side grasp approaches along world x, got {self.servo.approach_axis}"
            )
        if self.scene.arm_controller != "OSC_POSE":
            raise ValueError(
                f"the episode drives the arm with OSC_POSE, got scene.arm_controller={self.scene.arm_controller!r}"
            )
        check_int("perceive_every", self.perceive_every, minimum=1)
        check_int("settle_ticks", self.settle_ticks, minimum=0)
        check_positive("carry_turn_rate", self.carry_turn_rate, "rate in rad/s")
        for name in ("keep_estimate_radius", "drop_distance", "jump_gate"):
            check_positive(name, getattr(self, name), "distance in metres")
        if self.regain_gate_speed is not None:
            check_positive("regain_gate_speed", self.regain_gate_speed, "speed in m/s, or None")
        for name in ("grasp_depth", "place_depth"):
            check_non_negative(name, getattr(self, name), "distance in metres")
        check_non_negative("perception_latency", self.perception_latency, "delay in seconds")
        if not (0.0 <= self.perception_dropout < 1.0):
            raise ValueError(f"perception_dropout must be a probability in [0, 1), got {self.perception_dropout!r}")
        for name in ("orient_to_cup", "window_while_hidden"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not (0.0 <= self.max_approach_tilt_deg <= 90.0):
            raise ValueError(f"max_approach_tilt_deg must be within 0-90 degrees, got {self.max_approach_tilt_deg}")
        if not (0.0 < self.axis_gain <= 1.0):
            raise ValueError(f"axis_gain must be in (0, 1], got {self.axis_gain}")
        if self.empty_gap is not None and not (0.0 < self.empty_gap < 1.0):
            raise ValueError(
                f"empty_gap must be a fraction of the cup's diameter in (0, 1) (or None), got {self.empty_gap}: at 1 "
                "or more a gripper closed on the cup would report holding nothing"
            )
        check_positive("empty_closure", self.empty_closure, "finger joint angle in rad")
        if self.end_at not in ("place", "handover"):
            raise ValueError(f"end_at must be 'place' or 'handover', got {self.end_at!r}")
        # the episode perceives with the detector of the cup's colour: a cup no detector sees fails here, not at
        # the first perception of an episode
        try:
            if self.scene.detector == "colour":
                detector_for_colour(self.scene.cup.rgba)
        except ValueError as exc:
            reason = str(exc).split("; pass your own")[0]
            raise ValueError(f"scene.cup.rgba: {reason}; the episode perceives the cup with that detector") from None


class Outcome(str, Enum):
    """How an episode ended (HandoverSim's categories, NVlabs/handover-sim, plus the safety stop)."""

    RUNNING = "running"
    SUCCESS = "success"
    HAND_CONTACT = "hand_contact"  # the robot touched the operator's hand
    DROP = "drop"  # the cup fell: neither the operator nor the gripper holds it
    SAFETY_STOP = "safety_stop"  # the wrist force passed the limit: the arm stopped and holds
    TIMEOUT = "timeout"  # the time limit (a truncation)


@dataclass(frozen=True)
class Tick:
    """
    One control tick of an episode (the rows of the Fig. 9-10 curves).

    :param t: Episode time at the end of the tick (s)
    :param phase: Controller phase after the tick
    :param gripper_pos: Measured grip-site position (m), world
    :param setpoint: The arm's position set-point after the tick (m), world
    :param estimate: The servo's object position, the tracking point D (cup estimate + ``grasp_depth`` along the
        approach) (m), world; NaN when none
    :param found: Whether perception found the cup on this tick's (or the last) frame
    :param cup_pos: Ground truth cup centre (m), for plots and metrics only
    :param force: Force the environment exerts on the gripper minus the unloaded baseline (N), world; NaN while
        calibrating
    :param fz: Its component along the approach (world x), the paper's Fz (N)
    :param finger: Gripper finger opening command, -1 open .. +1 closed
    :param hand_holds_cup: Whether the operator holds the cup
    :param reason: The controller's reason on this tick
    """

    t: float
    phase: Phase
    gripper_pos: FloatArray
    setpoint: FloatArray
    estimate: FloatArray
    found: bool
    cup_pos: FloatArray
    force: FloatArray
    fz: float
    finger: float
    hand_holds_cup: bool
    reason: str


class HandoverEpisode:
    """
    The scene, the camera pipeline, the handover controller and the operator, ticked together.

    ``tick(flags=None)`` runs one control tick: ``None`` lets the stepped servo choose its directions (Eq. 7),
    a 3-vector in {-1, 0, +1} is an agent's choice per servo axis (the servo sets the step magnitude; the servo's
    axes are the world's with ``orient_to_cup=False``, otherwise the approach, the closing axis and the third of
    the grasp frame: :attr:`servo_frame`); after the grip the state machine acts alone.

    :param config: The episode's settings; ``None`` for the defaults
    :param seed: Seed of the first episode
    """

    def __init__(self, config: EpisodeConfig | None = None, seed: int | None = None) -> None:
        self.config = config if config is not None else EpisodeConfig()
        self.scene = CupHandoverScene(self.config.scene, seed=seed)
        self._initial_rotation()  # the rest pose's orientation, before the arm is moved to its own start
        if self.config.arm_init_qpos is not None:
            self.scene.robots[0].init_qpos = np.asarray(self.config.arm_init_qpos, dtype=np.float64)
        self.controller = HandoverController(self.scene.target_position, self.config.handover, self.config.servo)
        self.rng = np.random.default_rng(seed)
        self._robot_bodies = self._robot_body_ids()
        self.ticks: list[Tick] = []
        self.behaviour: str = self.config.operator.behaviour
        self.operator = ScriptedOperator(self.config.operator, self.config.servo.approach_axis)
        self.tracker = CupTracker(self.config, self.controller)
        self._init_state()

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int | None = None, behaviour: str | None = None) -> None:
        """
        Start an episode. A seed fixes the hand's path, the cup's pose, the operator's delays and the sensor noise.

        :param seed: The episode's seed
        :param behaviour: The operator's behaviour in this episode (one of :data:`OPERATOR_BEHAVIOURS`); ``None`` for
            ``config.operator.behaviour``
        """
        self.behaviour = check_behaviour(self.config.operator.behaviour if behaviour is None else behaviour)
        if seed is not None:
            self.rng = np.random.default_rng([seed, 2])
        self.scene.reset(seed=seed)
        self._init_state()
        # to the ready pose in the side-grasp orientation, before the controller measures its baseline
        ready = np.asarray(self.config.ready_position, dtype=np.float64)
        for _ in range(self.config.settle_ticks):
            self._drive(ready, -1.0)
        self._setpoint = self.scene.eef_position
        self.controller.reset(target=self.scene.target_position)

    def _init_state(self) -> None:
        self.t = 0.0
        self.n_ticks = 0
        self.ticks = []
        self.outcome = Outcome.RUNNING
        self.outcome_reason = ""
        self._setpoint = self.scene.eef_position
        self.tracker.reset(self._initial_rotation())
        self._cup_offset: FloatArray | None = None  # estimated cup centre minus grip site when the fingers closed
        self.operator.reset(self.behaviour)
        self.hand_back_t: float | None = None  # when the controller opened the gripper for it (HAND_BACK)
        self._finger = -1.0
        self.time_to_grasp: float | None = None
        self.peak_force = 0.0
        self.hand_contact = False

    def _initial_rotation(self) -> FloatArray:
        # the arm's rest orientation (gripper pointing down) is the same at every reset without joint noise
        if not hasattr(self, "_rest_rot"):
            self._rest_rot = self.scene.eef_rotation
        return self._rest_rot

    @property
    def n_perceived(self) -> int:
        """Passes of the camera pipeline in this episode."""
        return self.tracker.n_perceived

    @property
    def move_again_t(self) -> float | None:
        """When the operator moved the cup again during the approach (s), if they did."""
        return self.operator.move_again_t

    @property
    def pull_t(self) -> float | None:
        """When the operator began pulling the cup back (s), if they did."""
        return self.operator.pull_t

    @property
    def done(self) -> bool:
        """Whether the episode has ended (success, failure or time limit)."""
        return self.outcome is not Outcome.RUNNING

    @property
    def phase(self) -> Phase:
        return self.controller.phase

    @property
    def estimate(self) -> FloatArray | None:
        """The servo's current object position (m), or ``None``."""
        return None if self.tracker.estimate is None else self.tracker.estimate.copy()

    @property
    def setpoint(self) -> FloatArray:
        """The arm's position set-point (m), world: the integral of the servo's displacements (Eq. 7)."""
        return self._setpoint.copy()

    @property
    def grasp_orientation(self) -> FloatArray:
        """The orientation the gripper is driven to (columns: the grip site's axes in the world)."""
        return self.tracker.ori.copy()

    @property
    def servo_frame(self) -> FloatArray:
        """The servo's axes in the world (columns: x, y, z; the approach is x): what an agent's flags move along."""
        return self.tracker.servo_frame.copy()

    @property
    def cup_axis_estimate(self) -> FloatArray | None:
        """The running estimate of the cup's axis (unit, world, upward), or ``None`` before the first detection."""
        return None if self.tracker.axis is None else self.tracker.axis.copy()

    @property
    def found(self) -> bool:
        """Whether the current estimate comes from a detection (fresh or kept at the grasp)."""
        return self.tracker.found

    def tick(self, flags: np.ndarray | tuple[int, int, int] | None = None, displacement: np.ndarray | None = None) -> Tick:
        """
        One control tick.

        :param flags: ``None`` (the servo's own directions) or the agent's direction per servo axis
            (:attr:`servo_frame`), each -1, 0, +1
        :param displacement: Velocity mode (not with ``flags``): the agent's set-point displacement for this tick
            per servo axis (:attr:`servo_frame`), m, used before contact (see ``HandoverController.step``)
        :return: The tick's :class:`Tick`
        """
        if self.done:
            raise RuntimeError(f"the episode has ended ({self.outcome.value}); call reset()")
        cfg = self.config
        scene = self.scene
        ctl = self.controller
        phase_before = ctl.phase
        if phase_before not in _HOLDING and self.n_ticks % cfg.perceive_every == 0:
            self._perceive()
        raw = -scene.wrist_force("world")  # the force on the gripper: MuJoCo's sensor reports the reaction
        # the controller measures the grip site; its displacements move the set-point, which the arm's OSC tracks
        # with a steady sag of 1-2 cm under gravity: integrating the displacements takes that error out
        out = ctl.step(
            self.t,
            self.tracker.estimate,
            scene.eef_position,
            raw,
            gripper_closed=None,
            flags=flags,
            displacement=displacement,
            setpoint=self._setpoint,
            # read only where the controller uses it (under impedance)
            gripper_empty=self._gripper_empty() if phase_before is Phase.IMPEDANCE else None,
        )
        self._setpoint = self._setpoint + out.delta
        self._finger = 1.0 if out.gripper is GripperCommand.CLOSE else -1.0
        if out.transitioned:
            self._on_transition(out.phase)
        if ctl.phase in (Phase.CARRY, Phase.PLACE, Phase.DONE):
            self.tracker.turn_level(cfg.carry_turn_rate * cfg.servo.dt)
        self._operate()
        self._drive(self._setpoint, self._finger)
        self.t = round(self.t + cfg.servo.dt, 9)
        self.n_ticks += 1
        contact = out.contact_force
        force = np.full(3, np.nan) if contact is None else np.asarray(contact, dtype=np.float64)
        if contact is not None:
            self.peak_force = max(self.peak_force, float(np.linalg.norm(contact)))
        if self._touches_hand():
            self.hand_contact = True
        self._judge()
        est = np.full(3, np.nan) if self.tracker.estimate is None else self.tracker.estimate.copy()
        record = Tick(
            t=self.t,
            phase=ctl.phase,
            gripper_pos=scene.eef_position,
            setpoint=self._setpoint.copy(),
            estimate=est,
            found=self.tracker.found,
            cup_pos=scene.cup_position,
            force=force,
            fz=float("nan") if out.fz is None else out.fz,
            finger=self._finger,
            hand_holds_cup=scene.hand_holds_cup,
            reason=out.reason,
        )
        self.ticks.append(record)
        return record

    def run(self, seed: int | None = None) -> Outcome:
        """Reset and run the scripted (automatic) controller to the end of the episode; the outcome."""
        self.reset(seed=seed)
        while not self.done:
            self.tick()
        return self.outcome

    def close(self) -> None:
        """Free the scene (and its render context)."""
        self.scene.close()

    # ------------------------------------------------------------------ parts of a tick
    def _on_transition(self, phase: Phase) -> None:
        cfg = self.config
        if phase is Phase.GRIP and self.time_to_grasp is None:
            self.time_to_grasp = self.t
        if phase is Phase.HAND_BACK:
            if self.hand_back_t is None:
                self.hand_back_t = self.t
            # the cup leaves with the operator: look for it afresh (near where it was), and measure its offset at
            # the next grip
            self.tracker.forget(self.t)
            self._cup_offset = None
        if phase is Phase.IMPEDANCE and self._cup_offset is None:  # from GRIP, not back from a held carry
            # carry target: the cup's centre below the target spot's standing height; the grip site keeps its offset
            assert self.tracker.centre_estimate is not None
            self._cup_offset = self.tracker.centre_estimate - self.scene.eef_position
            # the cup swings about the pads' line; standing upright, its centre is the offset turned upright
            upright_offset = self.tracker.upright_rotation() @ self._cup_offset
            goal = self.scene.target_position - np.array([0.0, 0.0, cfg.place_depth])
            self.controller.target = goal - upright_offset

    def _perceive(self) -> None:
        self.tracker.perceive(self.t, self.scene)

    def _operate(self) -> None:
        self.operator.step(self.t, self.scene, self.rng, self.tracker.servo_frame)

    def _drive(self, setpoint: FloatArray, finger: float) -> None:
        scene = self.scene
        action = np.zeros(scene.action_dim)
        # OSC_POSE deltas (base axes = world axes here), scaled to 5 cm and 0.5 rad per step
        action[:3] = np.clip((setpoint - scene.eef_position) / 0.05, -1.0, 1.0)
        action[3:6] = np.clip(rotation_vector(self.tracker.ori @ scene.eef_rotation.T) / 0.5, -1.0, 1.0)
        action[6] = finger
        scene.step(action)

    def _robot_body_ids(self) -> set[int]:
        m = self.scene.sim.model._model
        root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.scene.robots[0].robot_model.root_body)
        return {b for b in range(m.nbody) if m.body_rootid[b] == m.body_rootid[root]}

    def _gripper_empty(self) -> bool | None:
        # the gripper's own readings: its opening well below the cup's diameter, or its fingers closed past where
        # any part of the cup would stop them
        cfg = self.config
        if cfg.empty_gap is None:
            return None
        scene = self.scene
        return scene.finger_gap < cfg.empty_gap * 2.0 * cfg.scene.cup.radius or scene.finger_closure > cfg.empty_closure

    def _touches_hand(self) -> bool:
        m, d = self.scene.sim.model._model, self.scene.sim.data._data
        hand = set(self.scene.hand_geom_ids)
        for i in range(d.ncon):
            g1, g2 = int(d.contact[i].geom1), int(d.contact[i].geom2)
            other = g2 if g1 in hand else g1 if g2 in hand else None
            if other is not None and int(m.geom_bodyid[other]) in self._robot_bodies:
                return True
        return False

    def _judge(self) -> None:
        cfg = self.config
        scene = self.scene
        ctl = self.controller
        if self.hand_contact:
            self._end(Outcome.HAND_CONTACT, "the robot touched the operator's hand")
        elif ctl.phase is Phase.SAFETY_STOP:
            self._end(Outcome.SAFETY_STOP, ctl.safety_reason or "safety stop")
        elif (
            not scene.hand_holds_cup
            and ctl.phase not in (Phase.PLACE, Phase.DONE)
            and float(np.linalg.norm(scene.cup_position - scene.eef_position)) > cfg.drop_distance
        ):
            self._end(Outcome.DROP, "the cup left the gripper after the operator let go")
        elif cfg.end_at == "handover" and ctl.phase is Phase.CARRY:
            self._end(Outcome.SUCCESS, "the operator let go and the robot holds the cup")
        elif ctl.phase is Phase.DONE:
            ok = scene.cup_placed
            self._end(Outcome.SUCCESS if ok else Outcome.DROP, "cup placed" if ok else "cup not standing on the target")
        elif scene.truncated:
            self._end(Outcome.TIMEOUT, "time limit")

    def _end(self, outcome: Outcome, reason: str) -> None:
        self.outcome = outcome
        self.outcome_reason = reason


__all__ = [
    "OPERATOR_BEHAVIOURS",
    "EpisodeConfig",
    "HandConfig",
    "HandoverEpisode",
    "OperatorBehaviour",
    "OperatorConfig",
    "Outcome",
    "Tick",
    "check_behaviour",
]
