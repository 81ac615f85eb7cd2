"""The complementary filters: they converge, track a step flown on the estimate, and switch on
and off with SIM_ESTIMATOR; the telemetry carries the instruments and the estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcu.control import build_core
from fcu.emulator import Emulator, ScriptedCommand
from fcu.estimator import (
    EstimatorGains,
    EstimatorState,
    Navigation,
    NavigationSettings,
    aligned,
    innovation_ratios,
    navigation_settings,
    update,
)
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.laws import Law
from fcu.loop import LoopConfig
from fcu.paramvalues import ParamValues
from fcu.profile import profile_for
from fcu.rig import fly
from fcu.vehicle import NonlinearVehicle
from plant.airframe import load_airframe
from plant.axes import AXES
from plant.imu import Instruments, SensorSettings
from plant.quadcopter import hover_state
from plant.state import QuadState

DT = 1e-3
AF = load_airframe()
HOVER = hover_state(AF, z_m=10.0)


def _hover_errors(est: EstimatorState, n: int, *, bias: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  gains: EstimatorGains | None = None, seed: int = 0,
                  biases: list[float] | None = None) -> np.ndarray:
    """Errors (roll, pitch, yaw, z, x, vz) of ``est`` over ``n`` ticks of a still hover (the
    instruments' final gyroscope biases into ``biases``)."""
    inst = Instruments(SensorSettings(), DT, seed)
    inst.gyro_bias[:] = bias
    errs = []
    gains = EstimatorGains() if gains is None else gains
    for _ in range(n):
        update(est, inst.sample(HOVER), DT, gains)
        errs.append((est.roll_rad, est.pitch_rad, est.yaw_rad, est.z_m - HOVER.z_m, est.x_m, est.vz_mps))
    if biases is not None:
        biases[:] = inst.gyro_bias
    return np.array(errs)


def test_aligned_hover_stays_within_its_noise() -> None:
    """20 s of hover with the default (SIH) instruments: attitude within 0.02 rad, RMS below
    0.01 rad; altitude within 0.3 m; horizontal position within 0.5 m."""
    e = _hover_errors(aligned(HOVER), 20_000)
    assert np.abs(e[:, :3]).max() < 0.02 and np.sqrt((e[:, :3] ** 2).mean()) < 0.01
    assert np.abs(e[:, 3]).max() < 0.3 and np.abs(e[:, 4]).max() < 0.5


def test_a_misaligned_estimate_converges_and_learns_the_gyro_bias() -> None:
    """Start 0.2 rad off in roll and pitch, 0.3 rad in yaw and 2 m in z, with gyroscope biases of
    0.02 rad/s: after 60 s roll and pitch are within 0.02 rad, yaw within 0.03 rad (the heading
    source is weighted less), z within 0.3 m, and the bias
    estimate within 0.005 rad/s of the truth."""
    est = aligned(HOVER)
    est.roll_rad, est.pitch_rad, est.yaw_rad, est.z_m = 0.2, -0.2, 0.3, 12.0
    bias = (0.02, -0.02, 0.02)
    final: list[float] = []
    e = _hover_errors(est, 60_000, bias=bias, seed=3, biases=final)
    assert abs(e[0, 0]) > 0.19 and abs(e[0, 3]) > 1.9  # it did start off
    assert np.abs(e[-5000:, :2]).max() < 0.02 and np.abs(e[-5000:, 2]).max() < 0.03
    assert np.abs(e[-5000:, 3]).max() < 0.3
    # Against the instruments' bias at the end: it drifted (random walk) from where it started.
    assert np.allclose((est.bias_p, est.bias_q, est.bias_r), final, atol=0.005)


def test_yaw_from_the_gyroscope_only_drifts_with_its_bias() -> None:
    """ATT_W_MAG 0: the heading source is ignored and a gyroscope bias b integrates into yaw."""
    e = _hover_errors(aligned(HOVER), 5000, bias=(0.0, 0.0, 0.01), gains=EstimatorGains(w_mag=0.0))
    assert e[-1, 2] == pytest.approx(0.05, abs=0.01)


def test_without_acceleration_compensation_a_held_tilt_is_pulled_level() -> None:
    """A tilt held while accelerating: the accelerometer reads the thrust along body z only;
    with ATT_ACC_COMP 1 the GPS-derived acceleration keeps the estimate on the tilt, with 0
    it decays towards level (the documented limitation)."""
    roll = 0.3
    acc = -AF.g_mps2 * math.tan(roll)  # y acceleration of a level-altitude roll (z up, y left)
    errors = {}
    for comp in (True, False):
        inst = Instruments(SensorSettings(), DT, 1)
        s0 = QuadState(z_m=10.0, roll_rad=roll)
        est = aligned(s0)
        for k in range(3000):
            vy = acc * k * DT
            s = QuadState(y_m=0.5 * acc * (k * DT) ** 2, z_m=10.0, vy_mps=vy, roll_rad=roll)
            update(est, inst.sample(s), DT, EstimatorGains(acc_comp=comp))
        errors[comp] = est.roll_rad - roll
    assert abs(errors[True]) < 0.03 and errors[False] < -0.1


def _values(**extra: float) -> ParamValues:
    gains = load_gain_set("nonlinear")
    return ParamValues.from_gains(gains, AF).with_values({"COM_OF_LOSS_T": 10.0, **extra})


def _flight(law: Law, axis: str, step: float, n: int, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A rig step of ``axis`` flown on the estimate: (truth, estimate) rows of the four axes."""
    gains = load_gain_set("nonlinear")
    core = build_core(law, gains, profile_for("nonlinear").design_models(AF), prefilter=gains.prefilter,
                      airframe=AF)
    settings = navigation_settings(_values(SIM_ESTIMATOR=1).get)
    assert settings is not None
    nav = Navigation(settings, DT, seed)
    estimates: list[list[float]] = []

    def on_raw(raw: object, k: int) -> None:
        e = nav.state
        if e is not None:
            estimates.append([e.roll_rad, e.pitch_rad, e.yaw_rad, e.z_m])
    nav.on_raw = on_raw
    hold = (0.0, 0.0, 0.0, 10.0)
    stepped = list(hold)
    stepped[AXES.index(axis)] += step
    vehicle = NonlinearVehicle(AF, DT, HOVER)
    f = fly(core, vehicle, start=hold, changes=[(250, stepped)], dt=DT, n_ticks=n, record=AXES,
            navigation=nav)
    e = nav.state
    assert e is not None
    estimates.append([e.roll_rad, e.pitch_rad, e.yaw_rad, e.z_m])
    return f.y, np.array(estimates)


@pytest.mark.parametrize("law", [Law.PID, Law.PD2_LQR], ids=lambda law: law.cli)
def test_a_roll_step_flown_on_the_estimate(law: Law) -> None:
    """A 10° roll step with the default instruments: the estimate stays within 0.02 rad of the
    truth (0.01 rad RMS), the truth reaches the step, altitude within 0.1 m."""
    step = math.radians(10.0)
    truth, est = _flight(law, "roll", step, 2000)
    err = est - truth
    assert np.abs(err[:, :3]).max() < 0.02 and np.sqrt((err[:, 0] ** 2).mean()) < 0.01
    assert abs(truth[-1, 0] - step) < 0.1 * step
    assert np.abs(err[:, 3]).max() < 0.1


def test_a_z_step_flown_on_the_estimate() -> None:
    """A 1 m climb: the altitude estimate within 0.15 m of the truth, which reaches the step."""
    truth, est = _flight(Law.PID, "z", 1.0, 3000)
    assert np.abs(est[:, 3] - truth[:, 3]).max() < 0.15
    assert abs(truth[-1, 3] - 11.0) < 0.1


def test_settings_from_the_parameters() -> None:
    assert navigation_settings(_values().get) is None  # SIM_ESTIMATOR 0: the exact state
    on = navigation_settings(_values(SIM_ESTIMATOR=1).get)
    assert on == NavigationSettings()  # the parameters' defaults are the models'
    tuned = navigation_settings(_values(SIM_ESTIMATOR=1, SIM_GPS_RATE=5.0, ATT_ACC_COMP=0, ATT_W_ACC=0.5).get)
    assert tuned is not None and tuned.sensors.gps_rate_hz == 5.0
    assert tuned.gains == EstimatorGains(w_acc=0.5, acc_comp=False)


def _emulator(values: ParamValues, script: tuple[ScriptedCommand, ...] = ()) -> Emulator:
    fw = Firmware(values, "nonlinear")
    return Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script,
                    vehicle=NonlinearVehicle(AF, DT, HOVER), seed=5)


def test_the_emulator_switches_to_the_estimate_and_back() -> None:
    emu = _emulator(_values())
    emu.tick()
    assert emu.navigation is None and not emu.snapshot.imu_valid and emu.snapshot.imu_gyro == (0.0, 0.0, 0.0)
    fw = emu.firmware
    fw.set_param("SIM_ESTIMATOR", 1)
    emu.tick()  # the parameter takes effect after this tick's laws
    emu.tick()
    nav = emu.navigation
    assert nav is not None and nav.state is not None
    snap = emu.snapshot
    assert snap.imu_valid and snap.imu_accel[2] == pytest.approx(AF.g_mps2, abs=6.0)
    assert snap.estimate_position[2] == pytest.approx(10.0, abs=0.1)
    fw.set_param("SIM_GPS_NOISE", 1.0)
    emu.tick()
    assert emu.navigation is nav and nav.instruments.settings.gps_noise_m == 1.0  # the estimate carries on
    fw.set_param("SIM_ESTIMATOR", 0)
    emu.tick()
    assert emu.navigation is None


def test_the_paper_plants_ignore_the_estimator() -> None:
    values = ParamValues.from_gains(load_gain_set("tuned"), AF).with_values({"SIM_ESTIMATOR": 1})
    emu = Emulator(Firmware(values, "paper"), LoopConfig(rate_hz=1.0 / DT, speedup=None))
    emu.tick()
    assert emu.navigation is None and not emu.snapshot.imu_valid


def test_highres_imu_and_odometry_on_the_wire() -> None:
    """With the estimator on, the streams carry the readings (FRD: z ≈ −g level), the
    estimate (NED: down = −10 m) and its status; with it off they send nothing."""
    from mavlink_bridge.telemetry import ESTIMATOR_FLAGS, STREAMS_BY_ID, TelemetryInput, mav

    imu, odo = STREAMS_BY_ID[mav.MAVLINK_MSG_ID_HIGHRES_IMU], STREAMS_BY_ID[mav.MAVLINK_MSG_ID_ODOMETRY]
    status = STREAMS_BY_ID[mav.MAVLINK_MSG_ID_ESTIMATOR_STATUS]
    off = _emulator(_values())
    off.tick()
    fw = off.firmware
    inp = TelemetryInput(off.snapshot, fw.mode, fw.state, (47.0, 8.0, 400.0), AF.omega_max_radps)
    assert imu.messages(inp) == [] and odo.messages(inp) == [] and status.messages(inp) == []
    on = _emulator(_values(SIM_ESTIMATOR=1))
    for _ in range(3):
        on.tick()
    fw = on.firmware
    inp = TelemetryInput(on.snapshot, fw.mode, fw.state, (47.0, 8.0, 400.0), AF.omega_max_radps)
    (m,) = imu.messages(inp)
    assert m.zacc == pytest.approx(-AF.g_mps2, abs=6.0) and m.pressure_alt == pytest.approx(410.0, abs=1.0)
    assert 960.0 < m.abs_pressure < 970.0 and m.fields_updated & 0x3F == 0x3F
    (o,) = odo.messages(inp)
    assert o.z == pytest.approx(-10.0, abs=0.1) and o.frame_id == mav.MAV_FRAME_LOCAL_NED
    assert o.child_frame_id == mav.MAV_FRAME_BODY_FRD and o.q[0] == pytest.approx(1.0, abs=1e-3)
    (st,) = status.messages(inp)
    assert st.flags == ESTIMATOR_FLAGS and 0.0 <= st.pos_vert_ratio < 1.0 and 0.0 <= st.mag_ratio < 1.0
    assert st.pos_horiz_accuracy == pytest.approx(0.2) and st.pos_vert_accuracy == pytest.approx(0.14)


def test_innovation_ratios_are_ekf2s_form() -> None:
    e = aligned(HOVER)
    e.innov_gps_v_mps, e.innov_gps_m, e.innov_baro_m, e.innov_heading_rad = 0.077, 0.5, -0.7, 0.15
    ratios = innovation_ratios(e, SensorSettings())
    assert ratios == pytest.approx(((1 / 5) ** 2, (0.5 / 1.0) ** 2, 1.0, 1.0))
    assert innovation_ratios(e, SensorSettings(baro_noise_m=0.0))[2] == 0.0


def test_realign_starts_again_on_the_vehicle_after_a_reset() -> None:
    """After a reset (a crash: the vehicle put on the ground) the estimate aligns on the new
    state and the accelerometer does not read the jump of velocity."""
    nav = Navigation(NavigationSettings(SensorSettings(accel_noise_mps2=0.0, accel_rw_mps2_rts=0.0)), DT, 0)
    nav.read(QuadState(z_m=10.0, vz_mps=-8.0))
    nav.realign()
    ground = QuadState(x_m=3.0)
    meas = nav.read(ground)
    assert meas["z"].y == pytest.approx(0.0, abs=0.05)
    assert nav.kinematics().x_m == pytest.approx(3.0, abs=0.01)
    raw = nav.raw
    assert raw is not None and raw.accel == pytest.approx([0.0, 0.0, AF.g_mps2])


def test_the_offline_step_flies_on_the_estimate_too() -> None:
    """tools.flights.fly_set(..., navigation=) flies the firmware's step on the estimate: the
    same seed the same run, another seed another; the truth still meets the step (overshoot
    below the spec's 10 %), but not the paper's 1 % bands (docs/disturbances.md)."""
    from tools import flights
    from tools.grading import StepSpec, check_spec, step_metrics

    gs = load_gain_set("nonlinear")
    step = math.radians(10.0)
    exact = flights.fly_set(gs, Law.PD2_LQR, "roll", AF, dt=DT, amplitude=step)
    runs = [flights.fly_set(gs, Law.PD2_LQR, "roll", AF, dt=DT, amplitude=step,
                            navigation=NavigationSettings(), seed=seed) for seed in (1, 1, 2)]
    assert np.array_equal(runs[0].y, runs[1].y) and not np.array_equal(runs[0].y, runs[2].y)
    assert not np.array_equal(runs[0].y, exact.y)
    run = runs[0]
    metrics = step_metrics(run.t_s, run.y, reference=run.reference)
    checks = {c.name: c.passed for c in check_spec(run.t_s, run.y, metrics, StepSpec.paper())}
    assert checks["overshoot < 10%"] and not all(checks.values())
    assert abs(run.y[-1] - step) < 0.05 * step
