"""Robustness of a gain set: its step metrics when the plant is not the one it was tuned on.

Issue 5, item 4: the metrics of the tuned gains when mass and inertia are ±20 % off and
with the motor time constant doubled. The controller never learns of the change: every
law (its LQR gain K, its unit-DC prefilter F, the nonlinear plant's thrust feed-forward
``m g`` and mixer) is designed on the *nominal* plant, and only the plant it flies is
perturbed. Each perturbed run is graded with :mod:`tools.grading` against the paper's
§4 specification, exactly like a nominal one.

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

    python -m tools.robustness [--gains tuned|FILE] [--rate HZ]

prints the table of :func:`format_table` (paper plants; ``--gains`` of a nonlinear set
flies the nonlinear plant). Exit codes: 0, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from fcu.gains import AxisGains, GainSet, build_law, load_gain_set
from fcu.laws import ControlLaw, Law
from fcu.simulate import StepRun, simulate_nonlinear_step, simulate_step
from plant.airframe import Airframe, load_airframe
from plant.errors import ConfigError, EmulatorError, SimulationError
from plant.linear import AXES, AxisPlant, paper_plants
from tools import cli
from tools.grading import StepMetrics, StepSpec, check_spec, step_metrics

__all__ = [
    "CASES",
    "Case",
    "Outcome",
    "fly_nonlinear",
    "fly_paper",
    "format_table",
    "main",
    "paper_input_gain",
    "paper_motor_lag_s",
    "perturbed_airframe",
    "robustness",
    "simulate_perturbed_step",
]

#: Order of the laws in every table (the paper's Tables 8–11).
LAW_ORDER: tuple[Law, ...] = (Law.PD, Law.PID, Law.LQR, Law.P_LQR, Law.PD_LQR, Law.PD2_LQR)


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


#: The issue's cases: nominal, mass and inertia ±20 %, motor time constant doubled.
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


def simulate_perturbed_step(plant: AxisPlant, law: ControlLaw, *, dt: float, input_gain: float = 1.0,
                            motor_lag_s: float = 0.0, horizon_s: float = 3.0,
                            reference: float = 1.0) -> StepRun:
    """:func:`fcu.simulate.simulate_step` on a perturbed paper plant.

    The plant flown is ``x' = A x + B·input_gain·v``, ``y = C x``, where ``v`` is the
    law's output ``u`` delayed by a motor lag ``v' = (u − v)/motor_lag_s`` (``v = u``
    when ``motor_lag_s`` is 0). The law reads ``y`` and the plant's state ``x`` (not the
    motor's), as on the nominal plant; the augmented system is stepped exactly by ZOH
    with ``u`` held over each period ``dt`` (s). ``horizon_s`` (s) and ``reference``
    (rad or m) as in :func:`fcu.simulate.simulate_step`.
    """
    return simulate_step(plant, law, dt=dt, horizon_s=horizon_s, reference=reference,
                         input_gain=input_gain, motor_lag_s=motor_lag_s)


def fly_paper(law: Law, axis: str, entry: AxisGains, case: Case, *, prefilter: bool, dt: float = 1e-3,
              airframe: Airframe | None = None, horizon_s: float = 3.0) -> StepRun:
    """A unit step of ``law`` with ``entry`` on the paper plant of ``axis`` perturbed by ``case``.

    The law is built on the nominal plant (``prefilter`` as the gain set's default);
    ``airframe`` supplies the motor τ (default ``plant/data/airframe.yaml``). ``dt`` s.
    """
    plant = paper_plants()[axis]
    built = build_law(law, entry, plant, prefilter=prefilter)
    lag = paper_motor_lag_s(case, airframe or load_airframe())
    return simulate_perturbed_step(plant, built, dt=dt, input_gain=paper_input_gain(axis, case),
                                   motor_lag_s=lag, horizon_s=horizon_s)


def fly_nonlinear(law: Law, axis: str, entry: AxisGains, case: Case, *, dt: float = 1e-3,
                  airframe: Airframe | None = None, horizon_s: float = 3.0,
                  others: Mapping[str, AxisGains] | None = None, others_law: Law | None = None) -> StepRun:
    """A step of ``law`` on ``axis`` of the nonlinear quadcopter perturbed by ``case``.

    As :func:`tools.nonlinear_gains.fly` (unit-DC prefilter on, the step of its
    ``STEP_AMPLITUDE``; the other axes fly ``others_law`` with ``others``, by default its
    PD hold gains), except that the vehicle flown is :func:`perturbed_airframe` while
    every law, the thrust feed-forward and the mixer keep ``airframe`` (default
    ``plant/data/airframe.yaml``). ``dt`` s. :func:`robustness` flies a set the
    firmware's way: ``law`` on all four axes with the set's gains.
    """
    from fcu.profile import hover_axis_models
    from tools import nonlinear_gains as ng

    if not (math.isfinite(dt) and dt > 0.0 and math.isfinite(horizon_s) and horizon_s >= 2 * dt):
        raise ConfigError(f"need dt > 0 and a horizon of at least two periods, got dt={dt!r}, "
                          f"horizon={horizon_s!r}")
    af = airframe or load_airframe()
    models = hover_axis_models(af)
    hold_law = ng.HOLD_LAW if others_law is None else others_law
    laws = {a: (build_law(law, entry, models[a], prefilter=True) if a == axis else
                build_law(hold_law, (others or {}).get(a) or ng.hold_gains(a, af), models[a],
                          prefilter=True)) for a in AXES}
    return simulate_nonlinear_step(laws, af, axis, dt=dt, horizon_s=horizon_s,
                                   reference=ng.STEP_AMPLITUDE[axis], flown=perturbed_airframe(af, case))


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
               spec: StepSpec | None = None,
               airframe: Airframe | None = None) -> dict[str, dict[Law, dict[str, Outcome]]]:
    """Grade every law × axis of ``gains`` under every case, on the set's plant.

    Parameters
    ----------
    gains : GainSet
        A paper or nonlinear gain set (its ``plant`` selects :func:`fly_paper` or
        :func:`fly_nonlinear`).
    cases : sequence of Case
        The perturbations (default :data:`CASES`).
    rate_hz : float
        Loop rate, Hz.
    spec : StepSpec, optional
        Default: the paper's §4 specification.
    airframe : Airframe, optional
        The nominal airframe (default ``plant/data/airframe.yaml``).

    Returns
    -------
    dict
        ``{axis: {Law: {case name: Outcome}}}``.
    """
    spec = spec or StepSpec.paper()
    af = airframe or load_airframe()
    dt = 1.0 / rate_hz
    out: dict[str, dict[Law, dict[str, Outcome]]] = {}
    for axis in AXES:
        out[axis] = {}
        for law in LAW_ORDER:
            row: dict[str, Outcome] = {}
            for case in cases:
                entry = gains.gains(law, axis)
                try:
                    if gains.plant == "paper":
                        run = fly_paper(law, axis, entry, case, prefilter=gains.prefilter, dt=dt,
                                        airframe=af, horizon_s=spec.horizon_s)
                    else:
                        run = fly_nonlinear(law, axis, entry, case, dt=dt, airframe=af,
                                            horizon_s=spec.horizon_s, others_law=law,
                                            others={a: gains.gains(law, a) for a in AXES})
                    if not np.all(np.isfinite(run.y)):
                        raise SimulationError("the response is not finite")
                    metrics = step_metrics(run.t_s, run.y, reference=run.reference)
                    checks = check_spec(run.t_s, run.y, metrics, spec)
                except (EmulatorError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
                    row[case.name] = Outcome(None, (), f"diverged: {exc}")
                    continue
                row[case.name] = Outcome(metrics, tuple(c.name for c in checks if not c.passed))
            out[axis][law] = row
    return out


#: Short names of the spec checks in table cells.
_SHORT = {"overshoot < 10%": "overshoot", "precision ±1%": "precision", "upper envelope": "upper",
          "lower envelope": "lower"}


def _cell(o: Outcome) -> str:
    if o.metrics is None:
        return "diverged"
    m = o.metrics
    if not m.steady_state_error < 1.0:  # off by more than the step after 3 s
        return f"diverges (error {m.steady_state_error:.2g} at the end) · **FAIL**"
    verdict = "pass" if o.passed else "**FAIL** " + ", ".join(_SHORT.get(n, n) for n in o.failed)
    sse = "0" if m.steady_state_error < 1e-9 else f"{m.steady_state_error:.2g}"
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
    p = argparse.ArgumentParser(prog="python -m tools.robustness",
                                description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--gains", default="tuned", help="shipped gain set name or YAML (default tuned)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="loop rate, Hz (default 1000)")
    args = p.parse_args(argv)
    return cli.run("robustness", lambda: _main(args))


def _main(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and 10.0 <= args.rate <= 1e6):
        raise ConfigError(f"--rate must be between 10 and 1e6 Hz, got {args.rate!r}")
    gains = load_gain_set(args.gains)
    sys.stdout.write(format_table(robustness(gains, rate_hz=args.rate)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
