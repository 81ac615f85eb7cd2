"""The send process (mavlink_bridge.offload): same bytes as sending inline, in order, never lost silently."""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.loop import LoopConfig
from fcu.modes import FlightMode, VehicleState
from mavlink_bridge import MavlinkBridge, MemoryLink, UdpLink
from mavlink_bridge import offload as off
from mavlink_bridge.codec import FrameEncoder, Prepared
from mavlink_bridge.offload import (
    OffloadedOutbound,
    Record,
    decode_records,
    encode_flush,
    encode_peers,
    encode_prepared,
    encode_streams,
)
from mavlink_bridge.outbound import InlineOutbound
from mavlink_bridge.telemetry import STREAMS, TelemetryInput
from plant.errors import ConfigError
from tests.mavlink_bridge.helpers import RATE_HZ, Rig, new_parser, snapshot, values_of

WALL_LIMIT_S = 10.0

_prepared = st.builds(Prepared, st.integers(0, 2**24 - 1), st.integers(0, 255),
                      st.binary(min_size=1, max_size=255))
_addr = st.tuples(st.ip_addresses(v=4).map(str), st.integers(0, 65535))
_f = st.floats(allow_nan=False, allow_infinity=False)
_inputs = values_of(TelemetryInput, _f)  # every field, from the type hints: a field added is covered
_record = st.one_of(
    st.builds(lambda due, inp: Record(off.STREAMS, 0, due=list(due), inp=inp),
              st.lists(st.sampled_from([s.msg_id for s in STREAMS]), max_size=13), _inputs),
    st.builds(lambda p: Record(off.BROADCAST, 0, p), _prepared),
    st.builds(lambda link, p, a: Record(off.DIRECTED, link, p, (a,)), st.integers(0, 255), _prepared, _addr),
    st.builds(lambda link, a: Record(off.PEERS, link, None, tuple(a)), st.integers(0, 255),
              st.lists(_addr, max_size=8)),
    st.just(Record(off.FLUSH, 0)),
)


def _encode(rec: Record) -> bytes:
    if rec.kind == off.BROADCAST:
        assert rec.prepared is not None
        return encode_prepared(rec.prepared)
    if rec.kind == off.DIRECTED:
        assert rec.prepared is not None
        return encode_prepared(rec.prepared, rec.link, rec.addrs[0])
    if rec.kind == off.PEERS:
        return encode_peers(rec.link, rec.addrs)
    if rec.kind == off.STREAMS:
        assert rec.inp is not None
        return encode_streams(rec.due, rec.inp)
    return encode_flush()


def _key(rec: Record) -> tuple[object, ...]:
    p = rec.prepared
    return (rec.kind, rec.link, None if p is None else (p.msg_id, p.crc_extra, p.payload), rec.addrs,
            rec.due, rec.inp)


@settings(max_examples=200, deadline=None)
@given(records=st.lists(_record, max_size=30), cuts=st.lists(st.integers(0, 10_000), max_size=5))
def test_records_survive_the_pipe_cut_anywhere(records: list[Record], cuts: list[int]) -> None:
    stream = b"".join(_encode(r) for r in records)
    got: list[Record] = []
    pending = b""
    bounds = sorted({min(c, len(stream)) for c in cuts} | {len(stream)})
    start = 0
    for end in bounds:  # the reader sees the stream in arbitrary pieces, as os.read returns it
        buf = pending + stream[start:end]
        recs, used = decode_records(buf)
        got += recs
        pending, start = buf[used:], end
    assert pending == b""
    assert [_key(r) for r in got] == [_key(r) for r in records]


def test_a_corrupt_stream_is_an_error_not_a_guess() -> None:
    with pytest.raises(ValueError, match="corrupt"):
        decode_records(bytes([9, 0, 0, 0, 0, 0, 0, 0]))


@pytest.fixture
def sinks() -> Iterator[list[socket.socket]]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
        s.settimeout(WALL_LIMIT_S)
    yield socks
    for s in socks:
        s.close()


def _links(sinks: list[socket.socket]) -> list[UdpLink]:
    return [UdpLink(f"udpout:127.0.0.1:{s.getsockname()[1]}") for s in sinks]


def _recv_all(sock: socket.socket, n_bytes: int) -> list[bytes]:
    """Datagrams until ``n_bytes`` have arrived (bounded by the socket timeout)."""
    out: list[bytes] = []
    while sum(map(len, out)) < n_bytes:
        out.append(sock.recvfrom(65535)[0])
    return out


def _until_quiet(sock: socket.socket, quiet_s: float = 0.3) -> list[bytes]:
    """Every datagram that arrives until none has for ``quiet_s``."""
    out: list[bytes] = []
    sock.settimeout(quiet_s)
    try:
        while True:
            out.append(sock.recvfrom(65535)[0])
    except TimeoutError:
        return out
    finally:
        sock.settimeout(WALL_LIMIT_S)


def _run(bridge: MavlinkBridge, rig: Rig, seconds: float, request_from: socket.socket | None = None) -> None:
    emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, io_every=10), io=bridge)
    for k in range(round(seconds * RATE_HZ)):
        if request_from is not None and k == 100:  # a ground station asks: a reply and a new peer
            msg = mav.MAVLink_param_request_read_message(1, 1, b"FCU_LAW", -1)
            request_from.sendto(msg.pack(mav.MAVLink(None, 255, 190)), bridge.links[0].local_addr)  # type: ignore[attr-defined]
            time.sleep(0.05)  # in the socket before the next I/O tick
        emu.tick()


def test_the_send_process_sends_the_bytes_inline_sending_would(sinks: list[socket.socket]) -> None:
    asker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    asker.bind(("127.0.0.1", 0))
    streams: dict[str, list[list[bytes]]] = {}
    stats = {}
    try:
        for name, factory in (("inline", InlineOutbound), ("process", OffloadedOutbound)):
            rig = Rig()
            bridge = MavlinkBridge(rig.fw, _links(sinks), loop_rate_hz=RATE_HZ,
                                   outbound=factory)
            _run(bridge, rig, 0.5, asker)
            bridge.close()  # the send process drains before close returns
            stats[name] = bridge.stats()
            streams[name] = [_until_quiet(s) for s in (*sinks, asker)]
    finally:
        asker.close()
    assert streams["process"] == streams["inline"]  # same datagrams, same sequence numbers, same order
    replies = [m for d in streams["process"][-1] for m in new_parser().parse_buffer(d) or []
               if m.get_type() == "PARAM_VALUE"]
    assert [r.param_id for r in replies] == ["FCU_LAW"]  # the reply reached the asker...
    assert len(streams["process"][-1]) > 1  # ...which then got the broadcasts too (a learned peer)
    seqs = [m.get_seq() for d in streams["process"][1] for m in new_parser().parse_buffer(d) or []]
    assert seqs == [i % 256 for i in range(len(seqs))] and len(seqs) > 50  # one sequence, no gaps
    for i in range(2):
        assert stats["process"].links[i].datagrams_out == stats["inline"].links[i].datagrams_out > 0
        assert stats["process"].links[i].bytes_out == stats["inline"].links[i].bytes_out
    assert stats["process"].backlog_dropped == 0
    for name in ("sent", "encode_errors", "nonfinite_sanitized"):  # counted by the send process
        assert getattr(stats["process"], name) == getattr(stats["inline"], name), name
    assert stats["process"].sent > 100


def test_a_dead_send_process_falls_back_to_sending_inline(sinks: list[socket.socket],
                                                          caplog: pytest.LogCaptureFixture) -> None:
    out = OffloadedOutbound(_links(sinks[:1]), 1, 1)
    enc = FrameEncoder(1, 1)
    att = enc.prepare(mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    out.broadcast(att)
    out.flush()
    assert _recv_all(sinks[0], 1)
    os.kill(out._proc.pid, signal.SIGKILL)
    out._proc.wait()
    with caplog.at_level(logging.ERROR, logger="mavlink_bridge.offload"):
        for _ in range(3):
            out.broadcast(att)
            out.flush()
    assert out.in_process and "sending from the loop process" in caplog.text
    assert _recv_all(sinks[0], 1)  # still on the air
    assert out.dropped >= 1
    out.close()


def test_paced_sending_never_waits_for_a_stalled_process(sinks: list[socket.socket],
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(off, "MAX_BACKLOG", 10_000)
    monkeypatch.setattr(off, "STALL_TIMEOUT_S", 0.3)
    out = OffloadedOutbound(_links(sinks[:1]), 1, 1, block=False)
    os.kill(out._proc.pid, signal.SIGSTOP)  # alive but taking nothing
    try:
        att = FrameEncoder(1, 1).prepare(mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
        t0 = time.monotonic()
        worst = 0.0
        while not out.in_process and time.monotonic() - t0 < WALL_LIMIT_S:
            start = time.monotonic()
            for _ in range(500):
                out.broadcast(att)
            out.flush()
            worst = max(worst, time.monotonic() - start)
        assert out.in_process  # given up after STALL_TIMEOUT_S
        assert out.dropped > 0  # the backlog beyond MAX_BACKLOG was dropped, and counted
        assert worst < 0.25  # no flush waited for the stalled process
    finally:
        if out._proc.poll() is None:
            os.kill(out._proc.pid, signal.SIGCONT)
        out.close()


def test_lockstep_sending_waits_for_the_process_and_loses_nothing(sinks: list[socket.socket]) -> None:
    sink = sinks[0]
    sink.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 24)
    seen: list[int] = []
    done = threading.Event()

    def drain() -> None:  # a ground station that keeps up, so loopback UDP drops nothing
        sink.settimeout(0.1)
        while True:
            try:
                data = sink.recvfrom(65535)[0]
            except TimeoutError:
                if done.is_set():
                    return
                continue
            seen.extend(m.time_boot_ms for m in new_parser().parse_buffer(data) or [])

    reader = threading.Thread(target=drain)
    reader.start()
    out = OffloadedOutbound(_links(sinks[:1]), 1, 1, block=True)
    enc = FrameEncoder(1, 1)
    n = 40_000  # about 1.5 MB of records: more than the pipe holds, so flushes must wait
    try:
        for i in range(n):
            out.broadcast(enc.prepare(mav.MAVLink_attitude_message(i, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)))
            if i % 1000 == 999:
                out.flush()
        out.close()
    finally:
        done.set()
        reader.join(WALL_LIMIT_S)
    assert not out.in_process and out.dropped == 0
    assert seen == list(range(n))
    assert out.link_stats()[0].send_errors == 0


def test_the_send_process_needs_udp_links() -> None:
    with pytest.raises(ConfigError, match="UDP"):
        OffloadedOutbound([MemoryLink()], 1, 1)


def test_fcu_falls_back_to_inline_when_the_process_cannot_start(monkeypatch: pytest.MonkeyPatch,
                                                                caplog: pytest.LogCaptureFixture) -> None:
    from tools import fcu_main
    from tools.fcu_main import outbound_factory

    def fail(*args: object, **kwargs: object) -> None:
        raise ConfigError("cannot start the send process: test")
    monkeypatch.setattr(fcu_main, "OffloadedOutbound", fail)
    link = MemoryLink()
    with caplog.at_level(logging.WARNING, logger="fcu"):
        out = outbound_factory(True, lockstep=False)((link,), 1, 1)
    assert isinstance(out, InlineOutbound) and "sending from the loop process" in caplog.text
    assert isinstance(outbound_factory(False, lockstep=True)((link,), 1, 1), InlineOutbound)


def _serve_pieces(pieces: list[bytes], monkeypatch: pytest.MonkeyPatch) -> list[Record]:
    """Records ``serve`` decodes from a real pipe written in ``pieces`` (each read as it comes)."""
    got: list[Record] = []
    monkeypatch.setattr(off, "apply_records", lambda out, records: got.extend(records))

    def no_read(fd: int, n: int) -> bytes:
        raise AssertionError("serve allocates a bytes object per read")
    monkeypatch.setattr(os, "read", no_read)  # it reads into its one buffer instead
    r, w = os.pipe()
    stats = off._SharedStats(0)
    server = threading.Thread(target=off.serve, args=(r, InlineOutbound([], 1, 1), stats, 0.0005))
    server.start()
    try:
        for piece in pieces:
            os.write(w, piece)
            time.sleep(0.002)  # a separate read for most pieces
    finally:
        os.close(w)
        server.join(WALL_LIMIT_S)
        os.close(r)
        stats.close()
    assert not server.is_alive()
    return got


@settings(max_examples=25, deadline=None)
@given(records=st.lists(_record, min_size=1, max_size=30), cuts=st.lists(st.integers(0, 10_000), max_size=6))
def test_the_send_process_reads_records_cut_anywhere_into_one_buffer(records: list[Record],
                                                                     cuts: list[int]) -> None:
    stream = b"".join(_encode(r) for r in records)
    bounds = sorted({min(c, len(stream)) for c in cuts} | {len(stream)})
    pieces = [stream[a:b] for a, b in zip([0, *bounds], bounds, strict=False) if b > a]
    with pytest.MonkeyPatch.context() as mp:
        got = _serve_pieces(pieces, mp)
    assert [_key(r) for r in got] == [_key(r) for r in records]


def test_the_read_buffer_holds_a_full_pipe_after_an_unfinished_record(
        monkeypatch: pytest.MonkeyPatch) -> None:
    big = Record(off.BROADCAST, 0, Prepared(30, 39, bytes(range(255))))
    one = _encode(big)
    stream = one * (3 * off.READ_SIZE // len(one) + 2)
    cut = len(one) // 2  # every later read starts behind half a record
    pieces = [stream[:cut]] + [stream[i:i + off.READ_SIZE] for i in range(cut, len(stream), off.READ_SIZE)]
    got = _serve_pieces(pieces, monkeypatch)
    assert len(got) == len(stream) // len(one) and all(_key(r) == _key(big) for r in got)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _fcu(port: int) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "fcu", "--mavlink", f"udpout:127.0.0.1:{port}",
                             "--duration", "30", "-v"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


def test_killing_fcu_while_it_starts_leaves_no_traceback() -> None:
    port = _free_udp_port()
    timing = _fcu(port)  # how long start-up takes on this machine (to the 'running' line)
    t0 = time.monotonic()
    assert timing.stderr is not None
    while "running" not in timing.stderr.readline():
        assert timing.poll() is None and time.monotonic() - t0 < 30
    startup_s = time.monotonic() - t0
    timing.send_signal(signal.SIGINT)
    _, err = timing.communicate(timeout=30)
    assert timing.returncode == 0 and "Traceback" not in err
    # The send process is started first, so most of these land while it imports, waits to
    # report ready or has just done so, and the loop process is still importing and building.
    for frac in (0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95, 1.1):
        for sig in (signal.SIGKILL, signal.SIGTERM):
            proc = _fcu(port)
            time.sleep(frac * startup_s)
            proc.send_signal(sig)
            # stderr closes when both processes are gone: the send process's words are in it too
            _, err = proc.communicate(timeout=30)
            assert "Traceback" not in err and "Error" not in err, (frac, sig, err)


def test_decoding_allocates_tuples_of_the_size_it_keeps() -> None:
    # A tuple built from a generator is allocated at a guessed size and shrunk; freed, it
    # lands in the interpreter's free list of its final size (up to 2000 per size), which
    # grew the send process's memory for as long as the lists took to fill.
    inp = TelemetryInput(snapshot(), FlightMode.OFFBOARD, VehicleState.ARMED, (47.0, 8.0, 400.0), 1000.0)
    ids = [s.msg_id for s in STREAMS]
    bufs = [encode_streams(ids[:n], inp) + encode_flush() for n in range(1, len(ids) + 1)]
    for i in range(2000):
        decode_records(bufs[i % len(bufs)])
    before = sys.getallocatedblocks()
    for i in range(30_000):
        decode_records(bufs[i % len(bufs)])
    assert sys.getallocatedblocks() - before < 200
