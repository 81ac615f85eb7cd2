"""Soak benchmark: a run without end keeps its memory flat (not a test: it takes minutes).

Usage::

    python bench/bench_soak.py [--minutes 10] [--sim-hours 1] [--plant paper] [--plant nonlinear]
                               [--warmup-s 60] [--no-send-process]

1. Recording cost: what recording a paced tick's start lateness adds to the tick
   (``run_loop`` with and without ``record_lateness``, paced by a fake clock read in C, so
   the loop's own work is what is timed), against appending each lateness to a list (the
   unbounded way), measured in the same run, best of 7. Target: no dearer than the list.
2. Real time, per plant, ``--minutes`` wall minutes each: the emulator with the MAVLink
   bridge streaming its default telemetry on two links from its send process to a
   ground-station process that drains them (wired as ``bench/bench_loop.py`` wires it),
   armed and flying (paper: OFFBOARD attitude, setpoints at 50 Hz; nonlinear: after a
   take-off). After a warm-up (``--warmup-s``, at most a quarter of the run) the resident
   set (RSS) of the loop process and of the send process is sampled every
   :data:`SAMPLE_S` and a straight line fitted to each and to their sum (the whole
   emulator): the growth extrapolated to MB per hour. Target ≤ 1 MB/h each and together.
   The loop process's allocated Python blocks (``sys.getallocatedblocks``) are fitted
   too: a leak of objects shows there well below the RSS's 4 KiB pages. For comparison,
   what a list of every tick's lateness would grow, from its bytes per tick measured in
   the same run.
3. Lockstep, per plant, ``--sim-hours`` simulated hours, the same wiring (the links
   serviced every ``LOCKSTEP_IO_EVERY`` ticks, as ``fcu --speedup max`` does): RSS and
   blocks sampled every simulated minute, the growth after the first tenth fitted per
   simulated hour. Target: flat (≤ 1 MB per simulated hour).

The samples live in arrays sized before the run, so the benchmark adds nothing per tick
to what it measures but a counter.
"""

from __future__ import annotations

import argparse
import functools
import gc
import itertools
import os
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_loop import _emulator  # the same vehicle, bridge, links and drained ground station

from fcu.emulator import Emulator
from fcu.loop import LOCKSTEP_IO_EVERY, LoopConfig, run_loop

#: Real-time memory sampling period, wall s.
SAMPLE_S = 5.0
#: Lockstep memory sampling period, simulated s.
LOCKSTEP_SAMPLE_S = 60.0
#: The growth target, MB per hour (real time) or per simulated hour (lockstep).
TARGET_MB_PER_H = 1.0
RATE_HZ = 1000.0
_PAGE = os.sysconf("SC_PAGE_SIZE")


# ---------------------------------------------------------------------------- memory probes
def _rss_mb(pid: int | str = "self") -> float:
    """Resident set of process ``pid``, MB (nan once it has gone)."""
    try:
        with open(f"/proc/{pid}/statm", "rb") as f:
            return int(f.read().split()[1]) * _PAGE / 1e6
    except (OSError, IndexError, ValueError):
        return float("nan")


def _send_process_pid() -> int | None:
    """The send process among this process's children (``mavlink_bridge.offload``), if any."""
    me = os.getpid()
    for task in Path(f"/proc/{me}/task").iterdir():
        try:
            children = (task / "children").read_text().split()
        except OSError:
            continue
        for child in children:
            try:
                if b"mavlink_bridge.offload" in Path(f"/proc/{child}/cmdline").read_bytes():
                    return int(child)
            except OSError:
                continue
    return None


def _slope_per_h(t_s: np.ndarray, values: np.ndarray) -> float:
    """Least-squares slope of ``values`` against ``t_s`` (s), per hour (nan with < 2 samples)."""
    ok = np.isfinite(values)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(t_s[ok] / 3600.0, values[ok], 1)[0])


class _Samples:
    """Memory samples at fixed times, in arrays sized before the run: time, s; RSS of the
    loop and send processes, MB; the loop process's allocated Python blocks."""

    def __init__(self, n: int, sender: int | None) -> None:
        self.t_s = np.full(n, np.nan)
        self.loop_mb = np.full(n, np.nan)
        self.send_mb = np.full(n, np.nan)
        self.blocks = np.full(n, np.nan)
        self.n = 0
        self._sender = sender

    def take(self, t_s: float) -> None:
        if self.n < self.t_s.size:
            i = self.n
            self.t_s[i] = t_s
            self.loop_mb[i] = _rss_mb()
            self.send_mb[i] = _rss_mb(self._sender) if self._sender is not None else np.nan
            self.blocks[i] = sys.getallocatedblocks()
            self.n += 1

    def after(self, t0_s: float) -> tuple[np.ndarray, ...]:
        """Time and the three series from ``t0_s`` on."""
        keep = np.isfinite(self.t_s) & (self.t_s >= t0_s)
        return self.t_s[keep], self.loop_mb[keep], self.send_mb[keep], self.blocks[keep]


def _verdict(mb_per_h: float) -> str:
    if not np.isfinite(mb_per_h):
        return "n/a"
    return "met" if mb_per_h <= TARGET_MB_PER_H else "NOT met"


def _report_memory(samples: _Samples, t0_s: float, unit: str) -> None:
    t, loop_mb, send_mb, blocks = samples.after(t0_s)
    if t.size < 2:
        print("  too few samples after the warm-up for a fit (run longer)")
        return
    for name, series in (("loop process", loop_mb), ("send process", send_mb)):
        if not np.isfinite(series).any():
            print(f"  {name}: not running")
            continue
        slope = _slope_per_h(t, series)
        print(f"  {name} RSS {series[0]:.2f} -> {series[-1]:.2f} MB over {t[-1] - t[0]:.0f} s: "
              f"{slope:+.3f} MB per {unit} fitted (target <= {TARGET_MB_PER_H:g}: {_verdict(slope)})")
    if np.isfinite(send_mb).any():
        both = loop_mb + send_mb
        slope = _slope_per_h(t, both)
        print(f"  the whole emulator (both processes) RSS {both[0]:.2f} -> {both[-1]:.2f} MB: "
              f"{slope:+.3f} MB per {unit} fitted (target <= {TARGET_MB_PER_H:g}: {_verdict(slope)})")
    print(f"  loop process Python blocks {blocks[0]:.0f} -> {blocks[-1]:.0f}: "
          f"{_slope_per_h(t, blocks):+.0f} per {unit} fitted, {len(t)} samples")


# ---------------------------------------------------------------------------- 1. recording cost
def _paced_tick_ns(record: bool, n_ticks: int) -> float:
    """ns per paced tick of ``run_loop`` with an empty step and a fake clock read in C."""
    clock = functools.partial(next, itertools.count(100.0, 0.0004))
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        run_loop(lambda: None, LoopConfig(rate_hz=RATE_HZ, duration_s=n_ticks / RATE_HZ), clock=clock,
                 sleep=lambda s: None, record_lateness=record)
        return (time.perf_counter_ns() - t0) / n_ticks
    finally:
        gc.enable()


class _ListHolder:
    """Statistics that keep every tick's lateness in a list (the unbounded way)."""

    def __init__(self) -> None:
        self.lateness_s: list[float] = []


def _list_append_ns(values: list[float]) -> float:
    """ns per value of appending each (as ``max(late, 0.0)``) to a list held by an object."""
    holder = _ListHolder()
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        for late in values:
            holder.lateness_s.append(max(late, 0.0))
        t1 = time.perf_counter_ns()
        for _late in values:
            pass
        t2 = time.perf_counter_ns()
    finally:
        gc.enable()
    return ((t1 - t0) - (t2 - t1)) / len(values)


def _list_bytes_per_tick(n: int = 200_000) -> float:
    """Bytes a list of lateness floats holds per value (pointer, over-allocation, the float)."""
    rng = np.random.default_rng(0)
    values = rng.lognormal(np.log(5e-6), 1.0, n).tolist()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        grown = [v * 1.0 for v in values]  # new floats, as the loop's arithmetic makes them
        held = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    del grown
    return held / n


def recording_cost(n_ticks: int = 400_000) -> float:
    """Print the recording cost of a paced tick against a list append; return the list's bytes per tick."""
    with_rec, without, listed = [], [], []
    values = np.random.default_rng(1).lognormal(np.log(5e-6), 1.0, n_ticks).tolist()
    for _ in range(7):  # interleaved: a neighbour's load hits all three alike
        with_rec.append(_paced_tick_ns(True, n_ticks))
        without.append(_paced_tick_ns(False, n_ticks))
        listed.append(_list_append_ns(values))
    record = min(with_rec) - min(without)
    append = min(listed)
    per_tick_b = _list_bytes_per_tick()
    print(f"recording a paced tick's lateness (best of 7, {n_ticks} ticks): {record:.0f} ns a tick "
          f"(tick {min(with_rec):.0f} ns with, {min(without):.0f} ns without); a per-tick list append "
          f"{append:.0f} ns (ratio {record / append:.2f}; target <= 1: "
          f"{'met' if record <= append else 'NOT met'})")
    print(f"  memory: the loop's statistics are fixed (10 KiB of histogram, an 8 KiB batch); a list "
          f"holds {per_tick_b:.1f} B a tick = {per_tick_b * RATE_HZ * 3600 / 1e6:.0f} MB/h at {RATE_HZ:g} Hz")
    return per_tick_b


# ---------------------------------------------------------------------------- 2. and 3. soaks
def _hook(emu: Emulator, plant: str, samples: _Samples, every_ticks: int,
          clock: Callable[[], float]) -> Callable[[], None]:
    """The per-tick hook: offboard setpoints at 50 Hz on the paper plant (as a ground tool
    sends them), a memory sample every ``every_ticks`` ticks stamped with ``clock()``."""
    fw = emu.firmware
    ticks = itertools.count(1)
    paper = plant == "paper"

    def tick() -> None:
        k = next(ticks)
        if paper and k % 20 == 0:
            fw.set_attitude_target(0.1, 0.0, None)
        if k % every_ticks == 0:
            samples.take(clock())
    return tick


def realtime(plant: str, minutes: float, warmup_s: float, send_process: bool, list_b: float) -> None:
    seconds = 60.0 * minutes
    warmup_s = min(warmup_s, seconds / 4)
    config = LoopConfig(rate_hz=RATE_HZ, speedup=1.0, duration_s=seconds)
    emu, closers = _emulator(plant, config, True, send_process)
    samples = _Samples(int(seconds / SAMPLE_S) + 2, _send_process_pid())
    t0 = time.perf_counter()

    def wall() -> float:
        return time.perf_counter() - t0
    samples.take(0.0)
    stats = emu.run(on_tick=_hook(emu, plant, samples, round(SAMPLE_S * RATE_HZ), wall))
    samples.take(wall())
    for c in closers:
        c.close()
    lat = stats.lateness
    print(f"real time, {plant} plant, {minutes:g} min (warm-up {warmup_s:.0f} s), telemetry drained, "
          f"{'send process' if send_process else 'inline sending'}:")
    _report_memory(samples, warmup_s, "h")
    print(f"  ticks {stats.ticks}, late {stats.late_ticks}, overruns {stats.overruns}; lateness p50 "
          f"{stats.percentile_ms(50):.4f} ms, p99 {stats.percentile_ms(99):.4f} ms, "
          f"max {lat.max_s * 1e3:.3f} ms, mean {lat.mean_s * 1e3:.4f} ms over {lat.count} paced ticks")
    print(f"  a list of every tick's lateness would have grown {list_b * stats.ticks / 1e6:.2f} MB "
          f"in this run ({list_b * RATE_HZ * 3600 / 1e6:.0f} MB/h)")


def lockstep(plant: str, sim_hours: float, send_process: bool) -> None:
    seconds = 3600.0 * sim_hours
    config = LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=seconds, io_every=LOCKSTEP_IO_EVERY)
    emu, closers = _emulator(plant, config, True, send_process)
    samples = _Samples(int(seconds / LOCKSTEP_SAMPLE_S) + 2, _send_process_pid())
    samples.take(0.0)
    t0 = time.perf_counter()
    emu.run(on_tick=_hook(emu, plant, samples, round(LOCKSTEP_SAMPLE_S * RATE_HZ), lambda: emu.t_s))
    wall = time.perf_counter() - t0
    samples.take(emu.t_s)
    for c in closers:
        c.close()
    print(f"lockstep, {plant} plant, {seconds / 3600:g} simulated h in {wall:.0f} s "
          f"({seconds / wall:.0f}x real time), growth after the first tenth:")
    _report_memory(samples, seconds / 10, "simulated h")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0,
                    help="real-time minutes per plant (default 10; 0 skips)")
    ap.add_argument("--sim-hours", type=float, default=1.0,
                    help="lockstep simulated hours per plant (default 1; 0 skips)")
    ap.add_argument("--warmup-s", type=float, default=60.0,
                    help="real-time warm-up left out of the fit, s (at most a quarter of the run; "
                         "default 60)")
    ap.add_argument("--plant", action="append", choices=("paper", "nonlinear"),
                    help="plant (repeatable; default both)")
    ap.add_argument("--no-send-process", action="store_true",
                    help="send from the loop process, for comparison")
    args = ap.parse_args()
    plants = args.plant or ["paper", "nonlinear"]
    send_process = not args.no_send_process
    list_b = recording_cost()
    for plant in plants:
        if args.minutes > 0:
            realtime(plant, args.minutes, args.warmup_s, send_process, list_b)
    for plant in plants:
        if args.sim_hours > 0:
            lockstep(plant, args.sim_hours, send_process)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
