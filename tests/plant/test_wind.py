"""The air of the nonlinear plant (plant.wind): the Dryden model's statistics, the wind's
observable effect on a flight, seeding, and still air being no model at all.

Statistical bounds. The turbulence is flown at h = 5 m, W20 = 15 m/s (moderate), V = 10 m/s
(the mean wind), dt = 0.05 s for 30 000 s (600 000 steps). The longest correlation time is
u's, τ_u = L_u / V = 3.66 s; the relative standard error of a variance estimated over T
is about √(2τ/T) = 1.6 % for u (0.6 % for w), so the 5 % bound on the variance is three
standard errors. The Welch PSD (segments of 4096 samples, ~290 averages, 6 % per bin) is
averaged over five logarithmic bands from 0.02 to 2 Hz (a tenth of the Nyquist
frequency, where aliasing of the sampled process adds under 3 %) and must be within
15 % of the Dryden PSD averaged over the same frequencies. The runs are seeded, so the
outcome is fixed; the bounds say how far an unlucky seed could fall.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch

from fcu.control import build_core
from fcu.emulator import Emulator, ScriptedCommand
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.laws import Law
from fcu.loop import LoopConfig
from fcu.modes import FlightMode
from fcu.paramvalues import ParamValues
from fcu.profile import profile_for
from fcu.rig import Flight, fly
from fcu.vehicle import NonlinearVehicle, wind_settings
from plant.airframe import load_airframe
from plant.quadcopter import Quadcopter, dynamics, hover_state, pack_state
from plant.wind import (
    WindSettings,
    air_velocity,
    dryden_parameters,
    dryden_psd,
    new_wind_state,
    second_order_step,
)

DT = 1e-3
AF = load_airframe()
#: A drag for the flights: k = 0.5 N/(m/s) on the 1.2 kg quad (PX4's SIH uses 1.0 for 1 kg).
KDV = 0.5
AF_DRAG = replace(AF, linear_drag_nspm=KDV)
H_M, W20, WIND = 5.0, 15.0, 10.0


def _turbulence(seed: int = 3, n: int = 600_000, dt: float = 0.05) -> np.ndarray:
    """n samples (x, y, z) of the air with a 10 m/s wind from north and W20 = 15 m/s."""
    state = new_wind_state(seed)
    s = WindSettings(north_mps=WIND, w20_mps=W20)
    return np.array([air_velocity(state, s, H_M, 0.0, 0.0, dt) for _ in range(n)])


@pytest.fixture(scope="module")
def turbulence() -> np.ndarray:
    return _turbulence()


def test_the_low_altitude_parameters_are_mil_f_8785c() -> None:
    p = dryden_parameters(H_M, W20)
    h_ft = H_M / 0.3048
    assert p.sigma_w == pytest.approx(0.1 * W20)
    assert p.sigma_u == p.sigma_v == pytest.approx(p.sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4)
    assert p.length_w == pytest.approx(H_M)
    assert p.length_u == p.length_v == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048)
    # Below 10 ft and above 1000 ft the model's edges hold.
    assert dryden_parameters(0.0, W20) == dryden_parameters(10 * 0.3048, W20)
    assert dryden_parameters(1e4, W20) == dryden_parameters(1000 * 0.3048, W20)


def test_the_psd_formulas_integrate_to_the_variance() -> None:
    f = np.linspace(0.0, 2000.0, 2_000_001)
    for longitudinal in (True, False):
        s = dryden_psd(f, 2.0, 30.0, 10.0, longitudinal=longitudinal)
        assert np.trapezoid(s, f) == pytest.approx(4.0, rel=2e-3)


def test_the_second_order_step_is_exact_at_small_and_large_steps() -> None:
    """The step's noise keeps the stationary covariance [[1, 1/2], [1/2, 1/2]] at any r."""
    p = np.array([[1.0, 0.5], [0.5, 0.5]])
    for r in (1e-7, 1e-3, 0.05, 0.5, 0.999, 1.0, 3.0, 1e3):
        a, l11, l21, l22 = second_order_step(r)
        phi = a * np.array([[1.0, 0.0], [r, 1.0]])
        chol = np.array([[l11, 0.0], [l21, l22]])
        assert phi @ p @ phi.T + chol @ chol.T == pytest.approx(p, rel=1e-9, abs=1e-15)


def test_turbulence_variance_matches_the_model(turbulence: np.ndarray) -> None:
    p = dryden_parameters(H_M, W20)
    # The mean wind from north blows along -x: u along x, v along y, w along z.
    u = turbulence[:, 0] + WIND
    v, w = turbulence[:, 1], turbulence[:, 2]
    assert abs(u.mean()) < 0.05 * p.sigma_u and abs(w.mean()) < 0.05 * p.sigma_w
    assert u.var() == pytest.approx(p.sigma_u**2, rel=0.05)
    assert v.var() == pytest.approx(p.sigma_v**2, rel=0.05)
    assert w.var() == pytest.approx(p.sigma_w**2, rel=0.05)


def test_turbulence_spectrum_matches_the_dryden_psd(turbulence: np.ndarray) -> None:
    p = dryden_parameters(H_M, W20)
    fs = 20.0
    edges = np.geomspace(0.02, 2.0, 6)
    components = ((turbulence[:, 0] + WIND, p.sigma_u, p.length_u, True),
                  (turbulence[:, 1], p.sigma_v, p.length_v, False),
                  (turbulence[:, 2], p.sigma_w, p.length_w, False))
    for x, sigma, length, longitudinal in components:
        f, pxx = welch(x, fs=fs, nperseg=4096)
        model = dryden_psd(f, sigma, length, WIND, longitudinal=longitudinal)
        for lo, hi in itertools.pairwise(edges):
            band = (f >= lo) & (f < hi)
            assert pxx[band].mean() == pytest.approx(model[band].mean(), rel=0.15), (longitudinal, lo, hi)


def test_the_same_seed_gives_the_same_air_and_another_seed_other_air() -> None:
    a, b, c = _turbulence(5, 2000, DT), _turbulence(5, 2000, DT), _turbulence(6, 2000, DT)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_the_gust_is_a_1_cosine_pulse() -> None:
    s = WindSettings(gust_north_mps=4.0, gust_east_mps=-2.0, gust_start_s=0.5, gust_duration_s=1.0)
    state = new_wind_state(0)
    air = np.array([air_velocity(state, s, 10.0, 0.0, 0.0, 0.01) for _ in range(300)])
    t = np.arange(300) * 0.01
    shape = np.where((t >= 0.5) & (t <= 1.5), 0.5 * (1.0 - np.cos(2.0 * np.pi * (t - 0.5))), 0.0)
    assert air[:, 0] == pytest.approx(-4.0 * shape, abs=1e-12)  # from north: towards -x
    assert air[:, 1] == pytest.approx(-2.0 * shape, abs=1e-12)  # from west (negative from east): -y
    assert air[100, 0] == pytest.approx(-4.0)  # the peak at t0 + T/2
    assert not np.any(air[:, 2])


def _hover_flight(vehicle: NonlinearVehicle, seconds: float = 8.0) -> Flight:
    """Level attitude held at 10 m (OFFBOARD attitude: no position control) with PD2-LQR."""
    gains = load_gain_set("nonlinear")
    profile = profile_for("nonlinear")
    core = build_core(Law.PD2_LQR, gains, profile.design_models(AF_DRAG), prefilter=gains.prefilter,
                      airframe=AF_DRAG)
    return fly(core, vehicle, start=(0.0, 0.0, 0.0, 10.0), dt=DT, n_ticks=int(seconds / DT))


def test_still_air_is_no_wind_model() -> None:
    """A vehicle told the default (still) air flies as one never told of air, and the plant
    stepped with wind=None as before; without drag even a gale changes nothing."""
    plain = NonlinearVehicle(AF, DT, hover_state(AF, z_m=10.0))
    still = NonlinearVehicle(AF, DT, hover_state(AF, z_m=10.0), wind=WindSettings(), seed=9)
    gale = NonlinearVehicle(AF, DT, hover_state(AF, z_m=10.0), wind=WindSettings(north_mps=20.0))
    a, b, c = _hover_flight(plain, 1.0), _hover_flight(still, 1.0), _hover_flight(gale, 1.0)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u) and np.array_equal(a.y, c.y)
    assert plain.kinematics() == still.kinematics() == gale.kinematics()
    q1, q2 = Quadcopter(AF, hover_state(AF, z_m=1.0)), Quadcopter(AF, hover_state(AF, z_m=1.0))
    w = AF.hover_omega_radps
    for _ in range(100):
        q1.step([w, w, w, w], DT)
        q2.step([w, w, w, w], DT, (0.0, 0.0, 0.0))
    assert q1.state == q2.state


def test_steady_wind_makes_an_attitude_hold_drift_downwind() -> None:
    """OFFBOARD attitude holds level, not position: the wind from north carries the vehicle
    south (-x) towards the wind's speed (terminal: air-relative speed 0, time constant m/k)."""
    vehicle = NonlinearVehicle(AF_DRAG, DT, hover_state(AF_DRAG, z_m=10.0), wind=WindSettings(north_mps=5.0))
    flight = _hover_flight(vehicle, 8.0)
    s = vehicle.kinematics()
    expected_vx = -5.0 * (1.0 - math.exp(-KDV / AF.mass_kg * 8.0))
    assert s.vx_mps == pytest.approx(expected_vx, rel=0.02)
    assert s.x_m < -10.0 and abs(s.y_m) < 1e-9
    assert flight.y[-1, 3] == pytest.approx(10.0, abs=0.05)  # the altitude law held z


def test_steady_wind_makes_hold_lean_into_the_wind_and_keep_its_position() -> None:
    """HOLD (position control) in a 5 m/s wind from north: the vehicle pitches north (into
    the wind) by atan(k W / m g), and stays near where it was."""
    values = ParamValues.from_gains(load_gain_set("nonlinear"), AF).with_values(
        {"AF_KDV": KDV, "SIH_WIND_N": 5.0})
    fw = Firmware(values, "nonlinear")
    vehicle = NonlinearVehicle(fw.airframe, DT, hover_state(fw.airframe, z_m=10.0))
    script = (ScriptedCommand(0.0, lambda f: f.arm()), ScriptedCommand(0.0, lambda f: f.set_mode(
        FlightMode.AUTO_LOITER)))
    emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None), script=script, vehicle=vehicle)
    assert vehicle.wind == WindSettings(north_mps=5.0)  # the parameters' wind, handed over
    for _ in range(int(20.0 / DT)):
        emu.tick()
    assert fw.mode is FlightMode.AUTO_LOITER
    s = vehicle.kinematics()
    assert s.pitch_rad == pytest.approx(math.atan(KDV * 5.0 / AF.hover_thrust_n), rel=0.03)
    assert abs(s.roll_rad) < 1e-3
    assert math.hypot(s.x_m, s.y_m) < 0.5 and abs(s.vx_mps) < 0.05
    # The wind stops (a parameter, as with MAVProxy): the vehicle levels again.
    assert fw.set_param("SIH_WIND_N", 0.0)
    for _ in range(int(10.0 / DT)):
        emu.tick()
    assert vehicle.wind == WindSettings()
    assert abs(vehicle.kinematics().pitch_rad) < 0.01


def test_turbulence_shakes_a_hover_the_same_way_for_a_seed() -> None:
    def flown(seed: int) -> tuple[Flight, NonlinearVehicle]:
        v = NonlinearVehicle(AF_DRAG, DT, hover_state(AF_DRAG, z_m=10.0), seed=seed,
                             wind=wind_settings(ParamValues.from_gains(load_gain_set("nonlinear"), AF_DRAG)
                                                .with_values({"SIM_WIND_W20": 15.4, "SIH_WIND_E": 3.0}).get))
        return _hover_flight(v, 2.0), v
    (a, va), (b, vb), (c, _) = flown(1), flown(1), flown(2)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u) and va.kinematics() == vb.kinematics()
    assert not np.array_equal(a.u, c.u)
    assert va.kinematics().y_m != 0.0  # the air moved it



def test_the_drag_is_in_the_plant_dynamics_and_optional_in_an_airframe_file(tmp_path: Path) -> None:
    x = pack_state(replace(hover_state(AF_DRAG, z_m=5.0), vx_mps=2.0, vy_mps=-1.0, vz_mps=0.5))
    u = x[12:].copy()
    with_drag, without = dynamics(0.0, x, u, AF_DRAG), dynamics(0.0, x, u, AF)
    assert with_drag[3:6] - without[3:6] == pytest.approx(-KDV / AF.mass_kg * np.array([2.0, -1.0, 0.5]))
    assert np.array_equal(with_drag[6:], without[6:])
    shipped = (resources.files("plant") / "data" / "airframe.yaml").read_text(encoding="utf-8")
    path = tmp_path / "older.yaml"  # a file written before the drag existed
    path.write_text("".join(line for line in shipped.splitlines(True) if not line.startswith("linear_drag")),
                    encoding="utf-8")
    assert load_airframe(path) == AF and AF.linear_drag_nspm == 0.0


def test_wind_on_a_vehicle_without_drag_is_a_warning() -> None:
    """Wind set in flight on a vehicle made without drag cannot act: the ground station is told."""
    fw = Firmware(ParamValues.from_gains(load_gain_set("nonlinear"), AF), "nonlinear")
    emu = Emulator(fw, LoopConfig(rate_hz=1.0 / DT, speedup=None))
    emu.tick()
    fw.drain_events()
    assert fw.set_param("SIH_WIND_N", 5.0)
    emu.tick()
    texts = [e.text for e in fw.drain_events()]
    assert any("no drag (AF_KDV was 0" in t for t in texts), texts
