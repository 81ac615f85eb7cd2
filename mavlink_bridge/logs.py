"""The MAVLink log protocol over the vehicle's logs (LOG_REQUEST_LIST, LOG_REQUEST_DATA, ...).

The logs come from a :class:`mavlink_bridge.interfaces.LogSource` (the firmware side:
:class:`fcu.recorder.LoopRecorder` serves its loop-rate record as log 0, a ULog file);
this module only moves bytes, as PX4's ``mavlink_log_handler`` does:

* LOG_REQUEST_LIST(start, end): the source lists its logs (the recorder freezes its
  ring then, copying nothing: one snapshot per list request); one LOG_ENTRY per log with
  ``start ≤ id ≤ end`` (``end`` 0xFFFF: to the last), each with ``num_logs`` (all the
  logs), ``last_log_num`` (the highest id listed), ``size`` (bytes) and ``time_utc`` (s
  since 1970 when it was made). With no logs at all the answer is one LOG_ENTRY with
  id, num_logs and last_log_num 0 (what ArduPilot sends, so a ground station stops
  waiting; ``num_logs`` 0 is what says so). Ids are the source's: the recorder numbers
  from 0, as PX4 does (QGroundControl takes a PX4 vehicle's ids as 0-based).
* LOG_REQUEST_DATA(id, ofs, count): LOG_DATA messages from byte ``ofs`` on, 90 bytes
  each (``count`` field = bytes carried), until ``count`` bytes or the end of the log
  (``count`` 0xFFFFFFFF: to the end); the last is shorter when the range or the log ends
  inside it. A request at or beyond the end gets one LOG_DATA with ``count`` 0 at that
  offset (end of log). A new request replaces the requester's transfer in progress,
  which is how a client re-requests a range it missed. An unknown id gets no answer
  (only a count). A list request ends every transfer in progress (a new snapshot).
* LOG_REQUEST_END: the requester's transfer stops. LOG_ERASE: the source erases its logs
  (the recorder drops the snapshot and empties its ring); every transfer stops.

Nothing is sent at once: :meth:`LogServer.pump` sends at most :data:`LOG_BATCH` messages
per call, round-robin between requesters, and at most :data:`LOG_RATE_HZ` a second of
wall time (a token bucket: a ground station reads at wall-clock speed whatever the
loop's speed-up); the bridge calls it once per link service (every tick when paced,
every :attr:`fcu.loop.LoopConfig.io_every` ticks in lockstep), so a download never floods
the loop or the links (a service of 20 LOG_DATA costs the loop about 70 µs). The data
of a transfer is the snapshot listed before it; a list request during a download makes
a new snapshot and ends the transfer, so a client downloads without listing again
midway (and, having listed more than once, uses the last LOG_ENTRY).
"""

from __future__ import annotations

import struct
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

from mavlink_bridge.codec import Prepared, mav, trim_payload
from mavlink_bridge.interfaces import LogData, LogEntryLike, LogSource

#: LOG_DATA (and LOG_ENTRY) messages a :meth:`LogServer.pump` call may send (per link service).
LOG_BATCH = 20
#: LOG_DATA (and LOG_ENTRY) messages sent per second of wall time at most: 1.8 MB/s of log,
#: 2.2 MB/s on the wire (a 1 kHz paced loop sends :data:`LOG_BATCH` per tick).
LOG_RATE_HZ = 20_000.0
#: Bytes of log per LOG_DATA.
LOG_DATA_LEN = 90
#: LOG_REQUEST_LIST's ``end`` meaning "to the last log".
LAST_LOG = 0xFFFF
#: LOG_REQUEST_DATA's ``count`` meaning "to the end of the log".
TO_THE_END = 0xFFFFFFFF

#: Where replies go (the bridge's reply address); opaque here.
D = TypeVar("D", bound=Hashable)

# LOG_DATA's wire order is ofs, id, count, data[90] (tests compare with pymavlink's packing).
_LOG_DATA = struct.Struct("<IHB90s")
_LOG_DATA_ID = int(mav.MAVLINK_MSG_ID_LOG_DATA)
_LOG_DATA_CRC = int(mav.MAVLink_log_data_message.crc_extra)
# LOG_ENTRY's wire order is time_utc, size, id, num_logs, last_log_num.
_LOG_ENTRY = struct.Struct("<IIHHH")
_LOG_ENTRY_ID = int(mav.MAVLINK_MSG_ID_LOG_ENTRY)
_LOG_ENTRY_CRC = int(mav.MAVLink_log_entry_message.crc_extra)


def log_data(log_id: int, ofs: int, chunk: bytes) -> Prepared:
    """LOG_DATA carrying ``chunk`` (≤ 90 bytes) of log ``log_id`` from byte ``ofs``."""
    return Prepared(_LOG_DATA_ID, _LOG_DATA_CRC, trim_payload(_LOG_DATA.pack(ofs, log_id, len(chunk), chunk)))


def log_entry(entry: LogEntryLike | None, num_logs: int, last_log_num: int) -> Prepared:
    """LOG_ENTRY for ``entry`` (None: the "no logs" entry, id 0)."""
    if entry is None:
        fields = (0, 0, 0, num_logs, last_log_num)
    else:
        fields = (_u32(entry.time_utc), _u32(entry.size), entry.id & 0xFFFF, num_logs, last_log_num)
    return Prepared(_LOG_ENTRY_ID, _LOG_ENTRY_CRC, trim_payload(_LOG_ENTRY.pack(*fields)))


def _u32(v: int) -> int:
    return max(0, min(int(v), 0xFFFFFFFF))


@dataclass
class _Listing:
    """LOG_ENTRYs still to send."""

    entries: list[LogEntryLike | None]
    num_logs: int
    last_log_num: int


@dataclass
class _Transfer:
    """LOG_DATAs still to send: bytes ``[ofs, end)`` of ``data``; ``block`` holds the bytes
    from ``block_ofs`` on, read ahead (one slice of the log per batch, not per message)."""

    log_id: int
    data: LogData
    ofs: int
    end: int
    block: bytes = b""
    block_ofs: int = 0

    def chunk(self, read_ahead: int) -> bytes:
        """The next LOG_DATA's bytes (≤ 90); moves the offset past them."""
        stop = min(self.end, self.ofs + LOG_DATA_LEN)
        if stop > self.block_ofs + len(self.block):
            self.block_ofs = self.ofs
            self.block = self.data[self.ofs:min(self.end, self.ofs + read_ahead * LOG_DATA_LEN)]
        chunk = self.block[self.ofs - self.block_ofs:stop - self.block_ofs]
        self.ofs = stop
        return chunk


class LogServer(Generic[D]):
    """The log protocol for one :class:`~mavlink_bridge.interfaces.LogSource` (see the module docstring).

    Parameters
    ----------
    source : LogSource or None
        The logs; None serves none (every list gets the "no logs" entry).
    batch : int
        Messages per :meth:`pump` call at most.
    rate_hz : float or None
        Messages per second of wall time at most; None: no limit but the batch.
    clock : callable
        Wall clock, s (monotonic), for the rate.
    """

    def __init__(self, source: LogSource | None, batch: int = LOG_BATCH, *,
                 rate_hz: float | None = LOG_RATE_HZ, clock: Callable[[], float] = time.monotonic) -> None:
        self._source = source
        self._batch = max(1, int(batch))
        self._rate = rate_hz
        self._clock = clock
        self._tokens = float(self._batch)
        self._t = clock()
        self._jobs: OrderedDict[D, _Listing | _Transfer] = OrderedDict()

    @property
    def busy(self) -> bool:
        """A listing or a transfer is in progress."""
        return bool(self._jobs)

    def request_list(self, dest: D, start: int, end: int) -> str:
        """LOG_REQUEST_LIST from ``dest``; returns a refusal key (``""`` if answered).

        The source makes a new snapshot, so every transfer in progress (of any requester)
        ends: it would read the old one.
        """
        for d in [d for d, job in self._jobs.items() if isinstance(job, _Transfer)]:
            del self._jobs[d]
        entries = sorted(self._source.list_logs(), key=lambda e: e.id) if self._source is not None else []
        hi = entries[-1].id if end == LAST_LOG and entries else end
        chosen: list[LogEntryLike | None] = [e for e in entries if start <= e.id <= hi]
        if not entries:
            self._start(dest, _Listing([None], 0, 0))
            return ""
        if not chosen:
            self._jobs.pop(dest, None)
            return "log_range"
        last = chosen[-1]
        assert last is not None
        self._start(dest, _Listing(chosen, len(entries), last.id))
        return ""

    def request_data(self, dest: D, log_id: int, ofs: int, count: int) -> str:
        """LOG_REQUEST_DATA from ``dest``; returns a refusal key (``""`` if served)."""
        data = self._source.log_bytes(log_id) if self._source is not None else None
        if data is None:
            return "unknown_log"
        size = len(data)
        if ofs >= size:  # one empty LOG_DATA at that offset: the end of the log
            self._start(dest, _Transfer(log_id, b"", ofs, ofs))
            return ""
        if count == 0:
            self._jobs.pop(dest, None)
            return ""
        self._start(dest, _Transfer(log_id, data, ofs, min(size, ofs + count)))
        return ""

    def end(self, dest: D) -> None:
        """LOG_REQUEST_END from ``dest``: its listing or transfer stops."""
        self._jobs.pop(dest, None)

    def erase(self) -> None:
        """LOG_ERASE: the source erases its logs; every listing and transfer stops."""
        self._jobs.clear()
        if self._source is not None:
            self._source.erase_logs()

    def _start(self, dest: D, job: _Listing | _Transfer) -> None:
        if not self._jobs:  # idle until now: a full bucket
            self._tokens, self._t = float(self._batch), self._clock()
        self._jobs[dest] = job
        self._jobs.move_to_end(dest)

    def pump(self, budget: int | None = None) -> list[tuple[D, Prepared]]:
        """The next messages of the listings and transfers in progress, one per requester in
        turn: at most ``budget``, by default what the batch and the rate allow now."""
        if budget is None:
            if self._rate is None:
                left = self._batch
            else:
                now = self._clock()
                self._tokens = min(float(self._batch), self._tokens + (now - self._t) * self._rate)
                self._t = now
                left = int(self._tokens)
                self._tokens -= left
        else:
            left = budget
        out: list[tuple[D, Prepared]] = []
        jobs = self._jobs
        while left > 0 and jobs:
            dest, job = next(iter(jobs.items()))
            if isinstance(job, _Listing):
                out.append((dest, log_entry(job.entries.pop(0), job.num_logs, job.last_log_num)))
                done = not job.entries
            else:
                ofs = job.ofs
                out.append((dest, log_data(job.log_id, ofs, job.chunk(self._batch))))
                done = job.ofs >= job.end
            left -= 1
            if done:
                del jobs[dest]
            else:
                jobs.move_to_end(dest)
        return out
