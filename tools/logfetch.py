"""Fetch the vehicle's loop-rate record over MAVLink's log protocol, reliably, and read it.

The vehicle records every tick (simulated time, setpoint, output, control input,
saturation, mode and state) into a ring of its last seconds and serves it as log 0 of
PX4's log protocol, a ULog file with one topic ``fcu_loop``:

1. LOG_REQUEST_LIST → one LOG_ENTRY per log (``num_logs`` 0: none); asking freezes
   the ring's copy that is then downloaded;
2. LOG_REQUEST_DATA(id, ofs, count) → LOG_DATA messages of up to :data:`CHUNK` bytes
   from ``ofs`` on (a new request replaces the one being served, as in PX4);
3. LOG_REQUEST_END.

Every datagram may be lost: the list is asked again until it is answered, and a
download (:func:`download`) keeps a map of the chunks received and re-requests the
missing ones (neighbouring holes merged into one request) until the range is complete,
within a wall-time bound. Only what a step needs is fetched (:func:`fetch_record`):
the ULog definitions at the head of the file and the records from a given simulated
time on (the rows are fixed-size ``'D'`` messages, so the offset of a time is
computed from the first and last rows' timestamps); a file of another shape is
downloaded whole. The result is parsed with pyulog.

Everything here runs over a :class:`tools.ground.GroundLink` (its pump keeps the
session's setpoints streaming while the download waits).
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mavlink_bridge.codec import mav
from tools.ground import GroundError, GroundLink, attempt_timeout_s
from tools.looplog import LoopLogError, NoLoopTopic, read_loop_topic

#: Bytes of one LOG_DATA.
CHUNK = 90
#: Sends of LOG_REQUEST_LIST before concluding that the vehicle has no log protocol
#: (about 5 s of wall time).
LIST_ATTEMPTS = 12
#: Wall seconds the answers to earlier list requests are waited for, s.
LIST_SETTLE_S = 0.05
#: Missing chunks this close together are re-requested as one range (re-sending a few
#: received chunks costs less than a round trip); :func:`download` widens the gap to
#: what a request costs at the measured rate, up to the maximum.
MERGE_GAP_CHUNKS = 16
MAX_MERGE_GAP_CHUNKS = 1024
#: Chunks one request must bring for the rate to be measured from it.
RATE_MIN_CHUNKS = 20
#: Bytes of the head fetched first to find the end of the ULog definitions (doubled
#: until a ``'D'`` message shows).
HEAD_BYTES = 8 * 1024
#: Rows fetched before the asked-for time, as a margin against uneven ticks.
MARGIN_ROWS = 50
#: A request's stream counts as over after this many round trips without a LOG_DATA
#: (bounded by :data:`QUIET_MIN_S` .. :data:`QUIET_MAX_S`).
QUIET_RTTS = 3.0
QUIET_MIN_S = 0.005
QUIET_MAX_S = 0.5
#: ULog: the 16-byte file header, then messages of (uint16 size, uint8 type, payload).
ULOG_HEADER_LEN = 16
_MSG_HEADER = struct.Struct("<HB")


class NoLog(GroundError):
    """The vehicle offers no log (or does not speak the log protocol)."""


@dataclass(frozen=True)
class LogEntry:
    """One log the vehicle lists (LOG_ENTRY).

    Attributes
    ----------
    id : int
        Log id.
    size : int
        Bytes.
    time_utc : int
        s since 1970 (0: unknown).
    """

    id: int
    size: int
    time_utc: int


@dataclass(frozen=True)
class DownloadStats:
    """How a download went.

    Attributes
    ----------
    nbytes : int
        Bytes fetched (the ranges asked for).
    requests : int
        LOG_REQUEST_DATA sent (the first of each range included).
    chunks : int
        LOG_DATA received (duplicates and re-sent chunks included).
    wall_s : float
        Wall time, s.
    """

    nbytes: int
    requests: int
    chunks: int
    wall_s: float


@dataclass(frozen=True)
class LoopRecord:
    """The loop record of a time span, one row per tick, in the vehicle's (paper) frame.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Simulated time of each tick, s (the clock of telemetry's ``time_boot_ms``).
    setpoint, y, u : ndarray, shape (n, 4)
        Setpoint, output and control input of roll, pitch, yaw (rad, the paper's FLU
        frame: MAVLink's FRD pitch and yaw are their negatives) and z (m, up; u in the
        law's units).
    saturated, mode, state, failures : ndarray of uint8, shape (n,)
        The mixer's saturation flag, PX4 ``nav_state`` code, vehicle-state code and the
        flags of the units with a fault in force (:data:`fcu.faults.RECORDED_UNITS`; 0 in
        a log without them).
    download : DownloadStats
        How it was fetched.
    """

    t_s: np.ndarray
    setpoint: np.ndarray
    y: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    mode: np.ndarray
    state: np.ndarray
    failures: np.ndarray
    download: DownloadStats


# ------------------------------------------------------------------------ the protocol
def list_attempt_timeout_s(attempt: int) -> float:
    """Wall seconds to wait for the log list after request number ``attempt`` (0 = the first), s.

    0.15 s, growing by 30 % a retry up to 0.6 s: shorter than a command's, because each
    request freezes the record again while the vehicle keeps flying (a lockstep one
    many times faster than real time), and the step must still be in the ring when
    the list arrives.
    """
    return min(0.15 * 1.3 ** attempt, 0.6)


def list_logs(link: GroundLink, attempts: int = LIST_ATTEMPTS) -> list[LogEntry]:
    """The vehicle's logs (LOG_REQUEST_LIST, retried until the whole list arrived).

    Each request makes the vehicle freeze a new copy of its record, so the answer to
    the latest request is the one that describes what will be downloaded: once the
    list is complete, answers still on their way are waited for (:data:`LIST_SETTLE_S`)
    and the latest wins.

    Raises
    ------
    NoLog
        No LOG_ENTRY after ``attempts`` requests: the vehicle has no log protocol.
    """
    entries: dict[int, LogEntry] = {}
    expected: list[int] = []

    def on_entry(msg: Any) -> None:
        expected[:] = [msg.num_logs]
        if msg.num_logs:  # num_logs 0: the "no logs" entry
            entries[msg.id] = LogEntry(msg.id, msg.size, msg.time_utc)

    link.catch_up()
    link.listen("LOG_ENTRY", on_entry)
    try:
        for attempt in range(attempts):
            link.send(mav.MAVLink_log_request_list_message(link.target_system, link.target_component,
                                                           0, 0xFFFF))
            deadline = time.monotonic() + list_attempt_timeout_s(attempt)
            while time.monotonic() < deadline:
                link.pump(0.005)
                if expected and len(entries) >= expected[0]:
                    if attempt:  # an answer to an earlier request may have overtaken the latest one
                        link.pump(LIST_SETTLE_S)
                    return [entries[k] for k in sorted(entries)]
    finally:
        link.listen("LOG_ENTRY", None)
    if expected:
        raise GroundError(f"the log list stayed incomplete ({len(entries)} of {expected[0]} entries)")
    raise NoLog(f"no answer to LOG_REQUEST_LIST after {attempts} tries")


def missing_ranges(have: set[int], first: int, stop: int,
                   merge_gap: int = MERGE_GAP_CHUNKS) -> list[tuple[int, int]]:
    """Runs ``[a, b)`` of chunk indices in ``[first, stop)`` not in ``have``, merged across gaps.

    Two runs separated by at most ``merge_gap`` received chunks become one.

    Examples
    --------
    >>> missing_ranges({0, 1, 3, 9}, 0, 10, merge_gap=2)
    [(2, 9)]
    >>> missing_ranges({0, 1, 3, 9}, 0, 10, merge_gap=0)
    [(2, 3), (4, 9)]
    """
    runs: list[tuple[int, int]] = []
    k = first
    while k < stop:
        if k in have:
            k += 1
            continue
        a = k
        while k < stop and k not in have:
            k += 1
        if runs and a - runs[-1][1] <= merge_gap:
            runs[-1] = (runs[-1][0], k)
        else:
            runs.append((a, k))
    return runs


def _quiet_s(rtt: float) -> float:
    """Silence after which a request's stream counts as over, s.

    :data:`QUIET_RTTS` round trips of ``rtt``, within :data:`QUIET_MIN_S` .. :data:`QUIET_MAX_S`.
    """
    return min(max(QUIET_RTTS * rtt, QUIET_MIN_S), QUIET_MAX_S)


def download(link: GroundLink, entry: LogEntry, start: int, stop: int, *, wall_timeout_s: float,
             progress: Callable[[str], None] | None = None) -> tuple[bytes, DownloadStats]:
    """Bytes ``[start, stop)`` of log ``entry``, complete whatever the loss.

    The range is requested whole, then whatever is missing is re-requested (one range
    at a time, holes closer than what a request costs merged), each request's stream
    counted as over after its last chunk arrives or :data:`QUIET_RTTS` round trips of
    silence. Offsets are asked in whole :data:`CHUNK` s, so every LOG_DATA lands on a
    chunk of the map.

    Raises
    ------
    GroundError
        Still incomplete after ``wall_timeout_s`` wall seconds (how much is missing).
    """
    stop = min(stop, entry.size)
    if start >= stop:
        return b"", DownloadStats(0, 0, 0, 0.0)
    c0, c1 = start // CHUNK, -(-stop // CHUNK)
    chunks: dict[int, bytes] = {}
    counters = {"chunks": 0, "requests": 0}
    first_data, last_data = [0.0], [0.0]  # wall times since the latest request

    def on_data(msg: Any) -> None:
        if msg.id != entry.id or msg.count == 0 or msg.ofs % CHUNK:
            return
        counters["chunks"] += 1
        last_data[0] = time.monotonic()
        first_data[0] = first_data[0] or last_data[0]
        chunks[msg.ofs // CHUNK] = bytes(msg.data[:msg.count])

    t0 = time.monotonic()
    end = t0 + wall_timeout_s
    rtt = attempt_timeout_s(0) / QUIET_RTTS  # until one is measured
    rate = 0.0  # chunks a second while a request streams (0: not measured yet)
    link.catch_up()
    link.listen("LOG_DATA", on_data)
    try:
        while time.monotonic() < end:
            quiet = _quiet_s(rtt)
            # Re-sending a received chunk costs 1/rate, a request rtt + quiet: merge the
            # holes closer than what a request costs in chunks.
            gap = min(max(int(rate * (rtt + quiet)), MERGE_GAP_CHUNKS), MAX_MERGE_GAP_CHUNKS)
            runs = missing_ranges(set(chunks), c0, c1, gap)
            if not runs:
                break
            for a, b in runs:
                if time.monotonic() >= end:
                    break
                ofs, count = a * CHUNK, min(b * CHUNK, entry.size) - a * CHUNK
                sent = time.monotonic()
                first_data[0] = last_data[0] = 0.0
                link.send(mav.MAVLink_log_request_data_message(link.target_system, link.target_component,
                                                               entry.id, ofs, count))
                counters["requests"] += 1
                before = counters["chunks"]
                quiet = _quiet_s(rtt)
                while (b - 1) not in chunks:
                    link.pump(0.002)
                    now = time.monotonic()
                    if now >= end or now - (last_data[0] or sent) > (quiet if last_data[0] else 2 * quiet):
                        break  # the stream ended early (lost chunks) or the request was lost
                if first_data[0]:
                    rtt = 0.7 * rtt + 0.3 * max(first_data[0] - sent, 1e-4)
                streamed = counters["chunks"] - before
                if streamed >= RATE_MIN_CHUNKS and last_data[0] > first_data[0]:
                    rate = streamed / (last_data[0] - first_data[0])
            if progress is not None:
                have = sum(1 for k in range(c0, c1) if k in chunks)
                progress(f"log: {have} of {c1 - c0} chunks")
    finally:
        link.listen("LOG_DATA", None)
    missing = [k for k in range(c0, c1) if k not in chunks]
    if missing:
        raise GroundError(f"log {entry.id}: {len(missing)} of {c1 - c0} chunks still missing after "
                          f"{wall_timeout_s:g} s (bytes {start}..{stop})")
    data = b"".join(chunks[k] for k in range(c0, c1))
    lo = start - c0 * CHUNK
    stats = DownloadStats(stop - start, counters["requests"], counters["chunks"], time.monotonic() - t0)
    return data[lo:lo + stop - start], stats


def end_transfer(link: GroundLink) -> None:
    """LOG_REQUEST_END: the vehicle stops serving (lost: it stops after its last chunk anyway)."""
    link.send(mav.MAVLink_log_request_end_message(link.target_system, link.target_component))


# ------------------------------------------------------------------------ ULog
@dataclass(frozen=True)
class _Layout:
    """Where the rows of a ULog file of fixed-size data messages are."""

    data_start: int  # offset of the first 'D' message
    row_bytes: int  # bytes of each 'D' message (header included)


def data_layout(head: bytes) -> _Layout | None:
    """The offset and size of the first ``'D'`` message in ``head``; None if none is there yet.

    Raises
    ------
    NoLog
        ``head`` is not a ULog file.
    """
    if len(head) < ULOG_HEADER_LEN or head[:4] != b"ULog":
        raise NoLog("the vehicle's log is not a ULog file")
    ofs = ULOG_HEADER_LEN
    while ofs + _MSG_HEADER.size <= len(head):
        size, kind = _MSG_HEADER.unpack_from(head, ofs)
        if kind == ord("D"):
            return _Layout(ofs, _MSG_HEADER.size + size)
        ofs += _MSG_HEADER.size + size
    return None


def _row_timestamp_us(row: bytes) -> int:
    """The timestamp of a ``'D'`` row (header, uint16 msg_id, then uint64 timestamp first)."""
    return int(struct.unpack_from("<Q", row, _MSG_HEADER.size + 2)[0])


def parse_record(data: bytes, stats: DownloadStats) -> LoopRecord:
    """The ``fcu_loop`` topic of a ULog file (pyulog).

    Raises
    ------
    NoLog
        The file has no ``fcu_loop`` topic (another autopilot's log).
    GroundError
        Not readable.
    """
    try:
        f = read_loop_topic(data).data
    except NoLoopTopic as exc:
        raise NoLog(f"the vehicle's log: {exc}") from exc
    except LoopLogError as exc:
        raise GroundError(f"the vehicle's log cannot be read: {exc}") from exc

    def quad(name: str) -> np.ndarray:
        return np.column_stack([np.asarray(f[f"{name}[{k}]"], dtype=float) for k in range(4)])

    return LoopRecord(t_s=np.asarray(f["timestamp"], dtype=float) / 1e6, setpoint=quad("setpoint"),
                      y=quad("y"), u=quad("u"), saturated=np.asarray(f["saturated"], dtype=np.uint8),
                      mode=np.asarray(f["mode"], dtype=np.uint8),
                      state=np.asarray(f["state"], dtype=np.uint8),
                      failures=np.asarray(f["failures"], dtype=np.uint8) if "failures" in f
                      else np.zeros(len(f["state"]), dtype=np.uint8), download=stats)


def fetch_record(link: GroundLink, since_s: float, until_s: float = math.inf, *, wall_timeout_s: float = 60.0,
                 progress: Callable[[str], None] | None = None) -> LoopRecord:
    """The vehicle's loop record from simulated time ``since_s`` to ``until_s`` (s).

    Lists the logs (which freezes the vehicle's record), fetches the ULog definitions and
    the rows covering ``[since_s, until_s]`` (a few more either side; ``until_s``
    infinite: to the end), or the whole file if its rows are not all of one size, ends
    the transfer and parses it.

    Raises
    ------
    NoLog
        The vehicle lists no log, does not answer the log protocol, or its log is not a
        loop record.
    GroundError
        The log could not be fetched within ``wall_timeout_s`` or read, or it does not
        reach back to ``since_s``.
    """
    entries = list_logs(link)
    if not entries:
        raise NoLog("the vehicle lists no log")
    entry = entries[0]
    end = time.monotonic() + wall_timeout_s
    fetched: list[DownloadStats] = []

    def get(a: int, b: int) -> bytes:
        data, st = download(link, entry, a, b, wall_timeout_s=max(end - time.monotonic(), 0.1),
                            progress=progress)
        fetched.append(st)
        return data

    try:
        head_len = min(HEAD_BYTES, entry.size)
        head = get(0, head_len)
        layout = data_layout(head)
        while layout is None and head_len < entry.size:
            head += get(head_len, min(2 * head_len, entry.size))
            head_len = len(head)
            layout = data_layout(head)
        if layout is None:
            raise GroundError("the vehicle's log has no records")
        rows = (entry.size - layout.data_start) // layout.row_bytes
        if (entry.size - layout.data_start) % layout.row_bytes or rows < 2:
            data = head + get(head_len, entry.size)  # not fixed-size rows: the whole file
        else:
            k0, k1 = _row_span(lambda k: _row_timestamp_us(_row(layout, k, head, get)), rows,
                               since_s * 1e6, until_s * 1e6)
            a = layout.data_start + k0 * layout.row_bytes
            data = head[:layout.data_start] + get(a, layout.data_start + (k1 + 1) * layout.row_bytes)
    finally:
        end_transfer(link)
    total = DownloadStats(sum(s.nbytes for s in fetched), sum(s.requests for s in fetched),
                          sum(s.chunks for s in fetched), sum(s.wall_s for s in fetched))
    record = parse_record(data, total)
    if record.t_s.size == 0 or record.t_s[0] > since_s + 1e-6:
        first_s = record.t_s[0] if record.t_s.size else math.nan
        raise GroundError(f"the vehicle's log starts at t = {first_s:.3f} s, after the step at "
                          f"{since_s:.3f} s (a longer SDLOG_RING_S keeps more)")
    return record


def _row(layout: _Layout, k: int, head: bytes, get: Callable[[int, int], bytes]) -> bytes:
    """Row ``k`` (from the head if it holds it, else fetched)."""
    a = layout.data_start + k * layout.row_bytes
    if a + layout.row_bytes <= len(head):
        return head[a:a + layout.row_bytes]
    return get(a, a + layout.row_bytes)


def _row_span(stamp_us: Callable[[int], int], rows: int, since_us: float, until_us: float) -> tuple[int, int]:
    """First and last row (inclusive) to fetch so that ``[since_us, until_us]`` is covered.

    The rows' times are interpolated between the first and last row's and checked
    (``stamp_us`` fetches one row's), with :data:`MARGIN_ROWS` more either side; a
    guess that falls short moves out until it covers.
    """
    t_first, t_last = stamp_us(0), stamp_us(rows - 1)
    per_row = (t_last - t_first) / (rows - 1) if t_last > t_first else 1.0

    def guess(t_us: float) -> int:
        if not math.isfinite(t_us):
            return rows - 1 if t_us > 0 else 0
        return min(max(math.floor((t_us - t_first) / per_row), 0), rows - 1)

    k0 = max(guess(since_us) - MARGIN_ROWS, 0)
    while k0 > 0 and stamp_us(k0) > since_us:
        k0 = max(k0 - 4 * MARGIN_ROWS, 0)  # ticks slower than the average: look earlier
    k1 = min(guess(until_us) + MARGIN_ROWS, rows - 1)
    while k1 < rows - 1 and stamp_us(k1) < until_us:
        k1 = min(k1 + 4 * MARGIN_ROWS, rows - 1)
    return k0, max(k1, k0)
