"""Regenerate the shipped ``nonlinear`` gain set with the SLSQP tuner of :mod:`tools.tune`.

::

    python -m tools.nonlinear_gains --out fcu/data/gains_nonlinear.yaml [--seed N] [--starts K]
                                    [--maxiter N] [--margin M]

How the gains are made (documented in ``docs/reproduction.md`` and the YAML header):

1. **Start** (start 0 of the tuner, clipped to the bounds) from pole placement on the
   per-axis hover linearisation (a double integrator ``ÿ = b·u``, b = 1/I or 1/m):
   closed-loop poles at ``-ω`` with ω = :data:`tools.flights.OMEGA_RADPS` (critically
   damped, fast enough for the §4 envelope); see :func:`tools.flights.start_gains`.
   Starts 1…K−1 are the tuner's seeded random perturbations of start 0 (``--starts``,
   ``--seed``).
2. **Tune** with :func:`tools.tune.tune` (SLSQP under the §4 envelope, the paper's gain
   bounds ±150 with integral gains >= 0, :data:`MARGIN` constraint tightening so that
   the gains also hold over MAVLink), each law × axis on the full nonlinear plant (eq 36, rotors,
   mixer, the firmware's own law code at 1 kHz) **flying the same law on all four
   axes, as the firmware does**: the other axes fly their current entries of the set
   being made. The four axes of a law are tuned in turn (roll, pitch, yaw, z) and the
   sweep is repeated (at most :data:`SWEEPS` times) until all four pass together.
3. **Grade** every law × axis as the firmware flies the set (:func:`grade_set`): at the
   tuning steps (:data:`tools.flights.STEP_AMPLITUDE`) and at ``stepcmd``'s default steps
   (:data:`STEPCMD_AMPLITUDE`). The set is written only if every grade passes (else
   exit 1). ``tests/fcu/test_nonlinear_gains.py`` repeats the grades offline and
   ``tests/tools/test_stepcmd_nonlinear.py`` over MAVLink against the running emulator.

Which gains are tuned (:func:`tools.tune.decision_variables`, from each law's gain
schema): the scalar gains of PD, PID and the hybrids' outer loops, LQR's log10 Q
diagonal (R = 1), and with them the hybrids' own log10 Q diagonal (``fcu-tune
--tune-q``). Q must be tuned: with the paper's Q and R
(:data:`PAPER_Q_PHYSICAL`) the LQR alone rises in 0.76 s on roll and fails the
envelope. The derivative filter is :data:`tools.flights.DERIV_FILTER_RADPS` for every
law; the reference prefilter is on.

Step amplitudes (:data:`tools.flights.STEP_AMPLITUDE`): a unit step (1 rad, 1 m) on roll, pitch and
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

from fcu.gains import AxisGains, GainSet, load_gain_set
from fcu.laws import Law
from fcu.mixer import mix
from plant.airframe import Airframe, load_airframe
from plant.axes import AXES, Axis, PlantKind
from plant.errors import ConfigError
from tools import cli
from tools import tune as tuner
from tools.flights import STEP_AMPLITUDE, fly_set, start_set
from tools.grading import StepMetrics, StepSpec, check_spec, step_metrics

#: The paper's two-state Q (yaw and z rows of Table 4) in the physical state order
#: (y, ẏ): the canonical state of Table 4 lists the derivative first.
PAPER_Q_PHYSICAL: tuple[float, float] = (32.14, 3.8)
#: ``stepcmd``'s default step per axis (10° on every angle, 1 m on z), rad or m: the set
#: is graded at these too, since that is what ``stepcmd`` flies over MAVLink.
STEPCMD_AMPLITUDE: dict[str, float] = {"roll": math.radians(10.0), "pitch": math.radians(10.0),
                                       "yaw": math.radians(10.0), "z": 1.0}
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

    Each law flies all four axes (:func:`tools.flights.fly_set`) at each amplitude map (rad or m per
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


def tune_entry(law: Law, axis: str, entries: Mapping[Axis, AxisGains], af: Airframe, *,
               seed: int = 0, starts: int = 1, maxiter: int = 30, margin: float = MARGIN,
               report: Callable[[str], None] | None = None) -> tuner.TuneResult:
    """SLSQP-tune ``law`` on ``axis`` from ``entries[axis]``, the other axes flying ``entries``.

    Builds the problem with :func:`tools.tune.build_problem` (paper gain bounds, log10 Q
    tuned for every LQR-family law, ``margin`` as a fraction of the step, integral gains
    >= 0), whose flight has the other axes on the same law with ``entries`` (the
    firmware's configuration, :func:`tools.flights.trial`). Returns the
    :class:`tools.tune.TuneResult`.
    """
    base = start_set(af)
    start = replace(base, entries=dict(base.entries) | {(law, a): entries[a] for a in AXES})
    spec = StepSpec.paper()
    problem = tuner.build_problem(plant="nonlinear", axis=axis, law=law, gains=start, spec=spec,
                                  bounds=tuner.gain_bounds("paper"), rate_hz=RATE_HZ,
                                  tune_q=law.uses_lqr, margin=margin)
    # Integral gain >= 0: a negative one leaves a slow real pole in the right half plane
    # (near minus integral over proportional gain, rad/s), invisible within the 3 s
    # horizon but unstable in flight.
    integral = [g.name for g in law.gains if g.order == -1]
    lower = np.where(np.isin(problem.names, integral), np.maximum(problem.lower, 0.0), problem.lower)
    problem = replace(problem, lower=lower)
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
            trial = GainSet("nonlinear", PlantKind.NONLINEAR, True,
                            entries | {(law, a): current[a] for a in AXES})
            fails = [g for g in grade_set(trial, af, laws=[law]) if not g.passed]
            say(f"{law.label}: sweep {sweep}: {len(infeasible)} infeasible, {len(fails)} failed grade(s)")
            if not infeasible and not fails:
                break
        entries.update({(law, a): current[a] for a in AXES})
        problems += [f"{law.label} {a}: infeasible" for a in infeasible]
        problems += [f"{g.law.label} {g.axis} at {g.amplitude:g}: {g.failed[0][0]}" for g in fails]
    return GainSet("nonlinear", PlantKind.NONLINEAR, True, entries), problems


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
