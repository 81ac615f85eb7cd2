"""``tools.robustness``: the tuned gains against a perturbed plant, flown by ``tools.flights``."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from fcu.gains import build_law, load_gain_set
from fcu.laws import Law
from fcu.simulate import simulate_step
from plant.airframe import load_airframe
from plant.axes import AXES
from plant.errors import ConfigError
from plant.linear import AxisPlant, paper_plants
from tools import flights
from tools import robustness as rb

NOMINAL = rb.CASES[0]


def _case(name: str) -> rb.Case:
    return next(c for c in rb.CASES if c.name == name)


def test_the_cases() -> None:
    assert [(c.mass_scale, c.inertia_scale, c.motor_tau_scale) for c in rb.CASES] == [
        (1.0, 1.0, 1.0), (1.2, 1.0, 1.0), (0.8, 1.0, 1.0), (1.0, 1.2, 1.0), (1.0, 0.8, 1.0), (1.0, 1.0, 2.0)]


@pytest.mark.parametrize("law", [Law.PD, Law.LQR, Law.PD2_LQR])
@pytest.mark.parametrize("axis", ["roll", "z"])
def test_nominal_case_is_the_firmware_run(law: Law, axis: str) -> None:
    """Given the nominal case, the perturbed flight is exactly fcu.simulate.simulate_step."""
    gains = replace(load_gain_set("paper"), prefilter=True)
    g = gains.gains(law, axis)
    plant = paper_plants()[axis]
    ours = rb.fly(gains, law, axis, NOMINAL)
    ref = simulate_step(plant, build_law(law, g, plant, prefilter=True), dt=1e-3)
    assert np.array_equal(ours.y, ref.y) and np.array_equal(ours.u, ref.u)


def test_mass_scales_only_z_and_inertia_only_attitude() -> None:
    heavy, wide = _case("mass +20%"), _case("inertia +20%")
    assert rb.paper_input_gain("z", heavy) == pytest.approx(1 / 1.2)
    assert rb.paper_input_gain("roll", heavy) == 1.0
    assert rb.paper_input_gain("yaw", wide) == pytest.approx(1 / 1.2)
    assert rb.paper_input_gain("z", wide) == 1.0
    assert rb.paper_motor_lag_s(NOMINAL, load_airframe()) == 0.0
    assert rb.paper_motor_lag_s(_case("motor τ ×2"), load_airframe()) == pytest.approx(0.04)


def test_input_gain_is_the_transfer_function_scaled() -> None:
    """Scaling B by 1/1.2 flies like the transfer function with its numerator divided by 1.2."""
    plant = paper_plants()["pitch"]
    g = load_gain_set("paper").gains(Law.PD, "pitch")
    ours = flights.fly_paper(Law.PD, g, plant, prefilter=False, dt=1e-3, input_gain=1 / 1.2)
    scaled = AxisPlant.from_tf("pitch", [v / 1.2 for v in plant.num], plant.den)
    ref = simulate_step(scaled, build_law(Law.PD, g, plant), dt=1e-3)
    assert np.allclose(ours.y, ref.y, rtol=0.0, atol=1e-12)


def test_motor_lag_slows_the_response_and_vanishes_when_short() -> None:
    plant = paper_plants()["roll"]
    g = load_gain_set("paper").gains(Law.PD, "roll")
    nominal = simulate_step(plant, build_law(Law.PD, g, plant), dt=1e-3)
    tiny = flights.fly_paper(Law.PD, g, plant, prefilter=False, dt=1e-3, motor_lag_s=1e-7)
    slow = flights.fly_paper(Law.PD, g, plant, prefilter=False, dt=1e-3, motor_lag_s=0.04)
    assert np.allclose(tiny.y, nominal.y, atol=1e-4)
    assert slow.y[10] < 0.5 * nominal.y[10]  # held back at 10 ms (it then overshoots: less damping)
    assert slow.y[-1] == pytest.approx(nominal.y[-1], abs=1e-6)  # the lag has unit DC gain


def test_perturbed_airframe() -> None:
    af = load_airframe()
    p = rb.perturbed_airframe(af, rb.Case("x", mass_scale=1.2, inertia_scale=0.8, motor_tau_scale=2.0))
    assert p.mass_kg == pytest.approx(1.2 * af.mass_kg)
    assert (p.ixx_kgm2, p.iyy_kgm2, p.izz_kgm2) == pytest.approx(
        (0.8 * af.ixx_kgm2, 0.8 * af.iyy_kgm2, 0.8 * af.izz_kgm2))
    assert p.motor_tau_s == pytest.approx(2 * af.motor_tau_s)
    assert p.thrust_factor_b == af.thrust_factor_b
    with pytest.raises(ConfigError, match="positive"):
        rb.Case("bad", mass_scale=0.0)
    with pytest.raises(ConfigError, match="cannot lift"):  # too heavy for the rotors
        rb.perturbed_airframe(af, rb.Case("lead", mass_scale=5.0))


def test_nonlinear_nominal_case_is_the_nominal_flight() -> None:
    af = load_airframe()
    g = flights.hold_gains("roll", af)
    ours = flights.fly_nonlinear(Law.PD, "roll", g, af, dt=1e-3, horizon_s=0.5,
                                 flown=rb.perturbed_airframe(af, NOMINAL))
    ref = flights.fly_nonlinear(Law.PD, "roll", g, af, dt=1e-3, horizon_s=0.5)
    assert np.array_equal(ours.y, ref.y)


def test_nonlinear_set_is_flown_the_firmware_way() -> None:
    """Nominal robustness of a nonlinear set = tools.flights.fly_set (one law on all axes)."""
    af = load_airframe()
    gs = load_gain_set("nonlinear")
    ours = rb.fly(gs, Law.PID, "pitch", NOMINAL, horizon_s=0.5)
    ref = flights.fly_set(gs, Law.PID, "pitch", af, dt=1e-3, horizon_s=0.5)
    assert np.array_equal(ours.y, ref.y)


def test_nonlinear_mass_off_keeps_the_controller_nominal() -> None:
    """A heavier vehicle with the nominal thrust feed-forward sinks on a z step's start."""
    af = load_airframe()
    g = flights.hold_gains("z", af)
    heavy = flights.fly_nonlinear(Law.PD, "z", g, af, dt=1e-3, horizon_s=0.3,
                                  flown=rb.perturbed_airframe(af, _case("mass +20%")))
    nominal = flights.fly_nonlinear(Law.PD, "z", g, af, dt=1e-3, horizon_s=0.3,
                                    flown=rb.perturbed_airframe(af, NOMINAL))
    assert heavy.y[-1] < nominal.y[-1]


def test_robustness_grades_every_case() -> None:
    gains = replace(load_gain_set("paper"), prefilter=True)
    out = rb.robustness(gains, cases=rb.CASES[:2])
    assert set(out) == {"roll", "pitch", "yaw", "z"}
    pd_roll = out["roll"][Law.PD]
    assert set(pd_roll) == {"nominal", "mass +20%"}
    assert pd_roll["nominal"].passed and pd_roll["nominal"].metrics is not None
    assert "Runs meeting the §4 specification" in rb.format_table(out, rb.CASES[:2])


def test_cli_bad_input_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert rb.main(["--gains", "/nonexistent.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("robustness: error: ") and err.count("\n") == 1


def test_per_axis_inertia_and_rotor_factors() -> None:
    af = load_airframe()
    c = rb.Case("x", inertia_scale=1.1, ixx_scale=0.9, izz_scale=1.2, thrust_scale=0.95, drag_scale=1.1)
    p = rb.perturbed_airframe(af, c)
    assert (p.ixx_kgm2, p.iyy_kgm2, p.izz_kgm2) == pytest.approx(
        (0.99 * af.ixx_kgm2, 1.1 * af.iyy_kgm2, 1.32 * af.izz_kgm2))
    assert (p.thrust_factor_b, p.drag_factor_d) == pytest.approx((0.95 * af.thrust_factor_b,
                                                                  1.1 * af.drag_factor_d))
    assert rb.paper_input_gain("roll", c) == pytest.approx(0.95 / 0.99)
    assert rb.paper_input_gain("pitch", c) == pytest.approx(0.95 / 1.1)
    assert rb.paper_input_gain("yaw", c) == pytest.approx(1.1 / 1.32)
    assert rb.paper_input_gain("z", rb.Case("m", mass_scale=1.2, thrust_scale=0.9)) == pytest.approx(0.75)


@pytest.mark.parametrize(("kw", "match"), [
    ({"ixx_scale": -1.0}, "positive"), ({"noise_scale": -0.1}, ">= 0"), ({"motor_thrust": 0.0}, r"\(0, 1\]"),
    ({"faulty_motor": 5}, "1..4"), ({"wind_east_mps": math.inf}, "finite"), ({"seed": -1}, ">= 0")])
def test_bad_case_factors(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        rb.Case("bad", **kw)


def test_instruments_faults_and_wind_of_a_case() -> None:
    assert rb.navigation(NOMINAL) is None and rb.faults(NOMINAL) == () and rb.wind(NOMINAL) is None
    nav = rb.navigation(rb.Case("n", noise_scale=0.5))
    assert nav is not None and nav.sensors.gyro_noise_radps == pytest.approx(0.5 * 0.07)
    assert nav.sensors.gps_rate_hz == 20.0  # the rates are not scaled
    (f,) = rb.faults(rb.Case("f", motor_thrust=0.8, faulty_motor=3))
    assert (f.t_s, f.fault.instance, f.fault.thrust) == (0.0, 3, 0.8)
    w = rb.wind(rb.Case("w", wind_north_mps=2.0, turbulence_w20_mps=3.0))
    assert w is not None and (w.north_mps, w.east_mps, w.w20_mps) == (2.0, 0.0, 3.0)


def test_the_paper_plants_refuse_what_they_do_not_have() -> None:
    with pytest.raises(ConfigError, match="nonlinear plant only"):
        rb.fly(load_gain_set("paper"), Law.PD, "roll", rb.Case("n", noise_scale=1.0))


def test_a_noisy_case_flies_on_the_estimate_seeded_by_the_case() -> None:
    gs = load_gain_set("nonlinear")
    noisy = rb.Case("n", noise_scale=1.0, seed=5)
    a = rb.fly(gs, Law.PD, "roll", noisy, horizon_s=0.3)
    assert np.array_equal(a.y, rb.fly(gs, Law.PD, "roll", noisy, horizon_s=0.3).y)
    assert not np.array_equal(a.y, rb.fly(gs, Law.PD, "roll", replace(noisy, seed=6), horizon_s=0.3).y)
    assert not np.array_equal(a.y, rb.fly(gs, Law.PD, "roll", NOMINAL, horizon_s=0.3).y)


def test_a_motor_fault_is_flown_the_firmware_way() -> None:
    af = load_airframe()
    gs = load_gain_set("nonlinear")
    weak = rb.Case("f", motor_thrust=0.7, faulty_motor=2, seed=4)
    ours = rb.fly(gs, Law.PID, "z", weak, horizon_s=0.3)
    (fault,) = rb.faults(weak)
    ref = flights.fly_nonlinear(Law.PID, "z", gs.gains(Law.PID, "z"), af, dt=1e-3, horizon_s=0.3,
                                others={a: gs.gains(Law.PID, a) for a in AXES},
                                others_law=Law.PID, faults=(fault,), seed=4)
    assert np.array_equal(ours.y, ref.y)
    assert not np.array_equal(ours.y, rb.fly(gs, Law.PID, "z", NOMINAL, horizon_s=0.3).y)
    assert rb.unflyable(weak, "paper") and not rb.unflyable(weak, "nonlinear")


def test_wind_acts_through_the_air_drag_of_the_case() -> None:
    gs = load_gain_set("nonlinear")
    still = rb.fly(gs, Law.PD, "roll", NOMINAL, horizon_s=0.3)
    breeze = rb.Case("w", wind_east_mps=5.0)
    assert np.array_equal(rb.fly(gs, Law.PD, "roll", breeze, horizon_s=0.3).y, still.y)  # no drag, no force
    assert rb.perturbed_airframe(load_airframe(), replace(breeze, air_drag_nspm=1.0)).linear_drag_nspm == 1.0
    windy = rb.fly(gs, Law.PD, "roll", replace(breeze, air_drag_nspm=1.0), horizon_s=0.3)
    assert not np.array_equal(windy.y, still.y)
