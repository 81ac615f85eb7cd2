"""Pack, frame and send MAVLink from a child process, off the control loop's core.

Why: in lockstep the loop is CPU-bound on one core, and packing the telemetry,
framing every message per link and the ``sendto`` calls (each one waking the ground
station's process) cost the loop ~40 % of its speed (``bench/bench_loop.py``), while
the second core idles. :class:`OffloadedOutbound` is an
:class:`~mavlink_bridge.outbound.Outbound` that hands the due streams with their
input, and every other message packed (:class:`~mavlink_bridge.codec.Prepared`: id,
``crc_extra``, payload), to a **send process** (``python -m mavlink_bridge.offload``),
which runs an :class:`~mavlink_bridge.outbound.InlineOutbound` over the same sockets
(inherited file descriptors, so ground stations still see one port and their
replies reach the loop process, which keeps reading them).

The hand-over is a pipe carrying :data:`RECORD` records, written once per flush (one
``write`` per flush instead of a ``sendto`` per datagram and link). The send process
reads it every :data:`POLL_S` without blocking, so a write never wakes it (a wake-up
costs the writer more than the write). Records:

* ``STREAMS``: the telemetry streams due now and their input (the snapshot, mode, state,
  home): the send process packs them (:class:`~mavlink_bridge.telemetry.StreamPacker`,
  whose unchanged-key cache lives there) and queues them like a BROADCAST;
* ``BROADCAST``: a prepared message for every link's peers (queued until ``FLUSH``);
* ``DIRECTED``: a prepared message for one link and address (a reply);
* ``PEERS``: the peers a link's receiving side has learned (sent when they change);
* ``FLUSH``: send the queued broadcasts, packetised;
* ``SIGNING``: sign every frame from now on with this key and timestamp floor (or stop
  signing); the key travels only through this private pipe, never on a command line;
* ``RECEIVED``: a frame a link received and when (wall clock), for the tlog: with a tlog
  (``--tlog FILE``) the send process is its one writer (:class:`~mavlink_bridge.outbound.InlineOutbound`
  records what it frames), so received and sent frames are logged in the loop's order.

One process frames everything, so each link keeps one MAVLink sequence and the
loop's order of replies and telemetry. The send side's link counters and its stream
packer's counts are in a small shared file mapping
(:data:`~mavlink_bridge.transport.LINK_STAT_FIELDS` per link, then
:data:`~mavlink_bridge.telemetry.PACKER_COUNTS`) that :meth:`OffloadedOutbound.link_stats`
adds to the receiving side's.

Back-pressure: with ``block=True`` (lockstep: simulated time waits for nothing
else) a flush waits until the pipe has taken everything; paced (``block=False``)
a flush never waits: what the pipe cannot take stays buffered, and beyond
:data:`MAX_BACKLOG` bytes new messages are dropped and counted (``dropped``). If the
send process dies or stalls for :data:`STALL_TIMEOUT_S`, the outbound logs it and
falls back to sending from this process (appending to the same tlog from then on).
"""

from __future__ import annotations

import argparse
import fcntl
import logging
import mmap
import os
import select
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mavlink_bridge.codec import Prepared
from mavlink_bridge.dataclass_struct import DataclassStruct
from mavlink_bridge.outbound import InlineOutbound
from mavlink_bridge.telemetry import PACKER_COUNTS, TelemetryInput
from mavlink_bridge.transport import LINK_STAT_FIELDS, Addr, Link, LinkStats, UdpLink, parse_device
from plant.errors import ConfigError

logger = logging.getLogger(__name__)

#: Record header: kind, link index, message id, crc_extra, n (payload bytes, or peers).
RECORD = struct.Struct("<BBIBB")
#: An IPv4 address and port in a record.
ADDR = struct.Struct("<4sH")
BROADCAST, DIRECTED, PEERS, FLUSH, STREAMS, SIGNING, RECEIVED = 1, 2, 3, 4, 5, 6, 7
#: A SIGNING record's body (n = 1): the 32-byte key and the timestamp floor.
_SIGNING_BODY = struct.Struct("<32sQ")
_FLUSH_RECORD = RECORD.pack(FLUSH, 0, 0, 0, 0)
#: A RECEIVED record's time, µs since 1970, before the frame (whose length is in the id field:
#: a signed frame is longer than the 255 that ``n`` holds).
_RECEIVED_US = struct.Struct("<Q")
#: How often the send process looks at the pipe, s (a reply waits at most this long).
POLL_S = 0.001
#: Pipe capacity asked for, bytes (Linux ``F_SETPIPE_SZ``; the system's default elsewhere).
#: Small on purpose: everything in the pipe is telemetry a ground station has not seen
#: yet. 16 KiB is ~4 ms of a lockstep loop's output, four of the send process's polls,
#: so a loop that runs ahead of its send process (lockstep waits for it) is at most
#: that far ahead (1 MiB, tried first, let a lockstep run drift ~40 simulated s ahead of
#: a busy ground tool's view of it).
PIPE_SIZE = 16 << 10
#: Bytes the send process reads at once: the most a pipe holds here (16 KiB asked, 64 KiB by
#: default). It reads into one buffer allocated at start (:func:`serve`): a new ``bytes`` per
#: read, allocated at this size and shrunk to what came, fragments the C heap (1 MiB: RSS grew
#: ~200 MB/h in real time).
READ_SIZE = 1 << 16
#: Paced mode: bytes buffered beyond what the pipe took before new messages are dropped.
MAX_BACKLOG = 4 << 20
#: A send process that takes nothing for this long (wall s) is given up on.
STALL_TIMEOUT_S = 5.0
#: Longest the constructor waits for the send process to report ready, wall s.
START_TIMEOUT_S = 10.0
_READY = b"R"
#: Niceness the send process adds to its own: when it shares a core with the loop, the loop wins.
NICE = 5
_STAT_SLOTS = len(LINK_STAT_FIELDS)
#: A STREAMS record's telemetry input: every field of the snapshot and of the rest of the
#: input, in the format derived from the two dataclasses.
_INPUT: DataclassStruct[TelemetryInput] = DataclassStruct(TelemetryInput)
_ID = struct.Struct("<I")
#: A STREAMS record's ids are decoded into a list, one ``_ID`` at a time, never into a tuple of
#: their count: ``tuple()`` of a generator allocates a guessed size and shrinks it, and CPython
#: 3.11 puts freed tuples of 20 items in a free list it never takes from (it takes up to 19).
#: Either way the freed tuples filled the interpreter's free lists (2000 tuples each), and the
#: send process's memory grew a few MB in its first hour.


@dataclass(frozen=True)
class Record:
    """One decoded record (see the module docstring); ``prepared`` for BROADCAST and DIRECTED;
    ``frame`` for RECEIVED, with ``timestamp`` its wall time (µs since 1970; SIGNING: the floor)."""

    kind: int
    link: int
    prepared: Prepared | None = None
    addrs: tuple[Addr, ...] = ()
    due: Sequence[int] = ()  # a list once decoded (see _ID)
    inp: TelemetryInput | None = None
    key: bytes | None = None
    timestamp: int = 0
    frame: bytes = b""


def _addr_bytes(addr: Addr) -> bytes:
    return ADDR.pack(socket.inet_aton(addr[0]), addr[1])


def encode_prepared(prepared: Prepared, link: int = 0, addr: Addr | None = None) -> bytes:
    """A BROADCAST record of ``prepared``, or a DIRECTED one to ``addr`` (IPv4) on ``link``."""
    head = RECORD.pack(BROADCAST if addr is None else DIRECTED, link, prepared.msg_id, prepared.crc_extra,
                       len(prepared.payload))
    return head + prepared.payload if addr is None else head + _addr_bytes(addr) + prepared.payload


def encode_peers(link: int, addrs: Sequence[Addr]) -> bytes:
    """A PEERS record: the broadcast targets of link ``link`` (at most 255)."""
    addrs = list(addrs)[:255]
    return RECORD.pack(PEERS, link, 0, 0, len(addrs)) + b"".join(_addr_bytes(a) for a in addrs)


def encode_streams(due: Sequence[int], inp: TelemetryInput) -> bytes:
    """A STREAMS record: the ids of the ``due`` streams (at most 255) and their input."""
    due = list(due)[:255]
    return (RECORD.pack(STREAMS, 0, 0, 0, len(due)) + _INPUT.pack(inp)
            + b"".join(_ID.pack(i) for i in due))


def encode_signing(key: bytes | None, timestamp: int) -> bytes:
    """A SIGNING record: sign with ``key`` (32 bytes) from ``timestamp`` up, or stop signing (None)."""
    if key is None:
        return RECORD.pack(SIGNING, 0, 0, 0, 0)
    return RECORD.pack(SIGNING, 0, 0, 0, 1) + _SIGNING_BODY.pack(key, timestamp)


def encode_received(link: int, frame: bytes | bytearray, utc_us: int) -> bytes:
    """A RECEIVED record: ``frame`` came in on link ``link`` at ``utc_us`` (µs since 1970)."""
    return RECORD.pack(RECEIVED, link, len(frame), 0, 0) + _RECEIVED_US.pack(utc_us) + frame


def encode_flush() -> bytes:
    """A FLUSH record."""
    return _FLUSH_RECORD


def decode_records(buf: bytes | bytearray | memoryview) -> tuple[list[Record], int]:
    """The complete records at the start of ``buf`` and how many bytes they take.

    ``buf`` may be a view of a reused buffer: every record owns copies of what it keeps.

    Raises ValueError on a record kind that does not exist (the stream is corrupt).
    """
    out: list[Record] = []
    pos, end = 0, len(buf)
    while pos + RECORD.size <= end:
        kind, link, msg_id, crc_extra, n = RECORD.unpack_from(buf, pos)
        body = pos + RECORD.size
        if kind == BROADCAST:
            stop = body + n
            if stop > end:
                break
            out.append(Record(kind, link, Prepared(msg_id, crc_extra, bytes(buf[body:stop]))))
        elif kind == DIRECTED:
            stop = body + ADDR.size + n
            if stop > end:
                break
            raw, port = ADDR.unpack_from(buf, body)
            out.append(Record(kind, link, Prepared(msg_id, crc_extra, bytes(buf[body + ADDR.size:stop])),
                              ((socket.inet_ntoa(raw), port),)))
        elif kind == PEERS:
            stop = body + n * ADDR.size
            if stop > end:
                break
            addrs = tuple([(socket.inet_ntoa(raw), port) for raw, port in  # exact size, see _ID
                           (ADDR.unpack_from(buf, body + i * ADDR.size) for i in range(n))])
            out.append(Record(kind, link, None, addrs))
        elif kind == FLUSH:
            stop = body
            out.append(Record(kind, link))
        elif kind == STREAMS:
            ids = body + _INPUT.size
            stop = ids + n * _ID.size
            if stop > end:
                break
            due = [i for (i,) in _ID.iter_unpack(buf[ids:stop])]
            out.append(Record(kind, link, due=due, inp=_INPUT.unpack_from(buf, body)))
        elif kind == SIGNING:
            stop = body + (_SIGNING_BODY.size if n else 0)
            if stop > end:
                break
            key, ts = _SIGNING_BODY.unpack_from(buf, body) if n else (None, 0)
            out.append(Record(kind, link, key=key, timestamp=ts))
        elif kind == RECEIVED:
            frame = body + _RECEIVED_US.size
            stop = frame + msg_id
            if stop > end:
                break
            (us,) = _RECEIVED_US.unpack_from(buf, body)
            out.append(Record(kind, link, timestamp=us, frame=bytes(buf[frame:stop])))
        else:
            raise ValueError(f"record kind {kind} at byte {pos}: the stream is corrupt")
        pos = stop
    return out, pos


def apply_records(out: InlineOutbound, records: Sequence[Record]) -> None:
    """Carry out ``records`` on ``out`` (the send process's side)."""
    for rec in records:
        if rec.kind == BROADCAST:
            assert rec.prepared is not None
            out.broadcast(rec.prepared)
        elif rec.kind == DIRECTED:
            assert rec.prepared is not None
            out.send_to(rec.link, rec.addrs[0], rec.prepared)
        elif rec.kind == STREAMS:
            assert rec.inp is not None
            out.broadcast_streams(rec.due, rec.inp)
        elif rec.kind == PEERS:
            link = out.links[rec.link]
            if isinstance(link, UdpLink):
                link.set_peers(list(rec.addrs))
        elif rec.kind == SIGNING:
            out.set_signing(rec.key, rec.timestamp)
        elif rec.kind == RECEIVED:
            out.received(rec.link, rec.frame, rec.timestamp / 1e6)
        else:
            out.flush()


class _SharedStats:
    """The send process's counters in a file mapping shared by the two processes: per link
    :data:`LINK_STAT_FIELDS`, then :data:`PACKER_COUNTS`."""

    def __init__(self, n_links: int, fd: int | None = None) -> None:
        self._struct = struct.Struct(f"<{n_links * _STAT_SLOTS + len(PACKER_COUNTS)}q")
        self._n = n_links
        self._file = None
        if fd is None:
            self._file = tempfile.TemporaryFile()  # lives as long as this object
            self._file.truncate(self._struct.size)
            fd = self._file.fileno()
        self.fd = fd
        self._map = mmap.mmap(fd, self._struct.size)

    def write(self, stats: Sequence[LinkStats], counts: Mapping[str, int]) -> None:
        values = [getattr(s, f) for s in stats for f in LINK_STAT_FIELDS]
        self._struct.pack_into(self._map, 0, *values, *(counts[k] for k in PACKER_COUNTS))

    def read(self) -> tuple[tuple[LinkStats, ...], dict[str, int]]:
        values = self._struct.unpack_from(self._map, 0)
        links = tuple([LinkStats(*values[i * _STAT_SLOTS:(i + 1) * _STAT_SLOTS]) for i in range(self._n)])
        return links, dict(zip(PACKER_COUNTS, values[self._n * _STAT_SLOTS:], strict=True))

    def close(self) -> None:
        self._map.close()
        if self._file is not None:
            self._file.close()


class OffloadedOutbound:
    """An :class:`~mavlink_bridge.outbound.Outbound` that packs, frames and sends in a child process.

    Parameters
    ----------
    links : sequence of UdpLink
        The bridge's links (UDP only: the child needs their sockets). :meth:`close`
        closes them.
    sysid, compid : int
        Our MAVLink system and component id.
    block : bool
        Wait for the pipe when it is full (lockstep) instead of buffering, then dropping.
    poll_s : float
        The send process's polling period, s.
    tlog : Path or None
        The .tlog the send process records every frame in (appended to; a fall-back to this
        process goes on appending); None: no log.
    """

    def __init__(self, links: Sequence[Link], sysid: int, compid: int, *, block: bool = False,
                 poll_s: float = POLL_S, tlog: Path | None = None) -> None:
        udp = [link for link in links if isinstance(link, UdpLink)]
        if len(udp) != len(links) or any(link.fileno() is None for link in udp):
            raise ConfigError("the send process needs open UDP links")
        if not (0 < poll_s <= 1.0):
            raise ConfigError(f"poll_s must be in (0, 1] s, got {poll_s!r}")
        self.links: tuple[UdpLink, ...] = tuple(udp)
        self._ids = (sysid, compid)
        self._block = block
        self._buf = bytearray()
        self._peers: list[list[Addr]] = [[] for _ in self.links]
        self._inline: InlineOutbound | None = None
        self._closed = False
        self._final: tuple[tuple[LinkStats, ...], dict[str, int]] | None = None
        self._signing: tuple[bytes | None, int] = (None, 0)  # kept for a fall-back
        self._tlog = tlog
        self.recording = tlog is not None
        #: Messages dropped because the send process lagged (paced mode) or died.
        self.dropped = 0
        self._stats = _SharedStats(len(self.links))
        fds = [fd for fd in (link.fileno() for link in self.links) if fd is not None]  # all open: checked
        specs = [f"{fd}={link.device}={self._peer_text(link.default_peer)}"
                 for fd, link in zip(fds, self.links, strict=True)]
        read_fd, self._write_fd = os.pipe()
        try:
            if hasattr(fcntl, "F_SETPIPE_SZ"):
                try:
                    fcntl.fcntl(self._write_fd, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
                except OSError:  # above /proc/sys/fs/pipe-max-size: keep the default
                    pass
            os.set_blocking(self._write_fd, False)
            cmd = [sys.executable, "-m", "mavlink_bridge.offload", "--sysid", str(sysid), "--compid",
                   str(compid), "--stats-fd", str(self._stats.fd), "--poll-s", repr(poll_s),
                   *([f"--tlog={tlog}"] if tlog is not None else []), "--", *specs]
            # Own session: a Ctrl-C in the terminal stops the loop process, which then closes
            # the pipe; the send process drains it and exits (it never dies with data queued).
            self._proc = subprocess.Popen(cmd, stdin=read_fd, stdout=subprocess.PIPE,
                                          pass_fds=(*fds, self._stats.fd), start_new_session=True)
        except OSError as exc:
            os.close(self._write_fd)
            self._stats.close()
            raise ConfigError(f"cannot start the send process: {exc}") from exc
        finally:
            os.close(read_fd)
        # Wait until it runs (imports take ~0.1 s): a lockstep loop would otherwise fill the
        # pipe and wait for it on its first ticks.
        assert self._proc.stdout is not None
        ready, _, _ = select.select([self._proc.stdout], [], [], START_TIMEOUT_S)
        if not ready or self._proc.stdout.read(1) != _READY:
            self._stop_process(timeout_s=0.0)
            self._proc.stdout.close()
            self._stats.close()
            raise ConfigError(f"the send process did not start within {START_TIMEOUT_S:g} s")
        self._proc.stdout.close()
        self._blocked_since: float | None = None  # wall time the pipe first refused a write

    @staticmethod
    def _peer_text(addr: Addr | None) -> str:
        return "-" if addr is None else f"{addr[0]}:{addr[1]}"

    @property
    def in_process(self) -> bool:
        """True once the outbound has fallen back to sending from this process."""
        return self._inline is not None

    @property
    def queued(self) -> bool:
        """True if records wait for :meth:`flush` (broadcasts or replies)."""
        return bool(self._buf) or (self._inline is not None and self._inline.queued)

    def broadcast(self, prepared: Prepared) -> None:
        """Hand ``prepared`` to the send process for every link (sent at the next flush)."""
        if self._inline is not None:
            self._inline.broadcast(prepared)
        elif self._room():
            self._buf += encode_prepared(prepared)

    def broadcast_streams(self, due: Sequence[int], inp: TelemetryInput) -> None:
        """Hand the due streams' ids and input to the send process, which packs and queues them."""
        if self._inline is not None:
            self._inline.broadcast_streams(due, inp)
        elif self._room():
            self._buf += encode_streams(due, inp)

    def counters(self) -> Mapping[str, int]:
        """The stream packer's counts (the send process's, plus this process's after a fall-back)."""
        sent = self._final[1] if self._final is not None else self._stats.read()[1]
        if self._inline is None:
            return sent
        return {k: v + self._inline.counters()[k] for k, v in sent.items()}

    def send_to(self, link: int, addr: Addr, prepared: Prepared) -> None:
        """Hand a reply for ``addr`` on link ``link`` to the send process (sent at the next flush,
        in order with the broadcasts)."""
        if self._inline is not None:
            self._inline.send_to(link, addr, prepared)
        elif self._room():
            self._buf += encode_prepared(prepared, link, addr)

    def received(self, link: int, frame: bytes | bytearray) -> None:
        """Hand ``frame``, received on link ``link`` now, to the send process's tlog (in order
        with the replies it causes); nothing without a tlog."""
        if not self.recording:
            return
        if self._inline is not None:
            self._inline.received(link, frame)
        elif self._room():
            self._buf += encode_received(link, frame, int(time.time() * 1e6))

    def set_signing(self, key: bytes | None, timestamp: int) -> None:
        """Have the send process sign every frame from now on with ``key`` (None: unsigned),
        timestamps from ``timestamp`` up; in order with the messages handed over before."""
        self._signing = (key, timestamp)
        if self._inline is not None:
            self._inline.set_signing(key, timestamp)
        else:  # never dropped: a lost key change would leave the links signing with the old key
            self._buf += encode_signing(key, timestamp)

    def _room(self) -> bool:
        if self._block or len(self._buf) <= MAX_BACKLOG:
            return True
        self.dropped += 1
        if self.dropped & (self.dropped - 1) == 0:
            logger.warning("send process lags: %d messages dropped", self.dropped)
        return False

    def flush(self) -> None:
        """Tell the send process the peers learned since the last flush and to send its queue."""
        if self._inline is not None:
            self._inline.flush()
            return
        for i, link in enumerate(self.links):
            peers = link.peers()
            if peers != self._peers[i]:
                self._peers[i] = peers
                self._buf += encode_peers(i, peers)
        self._buf += _FLUSH_RECORD
        self._write(self._block)

    def _write(self, wait: bool) -> None:
        """Write the buffer to the pipe; with ``wait`` until it is empty (or the process is lost)."""
        while self._buf:
            try:
                n = os.write(self._write_fd, self._buf)
            except BlockingIOError:
                n = 0
            except OSError as exc:  # BrokenPipeError: the send process is gone
                self._fall_back(f"the send process is gone ({exc})")
                return
            if n:
                del self._buf[:n]
                self._blocked_since = None
                continue
            now = time.monotonic()
            if self._blocked_since is None:
                self._blocked_since = now
            elif now - self._blocked_since > STALL_TIMEOUT_S:
                self._fall_back(f"the send process took nothing for {STALL_TIMEOUT_S:g} s")
                return
            if not wait:
                return
            select.select([], [self._write_fd], [], 0.1)
            if self._proc.poll() is not None:
                self._fall_back(f"the send process exited with status {self._proc.returncode}")
                return

    def _fall_back(self, why: str) -> None:
        """Send from this process from now on (new sequence numbers; the unsent buffer is lost;
        the tlog appended to from here, after what the send process wrote)."""
        logger.error("%s: sending from the loop process from now on (%d bytes of queued messages lost)",
                     why, len(self._buf))
        self.dropped += 1
        self._buf.clear()
        self._stop_process(timeout_s=0.0)  # dead or stalled: do not wait for it
        try:
            self._inline = InlineOutbound(self.links, *self._ids, tlog=self._tlog)
        except OSError as exc:
            logger.error("tlog %s: cannot reopen it (%s): no tlog from now on", self._tlog, exc)
            self._inline = InlineOutbound(self.links, *self._ids)
            self.recording = False
        if self._signing[0] is not None:
            self._inline.set_signing(*self._signing)

    def _stop_process(self, timeout_s: float) -> None:
        """Close the pipe (end of file for the send process) and reap it, killing it after ``timeout_s``."""
        if self._write_fd >= 0:
            os.close(self._write_fd)
            self._write_fd = -1
        try:
            self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()

    def link_stats(self) -> tuple[LinkStats, ...]:
        """Each link's counters: its receiving side (this process) plus the send process's."""
        sent = self._final[0] if self._final is not None else self._stats.read()[0]
        return tuple(link.stats() + s for link, s in zip(self.links, sent, strict=True))

    def close(self) -> None:
        """Flush, let the send process send everything and exit, then close the links."""
        if self._closed:
            return
        self._closed = True
        self.flush()
        if self._inline is None:
            self._write(wait=True)
            self._stop_process(timeout_s=STALL_TIMEOUT_S)
        self._final = self._stats.read()
        self._stats.close()
        for link in self.links:
            link.close()
        if self._inline is not None and self._inline.tlog is not None:
            self._inline.tlog.close()


# ---------------------------------------------------------------------------- the send process
def serve(fd: int, out: InlineOutbound, stats: _SharedStats, poll_s: float = POLL_S) -> None:
    """Read records from ``fd`` until end of file and carry them out on ``out`` (the send process).

    ``fd`` is read without blocking; when it is empty the process sleeps ``poll_s``. Every
    read lands in one buffer allocated here, after the unfinished record the last read left
    (moved to the front), and is decoded from a view of it: no ``bytes`` object of the read's
    size per read (see :data:`READ_SIZE`).

    Raises ValueError if the stream is corrupt (a record longer than :data:`READ_SIZE`).
    """
    os.set_blocking(fd, False)
    buf = bytearray(2 * READ_SIZE)  # an unfinished record (< READ_SIZE) and one read
    view = memoryview(buf)
    have = 0  # bytes at the front of buf not decoded yet
    while True:
        try:
            n = os.readv(fd, (view[have:have + READ_SIZE],))
        except BlockingIOError:
            time.sleep(poll_s)
            continue
        if not n:
            break
        have += n
        records, used = decode_records(view[:have])
        have -= used
        if have >= READ_SIZE:
            raise ValueError(f"{have} bytes without a complete record: the stream is corrupt")
        if used and have:
            view[:have] = view[used:used + have]  # a memmove of the unfinished record
        apply_records(out, records)
        stats.write([link.stats() for link in out.links], out.counters())  # a list: see _ID
    out.flush()
    stats.write(out.link_stats(), out.counters())


def _link_spec(text: str) -> tuple[int, str, Addr | None]:
    fd, device, peer = text.split("=")
    if peer == "-":
        return int(fd), device, None
    host, port = peer.rsplit(":", 1)
    return int(fd), device, (host, int(port))


def main(argv: Sequence[str] | None = None) -> int:
    """The send process: ``python -m mavlink_bridge.offload --sysid N --compid N --stats-fd FD
    [--tlog FILE] -- FD=DEVICE=HOST:PORT|-...``, records on stdin (started by :class:`OffloadedOutbound`)."""
    ap = argparse.ArgumentParser(prog="mavlink_bridge.offload", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sysid", type=int, required=True)
    ap.add_argument("--compid", type=int, required=True)
    ap.add_argument("--stats-fd", type=int, required=True)
    ap.add_argument("--poll-s", type=float, default=POLL_S)
    ap.add_argument("--tlog", type=Path)
    ap.add_argument("links", nargs="*", type=_link_spec)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="fcu send process: %(message)s", stream=sys.stderr)
    links = [UdpLink.adopt(socket.socket(fileno=fd), parse_device(device), peer)
             for fd, device, peer in args.links]
    stats = _SharedStats(len(links), args.stats_fd)
    try:
        out = InlineOutbound(links, args.sysid, args.compid, tlog=args.tlog)
    except OSError as exc:  # before READY: the loop process sees a failed start
        logger.error("tlog %s: %s", args.tlog, exc.strerror or exc)
        stats.close()
        return 2
    os.nice(NICE)  # yield to the loop process when the two share a core
    try:
        os.write(sys.stdout.fileno(), _READY)  # the loop process waits for this (unbuffered:
    except BrokenPipeError:                    # nothing left for the interpreter to flush at exit)
        # The loop process is gone (killed while starting): nothing to send for, and no error.
        stats.close()
        return 0
    finally:
        sys.stdout.close()
    try:
        serve(sys.stdin.fileno(), out, stats, args.poll_s)
    except ValueError as exc:
        logger.error("%s", exc)
        return 3
    finally:
        stats.close()
        if out.tlog is not None:
            out.tlog.close()  # what the last second buffered
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
