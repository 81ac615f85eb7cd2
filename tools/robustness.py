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

A :class:`Case` carries more than these six cases use: per-axis inertia factors, the
rotors' thrust and drag factors (on the paper plants they scale the input gain as the
mixer's error would: ``b'/b`` on z, roll and pitch, ``d'/d`` on yaw), and, on the
nonlinear plant only, noisy instruments read through the estimator, steady wind and
turbulence (acting through a translational drag the case gives the vehicle), and a
motor that loses thrust at the step. :mod:`tools.campaign` draws such cases at random;
its flights and these six cases' go through one runner, :func:`run_flights` (each
:class:`StepTask` flown by :func:`fly` and graded by :func:`fly_graded`), serially or on
Dask workers (:mod:`tools.dispatch`) with the same outcomes.

Usage::

    python -m tools.robustness [--gains tuned|FILE] [--rate HZ] [--workers N | --scheduler ADDRESS]
                               [--quiet|--progress]

prints the table of :func:`format_table` (paper plants; ``--gains`` of a nonlinear set
flies the nonlinear plant) on stdout, and on stderr progress lines ("flights k of 144;
elapsed, ETA", :func:`tools.dispatch.progress_lines`), on a terminal or with
``--progress``, never with ``--quiet``. Exit codes: 0, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from fcu.laws import Law
from plant.airframe import Airframe, load_airframe
from plant.axes import AXES
from plant.errors import ConfigError, EmulatorError, SimulationError
from tools import cli
from tools import dispatch as dispatching
from tools.grading import StepMetrics, StepSpec, check_spec, step_metrics
from tools.paper_tables import PAPER_ORDER, shown

if TYPE_CHECKING:  # the gain sets, plants and flights load SciPy: imported where used, after parsing
    from fcu.estimator import NavigationSettings
    from fcu.faults import ScheduledFault
    from fcu.gains import GainSet
    from fcu.simulate import StepRun
    from plant.linear import AxisPlant
    from plant.wind import WindSettings

__all__ = [
    "CASES",
    "NOMINAL_CASE",
    "NONLINEAR_ONLY",
    "SCALE_FACTORS",
    "Case",
    "Outcome",
    "Results",
    "StepTask",
    "faults",
    "fly",
    "fly_graded",
    "format_table",
    "main",
    "navigation",
    "paper_input_gain",
    "paper_motor_lag_s",
    "perturbed_airframe",
    "robustness",
    "run_flights",
    "unflyable",
    "wind",
]


@dataclass(frozen=True)
class Case:
    """One perturbed vehicle, as factors on the nominal airframe's values and what disturbs it.

    The factors are 1 (and the disturbances 0) on the nominal vehicle. The paper plants take
    the mass, inertia, motor and rotor-coefficient factors (see the module docstring); the
    instruments, the wind and a motor fault exist on the nonlinear plant only.

    Attributes
    ----------
    name : str
        Short label for tables (``mass +20%``, ``draw 17`` …).
    mass_scale : float
        Factor on the mass m (> 0).
    inertia_scale : float
        Factor on all three principal inertias I_x, I_y, I_z (> 0).
    ixx_scale, iyy_scale, izz_scale : float
        Factors on I_x, I_y, I_z alone (> 0), on top of ``inertia_scale``.
    motor_tau_scale : float
        Factor on the motor time constant τ (> 0); on the paper plants a factor other
        than 1 inserts a lag of time constant ``motor_tau_scale · τ`` (see the module
        docstring: their nominal motor is ideal).
    thrust_scale : float
        Factor on the rotors' thrust factor b (> 0): the rotors give more or less thrust
        than the mixer expects.
    drag_scale : float
        Factor on the rotors' drag factor d (> 0): more or less yaw torque than expected.
    noise_scale : float
        0: the laws read the exact state. > 0: they read the estimate (``SIM_ESTIMATOR``
        1) of instruments whose noise and bias random walks are the shipped ones
        (:class:`plant.imu.SensorSettings`) times this factor (nonlinear plant).
    wind_north_mps, wind_east_mps : float
        Steady wind from north and from east, m/s (:class:`plant.wind.WindSettings`).
    turbulence_w20_mps : float
        Dryden turbulence, the wind speed at 6 m, m/s (>= 0; 0 = none).
    air_drag_nspm : float
        Translational drag against the air, N/(m/s) (>= 0), added to the airframe's
        ``linear_drag_nspm`` (0 in the shipped airframe; PX4's SIH uses 1): the wind acts
        through it alone, so without it the air does nothing.
    motor_thrust : float
        Fraction of its thrust ``faulty_motor`` still gives from the step on, in (0, 1]
        (a motor ``wrong`` fault, :mod:`fcu.faults`; 1 = healthy).
    faulty_motor : int
        The motor of ``motor_thrust``, 1..4.
    seed : int
        Seed of the instruments, the turbulence and the faults' random values (>= 0).
    """

    name: str
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    motor_tau_scale: float = 1.0
    ixx_scale: float = 1.0
    iyy_scale: float = 1.0
    izz_scale: float = 1.0
    thrust_scale: float = 1.0
    drag_scale: float = 1.0
    noise_scale: float = 0.0
    wind_north_mps: float = 0.0
    wind_east_mps: float = 0.0
    turbulence_w20_mps: float = 0.0
    air_drag_nspm: float = 0.0
    motor_thrust: float = 1.0
    faulty_motor: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        def bad(what: str, v: object, rule: str) -> ConfigError:
            return ConfigError(f"robustness case {self.name!r}: {what} must be {rule}, got {v!r}")

        for what in SCALE_FACTORS:
            v = getattr(self, what)
            if not (_is_number(v) and math.isfinite(v) and v > 0.0):
                raise bad(what, v, "a positive number")
        for what in ("noise_scale", "turbulence_w20_mps", "air_drag_nspm"):
            v = getattr(self, what)
            if not (_is_number(v) and math.isfinite(v) and v >= 0.0):
                raise bad(what, v, "a number >= 0")
        for what in ("wind_north_mps", "wind_east_mps"):
            v = getattr(self, what)
            if not (_is_number(v) and math.isfinite(v)):
                raise bad(what, v, "a finite number")
        if not (_is_number(self.motor_thrust) and 0.0 < self.motor_thrust <= 1.0):
            raise bad("motor_thrust", self.motor_thrust, "in (0, 1]")
        if self.faulty_motor not in (1, 2, 3, 4) or isinstance(self.faulty_motor, bool):
            raise bad("faulty_motor", self.faulty_motor, "a motor 1..4")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise bad("seed", self.seed, "a whole number >= 0")

    @property
    def inertia_scales(self) -> tuple[float, float, float]:
        """The factors on I_x, I_y, I_z: ``inertia_scale`` times each axis's own."""
        return (self.inertia_scale * self.ixx_scale, self.inertia_scale * self.iyy_scale,
                self.inertia_scale * self.izz_scale)

    @property
    def nonlinear_only(self) -> tuple[str, ...]:
        """The factors set away from nominal that only the nonlinear plant has (instruments,
        wind, motor fault)."""
        return tuple(f for f in NONLINEAR_ONLY if getattr(self, f) != getattr(NOMINAL_CASE, f))

    def factors(self) -> dict[str, float]:
        """Every factor and disturbance by its field name (the name aside), for reports."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "name"}


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


#: The factors of :class:`Case` that scale a positive airframe value (1 = nominal).
SCALE_FACTORS: tuple[str, ...] = ("mass_scale", "inertia_scale", "ixx_scale", "iyy_scale", "izz_scale",
                                  "motor_tau_scale", "thrust_scale", "drag_scale")
#: The fields of :class:`Case` that exist on the nonlinear plant only.
NONLINEAR_ONLY: tuple[str, ...] = ("noise_scale", "wind_north_mps", "wind_east_mps", "turbulence_w20_mps",
                                   "air_drag_nspm", "motor_thrust")
#: The nominal vehicle.
NOMINAL_CASE = Case("nominal")


#: The cases: nominal, mass and inertia ±20 %, motor time constant doubled.
CASES: tuple[Case, ...] = (
    NOMINAL_CASE,
    Case("mass +20%", mass_scale=1.2),
    Case("mass -20%", mass_scale=0.8),
    Case("inertia +20%", inertia_scale=1.2),
    Case("inertia -20%", inertia_scale=0.8),
    Case("motor τ ×2", motor_tau_scale=2.0),
)


def perturbed_airframe(airframe: Airframe, case: Case) -> Airframe:
    """``airframe`` with its mass, inertias, motor time constant and rotor thrust and drag
    factors scaled by ``case``, and its translational drag plus ``case.air_drag_nspm``.

    Raises ConfigError if the result is not a valid airframe (e.g. too heavy to hover).
    """
    sx, sy, sz = case.inertia_scales
    return replace(airframe, mass_kg=airframe.mass_kg * case.mass_scale,
                   ixx_kgm2=airframe.ixx_kgm2 * sx, iyy_kgm2=airframe.iyy_kgm2 * sy,
                   izz_kgm2=airframe.izz_kgm2 * sz,
                   motor_tau_s=airframe.motor_tau_s * case.motor_tau_scale,
                   thrust_factor_b=airframe.thrust_factor_b * case.thrust_scale,
                   drag_factor_d=airframe.drag_factor_d * case.drag_scale,
                   linear_drag_nspm=airframe.linear_drag_nspm + case.air_drag_nspm)


def paper_input_gain(axis: str, case: Case) -> float:
    """Factor on the input gain of the paper plant of ``axis``.

    The rotors' factor over the mass or inertia factor: ``thrust_scale / mass_scale`` on
    z, ``thrust_scale / I`` factor on roll and pitch (their torques are differences of
    thrusts), ``drag_scale / I_z`` factor on yaw (its torque is the rotors' drag).
    """
    if axis not in AXES:
        raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
    if axis == "z":
        return case.thrust_scale / case.mass_scale
    inertia = dict(zip(("roll", "pitch", "yaw"), case.inertia_scales, strict=True))[axis]
    return (case.drag_scale if axis == "yaw" else case.thrust_scale) / inertia


def paper_motor_lag_s(case: Case, airframe: Airframe) -> float:
    """Time constant (s) of the motor lag inserted before a paper plant; 0 = none (ideal motor)."""
    return 0.0 if case.motor_tau_scale == 1.0 else case.motor_tau_scale * airframe.motor_tau_s


def navigation(case: Case) -> NavigationSettings | None:
    """The instruments and filters ``case`` flies on (its ``noise_scale``), or None: the exact state."""
    if case.noise_scale == 0.0:
        return None
    from fcu.estimator import NavigationSettings
    from plant.imu import SensorSettings

    nominal = SensorSettings()
    k = case.noise_scale
    scaled = {f.name: getattr(nominal, f.name) * (1.0 if f.name.endswith("_rate_hz") else k)
              for f in fields(SensorSettings)}
    return NavigationSettings(sensors=SensorSettings(**scaled))


def faults(case: Case) -> tuple[ScheduledFault, ...]:
    """The motor fault of ``case`` from the step on (t = 0), or none."""
    if case.motor_thrust == 1.0:
        return ()
    from fcu.faults import FailureType, FailureUnit, Fault, ScheduledFault

    return (ScheduledFault(0.0, Fault(FailureUnit.MOTOR, FailureType.WRONG, case.faulty_motor,
                                      case.motor_thrust)),)


def wind(case: Case) -> WindSettings | None:
    """The air of ``case`` (steady wind and turbulence), or None: still air."""
    if not (case.wind_north_mps or case.wind_east_mps or case.turbulence_w20_mps):
        return None
    from plant.wind import WindSettings

    return WindSettings(north_mps=case.wind_north_mps, east_mps=case.wind_east_mps,
                        w20_mps=case.turbulence_w20_mps)


def unflyable(case: Case, plant: str) -> str:
    """Why :func:`fly` cannot fly ``case`` on ``plant`` (``paper`` or ``nonlinear``); ``""``: it can.

    The paper plants have no instruments, air or motors.
    """
    if plant == "paper" and case.nonlinear_only:
        return f"{', '.join(case.nonlinear_only)}: on the nonlinear plant only, not on the paper plants"
    return ""


def fly(gains: GainSet, law: Law, axis: str, case: Case, *, dt: float = 1e-3,
        airframe: Airframe | None = None, horizon_s: float = 3.0,
        plants: Mapping[str, AxisPlant] | None = None) -> StepRun:
    """A step of ``law`` on ``axis`` as the firmware flies ``gains``, on its plant perturbed by ``case``.

    Paper plants: :func:`tools.flights.fly_paper` of a unit step, the law designed on the
    nominal plant (of ``plants``, default :func:`plant.linear.paper_plants`; the set's
    prefilter default) flying it with the input gain of :func:`paper_input_gain` and the
    motor lag of :func:`paper_motor_lag_s`; a case with instruments, wind or a motor
    fault raises ConfigError (:func:`unflyable`). Nonlinear plant: :func:`tools.flights.fly_set` (``law`` on
    all four axes with the set's gains, the steps of :data:`tools.flights.STEP_AMPLITUDE`)
    flying :func:`perturbed_airframe` with the case's instruments (:func:`navigation`),
    motor fault (:func:`faults`) and air (:func:`wind`), seeded by its ``seed``, while
    every law, the thrust feed-forward and the mixer keep ``airframe`` (default
    ``plant/data/airframe.yaml``, which also supplies the motor τ). ``dt`` and
    ``horizon_s`` in s.
    """
    from plant.linear import paper_plants  # SciPy: not loaded by --help (see the module's imports)
    from tools import flights

    af = airframe or load_airframe()
    why = unflyable(case, str(gains.plant))
    if why:
        raise ConfigError(f"robustness case {case.name!r}: {why}")
    if gains.plant == "paper":
        plant = (plants or paper_plants())[axis]
        return flights.fly_paper(law, gains.gains(law, axis), plant, prefilter=gains.prefilter, dt=dt,
                                 horizon_s=horizon_s, input_gain=paper_input_gain(axis, case),
                                 motor_lag_s=paper_motor_lag_s(case, af))
    flown, nav, broken, air = perturbed_airframe(af, case), navigation(case), faults(case), wind(case)
    if broken:  # fly_set's flight (the law on all four axes, the set's gains) with the fault
        others = {a: gains.gains(law, a) for a in AXES}
        return flights.fly_nonlinear(law, axis, gains.gains(law, axis), af, dt=dt, horizon_s=horizon_s,
                                     others=others, others_law=law, flown=flown, faults=broken,
                                     seed=case.seed, navigation=nav, wind=air)
    return flights.fly_set(gains, law, axis, af, dt=dt, horizon_s=horizon_s, flown=flown, navigation=nav,
                           seed=case.seed, wind=air)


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


#: Outcomes by axis, law and case name.
Results = dict[str, dict[Law, dict[str, Outcome]]]


@dataclass(frozen=True)
class StepTask:
    """One graded flight: ``law``'s step on ``axis`` of ``gains``' plant perturbed by ``case``.

    Attributes
    ----------
    gains : GainSet
        The set flown (on its plant, :func:`fly`).
    law, axis : Law, str
        What is stepped.
    case : Case
        The vehicle flown.
    dt : float
        Loop period, s.
    spec : StepSpec
        What the step is graded against (its horizon is the run's length).
    airframe : Airframe
        The nominal airframe.
    plants : mapping of axis to AxisPlant, optional
        The nominal paper plants (a paper set; default :func:`plant.linear.paper_plants`).
    """

    gains: GainSet
    law: Law
    axis: str
    case: Case
    dt: float
    spec: StepSpec
    airframe: Airframe
    plants: Mapping[str, AxisPlant] | None = None


def fly_graded(task: StepTask) -> Outcome:
    """Fly ``task`` (:func:`fly`) and grade the step against its spec; a run that diverges, or
    whose vehicle cannot be built, is an :class:`Outcome` with its ``error``."""
    try:
        run = fly(task.gains, task.law, task.axis, task.case, dt=task.dt, airframe=task.airframe,
                  horizon_s=task.spec.horizon_s, plants=task.plants)
        if not np.all(np.isfinite(run.y)):
            raise SimulationError("the response is not finite")
        metrics = step_metrics(run.t_s, run.y, reference=run.reference)
        checks = check_spec(run.t_s, run.y, metrics, task.spec)
    except (EmulatorError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        return Outcome(None, (), f"diverged: {exc}")
    return Outcome(metrics, tuple(c.name for c in checks if not c.passed))


def run_flights(tasks: Sequence[StepTask], dispatch: dispatching.DispatchSettings | None = None, *,
                progress: Callable[[int, int], None] | None = None) -> list[Outcome]:
    """The one runner of graded flights: :func:`fly_graded` of every task, in order.

    ``dispatch`` says where (:func:`tools.dispatch.run_tasks`; default serially, in this
    process); the outcomes do not depend on it. ``progress(done, total)`` as in
    :func:`tools.dispatch.run_tasks`.
    """
    return dispatching.run_tasks(fly_graded, tasks, dispatch or dispatching.DispatchSettings(workers=0),
                                 progress=progress)


def robustness(gains: GainSet, *, cases: Sequence[Case] = CASES, rate_hz: float = 1000.0,
               spec: StepSpec | None = None, airframe: Airframe | None = None,
               report: Callable[[str], None] | None = None,
               dispatch: dispatching.DispatchSettings | None = None) -> Results:
    """Grade every law × axis of ``gains`` under every case, on the set's plant (:func:`run_flights`).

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
        Receives progress lines (:func:`tools.dispatch.progress_lines`: flights done, the
        wall time elapsed and the ETA).
    dispatch : DispatchSettings, optional
        Where the flights run (default serially, in this process).

    Returns
    -------
    dict
        ``{axis: {Law: {case name: Outcome}}}``.
    """
    from plant.linear import paper_plants  # SciPy: not loaded by --help (see the module's imports)

    spec = spec or StepSpec.paper()
    af = airframe or load_airframe()
    plants = paper_plants() if gains.plant == "paper" else None
    tasks = [StepTask(gains, law, axis, case, 1.0 / rate_hz, spec, af, plants)
             for axis in AXES for law in PAPER_ORDER for case in cases]
    outcomes = run_flights(tasks, dispatch, progress=dispatching.progress_lines(report, "flight"))
    out: dict[str, dict[Law, dict[str, Outcome]]] = {}
    for task, outcome in zip(tasks, outcomes, strict=True):
        out.setdefault(task.axis, {}).setdefault(task.law, {})[task.case.name] = outcome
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
    dispatching.add_dispatch_options(p)
    cli.add_progress_options(p, "flights k of 144, elapsed, ETA; the table still on stdout")
    return cli.run("robustness", lambda: _main(p.parse_args(argv)))


def _main(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and 10.0 <= args.rate <= 1e6):
        raise ConfigError(f"--rate must be between 10 and 1e6 Hz, got {args.rate!r}")
    dispatch = dispatching.settings_from_args(args)
    from fcu.gains import load_gain_set  # SciPy: after the arguments are checked

    gains = load_gain_set(args.gains)
    sys.stdout.write(format_table(robustness(gains, rate_hz=args.rate, report=cli.progress_reporter(args),
                                             dispatch=dispatch)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
