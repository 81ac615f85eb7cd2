"""The hover thrust estimator: what it learns, what it refuses, and how the firmware keeps it."""

from __future__ import annotations

import dataclasses

import pytest

from fcu.control import ControlCore
from fcu.emulator import Emulator
from fcu.firmware import Firmware
from fcu.gains import build_law, load_gain_set
from fcu.hover import HoverThrust, HoverThrustSettings
from fcu.laws import Law
from fcu.loop import LoopConfig
from fcu.modes import CommandResult, VehicleState
from fcu.paramvalues import ParamValues
from fcu.profile import hover_axis_models
from fcu.rig import fly
from fcu.vehicle import NonlinearVehicle
from plant.airframe import Airframe, load_airframe
from plant.axes import AXES
from plant.errors import ConfigError
from plant.quadcopter import hover_state
from tools.flights import hold_gains

AF = load_airframe()
DT = 1e-3
HOVER = (0.0, 0.0, 0.0, 10.0)
#: A vehicle 15 % heavier than the airframe says, with rotors 5 % weaker.
HEAVY = dataclasses.replace(AF, mass_kg=1.15 * AF.mass_kg, thrust_factor_b=0.95 * AF.thrust_factor_b)


def _core(settings: HoverThrustSettings | None = None) -> ControlCore:
    models = hover_axis_models(AF)
    laws = {a: build_law(Law.PD, hold_gains(a, AF), models[a], prefilter=True) for a in AXES}
    return ControlCore(laws, AF, HoverThrust(AF, settings or HoverThrustSettings()))


def _true_hover(flown: Airframe) -> float:
    """The normalised hover thrust ``flown`` needs, in the units of the airframe's commands."""
    full = 4.0 * AF.thrust_factor_b * AF.omega_max_radps ** 2
    return flown.mass_kg * flown.g_mps2 / full * AF.thrust_factor_b / flown.thrust_factor_b


def test_the_nominal_vehicle_in_hover_changes_nothing() -> None:
    core = _core()
    vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=10.0))
    fly(core, vehicle, start=HOVER, dt=DT, n_ticks=2000)
    hover = core.hover
    assert hover is not None
    assert hover.estimate == pytest.approx(hover.nominal, rel=1e-12)
    assert hover.scale == pytest.approx(1.0, rel=1e-12)
    assert vehicle.quad.state.z_m == pytest.approx(10.0, abs=1e-9)


def test_it_learns_a_heavier_vehicle_and_the_pd_altitude_law_holds_its_setpoint() -> None:
    """Without the estimate a PD altitude law settles below its setpoint by the missing
    weight over its stiffness; with it, the offset goes."""
    for enabled, tolerance_m in ((True, 1e-3), (False, None)):
        core = _core(HoverThrustSettings(enabled=enabled))
        vehicle = NonlinearVehicle(HEAVY, DT, hover_state(HEAVY, z_m=10.0))
        fly(core, vehicle, start=HOVER, dt=DT, n_ticks=3000)
        hover = core.hover
        assert hover is not None
        assert hover.estimate == pytest.approx(_true_hover(HEAVY), rel=2e-3)  # learnt either way
        offset = vehicle.quad.state.z_m - 10.0
        if tolerance_m is not None:
            assert abs(offset) < tolerance_m and hover.scale > 1.2
        else:
            assert offset < -0.01 and hover.scale == 1.0


def test_a_saturating_step_is_not_read_as_a_change_of_the_hover_thrust() -> None:
    """A 1 m climb saturates the rotors for a tenth of a second: the estimate fuses the thrust
    the mixer allocated, as the lagging rotors produce it, so it stays within 0.1 % (fusing
    the thrust asked for, undelayed, moves it by 1 % or more)."""
    core = _core()
    vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=10.0))
    flight = fly(core, vehicle, start=HOVER, changes=[(100, (0.0, 0.0, 0.0, 11.0))], dt=DT, n_ticks=1500)
    hover = core.hover
    assert hover is not None
    assert flight.saturated.sum() > 50
    assert hover.estimate == pytest.approx(hover.nominal, rel=1e-3)


def _fed(hover: HoverThrust, rates_mps: list[float], thrust_n: float) -> None:
    """Feed ``hover`` one tick per climb rate with a steady allocated ``thrust_n``, level."""
    for rate in rates_mps:
        hover.count(0.0, 0.0, rate, DT, thrust_n)


def test_an_outlier_is_rejected_and_a_lasting_change_is_learnt_all_the_same() -> None:
    hover = HoverThrust(AF)
    weight = AF.mass_kg * AF.g_mps2
    hover.restart(0.0, DT)
    _fed(hover, [0.0] * 300, weight)  # 29 updates, the last at the 291st tick
    settled = hover.estimate
    assert settled == pytest.approx(hover.nominal, rel=1e-9)
    # One climb-rate sample 0.5 m/s off, at the next update: ±50 m/s², beyond the gate twice.
    _fed(hover, [0.5] + [0.0] * 9, weight)
    assert hover.test_ratio > 1.0 and hover.estimate == settled
    _fed(hover, [0.0] * 10, weight)
    assert hover.test_ratio > 1.0 and hover.estimate == settled
    # Level with 2.5 times the thrust that held it: a lasting change, followed up to the bound.
    _fed(hover, [0.0] * 10000, 2.5 * weight)
    assert hover.estimate == pytest.approx(hover.nominal + hover.settings.thr_range, rel=1e-9)


def test_a_heavier_load_in_flight_is_learnt() -> None:
    """Holding level with 30 % more thrust: the estimate becomes 1.3 times the airframe's."""
    hover = HoverThrust(AF)
    hover.restart(0.0, DT)
    _fed(hover, [0.0] * 5000, 1.3 * AF.mass_kg * AF.g_mps2)
    assert hover.estimate == pytest.approx(1.3 * hover.nominal, rel=1e-3)
    assert hover.scale == pytest.approx(1.3, rel=1e-3)


def test_the_estimate_stays_within_its_range() -> None:
    hover = HoverThrust(AF, HoverThrustSettings(thr_range=0.05, gate_sd=10.0))
    weight = AF.mass_kg * AF.g_mps2
    hover.restart(0.0, DT)
    # Falling at 2 m/s² with the weight's thrust: it needs 25 % more than the airframe's.
    _fed(hover, [-0.002 * k for k in range(3000)], weight)
    assert hover.estimate == pytest.approx(hover.nominal + 0.05, rel=1e-9)


def test_a_core_refuses_the_estimate_of_another_airframe() -> None:
    models = hover_axis_models(AF)
    laws = {a: build_law(Law.PD, hold_gains(a, AF), models[a], prefilter=True) for a in AXES}
    with pytest.raises(ConfigError, match="another airframe"):
        ControlCore(laws, AF, HoverThrust(HEAVY))


def _firmware_flight(**params: float) -> Emulator:
    values = ParamValues.from_gains(load_gain_set("nonlinear"), AF).with_values(
        {"FCU_LAW": int(Law.PD), "MIS_TAKEOFF_ALT": 2.0, **params})
    fw = Firmware(values, "nonlinear")
    emu = Emulator(fw, LoopConfig(rate_hz=1000.0, speedup=None),
                   vehicle=NonlinearVehicle(HEAVY, DT, hover_state(HEAVY)))
    for _ in range(50):
        emu.step()
    assert fw.arm()[0] is CommandResult.ACCEPTED and fw.takeoff()[0] is CommandResult.ACCEPTED
    for _ in range(8000):
        emu.step()
    assert fw.state is VehicleState.AIRBORNE
    return emu


def test_the_firmware_learns_it_in_flight_keeps_it_across_a_law_change_and_resets_it_on_disarm() -> None:
    emu = _firmware_flight()
    fw = emu.firmware
    hover = fw.hover
    assert hover is not None and fw.core.hover is hover
    assert hover.estimate == pytest.approx(_true_hover(HEAVY), rel=5e-3)
    assert fw.set_param("FCU_LAW", int(Law.PID)).accepted
    assert fw.core.hover is hover  # the new core flies on what was learnt
    assert fw.set_param("HTE_ACC_GATE", 5.0).accepted and hover.settings.gate_sd == 5.0
    assert fw.hover is hover
    assert fw.disarm(force=True)[0] is CommandResult.ACCEPTED
    assert hover.estimate == hover.nominal


def test_without_mpc_use_hte_the_firmware_flies_the_airframes_weight() -> None:
    """PX4's MPC_USE_HTE 0: the feed-forward is the airframe's (AF_MASS); a PD hold then
    sits below its setpoint on the heavier vehicle."""
    learnt = _firmware_flight()
    fixed = _firmware_flight(MPC_USE_HTE=0)
    assert fixed.firmware.hover is not None and fixed.firmware.hover.scale == 1.0
    assert abs(learnt.snapshot.z_m - 2.0) < 0.01
    assert fixed.snapshot.z_m < learnt.snapshot.z_m - 0.01
