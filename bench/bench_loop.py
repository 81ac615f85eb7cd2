"""Benchmark the emulator loop: real-time tick lateness and lockstep speed.

Usage::

    python bench/bench_loop.py [--realtime-s 60] [--lockstep-s 30] [--repeats 3] [--no-telemetry]
                               [--no-send-process]

1. Real time at 1 kHz for ``--realtime-s`` simulated seconds with telemetry on (the
   MAVLink bridge streaming its default set on two links, as ``fcu`` does, to
   loopback UDP ports that a separate ground-station process drains): tick start lateness p50/p99/max,
   late ticks, overruns, the process's CPU share, and the drift between simulated and
   wall time. Targets: p99 ≤ 0.5 ms and no drift (the loop never falls behind:
   simulated time == wall time at the end, within one tick plus the final lateness).
2. Lockstep (``--speedup max``) on both plants with telemetry on (sent by the send
   process, as ``fcu`` does): simulated seconds per wall second, printed as a ratio
   against real time, best and median of ``--repeats`` runs. Targets (on the best run,
   see :func:`lockstep`): ≥ 100× paper, ≥ 30× nonlinear. The baseline measured in the same run is the same
   loop without any telemetry, so the cost of the bridge shows as a ratio too.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fcu.emulator import Emulator
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.loop import LOCKSTEP_IO_EVERY, LoopConfig
from fcu.modes import FlightMode
from fcu.paramvalues import ParamValues
from plant.airframe import load_airframe

#: The ground station stand-in: a separate process (as a real GCS is) that binds two UDP
#: ports, prints them, and reads and discards datagrams until its stdin closes. Draining
#: in a thread of this process would compete with the loop for the GIL.
_SINK_CODE = """
import select, socket, sys
socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
for s in socks:
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
print(*(s.getsockname()[1] for s in socks), flush=True)
while True:
    ready, _, _ = select.select([*socks, sys.stdin], [], [], 1.0)
    if sys.stdin in ready:
        break
    for s in ready:
        try:
            while True:
                s.recv(65536)
        except BlockingIOError:
            pass
"""


class _Sinks:
    """Two drained loopback UDP ports in a child process (``ports``); ``close()`` ends it."""

    def __init__(self) -> None:
        self._proc = subprocess.Popen([sys.executable, "-c", _SINK_CODE], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, text=True)
        assert self._proc.stdout is not None
        self.ports = [int(v) for v in self._proc.stdout.readline().split()]

    def close(self) -> None:
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._proc.stdin.close()
        self._proc.wait(timeout=10)
        self._proc.stdout.close()


def _emulator(plant: str, config: LoopConfig, telemetry: bool,
              send_process: bool = True) -> tuple[Emulator, list[object]]:
    gains = load_gain_set(plant)
    if plant == "paper":
        gains = dataclasses.replace(gains, prefilter=True)
    fw = Firmware(ParamValues.from_gains(gains, load_airframe()), plant)
    emu = Emulator(fw, config)
    closers: list[object] = []
    if telemetry:
        from mavlink_bridge.bridge import MavlinkBridge
        from mavlink_bridge.transport import UdpLink
        from tools.fcu_main import outbound_factory

        # Two links, as ``fcu`` opens by default (GCS and API), to a ground-station process,
        # sent from a child process as ``fcu`` does unless --no-send-process.
        sinks = _Sinks()
        links = [UdpLink(f"udpout:127.0.0.1:{port}") for port in sinks.ports]
        bridge = MavlinkBridge(fw, links, sysid=1, home=(47.397742, 8.545594, 488.0),
                               loop_rate_hz=config.rate_hz,
                               outbound=outbound_factory(send_process, lockstep=config.speedup is None))
        closers += [bridge, sinks]
        emu.io = bridge
    emu.step()
    fw.arm()
    if plant == "nonlinear":
        fw.takeoff()
    else:
        fw.set_attitude_target(0.1, 0.0, None)
        fw.set_mode(FlightMode.OFFBOARD)
    return emu, closers


def realtime(seconds: float, telemetry: bool, send_process: bool) -> None:
    emu, closers = _emulator("paper", LoopConfig(rate_hz=1000.0, speedup=1.0, duration_s=seconds), telemetry,
                             send_process)
    # Keep the offboard setpoint fresh (a ground station streams it; here every tick).
    fw = emu.firmware

    def keep(snapshot: object) -> None:
        fw.set_attitude_target(0.1, 0.0, None)
    children0 = _children_cpu_s()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    stats = emu.run(after_tick=keep)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    if closers:
        closers[0].close()  # the bridge: its send process exits and is reaped, so its CPU is counted
    sender = _children_cpu_s() - children0
    drift_ms = (wall - seconds) * 1e3
    print(f"real time 1 kHz, {seconds:g} s, telemetry {'on' if telemetry else 'off'}:")
    print(f"  tick lateness p50 {stats.percentile_ms(50):.3f} ms, p99 {stats.percentile_ms(99):.3f} ms, "
          f"max {stats.lateness.max_s * 1e3:.3f} ms (target p99 <= 0.5 ms)")
    print(f"  late ticks {stats.late_ticks} of {stats.ticks}, overruns {stats.overruns}, "
          f"CPU share {100 * cpu / wall:.0f} % of one core"
          + (f", send process {100 * sender / wall:.0f} %" if telemetry and send_process else ""))
    print(f"  wall - simulated time at the end: {drift_ms:+.2f} ms (target: no drift, |x| < 2 ms)")
    for c in closers[1:]:
        c.close()


def _children_cpu_s() -> float:
    """CPU time (user + system, s) of this process's reaped children."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _feeder(emu: Emulator, plant: str) -> Callable[[], None]:
    """The per-tick hook: offboard setpoints at 50 Hz on the paper plant, as a ground tool sends them."""
    fw = emu.firmware
    ticks = iter(range(1 << 62))

    def feed() -> None:
        if plant == "paper" and next(ticks) % 20 == 0:
            fw.set_attitude_target(0.1, 0.0, None)
    return feed


def lockstep(plant: str, seconds: float, repeats: int, send_process: bool) -> None:
    """Best and median of ``repeats`` runs each, alternating with and without telemetry.

    The host is shared: a run can lose a third of its speed to a neighbour, and noise only
    ever slows a run, so the target is judged on the best run (as ``timeit`` advises for
    the same reason); the median shows what a loaded host gives.
    """
    rates: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(repeats):
        for telemetry in (False, True):
            config = LoopConfig(rate_hz=1000.0, speedup=None, duration_s=seconds, io_every=LOCKSTEP_IO_EVERY)
            emu, closers = _emulator(plant, config, telemetry, send_process)
            t0 = time.perf_counter()
            emu.run(on_tick=_feeder(emu, plant))  # the loop fcu --speedup max runs (it persists in on_tick)
            rates[telemetry].append(seconds / (time.perf_counter() - t0))
            for c in closers:
                c.close()
    target = 100 if plant == "paper" else 30
    best = {k: max(v) for k, v in rates.items()}
    median = {k: statistics.median(v) for k, v in rates.items()}
    print(f"lockstep {plant}: {best[True]:.1f}x real time with telemetry, best of {repeats} (target >= "
          f"{target}x: {'met' if best[True] >= target else 'NOT met'}; median {median[True]:.1f}x), "
          f"baseline without telemetry {best[False]:.1f}x (median {median[False]:.1f}x), "
          f"ratio {best[True] / best[False]:.2f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--realtime-s", type=float, default=60.0)
    ap.add_argument("--lockstep-s", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3, help="lockstep runs per configuration (best, median)")
    ap.add_argument("--no-telemetry", action="store_true")
    ap.add_argument("--no-send-process", action="store_true",
                    help="send from the loop process (fcu --no-send-process), for comparison")
    args = ap.parse_args()
    for plant in ("paper", "nonlinear"):
        lockstep(plant, args.lockstep_s, max(1, args.repeats), not args.no_send_process)
    realtime(args.realtime_s, not args.no_telemetry, not args.no_send_process)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
