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
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.timing import compare_hover_cases  # noqa: E402

CASES: dict[str, dict[str, float]] = {
    "exact state": {},
    "SIM_NOISE": {"SIM_NOISE_ANG": 0.002, "SIM_NOISE_RATE": 0.01},
    "estimator": {"SIM_ESTIMATOR": 1},
}


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the table, returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    compare_hover_cases(CASES, seconds=args.seconds, repeats=args.repeats, baseline_text="exact state")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
