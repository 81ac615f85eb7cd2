"""Benchmark: wall time and evaluations of ``fcu-tune`` per law × axis on the paper plants.

Usage: ``python bench/bench_tune.py [--all] [--starts K] [--maxiter N] [--seed N]
[--tune-q] [--prefilter]``; ``--all --starts 8 --seed 1 --tune-q --prefilter`` times the
run that produced the shipped ``tuned`` set.

For each law × axis (a representative handful by default, all 24 with ``--all``) it
runs :func:`tools.tune.tune` from the shipped ``paper`` gains under the paper's §4 spec
at 1 kHz and prints the wall time, the number of closed-loop simulations, whether the
result is feasible, and the wall time divided by the baseline: the median time of one
closed-loop 3 s step simulation of the same law × axis, measured in the same run. The
ratio is thus "evaluations-equivalent"; it exceeds the evaluation count by the SLSQP
and grading overhead.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.linear import AXES
from tools import tune as tn
from tools.grading import StepSpec

#: The default combinations: one per law, spread over the axes.
REPRESENTATIVE: tuple[tuple[Law, str], ...] = (
    (Law.PD, "z"), (Law.PID, "pitch"), (Law.LQR, "roll"), (Law.P_LQR, "yaw"),
    (Law.PD_LQR, "pitch"), (Law.PD2_LQR, "z"))


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--all", action="store_true", help="all 24 law × axis combinations")
    ap.add_argument("--starts", type=int, default=1)
    ap.add_argument("--maxiter", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=5, help="baseline simulations per combination")
    ap.add_argument("--tune-q", action="store_true", help="hybrids tune Q too (as for the tuned set)")
    ap.add_argument("--prefilter", action="store_true", help="start with the unit-DC prefilter on")
    args = ap.parse_args()
    gains = load_gain_set("paper")
    if args.prefilter:
        gains = replace(gains, prefilter=True)
    spec = StepSpec.paper()
    bounds = tn.gain_bounds()
    combos = [(law, axis) for law in Law for axis in AXES] if args.all else list(REPRESENTATIVE)
    print(f"{'law':8s} {'axis':5s} {'wall s':>8s} {'evals':>6s} {'1 sim ms':>9s} "
          f"{'wall/sim':>9s}  result")
    total = 0.0
    for law, axis in combos:
        problem = tn.build_problem(plant="paper", axis=axis, law=law, gains=gains, spec=spec,
                                   bounds=bounds, tune_q=args.tune_q)
        sims = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            problem.fly(problem.start)
            sims.append(time.perf_counter() - t0)
        sim = statistics.median(sims)
        result = tn.tune(problem, starts=args.starts, seed=args.seed, maxiter=args.maxiter,
                         report=lambda _line: None)
        total += result.wall_s
        verdict = "feasible" if result.feasible else (
            "infeasible: " + (result.best.violation.describe() if result.best.violation else "?"))
        print(f"{law.label:8s} {axis:5s} {result.wall_s:8.2f} {result.evaluations:6d} "
              f"{1e3 * sim:9.2f} {result.wall_s / sim:9.1f}  {verdict}", flush=True)
    print(f"total tuning wall time {total:.1f} s for {len(combos)} combination(s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
