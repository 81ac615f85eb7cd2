"""Four axis laws on the nonlinear plant: feed-forward, mixer hand-over (issue 2, item 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcu.controller import QuadController, axis_measurements, hover_axis_models
from fcu.gains import AxisGains, build_law
from fcu.laws import PD, Law
from fcu.simulate import simulate_nonlinear_step
from plant.airframe import load_airframe
from plant.errors import ConfigError
from plant.linear import AXES
from plant.quadcopter import Quadcopter, hover_state, pack_state
from tools.grading import StepSpec, check_spec, step_metrics
from tools.nonlinear_gains import PAPER_Q_PHYSICAL, hold_gains

AF = load_airframe()


def _pd_controller() -> QuadController:
    models = hover_axis_models(AF)
    return QuadController({a: build_law(Law.PD, hold_gains(a, AF), models[a], prefilter=True)
                           for a in AXES}, AF)


def test_hover_axis_models_are_double_integrators() -> None:
    m = hover_axis_models(AF)
    assert m["roll"].b[1, 0] == pytest.approx(1 / AF.ixx_kgm2)
    assert m["yaw"].b[1, 0] == pytest.approx(1 / AF.izz_kgm2)
    assert m["z"].b[1, 0] == pytest.approx(1 / AF.mass_kg)
    for model in m.values():
        np.testing.assert_array_equal(model.a, [[0, 1], [0, 0]])


def test_hover_is_held() -> None:
    ctl = _pd_controller()
    quad = Quadcopter(AF, hover_state(AF, z_m=10.0))
    ctl.reset(quad.state_vector)
    for _ in range(1000):
        quad.step(ctl.update([0.0, 0.0, 0.0, 10.0], quad.state_vector, 1e-3).omega_cmd_radps, 1e-3)
    s = quad.state
    assert abs(s.z_m - 10.0) < 1e-6 and abs(s.roll_rad) < 1e-9 and not ctl.saturated


def test_thrust_feed_forward_compensates_tilt() -> None:
    laws = {a: PD(kp=0.0, kd=0.0) for a in AXES}
    ctl = QuadController(laws, AF)
    x = pack_state(hover_state(AF, z_m=5.0))
    x[6], x[7] = 0.3, -0.2  # roll, pitch
    res = ctl.update([0.0, 0.0, 0.0, 5.0], x, 1e-3)
    assert res.u_achieved[0] == pytest.approx(AF.mass_kg * AF.g_mps2 / (math.cos(0.3) * math.cos(-0.2)))


def test_saturation_is_handed_to_the_next_tick() -> None:
    ctl = _pd_controller()
    x = pack_state(hover_state(AF, z_m=5.0))
    ctl.update([0.0, 0.0, 0.0, 500.0], x, 1e-3)  # a 495 m climb demand
    assert ctl.saturated


def test_measurements_are_angle_and_rate() -> None:
    x = pack_state(hover_state(AF, z_m=2.0))
    x[6], x[9] = 0.1, -0.5
    m = axis_measurements(x)
    assert m["roll"].y == 0.1 and m["roll"].x == (0.1, -0.5)
    assert m["z"].x == (2.0, 0.0)


def test_controller_needs_every_axis() -> None:
    with pytest.raises(ConfigError, match="missing"):
        QuadController({"roll": PD(kp=1, kd=1)}, AF)
    with pytest.raises(ConfigError, match="unknown axis"):
        simulate_nonlinear_step(_pd_controller(), "x", dt=1e-3)


def test_paper_q_lqr_alone_fails_the_envelope_on_roll() -> None:
    # Why the nonlinear set tunes Q (tools/nonlinear_gains.py): the paper's weights give
    # an over-damped roll loop that rises in about 0.76 s.
    models = hover_axis_models(AF)
    laws = {a: build_law(Law.PD, hold_gains(a, AF), models[a], prefilter=True) for a in AXES}
    laws["roll"] = build_law(Law.LQR, AxisGains(q_diag=PAPER_Q_PHYSICAL, r=1.0), models["roll"],
                             prefilter=True)
    run = simulate_nonlinear_step(QuadController(laws, AF), "roll", dt=1e-3)
    m = step_metrics(run.t_s, run.y)
    checks = {c.name: c for c in check_spec(run.t_s, run.y, m, StepSpec.paper())}
    assert m.rise_s == pytest.approx(0.76, abs=0.02)
    assert not checks["lower envelope"].passed
