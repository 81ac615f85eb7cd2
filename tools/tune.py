"""``fcu-tune``: tune one law's gains by SQP under the paper's §4 step-response envelope.

The paper (§4) tuned every law by gradient-descent SQP (MATLAB Simulink Design
Optimization style) with the gains bounded to ±150 and the unit-step response kept
inside an envelope. This tool does the same with :func:`scipy.optimize.minimize`
(``method="SLSQP"``), on the firmware's own code path: each evaluation flies a step with
:func:`tools.flights.trial` (the firmware's control core and vehicle: the paper plant of
the axis, or the nonlinear quadcopter with the law on all four axes and the starting
set's gains on the others, as the firmware flies it). This module is the optimiser
alone: the flights live in :mod:`tools.flights`, the envelope in :mod:`tools.grading`.

Usage::

    fcu-tune --plant paper|nonlinear (--axis roll|pitch|yaw|z --law L | --all) [--from gains.yaml]
             [--out gains.yaml] [--seed N] [--starts K] [--spec paper|FILE] [--rate HZ]
             [--also-from GAINS,...] [--maxiter N] [--tune-q] [--prefilter|--no-prefilter]
             [--effort-weight RHO]
             [--stride N] [--margin M] [--robust [--models N] [--model-seed S] [--corners Q]]
             [--write-infeasible] [--workers N | --scheduler ADDRESS] [--quiet|--progress] [--version]

Results (each entry's report, the summary, what was written) go to stdout; progress (each
start, and "entry k of N (law axis): feasible; elapsed, ETA") to stderr on a terminal or with
``--progress``, never with ``--quiet``.

Decision variables (:func:`decision_variables`, read from the law's gain schema,
:attr:`fcu.laws.Law.gains`)
    The law's scalar gains (those marked :attr:`~fcu.laws.Tuning.LINEAR`: every gain of
    PID, PD and the hybrids' outer loops), each within the paper's gain bounds
    (``spec.tuning.gain_bounds`` of ``plant/data/paper_data.yaml``, ±150; a ``--spec FILE`` may
    give its own; on the nonlinear plant and with ``--robust`` an integral gain is >= 0).
    LQR: the diagonal of Q in log10 space, each ``log10 q`` in [-4, 10] (see
    :data:`LOG_Q_BOUNDS`), with R = 1 fixed (R only scales Q).
    With ``--tune-q`` the hybrids P-LQR, PD-LQR and PD2-LQR tune their own log10 Q
    diagonal as well as the outer gains (R = 1); without it Q and R stay those of the
    starting entry. The derivative filter bandwidth, PID's output limit and the prefilter
    stay those of the starting gain set (``--prefilter`` / ``--no-prefilter`` override the
    set's prefilter flag, so ``--from paper --prefilter`` starts from the printed gains
    with the unit-DC prefilter on, the firmware's default). The optimiser works on scaled variables
    ``z = x / s`` with ``s = max(|x0|, 0.01)`` (the reference start's magnitudes) so
    that SLSQP's identity initial Hessian suits gains of very different sizes.

Constraints (:func:`constraints`), ``g(x) >= 0`` on the normalised step
``y / r`` sampled at the loop period (every ``--stride``-th sample; default 1, every
sample of the 1 kHz run): the margins of :func:`tools.grading.spec_margins`, the same
envelope :func:`tools.grading.check_spec` grades, tightened by the margin:
    * upper envelope: ``bound_up - margin - y_k >= 0`` at every sample;
    * lower envelope: ``y_k - y_min - margin >= 0`` at the samples strictly inside each
      segment's open interval ``t0 < t < t1`` (no margin on segments with ``y_min <= 0``:
      the first samples of a relative-degree-3 plant are ~0 and must stay allowed);
    * precision: ``precision - margin - |1 - y_T| >= 0`` at the last sample, as two
      smooth constraints ``± (1 - y_T)``;
    * overshoot: ``overshoot_max - margin_pct - overshoot(y) >= 0`` (one constraint).
    The margin (``--margin``, default 1e-4 of the step) keeps SLSQP's tolerance from
    landing a hair outside; the verdict is always the exact :func:`tools.grading.check_spec`
    on every sample of the full-rate run.

Objective (:func:`objective`)
    ``J = ISE / ISE_ref + rho * E / E_ref`` with ``ISE = ∫ (1 - y/r)² dt`` and the
    control effort above trim ``E = ∫ (u - u_T)² dt`` (``u_T`` the final input), both
    divided by their values for a fixed *reference design* of the axis
    (:func:`reference_terms`): the PD entry of the shipped ``paper`` set (Table 3, which
    meets the envelope on every paper axis; flown with the starting set's prefilter flag)
    on the paper plants, and the pole-placement
    PD of :func:`tools.flights.hold_gains` on the nonlinear plant (the other axes holding
    with theirs). The reference
    depends on neither the law nor the start, so J is dimensionless, the same function
    for all six laws of an axis (a fair comparison: every law minimises the same cost),
    and the effort term keeps its intended weight whatever the start. (Normalising by
    the start's own effort instead would make J ≈ 7e4 from the paper's near-zero-effort
    LQR gains: the effort term would swamp the ISE.) ``rho`` is
    ``--effort-weight`` (default 0.01).

Gradients
    Forward differences on the whole vector ``(J, g)`` from one batch of ``n + 1``
    simulations (shared by the objective and the constraints, cached by ``x``), with the
    step ``h_i = 1e-6 · max(|z_i|, 1)`` in scaled units: the simulation is a smooth,
    deterministic function of the gains with relative rounding noise near 1e-13, so the
    truncation error (∝ h) and the rounding error (∝ 1e-13 / h) balance near h ≈ 1e-6.

Feasibility phase
    A start that violates a (tightened) constraint first runs SLSQP on
    ``min s  s.t.  g(x) + s >= 0, s >= 0`` (same gradients), stopping at the first
    feasible iterate; the main SLSQP on J continues from there (or from the least
    infeasible point seen).

Multi-start
    Start 0 is the entry of ``--from`` (default: the shipped gain set of the plant,
    ``paper`` or ``nonlinear``); starts 1…K−1 multiply each variable by
    ``exp(0.5 N(0, 1))`` (log10 Q variables: add ``0.5 N(0, 1)``) from a
    :class:`numpy.random.Generator` seeded by ``--seed``, clipped to the bounds, so a
    run is deterministic for a given seed. ``--also-from A,B`` adds the same entry of the
    sets A, B as starts after start 0 (a start the random ones would not reach: the
    ``tuned`` gains for a robust run from the printed ones). The best *feasible* result
    (lowest J among those passing every check) is kept.

Tasks (:func:`tune_all`, :mod:`tools.dispatch`)
    Every start of every entry is one task (:class:`StartTask`, :func:`run_start`): its
    random start is drawn before any task runs and it depends on nothing else, so the
    results are the same, bit for bit, serially (``--workers 0``) and on local worker
    processes (the default: one per core) or a cluster (``--scheduler tcp://HOST:8786``).
    Serially each start's batches are reported as they run; with workers a progress line
    ("start k of N … elapsed, ETA") as each start completes, then each start's summary.

Robust tuning (``--robust``)
    The candidate flies the nominal plant and ``--models`` N perturbed ones together
    (:attr:`Problem.models`): the vehicles :func:`tools.campaign.draw_cases` draws from the
    campaign's default distributions (those ``fcu-mc`` flies) with ``--model-seed``, each
    flown by :func:`tools.robustness.fly` with every law designed on the nominal plant.
    *Every* plant must meet the tightened envelope (the constraints of all N + 1 are
    stacked), and the objective is the *mean* of their J. The mean, not the worst case:
    the worst-case requirement is already in the constraints, and ``max_i J_i`` is not
    differentiable where the worst plant changes, which breaks the forward-difference
    gradients and the quadratic model SLSQP relies on; the mean is smooth and estimates
    the expected cost over the distribution a campaign draws from. Grade the result on a
    campaign of another seed (held out). ``--corners Q`` adds the four corners of the
    distributions' ``[Q, 1 − Q]`` quantile box (:func:`corner_cases`: the input gain low or
    high, the motor lag short or long), which few random draws reach; ``--models 0
    --corners Q`` tunes against the corners alone.

``--all`` (instead of ``--axis``/``--law``) tunes the 24 law × axis entries and writes
``--out`` (gain set named ``tuned``; with ``--robust`` ``robust``) only if every one is
feasible (``--write-infeasible``: also otherwise, naming the infeasible entries in the
file's header; the exit code stays 1). A one-entry run ``--from FILE`` of a set this tool wrote
keeps FILE's header, its ``# Regenerate:`` commands first, and adds its own after them
(:func:`rerun_header`; the entry leaves or joins the header's infeasible list): a set can be an
``--all`` run followed by one-entry reruns of the file (``--from F --out F``), and running the
header's commands in order gives it again.

Exit codes: 0 tuned and feasible; 1 infeasible (the worst violation is printed: which
constraint, when, by how much); 2 bad usage or input (one line on stderr).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from numpy.typing import NDArray

from fcu.laws import Gain, GainKind, GainValue, Law, Tuning
from plant.airframe import load_airframe
from plant.axes import AXES
from plant.config import load_package_yaml, load_yaml
from plant.errors import ConfigError, EmulatorError
from tools import cli
from tools.grading import (
    SpecCheck,
    SpecMargins,
    StepMetrics,
    StepSpec,
    check_spec,
    load_spec,
    passed,
    spec_margins,
    step_metrics,
)

if TYPE_CHECKING:  # SciPy (the optimiser, the LQR design, the flights): imported where used, after parsing
    import scipy.optimize

    from fcu.gains import AxisGains, GainSet
    from fcu.simulate import StepRun
    from plant.airframe import Airframe
    from plant.linear import AxisPlant
    from tools.dispatch import DispatchSettings
    from tools.robustness import Case

__all__ = [
    "Evaluation",
    "Problem",
    "TuneResult",
    "Violation",
    "constraint_labels",
    "constraints",
    "decision_variables",
    "gain_bounds",
    "main",
    "tune",
    "worst_violation",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

#: Bounds on log10 of each LQR Q entry (R = 1). The upper end must reach ~1e7: with a
#: diagonal Q on the plant's controllable-canonical states the closed-loop polynomial
#: obeys Δc(s)Δc(-s) = Δ(s)Δ(-s) + Σ ±q_i s^(2(n-i)), so on yaw (Δ = s² + 413 s) a
#: dominant pole at 4.6 rad/s -- the slowest that reaches 0.9 by 0.5 s -- needs
#: q_2 = (413 · 4.6)² ≈ 3.6e6, and on roll poles (-100, -10, -10) need q_3 ≈ 9e7.
#: Q that makes the 1 kHz loop diverge is rejected by the simulated envelope itself.
LOG_Q_BOUNDS: tuple[float, float] = (-4.0, 10.0)
#: Floor of the variable scale s (gain units), so a zero start gain still moves.
SCALE_FLOOR = 1e-2
#: Forward-difference step in scaled units, relative to max(|z|, 1).
FD_STEP = 1e-6
#: Spread of the random starts: gains times exp(SPREAD N(0,1)); log10 Q plus SPREAD N(0,1).
SPREAD = 0.5
#: Constraint values are clipped to ±CLIP (fractions of the step) so a diverging trial
#: does not swamp SLSQP's least-squares subproblem with 1e300s.
CLIP = 1e3
DEFAULT_EFFORT_WEIGHT = 0.01
DEFAULT_MARGIN = 1e-4
#: ``--robust``: perturbed plants tuned against by default, and the seed of their draw (not
#: ``fcu-mc``'s default seed 0, so that its default campaign is held out).
DEFAULT_MODELS = 8
DEFAULT_MODEL_SEED = 100

#: Prefix of a variable tuned as its log10 (an LQR weight): ``log10_q0`` … for Q.
LOG_PREFIX = "log10_"


def gain_bounds(spec_source: str | Path = "paper") -> tuple[float, float]:
    """The gain bounds: ``spec.tuning.gain_bounds`` of a spec YAML, else the paper's (±150).

    Parameters
    ----------
    spec_source : str or Path
        ``"paper"`` or a spec YAML (see :func:`tools.grading.load_spec`); a file without
        ``tuning.gain_bounds`` falls back to the paper's.
    """
    paper = load_package_yaml("plant", "paper_data.yaml")["spec"]["tuning"]["gain_bounds"]
    data: Any = {}
    if not (isinstance(spec_source, str) and spec_source == "paper"):
        data = load_yaml(spec_source)
        data = data.get("spec", data)
    raw = data.get("tuning", {}).get("gain_bounds", paper) if isinstance(data, Mapping) else paper
    try:
        lo, hi = (float(v) for v in raw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{spec_source}: tuning.gain_bounds must be [lo, hi], got {raw!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError(f"{spec_source}: tuning.gain_bounds must be finite with lo < hi, got {raw!r}")
    return lo, hi


def decision_variables(law: Law, entry: AxisGains, *, tune_q: bool = False) -> list[str]:
    """Names of the tuned variables, in vector order, from the law's gain schema.

    First the gains marked :attr:`~fcu.laws.Tuning.LINEAR` (by :attr:`~fcu.laws.Gain.name`),
    then one ``log10_q0`` … per entry of a Q diagonal marked ``LOG`` (the LQR law's) or,
    with ``tune_q``, ``LOG_ON_REQUEST`` (the hybrids' inner LQR).
    """
    names = [g.name for g in law.gains if g.tuning is Tuning.LINEAR]
    for g in law.gains:
        if g.tuning is Tuning.LOG or (tune_q and g.tuning is Tuning.LOG_ON_REQUEST):
            q = entry[g.key]
            if not isinstance(q, tuple):
                raise ConfigError(f"{law.label}: the starting entry has no {g.key} to tune")
            names += [f"{LOG_PREFIX}{g.name}{i}" for i in range(len(q))]
    return names


def _variable(law: Law, name: str) -> tuple[Gain, int | None]:
    """The schema gain a decision variable sets, and the index of a log10 variable."""
    for gain in law.gains:
        stem = f"{LOG_PREFIX}{gain.name}"
        if name == gain.name:
            return gain, None
        if name.startswith(stem) and name[len(stem):].isdigit():
            return gain, int(name[len(stem):])
    raise ConfigError(f"{law.label} has no tuned variable {name!r}")


def _to_vector(entry: AxisGains, names: Sequence[str]) -> FloatArray:
    out = []
    for name in names:
        gain, i = _variable(entry.law, name)
        value = entry[gain.key]
        if i is None:
            assert isinstance(value, float)
            out.append(value)
        else:
            assert isinstance(value, tuple)
            out.append(math.log10(max(value[i], 10.0 ** LOG_Q_BOUNDS[0])))
    return np.asarray(out, dtype=np.float64)


def _to_entry(entry: AxisGains, names: Sequence[str], x: FloatArray) -> AxisGains:
    """``entry`` with the tuned variables replaced (plain floats, for YAML)."""
    values: dict[str, GainValue] = {}
    logs: dict[str, list[float]] = {}
    for name, v in zip(names, x, strict=True):
        gain, i = _variable(entry.law, name)
        if i is None:
            values[gain.key] = float(v)
        else:
            if gain.key not in logs:
                start = entry[gain.key]
                assert isinstance(start, tuple)
                logs[gain.key] = list(start)
            logs[gain.key][i] = float(10.0 ** float(v))
    values.update({key: tuple(q) for key, q in logs.items()})
    if logs:  # R only scales Q: fixed at 1 while Q is tuned
        values.update({g.key: 1.0 for g in entry.law.gains if g.kind is GainKind.R})
    return entry.replace(**values)


@dataclass(frozen=True)
class Problem:
    """One law × axis tuning problem: how to fly a trial and what it must satisfy.

    Attributes
    ----------
    law : Law
        The law tuned.
    axis : str
        ``roll``, ``pitch``, ``yaw`` or ``z``.
    start : AxisGains
        The starting entry; untuned fields (filter, output limit, prefilter) come from it.
    names : tuple of str
        The decision variables (:func:`decision_variables`).
    lower, upper : ndarray
        Bounds of the (unscaled) variables.
    fly : callable
        ``fly(entry) -> StepRun``: one closed-loop step, sampled at the loop period.
    spec : StepSpec
        The envelope, as fractions of the step.
    dt_s : float
        The loop period ``fly`` samples at, s.
    stride : int
        Constraints on every ``stride``-th sample (the verdict uses every sample).
    margin : float
        Constraint tightening, fraction of the step.
    effort_weight : float
        rho of the objective.
    ise_ref : float
        ISE of the reference design, s (:func:`reference_terms`); divides the ISE.
    effort_ref : float
        Effort of the reference design, u²·s; divides the effort.
    models : tuple of callable
        Robust tuning: ``fly(entry) -> StepRun`` on each perturbed plant, flown with ``fly``
        (the nominal one); every one must meet the envelope and J is the mean over all
        (module docstring, "Robust tuning"). Empty: the nominal plant alone.
    model_names : tuple of str
        A label per entry of ``models`` (reports, violations).
    """

    law: Law
    axis: str
    start: AxisGains
    names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    fly: Callable[[AxisGains], StepRun]
    spec: StepSpec
    dt_s: float
    stride: int = 1
    margin: float = DEFAULT_MARGIN
    effort_weight: float = DEFAULT_EFFORT_WEIGHT
    ise_ref: float = 1.0
    effort_ref: float = 1.0
    models: tuple[Callable[[AxisGains], StepRun], ...] = ()
    model_names: tuple[str, ...] = ()

    def flights(self) -> list[tuple[str, Callable[[AxisGains], StepRun]]]:
        """``(label, fly)`` of every plant a candidate flies: the nominal one first, then ``models``."""
        return [("nominal", self.fly), *zip(self.model_names, self.models, strict=True)]


@dataclass(frozen=True)
class Violation:
    """The worst violated check of a response (negative margin = violated).

    Attributes
    ----------
    constraint : str
        ``upper envelope``, ``lower envelope [t0, t1]``, ``precision`` or ``overshoot``.
    t_s : float
        Time of the worst sample, s from the step.
    amount : float
        By how much it is violated, fraction of the step (overshoot: %).
    """

    constraint: str
    t_s: float
    amount: float

    def describe(self) -> str:
        """One line for the report."""
        unit = "% (overshoot)" if self.constraint == "overshoot" else " of the step"
        return f"{self.constraint} violated by {self.amount:.4g}{unit} at t = {self.t_s:.4g} s"


def _margins(t_s: FloatArray, y: FloatArray, spec: StepSpec, margin: float) -> SpecMargins:
    """:func:`tools.grading.spec_margins` of a normalised step (0 → 1 from ``t_s[0]``)."""
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging trial: clipped below
        return spec_margins(t_s, y, step_metrics(t_s, y), spec, margin=margin)


def _selection(margins: SpecMargins, spec: StepSpec, stride: int) -> list[NDArray[np.intp]]:
    """Sample indices of the envelope parts of ``g``: the upper envelope, then each lower segment."""
    n = margins.tau_s.size
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    segment = margins.segment[idx]
    return [idx, *(idx[segment == i] for i in range(len(spec.lower_envelope)))]


def constraints(t_s: FloatArray, y: FloatArray, spec: StepSpec, *, margin: float = 0.0,
                stride: int = 1) -> FloatArray:
    """The constraint vector ``g >= 0`` of a normalised step ``y`` (1 = the step) at times ``t_s``.

    The entries are the margins of :func:`tools.grading.spec_margins` (the envelope
    :func:`tools.grading.check_spec` grades), clipped to ±:data:`CLIP`.

    Parameters
    ----------
    t_s : ndarray
        Sample times, s from the step.
    y : ndarray
        The response as a fraction of the step (finite).
    spec : StepSpec
        The envelope.
    margin : float
        Tightening, fraction of the step (overshoot: ``100 margin`` %); not applied to
        lower segments with ``y_min <= 0``.
    stride : int
        Use every ``stride``-th sample for the envelopes (the last sample always).

    Returns
    -------
    ndarray
        Upper-envelope samples, then each lower segment's samples, then the two
        precision constraints and the overshoot constraint (labelled by
        :func:`constraint_labels`).

    Raises
    ------
    SimulationError
        If ``y`` ends exactly at 0 (no step to measure) or is not finite.
    """
    m = _margins(t_s, y, spec, margin)
    upper, *lower = _selection(m, spec, stride)
    g = np.concatenate([m.upper[upper], *(m.lower[idx] for idx in lower), m.precision, [m.overshoot]])
    return np.clip(np.nan_to_num(g, nan=-CLIP, posinf=CLIP, neginf=-CLIP), -CLIP, CLIP)


def constraint_labels(t_s: FloatArray, y: FloatArray, spec: StepSpec, *,
                      stride: int = 1) -> list[tuple[str, float]]:
    """The constraint and sample time (s from the step) of each entry of :func:`constraints`."""
    upper, *lower = _selection(_margins(t_s, y, spec, 0.0), spec, stride)
    labels = [("upper envelope", float(t)) for t in t_s[upper]]
    for seg, idx in zip(spec.lower_envelope, lower, strict=True):
        name = f"lower envelope [{seg.t0_s:g}, {seg.t1_s:g}]"
        labels += [(name, float(t)) for t in t_s[idx]]
    labels += [("precision", float(t_s[-1]))] * 2
    labels.append(("overshoot", float(t_s[int(np.argmax(y))])))
    return labels


def worst_violation(t_s: FloatArray, y: FloatArray, spec: StepSpec) -> Violation | None:
    """The most violated constraint on every sample (no margin), or None if all hold."""
    g = constraints(t_s, y, spec)
    k = int(np.argmin(g))
    if g[k] >= 0.0:
        return None
    name, t = constraint_labels(t_s, y, spec)[k]
    return Violation(name, t, float(-g[k]))


def objective(run: StepRun, ise_ref: float = 1.0, effort_ref: float = 1.0, rho: float = 0.0) -> float:
    """``ISE / ise_ref + rho · E / effort_ref`` (dimensionless; see the module docstring).

    ``ISE`` (s) and ``E`` (u²·s) are those of ``run`` (:func:`raw_terms`); ``ise_ref``
    and ``effort_ref`` are the reference design's (:func:`reference_terms`). Returns inf
    if the value is not finite.
    """
    ise, effort = raw_terms(run)
    value = ise / ise_ref + rho * effort / effort_ref
    return value if math.isfinite(value) else math.inf


def reference_terms(fly: Callable[[AxisGains], StepRun], reference: AxisGains) -> tuple[float, float]:
    """``(ISE_ref, E_ref)`` of the reference design: ``fly(reference)``'s :func:`raw_terms`.

    Parameters
    ----------
    fly : callable
        ``fly(entry) -> StepRun`` of the *reference* law (PD) on the axis.
    reference : AxisGains
        The reference PD entry.

    Raises
    ------
    ConfigError
        If the reference run fails or gives a non-finite or zero term: J would be
        meaningless, so no tuning starts.
    """
    try:
        ise, effort = raw_terms(fly(reference))
    except (EmulatorError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"the reference design of the objective cannot be flown: {exc}") from exc
    if not (math.isfinite(ise) and ise > 0.0 and math.isfinite(effort) and effort > 0.0):
        raise ConfigError(f"the reference design of the objective gives ISE={ise!r}, E={effort!r}")
    return ise, effort


def raw_terms(run: StepRun) -> tuple[float, float]:
    """``(ISE, E)`` of a step: ∫ (1 − y/r)² dt in s and ∫ (u − u_T)² dt in u²·s; inf on overflow.

    ``u_T`` is the last sample of ``run.u`` (the trim input that holds the step).
    """
    y = run.y / run.reference
    dt = float(run.t_s[1] - run.t_s[0])
    with np.errstate(over="ignore", invalid="ignore"):
        ise = float(np.sum((1.0 - y) ** 2)) * dt
        effort = float(np.sum((run.u - run.u[-1]) ** 2)) * dt
    return (ise if math.isfinite(ise) else math.inf), (effort if math.isfinite(effort) else math.inf)


@dataclass(frozen=True)
class Evaluation:
    """A graded trial: its gains, response, objective, metrics and spec checks.

    ``run``, ``metrics`` and ``checks`` are the nominal plant's; with perturbed models
    (:attr:`Problem.models`) ``models_passed`` says which of them meet the envelope,
    ``violation`` is the worst over all plants and ``feasible`` needs every one.
    """

    x: FloatArray
    entry: AxisGains
    run: StepRun | None
    j: float
    metrics: StepMetrics | None
    checks: list[SpecCheck] = field(default_factory=list)
    violation: Violation | None = None
    feasible: bool = False
    models_passed: tuple[bool, ...] = ()


@dataclass(frozen=True)
class TuneResult:
    """The outcome of :func:`tune`.

    Attributes
    ----------
    best : Evaluation
        The best feasible start, or when none is feasible the least infeasible one.
    feasible : bool
        Whether ``best`` passes every check of the spec.
    starts : list of Evaluation
        Every start's final point, in start order.
    evaluations : int
        Closed-loop simulations run (all starts, including finite differences).
    wall_s : float
        Wall time, s.
    """

    best: Evaluation
    feasible: bool
    starts: list[Evaluation]
    evaluations: int
    wall_s: float


class _Oracle:
    """Caches one simulation per x and one forward-difference batch per x."""

    def __init__(self, problem: Problem, scale: FloatArray, report: Callable[[str], None],
                 start: int) -> None:
        self.p = problem
        self.scale = scale
        self.report = report
        self.start = start
        self.evaluations = 0
        self.batches = 0
        self._values: dict[bytes, tuple[float, FloatArray]] = {}
        self._jac: dict[bytes, tuple[FloatArray, FloatArray]] = {}

    def values(self, z: FloatArray) -> tuple[float, FloatArray]:
        key = np.asarray(z, dtype=np.float64).tobytes()
        if key not in self._values:
            if len(self._values) > 256:
                self._values.clear()
            self._values[key] = self._simulate(np.asarray(z, dtype=np.float64))
        return self._values[key]

    def _simulate(self, z: FloatArray) -> tuple[float, FloatArray]:
        x = np.clip(z * self.scale, self.p.lower, self.p.upper)
        entry = _to_entry(self.p.start, self.p.names, x)
        js, gs = [], []
        try:
            for _, fly in self.p.flights():
                self.evaluations += 1
                run = fly(entry)
                # A run that diverged to non-finite values or never left 0 has no margins.
                gs.append(constraints(run.t_s, run.y / run.reference, self.p.spec, margin=self.p.margin,
                                      stride=self.p.stride))
                js.append(objective(run, self.p.ise_ref, self.p.effort_ref, self.p.effort_weight))
        except (EmulatorError, ArithmeticError, ValueError, np.linalg.LinAlgError):
            return 1e6, np.full(self._n_constraints() * (1 + len(self.p.models)), -CLIP)
        j = float(np.mean(js))  # robust tuning: the mean over the plants (module docstring)
        return (j if math.isfinite(j) else 1e6), np.concatenate(gs)

    def _n_constraints(self) -> int:
        n = round(self.p.spec.horizon_s / self.p.dt_s) + 1
        t = np.arange(n, dtype=np.float64) * self.p.dt_s
        return constraints(t, np.ones(n), self.p.spec, stride=self.p.stride).size

    def jacobians(self, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        z = np.asarray(z, dtype=np.float64)
        key = z.tobytes()
        if key not in self._jac:
            j0, g0 = self.values(z)
            dj = np.empty(z.size)
            dg = np.empty((g0.size, z.size))
            for i in range(z.size):
                h = FD_STEP * max(abs(float(z[i])), 1.0)
                zi = z.copy()
                zi[i] += h
                ji, gi = self.values(zi)
                dj[i] = (ji - j0) / h
                dg[:, i] = (gi - g0) / h
            self._jac[key] = (dj, dg)
            self.batches += 1
            x = z * self.scale
            gains = ", ".join(f"{n}={v:.5g}" for n, v in zip(self.p.names, x, strict=True))
            self.report(f"  start {self.start} batch {self.batches}: J={j0:.6g} "
                        f"min g={float(g0.min()):+.3e} [{gains}] ({self.evaluations} evals)")
        return self._jac[key]


def _grade(problem: Problem, x: FloatArray, j: float) -> Evaluation:
    """Fly ``x`` on every plant of ``problem`` and grade it exactly on every sample (no margin)."""
    entry = _to_entry(problem.start, problem.names, x)
    graded = []
    for name, fly in problem.flights():
        try:
            run = fly(entry)
            metrics = step_metrics(run.t_s, run.y, reference=run.reference)
            checks = check_spec(run.t_s, run.y, metrics, problem.spec)
        except (EmulatorError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            failed = f"simulation failed{'' if name == 'nominal' else f' ({name})'}: {exc}"
            return Evaluation(x, entry, None, math.inf, None, [], Violation(failed, math.nan, math.inf))
        y = run.y / run.reference
        graded.append((name, run, metrics, checks, float(np.min(constraints(run.t_s, y, problem.spec)))))
    _, run, metrics, checks, _ = graded[0]
    name, worst_run, *_ = min(graded, key=lambda g: g[4])
    violation = worst_violation(worst_run.t_s, worst_run.y / worst_run.reference, problem.spec)
    if violation is not None and name != "nominal":
        violation = replace(violation, constraint=f"{name}: {violation.constraint}")
    models = tuple(passed(g[3]) for g in graded[1:])
    return Evaluation(x, entry, run, j, metrics, checks, violation, passed(checks) and all(models), models)


def _starts(problem: Problem, k: int, rng: np.random.Generator) -> list[FloatArray]:
    x0 = np.clip(_to_vector(problem.start, problem.names), problem.lower, problem.upper)
    out = [x0]
    is_q = np.array([n.startswith(LOG_PREFIX) for n in problem.names], dtype=bool)
    for _ in range(k - 1):
        noise = rng.standard_normal(x0.size)
        x = np.where(is_q, x0 + SPREAD * noise, x0 * np.exp(SPREAD * noise))
        out.append(np.clip(x, problem.lower, problem.upper))
    return out


def _phase_one(oracle: _Oracle, z0: FloatArray, bounds: scipy.optimize.Bounds,
               maxiter: int) -> FloatArray:
    """SLSQP feasibility phase from an infeasible start: minimise a slack s with g(z) + s >= 0.

    Stops at the first iterate with every (tightened) constraint met; returns the best z
    seen (largest min g) otherwise, from which the main SLSQP continues.
    """
    n = z0.size
    s0 = max(0.0, -float(oracle.values(z0)[1].min()))
    best_z, best_g = [z0], [-s0]

    def cons(w: FloatArray) -> FloatArray:
        g = oracle.values(w[:n])[1]
        return g + w[n]

    def cons_jac(w: FloatArray) -> FloatArray:
        dg = oracle.jacobians(w[:n])[1]
        return np.hstack([dg, np.ones((dg.shape[0], 1))])

    def stop(w: FloatArray) -> None:
        worst = float(oracle.values(w[:n])[1].min())
        if worst > best_g[0]:
            best_z[0], best_g[0] = np.array(w[:n], dtype=np.float64), worst
        if worst >= 0.0:
            raise StopIteration

    import scipy.optimize  # SciPy: not loaded by --help (see the module's imports)

    oracle.report(f"  start {oracle.start}: infeasible start (min g = {-s0:+.3e}), feasibility phase")
    lo = np.append(bounds.lb, 0.0)
    hi = np.append(bounds.ub, CLIP)
    scipy.optimize.minimize(lambda w: float(w[n]), np.append(z0, s0),
                            jac=lambda w: np.append(np.zeros(n), 1.0), method="SLSQP",
                            bounds=scipy.optimize.Bounds(lo, hi),
                            constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                            callback=stop, options={"maxiter": maxiter, "ftol": 1e-9})
    oracle.report(f"  start {oracle.start}: feasibility phase ends at min g = {best_g[0]:+.3e}")
    return best_z[0]


@dataclass(frozen=True)
class StartTask:
    """One start of :func:`tune`'s multi-start: a self-contained task (picklable, for a worker).

    Attributes
    ----------
    problem : Problem
        What to tune.
    index, starts : int
        This start's number (1-based) and the number of starts K of the entry.
    x_start : ndarray
        The start's (unscaled) variables, drawn by :func:`start_tasks`.
    scale : ndarray
        The variable scale s (module docstring), the same for every start of an entry.
    maxiter : int
        SLSQP iterations.
    """

    problem: Problem
    index: int
    starts: int
    x_start: FloatArray
    scale: FloatArray
    maxiter: int


@dataclass(frozen=True)
class StartOutcome:
    """What one :class:`StartTask` gives back: its graded final point and its cost.

    ``evaluations`` counts the closed-loop simulations, ``wall_s`` the task's wall time (s)
    and ``summary`` is its one-line report.
    """

    final: Evaluation
    evaluations: int
    wall_s: float
    summary: str


def start_tasks(problem: Problem, *, starts: int = 1, seed: int = 0, maxiter: int = 30,
                also: Sequence[GainSet] = ()) -> list[StartTask]:
    """The starts of ``problem`` as tasks: start 1 the starting entry, then the same law × axis
    entry of each set of ``also`` (clipped to the bounds), then K − 1 seeded draws around start 1.

    All draws come from one :class:`numpy.random.Generator` seeded by ``seed`` here, before
    any task runs, so a start is the same whichever worker runs it and in whatever order.
    """
    if starts < 1 or maxiter < 1:
        raise ConfigError(f"need starts >= 1 and maxiter >= 1, got {starts}, {maxiter}")
    first, *drawn = _starts(problem, starts, np.random.default_rng(seed))
    others = [np.clip(_to_vector(g.gains(problem.law, problem.axis), problem.names), problem.lower,
                      problem.upper) for g in also]
    xs = [first, *others, *drawn]
    scale = np.maximum(np.abs(first), SCALE_FLOOR)
    scale[np.array([n.startswith(LOG_PREFIX) for n in problem.names], dtype=bool)] = 1.0
    return [StartTask(problem, i + 1, len(xs), x, scale, maxiter) for i, x in enumerate(xs)]


def run_start(task: StartTask, report: Callable[[str], None] | None = None) -> StartOutcome:
    """Run one start (the feasibility phase if needed, then SLSQP on J) and grade its end point.

    A module-level function of its task alone (:func:`tools.dispatch.run_tasks` sends it to
    workers); ``report`` receives the per-batch progress lines when run in this process.
    """
    import scipy.optimize  # SciPy: not loaded by --help (see the module's imports)

    t0 = time.perf_counter()
    problem, i, maxiter = task.problem, task.index, task.maxiter
    say = report or (lambda line: None)
    bounds = scipy.optimize.Bounds(problem.lower / task.scale, problem.upper / task.scale)
    oracle = _Oracle(problem, task.scale, say, i)
    gains = ", ".join(f"{n}={v:.5g}" for n, v in zip(problem.names, task.x_start, strict=True))
    say(f"start {i}/{task.starts}: {problem.law.label} {problem.axis} from [{gains}]")
    z_start = task.x_start / task.scale
    if float(oracle.values(z_start)[1].min()) < 0.0:
        z_start = _phase_one(oracle, z_start, bounds, maxiter)
    constraint = {"type": "ineq", "fun": lambda z: oracle.values(z)[1],
                  "jac": lambda z: oracle.jacobians(z)[1]}
    res = scipy.optimize.minimize(
        lambda z: oracle.values(z)[0], z_start, jac=lambda z: oracle.jacobians(z)[0], method="SLSQP",
        bounds=bounds, constraints=[constraint], options={"maxiter": maxiter, "ftol": 1e-6})
    x = np.clip(np.asarray(res.x, dtype=np.float64) * task.scale, problem.lower, problem.upper)
    j = oracle.values(np.asarray(res.x, dtype=np.float64))[0]
    graded = _grade(problem, x, j)
    verdict = "feasible" if graded.feasible else (
        "infeasible: " + (graded.violation.describe() if graded.violation else "a check fails"))
    if graded.models_passed:
        verdict += f", {sum(graded.models_passed)} of {len(graded.models_passed)} perturbed models pass"
    summary = (f"start {i}/{task.starts} done: {problem.law.label} {problem.axis} J={j:.6g}, {verdict} "
               f"({res.message}; {oracle.evaluations} evals)")
    say(summary)
    return StartOutcome(graded, oracle.evaluations + len(problem.flights()), time.perf_counter() - t0,
                        summary)


def best_result(outcomes: Sequence[StartOutcome]) -> TuneResult:
    """The :class:`TuneResult` of an entry's starts: the lowest J among the feasible ones, else the
    least infeasible; evaluations and wall time summed over the starts."""
    finals = [o.final for o in outcomes]
    feasible = [e for e in finals if e.feasible]
    if feasible:
        best = min(feasible, key=lambda e: e.j)
    else:
        best = min(finals, key=lambda e: e.violation.amount if e.violation else math.inf)
    return TuneResult(best, bool(feasible), finals, 1 + sum(o.evaluations for o in outcomes),
                      sum(o.wall_s for o in outcomes))


def tune_all(problems: Sequence[Problem], *, starts: int = 1, seed: int = 0, maxiter: int = 30,
             dispatch: DispatchSettings | None = None, report: Callable[[str], None] | None = None,
             also: Sequence[GainSet] = ()) -> list[TuneResult]:
    """Tune every problem (K starts each) with every start a task; results in the order of ``problems``.

    Parameters
    ----------
    problems : sequence of Problem
        The entries to tune.
    starts, seed, maxiter : int
        As in :func:`tune`; every entry draws its starts from ``seed``.
    also : sequence of GainSet
        More starts: each problem's law × axis entry of these sets (:func:`start_tasks`).
    dispatch : DispatchSettings, optional
        Where the starts run (:func:`tools.dispatch.run_tasks`: local worker processes, a
        cluster); None, ``workers=0`` or a single start: one after another in this process,
        with ``report`` receiving each start's batch lines. Results are the same either way.
    report : callable, optional
        Progress lines: per start and batch in this process; with workers, one line as each
        start completes (how many of all, elapsed, ETA) and that start's summary.
    """
    tasks = [t for p in problems
             for t in start_tasks(p, starts=starts, seed=seed, maxiter=maxiter, also=also)]
    per = starts + len(also)
    outcomes: list[StartOutcome]
    if dispatch is None or dispatch.serial or len(tasks) == 1:
        say = report or (lambda line: logger.info("%s", line))
        outcomes = [run_start(t, say) for t in tasks]
    else:
        from tools import dispatch as dispatcher

        started = time.monotonic()
        what = f"{len(problems)} entr{'y' if len(problems) == 1 else 'ies'} × {per} start(s)"

        def progress(done: int, total: int) -> None:
            if report is not None:
                report(cli.progress_line("start", done, total, what, "done", time.monotonic() - started))

        outcomes = dispatcher.run_tasks(run_start, tasks, dispatch, progress=progress)
        if report is not None:
            for o in outcomes:
                report(o.summary)
    return [best_result(outcomes[k * per:(k + 1) * per]) for k in range(len(problems))]


def tune(problem: Problem, *, starts: int = 1, seed: int = 0, maxiter: int = 30,
         report: Callable[[str], None] | None = None, dispatch: DispatchSettings | None = None) -> TuneResult:
    """Run the multi-start SLSQP of the module docstring on ``problem``.

    Parameters
    ----------
    problem : Problem
        What to tune and how to fly it.
    starts : int
        K, the number of starts (>= 1): the starting entry, then K − 1 random ones.
    seed : int
        Seed of the :class:`numpy.random.Generator` drawing the random starts.
    maxiter : int
        SLSQP iterations per start.
    report : callable, optional
        Receives one progress line per start and per finite-difference batch.
    dispatch : DispatchSettings, optional
        Run the starts as tasks (:func:`tune_all`); default one after another here.

    Returns
    -------
    TuneResult
        The best feasible start (or the least infeasible one, with ``feasible=False``).
    """
    return tune_all([problem], starts=starts, seed=seed, maxiter=maxiter, dispatch=dispatch,
                    report=report)[0]


# --- command line ------------------------------------------------------------------------


#: The tool's name in messages.
PROG = "fcu-tune"


def _parser() -> argparse.ArgumentParser:
    p = cli.Parser(prog=PROG, description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {cli.version()}")
    p.add_argument("--plant", choices=("paper", "nonlinear"), default="paper",
                   help="paper transfer functions or the nonlinear quadcopter (default paper)")
    p.add_argument("--axis", choices=AXES, help="axis to tune")
    p.add_argument("--law", help="control law: pd, pid, lqr, plqr, pdlqr, pd2lqr")
    p.add_argument("--all", action="store_true",
                   help="tune all 24 law × axis entries; --out is written only if all are feasible")
    p.add_argument("--from", dest="source", metavar="GAINS",
                   help="starting gain set (shipped name or YAML; default: the plant's shipped set)")
    p.add_argument("--out", type=Path, metavar="FILE", help="write the full gain set with the tuned entry")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    cli.add_progress_options(p, "starts, batches, entry k of N, elapsed, ETA; results still on stdout")
    p.add_argument("--starts", type=int, default=1, metavar="K", help="number of starts (default 1)")
    p.add_argument("--also-from", default="", metavar="GAINS,...",
                   help="more starts: the same entry of these gain sets (shipped names or YAML, "
                        "comma-separated), after the --from one and before the random ones")
    p.add_argument("--spec", default="paper", metavar="paper|FILE", help="step spec (default paper)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="loop rate, Hz (default 1000)")
    p.add_argument("--maxiter", type=int, default=30, help="SLSQP iterations per start (default 30)")
    p.add_argument("--tune-q", action="store_true", help="hybrid LQR laws: tune log10 Q too (R = 1)")
    p.add_argument("--prefilter", action=argparse.BooleanOptionalAction, default=None,
                   help="force the starting set's unit-DC reference prefilter on or off "
                        "(default: the set's own flag)")
    p.add_argument("--effort-weight", type=float, default=DEFAULT_EFFORT_WEIGHT, metavar="RHO",
                   help=f"weight of the normalised control effort (default {DEFAULT_EFFORT_WEIGHT:g})")
    p.add_argument("--stride", type=int, default=1, metavar="N",
                   help="envelope constraints on every N-th sample (default 1: every sample)")
    p.add_argument("--margin", type=float, default=DEFAULT_MARGIN,
                   help=f"constraint tightening, fraction of the step (default {DEFAULT_MARGIN:g})")
    p.add_argument("--write-infeasible", action="store_true",
                   help="write --out even if an entry is infeasible (its least infeasible result; the "
                        "file's header names those entries); the exit code stays 1")
    p.add_argument("--robust", action="store_true",
                   help="tune on the nominal plant and --models perturbed ones together: every one must "
                        "meet the envelope, J is their mean (--all: the set is named 'robust')")
    p.add_argument("--models", type=int, default=DEFAULT_MODELS, metavar="N",
                   help=f"--robust: perturbed plants drawn from the campaign's distributions "
                        f"(default {DEFAULT_MODELS})")
    p.add_argument("--corners", type=float, default=None, metavar="Q",
                   help="--robust: also the 4 corners of the distributions' [Q, 1-Q] quantile box "
                        "(input gain low/high × motor time constant low/high), e.g. 0.05")
    p.add_argument("--model-seed", type=int, default=DEFAULT_MODEL_SEED, metavar="S",
                   help=f"--robust: seed of the perturbed plants' draw (default {DEFAULT_MODEL_SEED}; "
                        f"grade on a campaign of another seed)")
    from tools import dispatch  # light: Dask itself is imported only where tasks run

    dispatch.add_dispatch_options(p)
    return p


#: The factors of :class:`tools.robustness.Case` that divide the plant's input gain (mass,
#: inertias: the gain is thrust or torque over them); the rotors' factors multiply it.
_GAIN_DIVIDERS = ("mass_scale", "inertia_scale", "ixx_scale", "iyy_scale", "izz_scale")
_GAIN_MULTIPLIERS = ("thrust_scale", "drag_scale")


def _quantile(kind: str, params: Sequence[float], p: float) -> float:
    """The ``p``-quantile of a campaign distribution (:class:`tools.campaign.Distribution`);
    the normal's truncation at ±3 sd is ignored (it moves a 5 % quantile by < 1e-3 sd)."""
    from statistics import NormalDist

    if kind == "fixed":
        return float(params[0])
    if kind == "uniform":
        return params[0] + p * (params[1] - params[0])
    if kind == "loguniform":
        return math.exp(math.log(params[0]) + p * (math.log(params[1]) - math.log(params[0])))
    if kind == "normal":
        return NormalDist(params[0], params[1]).inv_cdf(p) if params[1] > 0.0 else float(params[0])
    raise ConfigError(f"--corners: no quantile of a {kind} distribution")


def corner_cases(q: float, plant: str) -> list[Case]:
    """The four corners of the campaign distributions' ``[q, 1 − q]`` quantile box that bound
    every axis's step: the plant's input gain low (mass and inertias at their ``1 − q``
    quantile, rotor factors at their ``q`` one) or high (the reverse), each with the motor
    time constant at its ``q`` or ``1 − q`` quantile; every other factor nominal.

    Each axis's plant is, to first order, its input gain and the motor lag, so these are its
    worst combinations within the box (a random draw seldom reaches them).
    """
    from tools import campaign
    from tools.robustness import Case

    if not (math.isfinite(q) and 0.0 < q < 0.5):
        raise ConfigError(f"--corners must be in (0, 0.5), got {q!r}")
    drawn = {name: d for name, d in campaign.DEFAULT_DISTRIBUTIONS.for_plant(plant).factors}

    def at(name: str, p: float) -> dict[str, float]:
        d = drawn.get(name)
        return {} if d is None else {name: _quantile(str(d.kind), d.params, p)}

    out = []
    for gain, low in (("gain-", True), ("gain+", False)):
        factors: dict[str, float] = {}
        for name in _GAIN_DIVIDERS:
            factors |= at(name, 1.0 - q if low else q)
        for name in _GAIN_MULTIPLIERS:
            factors |= at(name, q if low else 1.0 - q)
        for tau, p in (("tau-", q), ("tau+", 1.0 - q)):
            values: dict[str, Any] = factors | at("motor_tau_scale", p)
            out.append(Case(f"corner {gain} {tau}", **values))
    return out


def robust_cases(n: int, seed: int, plant: str) -> list[Case]:
    """The ``n`` perturbed plants of ``--robust``: :func:`tools.campaign.draw_cases` of the
    campaign's default distributions (those ``fcu-mc`` flies) with ``seed``, for ``plant``."""
    from tools import campaign

    return list(campaign.draw_cases(campaign.DEFAULT_DISTRIBUTIONS, n, seed, plant=plant))


def fly_case(gains: GainSet, law: Law, axis: str, case: Case, entry: AxisGains, *, dt: float,
             horizon_s: float, airframe: Airframe, plants: Mapping[str, AxisPlant] | None = None) -> StepRun:
    """The flight of a candidate ``entry`` of ``law`` on ``axis`` within ``gains`` on the plant
    perturbed by ``case``: :func:`tools.robustness.fly` of the set with the entry in it.

    ``dt`` and ``horizon_s`` in s; ``airframe`` is the nominal one (every law is designed on
    the nominal plant); ``plants`` the nominal paper plants.
    """
    from tools import robustness

    candidate = replace(gains, entries=dict(gains.entries) | {(law, axis): entry})
    return robustness.fly(candidate, law, axis, case, dt=dt, airframe=airframe, horizon_s=horizon_s,
                          plants=plants)


def build_problem(*, plant: str, axis: str, law: Law, gains: GainSet, spec: StepSpec,
                  bounds: tuple[float, float], rate_hz: float = 1000.0, tune_q: bool = False,
                  stride: int = 1, margin: float = DEFAULT_MARGIN,
                  effort_weight: float = DEFAULT_EFFORT_WEIGHT, cases: Sequence[Case] = ()) -> Problem:
    """Assemble the :class:`Problem` for one law × axis of ``plant`` from a starting gain set.

    ``cases``: the perturbed plants of robust tuning (:attr:`Problem.models`, flown by
    :func:`fly_case`), besides the nominal one.
    """
    from fcu.gains import load_gain_set  # SciPy: not loaded by --help (see the module's imports)
    from plant.linear import paper_plants
    from tools import flights

    if axis not in AXES:
        raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
    if gains.plant != plant:
        raise ConfigError(f"gain set '{gains.name}' is for the {gains.plant} plant, not {plant}")
    if stride < 1:
        raise ConfigError(f"--stride must be >= 1, got {stride}")
    if not (math.isfinite(margin) and 0.0 <= margin < 0.01):
        raise ConfigError(f"--margin must be in [0, 0.01), got {margin!r}")
    if not (math.isfinite(effort_weight) and effort_weight >= 0.0):
        raise ConfigError(f"--effort-weight must be >= 0, got {effort_weight!r}")
    start = gains.gains(law, axis)
    names = tuple(decision_variables(law, start, tune_q=tune_q))
    lo = np.array([LOG_Q_BOUNDS[0] if n.startswith(LOG_PREFIX) else bounds[0] for n in names])
    hi = np.array([LOG_Q_BOUNDS[1] if n.startswith(LOG_PREFIX) else bounds[1] for n in names])
    if plant == "nonlinear" or cases:
        # Integral gain >= 0 (the nonlinear plant, robust tuning): a negative one leaves a slow
        # real pole in the right half plane, invisible within the horizon but unstable in flight
        # (the firmware's closed-loop check refuses it).
        integral = [g.name for g in law.gains if g.order == -1]
        lo = np.where(np.isin(names, integral), np.maximum(lo, 0.0), lo)
    dt = 1.0 / rate_hz
    horizon_s = spec.horizon_s
    # The objective's fixed reference design (module docstring): PD on the axis, from the
    # shipped paper set on the paper plants (the starting set's prefilter flag), from
    # the PD hold gains on every axis of the nonlinear plant.
    airframe = load_airframe() if plant == "nonlinear" else None
    if airframe is None:
        design = gains
        reference = replace(load_gain_set("paper").gains(Law.PD, axis), prefilter=None)
    else:
        design = flights.start_set(airframe)
        reference = design.gains(Law.PD, axis)
    fly = flights.trial(plant, law, axis, gains, dt=dt, horizon_s=horizon_s, airframe=airframe)
    fly_reference = flights.trial(plant, Law.PD, axis, design, dt=dt, horizon_s=horizon_s,
                                  airframe=airframe)
    ise_ref, effort_ref = reference_terms(fly_reference, reference)
    nominal = airframe or load_airframe()
    plants = paper_plants() if airframe is None else None
    models = tuple(partial(fly_case, gains, law, axis, case, dt=dt, horizon_s=horizon_s, airframe=nominal,
                           plants=plants) for case in cases)
    return Problem(law, axis, start, names, lo, hi, fly, spec, dt, stride, margin, effort_weight,
                   ise_ref, effort_ref, models, tuple(case.name for case in cases))


def format_report(result: TuneResult, problem: Problem) -> str:
    """The achieved gains, metrics (:mod:`tools.grading`) and each spec line's pass/fail."""
    best = result.best
    lines = [f"{problem.law.label} {problem.axis}: "
             f"{'feasible' if result.feasible else 'INFEASIBLE'} after {len(result.starts)} start(s), "
             f"{result.evaluations} evaluations, {result.wall_s:.2f} s"]
    lines.append("gains: " + ", ".join(
        f"{n}={v:.6g}" for n, v in zip(problem.names, best.x, strict=True)))
    if best.metrics is not None:
        lines.append("metric               value")
        for key, value in best.metrics.as_dict().items():
            lines.append(f"{key:20s} {value:.6g}")
    for c in best.checks:
        lines.append(f"{'PASS' if c.passed else 'FAIL'}  {c.name:18s} {c.detail}")
    if best.models_passed:
        failing = [n for n, ok in zip(problem.model_names, best.models_passed, strict=True) if not ok]
        lines.append(f"perturbed plants: {'FAIL' if failing else 'PASS'}  "
                     f"{len(best.models_passed) - len(failing)} of {len(best.models_passed)} meet the spec"
                     + (f"; failing: {', '.join(failing)}" if failing else ""))
    if not result.feasible:
        worst = best.violation.describe() if best.violation else "a check fails"
        lines.append(f"infeasible: worst violation: {worst}")
    return "\n".join(lines) + "\n"


def entry_to_write(problem: Problem, result: TuneResult, also: Sequence[GainSet] = ()) -> AxisGains:
    """The entry ``--write-infeasible`` writes for ``result``: its best one, unless that is
    infeasible and fails even the nominal plant; then the first start (the ``--from`` entry,
    then those of ``also``, the ``--also-from`` sets) that meets the envelope there, if any
    (a robust run must not make the nominal flight worse than where it started)."""
    if result.feasible or (result.best.run is not None and passed(result.best.checks)):
        return result.best.entry
    nominal = replace(problem, models=(), model_names=())
    for entry in (problem.start, *(g.gains(problem.law, problem.axis) for g in also)):
        x = np.clip(_to_vector(entry, problem.names), problem.lower, problem.upper)
        start = _grade(nominal, x, math.nan)
        if start.feasible:
            return start.entry
    return result.best.entry


#: Header lines naming entries (``PD pitch, LQR z``): the infeasible ones and those that kept a start.
INFEASIBLE_LINE = "# INFEASIBLE (least infeasible result kept): "
KEPT_LINE = ("# Kept a start's gains (the least infeasible result fails even the nominal plant, "
             "the start meets it): ")
#: The first line of a header written by this tool, and of each rerun it records.
WRITTEN_LINE = "# Gain set written by fcu-tune: "
RERUN_LINE = "# Then by fcu-tune: "


def source_header(source: str | None) -> list[str]:
    """The comment lines heading the gain-set YAML file ``source`` (up to its first other line);
    none for a shipped name (``robust``), no source or a file without them."""
    from fcu.gains import names_a_file  # SciPy: not loaded by --help (see the module's imports)

    if source is None or not names_a_file(source):
        return []
    try:
        lines = Path(source).read_text(encoding="utf-8").splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        if not line.startswith("#"):
            break
        out.append(line)
    return out


def _entry_list(header: Sequence[str], prefix: str) -> list[str]:
    """The entries a header line starting with ``prefix`` lists after its ``: ``."""
    line = next((x for x in header if x.startswith(prefix)), "")
    return [item.strip() for item in line.rsplit(": ", 1)[-1].split(",") if item.strip()] if line else []


def rerun_header(previous: Sequence[str], note: str, entry: str, *, infeasible: bool, kept: bool) -> str:
    """The header of a set written by a one-entry run from a set headed by ``previous`` (the
    lines of a set this tool wrote: :func:`source_header`), without its leading
    :data:`WRITTEN_LINE` prefix (:func:`write_gain_set` adds it).

    ``previous``'s lines stay, in order (its ``# Regenerate:`` commands first), then this run's
    ``note`` (its summary, then its own ``# Regenerate:`` line) as a :data:`RERUN_LINE`: run in
    order, the commands give the set. ``entry`` (``"PD pitch"``) leaves or joins the
    :data:`INFEASIBLE_LINE` and :data:`KEPT_LINE` lists, rewritten last.
    """
    stems = {INFEASIBLE_LINE: "# INFEASIBLE", KEPT_LINE: "# Kept "}  # any wording of those lines
    lists = {prefix: [e for e in _entry_list(previous, stem) if e != entry] for prefix, stem in stems.items()}
    if infeasible:
        lists[INFEASIBLE_LINE].append(entry)
    if kept:
        lists[KEPT_LINE].append(entry)
    lines = [x for x in previous if not x.startswith(tuple(stems.values()))]
    lines.append(RERUN_LINE + note)
    lines += [prefix + ", ".join(items) for prefix, items in lists.items() if items]
    first = lines[0][len(WRITTEN_LINE):] if lines[0].startswith(WRITTEN_LINE) else lines[0].lstrip("# ")
    return "\n".join([first, *lines[1:]])


def write_gain_set(gains: GainSet, law: Law, axis: str, entry: AxisGains, path: Path,
                   note: str) -> GainSet:
    """Write ``gains`` with ``(law, axis)`` replaced by ``entry``; return the set loaded back."""
    from fcu.gains import load_gain_set  # SciPy: not loaded by --help (see the module's imports)

    entries = dict(gains.entries)
    entries[law, axis] = entry
    tuned = replace(gains, entries=entries)
    header = f"# Gain set written by fcu-tune: {note}\n"
    path.write_text(header + yaml.safe_dump(tuned.to_mapping(), sort_keys=False), encoding="utf-8")
    loaded = load_gain_set(path if "/" in str(path) else f"./{path}")
    if dict(loaded.entries) != entries:
        raise ConfigError(f"{path}: the written gain set does not load back identically")
    return loaded


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (0 tuned, 1 infeasible, 2 bad input)."""
    return cli.run(PROG, lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    out = sys.stdout

    def say(line: str) -> None:
        out.write(line + "\n")
        out.flush()

    args = _parser().parse_args(argv)
    from tools import dispatch

    settings = dispatch.settings_from_args(args)
    if args.out is not None:  # before minutes of tuning: a typo must not cost the run
        cli.check_output(args.out, "--out")
    if not (math.isfinite(args.rate) and 10.0 <= args.rate <= 1e6):
        raise ConfigError(f"--rate must be between 10 and 1e6 Hz, got {args.rate!r}")
    if args.starts < 1 or args.maxiter < 1:
        raise ConfigError("--starts and --maxiter must be >= 1")
    if args.models < 0 or (args.models == 0 and args.corners is None):
        raise ConfigError(f"--models must be >= 1 (or 0 with --corners), got {args.models}")
    if args.all == (args.axis is not None or args.law is not None) or (
            not args.all and (args.axis is None or args.law is None)):
        raise cli.UsageError("give either --all or both --axis and --law")
    from fcu.gains import load_gain_set  # SciPy: after the arguments are checked

    gains = load_gain_set(args.source or args.plant, args.plant)
    if args.prefilter is not None:
        gains = replace(gains, prefilter=args.prefilter)
    spec = load_spec(args.spec)
    bounds = gain_bounds(args.spec)
    also = [load_gain_set(name, args.plant) for name in args.also_from.split(",") if name]
    for other in also:
        if other.plant != args.plant:
            raise ConfigError(f"--also-from: gain set '{other.name}' is for the {other.plant} plant, "
                              f"not {args.plant}")
    cases = robust_cases(args.models, args.model_seed, args.plant) if args.robust else []
    if args.robust and args.corners is not None:
        cases += corner_cases(args.corners, args.plant)
    combos = [(law, axis) for law in Law for axis in AXES] if args.all else [
        (Law.parse(args.law), args.axis)]
    problems = [build_problem(plant=args.plant, axis=axis, law=law, gains=gains, spec=spec,
                              bounds=bounds, rate_hz=args.rate, tune_q=args.tune_q,
                              stride=args.stride, margin=args.margin,
                              effort_weight=args.effort_weight, cases=cases) for law, axis in combos]
    report = cli.progress_reporter(args)
    if report is not None:
        per = args.starts + len(also)
        where = "serially" if len(problems) * per == 1 else settings.describe()
        report(f"{len(problems)} entr{'y' if len(problems) == 1 else 'ies'} × {per} start(s) "
               + (f"on the nominal plant and {len(cases)} perturbed ones " if cases else "") + where)
    results: list[TuneResult] = []
    started = time.monotonic()

    def done(k: int, problem: Problem, result: TuneResult) -> None:
        out.write(format_report(result, problem))
        out.flush()
        results.append(result)
        if report is not None:
            outcome = "feasible" if result.feasible else "INFEASIBLE"
            what = f"{problem.law.label} {problem.axis}"
            report(cli.progress_line("entry", k, len(problems), what, outcome, time.monotonic() - started))

    if settings.serial:  # each entry's report as soon as it is tuned
        for k, problem in enumerate(problems, 1):
            done(k, problem, tune_all([problem], starts=args.starts, seed=args.seed, maxiter=args.maxiter,
                                      report=report, also=also)[0])
    else:
        tuned_all = tune_all(problems, starts=args.starts, seed=args.seed, maxiter=args.maxiter,
                             dispatch=settings, report=report, also=also)
        for k, (problem, result) in enumerate(zip(problems, tuned_all, strict=True), 1):
            done(k, problem, result)
    failed = [p for p, r in zip(problems, results, strict=True) if not r.feasible]
    if args.all:
        say(f"summary: {len(problems) - len(failed)} of {len(problems)} feasible"
            + (f"; infeasible: {', '.join(f'{p.law.label} {p.axis}' for p in failed)}" if failed else ""))
    if failed and args.out is not None and not args.write_infeasible:
        say(f"not writing {args.out}: infeasible result(s)")
        return 1
    if args.out is not None:
        what = "all 24 entries" if args.all else f"{problems[0].law.label} {problems[0].axis}"
        note = (f"{what} tuned on the {args.plant} plant from '{gains.name}' "
                f"(seed {args.seed}, {args.starts} start(s)"
                + (f" and the entries of {', '.join(repr(g.name) for g in also)}" if also else "")
                + f", maxiter {args.maxiter}, spec {args.spec}, "
                f"{args.rate:g} Hz{', --tune-q' if args.tune_q else ''}, "
                f"prefilter {'on' if gains.prefilter else 'off'}, "
                f"effort weight {args.effort_weight:g}, margin {args.margin:g}"
                + (f", robust: the nominal plant and {args.models} perturbed plant(s) drawn by "
                   f"tools.campaign.draw_cases with seed {args.model_seed}" if cases else "")
                + (f" and the 4 corners of the [{args.corners:g}, {1 - args.corners:g}] quantile box"
                   if cases and args.corners is not None else "") + ")\n"
                f"# Regenerate: fcu-tune {' '.join(sys.argv[1:] if argv is None else argv)}")
        previous = [] if args.all else source_header(args.source)
        if failed and not previous:
            note += "\n" + INFEASIBLE_LINE + ", ".join(
                f"{p.law.label} {p.axis}" for p in failed)
        if args.all and args.plant == "paper":
            note += ("\n# Step metrics, the comparison of the six laws and their robustness: "
                     "docs/comparison.md (python -m tools.gendocs)")
        tuned = gains
        kept = []
        for problem, result in zip(problems, results, strict=True):
            entry = entry_to_write(problem, result, also)
            if entry is not result.best.entry:
                kept.append(f"{problem.law.label} {problem.axis}")
            entries = dict(tuned.entries)
            entries[problem.law, problem.axis] = entry
            tuned = replace(tuned, entries=entries)
        if previous:  # a one-entry rerun of a set this tool wrote: its commands, then this one
            note = rerun_header(previous, note, f"{problems[0].law.label} {problems[0].axis}",
                                infeasible=bool(failed), kept=bool(kept))
        elif kept:
            note += "\n" + KEPT_LINE + ", ".join(kept)
        if args.all:
            tuned = replace(tuned, name="robust" if args.robust else "tuned")
        last = problems[-1]
        write_gain_set(tuned, last.law, last.axis, results[-1].best.entry, args.out, note)
        say(f"wrote {args.out}" + (" (with infeasible entries)" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
