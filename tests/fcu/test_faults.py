"""Failure injection: every unit and type has its effect, the firmware its failsafe, a scenario
flies the same twice, and the offline rig flies it as the emulator does.

Effects are checked on :class:`fcu.faults.FaultInjector` against a known truth signal
(every type on every unit), then in flight through the emulator (each fault changes the
flight; each ``off`` its failsafe, as PX4's, with its STATUSTEXT event).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fcu.control import Actuation, build_core
from fcu.emulator import Emulator, ScriptedCommand
from fcu.faults import (
    DELAY_S,
    GARBAGE_RANGE,
    IMPLEMENTED_UNITS,
    MOTORS,
    RECORDED_UNITS,
    WRONG_OFFSET,
    FailureType,
    FailureUnit,
    Fault,
    FaultInjector,
    ScheduledFault,
    load_scenario,
    parse_scenario,
    unsupported,
)
from fcu.firmware import Firmware
from fcu.gains import default_gain_set, load_gain_set
from fcu.laws import AxisMeasurement, Law, Measurement
from fcu.loop import LoopConfig
from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.profile import profile_for
from fcu.rig import fly
from fcu.setpoints import Sticks
from fcu.vehicle import NonlinearVehicle
from plant.airframe import load_airframe
from plant.axes import AXES, PlantKind
from plant.errors import ConfigError
from plant.quadcopter import hover_state
from plant.state import QuadState

DT = 1e-3
AF = load_airframe()
REPO = Path(__file__).resolve().parents[2]
SENSOR_FIELDS = {FailureUnit.GYRO: 3, FailureUnit.ACCEL: 2, FailureUnit.MAG: 1, FailureUnit.BARO: 1}
TYPES = [t for t in FailureType if t is not FailureType.OK]


# ---------------------------------------------------------------------- the injector
def _truth(t: float) -> dict[str, Measurement]:
    """A measurement that changes every tick (angles rad, z m, rates)."""
    return {a: AxisMeasurement(0.1 * (k + 1) * math.sin(3 * t + k), (), 0.2 * math.cos(2 * t + k) + k)
            for k, a in enumerate(AXES)}


def _fields(unit: FailureUnit, meas: dict[str, Measurement]) -> tuple[float, ...]:
    r, p, y, z = (meas[a] for a in AXES)
    return {FailureUnit.GYRO: (r.rate, p.rate, y.rate), FailureUnit.ACCEL: (r.y, p.y),
            FailureUnit.MAG: (y.y,), FailureUnit.BARO: (z.y,)}[unit]


def _run_sensor(unit: FailureUnit, ftype: FailureType, seed: int = 0
                ) -> tuple[list[tuple[float, ...]], list[tuple[float, ...]], FaultInjector]:
    """1.2 s of ticks; the fault from 0.2 s, ok from 1.0 s; (truths, readings) from 0.2 s on."""
    inj = FaultInjector(seed, [ScheduledFault(0.2, Fault(unit, ftype)),
                               ScheduledFault(1.0, Fault(unit, FailureType.OK))])
    truths, reads = [], []
    for k in range(1200):
        t = k * DT
        truth = _truth(t)
        if t >= inj.next_s:
            inj.advance(t)
        out = inj.sensors(truth, t)
        if k >= 200:
            truths.append(_fields(unit, truth))
            reads.append(_fields(unit, dict(out)))
        if k == 500 and ftype is FailureType.OFF:
            assert inj.lost == {unit}
    return truths, reads, inj


def _check(ftype: FailureType, truths: list[tuple[float, ...]], reads: list[tuple[float, ...]],
           offset: tuple[float, ...], bound: tuple[float, ...]) -> None:
    """The readings of one fault (ticks 0.2..1.2 s: under it for 0.8 s, then ok)."""
    under, after = slice(0, 800), slice(800, None)
    t_under, r_under = truths[under], reads[under]
    assert reads[after] == truths[after], "ok clears the fault"
    if ftype in (FailureType.OFF, FailureType.STUCK):
        assert set(r_under) == {t_under[0]}
    elif ftype is FailureType.WRONG:
        assert all(np.allclose(np.subtract(r, t), offset) for r, t in zip(r_under, t_under, strict=True))
    elif ftype is FailureType.GARBAGE:
        assert all(abs(v) <= b for r in r_under for v, b in zip(r, bound, strict=True))
        assert len(set(r_under)) == len(r_under)  # new random values every tick
        assert np.std(np.array(r_under)) > 5 * np.std(np.array(t_under))
    elif ftype is FailureType.SLOW:
        assert len(set(r_under)) == 8  # a new value every 0.1 s
        assert r_under[0] == t_under[0] and r_under[100] == t_under[100] and r_under[50] == t_under[0]
    elif ftype is FailureType.DELAYED:
        lag = round(DELAY_S / DT)
        assert r_under[lag:] == t_under[:-lag] and set(r_under[:lag]) == {t_under[0]}
    else:  # INTERMITTENT: some windows pass, some hold
        same = [r == t for r, t in zip(r_under, t_under, strict=True)]
        assert 100 <= sum(same) <= 700


@pytest.mark.parametrize("ftype", TYPES, ids=lambda t: t.label)
@pytest.mark.parametrize("unit", list(SENSOR_FIELDS), ids=lambda u: u.label)
def test_each_sensor_fault_acts_on_its_readings_only(unit: FailureUnit, ftype: FailureType) -> None:
    truths, reads, _ = _run_sensor(unit, ftype)
    bound = GARBAGE_RANGE[unit]
    _check(ftype, truths, reads, WRONG_OFFSET[unit], bound)
    others = [u for u in SENSOR_FIELDS if u is not unit]
    inj = FaultInjector(0)
    inj.inject(Fault(unit, ftype), 0.0)
    for k in range(300):
        truth = _truth(k * DT)
        out = dict(inj.sensors(truth, k * DT))
        for u in others:
            assert _fields(u, out) == _fields(u, truth)


def test_random_faults_repeat_for_a_seed_and_differ_between_seeds() -> None:
    _, a, _ = _run_sensor(FailureUnit.GYRO, FailureType.GARBAGE, seed=3)
    _, b, _ = _run_sensor(FailureUnit.GYRO, FailureType.GARBAGE, seed=3)
    _, c, _ = _run_sensor(FailureUnit.GYRO, FailureType.GARBAGE, seed=4)
    assert a == b and a != c
    _, a, _ = _run_sensor(FailureUnit.BARO, FailureType.INTERMITTENT, seed=3)
    _, b, _ = _run_sensor(FailureUnit.BARO, FailureType.INTERMITTENT, seed=3)
    _, c, _ = _run_sensor(FailureUnit.BARO, FailureType.INTERMITTENT, seed=5)
    assert a == b and a != c


@pytest.mark.parametrize("ftype", TYPES, ids=lambda t: t.label)
def test_each_gps_fault_acts_on_the_position(ftype: FailureType) -> None:
    inj = FaultInjector(1, [ScheduledFault(0.2, Fault(FailureUnit.GPS, ftype)),
                            ScheduledFault(1.0, Fault(FailureUnit.GPS, FailureType.OK))])
    truths, reads = [], []
    for k in range(1200):
        t = k * DT
        s = QuadState(x_m=10 * math.sin(t), y_m=t * t, z_m=3.0, vx_mps=10 * math.cos(t), vy_mps=2 * t)
        if t >= inj.next_s:
            inj.advance(t)
        out = inj.position(s, t)
        assert out.z_m == s.z_m
        if k >= 200:
            truths.append((s.x_m, s.y_m, s.vx_mps, s.vy_mps))
            reads.append((out.x_m, out.y_m, out.vx_mps, out.vy_mps))
    _check(ftype, truths, reads, WRONG_OFFSET[FailureUnit.GPS], GARBAGE_RANGE[FailureUnit.GPS])


@pytest.mark.parametrize("ftype", TYPES, ids=lambda t: t.label)
def test_each_motor_fault_acts_on_its_rotor_command(ftype: FailureType) -> None:
    """Motor 2 faulty, the others untouched; ``wrong`` keeps the given fraction of the thrust."""
    top = AF.omega_max_radps
    inj = FaultInjector(2, [ScheduledFault(0.2, Fault(FailureUnit.MOTOR, ftype, 2,
                                                      0.64 if ftype is FailureType.WRONG else None)),
                            ScheduledFault(1.0, Fault(FailureUnit.MOTOR, FailureType.OK, 2))],
                        omega_max_radps=top)
    truths, reads = [], []
    for k in range(1200):
        t = k * DT
        w = tuple(400.0 + 50 * math.sin(5 * t + i) for i in range(MOTORS))
        if t >= inj.next_s:
            inj.advance(t)
        act = inj.motors(Actuation((0.0,) * 4, w, False), t)  # type: ignore[arg-type]
        assert act.omega_cmd_radps is not None
        got = act.omega_cmd_radps
        assert got[0] == w[0] and got[2] == w[2] and got[3] == w[3]
        if k >= 200:
            truths.append((w[1],))
            reads.append((got[1],))
    under = reads[:800]
    if ftype is FailureType.OFF:
        assert set(under) == {(0.0,)} and reads[800:] == truths[800:]
    elif ftype is FailureType.WRONG:  # thrust ∝ Ω²: 64 % of the thrust is 80 % of the speed
        assert np.allclose(np.array(under), 0.8 * np.array(truths[:800])) and reads[800:] == truths[800:]
    elif ftype is FailureType.INTERMITTENT:
        off = sum(r == (0.0,) for r in under)
        assert 100 <= off <= 700 and all(r in ((0.0,), t) for r, t in zip(under, truths[:800], strict=True))
    else:
        _check(ftype, truths, reads, (0.0,), (top,))


def test_motor_instance_0_is_every_motor_and_ok_0_clears_them_all() -> None:
    inj = FaultInjector()
    inj.inject(Fault(FailureUnit.MOTOR, FailureType.OFF, 0), 0.0)
    act = inj.motors(Actuation((0.0,) * 4, (300.0,) * 4, False), 0.0)  # type: ignore[arg-type]
    assert act.omega_cmd_radps == (0.0,) * 4
    inj.inject(Fault(FailureUnit.MOTOR, FailureType.OK, 0), 0.1)
    assert not inj.motor_faults and inj.next_s == math.inf


def test_the_units_in_force_are_flags_for_the_loop_record() -> None:
    inj = FaultInjector()
    assert inj.units_mask == 0
    inj.inject(Fault(FailureUnit.MOTOR, FailureType.WRONG, 2), 0.0)
    inj.inject(Fault(FailureUnit.BARO, FailureType.STUCK), 0.0)
    assert inj.units_mask == (1 << RECORDED_UNITS.index(FailureUnit.MOTOR)) | 8 == 40
    inj.inject(Fault(FailureUnit.MOTOR, FailureType.OK, 2), 0.1)
    assert inj.units_mask == 8
    assert len(RECORDED_UNITS) <= 8 and set(RECORDED_UNITS) == IMPLEMENTED_UNITS  # one uint8_t holds them


def test_the_link_fault_is_down_off_and_in_lost_windows() -> None:
    inj = FaultInjector(0)
    assert not inj.link_down(0.0)
    inj.inject(Fault(FailureUnit.MAVLINK_SIGNAL, FailureType.OFF), 0.0)
    assert inj.link and inj.link_down(5.0)
    inj.inject(Fault(FailureUnit.MAVLINK_SIGNAL, FailureType.INTERMITTENT), 0.0)
    downs = [inj.link_down(k * 0.01) for k in range(1000)]
    assert 100 < sum(downs) < 900
    assert [inj.link_down(k * 0.01) for k in range(999, -1, -1)] == downs[::-1]  # a function of the time
    inj.inject(Fault(FailureUnit.MAVLINK_SIGNAL, FailureType.OK), 10.0)
    assert not inj.link and not inj.link_down(10.0)


def test_what_is_not_simulated_is_unsupported() -> None:
    assert unsupported(Fault(FailureUnit.BATTERY, FailureType.OFF))
    assert unsupported(Fault(FailureUnit.OPTICAL_FLOW, FailureType.OFF))
    assert unsupported(Fault(FailureUnit.MOTOR, FailureType.OFF, 1), motors=False)
    assert unsupported(Fault(FailureUnit.MOTOR, FailureType.OFF, 5))
    assert unsupported(Fault(FailureUnit.GPS, FailureType.OFF), position=False)
    assert unsupported(Fault(FailureUnit.GYRO, FailureType.OFF, 2))
    assert unsupported(Fault(FailureUnit.MAVLINK_SIGNAL, FailureType.STUCK))
    assert unsupported(Fault(FailureUnit.GYRO, FailureType.WRONG, 0, 0.5))
    assert not unsupported(Fault(FailureUnit.MOTOR, FailureType.WRONG, 4, 0.3))
    assert not unsupported(Fault(FailureUnit.BARO, FailureType.DELAYED, 1), motors=False, position=False)


# ---------------------------------------------------------------------- scenarios
def test_a_scenario_file_is_read_in_time_order(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("faults:\n  - {at: 5, unit: gps, type: ok}\n"
                 "  - {at: 2.5, unit: Motor, type: wrong, instance: 1, thrust: 0.7}\n"
                 "  - {at: 0, unit: mavlink_signal, type: intermittent}\n")
    s = load_scenario(f)
    assert [x.t_s for x in s] == [0.0, 2.5, 5.0]
    assert s[1].fault == Fault(FailureUnit.MOTOR, FailureType.WRONG, 1, 0.7)
    assert parse_scenario({"faults": []}, "x") == ()


@pytest.mark.parametrize(("text", "why"), [
    ("faults: [\n", "not valid YAML"),
    ("- 1\n", "mapping at the top level"),
    ("fault: []\n", "unknown key(s) fault"),
    ("faults: {at: 1}\n", "'faults' must be a list"),
    ("faults: [3]\n", "faults[0]: expected a mapping"),
    ("faults: [{at: 1, unit: gps}]\n", "faults[0]: missing 'type'"),
    ("faults: [{at: -1, unit: gps, type: off}]\n", "'at' must be a time >= 0 s"),
    ("faults: [{at: .nan, unit: gps, type: off}]\n", "'at' must be a time >= 0 s"),
    ("faults: [{at: 1, unit: gpz, type: off}]\n", "unknown unit 'gpz'"),
    ("faults: [{at: 1, unit: gps, type: broken}]\n", "unknown type 'broken'"),
    ("faults: [{at: 1, unit: gps, type: off, when: 2}]\n", "unknown key(s) when"),
    ("faults: [{at: 1, unit: motor, type: off, instance: -1}]\n", "'instance' must be an integer"),
    ("faults: [{at: 1, unit: motor, type: off, instance: 9}]\n", "motors 1..4"),
    ("faults: [{at: 1, unit: motor, type: wrong, thrust: 2}]\n", "a fraction in [0, 1]"),
    ("faults: [{at: 1, unit: battery, type: off}]\n", "battery is not simulated"),
])
def test_a_bad_scenario_is_one_line_naming_the_file_and_entry(tmp_path: Path, text: str, why: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_scenario(f)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(f)) and why in msg, msg


def test_fcu_refuses_a_bad_scenario_with_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("faults: [{at: -2, unit: gps, type: off}]\n")
    motor = tmp_path / "motor.yaml"
    motor.write_text("faults: [{at: 1, unit: motor, type: off, instance: 1}]\n")
    for plant, path, why in (("nonlinear", bad, "'at' must be a time"), ("paper", motor, "no motors"),
                             ("nonlinear", tmp_path / "missing.yaml", "cannot read")):
        proc = subprocess.run([sys.executable, "-m", "fcu", "--plant", plant, "--faults", str(path),
                               "--mavlink", "none", "--duration", "0.01"], cwd=REPO, capture_output=True,
                              text=True, timeout=120, check=False)
        assert proc.returncode == 2 and why in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


# ---------------------------------------------------------------------- in flight
def _hover(plant: str = "nonlinear", faults: tuple[ScheduledFault, ...] = (), seed: int = 0,
           **params: float) -> Emulator:
    """Armed in the air (the nonlinear plant in hover at 5 m), in HOLD on the nonlinear plant."""
    values = ParamValues.from_gains(default_gain_set(plant), AF).with_values({"SYS_FAILURE_EN": 1, **params})
    fw = Firmware(values, plant)
    vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=5.0)) if plant == "nonlinear" else None
    emu = Emulator(fw, LoopConfig(speedup=None), vehicle=vehicle, faults=faults, seed=seed)
    emu.tick()
    assert fw.arm()[0] is CommandResult.ACCEPTED
    if plant == "nonlinear":
        assert fw.set_mode(FlightMode.AUTO_LOITER)[0] is CommandResult.ACCEPTED
    _fly(emu, 0.5)
    return emu


_TAKEN_OFF: list[Emulator] = []


def _airborne(**params: float) -> Emulator:
    """The nonlinear vehicle taken off from the ground to 5 m, in HOLD (a copy of one flight)."""
    if not _TAKEN_OFF:
        values = ParamValues.from_gains(default_gain_set("nonlinear"), AF).with_value("SYS_FAILURE_EN", 1)
        emu = Emulator(Firmware(values, "nonlinear"), LoopConfig(speedup=None))
        emu.tick()
        fw = emu.firmware
        assert fw.arm()[0] is CommandResult.ACCEPTED and fw.takeoff(5.0)[0] is CommandResult.ACCEPTED
        _fly(emu, 30.0, until=lambda: fw.mode is FlightMode.AUTO_LOITER)
        _fly(emu, 1.0)
        fw.drain_events()
        _TAKEN_OFF.append(emu)
    emu = copy.deepcopy(_TAKEN_OFF[0])
    for name, value in params.items():
        assert emu.firmware.set_param(name, value).accepted
    return emu


def _fly(emu: Emulator, seconds: float, until: object = None) -> list[QuadState]:
    states = []
    for _ in range(round(seconds / DT)):
        emu.tick()
        states.append(emu.vehicle.kinematics())
        if callable(until) and until():
            break
    return states


def _texts(emu: Emulator) -> list[str]:
    return [e.text for e in emu.firmware.drain_events()]


def test_inject_failure_is_denied_while_sys_failure_en_is_0() -> None:
    emu = _airborne(SYS_FAILURE_EN=0)
    fw = emu.firmware
    result, _ = fw.inject_failure(FailureUnit.GPS, FailureType.OFF, 0)
    assert result is CommandResult.DENIED and not fw.faults.active
    assert any("SYS_FAILURE_EN is 0" in t for t in _texts(emu))
    assert fw.set_param("SYS_FAILURE_EN", 1).accepted
    assert fw.inject_failure(FailureUnit.GPS, FailureType.OFF, 0)[0] is CommandResult.ACCEPTED
    assert fw.faults.active == (Fault(FailureUnit.GPS, FailureType.OFF, 1),)
    assert fw.inject_failure(FailureUnit.BATTERY, FailureType.OFF, 0)[0] is CommandResult.UNSUPPORTED
    assert fw.inject_failure(77, FailureType.OFF, 0)[0] is CommandResult.UNSUPPORTED
    paper = _hover("paper").firmware
    assert paper.inject_failure(FailureUnit.MOTOR, FailureType.OFF, 1)[0] is CommandResult.UNSUPPORTED
    assert paper.inject_failure(FailureUnit.GPS, FailureType.OFF, 0)[0] is CommandResult.UNSUPPORTED
    assert paper.inject_failure(FailureUnit.GYRO, FailureType.STUCK, 0)[0] is CommandResult.ACCEPTED


@pytest.mark.parametrize("ftype", TYPES, ids=lambda t: t.label)
@pytest.mark.parametrize("unit", [*SENSOR_FIELDS, FailureUnit.GPS, FailureUnit.MOTOR], ids=lambda u: u.label)
def test_each_fault_changes_the_flight(unit: FailureUnit, ftype: FailureType) -> None:
    """A second with the fault differs from the same second without it (the vehicle
    recovering in HOLD from a tumble and a drift, so that every reading moves)."""
    def emulator() -> Emulator:
        values = ParamValues.from_gains(default_gain_set("nonlinear"), AF).with_value("SYS_FAILURE_EN", 1)
        fw = Firmware(values, "nonlinear")
        start = dataclasses.replace(hover_state(AF, z_m=5.0), roll_rad=0.2, pitch_rad=-0.1, yaw_rad=0.3,
                                    yaw_rate_radps=0.5, vx_mps=1.0, vy_mps=-1.0, vz_mps=0.5)
        emu = Emulator(fw, LoopConfig(speedup=None), vehicle=NonlinearVehicle(AF, DT, start))
        emu.tick()
        assert fw.arm(force=True)[0] is CommandResult.ACCEPTED
        assert fw.set_mode(FlightMode.AUTO_LOITER)[0] is CommandResult.ACCEPTED
        return emu

    base = _fly(emulator(), 1.0)
    emu = emulator()
    inst = 1 if unit is FailureUnit.MOTOR else 0
    assert emu.firmware.inject_failure(unit, ftype, inst)[0] is CommandResult.ACCEPTED
    assert any(f"failure injected: {unit.label}" in t for t in _texts(emu))
    faulty = _fly(emu, 1.0)
    assert faulty != base


def test_a_lost_gyro_in_the_air_terminates_the_flight() -> None:
    emu = _airborne()
    fw = emu.firmware
    fw.inject_failure(FailureUnit.GYRO, FailureType.OFF, 0)
    texts = _texts(emu)
    assert "gyro lost: no attitude estimate: flight termination" in texts
    assert fw.state is VehicleState.DISARMED
    _fly(emu, 0.1)
    assert fw.last.omega_cmd_radps == (0.0,) * 4


def test_a_lost_accelerometer_on_the_ground_disarms() -> None:
    values = ParamValues.from_gains(default_gain_set("nonlinear"), AF).with_value("SYS_FAILURE_EN", 1)
    emu = Emulator(Firmware(values, "nonlinear"), LoopConfig(speedup=None))
    emu.tick()
    fw = emu.firmware
    assert fw.arm()[0] is CommandResult.ACCEPTED and fw.state is VehicleState.ARMED
    fw.inject_failure(FailureUnit.ACCEL, FailureType.OFF, 0)
    assert fw.state is VehicleState.DISARMED and "accel lost: disarmed" in _texts(emu)


def test_a_lost_baro_in_hold_descends_on_the_climb_rate_and_disarms_on_the_ground() -> None:
    emu = _airborne()
    fw = emu.firmware
    fw.inject_failure(FailureUnit.BARO, FailureType.OFF, 0)
    assert fw.mode is FlightMode.AUTO_LAND
    assert "baro lost: no altitude: LAND (descend on the climb rate)" in _texts(emu)
    states = _fly(emu, 30.0, until=lambda: fw.state is VehicleState.DISARMED)
    assert fw.state is VehicleState.DISARMED, states[-1]
    speeds = [-s.vz_mps for s in states[3000:]]
    land = float(fw.params.get("MPC_LAND_SPEED"))
    assert abs(float(np.median([v for v in speeds if v > 0.1])) - land) < 0.15 * land
    assert states[-1].z_m < 0.05 and abs(states[-1].roll_rad) < 0.05


def test_a_lost_baro_on_a_paper_plant_terminates() -> None:
    emu = _hover("paper")
    emu.firmware.inject_failure(FailureUnit.BARO, FailureType.OFF, 0)
    assert "baro lost: no altitude: flight termination" in _texts(emu)
    assert emu.firmware.state is VehicleState.DISARMED


def test_a_lost_gps_in_hold_lands_level_and_in_posctl_falls_back_to_altctl() -> None:
    emu = _airborne()
    fw = emu.firmware
    fw.inject_failure(FailureUnit.GPS, FailureType.OFF, 0)
    assert fw.mode is FlightMode.AUTO_LAND and "GPS lost: no position: LAND (descend level)" in _texts(emu)
    states = _fly(emu, 25.0, until=lambda: fw.state is VehicleState.DISARMED)
    assert fw.state is VehicleState.DISARMED
    assert max(abs(s.roll_rad) + abs(s.pitch_rad) for s in states[200:]) < 0.02
    emu = _airborne()
    fw = emu.firmware
    fw.manual_control(Sticks(0.0, 0.0, 0.5, 0.0))
    assert fw.set_mode(FlightMode.POSCTL)[0] is CommandResult.ACCEPTED
    fw.inject_failure(FailureUnit.GPS, FailureType.OFF, 0)
    assert fw.mode is FlightMode.ALTCTL and "GPS lost: no position: ALTCTL" in _texts(emu)


def test_a_lost_mag_warns_and_a_stopped_motor_is_caught_by_the_failure_detector() -> None:
    emu = _airborne()
    fw = emu.firmware
    fw.inject_failure(FailureUnit.MAG, FailureType.OFF, 0)
    assert "mag lost: heading held at its last value" in _texts(emu) and fw.mode is FlightMode.AUTO_LOITER
    emu = _airborne()
    fw = emu.firmware
    fw.inject_failure(FailureUnit.MOTOR, FailureType.OFF, 3)
    _fly(emu, 3.0, until=lambda: fw.state is VehicleState.DISARMED)
    texts = _texts(emu)
    assert fw.state is VehicleState.DISARMED and fw.failures.total == 1
    assert any(t.startswith("failure: ") and "flight termination" in t for t in texts), texts


def test_a_partial_loss_of_thrust_follows_sys_fail_mot_wrg() -> None:
    emu = _airborne(SYS_FAIL_MOT_WRG=0.81)
    fw = emu.firmware
    fw.inject_failure(FailureUnit.MOTOR, FailureType.WRONG, 1)
    assert fw.faults.active == (Fault(FailureUnit.MOTOR, FailureType.WRONG, 1, 0.81),)
    _fly(emu, 0.3)
    cmd = fw.last.omega_cmd_radps
    assert cmd is not None  # the motor lag settled: rotor 1 gives 90 % of its commanded speed
    assert emu.vehicle.kinematics().rotor_radps[0] == pytest.approx(0.9 * cmd[0], rel=0.02)
    assert emu.vehicle.kinematics().rotor_radps[2] == pytest.approx(cmd[2], rel=0.02)


# ---------------------------------------------------------------------- determinism
SCENARIO = (ScheduledFault(0.3, Fault(FailureUnit.ACCEL, FailureType.GARBAGE)),
            ScheduledFault(0.35, Fault(FailureUnit.ACCEL, FailureType.OK)),
            ScheduledFault(0.4, Fault(FailureUnit.GYRO, FailureType.INTERMITTENT)),
            ScheduledFault(0.5, Fault(FailureUnit.MOTOR, FailureType.WRONG, 2, 0.8)),
            ScheduledFault(0.6, Fault(FailureUnit.BARO, FailureType.DELAYED)),
            ScheduledFault(0.9, Fault(FailureUnit.GPS, FailureType.GARBAGE)))


def test_a_scenario_flies_the_same_twice_bit_for_bit_and_another_seed_differently(tmp_path: Path) -> None:
    f = tmp_path / "scenario.yaml"
    f.write_text("faults:\n" + "".join(
        f"  - {{at: {s.t_s}, unit: {s.fault.unit.label}, type: {s.fault.type.label}, instance: "
        f"{s.fault.instance}" + (f", thrust: {s.fault.thrust}" if s.fault.thrust is not None else "") + "}\n"
        for s in SCENARIO))
    scenario = load_scenario(f)
    assert scenario == SCENARIO
    runs = [_fly(_hover(faults=scenario, seed=seed), 1.5) for seed in (7, 7, 8)]
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_the_rig_flies_a_scenario_as_the_emulator_does_bit_for_bit() -> None:
    """A z step on the nonlinear plant with sensor and motor faults (the outer loop and
    failsafes aside: no GPS or ``off`` faults): rig and emulator, tick for tick."""
    law = Law.PD2_LQR
    gains = load_gain_set("nonlinear")
    values = ParamValues.from_gains(gains, AF).with_values({"FCU_LAW": int(law), "COM_OF_LOSS_T": 10.0})
    scenario = SCENARIO[:5]
    fw = Firmware(values, "nonlinear")
    hold = (0.0, 0.0, 0.0, 5.0)
    stepped = (0.0, 0.0, 0.0, 6.0)
    script = (ScriptedCommand(0.0, lambda f: f.arm()),
              ScriptedCommand(0.0, lambda f: f.set_attitude_target(*hold[:3])),
              ScriptedCommand(0.0, lambda f: f.set_z_target(hold[3])),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.OFFBOARD)),
              ScriptedCommand(0.2, lambda f: f.set_z_target(stepped[3])))
    emu_vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=5.0))
    emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script, vehicle=emu_vehicle,
                   faults=scenario, seed=11)
    n = 1500
    ys, acts = [], []
    for _ in range(n):
        meas = emu_vehicle.measurements()
        ys.append([meas[a].y for a in AXES])
        emu.tick()
        acts.append(fw.last)
    assert fw.state.armed and fw.mode is FlightMode.OFFBOARD
    models = profile_for(PlantKind.NONLINEAR).design_models(AF)
    core = build_core(law, gains, models, prefilter=gains.prefilter, airframe=AF)
    rig_vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=5.0))
    faults = FaultInjector(11, scenario, omega_max_radps=AF.omega_max_radps)
    rigged = fly(core, rig_vehicle, start=hold, changes=[(200, stepped)], dt=DT, n_ticks=n, record=AXES,
                 faults=faults)
    assert np.array_equal(rigged.y, np.array(ys))
    assert np.array_equal(rigged.u, np.array([a.u for a in acts]))
    assert rig_vehicle.kinematics() == emu_vehicle.kinematics()
    clean = fly(build_core(law, gains, models, prefilter=gains.prefilter, airframe=AF),
                NonlinearVehicle(AF, DT, hover_state(AF, z_m=5.0)), start=hold, changes=[(200, stepped)],
                dt=DT, n_ticks=n, record=AXES)
    assert not np.array_equal(clean.y, rigged.y)  # the faults acted


def test_the_offline_tools_fly_a_scenario_the_same_twice() -> None:
    """``tools.flights.fly_nonlinear`` (the tuners' and the robustness study's flights) takes faults."""
    from tools.flights import fly_nonlinear, start_gains

    entry = start_gains(Law.PID, "roll", AF)
    scenario = (ScheduledFault(0.5, Fault(FailureUnit.MOTOR, FailureType.WRONG, 1, 0.8)),
                ScheduledFault(1.0, Fault(FailureUnit.ACCEL, FailureType.GARBAGE)),
                ScheduledFault(1.02, Fault(FailureUnit.ACCEL, FailureType.OK)))
    runs = [fly_nonlinear(Law.PID, "roll", entry, AF, dt=DT, faults=scenario, seed=s) for s in (1, 1, 2)]
    clean = fly_nonlinear(Law.PID, "roll", entry, AF, dt=DT)
    assert np.array_equal(runs[0].y, runs[1].y) and not np.array_equal(runs[0].y, runs[2].y)
    assert np.array_equal(clean.y[:500], runs[0].y[:500]) and not np.array_equal(clean.y, runs[0].y)


def test_on_the_estimate_the_faults_act_on_the_instruments_and_the_rig_flies_them_the_same() -> None:
    """With SIM_ESTIMATOR 1 the sensor faults alter the instruments' samples (the estimator's
    input), not the estimate; emulator and rig fly the same flight under them, bit for bit."""
    from fcu.estimator import Navigation, navigation_settings

    law = Law.PD2_LQR
    gains = load_gain_set("nonlinear")
    values = ParamValues.from_gains(gains, AF).with_values(
        {"FCU_LAW": int(law), "COM_OF_LOSS_T": 10.0, "SIM_ESTIMATOR": 1})
    scenario = (ScheduledFault(0.2, Fault(FailureUnit.GYRO, FailureType.WRONG)),
                ScheduledFault(0.3, Fault(FailureUnit.BARO, FailureType.STUCK)),
                ScheduledFault(0.4, Fault(FailureUnit.ACCEL, FailureType.GARBAGE)),
                ScheduledFault(0.45, Fault(FailureUnit.ACCEL, FailureType.OK)),
                ScheduledFault(0.5, Fault(FailureUnit.MOTOR, FailureType.WRONG, 3, 0.9)))
    hold = (0.0, 0.0, 0.0, 5.0)
    script = (ScriptedCommand(0.0, lambda f: f.arm()),
              ScriptedCommand(0.0, lambda f: f.set_attitude_target(*hold[:3])),
              ScriptedCommand(0.0, lambda f: f.set_z_target(hold[3])),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.OFFBOARD)))

    def emulated(faults: tuple[ScheduledFault, ...]) -> tuple[Emulator, list[list[float]], list[Actuation]]:
        fw = Firmware(values, "nonlinear")
        vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=5.0), seed=5)
        emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script, vehicle=vehicle,
                       faults=faults, seed=5)
        assert fw.faults.raw_mode
        ys, acts = [], []
        for _ in range(1000):
            meas = vehicle.measurements()
            ys.append([meas[a].y for a in AXES])
            emu.tick()
            acts.append(fw.last)
        return emu, ys, acts

    emu, ys, acts = emulated(scenario)
    clean, clean_ys, _ = emulated(())
    assert ys != clean_ys
    assert emu.navigation is not None and clean.navigation is not None
    assert emu.navigation.state != clean.navigation.state  # the estimate moved under the faults
    models = profile_for(PlantKind.NONLINEAR).design_models(AF)
    core = build_core(law, gains, models, prefilter=gains.prefilter, airframe=AF)
    settings = navigation_settings(values.get)
    assert settings is not None
    nav = Navigation(settings, DT, 5)
    rig_vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=5.0), seed=5)
    rigged = fly(core, rig_vehicle, start=hold, dt=DT, n_ticks=1000, record=AXES, navigation=nav,
                 faults=FaultInjector(5, scenario, omega_max_radps=AF.omega_max_radps))
    assert np.array_equal(rigged.y, np.array(ys))
    assert np.array_equal(rigged.u, np.array([a.u for a in acts]))
    assert nav.state == emu.navigation.state


class _Raw:
    """The instruments' samples as plant.imu.RawSample holds them: baro a new sample every 50 ticks."""

    def __init__(self) -> None:
        self.gyro, self.accel = [0.0, 0.0, 0.0], [0.0, 0.0, 9.81]
        self.baro_m, self.heading_rad = 0.0, 0.0
        self.gps_pos, self.gps_vel = [0.0, 0.0], [0.0, 0.0, 0.0]
        self.baro_new = self.gps_new = self.mag_new = False

    def sample(self, k: int) -> None:
        self.gyro[0] = 0.01 * k
        self.baro_new = k % 50 == 0
        if self.baro_new:
            self.baro_m = 0.001 * k


@pytest.mark.parametrize("ftype", TYPES, ids=lambda t: t.label)
def test_raw_faults_act_once_on_each_held_sample(ftype: FailureType) -> None:
    """A slow sensor's sample is held between samples: its fault never acts twice on it."""
    inj = FaultInjector(9)
    inj.raw_mode = True
    inj.inject(Fault(FailureUnit.BARO, ftype), 0.0)
    inj.inject(Fault(FailureUnit.GYRO, FailureType.WRONG), 0.0)
    raw = _Raw()
    seen = []
    for k in range(1000):
        raw.sample(k)
        inj.raw(raw, k * DT)  # type: ignore[arg-type]
        assert raw.gyro[0] == pytest.approx(0.01 * k + 0.1)
        seen.append(raw.baro_m)
        assert not raw.baro_new or ftype is not FailureType.OFF
    truth = [0.001 * (k - k % 50) for k in range(1000)]
    if ftype is FailureType.WRONG:
        assert np.allclose(np.subtract(seen, truth), 5.0)
    elif ftype in (FailureType.OFF, FailureType.STUCK):
        assert set(seen) == {0.0}
    elif ftype is FailureType.GARBAGE:
        assert len(set(seen)) == 20 and max(map(abs, seen)) <= 100.0  # a new value per sample
    else:
        assert all(abs(v) <= 1.0 for v in seen)
    inj.inject(Fault(FailureUnit.BARO, FailureType.OK), 1.0)
    inj.inject(Fault(FailureUnit.GYRO, FailureType.OK), 1.0)
    assert not inj.sensing and not inj.active


def test_fcu_faults_and_seed_build_the_same_flight_twice(tmp_path: Path) -> None:
    """``fcu --plant nonlinear --faults FILE --seed N`` (its composition root, no links): the
    same file and seed fly the same, tick for tick; the faults were injected."""
    from tools.fcu_main import build, parser

    f = tmp_path / "faults.yaml"
    f.write_text("faults:\n  - {at: 0.1, unit: accel, type: intermittent}\n"
                 "  - {at: 0.2, unit: motor, type: garbage, instance: 2}\n"
                 "  - {at: 0.25, unit: motor, type: ok}\n")

    def flight(seed: int) -> list[QuadState]:
        args = parser().parse_args(["--plant", "nonlinear", "--faults", str(f), "--seed", str(seed),
                                    "--mavlink", "none", "--speedup", "max"])
        emu, _ = build(args)
        emu.tick()
        fw = emu.firmware
        assert fw.arm()[0] is CommandResult.ACCEPTED and fw.takeoff(3.0)[0] is CommandResult.ACCEPTED
        states = _fly(emu, 1.0)
        assert [e.text for e in fw.drain_events()][-3:] == [
            "failure injected: accel intermittent", "failure injected: motor 2 garbage",
            "failure cleared: motor ok"]
        return states

    assert flight(4) == flight(4)
    assert flight(4) != flight(5)


def test_arming_is_refused_without_a_sensor_it_needs_as_px4_preflight_checks() -> None:
    values = ParamValues.from_gains(default_gain_set("nonlinear"), AF).with_value("SYS_FAILURE_EN", 1)
    emu = Emulator(Firmware(values, "nonlinear"), LoopConfig(speedup=None))
    emu.tick()
    fw = emu.firmware
    fw.inject_failure(FailureUnit.GPS, FailureType.OFF, 0)
    assert fw.arm()[0] is CommandResult.ACCEPTED  # STABILIZED needs no position
    fw.disarm()
    assert fw.set_mode(FlightMode.AUTO_LOITER)[0] is CommandResult.ACCEPTED
    fw.inject_failure(FailureUnit.BARO, FailureType.OFF, 0)
    fw.drain_events()
    assert fw.arm()[0] is CommandResult.DENIED
    assert "pre-arm: no valid data from baro, gps" in _texts(emu)
    fw.inject_failure(FailureUnit.BARO, FailureType.OK, 0)
    fw.inject_failure(FailureUnit.GPS, FailureType.OK, 0)
    assert fw.arm()[0] is CommandResult.ACCEPTED
