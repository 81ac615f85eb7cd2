"""Monte-Carlo campaigns: which law keeps its promise when the vehicle is not the nominal one.

A campaign draws ``n`` perturbed vehicles (:class:`tools.robustness.Case`) from stated
distributions (:class:`Distributions`; :data:`DEFAULT_DISTRIBUTIONS` or a YAML file),
flies every chosen law × axis of a gain set on each of them through the one offline rig
(:func:`tools.robustness.run_flights`: :func:`tools.robustness.fly`, the firmware's
laws, control core and vehicles), grades every step against the §4 specification
(:mod:`tools.grading`), and reports per law the pass rate with its 95 % Wilson
confidence interval and the distributions of the step metrics (:func:`summarize`,
:func:`format_markdown`, :func:`to_json`; box plots with ``--plot``).

Determinism: draw ``k`` of a campaign of seed ``s`` takes each factor from its own
stream, ``numpy.random.SeedSequence(s, spawn_key=(k, i))`` with ``i`` the factor's
place in :data:`DRAWN_FACTORS`, and its instruments', turbulence's and faults' seed
from ``SeedSequence(s, spawn_key=(k,))``. A campaign is therefore the same, bit for bit,
whatever runs it (serially, on local Dask workers or on a cluster: :mod:`tools.dispatch`),
the first ``n`` draws of a bigger campaign of the same seed are the smaller campaign,
and switching one factor's distribution leaves the other factors' draws unchanged.

Usage::

    fcu-mc [--gains NAME|FILE] [--plant nonlinear|paper] [--laws PD,LQR,...] [--axes roll,z,...]
           [-n DRAWS] [--seed S] [--distributions FILE.yaml] [--rate HZ] [--spec paper|FILE]
           [--json FILE] [--markdown FILE] [--plot FILE.png] [--workers N | --scheduler ADDRESS]
           [--quiet | --progress]

prints the Markdown report on stdout (and to ``--markdown``), the JSON report to
``--json``, box plots to ``--plot``; progress lines and the wall time on stderr. Exit
codes: 0, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fcu.laws import Law
from plant.axes import AXES
from plant.errors import ConfigError
from tools import cli, dispatch
from tools.grading import METRIC_KEYS, StepSpec
from tools.robustness import NOMINAL_CASE, NONLINEAR_ONLY, Case, Outcome, StepTask, run_flights, unflyable

if TYPE_CHECKING:  # the gain sets and the airframe load SciPy: imported where used, after parsing
    from fcu.gains import GainSet
    from plant.airframe import Airframe

__all__ = [
    "DEFAULT_DISTRIBUTIONS",
    "DRAWN_FACTORS",
    "Campaign",
    "Distribution",
    "Distributions",
    "Kind",
    "PassRate",
    "draw_cases",
    "format_markdown",
    "load_distributions",
    "main",
    "run_campaign",
    "summarize",
    "to_json",
    "wilson_interval",
]

#: The :class:`~tools.robustness.Case` fields a campaign can draw, in the order that numbers their
#: random streams (never reorder: it would change every campaign).
DRAWN_FACTORS: tuple[str, ...] = (
    "mass_scale", "inertia_scale", "ixx_scale", "iyy_scale", "izz_scale", "motor_tau_scale",
    "thrust_scale", "drag_scale", "noise_scale", "wind_north_mps", "wind_east_mps", "turbulence_w20_mps",
    "motor_thrust", "faulty_motor", "air_drag_nspm")

#: z of a two-sided 95 % normal interval.
Z95 = 1.959963984540054
#: Quantiles of the metric distributions in the reports, %.
QUANTILES_PCT: tuple[float, ...] = (5.0, 25.0, 50.0, 75.0, 95.0)
#: A truncated normal's bounds, standard deviations from its mean.
NORMAL_TRUNCATION_SD = 3.0


class Kind(StrEnum):
    """The shape of a factor's distribution (its YAML key)."""

    FIXED = "fixed"            #: always ``value``
    UNIFORM = "uniform"        #: uniform on ``[lo, hi]``
    LOGUNIFORM = "loguniform"  #: ``exp`` of uniform on ``[ln lo, ln hi]`` (0 < lo)
    NORMAL = "normal"          #: normal ``(mean, sd)`` truncated at ±3 sd (redrawn outside)
    CHOICE = "choice"          #: one of the values, equally likely


#: How many parameters each kind takes (None: one or more).
_ARITY: dict[Kind, int | None] = {Kind.FIXED: 1, Kind.UNIFORM: 2, Kind.LOGUNIFORM: 2, Kind.NORMAL: 2,
                                  Kind.CHOICE: None}


@dataclass(frozen=True)
class Distribution:
    """One factor's distribution.

    Attributes
    ----------
    kind : Kind
    params : tuple of float
        ``(value,)``, ``(lo, hi)``, ``(mean, sd)`` or the choices, in the factor's unit.
    """

    kind: Kind
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        n = _ARITY[self.kind]
        if (n is not None and len(self.params) != n) or not self.params:
            raise ConfigError(f"a {self.kind} distribution takes {n or 'one or more'} value(s), "
                              f"got {list(self.params)}")
        if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                   for v in self.params):
            raise ConfigError(f"a {self.kind} distribution needs finite numbers, got {list(self.params)}")
        if self.kind in (Kind.UNIFORM, Kind.LOGUNIFORM) and not self.params[0] <= self.params[1]:
            raise ConfigError(f"{self.kind} [lo, hi] needs lo <= hi, got {list(self.params)}")
        if self.kind is Kind.LOGUNIFORM and not self.params[0] > 0.0:
            raise ConfigError(f"loguniform [lo, hi] needs lo > 0, got {list(self.params)}")
        if self.kind is Kind.NORMAL and not self.params[1] >= 0.0:
            raise ConfigError(f"normal (mean, sd) needs sd >= 0, got {list(self.params)}")

    @property
    def support(self) -> tuple[float, float]:
        """The smallest and largest value a draw can take."""
        p = self.params
        if self.kind is Kind.NORMAL:
            return (p[0] - NORMAL_TRUNCATION_SD * p[1], p[0] + NORMAL_TRUNCATION_SD * p[1])
        return (min(p), max(p))

    def draw(self, rng: np.random.Generator) -> float:
        """One value drawn with ``rng``."""
        p = self.params
        if self.kind is Kind.FIXED:
            return float(p[0])
        if self.kind is Kind.UNIFORM:
            return float(rng.uniform(p[0], p[1]))
        if self.kind is Kind.LOGUNIFORM:
            return float(math.exp(rng.uniform(math.log(p[0]), math.log(p[1]))))
        if self.kind is Kind.CHOICE:
            return float(p[int(rng.integers(len(p)))])
        while True:  # NORMAL, truncated: a draw outside is drawn again (probability 0.27 %)
            v = float(rng.normal(p[0], p[1]))
            if abs(v - p[0]) <= NORMAL_TRUNCATION_SD * p[1]:
                return v

    def text(self) -> str:
        """``uniform [0.8, 1.2]``, ``normal (1, 0.05)``, ``fixed 1``, ``choice {1, 2}``."""
        v = ", ".join(f"{x:g}" for x in self.params)
        return {Kind.FIXED: f"fixed {v}", Kind.NORMAL: f"normal ({v}), truncated at ±3 sd",
                Kind.CHOICE: f"choice {{{v}}}"}.get(self.kind, f"{self.kind} [{v}]")

    def as_data(self) -> dict[str, Any]:
        """The YAML/JSON form, ``{kind: [params]}``."""
        return {str(self.kind): list(self.params)}


#: What each drawn factor must be (checked on the distribution's whole support).
def _check_support(name: str, d: Distribution) -> None:
    lo, hi = d.support
    if name == "faulty_motor":
        if d.kind not in (Kind.FIXED, Kind.CHOICE) or not all(v in (1, 2, 3, 4) for v in d.params):
            raise ConfigError(f"faulty_motor: a fixed motor or a choice of motors 1..4, got {d.text()}")
    elif name == "motor_thrust":
        if not (lo > 0.0 and hi <= 1.0):
            raise ConfigError(f"motor_thrust: every draw must be in (0, 1], got {d.text()}")
    elif name in ("noise_scale", "turbulence_w20_mps", "air_drag_nspm"):
        if lo < 0.0:
            raise ConfigError(f"{name}: every draw must be >= 0, got {d.text()}")
    elif name not in ("wind_north_mps", "wind_east_mps") and not lo > 0.0:
        raise ConfigError(f"{name}: every draw must be > 0 (a factor on the nominal), got {d.text()}")


@dataclass(frozen=True)
class Distributions:
    """The distributions a campaign draws its vehicles from: factor name → :class:`Distribution`.

    Factors left out stay nominal (:data:`tools.robustness.NOMINAL_CASE`). Build with
    :meth:`of` (a mapping) or :func:`load_distributions` (a YAML file).
    """

    factors: tuple[tuple[str, Distribution], ...]

    def __post_init__(self) -> None:
        for name, d in self.factors:
            if name not in DRAWN_FACTORS:
                raise ConfigError(f"unknown factor {name!r}; a campaign draws {', '.join(DRAWN_FACTORS)}")
            _check_support(name, d)

    @classmethod
    def of(cls, factors: Mapping[str, Distribution]) -> Distributions:
        """From a mapping, kept in :data:`DRAWN_FACTORS` order."""
        unknown = sorted(set(factors) - set(DRAWN_FACTORS))
        if unknown:
            raise ConfigError(f"unknown factor(s) {', '.join(unknown)}; a campaign draws "
                              f"{', '.join(DRAWN_FACTORS)}")
        return cls(tuple((n, factors[n]) for n in DRAWN_FACTORS if n in factors))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> Distributions:
        """From YAML data ``{factor: number | {kind: [params]}}`` (a number is ``fixed``)."""
        out: dict[str, Distribution] = {}
        for name, spec in data.items():
            here = f"{where}: {name}"
            if isinstance(spec, int | float) and not isinstance(spec, bool):
                params: Any = [spec]
                kind_text = "fixed"
            elif isinstance(spec, Mapping) and len(spec) == 1:
                kind_text, params = next(iter(spec.items()))
                if isinstance(params, int | float) and not isinstance(params, bool):
                    params = [params]
            else:
                raise ConfigError(f"{here}: give a number or one of {{{', '.join(k.value for k in Kind)}}}: "
                                  f"[values], got {spec!r}")
            try:
                kind = Kind(kind_text)
            except ValueError:
                raise ConfigError(f"{here}: unknown distribution {kind_text!r}; "
                                  f"expected one of {', '.join(k.value for k in Kind)}") from None
            if not isinstance(params, list):
                raise ConfigError(f"{here}: {kind} takes a list of numbers, got {params!r}")
            try:
                out[str(name)] = Distribution(kind, tuple(params))
            except ConfigError as exc:
                raise ConfigError(f"{here}: {exc}") from None
        try:
            return cls.of(out)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    def get(self, name: str) -> Distribution | None:
        """The distribution of ``name``, or None (nominal)."""
        return dict(self.factors).get(name)

    def for_plant(self, plant: str) -> Distributions:
        """The distributions, checked against what ``plant`` has.

        Raises
        ------
        ConfigError
            On ``paper``, a nonlinear-only factor (instruments, wind, a motor fault,
            :data:`tools.robustness.NONLINEAR_ONLY`): the paper plants have none of them, and
            drawing it would silently fly the nominal value.
        """
        if plant != "paper":
            return self
        drop = {*NONLINEAR_ONLY, "faulty_motor"}
        found = [n for n, _ in self.factors if n in drop]
        if found:
            raise ConfigError(f"{', '.join(found)}: the paper plants have no instruments, air or motors "
                              "to draw (fly --plant nonlinear)")
        return self

    def as_data(self) -> dict[str, Any]:
        """The YAML/JSON form (what :meth:`from_mapping` reads)."""
        return {n: d.as_data() for n, d in self.factors}


#: The shipped distributions (factors on the nominal airframe): mass and each principal
#: inertia uniform ±20 %; the motor time constant log-uniform from half to double; the
#: rotors' thrust and drag factors normal with 5 % and 10 % standard deviation. The
#: instruments, the wind and motor faults stay nominal (exact state, still air, healthy
#: motors): a file can draw them (docs/campaigns.md says why they are not drawn here).
DEFAULT_DISTRIBUTIONS = Distributions.of({
    "mass_scale": Distribution(Kind.UNIFORM, (0.8, 1.2)),
    "ixx_scale": Distribution(Kind.UNIFORM, (0.8, 1.2)),
    "iyy_scale": Distribution(Kind.UNIFORM, (0.8, 1.2)),
    "izz_scale": Distribution(Kind.UNIFORM, (0.8, 1.2)),
    "motor_tau_scale": Distribution(Kind.LOGUNIFORM, (0.5, 2.0)),
    "thrust_scale": Distribution(Kind.NORMAL, (1.0, 0.05)),
    "drag_scale": Distribution(Kind.NORMAL, (1.0, 0.10)),
})


def load_distributions(path: str | Path) -> Distributions:
    """The distributions of a YAML file ``{factor: number | {kind: [params]}}`` (see :class:`Kind`).

    Raises ConfigError if it cannot be read or a factor or distribution is invalid.
    """
    from plant.config import load_yaml

    return Distributions.from_mapping(load_yaml(path), str(path))


def draw_cases(distributions: Distributions, n: int, seed: int, *, plant: str = "nonlinear") -> list[Case]:
    """``n`` vehicles drawn from ``distributions`` (deterministic; see the module docstring).

    Parameters
    ----------
    distributions : Distributions
        What to draw (factors left out stay nominal).
    n : int
        How many vehicles (>= 0); draw ``k`` is named ``draw k``.
    seed : int
        The campaign's seed (>= 0).
    plant : str
        The plant flown: ``paper`` refuses the nonlinear-only factors
        (:meth:`Distributions.for_plant`, ConfigError).

    Returns
    -------
    list of Case
        Each with its own ``seed`` for the instruments, turbulence and faults.
    """
    if not (isinstance(n, int) and n >= 0):
        raise ConfigError(f"the number of draws must be a whole number >= 0, got {n!r}")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise ConfigError(f"the seed must be a whole number >= 0, got {seed!r}")
    drawn = distributions.for_plant(plant)
    cases = []
    for k in range(n):
        values: dict[str, Any] = {}
        for i, name in enumerate(DRAWN_FACTORS):
            d = drawn.get(name)
            if d is None:
                continue
            v = d.draw(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k, i))))
            values[name] = int(v) if name == "faulty_motor" else v
        case_seed = int(np.random.SeedSequence(seed, spawn_key=(k,)).generate_state(1)[0])
        cases.append(Case(f"draw {k}", seed=case_seed, **values))
    return cases


def campaign_tasks(gains: GainSet, cases: Sequence[Case], laws: Sequence[Law], axes: Sequence[str], *,
                   dt: float, spec: StepSpec, airframe: Airframe) -> list[StepTask]:
    """Every case × law × axis as a :class:`~tools.robustness.StepTask`, in that order (case-major)."""
    plants = None
    if gains.plant == "paper":
        from plant.linear import paper_plants

        plants = paper_plants()
    return [StepTask(gains, law, axis, case, dt, spec, airframe, plants)
            for case in cases for law in laws for axis in axes]


@dataclass(frozen=True)
class PassRate:
    """How many of ``n`` flights met the spec, with the 95 % Wilson interval of the rate."""

    passed: int
    n: int

    @property
    def rate(self) -> float:
        """``passed / n`` (nan if n = 0)."""
        return self.passed / self.n if self.n else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        """The 95 % Wilson score interval of the rate (:func:`wilson_interval`)."""
        return wilson_interval(self.passed, self.n)

    def text(self) -> str:
        """``"93.1 % [91.4, 94.5] (931/1000)"``."""
        if not self.n:
            return "no flights"
        lo, hi = self.interval
        return f"{100 * self.rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] ({self.passed}/{self.n})"

    def as_data(self) -> dict[str, Any]:
        """JSON form: passed, n, rate, ci95 (fractions)."""
        lo, hi = self.interval
        return {"passed": self.passed, "n": self.n, "rate": _finite(self.rate),
                "ci95": [_finite(lo), _finite(hi)]}


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (fractions; ``z`` = 1.96: 95 %).

    ``(p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n)``; it stays inside [0, 1] and is
    sound for ``k`` = 0 or ``n`` (where the normal interval collapses). ``(nan, nan)`` if n = 0.

    >>> [round(v, 4) for v in wilson_interval(0, 10)]
    [0.0, 0.2775]
    """
    if not (0 <= k <= n):
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


@dataclass(frozen=True)
class LawSummary:
    """One law's results in a campaign."""

    law: Law
    overall: PassRate
    by_axis: dict[str, PassRate]
    diverged: int
    failed_checks: dict[str, int]
    #: metric → axis → the finite values of the graded flights (sorted).
    metrics: dict[str, dict[str, list[float]]] = field(repr=False)


def summarize(tasks: Sequence[StepTask], outcomes: Sequence[Outcome]) -> list[LawSummary]:
    """Per law (in the order first flown): pass rates overall and per axis, failed checks,
    diverged flights and the metric values per axis."""
    laws: dict[Law, list[tuple[StepTask, Outcome]]] = {}
    for t, o in zip(tasks, outcomes, strict=True):
        laws.setdefault(t.law, []).append((t, o))
    out = []
    for law, runs in laws.items():
        axes = list(dict.fromkeys(t.axis for t, _ in runs))
        by_axis = {a: PassRate(sum(o.passed for t, o in runs if t.axis == a),
                               sum(t.axis == a for t, _ in runs)) for a in axes}
        failed: dict[str, int] = {}
        for _, o in runs:
            for name in o.failed:
                failed[name] = failed.get(name, 0) + 1
        metrics = {key: {a: sorted(v for t, o in runs if t.axis == a and o.metrics is not None
                                   for v in [float(getattr(o.metrics, key))] if math.isfinite(v))
                         for a in axes} for key in METRIC_KEYS}
        out.append(LawSummary(law, PassRate(sum(o.passed for _, o in runs), len(runs)), by_axis,
                              sum(o.metrics is None for _, o in runs), failed, metrics))
    return out


def quantiles(values: Sequence[float]) -> list[float | None]:
    """The :data:`QUANTILES_PCT` quantiles of ``values`` (linear interpolation); None without values."""
    if not values:
        return [None] * len(QUANTILES_PCT)
    return [float(q) for q in np.percentile(np.asarray(values, dtype=float), QUANTILES_PCT)]


@dataclass(frozen=True)
class Campaign:
    """A campaign's settings, vehicles, flights and their outcomes (:func:`run_campaign`)."""

    gains: GainSet
    distributions: Distributions
    seed: int
    rate_hz: float
    cases: tuple[Case, ...]
    tasks: tuple[StepTask, ...]
    outcomes: tuple[Outcome, ...]

    @property
    def laws(self) -> list[Law]:
        """The laws flown, in order."""
        return list(dict.fromkeys(t.law for t in self.tasks))

    @property
    def axes(self) -> list[str]:
        """The axes flown, in order."""
        return list(dict.fromkeys(t.axis for t in self.tasks))


def run_campaign(gains: GainSet, *, n: int, seed: int, distributions: Distributions = DEFAULT_DISTRIBUTIONS,
                 laws: Sequence[Law] = tuple(Law), axes: Sequence[str] = AXES, rate_hz: float = 1000.0,
                 spec: StepSpec | None = None, airframe: Airframe | None = None,
                 settings: dispatch.DispatchSettings | None = None,
                 progress: Callable[[int, int], None] | None = None) -> Campaign:
    """Draw ``n`` vehicles (:func:`draw_cases`), fly and grade every law × axis on each.

    ``gains`` is flown on its plant; ``rate_hz`` is the loop rate (Hz); ``spec`` defaults
    to the paper's §4; ``airframe`` is the nominal one (default ``plant/data/airframe.yaml``).
    ``settings`` says where the flights run (default serially, in this process) and
    ``progress(done, total)`` follows them (:func:`tools.dispatch.run_tasks`).
    """
    from plant.airframe import load_airframe

    spec = spec or StepSpec.paper()
    cases = draw_cases(distributions, n, seed, plant=str(gains.plant))
    for case in cases:
        why = unflyable(case, str(gains.plant))
        if why:
            raise ConfigError(f"these distributions cannot be flown: {why}")
    tasks = campaign_tasks(gains, cases, laws, axes, dt=1.0 / rate_hz, spec=spec,
                           airframe=airframe or load_airframe())
    outcomes = run_flights(tasks, settings, progress=progress)
    return Campaign(gains, distributions.for_plant(str(gains.plant)), seed, rate_hz, tuple(cases),
                    tuple(tasks), tuple(outcomes))


_SHORT = {"overshoot < 10%": "overshoot", "precision ±1%": "precision", "upper envelope": "upper",
          "lower envelope": "lower"}
#: Metrics of the Markdown's distribution table: key, heading, format.
_SHOWN_METRICS: tuple[tuple[str, str, str], ...] = (("settling_s", "settling time, s", "{:.3f}"),
                                                    ("overshoot_pct", "overshoot, %", "{:.2f}"))


def format_markdown(c: Campaign) -> str:
    """The campaign's report: what was drawn, the pass rate per law (overall and per axis,
    95 % Wilson intervals) and the settling-time and overshoot distributions per law × axis."""
    summary = summarize(c.tasks, c.outcomes)
    n_flights = len(c.tasks)
    lines = [f"**Campaign**: gain set `{c.gains.name}` ({c.gains.plant} plant), {len(c.cases)} vehicles "
             f"drawn with seed {c.seed}, {n_flights} step flights at {c.rate_hz:g} Hz graded against the "
             f"§4 specification.", "",
             "Drawn factors (on the nominal airframe; the others nominal): "
             + ("; ".join(f"`{n}` {d.text()}" for n, d in c.distributions.factors) or "none") + ".", ""]
    head = "| law | all axes | " + " | ".join(c.axes) + " | diverged | failed checks |"
    lines += ["Pass rate, 95 % Wilson interval (passed/flights):", "", head,
              "|---|" + "---|" * (len(c.axes) + 3)]
    for s in summary:
        checks = ", ".join(f"{_SHORT.get(k, k)} {v}" for k, v in sorted(s.failed_checks.items())) or "none"
        lines.append(f"| {s.law.label} | {s.overall.text()} | "
                     + " | ".join(s.by_axis[a].text() if a in s.by_axis else "" for a in c.axes)
                     + f" | {s.diverged} | {checks} |")
    for key, heading, fmt in _SHOWN_METRICS:
        lines += ["", f"{heading.capitalize()}: median [5 %, 95 %] of the graded flights:", "",
                  "| law | " + " | ".join(c.axes) + " |", "|---|" + "---|" * len(c.axes)]
        for s in summary:
            cells = []
            for a in c.axes:
                q = quantiles(s.metrics[key].get(a, []))
                cells.append("" if q[2] is None else
                             f"{fmt.format(q[2])} [{fmt.format(q[0])}, {fmt.format(q[-1])}]")
            lines.append(f"| {s.law.label} | " + " | ".join(cells) + " |")
    if summary:
        best = max(summary, key=lambda s: s.overall.rate if s.overall.n else -1.0)
        lines += ["", f"Highest pass rate: **{best.law.label}**, {best.overall.text()}."]
    return "\n".join(lines) + "\n"


def to_json(c: Campaign, *, run: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The campaign as JSON data: ``campaign`` (settings), ``summary`` (per law), ``flights``
    (one record per flight: draw, law, axis, verdict, failed checks, metrics) and, if given,
    ``run`` (where and how long: the one part that differs between runs of one campaign)."""
    summary = summarize(c.tasks, c.outcomes)
    index = {case.name: k for k, case in enumerate(c.cases)}
    data: dict[str, Any] = {
        "campaign": {"gains": c.gains.name, "plant": str(c.gains.plant), "seed": c.seed,
                     "draws": len(c.cases), "flights": len(c.tasks), "rate_hz": c.rate_hz,
                     "laws": [law.label for law in c.laws], "axes": c.axes,
                     "distributions": c.distributions.as_data(),
                     "quantiles_pct": list(QUANTILES_PCT)},
        "summary": {s.law.label: {"pass": s.overall.as_data(),
                                  "by_axis": {a: r.as_data() for a, r in s.by_axis.items()},
                                  "diverged": s.diverged, "failed_checks": s.failed_checks,
                                  "metrics": {key: {a: quantiles(v) for a, v in per_axis.items()}
                                              for key, per_axis in s.metrics.items()}}
                    for s in summary},
        "cases": [{"name": case.name, **{k: v for k, v in case.factors().items()
                                         if k == "seed" or v != getattr(NOMINAL_CASE, k)}}
                  for case in c.cases],
        "flights": [{"draw": index[t.case.name], "law": t.law.label, "axis": t.axis, "passed": o.passed,
                     "failed": list(o.failed), "error": o.error,
                     "metrics": None if o.metrics is None else
                     {k: _finite(v) for k, v in o.metrics.as_dict().items()}}
                    for t, o in zip(c.tasks, c.outcomes, strict=True)],
    }
    if run is not None:
        data["run"] = dict(run)
    return data


def write_plot(c: Campaign, path: Path) -> None:
    """Box plots of the settling time and overshoot per law, one panel per axis (PNG)."""
    from tools.plots import BoxPanel, write_box_figure

    summary = summarize(c.tasks, c.outcomes)
    panels = [BoxPanel(f"{axis}: {heading}", {s.law.label: s.metrics[key].get(axis, []) for s in summary})
              for key, heading, _ in _SHOWN_METRICS for axis in c.axes]
    write_box_figure(panels, path, columns=len(c.axes),
                     title=f"Campaign of {len(c.cases)} vehicles, gain set {c.gains.name} (seed {c.seed})")


def _names(text: str, known: Iterable[str], what: str) -> list[str]:
    known = list(known)
    if text == "all":
        return known
    out = [v.strip() for v in text.split(",") if v.strip()]
    bad = [v for v in out if v not in known]
    if bad or not out:
        raise cli.UsageError(f"--{what}: unknown {', '.join(bad) or 'empty list'}; "
                             f"expected 'all' or a comma-separated list of {', '.join(known)}")
    return list(dict.fromkeys(out))


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point of ``fcu-mc``; returns the exit code."""
    p = cli.Parser(prog=cli.prog("fcu-mc"), description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--gains", default=None,
                   help="shipped gain set name (nonlinear, tuned, paper, robust, ...) or YAML file "
                        "(default: nonlinear on the nonlinear plant, tuned on the paper plants)")
    p.add_argument("--plant", choices=("nonlinear", "paper"), default="nonlinear",
                   help="the plant flown; the gain set must be for it (default nonlinear)")
    p.add_argument("--laws", default="all",
                   help="comma-separated laws (PD,PID,LQR,P-LQR,PD-LQR,PD2-LQR) or all (default)")
    p.add_argument("--axes", default="all", help="comma-separated axes (roll,pitch,yaw,z) or all")
    p.add_argument("-n", "--draws", type=int, default=100, metavar="N",
                   help="vehicles drawn (default 100); each flies every law x axis")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0): same seed, same campaign")
    p.add_argument("--distributions", type=Path, default=None, metavar="FILE",
                   help="YAML of the factors' distributions (default: the shipped ones, docs/campaigns.md)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="loop rate, Hz (default 1000)")
    p.add_argument("--spec", default="paper", help="step specification: paper (§4) or a YAML file")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the JSON report")
    p.add_argument("--markdown", type=Path, default=None, metavar="FILE",
                   help="also write the Markdown report (it is printed on stdout anyway)")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                   help="box plots of settling time and overshoot per law and axis (needs matplotlib)")
    dispatch.add_dispatch_options(p)
    p.add_argument("--version", action="version", version=f"%(prog)s {cli.version()}")
    cli.add_progress_options(p, "flights k of N, elapsed, ETA; the report still on stdout")
    return cli.run(cli.prog("fcu-mc"), lambda: _main(p.parse_args(argv)))


def _main(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and 10.0 <= args.rate <= 1e6):
        raise cli.UsageError(f"--rate must be between 10 and 1e6 Hz, got {args.rate!r}")
    if args.draws < 0:
        raise cli.UsageError(f"--draws must be >= 0, got {args.draws}")
    if args.seed < 0:
        raise cli.UsageError(f"--seed must be >= 0, got {args.seed}")
    laws = [next(law for law in Law if law.label == name)
            for name in _names(args.laws, (law.label for law in Law), "laws")]
    axes = _names(args.axes, AXES, "axes")
    settings = dispatch.settings_from_args(args)
    for path, option in ((args.json, "--json"), (args.markdown, "--markdown"), (args.plot, "--plot")):
        if path is not None:
            cli.check_output(path, option)
    if args.plot is not None:
        cli.require_module("matplotlib", "--plot", "plot")
    distributions = (DEFAULT_DISTRIBUTIONS if args.distributions is None
                     else load_distributions(args.distributions))

    from fcu.gains import load_gain_set  # SciPy: after the arguments are checked
    from tools.grading import load_spec

    spec = load_spec(args.spec)
    gains = load_gain_set(args.gains or ("nonlinear" if args.plant == "nonlinear" else "tuned"), args.plant)
    if str(gains.plant) != args.plant:
        raise cli.UsageError(f"--gains {args.gains}: a gain set for the {gains.plant} plant, "
                             f"not the {args.plant} one (give --plant {gains.plant})")
    report = cli.progress_reporter(args)
    started = time.monotonic()
    c = run_campaign(gains, n=args.draws, seed=args.seed, distributions=distributions, laws=laws, axes=axes,
                     rate_hz=args.rate, spec=spec, settings=settings,
                     progress=dispatch.progress_lines(report, "flight"))
    elapsed = time.monotonic() - started
    text = format_markdown(c)
    sys.stdout.write(text)
    if args.markdown is not None:
        args.markdown.write_text(text, encoding="utf-8")
    if args.json is not None:
        run = {"where": settings.describe(), "elapsed_s": round(elapsed, 3)}
        args.json.write_text(json.dumps(to_json(c, run=run), indent=1) + "\n", encoding="utf-8")
    if args.plot is not None:
        write_plot(c, args.plot)
    if report is not None:
        report(f"{len(c.tasks)} flights in {cli.clock(elapsed)} {settings.describe()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
