"""Regenerate the shipped ``nonlinear`` gain set with the SLSQP tuner of :mod:`tools.tune`.

::

    python -m tools.nonlinear_gains --out fcu/data/gains_nonlinear.yaml [--seed N] [--starts K]
                                    [--maxiter N] [--margin M]

How the gains are made (documented in ``docs/reproduction.md`` and the YAML header):

1. **Start** (start 0 of the tuner, clipped to the bounds) from pole placement on the
   per-axis hover linearisation (a double integrator ``ÿ = b·u``, b = 1/I or 1/m):
   closed-loop poles at ``-ω`` with ω = :data:`OMEGA_RADPS` (critically damped, fast
   enough for the §4 envelope); see :func:`start_gains`. Starts 1…K−1 are the tuner's
   seeded random perturbations of start 0 (``--starts``, ``--seed``).
2. **Tune** with :func:`tools.tune.tune` (SLSQP under the §4 envelope, the paper's gain
   bounds ±150 with Ki >= 0, :data:`MARGIN` constraint tightening so that the gains
   also hold over MAVLink), each law × axis on the full nonlinear plant (eq 36, rotors,
   mixer, the firmware's own law code at 1 kHz) **flying the same law on all four
   axes, as the firmware does**: the other axes fly their current entries of the set
   being made. The four axes of a law are tuned in turn (roll, pitch, yaw, z) and the
   sweep is repeated (at most :data:`SWEEPS` times) until all four pass together.
3. **Grade** every law × axis as the firmware flies the set (:func:`grade_set`): at the
   tuning steps (:data:`STEP_AMPLITUDE`) and at ``stepcmd``'s default steps
   (:data:`STEPCMD_AMPLITUDE`). The set is written only if every grade passes (else
   exit 1). ``tests/fcu/test_nonlinear_gains.py`` repeats the grades offline and
   ``tests/tools/test_stepcmd_nonlinear.py`` over MAVLink against the running emulator.

Which gains are tuned: PD (Kp, Kd), PID (Kp, Ki, Kd), LQR (log10 of the diagonal of
Q, R = 1), and P-LQR, PD-LQR, PD2-LQR their outer gains together with their own
log10 Q diagonal (``fcu-tune --tune-q``). Q must be tuned: with the paper's Q and R
(:data:`PAPER_Q_PHYSICAL`) the LQR alone rises in 0.76 s on roll and fails the
envelope. The derivative filter is :data:`DERIV_FILTER_RADPS` for every law; the
reference prefilter is on.

Step amplitudes (:data:`STEP_AMPLITUDE`): a unit step (1 rad, 1 m) on roll, pitch and
z; 10° on yaw, because a 1 rad yaw step within the envelope is physically impossible
with Table 1's I_z and d (see :func:`yaw_reach_bound`).

Exit codes: 0 written; 1 an entry infeasible or a grade failed (nothing written);
2 bad usage or input (one line on stderr).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from fcu.gains import AxisGains, GainSet, build_law, load_gain_set
from fcu.laws import GainKind, GainValue, Law
from fcu.mixer import mix
from fcu.profile import hover_axis_models
from fcu.simulate import StepRun, simulate_nonlinear_step
from plant.airframe import Airframe, load_airframe
from plant.errors import ConfigError
from plant.linear import AXES
from tools import cli
from tools import tune as tuner
from tools.grading import StepMetrics, StepSpec, check_spec, step_metrics

#: The paper's two-state Q (yaw and z rows of Table 4) in the physical state order
#: (y, ẏ): the canonical state of Table 4 lists the derivative first.
PAPER_Q_PHYSICAL: tuple[float, float] = (32.14, 3.8)
DERIV_FILTER_RADPS = 200.0
#: Step tuned and graded per axis, rad or m.
STEP_AMPLITUDE: dict[str, float] = {"roll": 1.0, "pitch": 1.0, "yaw": math.radians(10.0), "z": 1.0}
#: ``stepcmd``'s default step per axis (10° on every angle, 1 m on z), rad or m: the set
#: is graded at these too, since that is what ``stepcmd`` flies over MAVLink.
STEPCMD_AMPLITUDE: dict[str, float] = {"roll": math.radians(10.0), "pitch": math.radians(10.0),
                                       "yaw": math.radians(10.0), "z": 1.0}
#: What the other axes fly in :func:`fly` unless told otherwise.
HOLD_LAW = Law.PD
#: Pole-placement bandwidth of the start, rad/s.
OMEGA_RADPS = 12.0
#: The hybrids' outer gains start at this fraction of the PD pole-placement gains.
OUTER_START_FRACTION = 0.1
#: Constraint tightening of the tuner, fraction of the step (0.2 %).
MARGIN = 2e-3
#: Largest number of roll-pitch-yaw-z tuning sweeps per law.
SWEEPS = 2
#: Loop rate the set is tuned and graded at, Hz (the firmware's default).
RATE_HZ = 1000.0


def yaw_reach_bound(airframe: Airframe, t_s: float = 0.5) -> float:
    """Largest yaw angle (rad) reachable from rest in ``t_s`` s at full yaw authority.

    The mixer's yaw moment at hover thrust, U4_max (N m), over I_z gives the largest
    yaw acceleration; ``½ α t²`` bounds the angle even without braking. With Table 1
    this is 0.67 rad at 0.5 s, below the 0.9 rad the envelope demands of a 1 rad step.
    """
    u4 = float(mix([airframe.hover_thrust_n, 0.0, 0.0, 10.0], airframe).u_achieved[3])
    return 0.5 * (u4 / airframe.izz_kgm2) * t_s**2


def start_gains(law: Law, axis: str, af: Airframe) -> AxisGains:
    """Pole-placement start of ``law`` on ``axis`` (step 1 of the module docstring),
    each gain of the law's schema (:attr:`fcu.laws.Law.gains`) set by what it is.

    On ``ÿ = b u``, a loop on the error and its first and second derivatives (gain
    orders 0, 1, 2) with both poles at ``-ω`` has the gains ``ω²/b``, ``2ω/b`` and
    ``1/b`` (N m/rad, N m s/rad, N m s²/rad on the angles; N/m, N s/m, N s²/m on z).
    With an integral (order −1, PID) the poles are ``(s + ω)²(s + ω/10)``, the
    integral's zero next to the slow pole. LQR family: ``Q = diag(q1, q2)``, R = 1 gives
    ``K = (√q1, √(q2 + 2√q1/b))``; ``q1 = (ω²/b)²``, ``q2 = 2ω²/b²`` put both poles at
    ``-ω``; the outer gains (added to the LQR's) start at :data:`OUTER_START_FRACTION`
    of the gains above, so that the tuner, which scales each variable by its start,
    moves them on the axis's scale. Every derivative filter is
    :data:`DERIV_FILTER_RADPS`; no output limit.
    """
    b = float(hover_axis_models(af)[axis].b[1, 0])
    w = OMEGA_RADPS
    by_order: dict[int, float]
    if any(g.order == -1 for g in law.gains):
        p = np.poly([-w, -w, -w / 10])
        by_order = {-1: float(p[3] / b), 0: float(p[2] / b), 1: float(p[1] / b)}
    else:
        f = OUTER_START_FRACTION if law.uses_lqr else 1.0
        by_order = {0: f * w * w / b, 1: f * 2.0 * w / b, 2: f / b}
    by_kind: dict[GainKind, GainValue] = {
        GainKind.FILTER: DERIV_FILTER_RADPS, GainKind.LIMIT: None,
        GainKind.Q_DIAG: ((w * w / b) ** 2, 2.0 * w * w / b**2), GainKind.R: 1.0}
    return AxisGains(law, {g.key: by_kind[g.kind] if g.order is None else by_order[g.order]
                           for g in law.gains})


def start_set(af: Airframe) -> GainSet:
    """All 24 pole-placement starts as a ``nonlinear`` gain set (prefilter on)."""
    return GainSet("nonlinear", "nonlinear", True,
                   {(law, axis): start_gains(law, axis, af) for law in Law for axis in AXES})


def hold_gains(axis: str, af: Airframe) -> AxisGains:
    """The PD gains the non-stepped axes fly by default in :func:`fly` (the PD start)."""
    return start_gains(Law.PD, axis, af)


def fly(law: Law, axis: str, gains: AxisGains, af: Airframe, *, dt: float,
        others: Mapping[str, AxisGains] | None = None, horizon_s: float = 3.0,
        others_law: Law = HOLD_LAW, amplitude: float | None = None) -> StepRun:
    """One step of ``law`` on ``axis`` of the nonlinear plant from hover at 10 m.

    Parameters
    ----------
    law, axis, gains : Law, str, AxisGains
        What is stepped, with which gains.
    af : Airframe
        The vehicle.
    dt : float
        Loop period, s.
    others : mapping of axis to AxisGains, optional
        The other axes' gains, flying ``others_law`` (default :func:`hold_gains`, PD).
    horizon_s : float
        Run length after the step, s.
    others_law : Law
        The law the other axes fly (default :data:`HOLD_LAW`; the firmware flies one
        law on all axes, see :func:`fly_set`).
    amplitude : float, optional
        Step, rad or m (default :data:`STEP_AMPLITUDE` of the axis).

    All laws use the unit-DC prefilter.
    """
    models = hover_axis_models(af)
    laws = {}
    for a in AXES:
        if a == axis:
            laws[a] = build_law(law, gains, models[a], prefilter=True)
        else:
            g = (others or {}).get(a) or hold_gains(a, af)
            laws[a] = build_law(others_law, g, models[a], prefilter=True)
    step = STEP_AMPLITUDE[axis] if amplitude is None else amplitude
    return simulate_nonlinear_step(laws, af, axis, dt=dt, horizon_s=horizon_s, reference=step)


def fly_set(gains: GainSet, law: Law, axis: str, af: Airframe, *, dt: float = 1.0 / RATE_HZ,
            amplitude: float | None = None, horizon_s: float = 3.0) -> StepRun:
    """A step of ``axis`` as the firmware flies ``gains``: ``law`` on all four axes.

    ``dt`` in s, ``amplitude`` in rad or m (default :data:`STEP_AMPLITUDE`), from hover.
    """
    others = {a: gains.gains(law, a) for a in AXES}
    return fly(law, axis, gains.gains(law, axis), af, dt=dt, others=others, others_law=law,
               amplitude=amplitude, horizon_s=horizon_s)


@dataclass(frozen=True)
class Grade:
    """One graded step of :func:`grade_set`.

    Attributes
    ----------
    law, axis : Law, str
    amplitude : float
        The step, rad or m.
    metrics : tools.grading.StepMetrics
    failed : list of (str, str)
        Name and detail of every failed spec line (empty: pass).
    """

    law: Law
    axis: str
    amplitude: float
    metrics: StepMetrics
    failed: list[tuple[str, str]]

    @property
    def passed(self) -> bool:
        """Every spec line passed."""
        return not self.failed


def grade_set(gains: GainSet, af: Airframe, *, laws: Sequence[Law] = tuple(Law),
              amplitudes: Sequence[Mapping[str, float]] = (STEP_AMPLITUDE, STEPCMD_AMPLITUDE),
              spec: StepSpec | None = None, dt: float = 1.0 / RATE_HZ) -> list[Grade]:
    """Grade ``laws`` × every axis of ``gains`` against ``spec`` (default the paper's).

    Each law flies all four axes (:func:`fly_set`) at each amplitude map (rad or m per
    axis) at period ``dt`` s; the exact :func:`tools.grading.check_spec` on every sample.
    """
    spec = spec or StepSpec.paper()
    out = []
    for amps in amplitudes:
        for law in laws:
            for axis in AXES:
                run = fly_set(gains, law, axis, af, dt=dt, amplitude=amps[axis], horizon_s=spec.horizon_s)
                m = step_metrics(run.t_s, run.y, reference=run.reference)
                failed = [(c.name, c.detail) for c in check_spec(run.t_s, run.y, m, spec) if not c.passed]
                out.append(Grade(law, axis, amps[axis], m, failed))
    return out


def tune_entry(law: Law, axis: str, entries: Mapping[str, AxisGains], af: Airframe, *,
               seed: int = 0, starts: int = 1, maxiter: int = 30, margin: float = MARGIN,
               report: Callable[[str], None] | None = None) -> tuner.TuneResult:
    """SLSQP-tune ``law`` on ``axis`` from ``entries[axis]``, the other axes flying ``entries``.

    Builds the problem with :func:`tools.tune.build_problem` (paper gain bounds, log10 Q
    tuned for every LQR-family law, ``margin`` as a fraction of the step) and replaces
    its flight by :func:`fly` with the other axes on the same law (the firmware's
    configuration). Returns the :class:`tools.tune.TuneResult`.
    """
    base = start_set(af)
    start = replace(base, entries=dict(base.entries) | {(law, a): entries[a] for a in AXES})
    spec = StepSpec.paper()
    problem = tuner.build_problem(plant="nonlinear", axis=axis, law=law, gains=start, spec=spec,
                                  bounds=tuner.gain_bounds("paper"), rate_hz=RATE_HZ,
                                  tune_q=law.uses_lqr, margin=margin)
    dt = 1.0 / RATE_HZ
    others = dict(entries)

    def fly_firmware(entry: AxisGains) -> StepRun:
        return fly(law, axis, entry, af, dt=dt, others=others, others_law=law, horizon_s=spec.horizon_s)

    # Ki >= 0: a negative integral gain leaves a slow real pole in the right half plane
    # (near -Ki/Kp rad/s), invisible within the 3 s horizon but unstable in flight.
    integral = [g.name for g in law.gains if g.order == -1]
    lower = np.where(np.isin(problem.names, integral), np.maximum(problem.lower, 0.0), problem.lower)
    problem = replace(problem, fly=fly_firmware, lower=lower)
    return tuner.tune(problem, starts=starts, seed=seed, maxiter=maxiter, report=report)


def tune_set(af: Airframe, *, seed: int = 0, starts: int = 1, maxiter: int = 30, margin: float = MARGIN,
             laws: Sequence[Law] = tuple(Law), report: Callable[[str], None] | None = None
             ) -> tuple[GainSet, list[str]]:
    """Tune ``laws`` on all four axes (step 2 of the module docstring).

    Returns the gain set (pole-placement starts for laws not tuned) and the list of
    ``"LAW axis: why"`` problems (empty when every entry is feasible).
    """
    say = report or (lambda line: None)
    entries = dict(start_set(af).entries)
    problems: list[str] = []
    for law in laws:
        current = {a: entries[law, a] for a in AXES}
        for sweep in range(1, SWEEPS + 1):
            infeasible = []
            for axis in AXES:
                say(f"{law.label} {axis}: sweep {sweep}")
                result = tune_entry(law, axis, current, af, seed=seed, starts=starts, maxiter=maxiter,
                                    margin=margin, report=say)
                current[axis] = replace(result.best.entry, prefilter=None)
                if not result.feasible:
                    infeasible.append(axis)
            trial = GainSet("nonlinear", "nonlinear", True, entries | {(law, a): current[a] for a in AXES})
            fails = [g for g in grade_set(trial, af, laws=[law]) if not g.passed]
            say(f"{law.label}: sweep {sweep}: {len(infeasible)} infeasible, {len(fails)} failed grade(s)")
            if not infeasible and not fails:
                break
        entries.update({(law, a): current[a] for a in AXES})
        problems += [f"{law.label} {a}: infeasible" for a in infeasible]
        problems += [f"{g.law.label} {g.axis} at {g.amplitude:g}: {g.failed[0][0]}" for g in fails]
    return GainSet("nonlinear", "nonlinear", True, entries), problems


#: The tool's name in messages.
PROG = "python -m tools.nonlinear_gains"


def main(argv: Sequence[str] | None = None) -> int:
    """Tune all 24 law × axis entries and write the gain-set YAML (see the module docstring)."""
    return cli.run(PROG, lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    p = cli.Parser(prog=PROG, description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="gain-set YAML to write")
    p.add_argument("--seed", type=int, default=0, help="seed of the tuner's random starts (default 0)")
    p.add_argument("--starts", type=int, default=1, metavar="K", help="tuner starts per entry (default 1)")
    p.add_argument("--maxiter", type=int, default=30, help="SLSQP iterations per start (default 30)")
    p.add_argument("--margin", type=float, default=MARGIN,
                   help=f"constraint tightening, fraction of the step (default {MARGIN:g})")
    args = p.parse_args(argv)
    if args.starts < 1 or args.maxiter < 1:
        raise ConfigError("--starts and --maxiter must be >= 1")
    if not (math.isfinite(args.margin) and 0.0 <= args.margin < 0.01):
        raise ConfigError(f"--margin must be in [0, 0.01), got {args.margin!r}")
    if not args.out.parent.is_dir():
        raise ConfigError(f"--out: no directory {args.out.parent}")

    def say(line: str) -> None:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()

    af = load_airframe()
    gains, problems = tune_set(af, seed=args.seed, starts=args.starts, maxiter=args.maxiter,
                               margin=args.margin, report=say)
    if problems:
        say(f"not writing {args.out}: " + "; ".join(problems))
        return 1
    command = (f"python -m tools.nonlinear_gains --out {args.out} --seed {args.seed} "
               f"--starts {args.starts} --maxiter {args.maxiter} --margin {args.margin:g}")
    header = (f"# Gain set \"nonlinear\": generated by `{command}`\n"
              "# (the SLSQP tuner of tools/tune.py from pole-placement starts; method:\n"
              "# tools/nonlinear_gains.py, docs/reproduction.md). Do not edit by hand.\n")
    args.out.write_text(header + yaml.safe_dump(gains.to_mapping(), sort_keys=False), encoding="utf-8")
    loaded = load_gain_set(args.out if "/" in str(args.out) else f"./{args.out}")
    if dict(loaded.entries) != dict(gains.entries):
        raise ConfigError(f"{args.out}: the written gain set does not load back identically")
    say(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
