"""Tests for ``tools.grading``: stepinfo semantics, agreement with ``control.step_info``,
exact interpolation, the paper's spec checks and every error path."""

from __future__ import annotations

import copy
import dataclasses
import doctest
import math
from pathlib import Path
from typing import Any

import control as ct
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import tools.grading as grading
from plant.errors import ConfigError, SimulationError
from tools.grading import (
    METRIC_KEYS,
    EnvelopeSegment,
    SpecCheck,
    StepMetrics,
    StepSpec,
    check_spec,
    load_spec,
    passed,
    step_metrics,
)

DT = 1e-3  # the fine uniform grid of the step_info comparisons, s


def _response(sys: Any, horizon_s: float, dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, horizon_s, round(horizon_s / dt) + 1)
    return t, np.asarray(ct.step_response(sys, t).outputs, dtype=float)


def _polyline(knots: list[tuple[float, float]], dt: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Samples of a piecewise-linear signal whose knots fall on samples: interpolating
    between the samples reproduces the signal exactly."""
    kt, ky = zip(*knots, strict=True)
    per_s = round(1 / dt)
    t = np.arange(round(kt[-1] * per_s) + 1) / per_s  # k/per_s is the float nearest k·dt
    return t, np.interp(t, kt, ky)


# -- agreement with control.step_info ---------------------------------------------------------
#
# step_info reports the first sample at or past a crossing; step_metrics interpolates the
# crossing between the two samples around it. So the settling time lies in
# (step_info - dt, step_info], and the rise time (a difference of two crossings) within dt.
# Every other field is taken at samples and must agree to rounding.

STEP_INFO_CASES = [
    pytest.param(ct.tf([1], [1, 1]), 10.0, None, id="first-order"),
    pytest.param(ct.tf([1], [1, 0.4, 1]), 30.0, None, id="underdamped"),
    pytest.param(ct.tf([1], [1, 0.4, 1]), 8.0, 1.0, id="underdamped-unsettled-in-horizon"),
    pytest.param(ct.tf([1], [1, 1]), 3.0, 1.0, id="first-order-unsettled-in-horizon"),
    pytest.param(ct.tf([1], [1, 0, 1]), 20.0, None, id="sustained-oscillation"),
    pytest.param(ct.tf([1], [1, 0, 1]), 20.0, 1.0, id="sustained-oscillation-dcgain"),
    pytest.param(ct.tf([-2], [1, 1, 4]), 15.0, None, id="negative-final-value"),
    pytest.param(ct.tf([-1, 1], [1, 1, 1]), 15.0, None, id="non-minimum-phase"),
    pytest.param(ct.tf([1, -1], [1, 1, 1]), 15.0, None, id="non-minimum-phase-negative"),
]


def _assert_matches_step_info(t: np.ndarray, y: np.ndarray, final: float | None) -> None:
    dt = float(t[1] - t[0])
    info = ct.step_info(y, t, yfinal=final)
    m = step_metrics(t, y, final_value=final)
    for ours, theirs in [(m.overshoot_pct, info["Overshoot"]),
                         (m.undershoot_pct, info["Undershoot"]),
                         (m.peak, info["Peak"]), (m.peak_time_s, info["PeakTime"]),
                         (m.settling_min, info["SettlingMin"]),
                         (m.settling_max, info["SettlingMax"]),
                         (m.final_value, info["SteadyStateValue"])]:
        assert ours == pytest.approx(theirs, rel=1e-12, abs=1e-12)
    assert abs(m.rise_s - info["RiseTime"]) < dt
    if math.isnan(info["SettlingTime"]):
        assert math.isnan(m.settling_s)
    else:
        assert info["SettlingTime"] - dt < m.settling_s <= info["SettlingTime"]


@pytest.mark.parametrize(("sys", "horizon_s", "final"), STEP_INFO_CASES)
def test_agrees_with_control_step_info(sys: Any, horizon_s: float, final: float | None) -> None:
    t, y = _response(sys, horizon_s)
    _assert_matches_step_info(t, y, final)


def test_step_info_cases_cover_nan_settling_and_undershoot() -> None:
    """Guard the case list itself: it must exercise nan settling and a real undershoot."""
    nan_settling = undershoot = negative = 0
    for case in STEP_INFO_CASES:
        sys, horizon_s, final = case.values
        m = step_metrics(*_response(sys, horizon_s), final_value=final)
        nan_settling += math.isnan(m.settling_s)
        undershoot += m.undershoot_pct > 0.0
        negative += m.final_value < 0.0
    assert nan_settling >= 3 and undershoot >= 2 and negative >= 2


@settings(max_examples=40, deadline=None)
@given(zeta=st.floats(0.05, 2.0), wn=st.floats(0.5, 5.0), gain=st.sampled_from([-3.0, 0.5, 1.0]),
       zero=st.sampled_from([None, -2.0, 0.7]))
def test_agrees_with_step_info_on_second_order_family(
        zeta: float, wn: float, gain: float, zero: float | None) -> None:
    num = [gain * wn**2] if zero is None else [gain * wn**2 / -zero, gain * wn**2]
    t, y = _response(ct.tf(num, [1, 2 * zeta * wn, wn**2]), 20.0, dt=5e-3)
    _assert_matches_step_info(t, y, None)


def test_interpolation_beats_step_info_on_first_order_lag() -> None:
    """With the true final value, 1/(s+1) rises in ln 9 s and settles in ln 50 s; the
    interpolated times are exact to O(dt²), the sample times only to dt."""
    t, y = _response(ct.tf([1], [1, 1]), 10.0, dt=1e-2)
    m = step_metrics(t, y, final_value=1.0)
    info = ct.step_info(y, t, yfinal=1.0)
    assert m.rise_s == pytest.approx(math.log(9.0), abs=1e-4)
    assert m.settling_s == pytest.approx(math.log(50.0), abs=1e-4)
    assert abs(info["SettlingTime"] - math.log(50.0)) > 1e-3


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_settling_min_max_include_the_final_value_as_step_info(sign: float) -> None:
    """A coarse log that jumps past the given final value: step_info bounds SettlingMin
    (SettlingMax for a negative step) by the final value itself, and so do we."""
    t = np.linspace(0.0, 0.5, 6)
    y = sign * np.array([0.0, 0.5, 1.05, 1.04, 1.05, 1.03])
    info = ct.step_info(y, t, yfinal=sign)
    m = step_metrics(t, y, final_value=sign)
    assert (m.settling_min, m.settling_max) == (info["SettlingMin"], info["SettlingMax"])
    assert m.settling_min <= m.final_value <= m.settling_max
    assert sign in (m.settling_min, m.settling_max)


def test_step_info_raises_where_rise_is_nan() -> None:
    """A response that never reaches 90 % of the given final value: step_info raises
    IndexError, step_metrics reports nan rise, settling and settling min/max."""
    t, y = _response(ct.tf([1], [1, 1]), 1.0)  # y(1 s) = 0.63
    with pytest.raises(IndexError):
        ct.step_info(y, t, yfinal=1.0)
    m = step_metrics(t, y, final_value=1.0)
    assert all(math.isnan(v) for v in (m.rise_s, m.settling_s, m.settling_min, m.settling_max))
    assert m.overshoot_pct == 0.0 and m.undershoot_pct == 0.0


# -- exact values on piecewise-linear signals -------------------------------------------------

OVERSHOOT_KNOTS = [(0.0, 0.0), (0.8, 1.25), (1.6, 0.9), (2.4, 1.0), (3.0, 1.0)]


def test_piecewise_linear_overshoot_is_exact() -> None:
    t, y = _polyline(OVERSHOOT_KNOTS)
    m = step_metrics(t, y)
    # 10 % and 90 % are reached on the first segment at 0.1·0.8/1.25 and 0.9·0.8/1.25 s,
    # between samples; the band is entered for good where 0.9 + 0.1 (t - 1.6)/0.8 = 0.98.
    assert m.rise_s == pytest.approx(0.512, abs=1e-12)
    assert m.settling_s == pytest.approx(2.24, abs=1e-12)
    assert m.overshoot_pct == pytest.approx(25.0, abs=1e-12)
    assert m.undershoot_pct == 0.0
    assert (m.peak, m.peak_time_s) == (pytest.approx(1.25), pytest.approx(0.8))
    assert (m.settling_min, m.settling_max) == (pytest.approx(0.9), pytest.approx(1.25))
    assert m.final_value == 1.0 and m.steady_state_error == pytest.approx(0.0, abs=1e-15)


def test_piecewise_linear_undershoot_is_exact() -> None:
    t, y = _polyline([(0.0, 0.0), (0.5, -0.3), (1.5, 1.0), (3.0, 1.0)])
    m = step_metrics(t, y)
    assert m.undershoot_pct == pytest.approx(30.0, abs=1e-12)
    assert m.rise_s == pytest.approx(0.8 / 1.3, abs=1e-12)
    assert m.settling_s == pytest.approx(0.5 + 1.28 / 1.3, abs=1e-12)
    assert m.peak == pytest.approx(1.0) and m.peak_time_s == pytest.approx(1.5)


def test_negative_step_from_nonzero_y0_mirrors_the_unit_step() -> None:
    t, y = _polyline(OVERSHOOT_KNOTS)
    m = step_metrics(t, 5.0 - 2.0 * y, y0=5.0, reference=3.0)
    assert m.rise_s == pytest.approx(0.512, abs=1e-12)
    assert m.settling_s == pytest.approx(2.24, abs=1e-12)
    assert m.overshoot_pct == pytest.approx(25.0, abs=1e-12)
    assert m.peak == pytest.approx(2.5)  # |y - y0|, not |y|
    assert (m.settling_min, m.settling_max) == (pytest.approx(2.5), pytest.approx(3.2))
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(y0=st.floats(-100.0, 100.0), scale=st.floats(0.01, 100.0), negative=st.booleans())
def test_metrics_are_invariant_under_affine_maps_of_the_step(
        y0: float, scale: float, negative: bool) -> None:
    t, y = _response(ct.tf([-1, 1], [1, 1, 1]), 15.0, dt=1e-2)
    k = -scale if negative else scale
    base = step_metrics(t, y)
    m = step_metrics(t, y0 + k * y, y0=y0)
    for field in ("rise_s", "settling_s", "peak_time_s"):
        assert getattr(m, field) == pytest.approx(getattr(base, field), abs=1e-9)
    for field in ("overshoot_pct", "undershoot_pct"):
        assert getattr(m, field) == pytest.approx(getattr(base, field), rel=1e-9, abs=1e-9)
    assert m.peak == pytest.approx(scale * base.peak, rel=1e-9)
    lo, hi = sorted((y0 + k * base.settling_min, y0 + k * base.settling_max))
    assert (m.settling_min, m.settling_max) == (pytest.approx(lo), pytest.approx(hi))


def test_times_are_relative_to_t_step() -> None:
    t, y = _polyline(OVERSHOOT_KNOTS)
    base = step_metrics(t, y)
    shifted = step_metrics(t + 10.0, y)  # default t_step = t[0]
    assert shifted.settling_s == pytest.approx(base.settling_s, abs=1e-9)
    early = step_metrics(t + 10.0, y, t_step=9.5)
    assert early.settling_s == pytest.approx(base.settling_s + 0.5, abs=1e-9)
    assert early.peak_time_s == pytest.approx(base.peak_time_s + 0.5, abs=1e-9)
    assert early.rise_s == pytest.approx(base.rise_s, abs=1e-9)
    assert early.t_step_s == 9.5


def test_always_inside_band_settles_at_first_sample() -> None:
    t = np.linspace(0.0, 1.0, 11)
    m = step_metrics(t, np.ones_like(t))
    assert (m.settling_s, m.rise_s, m.overshoot_pct) == (0.0, 0.0, 0.0)
    assert step_metrics(t + 2.0, np.ones_like(t), t_step=1.5).settling_s == 0.5


def test_never_reaching_ten_percent_gives_nan_rise() -> None:
    t = np.linspace(0.0, 1.0, 11)
    m = step_metrics(t, 0.05 * t, final_value=1.0)
    assert math.isnan(m.rise_s) and math.isnan(m.settling_s)


def test_last_sample_outside_band_never_settles() -> None:
    t, y = _polyline([(0.0, 0.0), (1.0, 1.0), (2.0, 1.0), (2.1, 1.05)])
    assert math.isnan(step_metrics(t, y, final_value=1.0).settling_s)
    # final = 1.05, band ±0.021: left between y(2.0) = 1.0 and y(2.1) = 1.05, at y = 1.029
    assert step_metrics(t, y).settling_s == pytest.approx(2.0 + 0.1 * 0.029 / 0.05, abs=1e-9)


def test_custom_threshold_and_rise_limits() -> None:
    t, y = _polyline([(0.0, 0.0), (1.0, 1.0), (2.0, 1.0)])
    m = step_metrics(t, y, settling_threshold=0.1, rise_limits=(0.05, 0.95))
    assert m.rise_s == pytest.approx(0.9, abs=1e-12)
    assert m.settling_s == pytest.approx(0.9, abs=1e-12)


def test_steady_state_error_is_at_the_end_of_the_horizon_not_the_final_value() -> None:
    t, y = _polyline([(0.0, 0.0), (1.0, 0.95), (2.0, 0.95)])
    assert step_metrics(t, y, final_value=1.0).steady_state_error == pytest.approx(0.05)
    assert step_metrics(t, y, reference=2.0).steady_state_error == pytest.approx(1.05)


# -- RMSE on uniform samples ------------------------------------------------------------------

def test_rmse_of_uniform_ramp_matches_closed_form() -> None:
    """y = k/N on N+1 uniform samples, r = 1: mean((1 - k/N)²) = (2N + 1)/(6N)."""
    n = 10
    t = np.linspace(0.0, 1.0, n + 1)
    m = step_metrics(t, t)
    assert m.rmse == pytest.approx(math.sqrt((2 * n + 1) / (6 * n)), rel=1e-12)
    assert m.rmse_samples == m.rmse


def test_rmse_resamples_a_non_uniform_grid_at_its_smallest_interval() -> None:
    t = np.array([0.0, 0.1, 0.3, 0.4, 0.7, 1.0])
    m = step_metrics(t, t)  # a ramp: resampled onto 11 points 0.1 apart, exactly
    assert m.rmse == pytest.approx(math.sqrt(21 / 60), rel=1e-12)
    assert m.rmse_samples == pytest.approx(math.sqrt(np.mean((1.0 - t) ** 2)), rel=1e-12)
    assert m.rmse != pytest.approx(m.rmse_samples, rel=1e-3)


def test_rmse_treats_rounding_jitter_as_uniform() -> None:
    t = np.linspace(0.0, 3.0, 301)
    t[1:-1] += 1e-13 * np.cos(np.arange(299))
    m = step_metrics(t, 1.0 - np.exp(-t))
    assert m.rmse == m.rmse_samples


def test_rmse_against_constant_offset() -> None:
    t = np.linspace(0.0, 1.0, 7)
    assert step_metrics(t, np.full(7, 0.75), reference=2.0).rmse == pytest.approx(1.25)


# -- the result record ------------------------------------------------------------------------

def test_as_dict_has_exactly_the_tools_json_keys() -> None:
    m = step_metrics(*_polyline(OVERSHOOT_KNOTS))
    assert list(m.as_dict()) == ["rise_s", "settling_s", "overshoot_pct", "steady_state_error",
                                 "rmse"]
    assert tuple(m.as_dict()) == METRIC_KEYS
    full = m.full_dict()
    assert set(full) == {f.name for f in dataclasses.fields(StepMetrics)}
    assert all(full[k] == v for k, v in m.as_dict().items())
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.rise_s = 0.0  # type: ignore[misc]


def test_docstring_examples_show_real_output() -> None:
    result = doctest.testmod(grading)
    assert result.attempted >= 10 and result.failed == 0


# -- error paths ------------------------------------------------------------------------------

T5 = [0.0, 0.1, 0.2, 0.3, 0.4]
Y5 = [0.0, 0.5, 0.9, 1.0, 1.0]


@pytest.mark.parametrize(("t", "y", "match"), [
    ([0.0, float("nan"), 0.2, 0.3, 0.4], Y5, r"t\[1\] is nan"),
    (T5, [0.0, 0.5, float("inf"), 1.0, 1.0], r"y\[2\] is inf"),
    ([0.0, 0.1], [0.0, 1.0], "at least 3 samples"),
    (T5, Y5[:4], "t has 5 samples but y has 4"),
    ([0.0, 0.1, 0.1, 0.3, 0.4], Y5, r"not strictly increasing: t\[1\] = 0.1, t\[2\] = 0.1"),
    ([0.0, 0.2, 0.1, 0.3, 0.4], Y5, "not strictly increasing"),
    (T5, [Y5], "1-D"),
    (T5, ["a", "b", "c", "d", "e"], "not an array of numbers"),
    (T5, [0.0, 0.5, 0.9, 0.2, 0.0], "no step to measure"),
])
def test_bad_series_raise_simulation_error(t: Any, y: Any, match: str) -> None:
    with pytest.raises(SimulationError, match=match):
        step_metrics(t, y)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"reference": float("nan")}, "reference: must be finite"),
    ({"reference": float("inf")}, "reference: must be finite"),
    ({"y0": float("nan")}, "y0: must be finite"),
    ({"final_value": float("nan")}, "final_value: must be finite"),
    ({"t_step": 0.05}, "after the first sample"),
    ({"settling_threshold": 0.0}, "settling_threshold"),
    ({"settling_threshold": 1.5}, "settling_threshold"),
    ({"rise_limits": (0.9, 0.1)}, "must be below"),
    ({"rise_limits": (-0.1, 0.9)}, r"rise_limits\[0\]"),
    ({"rise_limits": (0.1,)}, "two fractions"),
    ({"rise_limits": "ab"}, "two fractions"),
])
def test_bad_parameters_raise_config_error(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        step_metrics(T5, Y5, **kwargs)


def test_final_value_equal_to_y0_is_refused() -> None:
    with pytest.raises(SimulationError, match="no step"):
        step_metrics(T5, Y5, final_value=0.0)
    with pytest.raises(SimulationError, match="no step"):
        step_metrics(T5, Y5, y0=1.0)


# -- StepSpec ---------------------------------------------------------------------------------

@pytest.fixture
def spec(paper: dict[str, Any]) -> StepSpec:
    return StepSpec.from_mapping(paper["spec"])


def test_paper_spec_is_read_not_retyped(paper: dict[str, Any], spec: StepSpec) -> None:
    raw = paper["spec"]
    assert StepSpec.paper() == spec
    assert load_spec("paper") == spec
    assert spec.overshoot_max_pct == raw["overshoot_max_pct"]
    assert spec.precision_pct == raw["precision_pct"]
    assert spec.time_precision_s == raw["time_precision_s"]
    upper = raw["tuning"]["upper_envelope"]
    assert spec.upper_bound == pytest.approx(upper["amplitude"] * (1 + upper["overshoot_pct"] / 100))
    assert spec.lower_envelope == tuple(EnvelopeSegment(s["t0"], s["t1"], s["y"])
                                        for s in raw["tuning"]["lower_envelope"])
    assert spec.horizon_s == max(s["t1"] for s in raw["tuning"]["lower_envelope"])


def test_load_spec_reads_a_whole_document_or_a_bare_spec(
        tmp_path: Path, paper: dict[str, Any]) -> None:
    whole = tmp_path / "paper_like.yaml"
    whole.write_text(yaml.safe_dump(paper), encoding="utf-8")
    assert load_spec(whole) == StepSpec.paper()
    own = copy.deepcopy(paper["spec"])
    own["overshoot_max_pct"] = 5
    own["horizon_s"] = 4.0
    own["tuning"] = {"upper_envelope": {"amplitude": 1.0, "overshoot_pct": 2},
                     "lower_envelope": [{"t0": 0.2, "t1": 4.0, "y": 0.5}]}
    bare = tmp_path / "mine.yaml"
    bare.write_text(yaml.safe_dump(own), encoding="utf-8")
    mine = load_spec(str(bare))
    assert (mine.overshoot_max_pct, mine.horizon_s) == (5, 4.0)
    assert mine.upper_bound == pytest.approx(1.02)
    assert mine.lower_envelope == (EnvelopeSegment(0.2, 4.0, 0.5),)


def test_load_spec_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_spec(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="cannot read"):
        load_spec(tmp_path / "paper")  # a Path is always a file, never the packaged spec


def _drop(key: str) -> Any:
    return lambda s: s.pop(key)


def _set(path: tuple[Any, ...], value: Any) -> Any:
    def apply(s: dict[str, Any]) -> None:
        node = s
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return apply


@pytest.mark.parametrize(("mutate", "match"), [
    (_drop("overshoot_max_pct"), "spec: missing key 'overshoot_max_pct'"),
    (_drop("tuning"), "spec: missing key 'tuning'"),
    (_set(("precision_pct",), -1), r"spec.precision_pct: -1.0 is outside"),
    (_set(("precision_pct",), "1"), "spec.precision_pct: expected a number"),
    (_set(("overshoot_max_pct",), True), "spec.overshoot_max_pct: expected a number"),
    (_set(("horizon_s",), 0.0), "spec.horizon_s"),
    (_set(("overshot_max_pct",), 10), "unknown key.*overshot_max_pct"),
    (_set(("tuning", "upper_envelope"), [1.0]), "upper_envelope: expected a mapping"),
    (_set(("tuning", "upper_envelope", "amplitude"), 0.0), "upper_envelope.amplitude"),
    (_set(("tuning", "upper_envelope", "overshot_pct"), 1), "unknown key.*overshot_pct"),
    (_set(("tuning", "lower_envelope"), "0.9"), "expected a list"),
    (_set(("tuning", "lower_envelope"), []), "at least one segment"),
    (_set(("tuning", "lower_envelope", 0), 0.9), r"lower_envelope\[0\]: expected a mapping"),
    (_set(("tuning", "lower_envelope", 0, "t1"), 0.0), r"lower_envelope\[0\]: t1 .* after t0"),
    (_set(("tuning", "lower_envelope", 0, "t0"), -1.0), r"lower_envelope\[0\].t0"),
    (_set(("tuning", "lower_envelope", 1, "t0"), 0.25), r"lower_envelope\[1\]: .*overlap"),
    (_set(("tuning", "lower_envelope", 0, "y_min"), 0.0), "unknown key.*y_min"),
    (_set(("tuning", "lower_envelope", 0, "y"), float("nan")), "must be finite"),
])
def test_bad_spec_mappings_raise_config_error(
        paper: dict[str, Any], mutate: Any, match: str) -> None:
    raw = copy.deepcopy(paper["spec"])
    mutate(raw)
    with pytest.raises(ConfigError, match=match):
        StepSpec.from_mapping(raw)


def test_spec_validates_direct_construction(spec: StepSpec) -> None:
    with pytest.raises(ConfigError, match=r"t1 .* after t0"):
        dataclasses.replace(spec, lower_envelope=((1.0, 0.5, 0.9),))
    with pytest.raises(ConfigError, match="precision_pct"):
        dataclasses.replace(spec, precision_pct=0.0)
    with pytest.raises(ConfigError, match="expected a mapping"):
        StepSpec.from_mapping([1, 2])  # type: ignore[arg-type]


# -- check_spec -------------------------------------------------------------------------------

def _checks(spec: StepSpec, t: np.ndarray, y: np.ndarray, **kw: Any) -> dict[str, SpecCheck]:
    y0 = kw.pop("y0", 0.0)
    reference = kw.pop("reference", 1.0)
    m = step_metrics(t, y, y0=y0, reference=reference, **kw)
    return {c.name.split()[0]: c for c in check_spec(t, y, m, spec, reference=reference)}


def _grid(spec: StepSpec) -> np.ndarray:
    """10 ms samples over the horizon; k/100 hits the segment ends exactly."""
    return np.arange(round(spec.horizon_s * 100) + 1) / 100


def test_check_names_come_from_the_spec(spec: StepSpec) -> None:
    t = _grid(spec)
    names = [c.name for c in check_spec(t, 1 - np.exp(-t / 0.05), step_metrics(
        t, 1 - np.exp(-t / 0.05)), spec)]
    assert names == [f"overshoot < {spec.overshoot_max_pct:g}%",
                     f"precision ±{spec.precision_pct:g}%", "upper envelope", "lower envelope"]


def test_fast_lag_passes_everything(spec: StepSpec) -> None:
    t = _grid(spec)
    checks = _checks(spec, t, 1 - np.exp(-t / 0.05))
    assert all(c.passed for c in checks.values()) and passed(list(checks.values()))
    assert all(c.t_violation_s is None for c in checks.values())


@pytest.mark.parametrize("margin_pct", [-0.5, 0.5])
def test_overshoot_check(spec: StepSpec, margin_pct: float) -> None:
    peak = 1 + (spec.overshoot_max_pct + margin_pct) / 100
    t, y = _polyline([(0.0, 0.0), (0.3, peak), (0.6, 1.0), (spec.horizon_s, 1.0)], dt=0.01)
    c = _checks(spec, t, y)["overshoot"]
    assert c.passed is (margin_pct < 0)
    assert c.value == pytest.approx(spec.overshoot_max_pct + margin_pct)


@pytest.mark.parametrize("fraction", [0.99, 1.01])
def test_precision_check_is_relative_to_the_step(spec: StepSpec, fraction: float) -> None:
    t = _grid(spec)
    end = 1 - fraction * spec.precision_pct / 100
    for y0, reference in [(0.0, 1.0), (2.0, -1.0)]:  # unit step, and a step of -3
        shape = np.minimum(t / 0.1, end)
        c = _checks(spec, t, y0 + (reference - y0) * shape, y0=y0, reference=reference)
        assert c["precision"].passed is (fraction < 1)
        assert c["precision"].value == pytest.approx(abs(reference - y0) * (1 - end))


def test_upper_envelope_reports_first_violation(spec: StepSpec) -> None:
    t = _grid(spec)
    y = np.ones_like(t)
    y[0] = 0.0  # t = 0 is outside every open lower-envelope interval
    y[123] = spec.upper_bound + 1e-3
    y[200] = spec.upper_bound + 1e-2
    c = _checks(spec, t, y)["upper"]
    assert not c.passed
    assert (c.t_violation_s, c.value) == (pytest.approx(1.23), y[123])
    assert "2 samples" in c.detail
    y[[123, 200]] = spec.upper_bound  # on the bound is allowed
    assert _checks(spec, t, y)["upper"].passed


def test_lower_envelope_intervals_are_open(spec: StepSpec) -> None:
    t = _grid(spec)
    prev, last = spec.lower_envelope[-2], spec.lower_envelope[-1]
    assert prev.t1_s == last.t0_s, "the paper's envelope is contiguous"
    k = int(np.flatnonzero(t == last.t0_s)[0])
    dip = min(prev.y_min, last.y_min) - 0.05
    y = np.ones_like(t)
    y[0] = 0.0
    y[k] = dip  # exactly on the boundary: constrained by neither segment
    assert _checks(spec, t, y)["lower"].passed
    y[k + 1] = dip
    y[k + 5] = dip
    c = _checks(spec, t, y)["lower"]
    assert not c.passed
    assert (c.t_violation_s, c.value) == (pytest.approx(t[k + 1]), dip)


def test_envelopes_scale_with_a_negative_step_and_t_step(spec: StepSpec) -> None:
    t = _grid(spec)
    shape = 1 - np.exp(-t / 0.25)  # still below the envelope's level at its second segment
    unit = _checks(spec, t, shape)["lower"]
    y0, reference = 2.0, -1.0
    y = y0 + (reference - y0) * shape
    m = step_metrics(t + 5.0, y, y0=y0, reference=reference, t_step=5.0)
    c = {c.name.split()[0]: c for c in check_spec(t + 5.0, y, m, spec)}
    assert not unit.passed and not c["lower"].passed
    assert c["lower"].t_violation_s == pytest.approx(unit.t_violation_s)
    assert c["lower"].value == pytest.approx(y0 + (reference - y0) * unit.value)
    assert c["upper"].passed and c["overshoot"].passed and c["precision"].passed


def test_check_spec_refuses_inconsistent_arguments(spec: StepSpec) -> None:
    t = _grid(spec)
    y = 1 - np.exp(-t / 0.05)
    m = step_metrics(t, y)
    with pytest.raises(ConfigError, match=r"reference 2\.0 differs"):
        check_spec(t, y, m, spec, reference=2.0)
    with pytest.raises(ConfigError, match=r"t_step 1\.0 differs"):
        check_spec(t, y, m, spec, t_step=1.0)
    with pytest.raises(ConfigError, match="no scale"):
        check_spec(t, y, step_metrics(t, y, reference=0.0), spec)
    with pytest.raises(SimulationError, match="samples"):
        check_spec(t[:-1], y, m, spec)
    assert check_spec(t, y, m, spec, reference=1.0, t_step=0.0) == check_spec(t, y, m, spec)


def test_passed() -> None:
    ok, bad = SpecCheck("a", True, ""), SpecCheck("b", False, "")
    assert passed([ok, ok]) and not passed([ok, bad])
    with pytest.raises(ConfigError, match="no spec checks"):
        passed([])


def test_huge_finite_response_grades_without_overflow() -> None:
    # Regression (gain scans hit unstable loops): finite but huge y must not overflow
    # the RMSE into a RuntimeWarning (an error under filterwarnings=error).
    t = np.linspace(0.0, 3.0, 301)
    y = np.exp(np.linspace(0.0, 700.0, 301))  # up to 1e304
    m = step_metrics(t, y)
    assert math.isfinite(m.rmse) and m.rmse > 1e300


# -- spec_margins -----------------------------------------------------------------------------

@pytest.mark.parametrize(("y0", "reference", "t_step"), [(0.0, 1.0, 0.0), (2.0, -1.0, 5.0)])
@pytest.mark.parametrize("tau", [0.05, 0.25])
@pytest.mark.parametrize("ring", [0.0, 0.3])
def test_check_spec_verdicts_are_the_signs_of_the_margins(spec: StepSpec, y0: float, reference: float,
                                                          t_step: float, tau: float, ring: float) -> None:
    """Every check passes exactly when its margins are inside (the one envelope implementation)."""
    t = np.linspace(0.0, spec.horizon_s, 3001)
    shape = 1.0 - np.exp(-t / tau) * np.cos(ring * 40.0 * t)
    y = y0 + (reference - y0) * shape
    m = step_metrics(t + t_step, y, y0=y0, reference=reference, t_step=t_step)
    margins = grading.spec_margins(t + t_step, y, m, spec)
    c = {c.name.split()[0]: c.passed for c in check_spec(t + t_step, y, m, spec)}
    assert np.allclose(margins.tau_s, t, rtol=0.0, atol=1e-12)
    assert c["overshoot"] is bool(margins.overshoot > 0.0)
    assert c["precision"] is bool(min(margins.precision) >= 0.0)
    assert c["upper"] is bool(margins.upper.min() >= 0.0)
    assert c["lower"] is bool(margins.lower.min() >= 0.0)


def test_margins_say_which_segment_constrains_each_sample(spec: StepSpec) -> None:
    t = _grid(spec)
    margins = grading.spec_margins(t, np.ones_like(t), step_metrics(t, np.ones_like(t)), spec)
    for k, i in enumerate(margins.segment):
        inside = [j for j, seg in enumerate(spec.lower_envelope) if seg.t0_s < t[k] < seg.t1_s]
        assert [int(i)] == inside if inside else i == -1
        assert math.isinf(margins.lower[k]) is bool(i == -1)


def test_margin_tightens_every_bound_by_a_fraction_of_the_step(spec: StepSpec) -> None:
    t = _grid(spec)
    y = 0.5 * (1.0 - np.exp(-t / 0.05))  # a step of 0.5 from 0
    m = step_metrics(t, y, reference=0.5)
    loose, tight = (grading.spec_margins(t, y, m, spec, margin=v) for v in (0.0, 0.01))
    assert np.allclose(loose.upper - tight.upper, 0.005)
    positive = np.array([spec.lower_envelope[i].y_min > 0.0 if i >= 0 else False for i in loose.segment])
    assert np.allclose(loose.lower[positive] - tight.lower[positive], 0.005)
    assert np.array_equal(loose.lower[~positive], tight.lower[~positive])
    assert np.allclose(np.subtract(loose.precision, tight.precision), 0.005)
    assert loose.overshoot - tight.overshoot == pytest.approx(1.0)  # 100 × 0.01 percentage points
