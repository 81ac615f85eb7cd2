"""The six laws, given/when/then."""

from __future__ import annotations

import math

import pytest

from fcu.laws import LQR, PD, PD2LQR, PDLQR, PID, PLQR, AxisMeasurement, FilteredDerivative, Law
from plant.errors import ConfigError, SimulationError

DT = 1e-3


def test_law_names_and_encoding() -> None:
    assert [law.value for law in Law] == [0, 1, 2, 3, 4, 5]
    assert [law.label for law in Law] == ["PID", "PD", "LQR", "P-LQR", "PD-LQR", "PD2-LQR"]
    assert [law.cli for law in Law] == ["pid", "pd", "lqr", "plqr", "pdlqr", "pd2lqr"]
    assert Law.parse("PD2-LQR") is Law.parse("pd2lqr") is Law.parse("5") is Law.PD2_LQR
    with pytest.raises(ConfigError, match="unknown control law 'pdd'"):
        Law.parse("pdd")


def test_backward_euler_derivative_matches_its_difference_equation() -> None:
    n = 200.0
    d = FilteredDerivative(n)
    d.reset(0.0)
    # Given a unit ramp, the first output is N·dt/(1+N·dt) of the slope ...
    assert d.update(DT, DT) == pytest.approx(n * DT / (1 + n * DT))
    # ... and the filtered derivative converges to the slope.
    for k in range(2, 200):
        out = d.update(k * DT, DT)
    assert out == pytest.approx(1.0, rel=1e-9)


def test_raw_derivative_and_first_sample_seeding() -> None:
    d = FilteredDerivative(None)
    assert d.update(5.0, DT) == 0.0  # first sample only seeds the history: no kick
    assert d.update(5.002, DT) == pytest.approx(2.0)
    with pytest.raises(ConfigError, match="positive"):
        FilteredDerivative(-1.0)


def test_pd_has_no_derivative_kick_on_a_setpoint_step() -> None:
    law = PD(kp=10.0, kd=2.0, deriv_filter_radps=100.0)
    law.reset(AxisMeasurement(0.0))
    # Given the vehicle at rest, when the reference steps, then u is the P term alone.
    assert law.update(1.0, AxisMeasurement(0.0), DT) == pytest.approx(10.0)
    # When y moves, the derivative term opposes the motion.
    assert law.update(1.0, AxisMeasurement(0.01), DT) < 10.0 * 0.99


def test_pid_integrates_and_antiwindup_freezes_the_integral() -> None:
    law = PID(kp=1.0, ki=10.0, kd=0.0)
    for _ in range(100):
        law.update(1.0, AxisMeasurement(0.0), DT)
    assert law.integral == pytest.approx(1.0)
    # When the actuator reports saturation in the error's direction, the integral holds.
    for _ in range(100):
        law.update(1.0, AxisMeasurement(0.0), DT, limit=True)
    assert law.integral == pytest.approx(1.0)
    # An error that would unwind the saturation still integrates.
    law.update(-1.0, AxisMeasurement(0.0), DT, limit=True)
    assert law.integral < 1.0


def test_pid_output_clamp_limits_u_and_the_integral() -> None:
    law = PID(kp=100.0, ki=100.0, kd=0.0, u_limit=5.0)
    for _ in range(1000):
        u = law.update(1.0, AxisMeasurement(0.0), DT)
    assert u == 5.0
    assert law.integral == 0.0


def test_lqr_family_equations() -> None:
    k = (0.5, 2.0)
    m = AxisMeasurement(0.2, (0.1, 0.2))
    kx = 0.5 * 0.1 + 2.0 * 0.2
    assert LQR(k=k).update(1.0, m, DT) == pytest.approx(1.0 - kx)
    assert PLQR(k=k, kp=3.0).update(1.0, m, DT) == pytest.approx(1.0 - kx + 3.0 * 0.8)
    pdlqr = PDLQR(k=k, kp=3.0, kd=0.5)
    pdlqr.reset(AxisMeasurement(0.1, (0.0, 0.1)))
    assert pdlqr.update(1.0, m, DT) == pytest.approx(1.0 - kx + 3.0 * 0.8 - 0.5 * 0.1 / DT)
    pd2 = PD2LQR(k=k, kp=3.0, kd1=0.0, kd2=1e-3)
    ys = [0.0, 1e-3, 4e-3, 9e-3]  # y = t²·1000/… : constant second difference 2e-3 per dt²
    for y in ys:
        u = pd2.update(0.0, AxisMeasurement(y, (0.0, 0.0)), DT)
    assert u == pytest.approx(-3.0 * ys[-1] - 1e-3 * 2e-3 / DT**2)


def test_prefilter_scales_the_reference() -> None:
    law = PLQR(k=(0.0,), kp=1.0, prefilter=2.0)
    assert law.update(1.0, AxisMeasurement(0.0, (0.0,)), DT) == pytest.approx(4.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_inputs_raise(bad: float) -> None:
    for law in (PID(kp=1, ki=1, kd=1), PD(kp=1, kd=1), LQR(k=(1.0,))):
        with pytest.raises(SimulationError, match="not finite"):
            law.update(bad, AxisMeasurement(0.0, (0.0,)), DT)
        with pytest.raises(SimulationError, match="not finite"):
            law.update(1.0, AxisMeasurement(bad, (0.0,)), DT)


def test_lqr_refuses_a_state_of_the_wrong_size_and_bad_gains() -> None:
    with pytest.raises(SimulationError, match="state of 2"):
        LQR(k=(1.0, 2.0)).update(1.0, AxisMeasurement(0.0, (0.0,)), DT)
    with pytest.raises(ConfigError, match="finite"):
        PD(kp=math.nan, kd=1.0)


@pytest.mark.parametrize("make", [
    lambda: PID(kp=2.0, ki=3.0, kd=0.4, deriv_filter_radps=100.0),
    lambda: PD(kp=2.0, kd=0.4, deriv_filter_radps=100.0),
    lambda: LQR(k=[1.5, 0.3], prefilter=1.2),
    lambda: PLQR(k=[1.5, 0.3], kp=0.7),
    lambda: PDLQR(k=[1.5, 0.3], kp=0.7, kd=0.2, deriv_filter_radps=100.0),
    lambda: PD2LQR(k=[1.5, 0.3], kp=0.7, kd1=0.2, kd2=0.01, deriv_filter_radps=100.0),
], ids=[law.cli for law in Law])
def test_terms_are_the_parts_of_each_output(make) -> None:  # type: ignore[no-untyped-def]
    law = make()
    # Given a ramping measurement under a constant reference, every tick's terms sum to u ...
    for k in range(50):
        y = 0.01 * k
        m = AxisMeasurement(y, (y, 0.5 - 0.01 * k), 0.01 / DT)
        u = law.update(0.3, m, DT)
        t = law.terms
        assert t.ff + t.p + t.i + t.d + t.sf == pytest.approx(u, rel=1e-12, abs=1e-12)
    e = law.prefilter * 0.3 - y
    # ... and each term is the law's own: P on the error, state feedback −K·x, F·r fed forward.
    assert t.p == pytest.approx(getattr(law, "kp", 0.0) * e)
    if law.law.uses_lqr:
        assert t.ff == pytest.approx(law.prefilter * 0.3)
        assert t.sf == pytest.approx(-(1.5 * m.x[0] + 0.3 * m.x[1]))
        assert t.i == 0.0
    else:
        assert t.ff == t.sf == 0.0
        assert (t.i != 0.0) is (law.law is Law.PID)
    assert (t.d != 0.0) is (law.law not in (Law.LQR, Law.P_LQR))
    # A reset clears them (no output since).
    law.reset()
    assert law.terms.as_tuple() == (0.0, 0.0, 0.0, 0.0, 0.0)
