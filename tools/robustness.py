"""Robustness of a gain set: its step metrics when the plant is not the one it was tuned on.

The metrics of a gain set when mass and inertia are ±20 % off and with the motor time
constant doubled. The controller never learns of the change: every law (its LQR gain
K, its unit-DC prefilter F, the nonlinear plant's thrust feed-forward ``m g`` and
mixer) is designed on the *nominal* plant, and only the vehicle it flies is perturbed
(:mod:`tools.flights`, through the firmware's control core and vehicles). Each
perturbed run is graded with :mod:`tools.grading` against the paper's §4
specification, exactly like a nominal one.

The cases (:data:`CASES`) and how each maps onto the two plants
(:func:`perturbed_airframe`, :func:`paper_input_gain`, :func:`paper_motor_lag_s`):

===============  ===================================================  ==========================
case             paper plants (eq 44–47)                               nonlinear plant (eq 36)
===============  ===================================================  ==========================
mass ±20 %       z: plant gain × 1/(1 ± 0.2); attitude unchanged       ``mass_kg`` × (1 ± 0.2)
inertia ±20 %    roll, pitch, yaw: plant gain × 1/(1 ± 0.2); z          ``ixx, iyy, izz`` × (1 ± 0.2)
                 unchanged
motor τ × 2      lag 1/(2τ s + 1) in series with the plant's input,    ``motor_tau_s`` × 2
                 τ = ``motor_tau_s`` of ``plant/data/airframe.yaml``
===============  ===================================================  ==========================

Why this mapping on the paper plants: the paper derives eq 44–47 from eq 36–37 and
Table 1 without giving the steps. In eq 36–37 the mass and the inertias enter only as
the input gains ``U1/m`` (z) and ``U2/I_x``, ``U3/I_y``, ``U4/I_z`` (attitude), so a
relative change ``δ`` of m or I scales the plant's input gain, and with it the whole
transfer function, by ``1/(1 + δ)``; the other coefficients of eq 44–47 (whose origin
the paper does not state) are kept. The input gain is applied to the realisation's
``B`` (``x' = A x + B u/(1 + δ)``), so the canonical state the LQR reads keeps its
meaning. The paper's model has no motor (eq 36 takes the wrench U as the input) and
eq 44–47 have no pole near the 50 rad/s of a 20 ms motor, so the motor is taken as
ideal in the nominal plants; "τ doubled" inserts the airframe's motor with its time
constant doubled, ``1/(2τ s + 1)`` with τ = 20 ms, between the law's output and the
plant. Its state is not measured: the LQR still reads the paper plant's state.

Usage::

    python -m tools.robustness [--gains tuned|FILE] [--rate HZ] [--quiet|--progress]

prints the table of :func:`format_table` (paper plants; ``--gains`` of a nonlinear set
flies the nonlinear plant) on stdout, and on stderr a progress line after each law ×
axis entry ("entry k of 24 (law axis): n of 6 cases pass; elapsed, ETA",
:func:`tools.cli.progress_line`), on a terminal or with ``--progress``, never with
``--quiet``. Exit codes: 0, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from fcu.laws import Law
from plant.airframe import Airframe, load_airframe
from plant.axes import AXES
from plant.errors import ConfigError, EmulatorError, SimulationError
from tools import cli
from tools.grading import StepMetrics, StepSpec, check_spec, step_metrics
from tools.paper_tables import PAPER_ORDER, shown

if TYPE_CHECKING:  # the gain sets, plants and flights load SciPy: imported where used, after parsing
    from fcu.gains import GainSet
    from fcu.simulate import StepRun
    from plant.linear import AxisPlant

__all__ = [
    "CASES",
    "Case",
    "Outcome",
    "fly",
    "format_table",
    "main",
    "paper_input_gain",
    "paper_motor_lag_s",
    "perturbed_airframe",
    "robustness",
]


@dataclass(frozen=True)
class Case:
    """One plant perturbation, as factors on the nominal airframe's values.

    Attributes
    ----------
    name : str
        Short label for tables (``mass +20%`` …).
    mass_scale : float
        Factor on the mass m (> 0).
    inertia_scale : float
        Factor on all three principal inertias I_x, I_y, I_z (> 0).
    motor_tau_scale : float
        Factor on the motor time constant τ (> 0); on the paper plants a factor other
        than 1 inserts a lag of time constant ``motor_tau_scale · τ`` (see the module
        docstring: their nominal motor is ideal).
    """

    name: str
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    motor_tau_scale: float = 1.0

    def __post_init__(self) -> None:
        for what in ("mass_scale", "inertia_scale", "motor_tau_scale"):
            v = getattr(self, what)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ConfigError(f"robustness case {self.name!r}: {what} must be a positive number, "
                                  f"got {v!r}")


#: The cases: nominal, mass and inertia ±20 %, motor time constant doubled.
CASES: tuple[Case, ...] = (
    Case("nominal"),
    Case("mass +20%", mass_scale=1.2),
    Case("mass -20%", mass_scale=0.8),
    Case("inertia +20%", inertia_scale=1.2),
    Case("inertia -20%", inertia_scale=0.8),
    Case("motor τ ×2", motor_tau_scale=2.0),
)


def perturbed_airframe(airframe: Airframe, case: Case) -> Airframe:
    """``airframe`` with its mass, inertias and motor time constant scaled by ``case``.

    Raises ConfigError if the result is not a valid airframe (e.g. too heavy to hover).
    """
    return replace(airframe, mass_kg=airframe.mass_kg * case.mass_scale,
                   ixx_kgm2=airframe.ixx_kgm2 * case.inertia_scale,
                   iyy_kgm2=airframe.iyy_kgm2 * case.inertia_scale,
                   izz_kgm2=airframe.izz_kgm2 * case.inertia_scale,
                   motor_tau_s=airframe.motor_tau_s * case.motor_tau_scale)


def paper_input_gain(axis: str, case: Case) -> float:
    """Factor on the input gain of the paper plant of ``axis``: 1/m scaling on z, 1/I on attitude."""
    if axis not in AXES:
        raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
    return 1.0 / (case.mass_scale if axis == "z" else case.inertia_scale)


def paper_motor_lag_s(case: Case, airframe: Airframe) -> float:
    """Time constant (s) of the motor lag inserted before a paper plant; 0 = none (ideal motor)."""
    return 0.0 if case.motor_tau_scale == 1.0 else case.motor_tau_scale * airframe.motor_tau_s


def fly(gains: GainSet, law: Law, axis: str, case: Case, *, dt: float = 1e-3,
        airframe: Airframe | None = None, horizon_s: float = 3.0,
        plants: Mapping[str, AxisPlant] | None = None) -> StepRun:
    """A step of ``law`` on ``axis`` as the firmware flies ``gains``, on its plant perturbed by ``case``.

    Paper plants: :func:`tools.flights.fly_paper` of a unit step, the law designed on the
    nominal plant (of ``plants``, default :func:`plant.linear.paper_plants`; the set's
    prefilter default) flying it with the input gain of :func:`paper_input_gain` and the
    motor lag of :func:`paper_motor_lag_s`. Nonlinear plant: :func:`tools.flights.fly_set`
    (``law`` on all four axes with the set's gains, the steps of
    :data:`tools.flights.STEP_AMPLITUDE`) flying :func:`perturbed_airframe`, while every
    law, the thrust feed-forward and the mixer keep ``airframe`` (default
    ``plant/data/airframe.yaml``, which also supplies the motor τ). ``dt`` and
    ``horizon_s`` in s.
    """
    from plant.linear import paper_plants  # SciPy: not loaded by --help (see the module's imports)
    from tools import flights

    af = airframe or load_airframe()
    if gains.plant == "paper":
        plant = (plants or paper_plants())[axis]
        return flights.fly_paper(law, gains.gains(law, axis), plant, prefilter=gains.prefilter, dt=dt,
                                 horizon_s=horizon_s, input_gain=paper_input_gain(axis, case),
                                 motor_lag_s=paper_motor_lag_s(case, af))
    return flights.fly_set(gains, law, axis, af, dt=dt, horizon_s=horizon_s,
                           flown=perturbed_airframe(af, case))


@dataclass(frozen=True)
class Outcome:
    """One law × axis × case run, graded.

    Attributes
    ----------
    metrics : StepMetrics or None
        The step metrics (None if the run diverged or failed).
    failed : tuple of str
        Names of the §4 spec checks that fail (empty: the run passes).
    error : str
        Why the run could not be graded (empty when it was).
    """

    metrics: StepMetrics | None
    failed: tuple[str, ...]
    error: str = ""

    @property
    def passed(self) -> bool:
        """True if the run was graded and every spec check passes."""
        return self.metrics is not None and not self.failed and not self.error


def robustness(gains: GainSet, *, cases: Sequence[Case] = CASES, rate_hz: float = 1000.0,
               spec: StepSpec | None = None, airframe: Airframe | None = None,
               report: Callable[[str], None] | None = None) -> dict[str, dict[Law, dict[str, Outcome]]]:
    """Grade every law × axis of ``gains`` under every case, on the set's plant.

    Parameters
    ----------
    gains : GainSet
        A paper or nonlinear gain set, flown on its ``plant`` (:func:`fly`).
    cases : sequence of Case
        The perturbations (default :data:`CASES`).
    rate_hz : float
        Loop rate, Hz.
    spec : StepSpec, optional
        Default: the paper's §4 specification.
    airframe : Airframe, optional
        The nominal airframe (default ``plant/data/airframe.yaml``).
    report : callable, optional
        Receives a progress line (:func:`tools.cli.progress_line`) after each law × axis
        entry: how many of its cases pass, the wall time elapsed and the ETA.

    Returns
    -------
    dict
        ``{axis: {Law: {case name: Outcome}}}``.
    """
    from plant.linear import paper_plants  # SciPy: not loaded by --help (see the module's imports)

    spec = spec or StepSpec.paper()
    af = airframe or load_airframe()
    plants = paper_plants() if gains.plant == "paper" else None
    dt = 1.0 / rate_hz
    out: dict[str, dict[Law, dict[str, Outcome]]] = {}
    started, k, n = time.monotonic(), 0, len(AXES) * len(PAPER_ORDER)
    for axis in AXES:
        out[axis] = {}
        for law in PAPER_ORDER:
            row: dict[str, Outcome] = {}
            for case in cases:
                try:
                    run = fly(gains, law, axis, case, dt=dt, airframe=af, horizon_s=spec.horizon_s,
                              plants=plants)
                    if not np.all(np.isfinite(run.y)):
                        raise SimulationError("the response is not finite")
                    metrics = step_metrics(run.t_s, run.y, reference=run.reference)
                    checks = check_spec(run.t_s, run.y, metrics, spec)
                except (EmulatorError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
                    row[case.name] = Outcome(None, (), f"diverged: {exc}")
                    continue
                row[case.name] = Outcome(metrics, tuple(c.name for c in checks if not c.passed))
            out[axis][law] = row
            k += 1
            if report is not None:
                ok = sum(o.passed for o in row.values())
                report(cli.progress_line("entry", k, n, f"{law.label} {axis}",
                                         f"{ok} of {len(row)} cases pass", time.monotonic() - started))
    return out


#: Short names of the spec checks in table cells.
_SHORT = {"overshoot < 10%": "overshoot", "precision ±1%": "precision", "upper envelope": "upper",
          "lower envelope": "lower"}


def _cell(o: Outcome) -> str:
    if o.metrics is None:
        return "diverged"
    m = o.metrics
    if not m.steady_state_error < 1.0:  # off by more than the step after 3 s
        return f"diverges (error {shown(m.steady_state_error, 2)} at the end) · **FAIL**"
    verdict = "pass" if o.passed else "**FAIL** " + ", ".join(_SHORT.get(n, n) for n in o.failed)
    # Fixed decimals for times (1 ms) and overshoot; the error to 2 digits, none below the noise floor.
    sse = shown(m.steady_state_error, 2, below="0")
    return f"{m.settling_s:.3f} s / {m.overshoot_pct:.2f} % / {sse} · {verdict}"


def format_table(results: Mapping[str, Mapping[Law, Mapping[str, Outcome]]],
                 cases: Sequence[Case] = CASES) -> str:
    """Markdown: one table per axis; rows laws, columns cases, cells settling / overshoot / sse · verdict."""
    parts = []
    for axis in ("pitch", "roll", "yaw", "z"):
        if axis not in results:
            continue
        lines = [f"**{axis}** (settling time / overshoot / steady-state error · §4 verdict; "
                 f"failed checks: overshoot < 10 %, precision ±1 %, upper or lower envelope)", "",
                 "| law | " + " | ".join(c.name for c in cases) + " |", "|---|" + "---|" * len(cases)]
        for law, row in results[axis].items():
            lines.append(f"| {law.label} | " + " | ".join(_cell(row[c.name]) for c in cases) + " |")
        parts.append("\n".join(lines))
    total = sum(len(row) for r in results.values() for row in r.values())
    ok = sum(o.passed for r in results.values() for row in r.values() for o in row.values())
    per_case = ", ".join(
        f"{c.name} {sum(row[c.name].passed for r in results.values() for row in r.values())}"
        f"/{sum(len(r) for r in results.values())}" for c in cases)
    parts.append(f"Runs meeting the §4 specification: {ok} of {total} ({per_case}).")
    return "\n\n".join(parts) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: print the robustness table of a gain set; returns the exit code."""
    p = cli.Parser(prog="python -m tools.robustness", description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--gains", default="tuned", help="shipped gain set name or YAML (default tuned)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="loop rate, Hz (default 1000)")
    cli.add_progress_options(p, "entry k of 24, elapsed, ETA; the table still on stdout")
    return cli.run("robustness", lambda: _main(p.parse_args(argv)))


def _main(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and 10.0 <= args.rate <= 1e6):
        raise ConfigError(f"--rate must be between 10 and 1e6 Hz, got {args.rate!r}")
    from fcu.gains import load_gain_set  # SciPy: after the arguments are checked

    gains = load_gain_set(args.gains)
    sys.stdout.write(format_table(robustness(gains, rate_hz=args.rate,
                                             report=cli.progress_reporter(args))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
