"""``stepcmd`` over a lossy link: commands and parameters retried and verified, landing
idempotent, the loop record downloaded whole, gaps in the telemetry counted.

The protocol tests run the ground link against a small scripted vehicle through
:class:`tools.linkproxy.LinkProxy` (in-process, seeded); the acceptance tests run
``stepcmd`` against the emulator through the proxy.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from fcu.ulog import FCU_LOOP, ulog_bytes
from mavlink_bridge.codec import mav, parse_datagram
from mavlink_bridge.params import int32_to_wire
from tools import logfetch
from tools.ground import PX4_LAND, GroundError, GroundLink, custom_mode
from tools.linkproxy import Impairment, LinkProxy
from tools.stepcmd import Session, find_gaps

HOLD_MODE = 0x03040000


class _Vehicle:
    """A scripted autopilot on loopback: heartbeats, ACKs, parameters and the log protocol.

    It sends (udpout) to ``dest``; replies go to that address too. ``log`` is served as
    log 0 as PX4 numbers it (20 LOG_DATA per 2 ms, a new request replacing the transfer in progress).
    """

    def __init__(self, dest: tuple[str, int], log: bytes | None = None, *, serve_logs: bool = True) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.002)
        self.dest = dest
        self.mav = mav.MAVLink(None, 1, 1)
        self.log = log
        self.serve_logs = serve_logs
        self.params: dict[str, tuple[float, int]] = {"A_REAL": (1.0, mav.MAV_PARAM_TYPE_REAL32),
                                                     "B_INT": (int32_to_wire(3), mav.MAV_PARAM_TYPE_INT32)}
        self.frozen: set[str] = set()  # parameters it refuses to change
        self.armed = False
        self.mode = HOLD_MODE
        self.commands: list[tuple[int, int]] = []  # (command, confirmation) received
        self.command_params: list[tuple[float, int]] = []  # (param2, confirmation) received
        self.param_sets: list[str] = []
        self.list_requests = 0
        self.quiet_until = 0.0  # no heartbeat before then (they are "lost")
        self.on_command: Callable[[Any], int | None] | None = None  # MAV_RESULT, or None: no ACK
        self._transfer: list[int] | None = None  # [ofs, end]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.dest)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb and now >= self.quiet_until:
                armed = mav.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
                base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed
                self.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base,
                                                        self.mode, 4, 3))
                next_hb = now + 0.05
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                data = b""
            for msg in parse_datagram(data)[0] if data else []:
                self._handle(msg)
            self._serve()

    def _serve(self) -> None:
        if self._transfer is None or self.log is None:
            return
        ofs, end = self._transfer
        for _ in range(20):
            if ofs >= end:
                self._transfer = None
                return
            chunk = self.log[ofs:min(ofs + 90, end)]
            self.send(mav.MAVLink_log_data_message(0, ofs, len(chunk), chunk.ljust(90, b"\0")))
            ofs += len(chunk)
            self._transfer = [ofs, end]

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "COMMAND_LONG":
            self.commands.append((msg.command, msg.confirmation))
            self.command_params.append((msg.param2, msg.confirmation))
            result = self.on_command(msg) if self.on_command is not None else mav.MAV_RESULT_ACCEPTED
            if result is not None:
                self.send(mav.MAVLink_command_ack_message(msg.command, result, 0, 0, 255, 190))
        elif kind in ("PARAM_REQUEST_READ", "PARAM_SET"):
            name = msg.param_id
            if kind == "PARAM_SET":
                self.param_sets.append(name)
                if name not in self.frozen:
                    self.params[name] = (msg.param_value, self.params[name][1])
            value, ptype = self.params[name]
            self.send(mav.MAVLink_param_value_message(name.encode(), value, ptype, len(self.params), 0))
        elif kind == "LOG_REQUEST_LIST" and self.serve_logs:
            self.list_requests += 1
            if self.log is None:
                self.send(mav.MAVLink_log_entry_message(0, 0, 0, 0, 0))
            else:
                self.send(mav.MAVLink_log_entry_message(0, 1, 0, 0, len(self.log)))
        elif kind == "LOG_REQUEST_DATA" and self.serve_logs and self.log is not None:
            self._transfer = [msg.ofs, min(len(self.log), msg.ofs + msg.count)]
        elif kind == "LOG_REQUEST_END":
            self._transfer = None


class _Rig:
    """A ground link, the proxy and a scripted vehicle: link ⇄ proxy ⇄ vehicle."""

    def __init__(self, loss: float, seed: int, log: bytes | None = None, **kw: Any) -> None:
        self.link = GroundLink("udpin:127.0.0.1:0")
        port = self.link.conn.port.getsockname()[1]
        imp = Impairment(loss=loss)
        self.proxy = LinkProxy(("127.0.0.1", 0), ("127.0.0.1", port), out=imp, back=imp, seed=seed).start()
        self.vehicle = _Vehicle(self.proxy.listen_address, log, **kw)
        self.link.wait_heartbeat(10.0)

    def close(self) -> None:
        self.vehicle.close()
        self.proxy.close()
        self.link.close()


@pytest.fixture
def rigs() -> Iterator[Callable[..., _Rig]]:
    made: list[_Rig] = []

    def make(*args: Any, **kw: Any) -> _Rig:
        made.append(_Rig(*args, **kw))
        return made[-1]
    yield make
    for r in made:
        r.close()


# ------------------------------------------------------------------------ commands
def test_commands_are_retried_with_a_rising_confirmation_until_acked(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.3, seed=11)
    t0 = time.monotonic()
    for k in range(12):
        assert rig.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 1000 + k) == mav.MAV_RESULT_ACCEPTED
    assert time.monotonic() - t0 < 60
    assert rig.link.stats.command_retries > 0
    per_command: dict[float, list[int]] = {}
    for param2, confirmation in rig.vehicle.command_params:
        per_command.setdefault(param2, []).append(confirmation)
    assert sorted(per_command) == [1000.0 + k for k in range(12)]  # every command arrived
    assert max(max(c) for c in per_command.values()) >= 1  # some as retries: confirmation counted up
    assert all(c == sorted(set(c)) for c in per_command.values())  # each send one higher than the last


def test_no_ack_at_all_is_an_error_after_the_tries(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.0, seed=1)
    rig.vehicle.on_command = lambda msg: None
    with pytest.raises(GroundError, match="no COMMAND_ACK for command 400 after 4 tries"):
        rig.link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, attempts=4)
    assert [c for _, c in rig.vehicle.commands] == [0, 1, 2, 3]


def test_a_lost_ack_counts_as_done_when_telemetry_shows_the_effect(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.0, seed=1)

    def arm_without_ack(msg: Any) -> None:
        rig.vehicle.armed = True
    rig.vehicle.on_command = arm_without_ack
    rig.link.require(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arm", done=lambda: rig.link.t.armed)
    assert len(rig.vehicle.commands) <= 2  # not retried once the heartbeat showed it armed


def test_a_retried_land_after_a_lost_ack_is_not_refused(rigs: Callable[..., _Rig]) -> None:
    """The vehicle lands and disarms at once; the first ACK is lost; the retry is DENIED
    (not armed). Landing already done is the success."""
    rig = rigs(0.0, seed=1)
    rig.vehicle.armed = True
    rig.link.pump(0.2)

    def land(msg: Any) -> int | None:
        if not rig.vehicle.armed:
            return mav.MAV_RESULT_DENIED
        rig.vehicle.armed = False  # landed and disarmed before the next heartbeat...
        return None  # ...and the ACK lost
    rig.vehicle.on_command = land
    session = Session(rig.link)
    session.land()  # no GroundError
    assert not rig.link.t.armed


def test_a_retried_land_refused_by_a_landed_vehicle_is_done(rigs: Callable[..., _Rig]) -> None:
    """As above, but the heartbeats showing the disarm are lost too: the retry is sent and
    DENIED; the next heartbeat shows the vehicle landed, which is what was asked."""
    rig = rigs(0.0, seed=1)
    rig.vehicle.armed = True
    rig.link.pump(0.2)
    answers: list[int | None] = []

    def land(msg: Any) -> int | None:
        answer = mav.MAV_RESULT_DENIED if not rig.vehicle.armed else None
        rig.vehicle.armed = False
        rig.vehicle.quiet_until = max(rig.vehicle.quiet_until, time.monotonic() + 0.6)
        answers.append(answer)
        return answer
    rig.vehicle.on_command = land
    Session(rig.link).land()
    assert answers[:2] == [None, mav.MAV_RESULT_DENIED]  # the retry was refused...
    assert not rig.link.t.armed  # ...by a vehicle that had landed


def test_a_land_the_vehicle_refuses_while_flying_is_an_error(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.0, seed=1)
    rig.vehicle.armed = True
    rig.link.pump(0.2)
    rig.vehicle.on_command = lambda msg: mav.MAV_RESULT_DENIED
    with pytest.raises(GroundError, match="land refused"):
        Session(rig.link).land()


def test_a_landing_vehicle_counts_as_landed(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.0, seed=1)
    rig.vehicle.armed = True
    rig.vehicle.mode = custom_mode(PX4_LAND)
    rig.vehicle.on_command = lambda msg: None  # never acknowledged
    rig.link.pump(0.2)
    Session(rig.link).land()
    assert rig.vehicle.commands == []  # already landing: nothing sent


# ------------------------------------------------------------------------ parameters
def test_param_set_is_resent_until_the_echo_matches(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.3, seed=5)
    for k in range(8):
        rig.link.set_number("A_REAL", 2.0 + k)
        rig.link.set_number("B_INT", 10 + k)
    assert rig.vehicle.params["A_REAL"][0] == 9.0
    assert struct.unpack("<i", struct.pack("<f", rig.vehicle.params["B_INT"][0]))[0] == 17
    assert rig.link.stats.param_retries > 0


def test_the_failsafe_restore_survives_loss(rigs: Callable[..., _Rig]) -> None:
    """What a session changed is set back at close, through 30 % loss each way."""
    rig = rigs(0.3, seed=8)
    session = Session(rig.link)
    session.set_param("A_REAL", 60.0)
    session.set_param("B_INT", 0)
    session.close()
    assert rig.vehicle.params["A_REAL"][0] == 1.0
    assert rig.vehicle.params["B_INT"][0] == int32_to_wire(3)


def test_a_refused_param_set_is_an_error(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.0, seed=1)
    rig.vehicle.frozen.add("A_REAL")
    with pytest.raises(GroundError, match="A_REAL = 5 refused, still 1"):
        rig.link.set_number("A_REAL", 5.0)
    assert rig.vehicle.param_sets.count("A_REAL") == 3  # three echoes of the old value in a row


# ------------------------------------------------------------------------ the loop record
def _loop_log(n: int, dt_us: int = 1000, t0_us: int = 1_000_000) -> tuple[bytes, list[tuple[float, ...]]]:
    """A ULog of ``n`` fcu_loop rows from ``t0_us``, ``dt_us`` apart; y[0] = k * 1e-4 in row k."""
    rows: list[tuple[float, ...]] = []
    data = []
    for k in range(n):
        t = t0_us + k * dt_us
        values = (t, *(0.1, 0.0, 0.0, 1.0), *(k * 1e-4, 0.0, 0.0, 1.0), *(0.0,) * 24, 0, 14, 2, 0)
        rows.append(values)
        data.append(FCU_LOOP.data_message(0, *values))
    blob = ulog_bytes(timestamp_us=t0_us, info={"sys_name": "test"},
                      params=[("FCU_LAW", 5, "INT32"), ("MPC_LAND_SPEED", 0.7, "REAL32")],
                      topics={0: FCU_LOOP}, data=data)
    return blob, rows


@pytest.mark.parametrize("loss", [0.0, 0.1, 0.3])
def test_the_loop_record_downloads_whole_through_loss(rigs: Callable[..., _Rig], loss: float) -> None:
    blob, rows = _loop_log(20_000)  # 20 s at 1 kHz, 1.3 MB
    rig = rigs(loss, seed=21, log=blob)
    since, until = 17.0, 19.5  # only the rows of this window (and a few either side) are fetched
    t0 = time.monotonic()
    rec = logfetch.fetch_record(rig.link, since, until, wall_timeout_s=60.0)
    took = time.monotonic() - t0
    first = round((rec.t_s[0] - 1.0) * 1000)
    assert rec.t_s[0] <= since and rec.t_s[-1] >= until
    assert first >= 16_000 - 2 * logfetch.MARGIN_ROWS and rec.t_s[-1] <= until + 0.2
    assert rec.t_s.tolist() == pytest.approx([1.0 + k / 1000 for k in range(first, first + rec.t_s.size)])
    assert rec.y[:, 0].tolist() == pytest.approx([r[5] for r in rows[first:first + rec.t_s.size]], abs=1e-7)
    assert rec.download.nbytes < 0.2 * len(blob)
    assert took < 30.0


def test_the_whole_tail_when_no_end_is_given(rigs: Callable[..., _Rig]) -> None:
    blob, _ = _loop_log(3000)
    rig = rigs(0.0, seed=1, log=blob)
    rec = logfetch.fetch_record(rig.link, 2.5)
    assert rec.t_s[0] <= 2.5 and rec.t_s[-1] == pytest.approx(3.999)


def test_a_vehicle_without_logs_is_nolog(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.0, seed=1, log=None)
    with pytest.raises(logfetch.NoLog, match="lists no log"):
        logfetch.fetch_record(rig.link, 0.0)


def test_a_vehicle_without_the_log_protocol_is_nolog_in_bounded_time(rigs: Callable[..., _Rig]) -> None:
    rig = rigs(0.0, seed=1, serve_logs=False)
    t0 = time.monotonic()
    with pytest.raises(logfetch.NoLog, match="no answer to LOG_REQUEST_LIST after 3 tries"):
        logfetch.list_logs(rig.link, attempts=3)
    assert time.monotonic() - t0 < 3.0


def test_an_incomplete_download_says_how_much_is_missing(rigs: Callable[..., _Rig]) -> None:
    blob, _ = _loop_log(2000)
    rig = rigs(0.0, seed=1, log=blob)
    (entry,) = logfetch.list_logs(rig.link)
    rig.vehicle.log = blob[:len(blob) // 2]  # serves only the first half
    with pytest.raises(GroundError, match=r"chunks still missing after 1 s"):
        logfetch.download(rig.link, entry, 0, len(blob), wall_timeout_s=1.0)


def test_missing_ranges_merge_close_holes() -> None:
    assert logfetch.missing_ranges(set(), 0, 5) == [(0, 5)]
    assert logfetch.missing_ranges(set(range(10)), 0, 10) == []
    assert logfetch.missing_ranges({1, 2, 3, 4, 5, 6}, 0, 10, merge_gap=4) == [(0, 1), (7, 10)]
    assert logfetch.missing_ranges({1, 2}, 0, 10, merge_gap=4) == [(0, 10)]


# ------------------------------------------------------------------------ gaps
def test_gaps_in_the_recording_are_counted() -> None:
    t = [k * 0.004 for k in range(100)]
    del t[10:13]  # three samples lost
    del t[50]
    g = find_gaps(t, 0.004)
    assert g.missing == 4 and len(g.gaps) == 2 and g.received == 96
    assert g.longest_s == pytest.approx(0.016)
    assert "4 of 100 samples missing in 2 gaps (longest 16 ms" in g.describe()
    assert find_gaps(t[:10]).missing == 0 and "none missing" in find_gaps(t[:10]).describe()
    assert math.isnan(find_gaps([]).period_s)
    # Lost at the ends of the window too.
    edges = find_gaps(t[5:90], 0.004, span=(0.0, 0.396))
    assert edges.missing == 5 + 4 + 6 and edges.gaps[0] == (0.0, pytest.approx(0.02))  # head, inside, tail
    assert find_gaps([], 0.004, span=(0.0, 0.396)).missing == 100


# ------------------------------------------------------------------------ acceptance
#: Seeds per loss level: 1 by default (the suite's time budget); FCU_LOSS_RUNS=5 runs the
#: acceptance's 5 of 5.
LOSS_RUNS = int(os.environ.get("FCU_LOSS_RUNS", "1"))
#: The emulator's pacing: lockstep by default; FCU_LOSS_SPEEDUP=1 runs in real time.
LOSS_SPEEDUP = os.environ.get("FCU_LOSS_SPEEDUP", "max")
ROOT = Path(__file__).resolve().parents[2]
GRADED = ("rise_s", "settling_s", "overshoot_pct", "steady_state_error", "rmse")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stepcmd_through_proxy(tmp: Path, loss: float,
                          seed: int) -> tuple[int, dict[str, Any], str, dict[str, Any]]:
    """``stepcmd --axis roll`` against an emulator (lockstep by default), ``loss`` dropped each way.

    Returns stepcmd's exit code, its JSON (empty if none), its stderr, and the
    parameters the emulator saved at exit.
    """
    port = _free_port()
    params, out = tmp / f"p_{loss}_{seed}.yaml", tmp / f"r_{loss}_{seed}.json"
    imp = Impairment(loss=loss)
    with LinkProxy(("127.0.0.1", 0), ("127.0.0.1", port), out=imp, back=imp, seed=seed) as proxy:
        emu = subprocess.Popen([sys.executable, "-m", "fcu", "--mavlink",
                                f"udpout:127.0.0.1:{proxy.listen_address[1]}", "--speedup", LOSS_SPEEDUP,
                                "--params", str(params)],
                               cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            proc = subprocess.run([sys.executable, str(ROOT / "tools" / "stepcmd"), "--axis", "roll",
                                   "--connect", f"udpin:127.0.0.1:{port}", "--json", str(out)],
                                  capture_output=True, text=True, timeout=240, check=False)
        finally:
            emu.send_signal(signal.SIGINT)
            emu.communicate(timeout=30)
    saved = yaml.safe_load(params.read_text()) if params.exists() else {}
    return proc.returncode, json.loads(out.read_text()) if out.exists() else {}, proc.stderr, saved


@pytest.fixture(scope="module")
def loss_free(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    code, got, err, _ = stepcmd_through_proxy(tmp_path_factory.mktemp("loss"), 0.0, 0)
    assert code == 0 and got["source"] == "vehicle log", err
    return got


def _report(loss: float, seed: int, got: dict[str, Any], deltas: dict[str, float], err: str) -> None:
    """The run's figures on stdout (``pytest -s``): metric deltas, gaps, download, retries."""
    lines = [ln.removeprefix("stepcmd: ") for ln in err.splitlines()
             if ln.startswith(("stepcmd: telemetry in", "stepcmd: vehicle log", "stepcmd: link"))]
    print(f"\n{100 * loss:.0f} % loss, seed {seed}, graded from the {got['source']}: "
          + ", ".join(f"{k} {100 * v:+.2g} %" for k, v in deltas.items())
          + "".join(f"\n  {ln}" for ln in lines))


def _deltas(got: dict[str, Any], ref: dict[str, Any]) -> dict[str, float]:
    """Relative change of each graded metric against the loss-free run."""
    return {k: (got[k] - ref[k]) / abs(ref[k]) if ref[k] else got[k] - ref[k] for k in GRADED}


@pytest.mark.parametrize("seed", range(1, LOSS_RUNS + 1))
def test_10pct_loss_grades_within_1pct_of_the_loss_free_run(tmp_path: Path, loss_free: dict[str, Any],
                                                            seed: int) -> None:
    code, got, err, saved = stepcmd_through_proxy(tmp_path, 0.1, seed)
    assert code == 0, err[-2000:]
    assert got["source"] == "vehicle log"
    deltas = _deltas(got, loss_free)
    _report(0.1, seed, got, deltas, err)
    assert got["steady_state_error"] == pytest.approx(loss_free["steady_state_error"], abs=1e-6)
    for k in ("rise_s", "settling_s", "overshoot_pct", "rmse"):
        assert abs(deltas[k]) <= 0.01, (k, got[k], loss_free[k])
    assert "samples missing" in err or "none missing" in err  # the gaps were reported
    assert saved["NAV_DLL_ACT"] == 3 and saved["COM_OF_LOSS_T"] == 1.0  # the failsafe restore arrived
    assert "land refused" not in err and "could not restore" not in err


@pytest.mark.parametrize("seed", range(1, LOSS_RUNS + 1))
def test_30pct_loss_still_grades(tmp_path: Path, loss_free: dict[str, Any], seed: int) -> None:
    code, got, err, saved = stepcmd_through_proxy(tmp_path, 0.3, seed)
    assert code in (0, 1), err[-2000:]
    assert got["passed"] is (code == 0) and "Traceback" not in err
    _report(0.3, seed, got, _deltas(got, loss_free), err)
    assert saved["NAV_DLL_ACT"] == 3 and saved["COM_OF_LOSS_T"] == 1.0
    assert "land refused" not in err and "could not restore" not in err
