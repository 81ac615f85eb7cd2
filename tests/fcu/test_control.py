"""The control core: laws, thrust feed-forward, mixer hand-over, bumpless start."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcu.control import Actuation, ControlCore, build_core
from fcu.gains import AxisGains, build_law, load_gain_set
from fcu.laws import PD, PID, AxisMeasurement, Law
from fcu.profile import hover_axis_models
from fcu.rig import fly
from fcu.simulate import simulate_nonlinear_step
from fcu.vehicle import NonlinearVehicle, state_measurements
from plant.airframe import load_airframe
from plant.axes import AXES
from plant.errors import ConfigError
from plant.linear import paper_plants
from plant.quadcopter import QuadState, hover_state
from tools.flights import hold_gains
from tools.grading import StepSpec, check_spec, step_metrics
from tools.nonlinear_gains import PAPER_Q_PHYSICAL

AF = load_airframe()


def _pd_core() -> ControlCore:
    models = hover_axis_models(AF)
    return ControlCore({a: build_law(Law.PD, hold_gains(a, AF), models[a], prefilter=True) for a in AXES}, AF)


def _meas(z_m: float, roll_rad: float = 0.0, pitch_rad: float = 0.0) -> dict[str, AxisMeasurement]:
    """What the laws read of a vehicle at rest at ``z_m`` with the given tilt."""
    return dict(state_measurements(QuadState(z_m=z_m, roll_rad=roll_rad, pitch_rad=pitch_rad)))


def test_hover_axis_models_are_double_integrators() -> None:
    m = hover_axis_models(AF)
    assert m["roll"].b[1, 0] == pytest.approx(1 / AF.ixx_kgm2)
    assert m["yaw"].b[1, 0] == pytest.approx(1 / AF.izz_kgm2)
    assert m["z"].b[1, 0] == pytest.approx(1 / AF.mass_kg)
    for model in m.values():
        np.testing.assert_array_equal(model.a, [[0, 1], [0, 0]])


def test_hover_is_held() -> None:
    core = _pd_core()
    vehicle = NonlinearVehicle(AF, 1e-3, hover_state(AF, z_m=10.0))
    fly(core, vehicle, start=(0.0, 0.0, 0.0, 10.0), dt=1e-3, n_ticks=1000)
    s = vehicle.quad.state
    assert abs(s.z_m - 10.0) < 1e-6 and abs(s.roll_rad) < 1e-9 and not core.limit


def test_thrust_feed_forward_compensates_tilt() -> None:
    core = ControlCore({a: PD(kp=0.0, kd=0.0) for a in AXES}, AF)
    act = core.update([0.0, 0.0, 0.0, 5.0], _meas(5.0, roll_rad=0.3, pitch_rad=-0.2), 1e-3)
    assert act.u_achieved is not None
    assert act.u_achieved[0] == pytest.approx(AF.mass_kg * AF.g_mps2 / (math.cos(0.3) * math.cos(-0.2)))


def test_saturation_is_handed_to_the_next_tick() -> None:
    core = _pd_core()
    act = core.update([0.0, 0.0, 0.0, 500.0], _meas(5.0), 1e-3)  # a 495 m climb demand
    assert core.limit and act.saturated


def test_measurements_are_angle_and_rate() -> None:
    m = state_measurements(QuadState(z_m=2.0, roll_rad=0.1, roll_rate_radps=-0.5))
    assert m["roll"].y == 0.1 and m["roll"].x == (0.1, -0.5) and m["roll"].rate == -0.5
    assert m["z"].x == (2.0, 0.0)


def test_core_needs_every_axis_for_the_mixer() -> None:
    with pytest.raises(ConfigError, match="missing"):
        ControlCore({"roll": PD(kp=1, kd=1)}, AF)
    with pytest.raises(ConfigError, match="unknown axis"):
        ControlCore({"x": PD(kp=1, kd=1)})
    with pytest.raises(ConfigError, match="at least one"):
        ControlCore({})
    with pytest.raises(ConfigError, match="unknown axis"):
        simulate_nonlinear_step(_pd_core().laws, AF, "x", dt=1e-3)


def test_a_single_axis_core_flies_only_its_axis() -> None:
    """Given one paper axis, the other inputs are 0 and its law sees its own setpoint."""
    plants = paper_plants()
    law = PD(kp=2.0, kd=0.5)
    core = ControlCore({"yaw": law})
    meas = {"yaw": AxisMeasurement(0.25, (), 0.0)}
    act = core.update([9.0, 9.0, 1.0, 9.0], meas, 1e-3)
    assert core.axes == ("yaw",) and act.u[0] == act.u[1] == act.u[3] == 0.0
    assert act.u[2] == PD(kp=2.0, kd=0.5).update(1.0, meas["yaw"], 1e-3)
    assert act.omega_cmd_radps is None and not act.saturated
    assert build_core(Law.PD, load_gain_set("paper"), plants, prefilter=False, axes=["z"]).axes == ("z",)


def test_start_continues_the_held_command() -> None:
    """Given a PID started on a held command, its first output is that command (bumpless)."""
    core = ControlCore({a: PID(kp=2.0, ki=1.5, kd=0.3) for a in AXES})
    meas = {a: AxisMeasurement(0.1 * i, (), 0.2) for i, a in enumerate(AXES)}
    held = (0.4, -0.3, 0.2, 0.1)
    core.start([0.5, 0.5, 0.5, 0.5], meas, held, 1e-3, limit=True)
    assert core.limit
    act = core.update([0.5, 0.5, 0.5, 0.5], meas, 1e-3)
    assert act.u == pytest.approx(held, rel=1e-12, abs=1e-12)


def test_motors_off() -> None:
    assert _pd_core().off() == Actuation((0.0,) * 4, (0.0,) * 4, False)
    assert ControlCore({"z": PD(kp=1, kd=1)}).off() == Actuation((0.0,) * 4, None, False)


def test_paper_q_lqr_alone_fails_the_envelope_on_roll() -> None:
    # Why the nonlinear set tunes Q (tools.nonlinear_gains): the paper's weights give
    # an over-damped roll loop that rises in about 0.76 s.
    models = hover_axis_models(AF)
    laws = {a: build_law(Law.PD, hold_gains(a, AF), models[a], prefilter=True) for a in AXES}
    paper_q = AxisGains(Law.LQR, {"Q_diag": PAPER_Q_PHYSICAL, "R": 1.0})
    laws["roll"] = build_law(Law.LQR, paper_q, models["roll"], prefilter=True)
    run = simulate_nonlinear_step(laws, AF, "roll", dt=1e-3)
    m = step_metrics(run.t_s, run.y)
    checks = {c.name: c for c in check_spec(run.t_s, run.y, m, StepSpec.paper())}
    assert m.rise_s == pytest.approx(0.76, abs=0.02)
    assert not checks["lower envelope"].passed
