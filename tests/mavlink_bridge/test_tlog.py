"""Telemetry logs (mavlink_bridge.tlog): MAVProxy's .tlog of every frame the vehicle sends and
receives, read back with pymavlink (``mavutil`` and ``mavlogdump.py``), inline, through the
send process, after a fall-back, and from the real ``fcu --log DIR`` process."""

from __future__ import annotations

import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.loop import LoopConfig
from mavlink_bridge import MavlinkBridge, UdpLink
from mavlink_bridge.codec import FrameEncoder
from mavlink_bridge.offload import RECEIVED, OffloadedOutbound, decode_records, encode_received
from mavlink_bridge.outbound import InlineOutbound, Outbound
from mavlink_bridge.signing import Signer, SigningClock
from mavlink_bridge.tlog import SENT_LINK, TIMESTAMP, TlogWriter, split_frames
from mavlink_bridge.transport import Link
from tests.mavlink_bridge.helpers import RATE_HZ, Rig, new_parser, read_tlog

WALL_LIMIT_S = 10.0
ROOT = Path(__file__).resolve().parents[2]
MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"


def _records(path: Path) -> list[tuple[int, bytes]]:
    """(timestamp µs with its link bits, frame) of every record, cut by the frames' headers."""
    data = path.read_bytes()
    out, pos = [], 0
    while pos < len(data):
        (us,) = TIMESTAMP.unpack_from(data, pos)
        frame = next(split_frames(data[pos + TIMESTAMP.size:]))
        out.append((us, frame))
        pos += TIMESTAMP.size + len(frame)
    return out


def _frame(msg: Any, sysid: int = 255, compid: int = 190, seq: int = 0) -> bytes:
    enc = FrameEncoder(sysid, compid)
    enc.seq = seq
    return enc.encode(msg, sanitize=False)[0]


HEARTBEAT = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
ARM = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0)


# ---------------------------------------------------------------------------- the writer
def test_records_are_a_big_endian_microsecond_stamp_then_the_frame(tmp_path: Path) -> None:
    path = tmp_path / "a.tlog"
    tlog = TlogWriter(path, clock=lambda: 1_700_000_000.0)
    hb, arm = _frame(HEARTBEAT), _frame(ARM, seq=1)
    tlog.sent(hb)
    tlog.received(arm, link=1, utc_s=1_700_000_000.5)
    tlog.received(hb, link=7)  # later links share link number 2
    assert path.read_bytes() == b""  # buffered
    tlog.close()
    assert _records(path) == [(1_700_000_000_000_000 | SENT_LINK, hb), (1_700_000_000_500_000 | 1, arm),
                              (1_700_000_000_500_000 | 2, hb)]  # never back in time
    msgs = read_tlog(path)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "COMMAND_LONG", "HEARTBEAT"]
    assert [m._link for m in msgs] == [3, 1, 2]
    assert msgs[1]._timestamp == pytest.approx(1_700_000_000.5)
    assert tlog.frames == 3 and tlog.errors == tlog.lost == 0
    tlog.sent(hb)  # closed: ignored, never raises
    tlog.close()


def test_the_writer_flushes_at_its_size_and_after_its_time(tmp_path: Path) -> None:
    now = [100.0]
    path = tmp_path / "a.tlog"
    hb = _frame(HEARTBEAT)
    tlog = TlogWriter(path, clock=lambda: now[0], flush_bytes=3 * (TIMESTAMP.size + len(hb)), flush_s=1.0)
    tlog.sent(hb)
    tlog.sent(hb)
    assert path.stat().st_size == 0
    tlog.sent(hb)  # the third record fills the buffer
    assert path.stat().st_size == 3 * (TIMESTAMP.size + len(hb))
    tlog.sent(hb)
    now[0] += 1.01
    tlog.sent(hb)  # a second after the last write
    assert path.stat().st_size == 5 * (TIMESTAMP.size + len(hb))
    tlog.close()


def test_appends_to_an_existing_log_and_truncates_when_asked(tmp_path: Path) -> None:
    path = tmp_path / "a.tlog"
    hb = _frame(HEARTBEAT)
    for _ in range(2):
        tlog = TlogWriter(path)
        tlog.sent(hb)
        tlog.close()
    assert len(_records(path)) == 2
    tlog = TlogWriter(path, truncate=True)
    tlog.close()
    assert path.read_bytes() == b""
    assert path.stat().st_mode & 0o777 == 0o644 & ~_umask()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_failing_disk_is_counted_and_logged_once_never_raised(caplog: pytest.LogCaptureFixture) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    tlog = TlogWriter(Path("/dev/full"), flush_bytes=1)  # every write: ENOSPC
    with caplog.at_level(logging.ERROR, logger="mavlink_bridge.tlog"):
        for _ in range(5):
            tlog.sent(_frame(HEARTBEAT))
        tlog.close()
    assert tlog.errors == 5 and tlog.lost == 5 and tlog.frames == 5
    assert caplog.text.count("write failed") == 1
    assert not tlog._buf  # nothing kept: memory stays bounded


def test_split_frames_cuts_whole_frames_signed_or_not_and_stops_at_garbage() -> None:
    signer = Signer(bytes(range(32)), 0, SigningClock(1))
    enc = FrameEncoder(1, 1, signer)
    signed = enc.encode(ARM)[0]
    plain = _frame(HEARTBEAT)
    assert len(signed) == len(_frame(ARM)) + 13
    assert list(split_frames(plain + signed + plain)) == [plain, signed, plain]
    assert list(split_frames(plain + b"\x00garbage" + plain)) == [plain]
    assert list(split_frames(plain + signed[:-1])) == [plain]  # a cut frame is left out
    assert list(split_frames(b"")) == []


def test_a_received_record_round_trips_through_the_pipe_format() -> None:
    signed = FrameEncoder(1, 1, Signer(bytes(32), 0, SigningClock(1))).encode(
        mav.MAVLink_statustext_message(6, b"x" * 50))[0]
    frames = [_frame(HEARTBEAT), signed, bytes(range(256)) + bytes(30)]  # up to the longest frame, 280 B
    data = b"".join(encode_received(i, f, 1_700_000_000_000_000 + i) for i, f in enumerate(frames))
    recs, used = decode_records(data)
    assert used == len(data)
    assert [(r.kind, r.link, r.frame, r.timestamp) for r in recs] == [
        (RECEIVED, i, f, 1_700_000_000_000_000 + i) for i, f in enumerate(frames)]
    assert decode_records(data[:-1])[0] == recs[:2]  # an unfinished record waits for the rest


# ---------------------------------------------------------------------------- the bridge
@pytest.fixture
def gcs() -> Iterator[socket.socket]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    yield s
    s.close()


def _drain(sock: socket.socket) -> list[bytes]:
    out = []
    while True:
        try:
            out.append(sock.recvfrom(65535)[0])
        except BlockingIOError:
            return out


def _fly(gcs: socket.socket, factory: Callable[[tuple[Link, ...], int, int], Outbound],
         during: Callable[[int], None] | None = None) -> tuple[list[bytes], Any]:
    """A lockstep emulator and bridge on one udpout link to ``gcs``, which sends a HEARTBEAT,
    garbage, a frame with a bad checksum and an arm command; the datagrams ``gcs`` got."""
    link = UdpLink(f"udpout:127.0.0.1:{gcs.getsockname()[1]}")
    rig = Rig()
    bridge = MavlinkBridge(rig.fw, [link], loop_rate_hz=RATE_HZ, outbound=factory)
    emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=bridge)
    got: list[bytes] = []
    bad = bytearray(_frame(HEARTBEAT, seq=1))
    bad[-1] ^= 0xFF
    try:
        for k in range(1500):
            if k == 100:
                gcs.sendto(_frame(HEARTBEAT), link.local_addr)
                gcs.sendto(b"garbage", link.local_addr)
                gcs.sendto(bytes(bad), link.local_addr)
                gcs.sendto(_frame(ARM, seq=2), link.local_addr)
                time.sleep(0.05)  # in the socket before the next poll
            if during is not None:
                during(k)
            emu.tick()
            if k % 50 == 0:
                got += _drain(gcs)
    finally:
        bridge.close()  # the send process drains and exits; the tlog is closed
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        more = _drain(gcs)
        got += more
        if not more:
            time.sleep(0.05)
    assert rig.fw.state.armed
    return got, bridge.stats()


def _check(path: Path, got: list[bytes]) -> None:
    recs = _records(path)
    sent = [f for us, f in recs if us & 3 == SENT_LINK]
    received = [f for us, f in recs if us & 3 != SENT_LINK]
    assert sent == [f for d in got for f in split_frames(d)]  # what the ground got, in its order
    assert received == [_frame(HEARTBEAT), _frame(ARM, seq=2)]  # no garbage, no bad checksum
    stamps = [us for us, _ in recs]
    assert stamps == sorted(stamps) and abs(stamps[-1] / 1e6 - time.time()) < 60
    msgs = read_tlog(path)
    kinds = [m.get_type() for m in msgs]
    assert {"HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "COMMAND_LONG", "COMMAND_ACK"} <= set(kinds)
    cmd = kinds.index("COMMAND_LONG")
    ack = kinds.index("COMMAND_ACK")
    assert msgs[cmd]._link == 0 and msgs[cmd].command == mav.MAV_CMD_COMPONENT_ARM_DISARM
    assert cmd < ack and msgs[ack]._link == SENT_LINK
    assert (msgs[ack].command, msgs[ack].result) == (mav.MAV_CMD_COMPONENT_ARM_DISARM,
                                                      mav.MAV_RESULT_ACCEPTED)
    out = subprocess.run([sys.executable, str(MAVLOGDUMP), "--types", "COMMAND_LONG,COMMAND_ACK", str(path)],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    lines = out.splitlines()
    assert len(lines) == 2 and "COMMAND_LONG" in lines[0] and "command : 400" in lines[0]
    assert "COMMAND_ACK" in lines[1] and "result : 0" in lines[1]


def test_inline_the_tlog_holds_what_the_ground_got_and_what_it_sent(tmp_path: Path,
                                                                     gcs: socket.socket) -> None:
    path = tmp_path / "v.tlog"
    got, stats = _fly(gcs, lambda links, s, c: InlineOutbound(links, s, c, tlog=path))
    assert stats.garbage >= 1 and stats.bad_crc == 1  # refused input, left out of the log
    _check(path, got)


def test_through_the_send_process_the_tlog_is_the_same(tmp_path: Path, gcs: socket.socket) -> None:
    path = tmp_path / "v.tlog"
    got, _ = _fly(gcs, lambda links, s, c: OffloadedOutbound(links, s, c, block=True, tlog=path))
    _check(path, got)


def test_after_a_fall_back_the_loop_process_appends_to_the_same_tlog(
        tmp_path: Path, gcs: socket.socket, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "v.tlog"
    outs: list[OffloadedOutbound] = []

    def make(links: tuple[Link, ...], s: int, c: int) -> Outbound:
        outs.append(OffloadedOutbound(links, s, c, block=True, tlog=path))
        return outs[0]

    def kill(k: int) -> None:
        if k == 600:  # past the writer's flush time: its next record writes what it buffered
            time.sleep(1.2)
        elif k == 650:  # the send process has taken those next records
            time.sleep(0.2)
        elif k == 700:  # killed: what it buffered since is lost
            os.kill(outs[0]._proc.pid, signal.SIGKILL)
            outs[0]._proc.wait()
    with caplog.at_level(logging.ERROR, logger="mavlink_bridge.offload"):
        _fly(gcs, make, during=kill)
    assert outs[0].in_process and outs[0].recording
    msgs = read_tlog(path)
    times = [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"]
    assert times[0] < 600 and times[-1] > 1400  # before the kill (from the child) and after (appended)
    assert "COMMAND_ACK" in [m.get_type() for m in msgs]


def test_without_a_tlog_nothing_is_recorded() -> None:
    out = InlineOutbound([], 1, 1)
    assert not out.recording and out.tlog is None
    out.received(0, _frame(HEARTBEAT))  # nothing to do, no error
    out.close()


# ---------------------------------------------------------------------------- the fcu process
@pytest.mark.parametrize("inline", [False, True], ids=["send-process", "no-send-process"])
def test_fcu_log_dir_writes_a_tlog_mavlogdump_reads(tmp_path: Path, gcs: socket.socket, inline: bool) -> None:
    port = gcs.getsockname()[1]
    cmd = [sys.executable, "-m", "fcu", "--log", str(tmp_path / "logs"), "--speedup", "max",
           "--duration", "30", "--mavlink", f"udpout:127.0.0.1:{port}",
           *(["--no-send-process"] if inline else [])]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    acked = False
    try:
        deadline = time.monotonic() + 3 * WALL_LIMIT_S
        vehicle = None
        while time.monotonic() < deadline and proc.poll() is None and not acked:
            try:
                data, vehicle = gcs.recvfrom(65535)
            except BlockingIOError:
                time.sleep(0.001)
                continue
            msgs = new_parser().parse_buffer(data) or []
            if vehicle is not None and any(m.get_type() == "HEARTBEAT" for m in msgs):
                gcs.sendto(_frame(HEARTBEAT) + _frame(ARM, seq=1), vehicle)
            acked = any(m.get_type() == "COMMAND_ACK" for m in msgs)
        _, err = proc.communicate(timeout=6 * WALL_LIMIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert acked
    tlogs = list((tmp_path / "logs").glob("*/*.tlog"))
    assert len(tlogs) == 1 and tlogs[0].parent.name.count("-") == 2  # DIR/YYYY-MM-DD/HH_MM_SS.tlog
    out = subprocess.run([sys.executable, str(MAVLOGDUMP), str(tlogs[0])], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    kinds = [line.split()[2] for line in out.splitlines() if len(line.split()) > 2]
    for kind in ("HEARTBEAT", "ATTITUDE", "COMMAND_LONG", "COMMAND_ACK"):
        assert kind in kinds, kind
    assert kinds.index("COMMAND_LONG") < kinds.index("COMMAND_ACK")
    attitude = [m for m in read_tlog(tlogs[0]) if m.get_type() == "ATTITUDE"]
    assert len(attitude) > 100 and all(math.isfinite(m.roll) for m in attitude)
