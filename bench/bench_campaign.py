"""Benchmark: a Monte-Carlo campaign of 10 000 nonlinear step flights, serially and on local Dask workers.

Usage: ``python bench/bench_campaign.py [--flights 10000] [--sample-draws 40] [--seed 0] [--gains nonlinear]``

The campaign (:func:`tools.campaign.run_campaign`'s flights: the shipped distributions,
every law × axis of the gain set on each drawn vehicle, 1 kHz, the §4 grading) has
``ceil(flights / 24)`` draws. In one run the bench measures

1. the first ``--sample-draws`` vehicles' flights serially, in this process (the baseline),
2. the same flights on 1 local Dask worker and on 2 (each time starting and closing the
   local cluster, as ``fcu-mc`` does): the speed-up 1 → 2 workers (goal >= 1.8x),
3. the whole campaign on 2 local workers, whose first flights must equal the serial ones
   bit for bit (every metric), and its wall time;

then prints what serial would take for the whole campaign (the baseline's rate), and what
a cluster of W such workers would take at the measured parallel efficiency. The speed-up
can only be as good as the machine is idle: the load average is printed with it.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.airframe import load_airframe
from plant.axes import AXES
from tools import campaign as mc
from tools.dispatch import DispatchSettings
from tools.grading import StepSpec
from tools.robustness import run_flights

#: The speed-up from 1 to 2 local workers the bench asks for.
SPEEDUP_GOAL = 1.8


def _timed(tasks: list, settings: DispatchSettings) -> tuple[list, float]:
    t0 = time.perf_counter()
    out = run_flights(tasks, settings)
    return out, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--flights", type=int, default=10_000, help="campaign size, flights (default 10000)")
    ap.add_argument("--sample-draws", type=int, default=40,
                    help="vehicles of the serial / 1-worker / 2-worker comparison (default 40: 960 flights)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gains", default="nonlinear", help="a nonlinear gain set (default nonlinear)")
    args = ap.parse_args(argv)

    gains = load_gain_set(args.gains, "nonlinear")
    laws, per_draw = tuple(Law), len(Law) * len(AXES)
    draws = math.ceil(args.flights / per_draw)
    sample = min(args.sample_draws, draws)
    cases = mc.draw_cases(mc.DEFAULT_DISTRIBUTIONS, draws, args.seed)
    tasks = mc.campaign_tasks(gains, cases, laws, AXES, dt=1e-3, spec=StepSpec.paper(),
                              airframe=load_airframe())
    head = tasks[:sample * per_draw]
    print(f"campaign: {len(tasks)} nonlinear step flights ({draws} vehicles x {len(laws)} laws x "
          f"{len(AXES)} axes), gain set {gains.name}, seed {args.seed}; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")

    serial, t_serial = _timed(head, DispatchSettings(workers=0))
    per_flight = t_serial / len(head)
    print(f"serial, in process: {len(head)} flights in {t_serial:.1f} s ({1e3 * per_flight:.1f} ms a flight)")
    # What starting a cluster costs: its start, each worker's imports and one flight each, and its close.
    start = {w: _timed(head[:w], DispatchSettings(workers=w))[1] for w in (1, 2)}
    one, t_one = _timed(head, DispatchSettings(workers=1))
    two, t_two = _timed(head, DispatchSettings(workers=2))
    speedup = t_one / t_two
    steady = (t_one - start[1]) / (t_two - start[2])
    same = one == serial and two == serial
    print(f"1 local worker: {t_one:.1f} s; 2 local workers: {t_two:.1f} s (cluster start included: "
          f"{start[1]:.1f} s and {start[2]:.1f} s alone); identical to serial: {same}")
    print(f"speed-up 1 -> 2 workers: {speedup:.2f}x (goal >= {SPEEDUP_GOAL}x: "
          f"{'PASS' if speedup >= SPEEDUP_GOAL else 'FAIL'}), {steady:.2f}x without the cluster start; "
          f"serial -> 2 workers {t_serial / t_two:.2f}x; load average now {os.getloadavg()[0]:.2f}")

    full, t_full = _timed(tasks, DispatchSettings(workers=2))
    prefix_same = full[:len(head)] == serial
    passed = sum(o.passed for o in full)
    print(f"whole campaign on 2 local workers: {len(tasks)} flights in {t_full:.0f} s "
          f"({t_full / 60:.1f} min, {1e3 * t_full / len(tasks):.1f} ms a flight); its first {len(head)} "
          f"flights identical to the serial run: {prefix_same}; {passed} of {len(tasks)} pass the §4 spec")
    t_all = per_flight * len(tasks)
    print(f"serially it would take {t_all:.0f} s ({t_all / 60:.1f} min) at the measured "
          f"{1e3 * per_flight:.1f} ms a flight")
    efficiency = steady / 2.0
    one_rate = (t_one - start[1]) / len(head)  # s a flight on one worker
    for w in (8, 32, 128):
        print(f"prediction: {w} workers of this speed at the measured efficiency {efficiency:.2f} a worker "
              f"-> {len(tasks)} flights in ~{start[2] + one_rate * len(tasks) / (w * efficiency):.0f} s "
              f"(the cluster's start as here)")
    return 0 if same and prefix_same else 1


if __name__ == "__main__":
    raise SystemExit(main())
