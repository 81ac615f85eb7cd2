"""Benchmark what recording costs the loop: the ring, and the ring with a flight log on disk.

Usage::

    python bench/bench_logging.py [--seconds 5] [--repeats 5] [--plant paper] [--plant nonlinear]

Per plant, the lockstep emulator (no MAVLink: the loop's own work) flies an armed OFFBOARD
hold for ``--seconds`` simulated seconds, three ways in turn, run for run interleaved:

* ``baseline``: no recorder;
* ``ring``: the loop-rate record (``SDLOG_RING_S`` 120 s: one row per tick with the
  law terms, :mod:`fcu.recorder`);
* ``ring + file``: the ring and the flight logger writing every row to a ULog file in a
  temporary folder (``fcu --log DIR``, :mod:`fcu.filelog`).

Printed: the best and median µs per tick of each, and the best as a ratio to the
baseline measured in the same run, with the file's size and the logger's buffer bound
(its memory, whatever the length of the flight).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fcu.emulator import Emulator, ScriptedCommand  # noqa: E402
from fcu.filelog import FLUSH_BYTES, FlightLogger  # noqa: E402
from fcu.firmware import Firmware  # noqa: E402
from fcu.gains import default_gain_set  # noqa: E402
from fcu.loop import LoopConfig  # noqa: E402
from fcu.modes import FlightMode  # noqa: E402
from fcu.paramvalues import ParamValues  # noqa: E402
from fcu.recorder import LoopRecorder, ring_ticks  # noqa: E402
from plant.airframe import load_airframe  # noqa: E402

RATE_HZ = 1000.0


def _offboard(fw: Firmware) -> None:
    fw.set_attitude_target(0.0, 0.0, None)
    fw.set_mode(FlightMode.OFFBOARD)


def _run(plant: str, seconds: float, how: str, folder: Path) -> tuple[float, int]:
    """µs per tick of one run, and the bytes logged to file (0 without a file)."""
    fw = Firmware(ParamValues.from_gains(default_gain_set(plant), load_airframe()), plant)
    rec = LoopRecorder(fw, ring_ticks(120.0, RATE_HZ)) if how != "baseline" else None
    logger = None
    if rec is not None and how == "file":
        logger = FlightLogger(rec, fw, folder, loop_rate_hz=RATE_HZ)
    script = [ScriptedCommand(0.0, lambda f: f.arm()), ScriptedCommand(0.01, _offboard)]
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=seconds), script=script,
                   recorder=rec)
    t0 = time.perf_counter()
    stats = emu.run()
    elapsed = time.perf_counter() - t0
    size = 0
    if logger is not None:
        path = logger.current_path
        logger.close()
        size = path.stat().st_size if path is not None else 0
    return elapsed / stats.ticks * 1e6, size


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the table, returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--plant", action="append", choices=("paper", "nonlinear"))
    args = ap.parse_args(argv)
    hows: dict[str, str] = {"baseline": "baseline", "ring": "ring", "ring + file": "file"}
    for plant in args.plant or ["paper", "nonlinear"]:
        times: dict[str, list[float]] = {name: [] for name in hows}
        size = 0
        with tempfile.TemporaryDirectory() as tmp:
            _run(plant, args.seconds, "file", Path(tmp))  # warm-up: imports, bytecode, the first file
            for _ in range(max(1, args.repeats)):
                for name, how in hows.items():
                    us, logged = _run(plant, args.seconds, how, Path(tmp))
                    times[name].append(us)
                    size = max(size, logged)
        base = min(times["baseline"])
        print(f"{plant} plant, lockstep, {args.seconds:g} simulated s a run, {args.repeats} runs each "
              f"(baseline: no recorder, best {base:.2f} us a tick)")
        for name, values in times.items():
            best = min(values)
            print(f"  {name:<12} best {best:6.2f} us/tick  median {statistics.median(values):6.2f}  "
                  f"({best / base:.2f}x baseline)")
        print(f"  file: {size / 1e6:.2f} MB for {args.seconds:g} s ({size / args.seconds / 1e3:.0f} kB/s); "
              f"the logger buffers at most {FLUSH_BYTES // 1024} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
