"""Benchmark: a Monte-Carlo campaign of 10 000 nonlinear step flights, serially and on local Dask workers.

Usage: ``python bench/bench_campaign.py [--flights 10000] [--sample-draws 20] [--rounds 3] [--seed 0]
[--gains nonlinear]``

The campaign (:func:`tools.campaign.run_campaign`'s flights: the shipped distributions,
every law × axis of the gain set on each drawn vehicle, 1 kHz, the §4 grading) has
``ceil(flights / 24)`` draws. In one run the bench measures

1. the first ``--sample-draws`` vehicles' flights (the sample) serially, in this process
   (the baseline);
2. the sample on 1 local Dask worker and on 2, each on a cluster started once and warmed
   up (:class:`tools.dispatch.Session`), alternately for ``--rounds`` rounds: the speed-up
   1 → 2 workers is the ratio of the best rounds (goal >= 1.8x), the one a campaign sees
   once its cluster is up; the cluster's start (the first batch on a new cluster minus a
   warm one) is printed apart. Its baseline, measured in each round too: the machine's own
   ceiling, two plain processes (no Dask) against one flying the same sample (2x on an
   idle 2-core machine whose cores do not slow each other down, less when other jobs hold
   the cores), and the CPU the workers' flights got (their CPU time over the wall time);
3. the whole campaign as ``fcu-mc`` runs it (a cluster of 2 local workers started for it
   and closed), whose first flights must equal the serial ones bit for bit (every metric),
   and its wall time;

then prints what serial would take for the whole campaign (the baseline's rate), and what
a cluster of W such workers would take at the measured parallel efficiency. The speed-up
can only be as good as the machine is idle: the load average is printed with it.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.airframe import load_airframe
from plant.axes import AXES
from tools import campaign as mc
from tools.dispatch import DispatchSettings, Session
from tools.grading import StepSpec
from tools.robustness import Outcome, StepTask, fly_graded, run_flights

#: The speed-up from 1 to 2 local workers the bench asks for.
SPEEDUP_GOAL = 1.8


def _timed(tasks: list, settings: DispatchSettings) -> tuple[list, float]:
    t0 = time.perf_counter()
    out = run_flights(tasks, settings)
    return out, time.perf_counter() - t0


def _fly_all(tasks: list[StepTask]) -> int:
    """Fly ``tasks`` one after another in this process (a plain process's share of the ceiling)."""
    return sum(fly_graded(t).passed for t in tasks)


def _ceiling(pool: ProcessPoolExecutor, tasks: list[StepTask]) -> float:
    """How much faster two plain processes fly ``tasks`` (half each) than one process flies them all:
    the machine's own two-process speed-up on the campaign's work, without Dask (ideal 2)."""
    half = len(tasks) // 2
    t0 = time.perf_counter()
    list(pool.map(_fly_all, [tasks[:half]], chunksize=1))
    list(pool.map(_fly_all, [tasks[half:]], chunksize=1))
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    list(pool.map(_fly_all, [tasks[:half], tasks[half:]], chunksize=1))
    return one / (time.perf_counter() - t0)


def _cpu_timed(task: StepTask) -> tuple[Outcome, float]:
    """A flight and the CPU time (s) its process spent on it."""
    t0 = time.process_time()
    return fly_graded(task), time.process_time() - t0


def _timed_in(session: Session, tasks: list) -> tuple[list, float, float]:
    """The outcomes, the wall time (s) and the CPU time the workers spent on the flights (s)."""
    t0 = time.perf_counter()
    out = session.run(_cpu_timed, tasks)
    return [o for o, _ in out], time.perf_counter() - t0, sum(c for _, c in out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--flights", type=int, default=10_000, help="campaign size, flights (default 10000)")
    ap.add_argument("--sample-draws", type=int, default=20,
                    help="vehicles of the serial / 1-worker / 2-worker comparison (default 20: 480 flights)")
    ap.add_argument("--rounds", type=int, default=3, help="alternate 1- and 2-worker rounds (default 3)")
    ap.add_argument("--serial-full", action="store_true",
                    help="also fly the whole campaign serially and compare every flight (long)")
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
    times: dict[int, list[float]] = {1: [], 2: []}
    cpu: dict[int, list[float]] = {1: [], 2: []}
    same = True
    start: dict[int, float] = {}
    with contextlib.ExitStack() as stack:
        sessions: dict[int, Session] = {}
        for w in (1, 2):
            t0 = time.perf_counter()
            sessions[w] = stack.enter_context(Session(DispatchSettings(workers=w)))
            start[w] = time.perf_counter() - t0
        cold = {w: _timed_in(s, head[:2 * w])[1] for w, s in sessions.items()}  # the workers' imports
        warm = {w: _timed_in(s, head[:2 * w])[1] for w, s in sessions.items()}
        start = {w: start[w] + max(0.0, cold[w] - warm[w]) for w in start}
        # Spawned, as Dask's workers are (a fork would copy this process's Dask threads).
        spawn = multiprocessing.get_context("spawn")
        pool = stack.enter_context(ProcessPoolExecutor(max_workers=2, mp_context=spawn))
        list(pool.map(_fly_all, [head[:2], head[2:4]], chunksize=1))  # both processes' imports
        ceilings = []
        for _ in range(max(1, args.rounds)):
            ceilings.append(_ceiling(pool, head))
            for w, s in sessions.items():
                out, t, c = _timed_in(s, head)
                times[w].append(t)
                cpu[w].append(c)
                same = same and out == serial
    t_one, t_two = min(times[1]), min(times[2])
    cores = {w: cpu[w][times[w].index(min(times[w]))] / min(times[w]) for w in (1, 2)}
    speedup = t_one / t_two
    ratios = sorted(a / b for a, b in zip(times[1], times[2], strict=True))
    print(f"1 local worker: {t_one:.1f} s, 2 local workers: {t_two:.1f} s (best of {len(times[1])} alternate "
          f"rounds on warm clusters; all rounds {', '.join(f'{t:.1f}' for t in times[1])} and "
          f"{', '.join(f'{t:.1f}' for t in times[2])} s); identical to serial: {same}")
    print(f"speed-up 1 -> 2 workers: {speedup:.2f}x (goal >= {SPEEDUP_GOAL}x: "
          f"{'PASS' if speedup >= SPEEDUP_GOAL else 'FAIL'}; "
          f"round by round {ratios[0]:.2f}-{ratios[-1]:.2f}x); "
          f"serial -> 2 workers {t_serial / t_two:.2f}x; starting a cluster (and the workers' imports) "
          f"takes {start[1]:.1f} s (1 worker), {start[2]:.1f} s (2); "
          f"load average now {os.getloadavg()[0]:.2f}")
    per_cpu = {w: 1e3 * sum(cpu[w]) / (len(head) * len(cpu[w])) for w in (1, 2)}
    ceiling = max(ceilings)
    print(f"the machine's own ceiling in the same rounds (two plain processes against one flying the same "
          f"{len(head)} flights, no Dask): best {ceiling:.2f}x, "
          f"rounds {', '.join(f'{c:.2f}' for c in ceilings)}; "
          f"the 2-worker speed-up is {speedup / ceiling:.0%} of it")
    print(f"CPU the flights got (their CPU time over the wall time, best rounds): 1 worker {cores[1]:.2f} "
          f"of a core, 2 workers {cores[2]:.2f} cores; CPU a flight {per_cpu[1]:.1f} and {per_cpu[2]:.1f} ms "
          f"(a speed-up below 2x with fewer than 2 cores is the machine's load, not the dispatch)")

    full, t_full = _timed(tasks, DispatchSettings(workers=2))
    prefix_same = full[:len(head)] == serial
    passed = sum(o.passed for o in full)
    print(f"whole campaign on 2 local workers: {len(tasks)} flights in {t_full:.0f} s "
          f"({t_full / 60:.1f} min, {1e3 * t_full / len(tasks):.1f} ms a flight); its first {len(head)} "
          f"flights identical to the serial run: {prefix_same}; {passed} of {len(tasks)} pass the §4 spec")
    t_all = per_flight * len(tasks)
    print(f"serially it would take {t_all:.0f} s ({t_all / 60:.1f} min) at the measured "
          f"{1e3 * per_flight:.1f} ms a flight")
    if args.serial_full:
        whole, t_whole = _timed(tasks, DispatchSettings(workers=0))
        prefix_same = prefix_same and whole == full
        print(f"whole campaign serially: {t_whole:.0f} s ({t_whole / 60:.1f} min); every flight identical to "
              f"the 2-worker run: {whole == full}; serial / 2 workers {t_whole / t_full:.2f}x; "
              f"load average now {os.getloadavg()[0]:.2f}")
    efficiency = speedup / 2.0
    one_rate = t_one / len(head)  # s a flight on one warm worker
    for w in (8, 32, 128):
        print(f"prediction: {w} workers of this speed at the measured efficiency {efficiency:.2f} a worker "
              f"-> {len(tasks)} flights in ~{one_rate * len(tasks) / (w * efficiency):.0f} s "
              f"once the cluster is up")
    return 0 if same and prefix_same else 1


if __name__ == "__main__":
    raise SystemExit(main())
