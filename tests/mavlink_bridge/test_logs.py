"""The log protocol: the vehicle's loop record listed and downloaded reliably.

Unit tests drive :class:`mavlink_bridge.logs.LogServer` with a fake source; the loopback
tests fly a scripted step in the emulator with its recorder and the bridge on a real UDP
socket, and download log 0 with pymavlink as the client (whole, a byte range, and with
lost chunks re-requested), then parse it with pyulog.
"""

from __future__ import annotations

import io
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyulog import ULog

from fcu.emulator import Emulator, ScriptedCommand
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.loop import LoopConfig
from fcu.modes import FlightMode
from fcu.paramvalues import ParamValues
from fcu.recorder import MODE_CODES, RING_LOG_ID, LoopRecorder
from fcu.telemetry import Snapshot
from mavlink_bridge import MavlinkBridge, MemoryLink, UdpLink
from mavlink_bridge.codec import FrameEncoder, Prepared, mav
from mavlink_bridge.logs import LAST_LOG, LOG_DATA_LEN, TO_THE_END, LogServer
from plant.airframe import load_airframe

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

RATE_HZ = 1000.0
WALL_LIMIT_S = 20.0


@dataclass(frozen=True)
class _Entry:
    id: int
    size: int
    time_utc: int


class _Source:
    def __init__(self, logs: dict[int, bytes]) -> None:
        self.logs = logs
        self.lists = 0
        self.erased = 0

    def list_logs(self) -> list[_Entry]:
        self.lists += 1
        return [_Entry(i, len(b), 1_700_000_000 + i) for i, b in self.logs.items()]

    def log_bytes(self, log_id: int) -> bytes | None:
        return self.logs.get(log_id)

    def erase_logs(self) -> None:
        self.erased += 1
        self.logs.clear()


def _decode(prepared: Prepared) -> mav.MAVLink_message:
    enc = FrameEncoder(1, 1)
    msg = mav.MAVLink(None).parse_char(enc.frame(prepared))
    assert msg is not None
    return msg


def _pump_all(server: LogServer[str]) -> list[tuple[str, mav.MAVLink_message]]:
    out: list[tuple[str, mav.MAVLink_message]] = []
    while server.busy:
        out += [(d, _decode(p)) for d, p in server.pump()]
    return out


def test_a_download_is_paced_by_wall_time() -> None:
    now = [100.0]
    server: LogServer[str] = LogServer(_Source({1: bytes(90_000)}), batch=20, rate_hz=1000.0,
                                       clock=lambda: now[0])
    server.request_data("gcs", 1, 0, TO_THE_END)
    assert len(server.pump()) == 20  # a full bucket to start
    assert server.pump() == []  # no wall time has passed
    now[0] += 0.0051
    assert len(server.pump()) == 5  # 1000 a second
    now[0] += 10.0
    assert len(server.pump()) == 20  # never more than the batch per call


def test_log_data_is_pymavlinks_frame() -> None:
    server: LogServer[str] = LogServer(_Source({1: bytes(range(200))}))
    server.request_data("gcs", 1, 90, 5)
    ((_, prepared),) = server.pump()
    ref = FrameEncoder(1, 1).prepare(mav.MAVLink_log_data_message(1, 90, 5, [90, 91, 92, 93, 94] + [0] * 85))
    assert (prepared.msg_id, prepared.crc_extra, prepared.payload) == (ref.msg_id, ref.crc_extra, ref.payload)


def test_list_answers_each_log_in_range_or_the_no_logs_entry() -> None:
    src = _Source({1: b"a" * 10, 2: b"b" * 20, 3: b"c" * 30})
    server: LogServer[str] = LogServer(src)
    assert server.request_list("gcs", 0, LAST_LOG) == ""
    got = [m for _, m in _pump_all(server)]
    assert [(m.id, m.num_logs, m.last_log_num, m.size, m.time_utc) for m in got] == [
        (1, 3, 3, 10, 1_700_000_001), (2, 3, 3, 20, 1_700_000_002), (3, 3, 3, 30, 1_700_000_003)]
    server.request_list("gcs", 2, 2)
    assert [(m.id, m.last_log_num) for _, m in _pump_all(server)] == [(2, 2)]
    assert server.request_list("gcs", 7, 9) == "log_range" and not server.busy
    assert src.lists == 3  # one snapshot per list request
    none: LogServer[str] = LogServer(None)
    none.request_list("gcs", 0, LAST_LOG)
    assert [(m.id, m.num_logs, m.last_log_num) for _, m in _pump_all(none)] == [(0, 0, 0)]


def test_data_in_90_byte_chunks_to_the_end_or_the_count() -> None:
    log = bytes(i % 251 for i in range(1000))
    server: LogServer[str] = LogServer(_Source({1: log}))
    server.request_data("gcs", 1, 0, TO_THE_END)
    msgs = [m for _, m in _pump_all(server)]
    assert [m.ofs for m in msgs] == list(range(0, 1000, 90))
    assert [m.count for m in msgs] == [90] * 11 + [10]  # the last one shorter
    assert b"".join(bytes(m.data[:m.count]) for m in msgs) == log
    server.request_data("gcs", 1, 95, 100)  # a byte range
    msgs = [m for _, m in _pump_all(server)]
    assert [(m.ofs, m.count) for m in msgs] == [(95, 90), (185, 10)]
    assert b"".join(bytes(m.data[:m.count]) for m in msgs) == log[95:195]
    server.request_data("gcs", 1, 1000, 90)  # at the end: one empty LOG_DATA
    assert [(m.ofs, m.count) for _, m in _pump_all(server)] == [(1000, 0)]
    assert server.request_data("gcs", 9, 0, 90) == "unknown_log" and not server.busy


def test_paced_round_robin_replaced_ended_and_erased() -> None:
    src = _Source({1: bytes(9000)})
    server: LogServer[str] = LogServer(src, batch=4, rate_hz=None)
    server.request_data("a", 1, 0, TO_THE_END)
    server.request_data("b", 1, 0, TO_THE_END)
    first = server.pump()
    assert [d for d, _ in first] == ["a", "b", "a", "b"]  # a budget per call, shared in turn
    server.request_data("a", 1, 4500, 180)  # replaces a's transfer
    dests = [(d, _decode(p).ofs) for d, p in server.pump()]
    assert dests == [("b", 180), ("a", 4500), ("b", 270), ("a", 4590)]  # a's 180 bytes: done
    server.end("b")
    assert not server.busy
    server.request_data("a", 1, 0, TO_THE_END)
    server.request_list("b", 0, LAST_LOG)  # a new snapshot: a's transfer (of the old one) ends
    assert {d for d, _ in _pump_all(server)} == {"b"}
    server.request_data("a", 1, 0, TO_THE_END)
    server.erase()
    assert not server.busy and src.erased == 1


# -- over UDP, with pymavlink as the client ------------------------------------------------
def _firmware() -> Firmware:
    return Firmware(ParamValues.from_gains(load_gain_set("paper"), load_airframe()), "paper")


class _Vehicle:
    """The emulator with its recorder and the bridge on ``udpin:127.0.0.1:0``, ticked by hand."""

    def __init__(self, ring_ticks: int) -> None:
        fw = _firmware()
        self.recorder = LoopRecorder(fw, ring_ticks)
        self.link = UdpLink("udpin:127.0.0.1:0")
        self.bridge = MavlinkBridge(fw, [self.link], loop_rate_hz=RATE_HZ, logs=self.recorder)

        def offboard(f: Firmware) -> None:
            f.set_attitude_target(0.0, 0.0, None)
            f.set_mode(FlightMode.OFFBOARD)
        script = [ScriptedCommand(0.0, lambda f: f.arm()), ScriptedCommand(0.02, offboard),
                  ScriptedCommand(0.3, lambda f: f.set_attitude_target(0.1, 0.0, None))]
        self.emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=self.bridge, script=script,
                            recorder=self.recorder)
        self.snaps: list[Snapshot] = []
        port = self.link.local_addr[1]
        self.gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                              source_component=190)

    def fly(self, ticks: int) -> None:
        for _ in range(ticks):
            self.snaps.append(self.emu.step())

    def close(self) -> None:
        self.gcs.close()
        self.bridge.close()

    def run_until(self, done: Callable[[mav.MAVLink_message], bool], quiet_ticks: int = 60) -> None:
        """Tick (flying on) and hand every received message to ``done`` until it returns True
        or nothing arrived for ``quiet_ticks`` ticks."""
        deadline = time.monotonic() + WALL_LIMIT_S
        quiet = 0
        while quiet < quiet_ticks and time.monotonic() < deadline:
            self.emu.tick()
            got = False
            while (msg := self.gcs.recv_match(blocking=False)) is not None:
                got = True
                if done(msg):
                    return
            quiet = 0 if got else quiet + 1
            time.sleep(0.0001)

    def list_logs(self) -> list[mav.MAVLink_message]:
        entries: list[mav.MAVLink_message] = []

        def on(msg: mav.MAVLink_message) -> bool:
            if msg.get_type() == "LOG_ENTRY":
                entries.append(msg)
                return msg.id == msg.last_log_num
            return False
        for _ in range(5):  # re-sent until answered
            self.gcs.mav.log_request_list_send(1, 1, 0, LAST_LOG)
            self.run_until(on)
            if entries:
                return entries
        raise AssertionError("no LOG_ENTRY")

    def download(self, log_id: int, ofs: int, end: int, lose: Callable[[int], bool] = lambda _ofs: False,
                 rounds: int = 20) -> tuple[bytes, int]:
        """Bytes ``[ofs, end)`` of the log, re-requesting the missing chunks' span until
        complete; ``lose(ofs)`` drops a chunk on its first arrival (a lost datagram).
        Returns the bytes and the number of requests sent."""
        starts = list(range(ofs, end, LOG_DATA_LEN))
        chunks: dict[int, bytes] = {}
        seen: set[int] = set()
        requests = 0

        def on(msg: mav.MAVLink_message) -> bool:
            if msg.get_type() == "LOG_DATA" and msg.id == log_id and msg.count:
                if msg.ofs not in seen and lose(msg.ofs):
                    seen.add(msg.ofs)
                    return False
                seen.add(msg.ofs)
                chunks[msg.ofs] = bytes(msg.data[:msg.count])
            return False
        for _ in range(rounds):
            missing = [s for s in starts if s not in chunks]
            if not missing:
                break
            # One request from the first missing chunk to the last (a new request replaces the
            # one in progress; re-sent chunks cost less than a round trip per hole).
            last = missing[-1]
            self.gcs.mav.log_request_data_send(1, 1, log_id, missing[0],
                                               min(end, last + LOG_DATA_LEN) - missing[0])
            requests += 1
            def done(m: mav.MAVLink_message, last: int = last) -> bool:
                return on(m) or last in chunks
            self.run_until(done, quiet_ticks=30)
        assert all(s in chunks for s in starts), "download incomplete"
        return b"".join(chunks[s] for s in starts), requests


@pytest.fixture
def vehicle() -> Iterator[_Vehicle]:
    v = _Vehicle(ring_ticks=800)
    yield v
    v.close()


def _check_rows(d: dict[str, np.ndarray], snaps: list[Snapshot], first_tick: int) -> None:
    """The rows are the ticks ``first_tick``... as the emulator flew them (row k: tick k's
    setpoint, u, mode; y at k·dt is the snapshot after tick k-1)."""
    n = len(d["timestamp"])
    ks = range(first_tick, first_tick + n)
    assert list(d["timestamp"]) == [round(k * 1e6 / RATE_HZ) for k in ks]
    for i, name in enumerate(("roll_rad", "pitch_rad", "yaw_rad", "z_m")):
        np.testing.assert_allclose(d[f"setpoint[{i}]"], [snaps[k].setpoint[i] for k in ks],
                                   rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(d[f"u[{i}]"], [snaps[k].u[i] for k in ks], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(d[f"y[{i}]"], [getattr(snaps[k - 1], name) if k else 0.0 for k in ks],
                                   rtol=1e-6, atol=1e-7)
    assert list(d["mode"]) == [MODE_CODES.get(snaps[k].mode, 255) for k in ks]


def test_a_client_lists_and_downloads_the_step_record(vehicle: _Vehicle) -> None:
    vehicle.gcs.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    vehicle.fly(1000)  # the step at 0.3 s; the ring keeps the last 800 ticks (0.2..0.999 s)
    flown = list(vehicle.snaps)
    (entry,) = vehicle.list_logs()
    assert (entry.id, entry.num_logs, entry.last_log_num) == (RING_LOG_ID, 1, 0) == (0, 1, 0)
    assert entry.size == len(vehicle.recorder.log_bytes(RING_LOG_ID) or b"")
    assert entry.time_utc > 1_600_000_000
    log, requests = vehicle.download(RING_LOG_ID, 0, entry.size)
    assert requests == 1  # loopback, paced by the vehicle: nothing lost
    d = ULog(io.BytesIO(log)).get_dataset("fcu_loop").data
    assert len(d["timestamp"]) == 800
    _check_rows(d, flown, first_tick=200)
    step = int(np.argmax(d["setpoint[0]"] > 0.05))
    assert d["timestamp"][step] == 300_000 and d["mode"][step] == 14


def test_lost_chunks_are_re_requested_until_complete_and_ranges_work(vehicle: _Vehicle) -> None:
    vehicle.gcs.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    vehicle.fly(600)
    (entry,) = vehicle.list_logs()
    frozen = vehicle.recorder.log_bytes(RING_LOG_ID)
    assert frozen is not None
    whole = bytes(frozen)
    log, requests = vehicle.download(RING_LOG_ID, 0, entry.size,
                                     lose=lambda ofs: (ofs // LOG_DATA_LEN) % 7 == 3)
    assert log == whole and requests > 1
    part, _ = vehicle.download(RING_LOG_ID, 900, 2000)
    assert part == whole[900:2000]
    # At the end: one empty LOG_DATA.
    ends: list[mav.MAVLink_message] = []
    vehicle.gcs.mav.log_request_data_send(1, 1, RING_LOG_ID, entry.size, 90)
    def on_end(m: mav.MAVLink_message) -> bool:
        if m.get_type() == "LOG_DATA":
            ends.append(m)
            return True
        return False
    vehicle.run_until(on_end)
    assert [(m.ofs, m.count) for m in ends] == [(entry.size, 0)]
    # Erase: the next list is a log of no rows.
    vehicle.gcs.mav.log_erase_send(1, 1)
    vehicle.run_until(lambda m: False, quiet_ticks=5)
    (after,) = vehicle.list_logs()
    assert after.size < 8000 and vehicle.recorder.rows < 100
    assert vehicle.bridge.stats().handler_errors == 0


# -- the fcu command: its loop record is log 0, sent by the send process -------------------
def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _fcu_session(*args: str) -> tuple[subprocess.Popen[bytes], mavutil.mavfile]:
    port = _free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "fcu", "--duration", "60", "--mavlink",
                             f"udpin:127.0.0.1:{port}", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        gcs.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is not None:
            return proc, gcs
    proc.kill()
    raise AssertionError("fcu sent no HEARTBEAT")


def _stop(proc: subprocess.Popen[bytes], gcs: mavutil.mavfile) -> None:
    gcs.close()
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=20) == 0


def _entry(gcs: mavutil.mavfile) -> mav.MAVLink_message:
    for _ in range(5):
        gcs.mav.log_request_list_send(1, 1, 0, LAST_LOG)
        entry = gcs.recv_match(type="LOG_ENTRY", blocking=True, timeout=2.0)
        if entry is not None:
            return entry
    raise AssertionError("no LOG_ENTRY")


def test_fcu_serves_its_loop_record_as_log_0() -> None:
    proc, gcs = _fcu_session()
    try:
        time.sleep(1.0)
        entry = _entry(gcs)
        assert (entry.id, entry.num_logs) == (RING_LOG_ID, 1)
        chunks: dict[int, bytes] = {}
        deadline = time.monotonic() + 30
        while len(chunks) * LOG_DATA_LEN < entry.size and time.monotonic() < deadline:
            missing = [o for o in range(0, entry.size, LOG_DATA_LEN) if o not in chunks]
            gcs.mav.log_request_data_send(1, 1, RING_LOG_ID, missing[0],
                                          missing[-1] + LOG_DATA_LEN - missing[0])
            while (m := gcs.recv_match(type="LOG_DATA", blocking=True, timeout=0.5)) is not None:
                if m.count:
                    chunks[m.ofs] = bytes(m.data[:m.count])
        log = b"".join(chunks[o] for o in sorted(chunks))
        assert len(log) == entry.size
        ulog = ULog(io.BytesIO(log))
        t = ulog.get_dataset("fcu_loop").data["timestamp"]
        assert len(t) > 500 and set(np.diff(t)) == {1000}  # every tick at 1 kHz, none missing
        assert ulog.initial_parameters["SDLOG_RING_S"] == pytest.approx(120.0)
    finally:
        _stop(proc, gcs)


def test_sdlog_ring_s_0_turns_the_record_off(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text("SDLOG_RING_S: 0\n")
    proc, gcs = _fcu_session("--params", str(params))
    try:
        entry = _entry(gcs)
        assert (entry.id, entry.num_logs, entry.last_log_num) == (0, 0, 0)  # "no logs"
    finally:
        _stop(proc, gcs)


# -- hostile requests against a real recorder ------------------------------------------------
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(
    st.builds(mav.MAVLink_log_request_list_message, st.sampled_from([0, 1, 7]), st.sampled_from([0, 1, 9]),
              st.integers(0, 2**16 - 1), st.integers(0, 2**16 - 1)),
    st.builds(mav.MAVLink_log_request_data_message, st.sampled_from([0, 1]), st.sampled_from([0, 1]),
              st.integers(0, 3),
              st.one_of(st.sampled_from([0, 89, 90, 2**32 - 1]), st.integers(0, 2**32 - 1)),
              st.one_of(st.sampled_from([0, 1, 90, 2**32 - 1]), st.integers(0, 2**32 - 1))),
    st.builds(mav.MAVLink_log_request_end_message, st.just(1), st.just(1)),
    st.builds(mav.MAVLink_log_erase_message, st.just(1), st.just(1))), min_size=1, max_size=6),
    st.integers(1, 80))
def test_hostile_log_requests_get_well_formed_answers(requests: list[mav.MAVLink_message],
                                                      ticks: int) -> None:
    fw = _firmware()
    rec = LoopRecorder(fw, 50)
    link = MemoryLink("gcs")
    bridge = MavlinkBridge(fw, [link], loop_rate_hz=RATE_HZ, logs=rec, input_budget_s=None)
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=bridge, recorder=rec)
    peer = mav.MAVLink(None, 255, 190)
    for msg in requests:
        link.deliver(msg.pack(peer), ("127.0.0.1", 14550))
        for _ in range(ticks):
            emu.tick()
    for _ in range(400):  # drain what is still being sent
        emu.tick()
    size = None
    for data, _addr in link.take():
        for m in mav.MAVLink(None).parse_buffer(data) or []:
            if m.get_type() == "LOG_ENTRY":
                assert m.id == RING_LOG_ID and m.num_logs in (0, 1)
                size = m.size if m.num_logs else size
            elif m.get_type() == "LOG_DATA":
                assert m.id == RING_LOG_ID and m.count <= LOG_DATA_LEN
    assert bridge.stats().handler_errors == 0
    bridge.close()
    assert size is None or size > 0


def test_log_erase_claiming_to_be_the_vehicle_is_refused() -> None:
    fw = _firmware()
    rec = LoopRecorder(fw, 50)
    link = MemoryLink("gcs")
    bridge = MavlinkBridge(fw, [link], loop_rate_hz=RATE_HZ, logs=rec, input_budget_s=None)
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=bridge, recorder=rec)
    for _ in range(20):
        emu.tick()
    link.deliver(mav.MAVLink_log_erase_message(1, 1).pack(mav.MAVLink(None, 1, 1)), ("127.0.0.1", 14550))
    emu.tick()
    assert rec.rows == 21 and bridge.stats().refused["own_sysid"] == 1
    link.deliver(mav.MAVLink_log_erase_message(1, 1).pack(mav.MAVLink(None, 255, 190)), ("127.0.0.1", 14550))
    emu.tick()
    assert rec.rows < 5  # a ground station's erase empties the ring
    bridge.close()
