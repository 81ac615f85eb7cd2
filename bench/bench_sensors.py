"""Benchmark what the instruments and the estimator cost the nonlinear loop.

Usage::

    python bench/bench_sensors.py [--seconds 5] [--repeats 5]

The lockstep emulator (no MAVLink, no recorder: the loop's own work) flies the nonlinear
quadcopter hovering at 10 m in an armed OFFBOARD attitude hold for ``--seconds``
simulated seconds, three ways in turn, run for run interleaved:

* ``exact state``: default parameters (``SIM_ESTIMATOR`` 0: the laws read the truth);
* ``SIM_NOISE``: the truth plus white noise (``SIM_NOISE_ANG``, ``SIM_NOISE_RATE``, for scale);
* ``estimator``: ``SIM_ESTIMATOR`` 1 (:mod:`plant.imu`'s instruments every tick, then
  :mod:`fcu.estimator`'s complementary filters), default instruments and gains.

Printed: the best and median µs per tick of each and the best as a ratio to the exact
state measured in the same run.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fcu.emulator import Emulator, ScriptedCommand  # noqa: E402
from fcu.firmware import Firmware  # noqa: E402
from fcu.gains import default_gain_set  # noqa: E402
from fcu.loop import LoopConfig  # noqa: E402
from fcu.modes import FlightMode  # noqa: E402
from fcu.paramvalues import ParamValues  # noqa: E402
from fcu.vehicle import NonlinearVehicle  # noqa: E402
from plant.airframe import load_airframe  # noqa: E402
from plant.quadcopter import hover_state  # noqa: E402

RATE_HZ = 1000.0
CASES: dict[str, dict[str, float]] = {
    "exact state": {},
    "SIM_NOISE": {"SIM_NOISE_ANG": 0.002, "SIM_NOISE_RATE": 0.01},
    "estimator": {"SIM_ESTIMATOR": 1},
}


def _offboard(fw: Firmware) -> None:
    fw.set_attitude_target(0.0, 0.0, None)
    fw.set_z_target(10.0)
    fw.set_mode(FlightMode.OFFBOARD)


def _run(seconds: float, params: dict[str, float]) -> float:
    """µs per tick of one run."""
    values = ParamValues.from_gains(default_gain_set("nonlinear"), load_airframe()).with_values(params)
    fw = Firmware(values, "nonlinear")
    vehicle = NonlinearVehicle(fw.airframe, 1.0 / RATE_HZ, hover_state(fw.airframe, z_m=10.0))
    script = [ScriptedCommand(0.0, lambda f: f.arm()), ScriptedCommand(0.0, _offboard)]
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=seconds), script=script,
                   vehicle=vehicle)
    t0 = time.perf_counter()
    stats = emu.run()
    elapsed = time.perf_counter() - t0
    return elapsed / stats.ticks * 1e6


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the table, returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    times: dict[str, list[float]] = {name: [] for name in CASES}
    _run(0.5, CASES["estimator"])  # warm-up
    for _ in range(max(1, args.repeats)):
        for name, params in CASES.items():
            times[name].append(_run(args.seconds, params))
    base = min(times["exact state"])
    print(f"nonlinear plant, lockstep hover, {args.seconds:g} simulated s a run, {args.repeats} runs each "
          f"(exact state: best {base:.2f} us a tick)")
    for name, values in times.items():
        best = min(values)
        print(f"  {name:<12} best {best:6.2f} us/tick  median {statistics.median(values):6.2f}  "
              f"(+{best - base:5.2f} us, {best / base:.2f}x the exact state)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
