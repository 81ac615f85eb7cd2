"""Step-response grading: MATLAB ``stepinfo`` metrics and the paper's design specification.

One concept per function: :func:`step_metrics` measures a sampled step response,
:func:`spec_margins` measures how far it lies inside each line of a :class:`StepSpec`
(the paper's §4 specification or a user's own bands; the tuner's constraints are these
margins), :func:`check_spec` grades it from those margins, and :func:`passed` folds the
checks into one verdict. Nothing here
simulates; the arrays come from a simulation, a flight log or ``control.step_response``.

Definitions (those under which the paper's Tables 8–12 are reproduced, see
``docs/reproduction.md``): MATLAB ``stepinfo`` semantics on a step from ``y0`` to
the final value, with crossing times linearly interpolated between samples; steady-state
error ``|r - y(T)|`` at the end of the horizon; RMSE of ``r - y`` over uniform samples.

Differences from ``control.step_info`` (python-control 0.10.2), which the tests pin down:

* rise and settling times are interpolated crossing times; ``step_info`` reports the first
  sample at or past each crossing, so the two differ by less than one sample interval;
* the step may start from ``y0 != 0`` and the times may be measured from a step instant
  ``t_step`` other than ``t[0]``; for ``y0 = 0`` and ``t[0] = t_step = 0`` every other
  field (overshoot, undershoot, peak, peak time, settling min/max) equals ``step_info``'s;
* a response that never reaches the 10 %/90 % levels gets ``rise_s = nan`` where
  ``step_info`` raises ``IndexError``;
* a sample exactly on the settling band's edge counts as inside (``<=``); ``step_info``
  counts it as outside.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from plant.config import as_float, get_float, get_mapping, load_package_yaml, load_yaml, refuse_unknown_keys
from plant.errors import ConfigError, SimulationError

__all__ = [
    "METRIC_KEYS",
    "EnvelopeSegment",
    "SpecCheck",
    "SpecMargins",
    "StepMetrics",
    "StepSpec",
    "check_spec",
    "load_spec",
    "passed",
    "spec_margins",
    "step_metrics",
]

logger = logging.getLogger(__name__)

METRIC_KEYS: tuple[str, ...] = ("rise_s", "settling_s", "overshoot_pct", "steady_state_error",
                                "rmse")
"""The keys of :meth:`StepMetrics.as_dict`, in the column order of the paper's Tables 8–11."""

MAX_RESAMPLE_POINTS = 1_000_000
"""Upper bound on the uniform grid a non-uniform series is resampled onto for the RMSE."""

_UNIFORM_RTOL = 1e-6  # spread of the sample intervals, relative to their mean, still "uniform"

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepMetrics:
    """Characteristics of one step response (see :func:`step_metrics` for the definitions).

    Times are in seconds from the step instant; values are in the unit of ``y``.
    """

    rise_s: float
    """Rise time 10 % → 90 % of the step, s; nan if a level is never reached."""
    settling_s: float
    """Settling time into the ±2 % band for good, s; nan if the last sample is outside."""
    overshoot_pct: float
    """Overshoot past the final value, % of the step ``final - y0`` (>= 0)."""
    steady_state_error: float
    """``|reference - y[-1]|``, unit of y."""
    rmse: float
    """Root mean square of ``reference - y`` over a uniform grid, unit of y."""
    undershoot_pct: float
    """Excursion opposite to the step, % of the step (>= 0)."""
    peak: float
    """``max |y - y0|`` over the samples, unit of y."""
    peak_time_s: float
    """Time of the first sample attaining :attr:`peak`, s."""
    settling_min: float
    """``min(y after the 90 % crossing, final_value)``, unit of y; nan if never risen."""
    settling_max: float
    """``max(y after the 90 % crossing, final_value)``, unit of y; nan if never risen."""
    final_value: float
    """The value the step is measured to (default ``y[-1]``), unit of y."""
    initial_value: float
    """``y0``, the value the step is measured from, unit of y."""
    reference: float
    """The commanded value the errors are measured against, unit of y."""
    t_step_s: float
    """The step instant, s, on the time axis of ``t``; every ``*_s`` time is relative to it."""
    rmse_samples: float
    """RMSE over the given samples, unweighted (equals :attr:`rmse` on a uniform grid)."""

    def as_dict(self) -> dict[str, float]:
        """The five metrics of the paper's tables, keyed by :data:`METRIC_KEYS` (may hold nan)."""
        return {key: float(getattr(self, key)) for key in METRIC_KEYS}

    def full_dict(self) -> dict[str, float]:
        """Every field, keyed by its name (may hold nan)."""
        return {key: float(value) for key, value in dataclasses.asdict(self).items()}


def step_metrics(
    t: ArrayLike,
    y: ArrayLike,
    *,
    reference: float = 1.0,
    y0: float = 0.0,
    final_value: float | None = None,
    t_step: float | None = None,
    settling_threshold: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
) -> StepMetrics:
    """Measure a sampled step response with MATLAB ``stepinfo`` semantics.

    The step goes from ``y0`` to ``final_value``; with ``A = |final_value - y0|`` and
    ``s = sign(final_value - y0)``, ``d = s (y - y0)`` is the response along the step.
    Between samples ``y`` is taken as linear, so crossing times are interpolated.

    * ``rise_s``: time from the first crossing of ``d = rise_limits[0] A`` to the first
      crossing of ``d = rise_limits[1] A`` (a sample already at or past a level crosses
      it at its own time); nan if ``d`` never reaches a level.
    * ``settling_s``: the instant after which ``|y - final_value| <= settling_threshold A``
      holds for good: the last exit from the band, interpolated between the last sample
      outside it and the next one. ``t[0] - t_step`` (0 by default) if every sample is
      inside; nan if the last sample is outside (possible only with ``final_value`` given).
    * ``overshoot_pct = max(0, 100 (max d - A) / A)``;
      ``undershoot_pct = max(0, -100 min d / A)``.
    * ``peak = max |y - y0|`` and ``peak_time_s`` its first sample (``step_info``'s Peak and
      PeakTime for ``y0 = 0``; no interpolation).
    * ``settling_min``/``settling_max``: min/max of ``y`` over the samples from the first
      one at or past the upper rise level, and of ``final_value`` itself (as
      ``control.step_info``), so ``settling_min <= final_value <= settling_max``.
    * ``steady_state_error = |reference - y[-1]|``, the error at the end of the horizon
      (not at ``final_value``).
    * ``rmse = sqrt(mean((reference - y)**2))`` over uniform samples: the samples
      themselves when the grid is uniform (sample intervals within 1e-6 of their mean,
      relatively); otherwise ``y`` is first resampled linearly onto a uniform grid over
      ``[t[0], t[-1]]`` whose spacing is the smallest sample interval (at most
      :data:`MAX_RESAMPLE_POINTS` points). ``rmse_samples`` is the plain mean over the
      given samples, for comparison with a variable-step solver's log.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s; finite, strictly increasing, ``n >= 3``.
    y : array_like, shape (n,)
        Response samples, any unit; finite. Every sample is taken as after the step.
    reference : float, optional
        The commanded value, unit of y (default 1, the paper's unit step). Used only by
        ``steady_state_error`` and the RMSEs.
    y0 : float, optional
        The value before the step, unit of y (default 0).
    final_value : float, optional
        The value the step is measured to, unit of y. Default ``y[-1]``, as MATLAB
        ``stepinfo(y, t)`` and ``control.step_info`` on data do.
    t_step : float, optional
        The step instant, s, at or before ``t[0]``; default ``t[0]``. Every reported time
        is relative to it. Pass only the samples from the step on.
    settling_threshold : float, optional
        Half-width of the settling band as a fraction of ``A``, in (0, 1) (default 0.02).
    rise_limits : (float, float), optional
        Lower and upper rise levels as fractions of ``A``, ``0 <= lo < hi <= 1``
        (default (0.1, 0.9)).

    Returns
    -------
    StepMetrics
        Times in s from ``t_step``, percentages of the step, values in the unit of ``y``.

    Raises
    ------
    SimulationError
        If ``t`` or ``y`` is not 1-D, their lengths differ, there are fewer than 3 samples,
        a value is not finite, ``t`` is not strictly increasing, or
        ``final_value == y0`` (no step to measure).
    ConfigError
        If ``reference``, ``y0``, ``final_value`` or ``t_step`` is not finite, ``t_step`` is
        after ``t[0]``, or ``settling_threshold``/``rise_limits`` is out of range.

    Examples
    --------
    A first-order lag with time constant 0.2 s: rise ``0.2 ln 9`` = 0.4394 s, settling
    ``0.2 ln 50`` = 0.7824 s, and an RMSE near the continuous ``sqrt(0.1 / 3)`` = 0.1826
    (the 3001 samples weight the large initial error a little more).

    >>> import numpy as np
    >>> t = np.linspace(0.0, 3.0, 3001)
    >>> m = step_metrics(t, 1.0 - np.exp(-t / 0.2))
    >>> print(f"{m.rise_s:.4f} {m.settling_s:.4f} {m.overshoot_pct:.1f} {m.rmse:.4f}")
    0.4394 0.7824 0.0 0.1830
    >>> sorted(m.as_dict())
    ['overshoot_pct', 'rise_s', 'rmse', 'settling_s', 'steady_state_error']
    """
    tt, yy = _series(t, y)
    r = as_float(reference, "reference")
    y_init = as_float(y0, "y0")
    y_final = float(yy[-1]) if final_value is None else as_float(final_value, "final_value")
    t_ref = float(tt[0]) if t_step is None else as_float(t_step, "t_step")
    if t_ref > tt[0]:
        raise ConfigError(f"t_step: {t_ref!r} is after the first sample t[0] = {float(tt[0])!r}; "
                          "pass only the samples from the step on")
    threshold = as_float(settling_threshold, "settling_threshold", lo=0.0, hi=1.0, lo_open=True)
    lo, hi = _rise_limits(rise_limits)
    if y_final == y_init:
        raise SimulationError(f"final value {y_final!r} equals the initial value y0: "
                              "no step to measure")

    tau = tt - t_ref
    sign = 1.0 if y_final > y_init else -1.0
    amp = abs(y_final - y_init)
    d = sign * (yy - y_init)

    t_lo, _ = _first_crossing(tau, d, lo * amp)
    t_hi, k_hi = _first_crossing(tau, d, hi * amp)
    if k_hi is None:
        settling_min = settling_max = math.nan
    else:
        settling_min = min(float(yy[k_hi:].min()), y_final)
        settling_max = max(float(yy[k_hi:].max()), y_final)

    d_max = float(d.max())
    d_min = float(d.min())
    overshoot = 100.0 * (d_max - amp) / amp if d_max > amp else 0.0
    undershoot = -100.0 * d_min / amp if d_min < 0.0 else 0.0
    k_peak = int(np.argmax(np.abs(yy - y_init)))

    err = r - yy
    return StepMetrics(
        rise_s=t_hi - t_lo,
        settling_s=_settling_time(tau, yy - y_final, threshold * amp),
        overshoot_pct=overshoot,
        steady_state_error=abs(float(err[-1])),
        rmse=_uniform_rmse(tt, err),
        undershoot_pct=undershoot,
        peak=abs(float(yy[k_peak]) - y_init),
        peak_time_s=float(tau[k_peak]),
        settling_min=settling_min,
        settling_max=settling_max,
        final_value=y_final,
        initial_value=y_init,
        reference=r,
        t_step_s=t_ref,
        rmse_samples=_rms(err),
    )


def _series(t: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Validate a time series: 1-D, same length, >= 3 samples, finite, t strictly increasing."""
    arrays = []
    for name, value in (("t", t), ("y", y)):
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise SimulationError(f"{name}: not an array of numbers: {exc}") from exc
        if arr.ndim != 1:
            raise SimulationError(f"{name}: expected a 1-D array, got shape {arr.shape}")
        arrays.append(arr)
    tt, yy = arrays
    if tt.size != yy.size:
        raise SimulationError(f"t has {tt.size} samples but y has {yy.size}")
    if tt.size < 3:
        raise SimulationError(f"need at least 3 samples, got {tt.size}")
    for name, arr in (("t", tt), ("y", yy)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise SimulationError(f"{name}[{bad[0]}] is {float(arr[bad[0]])!r}: values must be finite")
    steps = np.flatnonzero(np.diff(tt) <= 0.0)
    if steps.size:
        k = int(steps[0]) + 1
        raise SimulationError(f"t is not strictly increasing: t[{k - 1}] = {float(tt[k - 1])!r}, "
                              f"t[{k}] = {float(tt[k])!r}")
    return tt, yy


def _rise_limits(limits: tuple[float, float]) -> tuple[float, float]:
    if isinstance(limits, (str, bytes)) or not isinstance(limits, Sequence) or len(limits) != 2:
        raise ConfigError(f"rise_limits: expected two fractions (lo, hi), got {limits!r}")
    lo = as_float(limits[0], "rise_limits[0]", lo=0.0, hi=1.0)
    hi = as_float(limits[1], "rise_limits[1]", lo=0.0, hi=1.0)
    if lo >= hi:
        raise ConfigError(f"rise_limits: lower level {lo!r} must be below the upper {hi!r}")
    return lo, hi


def _first_crossing(tau: FloatArray, d: FloatArray, level: float) -> tuple[float, int | None]:
    """Interpolated time at which ``d`` first reaches ``level``, and the first sample at/past it.

    ``(nan, None)`` if ``d`` never reaches ``level``.
    """
    at_or_past = np.flatnonzero(d >= level)
    if at_or_past.size == 0:
        return math.nan, None
    k = int(at_or_past[0])
    if k == 0:
        return float(tau[0]), 0
    frac = (level - d[k - 1]) / (d[k] - d[k - 1])  # d[k-1] < level <= d[k]
    return float(tau[k - 1] + frac * (tau[k] - tau[k - 1])), k


def _settling_time(tau: FloatArray, e: FloatArray, band: float) -> float:
    """Interpolated last exit of ``e = y - final`` from ``[-band, band]``."""
    outside = np.flatnonzero(np.abs(e) > band)
    if outside.size == 0:
        return float(tau[0])
    j = int(outside[-1])
    if j == tau.size - 1:
        return math.nan
    edge = math.copysign(band, float(e[j]))  # the edge crossed between samples j and j+1
    frac = (e[j] - edge) / (e[j] - e[j + 1])
    return float(tau[j] + frac * (tau[j + 1] - tau[j]))


def _rms(err: FloatArray) -> float:
    """Root mean square, scaled first so that finite but huge errors do not overflow."""
    scale = float(np.max(np.abs(err))) if err.size else 0.0
    if scale == 0.0:
        return 0.0
    return scale * math.sqrt(float(np.mean((err / scale) ** 2)))


def _uniform_rmse(t: FloatArray, err: FloatArray) -> float:
    dt = np.diff(t)
    dt_min = float(dt.min())
    if float(dt.max()) - dt_min > _UNIFORM_RTOL * float(dt.mean()):
        span = float(t[-1] - t[0])
        n = min(max(math.ceil(span / dt_min - 1e-9) + 1, t.size), max(MAX_RESAMPLE_POINTS, t.size))
        logger.debug("non-uniform grid: RMSE over %d uniform samples instead of %d", n, t.size)
        err = np.interp(np.linspace(float(t[0]), float(t[-1]), n), t, err)
    return _rms(err)


class EnvelopeSegment(NamedTuple):
    """One piece of a lower envelope: ``y >= y_min`` (fraction of the step) for t0 < t < t1."""

    t0_s: float
    t1_s: float
    y_min: float


@dataclass(frozen=True)
class StepSpec:
    """A step-response design specification (the paper's §4 ``spec`` and tuning envelope).

    Bounds on ``y`` are fractions of the step ``reference - y0`` (1.0 = the step's full
    amplitude, the paper's unit step), so a spec applies to any step size and sign.

    Attributes
    ----------
    overshoot_max_pct : float
        Overshoot must be strictly below this, % (> 0).
    precision_pct : float
        The steady-state error must be at most this, % of the step (> 0).
    upper_amplitude : float
        Upper envelope level before its overshoot allowance, fraction of the step (> 0).
    upper_overshoot_pct : float
        Allowance above ``upper_amplitude``, % (>= 0): the bound is
        ``upper_amplitude (1 + upper_overshoot_pct / 100)``.
    lower_envelope : tuple of EnvelopeSegment
        Non-overlapping segments in increasing time, each an open interval
        ``t0_s < t - t_step < t1_s`` (s) on which ``y >= y_min`` (fraction of the step).
    horizon_s : float
        The simulation horizon the spec is meant for, s (> 0).
    time_precision_s : float or None
        The paper's stated time precision, s, if given (informational).
    """

    overshoot_max_pct: float
    precision_pct: float
    upper_amplitude: float
    upper_overshoot_pct: float
    lower_envelope: tuple[EnvelopeSegment, ...]
    horizon_s: float
    time_precision_s: float | None = None

    def __post_init__(self) -> None:
        as_float(self.overshoot_max_pct, "StepSpec.overshoot_max_pct", lo=0.0, lo_open=True)
        as_float(self.precision_pct, "StepSpec.precision_pct", lo=0.0, lo_open=True)
        as_float(self.upper_amplitude, "StepSpec.upper_amplitude", lo=0.0, lo_open=True)
        as_float(self.upper_overshoot_pct, "StepSpec.upper_overshoot_pct", lo=0.0)
        as_float(self.horizon_s, "StepSpec.horizon_s", lo=0.0, lo_open=True)
        if self.time_precision_s is not None:
            as_float(self.time_precision_s, "StepSpec.time_precision_s", lo=0.0, lo_open=True)
        segments = tuple(EnvelopeSegment(*(as_float(v, f"StepSpec.lower_envelope[{i}]")
                                           for v in seg))
                         for i, seg in enumerate(self.lower_envelope))
        _check_segments(segments, "StepSpec.lower_envelope")
        object.__setattr__(self, "lower_envelope", segments)

    @property
    def upper_bound(self) -> float:
        """The upper envelope, fraction of the step: ``amplitude (1 + overshoot / 100)``."""
        return self.upper_amplitude * (1.0 + self.upper_overshoot_pct / 100.0)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "spec") -> StepSpec:
        """Build a spec from a mapping with the schema of ``paper_data.yaml``'s ``spec:``.

        Keys: ``overshoot_max_pct``, ``precision_pct``, optional ``time_precision_s`` and
        ``horizon_s`` (default: the end of the last lower-envelope segment), and
        ``tuning`` holding ``upper_envelope: {amplitude, overshoot_pct}`` and
        ``lower_envelope: [{t0, t1, y}, ...]``. Other keys under ``tuning`` (the tuner's
        ``method``, ``gain_bounds``) are ignored here; unknown keys elsewhere are refused.

        Raises
        ------
        ConfigError
            On a missing, unknown, non-numeric or out-of-range value, naming its key path
            under ``where``.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
        refuse_unknown_keys(data, {"overshoot_max_pct", "precision_pct", "time_precision_s",
                               "horizon_s", "tuning"}, where)
        tuning = get_mapping(data, "tuning", where)
        upper = get_mapping(tuning, "upper_envelope", f"{where}.tuning")
        w_up = f"{where}.tuning.upper_envelope"
        refuse_unknown_keys(upper, {"amplitude", "overshoot_pct"}, w_up)
        segments = _segments(tuning, f"{where}.tuning")
        horizon = (get_float(data, "horizon_s", where, lo=0.0, lo_open=True)
                   if "horizon_s" in data else max(seg.t1_s for seg in segments))
        precision_t = (get_float(data, "time_precision_s", where, lo=0.0, lo_open=True)
                       if "time_precision_s" in data else None)
        return cls(
            overshoot_max_pct=get_float(data, "overshoot_max_pct", where, lo=0.0, lo_open=True),
            precision_pct=get_float(data, "precision_pct", where, lo=0.0, lo_open=True),
            upper_amplitude=get_float(upper, "amplitude", w_up, lo=0.0, lo_open=True),
            upper_overshoot_pct=get_float(upper, "overshoot_pct", w_up, lo=0.0),
            lower_envelope=segments,
            horizon_s=horizon,
            time_precision_s=precision_t,
        )

    @classmethod
    def paper(cls) -> StepSpec:
        """The paper's §4 specification, from the packaged ``plant/data/paper_data.yaml``."""
        return cls.from_mapping(load_package_yaml("plant", "paper_data.yaml")["spec"],
                                "plant/data/paper_data.yaml: spec")


def _segments(tuning: Mapping[str, Any], where: str) -> tuple[EnvelopeSegment, ...]:
    if "lower_envelope" not in tuning:
        raise ConfigError(f"{where}: missing key 'lower_envelope'")
    raw = tuning["lower_envelope"]
    where = f"{where}.lower_envelope"
    if isinstance(raw, (str, bytes)) or not isinstance(raw, Sequence):
        raise ConfigError(f"{where}: expected a list of {{t0, t1, y}} segments, got {raw!r}")
    segments = []
    for i, item in enumerate(raw):
        w = f"{where}[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"{w}: expected a mapping {{t0, t1, y}}, got {item!r}")
        refuse_unknown_keys(item, {"t0", "t1", "y"}, w)
        segments.append(EnvelopeSegment(get_float(item, "t0", w, lo=0.0),
                                        get_float(item, "t1", w), get_float(item, "y", w)))
    _check_segments(tuple(segments), where)
    return tuple(segments)


def _check_segments(segments: tuple[EnvelopeSegment, ...], where: str) -> None:
    if not segments:
        raise ConfigError(f"{where}: expected at least one segment")
    for i, seg in enumerate(segments):
        if seg.t0_s < 0.0:
            raise ConfigError(f"{where}[{i}]: t0 = {seg.t0_s!r} is before the step")
        if seg.t1_s <= seg.t0_s:
            raise ConfigError(f"{where}[{i}]: t1 = {seg.t1_s!r} must be after t0 = {seg.t0_s!r}")
        if i and seg.t0_s < segments[i - 1].t1_s:
            raise ConfigError(f"{where}[{i}]: starts at {seg.t0_s!r}, before segment {i - 1} "
                              f"ends at {segments[i - 1].t1_s!r} (segments must be in order "
                              "and not overlap)")


def load_spec(source: str | Path) -> StepSpec:
    """Load a :class:`StepSpec`: the string ``"paper"``, or a YAML file.

    The file is either a whole ``paper_data.yaml``-like document with a top-level
    ``spec:`` mapping, or that mapping itself (see :meth:`StepSpec.from_mapping`). A file
    literally named ``paper`` is read when given as a :class:`~pathlib.Path`.

    Raises
    ------
    ConfigError
        If the file cannot be read or parsed, or the spec is invalid.
    """
    if isinstance(source, str) and source == "paper":
        return StepSpec.paper()
    data = load_yaml(source)
    if "spec" in data:
        return StepSpec.from_mapping(get_mapping(data, "spec", str(source)), f"{source}: spec")
    return StepSpec.from_mapping(data, str(source))


@dataclass(frozen=True)
class SpecCheck:
    """The outcome of one specification check.

    Attributes
    ----------
    name : str
        ``"overshoot < 10%"``, ``"precision ±1%"``, ``"upper envelope"`` or
        ``"lower envelope"`` (numbers from the spec).
    passed : bool
        Whether the response meets it.
    detail : str
        One line for a report: the measured value against the bound.
    t_violation_s : float or None
        Envelopes: time of the first violating sample, s from the step; else None.
    value : float or None
        Overshoot, %; steady-state error, unit of y; envelopes: ``y`` at the first
        violating sample, or None when they pass.
    """

    name: str
    passed: bool
    detail: str
    t_violation_s: float | None = None
    value: float | None = None


@dataclass(frozen=True)
class SpecMargins:
    """How far a step response lies inside each line of a :class:`StepSpec` (negative: outside).

    The one implementation of the spec's envelope: :func:`check_spec` grades from it and
    the tuner (:mod:`tools.tune`) builds its SLSQP constraints from it. Margins are in the
    unit of ``y`` along the step, ``d = s (y - y0)`` with ``D = reference - y0`` and
    ``s = sign(D)``, each bound tightened by ``margin`` (a fraction of the step; see
    :func:`spec_margins`).

    Attributes
    ----------
    tau_s : ndarray, shape (n,)
        Sample times from the step, s.
    upper : ndarray, shape (n,)
        ``(upper_bound - margin) |D| - d`` at every sample; the spec needs ``>= 0``.
    lower : ndarray, shape (n,)
        ``d - y_min |D| - m |D|`` at the samples a lower segment constrains (open
        intervals ``t0 < tau < t1``), ``+inf`` elsewhere; the spec needs ``>= 0``.
        ``m = margin`` on segments with ``y_min > 0``, else 0 (the first samples of a
        slow plant are ~0 and stay allowed).
    segment : ndarray of int, shape (n,)
        Index in ``spec.lower_envelope`` of the segment constraining each sample, -1 none.
    precision : tuple of float
        ``(tol - e, tol + e)`` with ``e = reference - y[-1]`` and
        ``tol = (precision_pct / 100 - margin) |D|``: both ``>= 0`` exactly when the
        steady-state error is within the precision.
    overshoot : float
        ``overshoot_max_pct - 100 margin - overshoot_pct``, percentage points; the spec
        needs ``> 0`` (overshoot strictly below its maximum).
    """

    tau_s: FloatArray
    upper: FloatArray
    lower: FloatArray
    segment: NDArray[np.intp]
    precision: tuple[float, float]
    overshoot: float


def spec_margins(t: ArrayLike, y: ArrayLike, metrics: StepMetrics, spec: StepSpec, *,
                 margin: float = 0.0) -> SpecMargins:
    """The margins of a step response to every line of ``spec`` (see :class:`SpecMargins`).

    Parameters
    ----------
    t, y : array_like, shape (n,)
        The response ``metrics`` was measured on: times, s, and values.
    metrics : StepMetrics
        From :func:`step_metrics` on ``t``, ``y``: its ``initial_value``, ``reference``,
        ``t_step_s`` and ``overshoot_pct`` place the step.
    spec : StepSpec
        The bands, as fractions of the step.
    margin : float
        Tightening of every bound, fraction of the step (overshoot: ``100 margin``
        percentage points); 0 grades the spec itself.

    Raises
    ------
    SimulationError
        If ``t``, ``y`` are invalid (as in :func:`step_metrics`).
    ConfigError
        If ``metrics.reference`` equals ``y0`` (the envelopes would have no scale).
    """
    tt, yy = _series(t, y)
    y0, r = metrics.initial_value, metrics.reference
    step = r - y0
    if step == 0.0:
        raise ConfigError(f"reference {r!r} equals the initial value y0: the envelopes "
                          "have no scale")
    size = abs(step)
    sign = math.copysign(1.0, step)
    tau = tt - metrics.t_step_s
    d = sign * (yy - y0)  # along the step; the bounds below are in these units
    upper = (spec.upper_bound - margin) * size - d
    lower = np.full(tau.shape, np.inf)
    segment = np.full(tau.shape, -1, dtype=np.intp)
    for i, seg in enumerate(spec.lower_envelope):
        inside = (tau > seg.t0_s) & (tau < seg.t1_s)
        m = margin if seg.y_min > 0.0 else 0.0
        lower[inside] = (d[inside] - seg.y_min * size) - m * size
        segment[inside] = i
    tol = (spec.precision_pct / 100.0 - margin) * size
    e = r - float(yy[-1])
    overshoot = spec.overshoot_max_pct - 100.0 * margin - metrics.overshoot_pct
    return SpecMargins(tau, upper, lower, segment, (tol - e, tol + e), overshoot)


def check_spec(
    t: ArrayLike,
    y: ArrayLike,
    metrics: StepMetrics,
    spec: StepSpec,
    reference: float | None = None,
    t_step: float | None = None,
) -> list[SpecCheck]:
    """Grade a step response against ``spec``.

    With ``D = reference - y0`` (``y0 = metrics.initial_value``), ``s = sign(D)`` and
    ``tau = t - t_step``, comparisons are exact (no tolerance) and use the margins of
    :func:`spec_margins` (no tightening):

    * ``"overshoot < X%"``: ``metrics.overshoot_pct < spec.overshoot_max_pct``;
    * ``"precision ±P%"``: ``metrics.steady_state_error <= P/100 |D|``;
    * ``"upper envelope"``: ``s (y - y0) <= spec.upper_bound |D|`` at every sample;
    * ``"lower envelope"``: ``s (y - y0) >= y_min |D|`` at every sample with
      ``t0 < tau < t1`` for a segment (open intervals, as the paper's ``0 < t < 0.5``:
      a sample exactly on a segment's end is not constrained by it).

    Envelope failures report the first violating sample's ``tau`` and ``y``. The
    envelopes are checked over all the given samples; simulate ``spec.horizon_s``.

    Parameters
    ----------
    t, y : array_like, shape (n,)
        The response ``metrics`` was measured on: times, s, and values.
    metrics : StepMetrics
        From :func:`step_metrics` on ``t``, ``y``.
    spec : StepSpec
        The bands, as fractions of the step.
    reference : float, optional
        The commanded value, unit of y; default ``metrics.reference``. Must equal it.
    t_step : float, optional
        The step instant, s; default ``metrics.t_step_s``. Must equal it.

    Returns
    -------
    list of SpecCheck
        Overshoot, precision, upper envelope, lower envelope, in that order.

    Raises
    ------
    SimulationError
        If ``t``, ``y`` are invalid (as in :func:`step_metrics`).
    ConfigError
        If ``reference`` or ``t_step`` disagrees with ``metrics``, or ``reference``
        equals ``y0`` (the envelopes would have no scale).

    Examples
    --------
    A first-order lag with time constant 0.25 s is still below 90 % at 0.5 s:

    >>> import numpy as np
    >>> t = np.linspace(0.0, 3.0, 3001)
    >>> y = 1.0 - np.exp(-t / 0.25)
    >>> checks = check_spec(t, y, step_metrics(t, y), StepSpec.paper())
    >>> for c in checks:
    ...     print(c.name, c.passed, c.t_violation_s)
    overshoot < 10% True None
    precision ±1% True None
    upper envelope True None
    lower envelope False 0.501
    >>> passed(checks)
    False
    """
    tt, yy = _series(t, y)
    r = metrics.reference if reference is None else as_float(reference, "reference")
    t_ref = metrics.t_step_s if t_step is None else as_float(t_step, "t_step")
    if r != metrics.reference:
        raise ConfigError(f"reference {r!r} differs from the {metrics.reference!r} "
                          "the metrics were measured against")
    if t_ref != metrics.t_step_s:
        raise ConfigError(f"t_step {t_ref!r} differs from the {metrics.t_step_s!r} "
                          "the metrics were measured from")
    margins = spec_margins(tt, yy, metrics, spec)
    y0 = metrics.initial_value
    step = r - y0
    size = abs(step)
    sign = math.copysign(1.0, step)

    checks = []
    ovs, ovs_max = metrics.overshoot_pct, spec.overshoot_max_pct
    ok = bool(margins.overshoot > 0.0)
    checks.append(SpecCheck(f"overshoot < {ovs_max:g}%", ok,
                            f"overshoot {ovs:.6g}% {'<' if ok else '>='} {ovs_max:g}%", value=ovs))
    sse, sse_max = metrics.steady_state_error, spec.precision_pct / 100.0 * size
    ok = bool(min(margins.precision) >= 0.0)
    checks.append(SpecCheck(f"precision ±{spec.precision_pct:g}%", ok,
                            f"steady-state error {sse:.6g} {'<=' if ok else '>'} "
                            f"{sse_max:.6g} ({spec.precision_pct:g}% of the step {size:.6g})",
                            value=sse))
    tau = margins.tau_s
    checks.append(_envelope("upper envelope", tau, yy, margins.upper,
                            y0 + sign * (spec.upper_bound * size)))
    y_min = np.array([seg.y_min for seg in spec.lower_envelope] + [-np.inf])[margins.segment]
    checks.append(_envelope("lower envelope", tau, yy, margins.lower, y0 + sign * (y_min * size)))
    return checks


def _envelope(name: str, tau: FloatArray, y: FloatArray, margin: FloatArray,
              bound: FloatArray | float) -> SpecCheck:
    """One envelope check from the per-sample ``margin`` (negative = violated)."""
    bounds = np.broadcast_to(np.asarray(bound, dtype=np.float64), tau.shape)
    constrained = np.flatnonzero(np.isfinite(margin))
    if constrained.size == 0:
        return SpecCheck(name, True, "no sample falls inside the envelope's intervals")
    bad = np.flatnonzero(margin < 0.0)
    if bad.size:
        k = int(bad[0])
        return SpecCheck(name, False, f"y = {y[k]:.6g} beyond the bound {bounds[k]:.6g} "
                         f"at t = {tau[k]:.6g} s ({bad.size} samples violate)",
                         t_violation_s=float(tau[k]), value=float(y[k]))
    k = int(constrained[np.argmin(margin[constrained])])
    return SpecCheck(name, True, f"within bounds; closest y = {y[k]:.6g} against "
                     f"{bounds[k]:.6g} at t = {tau[k]:.6g} s")


def passed(checks: Sequence[SpecCheck]) -> bool:
    """True if every check passed (and there is at least one).

    Raises
    ------
    ConfigError
        If ``checks`` is empty: an empty grade is a bug, not a pass.
    """
    if not checks:
        raise ConfigError("no spec checks to combine")
    return all(c.passed for c in checks)
