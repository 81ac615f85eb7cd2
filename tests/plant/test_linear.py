"""Paper plants: realisation, exact ZOH stepping and perturbed plants."""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
import pytest
import scipy.signal

from plant.errors import ConfigError, SimulationError
from plant.linear import (
    AXES,
    AxisPlant,
    DiscreteAxis,
    LaggedAxis,
    LinearPlant,
    discrete_axis,
    paper_plants,
    tf2ss_ccf,
)


@pytest.mark.parametrize("axis", AXES)
def test_realisation_is_matlab_tf2ss(paper: dict[str, Any], axis: str) -> None:
    tf = paper["plants"][axis]
    a, b, c, d = tf2ss_ccf(tf["num"], tf["den"])
    # scipy.signal.tf2ss uses MATLAB's controllable canonical convention.
    sa, sb, sc, sd = scipy.signal.tf2ss(tf["num"], tf["den"])
    np.testing.assert_array_equal(a, sa)
    np.testing.assert_array_equal(b, sb)
    np.testing.assert_array_equal(c, sc)
    assert d.item() == 0.0 == sd.item()


@pytest.mark.parametrize("axis", AXES)
def test_realisation_has_the_papers_transfer_function(paper: dict[str, Any], axis: str) -> None:
    p = paper_plants()[axis]
    tf = paper["plants"][axis]
    for s in (0.3j, 1.0 + 2.0j, 40j, 7.0 - 300j):
        g = (p.c @ np.linalg.solve(s * np.eye(p.order) - p.a, p.b)).item()
        assert g == pytest.approx(np.polyval(tf["num"], s) / np.polyval(tf["den"], s), rel=1e-12)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("dt", [1e-3, 2.5e-3])
def test_zoh_stepping_equals_continuous_step_response(axis: str, dt: float) -> None:
    p = paper_plants()[axis]
    n = round(2.0 / dt)
    t = np.arange(n + 1) * dt
    _, y_ref = control.step_response(control.ss(p.a, p.b, p.c, 0), t)
    stepper = DiscreteAxis(p, dt)
    y = [stepper.y] + [stepper.step(1.0) for _ in range(n)]
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9)


def test_four_axis_plant_steps_each_axis_independently() -> None:
    plants = paper_plants()
    lp = LinearPlant(plants, 1e-3)
    single = DiscreteAxis(plants["yaw"], 1e-3)
    for _ in range(50):
        out = lp.step([0.0, 0.0, 0.3, 0.0])
        y = single.step(0.3)
    assert out[0] == out[1] == out[3] == 0.0
    assert out[2] == y != 0.0


def test_non_finite_input_raises_and_leaves_state() -> None:
    lp = LinearPlant(paper_plants(), 1e-3)
    lp.step([1.0, 1.0, 1.0, 1.0])
    before = lp.outputs()
    with pytest.raises(SimulationError, match="finite"):
        lp.step([1.0, math.nan, 0.0, 0.0])
    assert lp.outputs() == before


@pytest.mark.parametrize(("num", "den", "match"), [
    ([1, 2, 3], [1, 2, 3], "not strictly proper"),
    ([1], [0, 1], "nonzero leading"),
    ([1], [5], "degree"),
])
def test_bad_transfer_functions_are_refused(num: list[float], den: list[float], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        tf2ss_ccf(num, den)


def test_bad_time_step_is_refused() -> None:
    with pytest.raises(ConfigError, match="time step"):
        DiscreteAxis(paper_plants()["z"], 0.0)


def test_input_gain_scales_the_transfer_function() -> None:
    """Given B scaled by g, the plant steps like the transfer function with g·num."""
    p = paper_plants()["pitch"]
    scaled = DiscreteAxis(p, 1e-3, input_gain=0.8)
    ref = DiscreteAxis(AxisPlant.from_tf("pitch", [0.8 * v for v in p.num], p.den), 1e-3)
    for _ in range(500):
        assert scaled.step(0.7) == pytest.approx(ref.step(0.7), rel=1e-9, abs=1e-12)


def test_motor_lag_delays_the_input_and_keeps_the_dc_gain() -> None:
    p = paper_plants()["z"]
    nominal, fast, slow = DiscreteAxis(p, 1e-3), LaggedAxis(p, 1e-3, 1e-7), LaggedAxis(p, 1e-3, 0.04)
    for _ in range(20):
        y_nominal, y_fast, y_slow = nominal.step(1.0), fast.step(1.0), slow.step(1.0)
    assert y_fast == pytest.approx(y_nominal, rel=1e-3) and y_slow < 0.5 * y_nominal
    # The law reads the plant's own state: the motor's is not part of the measurement.
    assert len(slow.x) == p.order and slow.y == pytest.approx(float((p.c @ np.array(slow.x))[0]))
    # Through a lag, C B = 0: the rate is C A x with the motor's output as the plant's input.
    assert slow.rate == slow.output_rate(123.0)
    with pytest.raises(ConfigError, match="motor lag"):
        LaggedAxis(p, 1e-3, 0.0)
    with pytest.raises(ConfigError, match="input gain"):
        discrete_axis(p, 1e-3, input_gain=-1.0)
    assert isinstance(discrete_axis(p, 1e-3), DiscreteAxis)
    assert isinstance(discrete_axis(p, 1e-3, motor_lag_s=0.02), LaggedAxis)


def test_some_axes_fly_alone_and_the_others_inputs_are_ignored() -> None:
    plants = paper_plants()
    lp = LinearPlant({"yaw": plants["yaw"]}, 1e-3)
    single = DiscreteAxis(plants["yaw"], 1e-3)
    for _ in range(50):
        out = lp.step([5.0, 5.0, 0.3, 5.0])
        y = single.step(0.3)
    assert list(lp.axes) == ["yaw"] and out == (y,) == lp.outputs()
    with pytest.raises(ConfigError, match="axes must be some of"):
        LinearPlant({"x": plants["yaw"]}, 1e-3)
    with pytest.raises(ConfigError, match="not flown"):
        LinearPlant({"yaw": plants["yaw"]}, 1e-3, input_gain={"z": 2.0})
