"""Flood benchmark: a datagram flood into the vehicle's udpin port must not break real time.

Usage::

    python bench/bench_flood.py [--seconds 25] [--rate 200000] [--payload garbage|heartbeat|byte]
                                [--pre-s 3] [--post-s 2] [--no-send-process]

Wiring (loopback only): ``fcu`` (paper plant, real time, one link
``udpin:127.0.0.1:PORT``) as a child process; this process is its ground station on that
same port (HEARTBEAT every 0.5 s, so it is a learned peer, and a COMMAND_LONG
REQUEST_MESSAGE every 0.1 s); a flooder process (:func:`flooder`, this file run with
``--flooder``) sends ``--rate`` datagrams/s (0 = as fast as it can) from one socket to
that port for ``--seconds``, after ``--pre-s`` of normal running.

Measured:

* the flooder's achieved rate (what this machine can produce, reported by the flooder);
* the simulated clock against wall time: each ATTITUDE's ``time_boot_ms`` against its
  arrival, the least-delayed per 100 ms window (delivery jitter removed), relative to the
  same before the flood: ``lag`` at the end of the flood (target: within 10 ms) and its
  maximum during it (for information: a busy machine delays the deliveries too; a loop
  that fell more than 50 ticks behind re-anchors and the lag stays, so it shows at the end);
* ATTITUDE's rate during the flood against its rate before. Target ≥ 95 %;
* the ground station's commands answered during the flood (COMMAND_ACKs / sent);
* the bridge's STATUSTEXT reports of shed input, and ``fcu``'s tick counts at exit
  (ticks, late, overruns).

A test runs a shorter flood (``tests/mavlink_bridge/test_flood.py``, :func:`run`).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pymavlink.dialects.v20 import common as mav  # noqa: E402

#: ATTITUDE's default rate, Hz (mavlink_bridge.telemetry).
ATTITUDE_HZ = 50.0
#: Window for the least-delayed sample of the simulated clock, s.
WINDOW_S = 0.1
GCS_SYSID, GCS_COMPID = 255, 190


def _payloads(kind: str) -> list[bytes]:
    """What the flooder sends: a few distinct datagrams of ``kind``."""
    if kind == "byte":
        return [b"\x01"]
    if kind == "garbage":
        return [bytes((i * 37 + j * 11) % 251 for j in range(24)) for i in range(16)]
    if kind == "heartbeat":  # valid frames from another system: parsed, then ignored
        link = mav.MAVLink(None, 77, 1)
        out = []
        for _ in range(16):
            out.append(bytes(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, 0, 0, 0, 0, 3).pack(link)))
            link.seq = (link.seq + 1) % 256
        return out
    raise SystemExit(f"unknown payload {kind!r}")


def flooder(host: str, port: int, seconds: float, rate: float, kind: str) -> int:
    """Send ``rate`` datagrams/s (0: as fast as possible) to ``host:port`` for ``seconds``;
    print and return how many were sent."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    payloads = _payloads(kind)
    n_kinds = len(payloads)
    dest = (host, port)
    sendto = sock.sendto
    sent = errors = 0
    t0 = time.perf_counter()
    end = t0 + seconds
    burst = 64
    while True:
        now = time.perf_counter()
        if now >= end:
            break
        if rate > 0 and sent >= (now - t0) * rate:
            continue  # ahead of the schedule: spin (a sleep would be too coarse)
        for i in range(burst):
            try:
                sendto(payloads[(sent + i) % n_kinds], dest)
            except OSError:
                errors += 1
        sent += burst
    wall = time.perf_counter() - t0
    print(f"{sent} {wall:.6f} {errors}", flush=True)
    return sent


@dataclass(frozen=True)
class FloodResult:
    """What one flood run measured (see the module docstring)."""

    flood_s: float
    achieved_rate: float
    lag_end_ms: float
    lag_max_ms: float
    attitude_hz_before: float
    attitude_hz_during: float
    commands_sent: int
    commands_acked: int
    shed_texts: tuple[str, ...]
    fcu_exit: int | None
    fcu_log: str

    @property
    def loop_line(self) -> str:
        """fcu's "stopped after N ticks, L late, O overruns" line ("" if absent)."""
        lines = [ln for ln in self.fcu_log.splitlines() if "stopped after" in ln]
        return lines[-1].split("stopped after", 1)[1].strip() if lines else ""

    @property
    def telemetry_ratio(self) -> float:
        """ATTITUDE rate during the flood over its nominal rate."""
        return self.attitude_hz_during / ATTITUDE_HZ

    def summary(self) -> str:
        return (f"flood {self.flood_s:g} s at {self.achieved_rate / 1e3:.0f} k datagrams/s: "
                f"simulated clock lag end {self.lag_end_ms:+.2f} ms, max {self.lag_max_ms:+.2f} ms; "
                f"ATTITUDE {self.attitude_hz_before:.1f} Hz before, {self.attitude_hz_during:.1f} Hz during "
                f"({100 * self.telemetry_ratio:.1f} % of {ATTITUDE_HZ:g}); commands answered "
                f"{self.commands_acked}/{self.commands_sent}; shed reports {len(self.shed_texts)}; "
                f"loop: {self.loop_line or '?'}")


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _window_min(samples: list[tuple[float, float]], t_from: float, t_to: float) -> list[tuple[float, float]]:
    """(window start, least offset) of the samples (arrival s, offset s) in [t_from, t_to)."""
    best: dict[int, float] = {}
    for t, off in samples:
        if t_from <= t < t_to:
            k = int((t - t_from) / WINDOW_S)
            best[k] = min(off, best.get(k, off))
    return [(t_from + k * WINDOW_S, v) for k, v in sorted(best.items())]


def run(flood_s: float, rate: float = 200_000.0, payload: str = "garbage", *, pre_s: float = 3.0,
        post_s: float = 1.0, send_process: bool = True) -> FloodResult:
    """One flood run (see the module docstring); raises RuntimeError if ``fcu`` never talks."""
    port = _free_port()
    duration = pre_s + flood_s + post_s + 30.0  # stopped by a signal well before that
    cmd = [sys.executable, "-m", "tools.fcu_main", "--mavlink", f"udpin:127.0.0.1:{port}",
           "--duration", f"{duration:g}", "-v"]  # -v: the loop's tick counts at exit
    if not send_process:
        cmd.append("--no-send-process")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    fcu = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.005)
    link = mav.MAVLink(None, GCS_SYSID, GCS_COMPID)
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    dest = ("127.0.0.1", port)

    def send(msg: mav.MAVLink_message) -> None:
        gcs.sendto(bytes(msg.pack(link)), dest)
        link.seq = (link.seq + 1) % 256

    heartbeat = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 4)
    samples: list[tuple[float, float]] = []  # (arrival s, arrival - time_boot) s
    texts: list[tuple[float, str]] = []
    acks: list[float] = []
    commands: list[float] = []
    flood: subprocess.Popen[bytes] | None = None
    try:
        t_start = time.perf_counter()
        next_hb = next_cmd = 0.0
        t_flood = t_flood_end = t_end = None
        while True:
            now = time.perf_counter() - t_start
            if now >= next_hb:
                send(heartbeat)
                next_hb = now + 0.5
            if samples and now >= next_cmd:
                send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                      mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
                commands.append(now)
                next_cmd = now + 0.1
            if t_flood is None and samples and now - samples[0][0] >= pre_s:
                t_flood, t_flood_end = now, now + flood_s
                flood = subprocess.Popen([sys.executable, __file__, "--flooder", "127.0.0.1", str(port),
                                          f"{flood_s:g}", f"{rate:g}", payload],
                                         stdout=subprocess.PIPE, cwd=ROOT, env=env)
            if t_flood_end is not None and t_end is None and now >= t_flood_end:
                t_end = now + post_s
            if t_end is not None and now >= t_end:
                break
            if not samples and now > 30.0:
                raise RuntimeError("fcu sent no ATTITUDE within 30 s")
            if fcu.poll() is not None:
                break
            try:
                data = gcs.recv(65535)
            except (TimeoutError, BlockingIOError):
                continue
            arrival = time.perf_counter() - t_start
            for m in parser.parse_buffer(data) or []:
                kind = m.get_type()
                if kind == "ATTITUDE":
                    samples.append((arrival, arrival - m.time_boot_ms / 1e3))
                elif kind == "COMMAND_ACK" and m.command == mav.MAV_CMD_REQUEST_MESSAGE:
                    acks.append(arrival)
                elif kind == "STATUSTEXT":
                    texts.append((arrival, m.text))
    finally:
        fcu.terminate()
        try:
            _, err = fcu.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            fcu.kill()
            _, err = fcu.communicate()
        gcs.close()
    achieved = 0.0
    if flood is not None:
        out, _ = flood.communicate(timeout=flood_s + 30)
        n, wall, _errors = out.split()
        achieved = int(n) / float(wall)
    if t_flood is None or t_flood_end is None:
        raise RuntimeError(f"the run ended early (fcu exit {fcu.returncode}): "
                           f"{err.decode(errors='replace')[-2000:]}")
    before = _window_min(samples, t_flood - pre_s + 0.5, t_flood)
    during = _window_min(samples, t_flood, t_flood_end)
    base = min(v for _, v in before)
    lags = [v - base for _, v in during]
    n_before = sum(1 for t, _ in samples if t_flood - pre_s + 0.5 <= t < t_flood)
    n_during = sum(1 for t, _ in samples if t_flood <= t < t_flood_end)
    # A command counts as answered if an ACK came within 1 s (the flood may hold it a tick or two).
    sent = [t for t in commands if t_flood <= t < t_flood_end - 1.0]
    acked = sum(1 for t in sent if any(t <= a < t + 1.0 for a in acks))
    return FloodResult(
        flood_s=flood_s, achieved_rate=achieved, lag_end_ms=1e3 * (lags[-1] if lags else float("nan")),
        lag_max_ms=1e3 * (max(lags) if lags else float("nan")),
        attitude_hz_before=n_before / (pre_s - 0.5), attitude_hz_during=n_during / flood_s,
        commands_sent=len(sent), commands_acked=acked,
        shed_texts=tuple(t for _, t in texts if "flood" in t.lower()), fcu_exit=fcu.returncode,
        fcu_log=err.decode(errors="replace"))


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--flooder":
        host, port, seconds, rate, kind = sys.argv[2:7]
        flooder(host, int(port), float(seconds), float(rate), kind)
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=25.0)
    ap.add_argument("--rate", type=float, default=200_000.0, help="datagrams/s; 0 = as fast as possible")
    ap.add_argument("--payload", choices=("garbage", "heartbeat", "byte"), default="garbage")
    ap.add_argument("--pre-s", type=float, default=3.0)
    ap.add_argument("--post-s", type=float, default=2.0)
    ap.add_argument("--no-send-process", action="store_true")
    args = ap.parse_args()
    result = run(args.seconds, args.rate, args.payload, pre_s=args.pre_s, post_s=args.post_s,
                 send_process=not args.no_send_process)
    print(result.summary())
    for text in result.shed_texts[:3]:
        print(f"  STATUSTEXT: {text}")
    for line in [ln for ln in result.fcu_log.splitlines() if "flood" in ln][-3:]:
        print(f"  fcu: {line}")
    ok = abs(result.lag_end_ms) <= 10.0 and result.telemetry_ratio >= 0.95
    print("PASS" if ok else "FAIL", "(targets: simulated clock within 10 ms of wall time at the end of the "
          "flood, ATTITUDE >= 95 %; the maximum during it is shown for information: delivery to this "
          "process and a loaded machine add to it)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
