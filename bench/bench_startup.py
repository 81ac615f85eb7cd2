"""Benchmark ``fcu`` start-up: wall time from process start to the first HEARTBEAT.

Usage::

    python bench/bench_startup.py [--repeats 7] [--plant paper|nonlinear] [--compare DIR]...

Each run starts ``python -m fcu --mavlink udpout:127.0.0.1:PORT`` (a free loopback port
bound here first) and times, from just before the process is spawned, the arrival of
the first datagram that holds a MAVLink 2 HEARTBEAT; the process is then stopped as
Ctrl-C stops it. This is what a ground station waits for after launching the emulator: the
interpreter, the imports of the vehicle process, building the parameters and the laws,
and the first publish.

The baseline measured in the same run is ``python -c "import pymavlink.dialects.v20.common"``
(the interpreter plus the one heavy import the bridge cannot avoid), so the result is
also printed as a ratio that does not depend on the machine's speed. Best and median of
``--repeats`` runs are printed (noise only slows a run, so the best is the figure to
compare; one warm-up run first fills the bytecode caches).

``--compare DIR`` (repeatable) measures another checkout (its ``fcu`` on ``PYTHONPATH``)
interleaved with this one, run for run, so old and new code are compared under the same
load.
"""

from __future__ import annotations

import argparse
import os
import select
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mavlink_bridge.codec import mav, parse_datagram  # noqa: E402
from tools.stepcmd import stop_spawned  # noqa: E402

#: Longest wait for a heartbeat, s.
TIMEOUT_S = 30.0


def has_heartbeat(datagram: bytes) -> bool:
    """Whether a datagram (``fcu`` packs several whole frames in one) holds a HEARTBEAT."""
    return any(m.get_msgId() == mav.MAVLINK_MSG_ID_HEARTBEAT for m in parse_datagram(datagram)[0])


def first_heartbeat_s(root: Path, plant: str) -> float:
    """Seconds from spawning ``python -m fcu`` (code from ``root``) to its first HEARTBEAT.

    Parameters
    ----------
    root : Path
        The checkout whose ``fcu`` runs (put first on ``PYTHONPATH``).
    plant : str
        ``--plant`` of the run.

    Returns
    -------
    float
        Wall time, s.
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    cmd = [sys.executable, "-m", "fcu", "--plant", plant, "--mavlink", f"udpout:127.0.0.1:{port}"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = t0 + TIMEOUT_S
        while True:
            left = deadline - time.perf_counter()
            if left <= 0 or proc.poll() is not None:
                err = proc.stderr.read().decode() if proc.poll() is not None and proc.stderr else ""
                raise SystemExit(f"bench_startup: no HEARTBEAT from {root} within {TIMEOUT_S:g} s {err}")
            ready, _, _ = select.select([sock], [], [], min(left, 0.5))
            if ready and has_heartbeat(sock.recv(65536)):
                return time.perf_counter() - t0
    finally:
        stop_spawned(proc)
        if proc.stderr is not None:
            proc.stderr.close()
        sock.close()


def baseline_s() -> float:
    """Seconds to run ``python -c "import pymavlink.dialects.v20.common"`` to completion."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import pymavlink.dialects.v20.common"], check=True)
    return time.perf_counter() - t0


def _line(label: str, times: list[float], base: float) -> str:
    best, median = min(times), statistics.median(times)
    return (f"{label:<28} best {best * 1e3:7.0f} ms  median {median * 1e3:7.0f} ms  "
            f"({best / base:4.1f}x / {median / base:4.1f}x baseline)")


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the table and returns 0."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=7, metavar="N", help="runs of each (default 7)")
    p.add_argument("--plant", choices=("paper", "nonlinear"), default="paper")
    p.add_argument("--compare", type=Path, action="append", default=[], metavar="DIR",
                   help="another checkout to measure alongside (repeatable)")
    args = p.parse_args(argv)
    roots = [ROOT, *(d.resolve() for d in args.compare)]
    for root in roots:  # warm-up: bytecode caches
        first_heartbeat_s(root, args.plant)
    baseline_s()
    base: list[float] = []
    times: dict[Path, list[float]] = {root: [] for root in roots}
    for _ in range(max(1, args.repeats)):
        base.append(baseline_s())
        for root in roots:
            times[root].append(first_heartbeat_s(root, args.plant))
    b = min(base)
    print(f"first HEARTBEAT of `fcu --plant {args.plant}`, {args.repeats} runs each "
          f"(baseline: python -c 'import pymavlink.dialects.v20.common', best {b * 1e3:.0f} ms, "
          f"median {statistics.median(base) * 1e3:.0f} ms)")
    for root in roots:
        print(_line("this checkout" if root == ROOT else str(root), times[root], b))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
