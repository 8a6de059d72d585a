"""Stepped servo (Table I, Eq. 6-8) and handover state machine (Sec. IV) on synthetic inputs, no simulator."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from robot_envs.control import (
    CarryConfig,
    ForceConfig,
    GraspConfig,
    GripperCommand,
    HandBackConfig,
    HandoverConfig,
    HandoverController,
    LetGoConfig,
    Phase,
    ServoConfig,
    ServoStatus,
    SteppedServo,
    TransitionLog,
    area_of,
    direction_flag,
    ramp_step,
)

DT = 0.05
CFG = ServoConfig(dt=DT)
BASELINE = np.array([0.0, 1.5, 0.0])  # a UR5e-like unloaded reading


# ---------------------------------------------------------------- servo


@pytest.mark.parametrize(
    ("abs_e", "area"),
    [(0.0, 1), (0.0299, 1), (0.030, 2), (0.1199, 2), (0.120, 3), (0.30, 4), (0.5399, 4), (0.54, 5), (3.0, 5)],
)
def test_area_of_table_i(abs_e: float, area: int) -> None:
    assert area_of(abs_e, CFG.area_bounds) == area
    assert area_of(abs_e) == area  # the default bounds are Table I's


@pytest.mark.parametrize(("distance", "area"), [(0.02, 1), (0.07, 2), (0.2, 3), (0.4, 4), (0.8, 5)])
def test_each_area_settles_in_its_step_range(distance: float, area: int) -> None:
    servo = SteppedServo(CFG)
    gripper = np.zeros(3)
    obj = np.array([distance, 0.0, 0.0])  # the error stays in one area: the gripper is not moved
    for k in range(100):
        out = servo.step(k * DT, obj, gripper)
    lo, hi = CFG.step_range(area)
    assert out.areas[0] == area
    assert lo - 1e-12 <= out.step[0] <= hi + 1e-12
    assert out.delta[0] > 0 and out.flags[0] == 1


def test_ramp_step_eq8() -> None:
    assert ramp_step(0.0, 1.0, 2.0, 0.3, 0.5) == pytest.approx(0.3)  # below StepMin: + acc
    assert ramp_step(0.9, 1.0, 2.0, 0.3, 0.5) == pytest.approx(1.2)
    assert ramp_step(0.9, 1.0, 1.1, 0.3, 0.5) == pytest.approx(1.1)  # does not jump past StepMax
    assert ramp_step(3.0, 1.0, 2.0, 0.3, 0.5) == pytest.approx(2.5)  # above StepMax: - dec
    assert ramp_step(2.2, 1.0, 2.0, 0.3, 0.5) == pytest.approx(1.7)
    assert ramp_step(2.2, 1.0, 2.0, 0.3, 2.0) == pytest.approx(1.0)  # does not fall below StepMin
    assert ramp_step(1.5, 1.0, 2.0, 0.3, 0.5) == 1.5  # in range: kept


def test_step_accelerates_by_acc_per_tick() -> None:
    servo = SteppedServo(CFG)
    steps = [servo.step(k * DT, [0.8, 0, 0], np.zeros(3)).step[0] for k in range(5)]
    increments = np.diff([0.0, *steps])
    np.testing.assert_allclose(increments, CFG.acc * DT * DT)  # speed + acc*dt per tick, step = speed*dt


def test_step_decelerates_toward_a_lower_range() -> None:
    servo = SteppedServo(CFG)
    for k in range(100):
        servo.step(k * DT, [0.8, 0, 0], np.zeros(3))  # settle in Area5
    fast = servo.speed[0]
    lo5, _ = CFG.speed_ranges[4]
    assert fast >= lo5
    speeds = [servo.step((100 + k) * DT, [0.2, 0, 0], np.zeros(3)).step[0] / DT for k in range(40)]  # now Area3
    _, hi3 = CFG.speed_ranges[2]
    assert speeds[0] == pytest.approx(max(fast - CFG.dec * DT, hi3))  # one dec, not a jump
    assert np.all(np.diff(speeds) <= 1e-12)
    assert speeds[-1] == pytest.approx(hi3)


@pytest.mark.parametrize("start", [[0.9, 0.7, -0.6], [-0.35, -0.04, 0.2], [0.01, 0.6, -0.013]])
def test_servo_converges_without_passing_the_object(start: list[float]) -> None:
    servo = SteppedServo(CFG)
    obj = np.array([0.1, 0.8, 0.3])
    gripper = obj - np.array(start)
    sign0 = np.sign(obj - gripper)
    for k in range(2000):
        out = servo.step(k * DT, obj, gripper)
        gripper = gripper + out.delta
        e = obj - gripper
        assert np.all((np.sign(e) == sign0) | (np.abs(e) < 1e-12)), f"passed the object at tick {k}: e={e}"
    np.testing.assert_allclose(gripper, obj, atol=CFG.deadband)


def test_direction_flag_eq7() -> None:
    assert direction_flag(0.2) == 1
    assert direction_flag(-0.2) == -1
    assert direction_flag(0.0004, deadband=0.0005) == 0
    servo = SteppedServo(CFG)
    out = servo.step(0.0, [-0.5, 0.0, 0.3], np.zeros(3))
    assert out.flags == (-1, 0, 1)
    assert out.delta[0] < 0 < out.delta[2] and out.delta[1] == 0


def test_agent_flags_choose_direction_servo_chooses_magnitude() -> None:
    servo = SteppedServo(ServoConfig(dt=DT, gate_agent=False))
    auto = SteppedServo(ServoConfig(dt=DT, gate_agent=False))
    obj, gripper = np.array([0.2, 0.2, 0.2]), np.zeros(3)
    for k in range(30):
        out = servo.step(k * DT, obj, gripper, flags=[1, -1, 0])
        ref = auto.step(k * DT, obj, gripper, flags=[1, 1, 1])
    assert out.flags == (1, -1, 0)
    lo, hi = CFG.step_range(3)
    assert lo <= out.delta[0] <= hi and out.delta[0] == pytest.approx(ref.step[0])  # magnitude from Area3 and the ramp
    assert out.delta[1] == pytest.approx(-ref.step[1])  # away from the object: allowed, same magnitude
    assert out.delta[2] == 0.0 and out.step[2] == 0.0
    with pytest.raises(ValueError, match="-1, 0 or \\+1"):
        servo.step(10.0, obj, gripper, flags=[2, 0, 0])
    with pytest.raises(ValueError, match="-1, 0 or \\+1"):
        servo.step(10.0, obj, gripper, flags=[1, 0])


def test_agent_approach_is_gated_by_default() -> None:
    servo = SteppedServo(CFG)
    out = servo.step(0.0, [0.1, 0.3, 0.0], np.zeros(3), flags=[1, 1, 0])
    assert out.delta[1] == 0.0 and out.delta[0] > 0  # Y waits for X/Z alignment
    assert out.status is ServoStatus.ALIGNING


def test_x_and_z_align_before_y_then_two_seconds_still() -> None:
    servo = SteppedServo(CFG)
    obj = np.array([0.06, 0.3, -0.04])
    gripper = np.zeros(3)
    aligned_at = first_y = None
    for k in range(1000):
        t = k * DT
        out = servo.step(t, obj, gripper)
        if aligned_at is None and max(abs(out.error[0]), abs(out.error[2])) <= CFG.align_tolerance:
            aligned_at = t
        if out.delta[1] != 0.0:
            first_y = t
            break
        gripper = gripper + out.delta
    assert aligned_at is not None and first_y is not None
    assert first_y >= aligned_at + CFG.still_time - 1e-9
    assert first_y <= aligned_at + CFG.still_time + 2 * DT


def _approaching_servo() -> tuple[SteppedServo, np.ndarray, np.ndarray, float]:
    servo = SteppedServo(CFG)
    obj = np.array([0.0, 0.4, 0.0])
    gripper = np.zeros(3)
    t = 0.0
    for _ in range(int(CFG.still_time / DT) + 5):
        out = servo.step(t, obj, gripper)
        gripper = gripper + out.delta
        t += DT
    assert out.status is ServoStatus.APPROACHING and out.delta[1] > 0
    return servo, obj, gripper, t


def test_approach_pauses_while_the_object_moves_and_resumes_after_two_seconds_still() -> None:
    servo, obj, gripper, t = _approaching_servo()
    moving_until = t + 1.0
    detected = False
    while t < moving_until:  # the operator moves the cup sideways at 5 cm/s
        obj = obj + np.array([0.05 * DT, 0.0, 0.0])
        out = servo.step(t, obj, gripper)
        detected = detected or out.object_moved  # a move shows once it exceeds still_tolerance
        if detected:
            assert out.delta[1] == 0.0, "approach must pause while the object moves"
        gripper = gripper + out.delta
        t += DT
    assert detected
    stopped = t - DT
    resumed = None
    for _ in range(200):
        out = servo.step(t, obj, gripper)
        if out.delta[1] != 0.0:
            resumed = t
            break
        gripper = gripper + out.delta
        t += DT
    assert resumed is not None
    assert resumed >= stopped + CFG.still_time - 1e-9


def test_small_estimate_noise_does_not_pause() -> None:
    servo, obj, gripper, t = _approaching_servo()
    rng = np.random.default_rng(0)
    for _ in range(20):
        noisy = obj + rng.uniform(-1, 1, 3) * CFG.still_tolerance / 2 / np.sqrt(3)
        out = servo.step(t, noisy, gripper)
        assert not out.object_moved
        t += DT


def test_servo_not_found_holds_still_and_restarts_the_wait() -> None:
    servo, obj, gripper, t = _approaching_servo()
    for lost in (None, [np.nan, 0.0, 0.0]):
        out = servo.step(t, lost, gripper)
        assert out.status is ServoStatus.NOT_FOUND
        np.testing.assert_array_equal(out.delta, 0.0)
        t += DT
    out = servo.step(t, obj, gripper)
    assert out.status is ServoStatus.WAITING and out.delta[1] == 0.0


def test_servo_rejects_bad_inputs() -> None:
    servo = SteppedServo(CFG)
    servo.step(1.0, [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="must not decrease"):
        servo.step(0.5, [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="gripper_pos must be a 3-vector"):
        servo.step(2.0, [0, 0, 0], [0, 0])
    with pytest.raises(ValueError, match="object_pos must be a 3-vector"):
        servo.step(2.0, [0, 0], [0, 0, 0])


# ---------------------------------------------------------------- handover


SEEN = object()  # default of Scene.tick: the cup is where it is


class Scene:
    """A gripper that reaches its set-point each tick, a still cup, and a scripted wrist force."""

    def __init__(self, ctl: HandoverController, obj: np.ndarray, gripper: np.ndarray) -> None:
        self.ctl, self.obj, self.gripper, self.t = ctl, obj, gripper, 0.0
        self.outs: list = []

    def tick(self, contact: float | np.ndarray = 0.0, obj: object = SEEN, closed: bool | None = None):
        force = BASELINE + (np.array([0.0, contact, 0.0]) if np.isscalar(contact) else np.asarray(contact))
        out = self.ctl.step(self.t, self.obj if obj is SEEN else obj, self.gripper, force, gripper_closed=closed)
        self.gripper = out.setpoint
        self.t += DT
        self.outs.append(out)
        return out

    def run_until(self, phase: Phase, contact: float = 0.0, limit: int = 2000):
        for _ in range(limit):
            out = self.tick(contact)
            if out.phase is phase:
                return out
        raise AssertionError(f"did not reach {phase} (stuck in {self.ctl.phase}: {out.reason})")


def _scene(target=(0.3, 0.1, 0.2), config: HandoverConfig | None = None) -> Scene:
    ctl = HandoverController(target, config, CFG)
    return Scene(ctl, np.array([0.01, 0.05, -0.008]), np.zeros(3))


def _at_the_cup() -> Scene:
    sc = _scene()
    sc.run_until(Phase.SEEK_CONTACT)
    for _ in range(400):  # creep in until the gripper is on the tracking point
        sc.tick()
        if np.linalg.norm(sc.obj - sc.gripper) < 1e-4:
            break
    assert sc.ctl.phase is Phase.SEEK_CONTACT
    return sc


def test_baseline_is_measured_first() -> None:
    sc = _scene()
    for _ in range(sc.ctl.config.force.baseline_ticks - 1):
        out = sc.tick()
        assert out.phase is Phase.CALIBRATE and np.all(out.delta == 0) and out.gripper is GripperCommand.OPEN
    out = sc.tick()
    assert out.transitioned and out.phase is Phase.TRACK
    np.testing.assert_allclose(sc.ctl.baseline, BASELINE)
    assert sc.ctl.log[0].src is Phase.CALIBRATE and sc.ctl.log[0].dst is Phase.TRACK


def test_unsteady_calibration_starts_over() -> None:
    sc = _scene()
    for k in range(sc.ctl.config.force.baseline_ticks):
        out = sc.tick(contact=2.0 if k == 3 else 0.0)
    assert out.phase is Phase.CALIBRATE and "not steady" in out.reason
    for _ in range(sc.ctl.config.force.baseline_ticks):
        out = sc.tick()
    assert out.phase is Phase.TRACK


def test_force_rise_past_three_newtons_over_the_baseline_grips() -> None:
    sc = _at_the_cup()
    out = sc.tick(contact=1.0)  # first contact: force rising
    assert out.phase is Phase.CONTACT and out.transitioned and np.all(out.delta == 0)
    for f in np.linspace(1.0, 2.9, 10):  # rising, still below 3 N over the baseline (4.4 N raw)
        out = sc.tick(contact=f)
        assert out.phase is Phase.CONTACT and out.gripper is GripperCommand.OPEN
    out = sc.tick(contact=3.05)
    assert out.phase is Phase.GRIP and out.gripper is GripperCommand.CLOSE
    assert [tr.dst for tr in sc.ctl.log][-3:] == [Phase.SEEK_CONTACT, Phase.CONTACT, Phase.GRIP]


def test_full_handover_sequence_and_carry_speed() -> None:
    sc = _at_the_cup()
    sc.tick(contact=1.0)
    sc.tick(contact=3.5)
    assert sc.ctl.phase is Phase.GRIP
    out = sc.run_until(Phase.IMPEDANCE, contact=3.5)
    assert out.gripper is GripperCommand.CLOSE
    # the operator still holds and pushes: the set-point yields along +Y, proportional to the force
    out = sc.tick(contact=2.0)
    assert out.delta[1] == pytest.approx(2.0 / sc.ctl.config.let_go.damping * DT)
    assert out.delta[0] == out.delta[2] == 0.0
    out = sc.tick(contact=-1.0)
    assert out.delta[1] == pytest.approx(-1.0 / sc.ctl.config.let_go.damping * DT)
    for _ in range(int(3.0 / DT)):  # held force outside the band: still impedance
        assert sc.tick(contact=1.2).phase is Phase.IMPEDANCE
    # let go: near-zero force for 2 s
    released = sc.t
    out = sc.run_until(Phase.CARRY, contact=0.1)
    assert out.t - released == pytest.approx(sc.ctl.config.let_go.release_time, abs=1e-9)
    # carry: 2 cm/s in a straight line to the target, the cup's weight in the reading does not matter
    start, t0 = sc.gripper.copy(), sc.t
    steps = []
    while sc.ctl.phase is Phase.CARRY:
        out = sc.tick(contact=np.array([0.0, 0.0, -2.5]))
        steps.append(np.linalg.norm(out.delta))
        assert out.gripper is GripperCommand.CLOSE or out.phase is Phase.PLACE
    np.testing.assert_allclose(steps[:-2], 0.02 * DT)
    dist = np.linalg.norm(sc.ctl.target - start)
    assert sc.t - t0 == pytest.approx(dist / 0.02, abs=2 * DT)
    np.testing.assert_allclose(sc.gripper, sc.ctl.target, atol=1e-12)
    assert out.phase is Phase.PLACE and out.gripper is GripperCommand.OPEN
    out = sc.run_until(Phase.DONE)
    assert out.gripper is GripperCommand.OPEN and np.all(out.delta == 0)
    phases = [sc.ctl.log[0].src] + [tr.dst for tr in sc.ctl.log]
    order = [Phase.CALIBRATE, Phase.TRACK, Phase.APPROACH, Phase.SEEK_CONTACT, Phase.CONTACT, Phase.GRIP]
    order += [Phase.IMPEDANCE, Phase.CARRY, Phase.PLACE, Phase.DONE]
    assert [p for p in phases if p in order] == order
    log = TransitionLog.from_transitions(sc.ctl.log)
    assert log.dst[-1] == "done" and len(log.t) == len(sc.ctl.log) and all(log.reason)


def test_let_go_needs_two_continuous_seconds() -> None:
    sc = _at_the_cup()
    sc.tick(contact=3.5)
    sc.run_until(Phase.IMPEDANCE, contact=3.5)
    for _ in range(int(1.5 / DT)):
        assert sc.tick(contact=0.0).phase is Phase.IMPEDANCE
    sc.tick(contact=1.0)  # the operator tugs: the wait restarts
    for _ in range(int(1.9 / DT)):
        assert sc.tick(contact=0.0).phase is Phase.IMPEDANCE
    assert sc.run_until(Phase.CARRY, limit=5).phase is Phase.CARRY


def test_gripper_state_report_is_used() -> None:
    sc = _at_the_cup()
    sc.tick(contact=3.5)
    for _ in range(30):  # fingers not closed yet: keep waiting past close_time
        assert sc.tick(contact=3.5, closed=False).phase is Phase.GRIP
    assert sc.tick(contact=3.5, closed=True).phase is Phase.IMPEDANCE


def test_safety_stop_triggers_and_latches() -> None:
    sc = _at_the_cup()
    out = sc.tick(contact=1.0)
    out = sc.tick(contact=35.0)
    assert out.phase is Phase.SAFETY_STOP and out.transitioned and "limit" in out.reason
    assert np.all(out.delta == 0)
    for _ in range(50):  # the force drops and the cup is still there: stays stopped
        out = sc.tick(contact=0.0)
        assert out.phase is Phase.SAFETY_STOP and np.all(out.delta == 0) and out.gripper is GripperCommand.OPEN
    assert sc.ctl.safety_reason and "limit" in out.reason
    sc.ctl.reset()
    assert sc.ctl.phase is Phase.CALIBRATE and sc.ctl.log == []


def test_safety_stop_while_carrying_keeps_the_gripper_closed() -> None:
    sc = _at_the_cup()
    sc.tick(contact=3.5)
    sc.run_until(Phase.CARRY, contact=0.0)
    out = sc.tick(contact=np.array([40.0, 0.0, 0.0]))
    assert out.phase is Phase.SAFETY_STOP and out.gripper is GripperCommand.CLOSE and np.all(out.delta == 0)


def test_non_finite_force_stops() -> None:
    sc = _scene()
    out = sc.tick(contact=float("nan"))
    assert out.phase is Phase.SAFETY_STOP and "not finite" in out.reason


def test_not_found_holds_still_and_resumes() -> None:
    sc = _scene()
    sc.run_until(Phase.TRACK)
    sc.tick()
    phase = sc.ctl.phase
    for lost in (None, np.array([np.nan] * 3)):
        for _ in range(10):
            out = sc.tick(obj=lost)
            assert out.phase is phase and np.all(out.delta == 0) and "not found" in out.reason
    out = sc.tick()
    assert np.any(out.delta != 0)
    assert sc.run_until(Phase.SEEK_CONTACT).phase is Phase.SEEK_CONTACT


def test_no_close_outside_the_grasp_zone() -> None:
    sc = _scene()
    sc.run_until(Phase.TRACK)
    sc.tick()
    for _ in range(20):  # the hand pushes the gripper 5 cm from the cup
        out = sc.tick(contact=6.0)
        assert out.gripper is GripperCommand.OPEN and out.phase is Phase.TRACK
        assert np.all(out.delta == 0) and "outside the grasp zone" in out.reason
    out = sc.tick(contact=6.0, obj=None)  # nor without a cup estimate
    assert out.gripper is GripperCommand.OPEN and "not found" in out.reason


def test_scalar_fz_and_known_baseline() -> None:
    ctl = HandoverController([0, 0, 0], HandoverConfig(force=ForceConfig(force_baseline=(0.0, 1.5, 0.0))), CFG)
    assert ctl.phase is Phase.TRACK
    out = ctl.step(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 4.6)  # scalar: Fz along the approach axis (Y)
    assert out.fz == pytest.approx(3.1) and out.phase is Phase.GRIP


def test_handover_rejects_bad_inputs() -> None:
    ctl = HandoverController([0, 0, 0], None, CFG)
    with pytest.raises(ValueError, match="force must be"):
        ctl.step(0.0, None, [0, 0, 0], [1.0, 2.0])
    ctl.step(1.0, None, [0, 0, 0], BASELINE)
    with pytest.raises(ValueError, match="must not decrease"):
        ctl.step(0.0, None, [0, 0, 0], BASELINE)
    with pytest.raises(ValueError, match="target"):
        HandoverController([0, 0])


# ---------------------------------------------------------------- configs


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt must be"),
        ({"area_bounds": (0.03, 0.12, 0.3)}, "four|a tuple of 4"),
        ({"area_bounds": (0.03, 0.3, 0.12, 0.54)}, "strictly increasing"),
        ({"speed_ranges": ((0.1, 0.2),) * 4}, "five"),
        ({"speed_ranges": ((0.2, 0.1),) * 5}, "StepMin <= StepMax"),
        ({"acc": -1.0}, "acc must be"),
        ({"dec": float("inf")}, "dec must be"),
        ({"still_time": -1.0}, "still_time"),
        ({"align_tolerance": 0.0001}, "align_tolerance"),
        ({"approach_axis": 3}, "approach_axis"),
    ],
)
def test_servo_config_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ServoConfig(**kwargs)


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (ForceConfig, {"baseline_ticks": 0}, "baseline_ticks"),
        (ForceConfig, {"force_baseline": (1.0, 2.0)}, "force_baseline"),
        (ForceConfig, {"grip_force": -3.0}, "grip_force"),
        (ForceConfig, {"touch_force": 4.0}, "touch_force"),
        (ForceConfig, {"force_limit": 2.0}, "force_limit"),
        (LetGoConfig, {"damping": 0.0}, "damping"),
        (CarryConfig, {"carry_speed": float("nan")}, "carry_speed"),
        (LetGoConfig, {"release_time": -2.0}, "release_time"),
        (GraspConfig, {"grasp_tolerance": 0.0}, "grasp_tolerance"),
    ],
)
def test_handover_config_validation(cls: type, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_defaults_are_the_papers() -> None:
    s, h = ServoConfig(), HandoverConfig()
    assert s.area_bounds == (0.030, 0.120, 0.300, 0.540)  # Table I, mm -> m
    assert s.still_time == 2.0 and s.approach_axis == 1
    assert h.force.grip_force == 3.0 and h.let_go.release_time == 2.0 and h.carry.carry_speed == 0.02
    assert h.force.force_limit == 30.0


def test_agent_flags_pass_through_the_handover() -> None:
    ctl = HandoverController([0, 0, 0], HandoverConfig(force=ForceConfig(force_baseline=(0.0, 1.5, 0.0))), CFG)
    out = ctl.step(0.0, [0.1, 0.2, 0.0], [0.0, 0.0, 0.0], BASELINE, flags=[0, 0, 0])
    assert out.phase is Phase.TRACK and np.all(out.delta == 0)
    out = ctl.step(DT, [0.1, 0.2, 0.0], [0.0, 0.0, 0.0], BASELINE, flags=[-1, 1, 0])
    assert out.delta[0] < 0 and out.delta[1] == 0.0  # the agent's X direction; Y still gated
    assert out.servo is not None and out.servo.flags == (-1, 0, 0)


def test_impedance_stiffness_pulls_back_toward_the_grip_position() -> None:
    k, b = 100.0, 200.0
    ctl = HandoverController((0.3, 0.1, 0.2), HandoverConfig(let_go=LetGoConfig(stiffness=k, damping=b)), CFG)
    sc = Scene(ctl, np.zeros(3), np.zeros(3))
    sc.run_until(Phase.SEEK_CONTACT)
    sc.tick(contact=3.5)
    sc.run_until(Phase.IMPEDANCE, contact=3.5)
    grip_y = sc.gripper[1]
    for _ in range(400):  # a steady 1 N push settles where F = K * offset
        sc.tick(contact=1.0)
    assert sc.gripper[1] - grip_y == pytest.approx(1.0 / k, rel=1e-3)


def test_reset_sets_a_new_target() -> None:
    ctl = HandoverController([0, 0, 0], None, CFG)
    ctl.reset(target=[0.1, 0.2, 0.3])
    np.testing.assert_array_equal(ctl.target, [0.1, 0.2, 0.3])
    assert ctl.phase is Phase.CALIBRATE and ctl.baseline is None


# ---------------------------------------------------------------- let-go evidence, carry yield, pull-back

WEIGHT = np.array([0.0, 0.0, -1.5])  # the cup's weight on the wrist once nobody else holds it up


def _gripped(**sub: Any) -> Scene:
    # sub: HandoverConfig's sub-configs (let_go=LetGoConfig(...), ...), the others at their defaults
    ctl = HandoverController((0.3, 0.1, 0.2), HandoverConfig(**sub), CFG)
    sc = Scene(ctl, np.zeros(3), np.zeros(3))
    sc.run_until(Phase.SEEK_CONTACT)
    sc.tick(contact=3.5)
    sc.run_until(Phase.IMPEDANCE, contact=3.5)
    return sc


def test_quiet_fz_alone_is_not_a_let_go_when_the_weight_test_is_on() -> None:
    # impedance zeroes Fz whether or not the operator holds: a holding hand keeps the cup's weight off the wrist
    sc = _gripped(let_go=LetGoConfig(load_force=1.0, probe_distance=0.005))
    for _ in range(int(20.0 / DT)):
        assert sc.tick(contact=0.0).phase is Phase.IMPEDANCE
    # the operator lets go: the weight arrives, a free 5 mm lift follows, then the carry
    lifted, out = 0.0, None
    for _ in range(int(5.0 / DT)):
        out = sc.tick(contact=WEIGHT)
        lifted += out.delta[2] if out.phase is Phase.IMPEDANCE else 0.0
        if out.phase is Phase.CARRY:
            break
    assert out is not None and out.phase is Phase.CARRY, out.reason
    assert lifted == pytest.approx(0.005)
    assert "weight" in out.reason and "lift" in out.reason and "let go" in out.reason
    assert out.gripper is GripperCommand.CLOSE


def test_a_resisted_lift_undoes_itself_and_the_let_go_test_starts_over() -> None:
    # an operator who presses the cup down fakes the weight, but resists the lift
    sc = _gripped(let_go=LetGoConfig(load_force=1.0, probe_distance=0.005))
    start = sc.gripper.copy()
    out = sc.run_until(Phase.IMPEDANCE, contact=WEIGHT)
    while "probing" not in out.reason:
        out = sc.tick(contact=WEIGHT)
    for _ in range(3):
        out = sc.tick(contact=WEIGHT)
    out = sc.tick(contact=WEIGHT + np.array([0.0, 0.0, -1.2]))  # the hand pulls the cup back down
    assert out.phase is Phase.IMPEDANCE and "still holds" in out.reason
    assert sc.gripper[2] == pytest.approx(start[2], abs=1e-12)  # the lift undone
    for _ in range(int(1.9 / DT)):  # the 2 s wait starts over
        assert sc.tick(contact=WEIGHT).phase is Phase.IMPEDANCE


def test_a_carry_held_back_before_the_touch_down_returns_to_impedance() -> None:
    sc = _gripped(carry=CarryConfig(place_height=0.04, place_force=4.0))
    out = sc.run_until(Phase.CARRY, contact=0.0)
    for _ in range(10):
        out = sc.tick(contact=0.0)
    direction = out.delta / np.linalg.norm(out.delta)
    out = sc.tick(contact=-2.5 * direction)  # something holds the cup back against the motion
    assert out.phase is Phase.IMPEDANCE and out.transitioned and "against the carry" in out.reason
    assert out.gripper is GripperCommand.CLOSE  # not opened: the cup is not on the table
    assert Phase.PLACE not in [tr.dst for tr in sc.ctl.log]


def test_a_touch_down_on_the_last_leg_still_places() -> None:
    sc = _gripped(carry=CarryConfig(place_height=0.04, place_force=4.0))
    sc.run_until(Phase.CARRY, contact=0.0)
    while not sc.ctl._carry.descending:
        sc.tick(contact=0.0)
    out = sc.tick(contact=np.array([0.0, 0.0, 5.0]))  # the table pushes up
    assert out.phase is Phase.PLACE and out.gripper is GripperCommand.OPEN and "touch-down" in out.reason


def test_a_pull_back_opens_at_once_backs_off_and_tracks_again() -> None:
    sc = _gripped()
    for _ in range(int(0.5 / DT)):
        sc.tick(contact=0.0)
    t_pull, out = sc.t, None
    for _ in range(10):
        out = sc.tick(contact=5.0)  # pulling along the approach (+y), away from the robot
        if out.phase is Phase.HAND_BACK:
            break
    assert out is not None and out.phase is Phase.HAND_BACK and out.gripper is GripperCommand.OPEN
    assert out.t - t_pull <= 0.2
    at_open = sc.gripper.copy()
    out = sc.tick(contact=5.0)
    assert out.delta[1] == 0  # the arm stays where it is: the set-point does not run ahead of the gripper
    sc.gripper = sc.gripper + np.array([0.0, 0.002, 0.0])  # the operator's pull drags the gripper 2 mm
    out = sc.tick(contact=5.0)
    assert out.delta[1] == pytest.approx(0.002)  # goes with the pull while the fingers open
    out = sc.run_until(Phase.TRACK, contact=0.0)
    assert sc.gripper[1] < at_open[1] - 0.04  # backed off against the approach
    assert out.gripper is GripperCommand.OPEN


def test_fingers_closed_on_nothing_open_back_off_and_track_again() -> None:
    # the cup slipped out of the fingertips while the operator moved it: no pull reached the wrist (the let-go
    # test is put off, so that the quiet Fz of an empty gripper is not taken for a let-go here)
    sc = _gripped(let_go=LetGoConfig(release_time=100.0))
    at_grip = sc.gripper.copy()

    def empty_tick(empty: bool | None):
        out = sc.ctl.step(sc.t, sc.obj, sc.gripper, BASELINE, gripper_empty=empty)
        sc.gripper = out.setpoint
        sc.t += DT
        return out

    for _ in range(int(1.0 / DT)):  # a gripper that does not report (None) or that holds the cup (False)
        assert empty_tick(None).phase is Phase.IMPEDANCE
        assert empty_tick(False).phase is Phase.IMPEDANCE
    for _ in range(int(0.2 / DT)):  # shorter than lost_grip_time (0.25 s), then a reading on the cup again
        assert empty_tick(True).phase is Phase.IMPEDANCE
    assert empty_tick(False).phase is Phase.IMPEDANCE
    outs = [empty_tick(True) for _ in range(int(0.25 / DT) + 1)]
    gone = next(o for o in outs if o.phase is Phase.HAND_BACK)
    assert gone.transitioned and "closed on nothing" in gone.reason and gone.gripper is GripperCommand.OPEN
    assert gone.t - outs[0].t == pytest.approx(0.25, abs=1e-9)
    out = sc.run_until(Phase.TRACK, contact=0.0)
    assert sc.gripper[1] < at_grip[1] - 0.04 and out.gripper is GripperCommand.OPEN  # backed off, open


def test_a_lost_grip_goes_unnoticed_when_disabled() -> None:
    sc = _gripped(hand_back=HandBackConfig(lost_grip_time=None), let_go=LetGoConfig(release_time=100.0))
    for _ in range(int(2.0 / DT)):
        out = sc.ctl.step(sc.t, sc.obj, sc.gripper, BASELINE, gripper_empty=True)
        sc.t += DT
        assert out.phase is Phase.IMPEDANCE


def _pulled_back(**sub: Any) -> Scene:
    sc = _gripped(**sub)
    for _ in range(int(0.5 / DT)):
        sc.tick(contact=0.0)
    sc.run_until(Phase.HAND_BACK, contact=20.0)
    return sc


def test_the_hand_back_yield_follows_the_measured_gripper_not_its_own_set_point() -> None:
    # an arm that lags (here: one that does not move at all) must not have its set-point run on into the cup
    sc = _pulled_back(hand_back=HandBackConfig(yield_lead=0.004), grasp=GraspConfig(open_time=0.6))
    stalled = sc.gripper.copy()
    led = 0.0
    for _ in range(int(0.4 / DT)):
        out = sc.ctl.step(sc.t, sc.obj, stalled, BASELINE + np.array([0.0, 20.0, 0.0]))
        sc.t += DT
        led += float(out.delta[1])
        assert out.phase is Phase.HAND_BACK
    assert led == pytest.approx(0.004, abs=1e-12)  # the pull asks for 0.1 m/s; the lead stops at yield_lead
    # a gripper that follows gets the yield back at full speed
    moved = stalled + np.array([0.0, 0.01, 0.0])  # now 6 mm ahead of the set-point
    out = sc.ctl.step(sc.t, sc.obj, moved, BASELINE + np.array([0.0, 20.0, 0.0]))
    assert out.delta[1] == pytest.approx(sc.ctl.config.hand_back.yield_max_speed * DT)


def test_the_retreat_starts_once_the_pull_is_gone_and_takes_the_lead_back() -> None:
    sc = _pulled_back(hand_back=HandBackConfig(yield_lead=0.004, free_time=0.1), grasp=GraspConfig(open_time=0.6))
    t0, stalled = sc.t, sc.gripper.copy()
    for _ in range(2):  # the set-point runs 4 mm ahead of a stalled arm
        sc.ctl.step(sc.t, sc.obj, stalled, BASELINE + np.array([0.0, 20.0, 0.0]))
        sc.t += DT
    outs = []
    for _ in range(4):  # the fingers have let go: no force
        outs.append(sc.ctl.step(sc.t, sc.obj, stalled, BASELINE))
        sc.t += DT
    back = [o for o in outs if o.delta[1] < 0]
    assert back, "no retreat after the force was gone"
    assert back[0].delta[1] == pytest.approx(-0.004, abs=1e-12)  # the lead, taken back at once
    assert back[0].t - t0 < 0.6 - 1e-9  # before open_time
    assert back[0].t - outs[0].t == pytest.approx(0.1, abs=1e-9)  # free_time of quiet Fz
    out = sc.run_until(Phase.TRACK, contact=0.0)
    assert out.gripper is GripperCommand.OPEN


def test_without_free_time_the_retreat_waits_for_the_fingers() -> None:
    sc = _pulled_back(hand_back=HandBackConfig(free_time=None), grasp=GraspConfig(open_time=0.6))
    t0 = sc.t - DT
    out = sc.tick(contact=0.0)
    while out.delta[1] >= 0:
        out = sc.tick(contact=0.0)
    assert out.t - t0 >= 0.6 - 1e-9
    # a gripper that reports open ends the wait at once
    sc = _pulled_back(hand_back=HandBackConfig(free_time=None), grasp=GraspConfig(open_time=0.6))
    out = sc.tick(contact=0.0, closed=False)
    out = sc.tick(contact=0.0, closed=False)
    assert out.delta[1] < 0


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (HandBackConfig, {"yield_lead": -0.001}, "yield_lead"),
        (HandBackConfig, {"free_time": -0.1}, "free_time"),
        (HandBackConfig, {"lost_grip_time": -0.1}, "lost_grip_time"),
        (LetGoConfig, {"load_force": -1.0}, "load_force"),
        (LetGoConfig, {"probe_distance": -0.01}, "probe_distance"),
        (LetGoConfig, {"probe_force": 0.0}, "probe_force"),
        (HandBackConfig, {"pull_force": 0.0}, "pull_force"),
        (CarryConfig, {"carry_resist": float("nan")}, "carry_resist"),
        (HandBackConfig, {"yield_damping": 0.0}, "yield_damping"),
    ],
)
def test_let_go_config_validation(cls: type, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)
