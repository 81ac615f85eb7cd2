"""Benchmark the offline rig's speed on one core, beside the emulator's lockstep speed.

Usage::

    python bench/bench_rig.py [--seconds 3] [--repeats 5] [--lockstep-s 10] [--lockstep-repeats 3]
                              [--no-send-process]

1. The offline rig (:func:`fcu.rig.fly`, through :mod:`tools.flights` as the tuner, the
   robustness study and the campaigns fly it): a step of ``--seconds`` simulated seconds at
   1 kHz, each flight a whole call (the laws designed, the vehicle built, flown and its arrays
   recorded), in one process (one core):

   * ``nonlinear``: :func:`tools.flights.fly_set` of the shipped ``nonlinear`` set, each law
     on all four axes, a roll step from hover (the quadcopter of eq 36, its rotors and mixer);
   * ``paper``: :func:`tools.flights.fly_paper` of the ``paper`` set, each law's roll step on
     its paper plant (eq 44-47).

   A nonlinear flight also flies the settling hover before its step (2 s,
   :data:`fcu.simulate.SETTLE_S`), which counts in its simulated seconds.
   Printed: simulated seconds per second as a ratio to real time, best and median of
   ``--repeats`` rounds (a round flies every law once, the plants interleaved), per law,
   per second of this process's CPU time (the work of one core) and of wall time (which on
   a shared host also counts the time other jobs hold the core). Target: every law's
   nonlinear flight >= 100x real time on one core, judged on its best round's CPU time (a
   shared host only ever slows a run, as :func:`bench.bench_loop.lockstep` says). Which
   plant step ran is printed first (:mod:`plant.kernel`): :mod:`plant.quadstep` as the
   install compiled it, or its source (no compiler at install, or the source edited since);
   with the compiled one, the nonlinear flights are also flown, interleaved, with the step
   run from its source, for the ratio (the figure of an install without a compiler).
2. In the same run, the emulator's lockstep figure on both plants with telemetry on
   (:func:`bench.bench_loop.lockstep`: the firmware's whole loop, the ground link included).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.bench_loop import lockstep
from fcu.gains import default_gain_set
from fcu.laws import Law
from fcu.simulate import SETTLE_S
from plant import kernel, quadcopter
from plant.airframe import load_airframe
from plant.linear import paper_plants
from tools import flights

#: Loop period of the flights, s (the firmware's 1 kHz).
DT = 1e-3
#: The nonlinear rig's target, simulated seconds per wall second.
TARGET_NONLINEAR = 100.0
#: The flights timed: the nonlinear rig, the same with the plant step from its source (only
#: when a compiled one was imported), the paper rig.
NONLINEAR, SOURCE_STEP, PAPER = "nonlinear", "nonlinear, step from source", "paper"


@contextlib.contextmanager
def source_step(on: bool) -> Iterator[None]:
    """With ``on``, the plant steps with :mod:`plant.quadstep`'s functions run from its source."""
    if not on:
        yield
        return
    module = kernel.source_module()
    imported = quadcopter.still_air_step, quadcopter.air_step
    quadcopter.still_air_step, quadcopter.air_step = module.still_air_step, module.air_step
    try:
        yield
    finally:
        quadcopter.still_air_step, quadcopter.air_step = imported


def flight(plant: str, law: Law, seconds: float) -> Callable[[], object]:
    """The rig flight of ``law`` timed on ``plant``: a roll step of ``seconds`` s (module docstring)."""
    af = load_airframe()
    if plant != PAPER:
        gains = default_gain_set("nonlinear")
        with_source = plant == SOURCE_STEP

        def nonlinear() -> object:
            with source_step(with_source):
                return flights.fly_set(gains, law, "roll", af, dt=DT, horizon_s=seconds)
        return nonlinear
    gains = default_gain_set("paper")
    entry, model = gains.gains(law, "roll"), paper_plants()["roll"]
    return lambda: flights.fly_paper(law, entry, model, prefilter=gains.prefilter, dt=DT, horizon_s=seconds)


Rates = dict[tuple[str, Law], list[float]]


def flown_s(plant: str, seconds: float) -> float:
    """The simulated seconds a flight of ``plant`` flies for a step of ``seconds``: on the
    nonlinear plant the settling hover before the step too (:data:`fcu.simulate.SETTLE_S`)."""
    return seconds + (SETTLE_S if plant != PAPER else 0.0)


def rig_rates(plants: tuple[str, ...], seconds: float, repeats: int) -> tuple[Rates, Rates]:
    """Simulated seconds per CPU second of this process and per wall second of each plant's and
    law's flight, one per round."""
    runs = {(plant, law): flight(plant, law, seconds) for plant in plants for law in Law}
    for run in runs.values():  # warm-up: imports, caches, bytecode
        run()
    cpu: Rates = {key: [] for key in runs}
    wall: Rates = {key: [] for key in runs}
    for _ in range(repeats):
        for key, run in runs.items():
            gc.collect()
            gc.disable()  # as timeit does: a collection does not land in one flight only
            try:
                c0, t0 = time.process_time(), time.perf_counter()
                run()
                cpu[key].append(flown_s(key[0], seconds) / (time.process_time() - c0))
                wall[key].append(flown_s(key[0], seconds) / (time.perf_counter() - t0))
            finally:
                gc.enable()
    return cpu, wall


def report(cpu: Rates, wall: Rates, plants: tuple[str, ...], seconds: float, repeats: int) -> bool:
    """Print the rig's figures; True if every nonlinear flight met :data:`TARGET_NONLINEAR` (CPU time)."""
    met = True
    for plant in plants:
        best = {law: max(cpu[(plant, law)]) for law in Law}
        median = {law: statistics.median(cpu[(plant, law)]) for law in Law}
        worst = min(best, key=best.__getitem__)
        line = (f"rig {plant}: {flown_s(plant, seconds):g} s roll-step flights, best of {repeats}: "
                f"slowest law {worst.label} {best[worst]:.1f}x real time")
        if plant == NONLINEAR:
            ok = best[worst] >= TARGET_NONLINEAR
            met = met and ok
            line += f" (target >= {TARGET_NONLINEAR:g}x on every law: {'PASS' if ok else 'FAIL'})"
        elif plant == SOURCE_STEP:
            ratio = min(best[law] / max(cpu[(NONLINEAR, law)]) for law in Law)
            line += f" (the compiled step is at least {1 / ratio:.2f}x faster on every law)"
        print(line)
        for law in Law:
            rates = wall[(plant, law)]
            print(f"  {law.label:<8} CPU best {best[law]:7.1f}x  median {median[law]:7.1f}x   "
                  f"wall best {max(rates):7.1f}x  median {statistics.median(rates):7.1f}x")
    return met


def main(argv: list[str] | None = None) -> int:
    """Entry point: the rig's figures, then the emulator's lockstep figures; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated seconds of each rig flight")
    ap.add_argument("--repeats", type=int, default=5, help="rounds of rig flights (best, median)")
    ap.add_argument("--lockstep-s", type=float, default=10.0, help="simulated seconds of each lockstep run")
    ap.add_argument("--lockstep-repeats", type=int, default=3, help="lockstep runs per configuration")
    ap.add_argument("--no-send-process", action="store_true",
                    help="the lockstep runs send telemetry from the loop process (fcu --no-send-process)")
    args = ap.parse_args(argv)
    repeats = max(1, args.repeats)
    compiled = kernel.compiled()
    step = (f"compiled, {Path(str(kernel.step_module().__file__)).name}" if compiled
            else "source (the install compiles it where it finds a C compiler: plant.kernel)")
    print(f"plant step (plant.quadstep): {step}")
    plants = (NONLINEAR, SOURCE_STEP, PAPER) if compiled else (NONLINEAR, PAPER)
    report(*rig_rates(plants, args.seconds, repeats), plants, args.seconds, repeats)
    for name in ("paper", "nonlinear"):
        lockstep(name, args.lockstep_s, max(1, args.lockstep_repeats), not args.no_send_process)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
