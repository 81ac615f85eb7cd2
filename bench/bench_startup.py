"""Benchmark start-up: every console script's ``--help``, ``fcu``'s first HEARTBEAT, ``stepcmd --spawn``'s.

Usage::

    python bench/bench_startup.py [--repeats 7] [--plant paper|nonlinear]... [--compare DIR]...

One run measures, wall time from just before the process is spawned:

* ``NAME --help`` of each console script of ``pyproject.toml`` (aliases of one entry point
  are measured once): what a user waits for before reading the options, and the cost of
  a usage error. The script is run as its generated wrapper runs it (import the entry
  point, call it), from the checkout on ``PYTHONPATH``;
* ``fcu``'s first HEARTBEAT on each ``--plant`` (default both): ``python -m fcu --mavlink
  udpout:127.0.0.1:PORT`` to a free loopback port bound here first, until the first
  datagram that holds a MAVLink 2 HEARTBEAT (the interpreter, the vehicle process's
  imports, building the parameters and the laws, and the first publish); the process is
  then stopped as Ctrl-C stops it;
* ``stepcmd --axis roll --spawn`` until it has heard the spawned ``fcu``'s first
  HEARTBEAT: the line ``stepcmd: connected to system N`` it writes on stderr then (its
  own start-up, the emulator's, and the wait); it is then stopped with Ctrl-C (it
  restores what it changed and stops its emulator).

The baseline measured in the same run is ``python -c pass`` (the interpreter alone), so
each figure is also printed as a ratio that does not depend on the machine's speed.
Best and median of ``--repeats`` runs are printed (noise only slows a run, so the best
is the figure to compare; one warm-up round first fills the bytecode caches), with the
target each is held to.

``--compare DIR`` (repeatable) measures another checkout (its code on ``PYTHONPATH``)
interleaved with this one, run for run, so old and new code are compared under the same
load.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import socket
import statistics
import subprocess
import sys
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mavlink_bridge.codec import mav, parse_datagram  # noqa: E402
from tools.stepcmd import stop_spawned  # noqa: E402

#: Longest wait for a heartbeat, s.
TIMEOUT_S = 30.0
#: What ``stepcmd`` writes on stderr once it has heard the vehicle's first HEARTBEAT.
CONNECTED = ": connected to system "


def _env(root: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(root)}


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
    cmd = [sys.executable, "-m", "fcu", "--plant", plant, "--mavlink", f"udpout:127.0.0.1:{port}"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=root, env=_env(root), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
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


def stepcmd_heartbeat_s(root: Path) -> float:
    """Seconds from starting ``stepcmd --axis roll --spawn`` (code from ``root``) to its
    ``connected to system`` line, written when it has heard the spawned ``fcu``'s first HEARTBEAT."""
    cmd = [sys.executable, "-m", "tools.stepcmd", "--axis", "roll", "--spawn"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=root, env=_env(root), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stderr is not None
    try:
        seen: list[str] = []
        for line in proc.stderr:
            if CONNECTED in line:
                return time.perf_counter() - t0
            seen.append(line)
            if time.perf_counter() - t0 > TIMEOUT_S:
                break
        raise SystemExit(f"bench_startup: stepcmd from {root} heard no HEARTBEAT: {''.join(seen[-3:])}")
    finally:
        if proc.poll() is None:  # Ctrl-C: stepcmd stops the emulator it spawned
            proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def entry_points(root: Path = ROOT) -> dict[str, list[str]]:
    """The console scripts of ``root``'s ``pyproject.toml``: ``{"module:function": [names]}``."""
    scripts: dict[str, str] = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))[
        "project"]["scripts"]
    out: dict[str, list[str]] = {}
    for name, target in scripts.items():
        out.setdefault(target, []).append(name)
    return out


def help_s(root: Path, target: str, name: str) -> float | None:
    """Seconds for ``NAME --help`` of the console script ``target`` (``module:function``), run as
    the generated wrapper runs it, with ``root`` on ``PYTHONPATH``; None if ``root`` has no such
    module (a checkout from before the script)."""
    module, function = target.split(":")
    if not (root / (module.replace(".", "/") + ".py")).is_file():
        return None
    code = f"import sys; sys.argv[0] = {name!r}; from {module} import {function}; sys.exit({function}())"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, "--help"], cwd=root, env=_env(root),
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=False)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"bench_startup: {name} --help failed in {root}: {proc.stderr.strip()}")
    return elapsed


def baseline_s() -> float:
    """Seconds to run ``python -c pass`` to completion."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - t0


@dataclass(frozen=True)
class Figure:
    """One start-up figure: its label, the target it is held to (s) and how one run measures it."""

    label: str
    target_s: float
    measure: Callable[[Path], float | None]  # None: not in that checkout


def figures(plants: list[str]) -> list[Figure]:
    """Every figure of a run: each console script's ``--help``, ``fcu``'s first HEARTBEAT on
    ``plants``, and ``stepcmd --spawn``'s."""
    out = [Figure(f"{' / '.join(names)} --help", 0.2, partial(help_s, target=target, name=names[0]))
           for target, names in entry_points().items()]
    targets = {"paper": 0.5, "nonlinear": 0.8}
    out += [Figure(f"fcu --plant {plant}: first HEARTBEAT", targets[plant],
                   partial(first_heartbeat_s, plant=plant)) for plant in plants]
    out.append(Figure("stepcmd --spawn: first HEARTBEAT", 1.2, stepcmd_heartbeat_s))
    return out


def _line(label: str, times: list[float], base: float, target_s: float) -> str:
    if not times:
        return f"  {label:<40} (not in this checkout)"
    best, median = min(times), statistics.median(times)
    return (f"  {label:<40} best {best * 1e3:6.0f} ms  median {median * 1e3:6.0f} ms  "
            f"({best / base:5.1f}x / {median / base:5.1f}x baseline; target {target_s * 1e3:.0f} ms)")


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the table and returns 0."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=7, metavar="N", help="runs of each (default 7)")
    p.add_argument("--plant", choices=("paper", "nonlinear"), action="append", default=None,
                   help="fcu's plant for the HEARTBEAT figure (repeatable; default both)")
    p.add_argument("--compare", type=Path, action="append", default=[], metavar="DIR",
                   help="another checkout to measure alongside (repeatable)")
    args = p.parse_args(argv)
    roots = [ROOT, *(d.resolve() for d in args.compare)]
    measured = figures(args.plant or ["paper", "nonlinear"])
    for figure in measured:  # warm-up: bytecode caches
        for root in roots:
            figure.measure(root)
    baseline_s()
    base: list[float] = []
    times: dict[tuple[str, Path], list[float]] = {(f.label, root): [] for f in measured for root in roots}
    repeats = max(1, args.repeats)
    for _ in range(repeats):
        base.append(baseline_s())
        for figure in measured:
            for root in roots:
                t = figure.measure(root)
                if t is not None:
                    times[figure.label, root].append(t)
    b = min(base)
    print(f"start-up, {repeats} run(s) each (baseline: python -c pass, best {b * 1e3:.0f} ms, "
          f"median {statistics.median(base) * 1e3:.0f} ms)")
    for figure in measured:
        print(figure.label)
        for root in roots:
            print(_line("this checkout" if root == ROOT else str(root), times[figure.label, root], b,
                        figure.target_s))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
