"""Regenerate the shipped ``nonlinear`` gain set: ``python -m tools.nonlinear_gains --out FILE``.

How the gains are tuned (documented in ``docs/reproduction.md`` and the YAML header):

1. **Start** from pole placement on the per-axis hover linearisation (a double
   integrator ``ÿ = b·u``, b = 1/I or 1/m): closed-loop poles at ``-ω`` with ω = 12
   rad/s (critically damped, fast enough for the §4 envelope: y(0.5 s) ≈ 0.98).
   For the LQR hybrids the outer gains start at what brings the inner LQR loop's
   total angle/rate gains to those values.
2. **Refine** with Nelder–Mead on the full nonlinear plant (eq 36, rotors, mixer, the
   firmware's own law code at the loop rate), minimising the integral of the squared
   error of the normalised step plus a large penalty on every violation of the §4
   envelope tightened by a 0.5 % margin (upper bound 1.005 instead of 1.01, lower
   bounds +0.005), so that the shipped gains pass the paper's spec with room.
3. **Check**: every law × axis is graded against the paper's spec at 1 kHz
   (``tests/fcu/test_nonlinear_gains.py``).

Which gains are tuned: PD (Kp, Kd), PID (Kp, Ki, Kd), and for the LQR family the
diagonal of Q (R = 1) together with the outer gains of P-LQR (Kp), PD-LQR (Kp, Kd) and
PD2-LQR (Kp, Kd1, Kd2). Q must be tuned: with the paper's Q and R
(:data:`PAPER_Q_PHYSICAL`) the LQR alone rises in 0.76 s on roll and fails the
envelope, and P-LQR cannot add damping, so on z it can meet either the overshoot
bound or the rise bound, never both. The derivative filter is
:data:`DERIV_FILTER_RADPS` for every law; the reference prefilter is on.

Step amplitudes (:data:`STEP_AMPLITUDE`): a unit step (1 rad, 1 m) on roll, pitch and
z; 10° on yaw, because a 1 rad yaw step within the envelope is physically impossible
with Table 1's I_z and d (see :func:`yaw_reach_bound`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import scipy.optimize
import yaml

from fcu.controller import QuadController, hover_axis_models
from fcu.gains import AxisGains, GainSet, build_law
from fcu.laws import Law
from fcu.mixer import mix
from fcu.simulate import StepRun, simulate_nonlinear_step
from plant.airframe import Airframe, load_airframe
from plant.errors import EmulatorError
from plant.linear import AXES
from tools.grading import StepSpec

#: The paper's two-state Q (yaw and z rows of Table 4) in the physical state order
#: (y, ẏ): the canonical state of Table 4 lists the derivative first.
PAPER_Q_PHYSICAL: tuple[float, float] = (32.14, 3.8)
DERIV_FILTER_RADPS = 200.0
#: Step graded per axis, rad or m.
STEP_AMPLITUDE: dict[str, float] = {"roll": 1.0, "pitch": 1.0, "yaw": math.radians(10.0), "z": 1.0}
#: What the other axes fly while one is stepped.
HOLD_LAW = Law.PD
OMEGA_RADPS = 12.0
MARGIN = 0.005


def yaw_reach_bound(airframe: Airframe, t_s: float = 0.5) -> float:
    """Largest yaw angle (rad) reachable from rest in ``t_s`` s at full yaw authority.

    The mixer's yaw moment at hover thrust, U4_max (N m), over I_z gives the largest
    yaw acceleration; ``½ α t²`` bounds the angle even without braking. With Table 1
    this is 0.67 rad at 0.5 s, below the 0.9 rad the envelope demands of a 1 rad step.
    """
    u4 = float(mix([airframe.hover_thrust_n, 0.0, 0.0, 10.0], airframe).u_achieved[3])
    return 0.5 * (u4 / airframe.izz_kgm2) * t_s**2


def _start(law: Law, axis: str, af: Airframe) -> list[float]:
    """Initial parameter vector: logs of the positive PD/PID gains and of Q; raw outer gains."""
    b = float(hover_axis_models(af)[axis].b[1, 0])
    w = OMEGA_RADPS
    if law is Law.PD:
        return [math.log(w * w / b), math.log(2.0 * w / b)]
    if law is Law.PID:
        # Poles (s + w)²(s + w/10): the integral's zero sits next to the slow pole,
        # so the slow mode barely shows (little overshoot).
        p = np.poly([-w, -w, -w / 10])
        return [math.log(p[2] / b), math.log(p[3] / b), math.log(p[1] / b)]
    # LQR family: Q = diag(q1, q2), R = 1 on ÿ = b u gives K = (√q1, √(q2 + 2√q1/b));
    # q1 = (w²/b)², q2 = 2w²/b² put both closed-loop poles at -w. Outer gains start at 0.
    lq = [math.log((w * w / b) ** 2), math.log(2.0 * w * w / b**2)]
    return lq + [0.0] * {Law.LQR: 0, Law.P_LQR: 1, Law.PD_LQR: 2, Law.PD2_LQR: 3}[law]


def _gains(law: Law, v: Sequence[float]) -> AxisGains:
    """Gains from a parameter vector of :func:`_start`'s layout (plain floats, for YAML)."""
    v = [float(x) for x in v]
    n = DERIV_FILTER_RADPS
    if law is Law.PD:
        return AxisGains(kp=math.exp(v[0]), kd=math.exp(v[1]), deriv_filter_radps=n)
    if law is Law.PID:
        # Positive gains only: a negative Ki destabilises slowly, beyond the 3 s horizon.
        return AxisGains(kp=math.exp(v[0]), ki=math.exp(v[1]), kd=math.exp(v[2]),
                         deriv_filter_radps=n)
    q = (math.exp(v[0]), math.exp(v[1]))
    if law is Law.LQR:
        return AxisGains(q_diag=q, r=1.0)
    if law is Law.P_LQR:
        return AxisGains(kp=v[2], q_diag=q, r=1.0)
    if law is Law.PD_LQR:
        return AxisGains(kp=v[2], kd=v[3], q_diag=q, r=1.0, deriv_filter_radps=n)
    return AxisGains(kp=v[2], kd1=v[3], kd2=v[4], q_diag=q, r=1.0, deriv_filter_radps=n)


def hold_gains(axis: str, af: Airframe) -> AxisGains:
    """The PD gains the non-stepped axes fly (the PD start point)."""
    return _gains(Law.PD, _start(Law.PD, axis, af))


def fly(law: Law, axis: str, gains: AxisGains, af: Airframe, *, dt: float,
        others: dict[str, AxisGains] | None = None, horizon_s: float = 3.0) -> StepRun:
    """One step of ``law`` on ``axis`` of the nonlinear plant, the other axes held by PD.

    ``others`` gives the other axes' gains (default :func:`hold_gains`); they fly
    :data:`HOLD_LAW`. All laws use the unit-DC prefilter.
    """
    models = hover_axis_models(af)
    laws = {}
    for a in AXES:
        if a == axis:
            laws[a] = build_law(law, gains, models[a], prefilter=True)
        else:
            g = (others or {}).get(a) or hold_gains(a, af)
            laws[a] = build_law(HOLD_LAW, g, models[a], prefilter=True)
    return simulate_nonlinear_step(QuadController(laws, af), axis, dt=dt, horizon_s=horizon_s,
                                   reference=STEP_AMPLITUDE[axis])


def _cost(run: StepRun, spec: StepSpec) -> float:
    y = run.y / run.reference
    t = run.t_s
    if not np.all(np.isfinite(y)):
        return 1e9
    ise = float(np.sum((1.0 - y) ** 2) * (t[1] - t[0]))
    over = np.maximum(y - (spec.upper_bound - MARGIN), 0.0)
    under = np.zeros_like(y)
    for seg in spec.lower_envelope:
        inside = (t > seg.t0_s) & (t < seg.t1_s)
        under[inside] = np.maximum(seg.y_min + MARGIN - y[inside], 0.0) if seg.y_min > 0 else 0.0
    return ise + 1e4 * float(np.sum(over**2) + np.sum(under**2)) * (t[1] - t[0]) * 100


def tune(law: Law, axis: str, af: Airframe, *, dt: float = 2e-3, maxfev: int = 150) -> AxisGains:
    """Tune one law × axis (see the module docstring); deterministic (no randomness)."""
    spec = StepSpec.paper()
    x0 = np.asarray(_start(law, axis, af), dtype=float)

    def cost(v: np.ndarray) -> float:
        try:
            return _cost(fly(law, axis, _gains(law, v.tolist()), af, dt=dt), spec)
        except (EmulatorError, ArithmeticError, ValueError):
            return 1e9  # an unstable or undesignable trial gain is just a bad point

    # Log-parameters move by 0.3 (a factor 1.35); raw outer gains by 0.3 of the
    # pole-placement size of a P, D and D² gain on this axis.
    b = float(hover_axis_models(af)[axis].b[1, 0])
    w = OMEGA_RADPS
    outer = [w * w / b, 2.0 * w / b, 1.0 / b]
    step = np.array([0.3] * 2 + [0.3 * s for s in outer][: x0.size - 2]) if law.uses_lqr \
        else np.full(x0.size, 0.3)
    simplex = np.vstack([x0] + [x0 + np.eye(x0.size)[i] * step[i] for i in range(x0.size)])
    res = scipy.optimize.minimize(cost, x0, method="Nelder-Mead",
                                  options={"maxfev": maxfev, "initial_simplex": simplex,
                                           "xatol": 1e-4, "fatol": 1e-7})
    return _gains(law, res.x)


def main(argv: Sequence[str] | None = None) -> int:
    """Tune all 24 law × axis entries and write the gain-set YAML."""
    p = argparse.ArgumentParser(prog="python -m tools.nonlinear_gains", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="gain-set YAML to write")
    p.add_argument("--maxfev", type=int, default=150, help="cost evaluations per law × axis")
    args = p.parse_args(argv)
    af = load_airframe()
    entries = {}
    for law in Law:
        for axis in AXES:
            entries[law, axis] = replace(tune(law, axis, af, maxfev=args.maxfev), prefilter=None)
            sys.stdout.write(f"{law.label:8s} {axis:5s} {entries[law, axis]}\n")
            sys.stdout.flush()
    gs = GainSet("nonlinear", "nonlinear", True, entries)
    header = ("# Gain set \"nonlinear\": generated by `python -m tools.nonlinear_gains --out "
              "fcu/data/gains_nonlinear.yaml`.\n# Tuning method: see tools/nonlinear_gains.py and "
              "docs/reproduction.md. Do not edit by hand.\n")
    args.out.write_text(header + yaml.safe_dump(gs.to_mapping(), sort_keys=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
