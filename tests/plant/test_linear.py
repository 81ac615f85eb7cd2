"""Paper plants: realisation and exact ZOH stepping (issue 2, item 1)."""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
import pytest
import scipy.signal

from plant.errors import ConfigError, SimulationError
from plant.linear import AXES, DiscreteAxis, LinearPlant, paper_plants, tf2ss_ccf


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
