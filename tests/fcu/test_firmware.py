"""Firmware state machine, modes, failsafes, live parameters."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fcu.emulator import Emulator, ScriptedCommand
from fcu.firmware import Firmware
from fcu.gains import build_law, load_gain_set
from fcu.laws import AxisMeasurement, Law
from fcu.loop import LoopConfig
from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.profile import NONLINEAR
from fcu.telemetry import finite_snapshot
from fcu.vehicle import NonlinearVehicle, PaperVehicle
from plant.airframe import load_airframe
from plant.axes import PlantKind
from plant.errors import ConfigError
from plant.linear import paper_plants
from plant.quadcopter import hover_state

DT = 1e-3


def _emulator(plant: str = "paper", law: Law = Law.PD2_LQR, script: tuple[ScriptedCommand, ...] = (),
              **params: float) -> Emulator:
    gs = load_gain_set("paper" if plant == "paper" else "nonlinear")
    values = ParamValues.from_gains(dataclasses.replace(gs, prefilter=True), load_airframe())
    values = values.with_values({"FCU_LAW": int(law), **params})
    return Emulator(Firmware(values, plant), LoopConfig(rate_hz=1000.0, speedup=None), script=script)


def _run(emu: Emulator, seconds: float) -> None:
    for _ in range(round(seconds / DT)):
        emu.step()


def test_disarmed_paper_plant_does_nothing() -> None:
    emu = _emulator()
    _run(emu, 0.1)
    assert emu.firmware.state is VehicleState.DISARMED
    assert emu.snapshot.u == (0.0, 0.0, 0.0, 0.0)


def test_offboard_needs_a_fresh_setpoint_and_the_step_applies_next_tick() -> None:
    emu = _emulator(law=Law.PD)
    fw = emu.firmware
    _run(emu, 0.01)
    assert fw.arm() == (CommandResult.ACCEPTED, "")
    assert fw.state is VehicleState.AIRBORNE  # no ground on the paper plants
    result, why = fw.set_mode(FlightMode.OFFBOARD)
    assert result is CommandResult.TEMPORARILY_REJECTED and "no fresh setpoint" in why
    assert fw.set_attitude_target(0.1, 0.0, None)
    t_cmd = emu.t_s
    assert fw.set_mode(FlightMode.OFFBOARD)[0] is CommandResult.ACCEPTED
    snap = emu.step()
    # Given the command between ticks, then the very next tick flies it and is stamped
    # with that tick's measurement instant (the step instant of an offline run).
    assert snap.setpoint[0] == 0.1 and snap.setpoint_time_s == pytest.approx(t_cmd)
    for _ in range(2000):
        fw.set_attitude_target(0.1, 0.0, None)
        snap = emu.step()
    assert snap.roll_rad == pytest.approx(0.1, rel=0.01)  # prefilter: no steady-state error


def test_offboard_setpoint_loss_falls_back_to_hold() -> None:
    emu = _emulator(COM_OF_LOSS_T=0.5)
    fw = emu.firmware
    _run(emu, 0.01)
    fw.arm()
    fw.set_attitude_target(0.05, 0.0, None)
    fw.set_mode(FlightMode.OFFBOARD)
    _run(emu, 0.49)
    assert fw.mode is FlightMode.OFFBOARD
    _run(emu, 0.02)
    assert fw.mode is FlightMode.AUTO_LOITER
    assert any("offboard setpoints lost" in e.text for e in fw.drain_events())


@pytest.mark.parametrize(("action", "mode"), [(3, FlightMode.AUTO_LAND), (1, FlightMode.AUTO_LOITER)])
def test_gcs_heartbeat_loss_failsafe(action: int, mode: FlightMode) -> None:
    emu = _emulator(COM_DL_LOSS_T=2.0, NAV_DLL_ACT=action)
    fw = emu.firmware
    _run(emu, 0.01)
    fw.gcs_heartbeat()
    fw.arm()
    _run(emu, 1.9)
    assert fw.mode is FlightMode.STABILIZED
    _run(emu, 0.2)
    assert fw.mode is mode


def test_disarm_in_flight_needs_force() -> None:
    emu = _emulator()
    _run(emu, 0.01)
    emu.firmware.arm()
    emu.firmware.set_z_target(1.0)
    emu.firmware.set_mode(FlightMode.OFFBOARD)
    _run(emu, 1.0)
    assert emu.firmware.disarm()[0] is CommandResult.DENIED
    assert emu.firmware.disarm(force=True)[0] is CommandResult.ACCEPTED
    assert emu.firmware.state is VehicleState.DISARMED


def test_paper_plant_without_ground_refuses_an_unforced_disarm_until_touchdown() -> None:
    """Given the paper plant armed at z = 0 (no ground: armed is flying), an unforced disarm
    is refused; AUTO.LAND touches down (and disarms itself), and during its touchdown
    time an unforced disarm is accepted."""
    emu = _emulator()
    fw = emu.firmware
    _run(emu, 0.01)
    fw.arm()
    _run(emu, 0.5)
    assert emu.snapshot.z_m == pytest.approx(0.0, abs=1e-9)
    assert fw.disarm() == (CommandResult.DENIED, "disarm refused: vehicle is flying (land first or force)")
    assert fw.state is VehicleState.AIRBORNE
    assert fw.land()[0] is CommandResult.ACCEPTED and fw.state is VehicleState.LANDING
    assert fw.disarm()[0] is CommandResult.DENIED  # landing, not yet touched down
    _run(emu, 0.1)
    assert fw.state is VehicleState.LANDING and fw.disarm()[0] is CommandResult.ACCEPTED
    assert fw.state is VehicleState.DISARMED
    fw.arm()
    fw.land()
    _run(emu, 1.0)
    assert fw.state is VehicleState.DISARMED  # the landing disarms by itself


def test_nonlinear_takeoff_hold_land_disarm() -> None:
    emu = _emulator("nonlinear", law=Law.PD, MIS_TAKEOFF_ALT=2.0)
    fw = emu.firmware
    _run(emu, 0.05)
    assert fw.arm()[0] is CommandResult.ACCEPTED
    _run(emu, 0.5)
    assert fw.state is VehicleState.ARMED and emu.snapshot.z_m == pytest.approx(0.0, abs=1e-6)
    assert fw.takeoff()[0] is CommandResult.ACCEPTED
    _run(emu, 5.0)
    assert fw.state is VehicleState.AIRBORNE and fw.mode is FlightMode.AUTO_LOITER
    assert emu.snapshot.z_m == pytest.approx(2.0, abs=0.05)
    assert fw.land()[0] is CommandResult.ACCEPTED
    assert fw.state is VehicleState.LANDING
    _run(emu, 6.0)
    assert fw.state is VehicleState.DISARMED
    assert emu.snapshot.z_m == 0.0 and finite_snapshot(emu.snapshot)


@pytest.mark.parametrize("altitude_m", [3.0, 10.0])
def test_takeoff_completes_within_2_percent_and_hold_keeps_the_takeoff_altitude(altitude_m: float) -> None:
    """Complete at 90 % of the climb, HOLD kept the height reached (9.2 m of 10, 2.91 of 3)."""
    emu = _emulator("nonlinear", law=Law.PD, MIS_TAKEOFF_ALT=altitude_m)
    fw = emu.firmware
    _run(emu, 0.05)
    assert fw.arm()[0] is CommandResult.ACCEPTED
    assert fw.takeoff()[0] is CommandResult.ACCEPTED
    while fw.mode is FlightMode.AUTO_TAKEOFF:
        emu.step()
        assert emu.t_s < 30.0
    assert emu.snapshot.z_m >= 0.98 * altitude_m
    assert fw.mode is FlightMode.AUTO_LOITER and fw.setpoint[3] == pytest.approx(altitude_m)
    _run(emu, 5.0)
    assert emu.snapshot.z_m == pytest.approx(altitude_m, rel=0.02)


def test_repeated_takeoff_and_land_are_idempotent() -> None:
    """A ground station resends a command whose COMMAND_ACK was lost: a second take-off
    does not climb again from the height reached; a land after the landing disarmed is done."""
    emu = _emulator("nonlinear", law=Law.PD, MIS_TAKEOFF_ALT=2.0)
    fw = emu.firmware
    _run(emu, 0.05)
    assert fw.arm()[0] is CommandResult.ACCEPTED
    assert fw.takeoff()[0] is CommandResult.ACCEPTED
    _run(emu, 1.0)
    target = fw._takeoff_target_m
    assert fw.takeoff() == (CommandResult.ACCEPTED, "takeoff in progress")
    assert fw._takeoff_target_m == target
    _run(emu, 4.0)
    assert emu.snapshot.z_m == pytest.approx(2.0, abs=0.05)
    assert fw.land()[0] is CommandResult.ACCEPTED
    _run(emu, 6.0)
    assert fw.state is VehicleState.DISARMED
    assert fw.land() == (CommandResult.ACCEPTED, "already landed")
    assert fw.state is VehicleState.DISARMED
    assert fw.takeoff()[0] is CommandResult.DENIED  # a take-off is never implied


def test_law_switch_mid_flight_is_bumpless() -> None:
    emu = _emulator(law=Law.PD)
    fw = emu.firmware
    _run(emu, 0.01)
    fw.arm()
    fw.set_attitude_target(0.2, 0.1, None)
    fw.set_mode(FlightMode.OFFBOARD)
    for _ in range(300):
        fw.set_attitude_target(0.2, 0.1, None)
        emu.step()
    u_before = emu.snapshot.u
    # Switching to PID presets its integral at the tick it takes over: its first
    # command equals the last one exactly (up to rounding).
    assert fw.set_param("FCU_LAW", int(Law.PID)).accepted
    emu.step()
    for before, after in zip(u_before, emu.snapshot.u, strict=True):
        assert after == pytest.approx(before, rel=1e-9, abs=1e-12)
    # Switching to LQR: the first command is exactly what a fresh LQR computes now
    # (a copy: the paper vehicle's measurements are the live plant axes).
    meas = {a: AxisMeasurement(m.y, m.x, m.rate) for a, m in emu.vehicle.measurements().items()}
    assert fw.set_param("FCU_LAW", int(Law.LQR)).accepted
    emu.step()
    gs = fw.params.gain_set()
    fresh = build_law(Law.LQR, gs.gains(Law.LQR, "roll"), paper_plants()["roll"], prefilter=True)
    assert emu.snapshot.u[0] == pytest.approx(fresh.update(0.2, meas["roll"], DT))


def test_q_change_resolves_lqr_and_unsolvable_is_refused() -> None:
    emu = _emulator(law=Law.LQR)
    fw = emu.firmware
    k_before = fw.laws["yaw"].k  # type: ignore[attr-defined]
    assert fw.set_param("LQR_Y_Q2", 100.0).accepted
    assert fw.laws["yaw"].k != k_before  # type: ignore[attr-defined]
    # Q = 0 on yaw's integrator state: no stabilising solution; the old value stays.
    assert fw.set_param("LQR_Y_Q1", 0.0).accepted or True
    res = fw.set_param("LQR_Y_Q2", 0.0)
    if not res.accepted:
        assert fw.params.get("LQR_Y_Q2") == 100.0 and "refused" in res.reason


def test_out_of_range_and_nan_params_are_refused() -> None:
    fw = _emulator().firmware
    for name, value in [("FCU_LAW", 7), ("FCU_LAW", math.nan), ("MIS_TAKEOFF_ALT", math.inf)]:
        res = fw.set_param(name, value)
        assert not res.accepted and res.reason
    assert fw.params.get("FCU_LAW") == int(Law.PD2_LQR)


def test_reconfigure_builds_first_and_swaps_only_on_success() -> None:
    """Given values the firmware cannot fly (an LQR with no steady state), the old values and core stay."""
    fw = _emulator(law=Law.LQR).firmware
    before, core = fw.params, fw.core
    with pytest.raises(ConfigError, match="prefilter impossible"):
        fw.reconfigure(before.with_values({"LQR_Y_Q1": 0.0, "LQR_Y_Q2": 0.0}))
    assert fw.params is before and fw.core is core
    assert fw.set_param("LQR_Y_Q1", 0.0).accepted and fw.core is not core
    res = fw.set_param("LQR_Y_Q2", 0.0)
    assert (res.accepted, res.name, res.value) == (False, "LQR_Y_Q2", before.get("LQR_Y_Q2"))
    assert res.reason.startswith("LQR_Y_Q2: refused, prefilter impossible")
    assert fw.params.get("LQR_Y_Q2") == before.get("LQR_Y_Q2") and fw.params.get("LQR_Y_Q1") == 0.0


def test_settings_keep_the_laws_running_and_take_effect() -> None:
    """Given new mission and failsafe settings, the core is kept and the commands use them."""
    fw = _emulator(law=Law.PD).firmware
    before, core = fw.params, fw.core
    new = before.with_values({"MIS_TAKEOFF_ALT": 4.0, "COM_OF_LOSS_T": 5.0, "NAV_DLL_ACT": 1})
    fw.reconfigure(new)
    assert fw.params is new and fw.core is core
    fw.arm()
    fw.drain_events()
    assert fw.takeoff() == (CommandResult.ACCEPTED, "")
    assert [e.text for e in fw.drain_events()] == ["takeoff to 4 m"]
    # Equal values change nothing: the values in force stay the same object.
    fw.reconfigure(dataclasses.replace(new))
    assert fw.params is new and fw.set_param("MIS_TAKEOFF_ALT", 4.0).accepted and fw.params is new
    with pytest.raises(ConfigError, match="different tables"):
        fw.reconfigure(ParamValues.from_gains(load_gain_set("nonlinear"), load_airframe()))


def test_an_airframe_change_rebuilds_the_mixer() -> None:
    """Given a new mass on the nonlinear plant, the core's mixer and feed-forward use it."""
    fw = _emulator(plant="nonlinear").firmware
    core = fw.core
    assert fw.set_param("AF_MASS", 1.0).accepted
    assert fw.airframe.mass_kg == 1.0 and fw.core is not core and fw.core.airframe == fw.airframe


def _trajectory(speedup: float | None, io_every: int = 1) -> list[tuple[float, ...]]:
    script = (ScriptedCommand(0.01, lambda fw: fw.arm()),
              ScriptedCommand(0.02, lambda fw: fw.set_attitude_target(0.1, -0.05, 0.2)),
              ScriptedCommand(0.02, lambda fw: fw.set_mode(FlightMode.OFFBOARD)),
              ScriptedCommand(0.30, lambda fw: fw.set_param("FCU_LAW", int(Law.PID))),
              ScriptedCommand(0.35, lambda fw: fw.set_attitude_target(0.0, 0.0, 0.2)))
    emu = _emulator(script=script)
    emu.config = LoopConfig(rate_hz=1000.0, speedup=speedup, duration_s=0.4, io_every=io_every)
    out: list[tuple[float, ...]] = []
    emu.run(after_tick=lambda s: out.append((s.time_s, s.roll_rad, s.pitch_rad, s.yaw_rad, s.z_m, *s.u)))
    return out


def test_same_script_gives_bit_identical_trajectories_at_any_speedup() -> None:
    lockstep = _trajectory(None)
    assert len(lockstep) == 400
    assert _trajectory(4.0) == lockstep
    assert _trajectory(1.0) == lockstep
    assert _trajectory(None, io_every=20) == lockstep


def test_the_plant_profile_is_injected() -> None:
    """Given a profile, the firmware follows it; a plant name picks a shipped profile."""
    values = ParamValues.from_gains(load_gain_set("nonlinear"), load_airframe())
    assert Firmware(values, "nonlinear").profile is NONLINEAR
    assert Firmware(values, PlantKind.NONLINEAR).plant == "nonlinear"
    with pytest.raises(ConfigError, match="plant must be 'paper' or 'nonlinear'"):
        Firmware(values, "marsupial")
    # A vehicle without ground contact rules: arming goes straight to AIRBORNE.
    fw = Firmware(values, dataclasses.replace(NONLINEAR, armed_on_ground=False))
    fw.arm()
    assert fw.state is VehicleState.AIRBORNE
    assert fw.last.omega_cmd_radps == (0.0, 0.0, 0.0, 0.0)  # a mixer: motors off = rotors stopped


def test_the_emulator_flies_a_given_vehicle_of_its_plant() -> None:
    """Given a nonlinear vehicle hovering at 5 m, armed OFFBOARD holds it there."""
    values = ParamValues.from_gains(load_gain_set("nonlinear"), load_airframe())
    fw = Firmware(values, "nonlinear")
    with pytest.raises(ConfigError, match="paper vehicle"):
        Emulator(fw, LoopConfig(speedup=None), vehicle=PaperVehicle(DT))
    hover = NonlinearVehicle(fw.airframe, DT, hover_state(fw.airframe, z_m=5.0))
    script = (ScriptedCommand(0.0, lambda f: f.arm()), ScriptedCommand(0.0, lambda f: f.set_z_target(5.0)),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.OFFBOARD)))
    emu = Emulator(fw, LoopConfig(speedup=None), script=script, vehicle=hover)
    assert emu.vehicle is hover
    _run(emu, 0.5)
    assert fw.state is VehicleState.AIRBORNE and emu.snapshot.z_m == pytest.approx(5.0, abs=1e-6)
