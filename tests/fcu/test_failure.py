"""Nothing the numbers do ends the run: the failure detector, flight termination, the tilt
limit, the vehicle's own failures, and random in-range parameter storms."""

from __future__ import annotations

import dataclasses
import math
import random

import pytest

from fcu.control import Actuation
from fcu.emulator import Emulator, ScriptedCommand
from fcu.events import Severity
from fcu.failure import DetectorSettings, FailureAction, FailureCounts, FailureDetector, FailureKind
from fcu.firmware import Firmware
from fcu.gains import default_gain_set
from fcu.laws import AxisMeasurement
from fcu.loop import LoopConfig
from fcu.modes import FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.vehicle import NonlinearVehicle, PaperVehicle
from plant.airframe import load_airframe
from plant.axes import AXES
from plant.errors import SimulationError
from plant.quadcopter import hover_state

DT = 1e-3
DEG = math.pi / 180.0


class CheckedVehicle:
    """A vehicle that asserts every actuation it is given is finite (and counts them)."""

    def __init__(self, inner: PaperVehicle | NonlinearVehicle) -> None:
        self.inner = inner
        self.plant = inner.plant
        self.applied = 0
        self.rests = 0

    def measurements(self):  # type: ignore[no-untyped-def]
        return self.inner.measurements()

    def apply(self, act: Actuation) -> None:
        assert all(math.isfinite(v) for v in act.u), act
        assert act.omega_cmd_radps is None or all(math.isfinite(v) for v in act.omega_cmd_radps), act
        self.applied += 1
        self.inner.apply(act)

    def kinematics(self):  # type: ignore[no-untyped-def]
        return self.inner.kinematics()

    def rest(self) -> None:
        self.rests += 1
        self.inner.rest()


def _firmware(plant: str, **params: float) -> Firmware:
    values = ParamValues.from_gains(default_gain_set(plant), load_airframe()).with_values(params)
    return Firmware(values, plant)


def _emulator(plant: str, script: tuple[ScriptedCommand, ...] = (), *, hover_m: float | None = None,
              **params: float) -> tuple[Emulator, CheckedVehicle]:
    fw = _firmware(plant, **params)
    inner = PaperVehicle(DT) if plant == "paper" else \
        NonlinearVehicle(fw.airframe, DT, None if hover_m is None else hover_state(fw.airframe, z_m=hover_m))
    vehicle = CheckedVehicle(inner)
    return Emulator(fw, LoopConfig(speedup=None), script=script, vehicle=vehicle), vehicle


def _run(emu: Emulator, seconds: float) -> None:
    for _ in range(round(seconds / DT)):
        emu.tick()


def _critical(fw: Firmware) -> list[str]:
    return [e.text for e in fw.drain_events() if e.severity is Severity.CRITICAL]


# ------------------------------------------------------------------ the detector alone
def test_an_attitude_beyond_its_limit_fires_after_its_trigger_time() -> None:
    """Given roll held beyond FD_FAIL_R, the failure fires at FD_FAIL_R_TTRI, not before."""
    det = FailureDetector(DetectorSettings(roll_max_rad=60 * DEG, roll_time_s=0.3))
    for _ in range(299):
        assert det.update(61 * DEG, 0.0, 0.0, 0.0, 0.0, DT) is None
    failure = det.update(61 * DEG, 0.0, 0.0, 0.0, 0.0, DT)
    assert failure is not None and failure.kind is FailureKind.ATTITUDE
    assert failure.text == "roll 61 deg beyond FD_FAIL_R 60 deg for 0.3 s"
    assert det.update(61 * DEG, 0.0, 0.0, 0.0, 0.0, DT) is None  # the timers restart after firing


def test_back_inside_restarts_the_timer_and_zero_disables() -> None:
    det = FailureDetector(DetectorSettings(pitch_time_s=0.1))
    for _ in range(5):
        for _ in range(99):
            assert det.update(0.0, -1.7, 0.0, 0.0, 0.0, DT) is None
        assert det.update(0.0, 0.0, 0.0, 0.0, 0.0, DT) is None  # one tick inside: start again
    fd = DetectorSettings.from_params({"FD_FAIL_R": 0, "FD_FAIL_P": 0, "FD_FAIL_R_TTRI": 0.3,
                                       "FD_FAIL_P_TTRI": 0.3, "FD_FAIL_RATE": 0, "FD_FAIL_RATE_T": 0.3,
                                       "FD_FAIL_ACT": 5}.__getitem__)
    off = FailureDetector(fd)
    assert all(off.update(3.0, 3.0, 100.0, 100.0, 100.0, 0.1) is None for _ in range(100))


def test_a_body_rate_beyond_its_limit_fires_and_nan_counts_as_beyond() -> None:
    det = FailureDetector(DetectorSettings(rate_max_radps=10.0, rate_time_s=0.05))
    fired = [det.update(0.0, 0.0, 0.0, 0.0, -11.0, DT) for _ in range(50)]
    assert fired[:-1] == [None] * 49 and fired[-1] is not None and fired[-1].kind is FailureKind.RATE
    assert "body rate -630 deg/s beyond FD_FAIL_RATE 573 deg/s" in fired[-1].text
    nan = [det.update(math.nan, 0.0, 0.0, 0.0, 0.0, DT) for _ in range(300)]
    assert nan[-1] is not None and nan[-1].kind is FailureKind.ATTITUDE


def test_failure_counts_add_by_kind() -> None:
    counts = FailureCounts().add(FailureKind.RATE).add(FailureKind.RATE).add(FailureKind.VEHICLE)
    assert (counts.rate, counts.vehicle, counts.attitude, counts.total) == (2, 1, 0, 3)


# ------------------------------------------------------- an in-range gain ends nothing
def _paper_offboard_script(roll_rad: float = 0.0, pitch_rad: float = 0.0) -> tuple[ScriptedCommand, ...]:
    return (ScriptedCommand(0.001, lambda fw: fw.arm()),
            ScriptedCommand(0.001, lambda fw: fw.set_attitude_target(roll_rad, pitch_rad, None)),
            ScriptedCommand(0.001, lambda fw: fw.set_mode(FlightMode.OFFBOARD)))


@pytest.mark.parametrize("gain", [1e6, -1000.0])
def test_an_unstable_in_range_gain_is_refused_and_the_loop_runs_on(gain: float) -> None:
    """Given the paper plant armed with a little attitude noise, the documented maximum
    (or -1000) as PD2_R_P is refused with the offending poles, and the vehicle flies on."""
    emu, vehicle = _emulator("paper", _paper_offboard_script())
    fw = emu.firmware
    _run(emu, 0.1)
    assert fw.set_param("SIM_NOISE_ANG", 0.001).accepted
    res = fw.set_param("PD2_R_P", gain)
    assert not res.accepted and res.value == fw.params.get("PD2_R_P") != gain
    assert res.reason.startswith("PD2_R_P: refused, closed loop unstable on roll: poles ")
    assert res.reason.endswith("(|z| > 1)")
    for _ in range(3000):
        fw.set_attitude_target(0.0, 0.0, None)
        emu.tick()
    assert fw.state is VehicleState.AIRBORNE and fw.failures.total == 0
    assert abs(emu.snapshot.roll_rad) < 0.05 and vehicle.applied == 3100


@pytest.mark.parametrize(("gain", "within_s"), [(1e6, 0.05), (-1000.0, 0.5)])
def test_with_the_check_off_an_unstable_gain_is_a_flight_termination(gain: float, within_s: float) -> None:
    """Given FCU_STAB_CHK 0, the unstable gain is flown: the failure detector terminates the
    flight (CRITICAL STATUSTEXT, counted), the paper vehicle is put at rest, ticks go on and
    the vehicle never receives a non-finite input."""
    emu, vehicle = _emulator("paper", FCU_STAB_CHK=0)
    fw = emu.firmware
    emu.tick()
    fw.arm()
    _run(emu, 0.1)
    assert fw.set_param("SIM_NOISE_ANG", 0.001).accepted and fw.set_param("PD2_R_P", gain).accepted
    t_set = emu.t_s
    while fw.state.armed and emu.t_s - t_set < 2.0:
        emu.tick()
        assert math.isfinite(emu.snapshot.roll_rad)
    assert fw.state is VehicleState.DISARMED and emu.t_s - t_set < within_s
    assert fw.failures.total == 1 and vehicle.rests == 1
    texts = _critical(fw)
    assert len(texts) == 1 and texts[0].startswith("failure: ")
    assert "flight termination, motors off" in texts[0]
    _run(emu, 1.0)  # the loop keeps answering, the vehicle at rest at the origin
    assert emu.snapshot.roll_rad == 0.0 and emu.snapshot.u == (0.0, 0.0, 0.0, 0.0)
    assert fw.set_param("PD2_R_P", 10.0).accepted and fw.arm()[1] == ""


def test_nonlinear_tumble_in_hold_is_terminated_and_the_vehicle_crashes_to_rest() -> None:
    """Given the nonlinear vehicle in HOLD at 3 m with the check off, PD2_R_P 1e6 tumbles it:
    the rate limit terminates the flight within half a second, it falls and rests on the ground."""
    emu, _ = _emulator("nonlinear", hover_m=3.0, FCU_STAB_CHK=0)
    fw = emu.firmware
    emu.tick()
    fw.arm()
    fw.set_mode(FlightMode.AUTO_LOITER)
    _run(emu, 0.2)
    assert fw.set_param("SIM_NOISE_ANG", 0.001).accepted and fw.set_param("PD2_R_P", 1e6).accepted
    t_set = emu.t_s
    while fw.state.armed and emu.t_s - t_set < 3.0:
        emu.tick()
    assert fw.state is VehicleState.DISARMED and emu.t_s - t_set < 0.7
    assert fw.failures.rate + fw.failures.attitude == 1
    _run(emu, 3.0)
    snap = emu.snapshot
    assert snap.z_m == 0.0 and snap.roll_rate_radps == snap.pitch_rate_radps == 0.0


def test_the_nonlinear_default_refuses_the_same_gain() -> None:
    fw = _firmware("nonlinear")
    res = fw.set_param("PD2_R_P", 1e6)
    assert not res.accepted and "closed loop unstable on roll" in res.reason


def test_fd_fail_act_land_lands_then_a_second_failure_terminates() -> None:
    """Given FD_FAIL_ACT 3, an attitude failure switches to LAND; the loop, still unstable,
    fails again while landing, which terminates."""
    emu, _ = _emulator("paper", FCU_STAB_CHK=0, FD_FAIL_ACT=3)
    fw = emu.firmware
    emu.tick()
    fw.arm()
    assert fw.set_param("SIM_NOISE_ANG", 0.001).accepted and fw.set_param("PD2_R_P", 1000.0).accepted
    modes = []
    for _ in range(5000):
        emu.tick()
        modes.append(fw.mode)
        if not fw.state.armed:
            break
    texts = _critical(fw)
    assert texts[0].endswith(": LAND") and FlightMode.AUTO_LAND in modes
    assert "flight termination" in texts[-1] and fw.state is VehicleState.DISARMED


def test_fd_fail_act_warn_only_reports() -> None:
    fw = _firmware("paper", FD_FAIL_ACT=0)
    fw.arm()
    meas = {a: AxisMeasurement(m.y, m.x, m.rate) for a, m in PaperVehicle(DT).measurements().items()}
    tilted = dict(meas, roll=AxisMeasurement(1.7, meas["roll"].x, 0.0))
    for _ in range(400):
        act = fw.tick(tilted, DT)
    assert fw.state is VehicleState.AIRBORNE and fw.failures.attitude == 1 and math.isfinite(act.u[0])
    assert _critical(fw) == ["failure: roll 97 deg beyond FD_FAIL_R 90 deg for 0.3 s: "
                             "warning only (FD_FAIL_ACT 0)"]


def test_a_failure_on_the_ground_disarms() -> None:
    """Given the nonlinear firmware armed on the ground, a roll beyond FD_FAIL_R disarms it."""
    fw = _firmware("nonlinear")
    assert fw.arm()[0] == 0 and fw.state is VehicleState.ARMED
    meas: dict[str, AxisMeasurement] = {
        a: AxisMeasurement(1.7 if a == "roll" else 0.0, (1.7 if a == "roll" else 0.0, 0.0), 0.0)
        for a in AXES}
    for _ in range(400):
        fw.tick(meas, DT)
    assert fw.state is VehicleState.DISARMED and fw.failures.attitude == 1
    assert _critical(fw)[0].endswith(": disarmed on the ground")


def test_a_non_finite_law_output_never_reaches_the_vehicle() -> None:
    """Given a measurement that makes the law's output overflow, motors go off at once."""
    fw = _firmware("paper", FCU_STAB_CHK=0)
    fw.arm()
    big = {a: AxisMeasurement(m.y, m.x, m.rate) for a, m in PaperVehicle(DT).measurements().items()}
    big["roll"] = AxisMeasurement(0.0, (1e300, 0.0, 0.0), 0.0)
    act = fw.tick(big, DT)
    assert act.u == (0.0, 0.0, 0.0, 0.0) and fw.state is VehicleState.DISARMED and fw.failures.numeric == 1
    assert fw.vehicle_rest_due


class _FailingVehicle(CheckedVehicle):
    def __init__(self, inner: PaperVehicle | NonlinearVehicle, fail_at: int) -> None:
        super().__init__(inner)
        self.fail_at = fail_at

    def apply(self, act: Actuation) -> None:
        super().apply(act)
        if self.applied == self.fail_at:
            raise SimulationError("Quadcopter.step: state became non-finite at t = 0.5 s: [nan, ...]")


@pytest.mark.parametrize("plant", ["paper", "nonlinear"])
def test_a_vehicle_that_raises_is_reported_reset_and_the_loop_goes_on(plant: str) -> None:
    fw = _firmware(plant)
    inner = PaperVehicle(DT) if plant == "paper" else NonlinearVehicle(fw.airframe, DT,
                                                                         hover_state(fw.airframe, z_m=2.0))
    vehicle = _FailingVehicle(inner, fail_at=500)
    emu = Emulator(fw, LoopConfig(speedup=None), vehicle=vehicle,
                   script=(ScriptedCommand(0.0, lambda f: f.arm()),))
    _run(emu, 1.0)
    assert vehicle.applied == 1000 and vehicle.rests == 1
    assert fw.state is VehicleState.DISARMED and fw.failures.vehicle == 1
    assert _critical(fw) == ["failure: vehicle (Quadcopter.step: state became non-finite at t = 0.5 s: "
                             "[nan, ...]): flight termination, vehicle reset"]
    snap = emu.snapshot
    assert (snap.z_m, snap.roll_rad, snap.vz_mps) == (0.0, 0.0, 0.0)


def test_a_long_vehicle_error_is_quoted_short() -> None:
    fw = _firmware("nonlinear")
    fw.vehicle_failed("Quadcopter.step: state became non-finite at t = 1 s: [" + ", ".join(["1e308"] * 16))
    (text,) = _critical(fw)
    assert len(text) < 200 and "...): flight termination, vehicle reset" in text


# ------------------------------------------------------------------------ tilt limit
@pytest.mark.parametrize(("roll_deg", "pitch_deg"), [(170.0, 0.0), (0.0, 90.0), (-60.0, 80.0)])
def test_offboard_tilt_beyond_mpc_tiltmax_air_is_limited(roll_deg: float, pitch_deg: float) -> None:
    """Given OFFBOARD roll 170 deg or pitch 90 deg, the target is scaled to MPC_TILTMAX_AIR
    (60 deg) in the same direction, counted, reported once per second; nothing fails."""
    emu, _ = _emulator("paper", _paper_offboard_script(roll_deg * DEG, pitch_deg * DEG))
    fw = emu.firmware
    for _ in range(3000):
        fw.set_attitude_target(roll_deg * DEG, pitch_deg * DEG, None)
        emu.tick()
    r, p = fw.setpoint[0], fw.setpoint[1]
    assert math.hypot(r, p) == pytest.approx(60 * DEG) and math.atan2(p, r) == pytest.approx(
        math.atan2(pitch_deg, roll_deg))
    assert fw.tilt_limited == 3001 and fw.failures.total == 0 and fw.mode is FlightMode.OFFBOARD
    warnings = [e.text for e in fw.drain_events() if "MPC_TILTMAX_AIR" in e.text]
    tilt = math.hypot(roll_deg, pitch_deg)
    assert len(warnings) == 3
    assert warnings[0] == f"attitude target tilt {tilt:.0f} deg limited to MPC_TILTMAX_AIR 60 deg"
    assert math.hypot(emu.snapshot.roll_rad, emu.snapshot.pitch_rad) < 66 * DEG


def test_the_tilt_limit_is_a_parameter() -> None:
    fw = _firmware("paper", MPC_TILTMAX_AIR=30.0)
    assert fw.set_attitude_target(0.3, 0.4, None) and fw.tilt_limited == 0  # 28.6 deg: kept
    assert fw.set_attitude_target(0.0, 1.0, None) and fw.tilt_limited == 1
    assert fw._offboard_att is not None and fw._offboard_att[1] == pytest.approx(30 * DEG)


# ------------------------------------------------------------------ parameter storms
def _random_value(spec: object, rng: random.Random) -> float | int:
    lo, hi = float(spec.min), float(spec.max)  # type: ignore[attr-defined]
    if spec.values:  # type: ignore[attr-defined]
        return rng.choice([v for v, _ in spec.values])  # type: ignore[attr-defined]
    if spec.kind == "INT32":  # type: ignore[attr-defined]
        return rng.randint(int(lo), int(hi))
    pick = rng.random()
    if pick < 0.15:
        return rng.choice((lo, hi))
    if pick < 0.6 or (lo >= 0.0 and hi <= 1.0):
        return rng.uniform(lo, hi)
    # Log-uniform magnitude within the range, so small gains are drawn as often as huge ones.
    top = max(abs(lo), abs(hi))
    small = max(min(abs(lo), abs(hi)), top * 1e-9, 1e-12)
    value = math.copysign(10.0 ** rng.uniform(math.log10(small), math.log10(top)), rng.choice((-1.0, 1.0)))
    return min(max(value, lo), hi)


@pytest.mark.parametrize("plant", ["paper", "nonlinear"])
def test_a_random_in_range_param_set_storm_never_ends_the_loop(plant: str) -> None:
    """Given 2 000 random in-range PARAM_SETs (one every other tick, any parameter) while
    armed and flying, re-arming after each failsafe: nothing raises, every tick runs and
    the vehicle never receives a non-finite input."""
    rng = random.Random(11)
    emu, vehicle = _emulator(plant, hover_m=2.0 if plant == "nonlinear" else None)
    fw = emu.firmware
    specs = list(fw.params.table)
    accepted = ticks = 0
    for k in range(4000):
        if not fw.state.armed and k % 100 == 0:
            fw.arm(force=True)
            fw.set_attitude_target(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), None)
            fw.set_mode(FlightMode.OFFBOARD)
        if k % 2 == 0:
            spec = rng.choice(specs)
            res = fw.set_param(spec.name, _random_value(spec, rng))
            accepted += res.accepted
            assert res.accepted or res.reason
        if k % 20 == 0:
            fw.set_attitude_target(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-3.0, 3.0))
        emu.tick()
        ticks += 1
    assert ticks == 4000 and vehicle.applied == 4000 and accepted > 200
    snap = emu.snapshot
    assert all(math.isfinite(v) for v in (snap.roll_rad, snap.pitch_rad, snap.yaw_rad, snap.z_m, *snap.u))


def test_the_counts_are_a_frozen_record() -> None:
    fw = _firmware("paper")
    with pytest.raises(dataclasses.FrozenInstanceError):
        fw.failures.rate = 3  # type: ignore[misc]
    assert FailureAction(5) is FailureAction.TERMINATE
