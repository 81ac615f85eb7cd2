"""Benchmark what the air costs the nonlinear loop: drag, steady wind, gust and turbulence.

Usage::

    python bench/bench_wind.py [--seconds 5] [--repeats 5]

The lockstep emulator (no MAVLink, no recorder: the loop's own work) flies the nonlinear
quadcopter hovering at 10 m in an armed OFFBOARD attitude hold for ``--seconds``
simulated seconds, four ways in turn, run for run interleaved:

* ``baseline``: default parameters (no drag, still air: eq 36 as printed);
* ``drag``: ``AF_KDV`` 0.5 N/(m/s) in still air (the drag's right-hand side);
* ``wind``: the drag and a steady 5 m/s ``SIH_WIND_N`` (the air model, no turbulence);
* ``wind + turb + gust``: and ``SIM_WIND_W20`` 15.4 m/s with a gust (the Dryden filters).

Printed: the best and median µs per tick of each and the best as a ratio to the
baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.timing import compare_hover_cases  # noqa: E402

CASES: dict[str, dict[str, float]] = {
    "baseline": {},
    "drag": {"AF_KDV": 0.5},
    "wind": {"AF_KDV": 0.5, "SIH_WIND_N": 5.0},
    "wind + turb + gust": {"AF_KDV": 0.5, "SIH_WIND_N": 5.0, "SIM_WIND_W20": 15.4, "SIM_WIND_GST_E": 3.0,
                           "SIM_WIND_GST_T0": 1.0, "SIM_WIND_GST_DUR": 2.0},
}


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the table, returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    compare_hover_cases(CASES, seconds=args.seconds, repeats=args.repeats,
                        baseline_text="baseline: no drag, still air")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
