"""The offline rig flies what the firmware flies: every law × axis, bit for bit.

Each of the 24 law × axis entries of the shipped sets ``tuned`` (paper plants) and
``nonlinear`` (nonlinear quadcopter, from hover at 10 m) is flown twice: through
:func:`fcu.rig.fly`, and through :class:`fcu.emulator.Emulator` in lockstep with no
ground link (scripted arm, OFFBOARD hold, then the step at ``T_STEP_S``). The recorded
measurements and commands must be identical, not just close.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcu.control import build_core
from fcu.emulator import Emulator, ScriptedCommand
from fcu.estimator import Navigation, navigation_settings
from fcu.faults import FailureType, FailureUnit, Fault, FaultInjector, ScheduledFault
from fcu.firmware import Firmware
from fcu.gains import GainSet, load_gain_set
from fcu.laws import Law
from fcu.loop import LoopConfig
from fcu.modes import FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.profile import profile_for
from fcu.rig import Flight, fly
from fcu.simulate import simulate_step
from fcu.vehicle import NonlinearVehicle, PaperVehicle, Vehicle, wind_settings
from plant.airframe import load_airframe
from plant.axes import AXES, PlantKind
from plant.errors import ConfigError
from plant.linear import AxisPlant, paper_plants
from plant.quadcopter import hover_state

DT = 1e-3
N_TICKS = 1000
#: The step comes after a quarter second of holding, in both paths.
K_STEP = 250
T_STEP_S = K_STEP * DT
ALTITUDE_M = 10.0
#: Step per axis: unit steps, and 10° on the nonlinear yaw (what its gains are tuned for).
STEP = {PlantKind.PAPER: dict.fromkeys(AXES, 1.0),
        PlantKind.NONLINEAR: {"roll": 1.0, "pitch": 1.0, "yaw": math.radians(10.0), "z": 1.0}}
GAINS = {PlantKind.PAPER: "tuned", PlantKind.NONLINEAR: "nonlinear"}
AF = load_airframe()
#: The seed of the faults' random values in the flights under faults.
FAULT_SEED = 3


def _vehicle(plant: PlantKind) -> Vehicle:
    if plant is PlantKind.PAPER:
        return PaperVehicle(DT)
    return NonlinearVehicle(AF, DT, hover_state(AF, z_m=ALTITUDE_M))


def _setpoints(plant: PlantKind, axis: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    hold = (0.0, 0.0, 0.0, ALTITUDE_M if plant is PlantKind.NONLINEAR else 0.0)
    stepped = list(hold)
    stepped[AXES.index(axis)] += STEP[plant][axis]
    return hold, tuple(stepped)


def _emulated(plant: PlantKind, gains: GainSet, law: Law, axis: str,
              faults: tuple[ScheduledFault, ...] = ()) -> tuple[Flight, Vehicle, Firmware]:
    """The step flown by the firmware: recorded as the rig records it."""
    # COM_OF_LOSS_T: no setpoint stream, keep OFFBOARD.
    values = ParamValues.from_gains(gains, AF).with_values({"FCU_LAW": int(law), "COM_OF_LOSS_T": 10.0})
    fw = Firmware(values, plant)
    hold, stepped = _setpoints(plant, axis)
    script = (ScriptedCommand(0.0, lambda f: f.arm()),
              ScriptedCommand(0.0, lambda f: f.set_attitude_target(*hold[:3])),
              ScriptedCommand(0.0, lambda f: f.set_z_target(hold[3])),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.OFFBOARD)),
              ScriptedCommand(T_STEP_S, lambda f: f.set_attitude_target(*stepped[:3])),
              ScriptedCommand(T_STEP_S, lambda f: f.set_z_target(stepped[3])))
    vehicle = _vehicle(plant)
    emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script, vehicle=vehicle,
                   faults=faults, seed=FAULT_SEED)
    ys, acts = [], []
    for _ in range(N_TICKS):
        meas = vehicle.measurements()
        ys.append([meas[a].y for a in AXES])
        emu.tick()
        acts.append(fw.last)
    flight = Flight(t_s=np.arange(N_TICKS) * DT, axes=AXES, y=np.array(ys), actuations=tuple(acts))
    return flight, vehicle, fw


def _rigged(plant: PlantKind, gains: GainSet, law: Law, axis: str,
            faults: tuple[ScheduledFault, ...] = ()) -> tuple[Flight, Vehicle]:
    profile = profile_for(plant)
    injector = FaultInjector(FAULT_SEED, faults, state_is_output_and_rate=profile.state_is_output_and_rate,
                             omega_max_radps=AF.omega_max_radps) if faults else None
    core = build_core(law, gains, profile.design_models(AF), prefilter=gains.prefilter,
                      airframe=AF if profile.mixer else None)
    hold, stepped = _setpoints(plant, axis)
    vehicle = _vehicle(plant)
    return fly(core, vehicle, start=hold, changes=[(K_STEP, stepped)], dt=DT, n_ticks=N_TICKS,
               record=AXES, faults=injector), vehicle


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("law", list(Law), ids=lambda law: law.cli)
@pytest.mark.parametrize("plant", list(PlantKind), ids=str)
def test_rig_and_emulator_fly_bit_identical_steps(plant: PlantKind, law: Law, axis: str) -> None:
    gains = load_gain_set(GAINS[plant])
    emulated, emu_vehicle, fw = _emulated(plant, gains, law, axis)
    rigged, rig_vehicle = _rigged(plant, gains, law, axis)
    assert fw.state is VehicleState.AIRBORNE and fw.mode is FlightMode.OFFBOARD
    # The step was flown: the stepped axis left its hold by more than half the step.
    i = AXES.index(axis)
    hold = _setpoints(plant, axis)[0][i]
    assert abs(rigged.y[-1, i] - hold) > 0.5 * STEP[plant][axis]
    assert np.array_equal(rigged.y, emulated.y)
    assert np.array_equal(rigged.u, emulated.u)
    assert np.array_equal(rigged.saturated, emulated.saturated)
    if plant is PlantKind.NONLINEAR:
        assert rigged.omega_cmd_radps is not None and emulated.omega_cmd_radps is not None
        assert np.array_equal(rigged.omega_cmd_radps, emulated.omega_cmd_radps)
        assert rigged.u_achieved is not None and emulated.u_achieved is not None
        assert np.array_equal(rigged.u_achieved, emulated.u_achieved)
    else:
        assert rigged.omega_cmd_radps is None
    assert rig_vehicle.kinematics() == emu_vehicle.kinematics()


def test_bad_flights_are_refused() -> None:
    core = build_core(Law.PD, load_gain_set("paper"), profile_for("paper").design_models(AF), prefilter=False)
    with pytest.raises(ConfigError, match=r"ticks 0\.\.9"):
        fly(core, PaperVehicle(DT), start=(0.0,) * 4, changes=[(10, (1.0, 0.0, 0.0, 0.0))], dt=DT,
            n_ticks=10)
    with pytest.raises(ConfigError, match="finite"):
        fly(core, PaperVehicle(DT), start=(0.0, 0.0, 0.0, math.nan), dt=DT, n_ticks=10)
    with pytest.raises(ConfigError, match="at least one tick"):
        fly(core, PaperVehicle(DT), start=(0.0,) * 4, dt=DT, n_ticks=0)
    with pytest.raises(ConfigError, match="unknown axis"):
        simulate_step(AxisPlant.from_tf("x", [1.0], [1.0, 1.0, 0.0]), core.laws["roll"], dt=DT)


def test_a_perturbed_paper_plant_is_a_vehicle_option() -> None:
    """The nominal options are the nominal flight; a motor lag holds the response back."""
    plant = paper_plants()["roll"]
    gains = load_gain_set("tuned")
    law = build_core(Law.PD, gains, {"roll": plant}, prefilter=True, axes=["roll"]).laws["roll"]
    nominal = simulate_step(plant, law, dt=DT)
    same = simulate_step(plant, law, dt=DT, input_gain=1.0, motor_lag_s=0.0)
    lagged = simulate_step(plant, law, dt=DT, motor_lag_s=0.04)
    assert np.array_equal(nominal.y, same.y) and np.array_equal(nominal.u, same.u)
    assert lagged.y[10] < 0.5 * nominal.y[10]


@pytest.mark.parametrize("law", [Law.PID, Law.PD2_LQR], ids=lambda law: law.cli)
def test_rig_and_emulator_fly_bit_identical_steps_in_wind(law: Law) -> None:
    """With a drag, a steady wind, a gust and Dryden turbulence set by the parameters, the
    emulator (which hands the parameters' wind to its vehicle) and the rig (a vehicle built
    with the same wind and seed) fly the same z step, bit for bit."""
    wind_params = {"AF_KDV": 0.5, "SIH_WIND_N": 4.0, "SIH_WIND_E": -2.0, "SIM_WIND_W20": 15.4,
                   "SIM_WIND_GST_N": 3.0, "SIM_WIND_GST_T0": 0.3, "SIM_WIND_GST_DUR": 0.4}
    gains = load_gain_set("nonlinear")
    values = ParamValues.from_gains(gains, AF).with_values(
        {"FCU_LAW": int(law), "COM_OF_LOSS_T": 10.0, **wind_params})
    fw = Firmware(values, "nonlinear")
    af = fw.airframe
    hold, stepped = _setpoints(PlantKind.NONLINEAR, "z")
    script = (ScriptedCommand(0.0, lambda f: f.arm()),
              ScriptedCommand(0.0, lambda f: f.set_attitude_target(*hold[:3])),
              ScriptedCommand(0.0, lambda f: f.set_z_target(hold[3])),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.OFFBOARD)),
              ScriptedCommand(T_STEP_S, lambda f: f.set_z_target(stepped[3])))
    emu_vehicle = NonlinearVehicle(af, DT, hover_state(af, z_m=ALTITUDE_M), seed=4)
    emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script, vehicle=emu_vehicle)
    ys, acts = [], []
    for _ in range(N_TICKS):
        meas = emu_vehicle.measurements()
        ys.append([meas[a].y for a in AXES])
        emu.tick()
        acts.append(fw.last)
    profile = profile_for(PlantKind.NONLINEAR)
    core = build_core(law, gains, profile.design_models(af), prefilter=gains.prefilter, airframe=af)
    rig_vehicle = NonlinearVehicle(af, DT, hover_state(af, z_m=ALTITUDE_M), seed=4,
                                   wind=wind_settings(values.get))
    rigged = fly(core, rig_vehicle, start=hold, changes=[(K_STEP, stepped)], dt=DT, n_ticks=N_TICKS,
                 record=AXES)
    assert emu_vehicle.wind == rig_vehicle.wind and emu_vehicle.wind.enabled
    assert np.array_equal(rigged.y, np.array(ys))
    assert np.array_equal(rigged.u, np.array([a.u for a in acts]))
    assert rig_vehicle.kinematics() == emu_vehicle.kinematics()
    s = rig_vehicle.kinematics()
    assert s.x_m < -0.01 and s.y_m != 0.0  # the air moved it: the wind is on


@pytest.mark.parametrize("law", [Law.PID, Law.PD2_LQR], ids=lambda law: law.cli)
def test_rig_and_emulator_fly_bit_identical_steps_on_the_estimate(law: Law) -> None:
    """With SIM_ESTIMATOR 1 (noisy, drifting instruments and the complementary filters) and a
    turbulent wind, the emulator and the rig given a Navigation of the same settings and seed fly
    the same roll step, bit for bit: the truth, the commands and the estimate."""
    extra = {"SIM_ESTIMATOR": 1, "SIM_GYRO_RW": 0.01, "AF_KDV": 0.5, "SIM_WIND_W20": 7.7}
    gains = load_gain_set("nonlinear")
    values = ParamValues.from_gains(gains, AF).with_values(
        {"FCU_LAW": int(law), "COM_OF_LOSS_T": 10.0, **extra})
    fw = Firmware(values, "nonlinear")
    af = fw.airframe
    hold, stepped = _setpoints(PlantKind.NONLINEAR, "roll")
    stepped = (math.radians(10.0), *stepped[1:])
    script = (ScriptedCommand(0.0, lambda f: f.arm()),
              ScriptedCommand(0.0, lambda f: f.set_attitude_target(*hold[:3])),
              ScriptedCommand(0.0, lambda f: f.set_z_target(hold[3])),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.OFFBOARD)),
              ScriptedCommand(T_STEP_S, lambda f: f.set_attitude_target(*stepped[:3])))
    emu_vehicle = NonlinearVehicle(af, DT, hover_state(af, z_m=ALTITUDE_M), seed=6)
    emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script, vehicle=emu_vehicle, seed=6)
    ys, acts = [], []
    for _ in range(N_TICKS):
        meas = emu_vehicle.measurements()
        ys.append([meas[a].y for a in AXES])
        emu.tick()
        acts.append(fw.last)
    core = build_core(law, gains, profile_for(PlantKind.NONLINEAR).design_models(af),
                      prefilter=gains.prefilter, airframe=af)
    rig_vehicle = NonlinearVehicle(af, DT, hover_state(af, z_m=ALTITUDE_M), seed=6,
                                   wind=wind_settings(values.get))
    settings = navigation_settings(values.get)
    assert settings is not None
    nav = Navigation(settings, DT, 6)
    rigged = fly(core, rig_vehicle, start=hold, changes=[(K_STEP, stepped)], dt=DT, n_ticks=N_TICKS,
                 record=AXES, navigation=nav)
    assert emu.navigation is not None and emu.navigation.state == nav.state
    assert np.array_equal(rigged.y, np.array(ys))
    assert np.array_equal(rigged.u, np.array([a.u for a in acts]))
    assert rig_vehicle.kinematics() == emu_vehicle.kinematics()
    assert abs(rigged.y[-1, 0] - stepped[0]) < 0.2 * stepped[0]  # the step was flown
    # The laws read the estimate, not the truth: the two differ.
    assert nav.state is not None and nav.state.roll_rad != rig_vehicle.kinematics().roll_rad


def test_the_estimator_off_flies_as_before() -> None:
    """SIM_ESTIMATOR 0 (the default) with its other parameters changed: no instruments, the
    same flight as the defaults, bit for bit."""
    gains = load_gain_set("nonlinear")
    flights = []
    for extra in ({}, {"SIM_GYRO_NOISE": 0.5, "ATT_W_ACC": 1.0, "SIM_GPS_RATE": 5.0}):
        values = ParamValues.from_gains(gains, AF).with_values({"COM_OF_LOSS_T": 10.0, **extra})
        fw = Firmware(values, "nonlinear")
        vehicle = NonlinearVehicle(AF, DT, hover_state(AF, z_m=ALTITUDE_M))
        script = (ScriptedCommand(0.0, lambda f: f.arm()),
                  ScriptedCommand(0.0, lambda f: f.set_z_target(11.0)),
                  ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.OFFBOARD)))
        emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script, vehicle=vehicle, seed=1)
        for _ in range(300):
            emu.tick()
        assert emu.navigation is None
        flights.append(vehicle.kinematics())
    assert flights[0] == flights[1] and flights[0].z_m > ALTITUDE_M


#: Faults both plants have (the sensors) and the nonlinear plant's motors; none is a failsafe.
SENSOR_FAULTS = (ScheduledFault(0.1, Fault(FailureUnit.GYRO, FailureType.WRONG)),
                 ScheduledFault(0.2, Fault(FailureUnit.ACCEL, FailureType.DELAYED)),
                 ScheduledFault(0.3, Fault(FailureUnit.BARO, FailureType.SLOW)),
                 ScheduledFault(0.4, Fault(FailureUnit.MAG, FailureType.INTERMITTENT)),
                 ScheduledFault(0.5, Fault(FailureUnit.ACCEL, FailureType.GARBAGE)),
                 ScheduledFault(0.51, Fault(FailureUnit.ACCEL, FailureType.OK)))
MOTOR_FAULTS = (ScheduledFault(0.6, Fault(FailureUnit.MOTOR, FailureType.WRONG, 4, 0.85)),
                ScheduledFault(0.7, Fault(FailureUnit.MOTOR, FailureType.DELAYED, 1)))


@pytest.mark.parametrize("law", [Law.PID, Law.PD2_LQR], ids=lambda law: law.cli)
@pytest.mark.parametrize("plant", list(PlantKind), ids=str)
def test_rig_and_emulator_fly_bit_identical_steps_under_faults(plant: PlantKind, law: Law) -> None:
    """A fault scenario (sensor faults on both plants, motor faults on the nonlinear one): the
    rig and the emulator fly the same z step, bit for bit, and not the step without faults."""
    gains = load_gain_set(GAINS[plant])
    faults = SENSOR_FAULTS + (MOTOR_FAULTS if plant is PlantKind.NONLINEAR else ())
    emulated, emu_vehicle, fw = _emulated(plant, gains, law, "z", faults)
    rigged, rig_vehicle = _rigged(plant, gains, law, "z", faults)
    assert fw.state.armed and fw.failures.total == 0
    assert np.array_equal(rigged.y, emulated.y)
    assert np.array_equal(rigged.u, emulated.u)
    assert rig_vehicle.kinematics() == emu_vehicle.kinematics()
    clean, _ = _rigged(plant, gains, law, "z")
    assert not np.array_equal(clean.y, rigged.y)
