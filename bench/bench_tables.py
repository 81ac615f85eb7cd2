"""Benchmark: time to produce Tables 8–12 vs python-control's ``step_response`` on the same loops.

Usage: ``python bench/bench_tables.py [--repeat N]``. Prints the median wall time of
``tools.paper_tables.run_all`` + formatting (the 24 law × axis runs at 1 kHz, graded)
and of ``control.step_response`` on the same 24 closed loops — continuous-time, the
derivative filter as ``N s/(s+N)``, on the same 3001-sample grid — measured in the same
run, and their ratio, against the target: ratio ≤ 3 and under 1 s.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import control
import numpy as np

from fcu.gains import build_law, load_gain_set
from fcu.laws import GainKind, Law
from plant.linear import AXES, AxisPlant, paper_plants
from tools import paper_tables


def closed_loop(law: Law, axis: str, plant: AxisPlant) -> control.StateSpace:
    """The continuous-time r → y closed loop of one law on one paper plant."""
    built = build_law(law, load_gain_set("paper").gains(law, axis), plant)
    g = load_gain_set("paper").gains(law, axis)
    n = g.of_kind(GainKind.FILTER)
    d = control.tf([n, 0], [1, n]) if n else control.tf([1, 0], [1e-6, 1])
    s_int = control.tf([1], [1, 0])
    k = np.asarray(getattr(built, "k", np.zeros(plant.order)), dtype=float).reshape(1, -1)
    p = control.ss(plant.a - plant.b @ k, plant.b, plant.c, 0)
    # The gains on the error, its integral and the first and second derivatives.
    k0, k_int, k1, k2 = (g.by_order(order) for order in (0, -1, 1, 2))
    if law is Law.PID:
        c_r = k0 + k_int * s_int
        c_y = k0 + k_int * s_int + k1 * d
    elif law is Law.PD:
        c_r, c_y = control.tf([k0], [1]), k0 + k1 * d
    else:
        c_r = control.tf([1.0 + k0], [1])
        c_y = k0 + k1 * d + k2 * d * d
    return control.ss(control.feedback(p, c_y) * c_r)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    gains = load_gain_set("paper")
    plants = paper_plants()
    loops = [closed_loop(law, axis, plants[axis]) for axis in AXES for law in paper_tables.PAPER_ORDER]
    t = np.arange(3001) * 1e-3

    ours, base = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        results = paper_tables.run_all(gains, rate_hz=1000.0)
        paper_tables.format_tables(results)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for sys_ in loops:
            control.step_response(sys_, t)
        base.append(time.perf_counter() - t0)
    o, b = statistics.median(ours), statistics.median(base)
    # The baseline must be the same loops: compare the outputs at the sample instants.
    worst = 0.0
    cells = [results[axis][law] for axis in AXES for law in paper_tables.PAPER_ORDER]
    for sys_, cell in zip(loops, cells, strict=True):
        _, y = control.step_response(sys_, t)
        worst = max(worst, float(np.max(np.abs(y - cell.run.y)) / max(1.0, float(np.max(np.abs(y))))))
    print(f"same loops: largest |y_ours - y_step_response| = {worst:.2e} (relative to the peak; "
          f"discrete 1 kHz loop vs continuous)")
    print(f"tables (24 runs at 1 kHz, graded, formatted): {o:.3f} s (median of {args.repeat})")
    print(f"control.step_response, same 24 closed loops, 3001 samples: {b:.3f} s")
    print(f"ratio ours / step_response: {o / b:.2f}  (target <= 3, and ours < 1 s)")
    ok = o / b <= 3.0 and o < 1.0
    print("target met" if ok else "target NOT met")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
