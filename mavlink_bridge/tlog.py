"""Telemetry logs (.tlog): every MAVLink frame sent and received, as MAVProxy writes them.

The format (pymavlink's ``mavutil.mavlogfile``, read by ``mavlogdump.py``, MAVExplorer,
QGroundControl's replay): per frame, an 8-byte big-endian unsigned timestamp in
microseconds since 1970 (wall clock), then the frame's bytes, header to checksum (and
signature), nothing between records. As MAVProxy does, the timestamp's two low bits
name the link: a frame received on link ``i`` carries ``min(i, 2)``, a frame sent
carries :data:`SENT_LINK` (pymavlink reads them back as ``msg._link``); timestamps never
decrease along the file (a frame stamped earlier than the last one written gets the last
one's time), so a log reader's clock only moves forward.

:class:`TlogWriter` buffers records and writes them at :data:`FLUSH_BYTES` or after
:data:`FLUSH_S` of wall time, and at :meth:`TlogWriter.close`. It never raises once open:
a failed write (a full disk) drops what was buffered, is counted and logged once, and
the next flush tries again, so memory stays bounded by one flush's worth.

Who writes: on the vehicle, the one process that frames what is sent
(:class:`mavlink_bridge.outbound.InlineOutbound`, in the send process when there is one),
so one writer keeps one order; the bridge hands it the frames it received. On the
ground, :class:`tools.ground.GroundLink`.

Standard library only (the send process imports it before its first frame).
"""

from __future__ import annotations

import logging
import os
import struct
import time
from collections.abc import Callable, Iterator
from pathlib import Path

logger = logging.getLogger(__name__)

#: The timestamp before each frame: µs since 1970, big-endian uint64.
TIMESTAMP = struct.Struct(">Q")
#: The link number (the timestamp's two low bits) of a frame sent, as MAVProxy marks its own.
SENT_LINK = 3
#: Buffered bytes that make :meth:`TlogWriter.append` write them out.
FLUSH_BYTES = 64 << 10
#: Wall time after which :meth:`TlogWriter.append` writes out what is buffered, s.
FLUSH_S = 1.0
#: Permission bits of a new log (as a umask of 022 gives).
FILE_MODE = 0o644
_MAGIC_V2, _MAGIC_V1 = 0xFD, 0xFE
_LOW_BITS = 3


def split_frames(data: bytes | bytearray | memoryview) -> Iterator[bytes]:
    """The MAVLink frames of ``data`` (a datagram of whole frames), cut by their headers.

    Nothing is checked but the lengths (no checksum: a cheap split for input that is not
    parsed otherwise); a byte that starts no frame, or a frame longer than what is left,
    ends the split.

    Examples
    --------
    >>> frame = bytes([0xFD, 1, 0, 0, 7, 1, 1, 0, 0, 0, 42, 0xAB, 0xCD])
    >>> [len(f) for f in split_frames(frame + frame)]
    [13, 13]
    """
    pos, end = 0, len(data)
    while pos + 2 <= end:
        magic = data[pos]
        if magic == _MAGIC_V2:
            if pos + 3 > end:
                return
            size = 12 + data[pos + 1] + (13 if data[pos + 2] & 0x01 else 0)
        elif magic == _MAGIC_V1:
            size = 8 + data[pos + 1]
        else:
            return
        if pos + size > end:
            return
        yield bytes(data[pos:pos + size])
        pos += size


class TlogWriter:
    """Appends timestamped frames to a .tlog (see the module docstring).

    Parameters
    ----------
    path : Path
        The log file: created if missing (mode :data:`FILE_MODE`), appended to otherwise.
    truncate : bool
        Empty an existing file first (a ground tool's ``--tlog FILE`` replaces it).
    clock : callable
        Wall clock, s since 1970 (``time.time``).
    flush_bytes, flush_s : int and float
        Write out at this many bytes buffered, or this long (wall s) after the last write.

    Raises
    ------
    OSError
        The file cannot be opened (only the constructor raises).
    """

    def __init__(self, path: Path, *, truncate: bool = False, clock: Callable[[], float] = time.time,
                 flush_bytes: int = FLUSH_BYTES, flush_s: float = FLUSH_S) -> None:
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | (os.O_TRUNC if truncate else 0)
        self.path = Path(path)
        self._fd = os.open(self.path, flags | getattr(os, "O_CLOEXEC", 0), FILE_MODE)
        self._clock = clock
        self._flush_bytes = max(1, int(flush_bytes))
        self._flush_s = float(flush_s)
        self._buf = bytearray()
        self._last_us = 0  # the latest timestamp written, its link bits cleared
        self._pending = 0  # records buffered
        self._next_flush_s = clock() + self._flush_s
        #: Frames handed over (written or buffered) and frames lost to failed writes.
        self.frames = 0
        self.lost = 0
        #: Failed writes (the first is logged).
        self.errors = 0

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._fd < 0

    def append(self, frame: bytes | bytearray, bits: int, utc_s: float | None = None) -> None:
        """Buffer one record: ``frame`` with link number ``bits`` (0..3) in its timestamp's low
        bits, stamped ``utc_s`` (wall s since 1970; default now); never raises."""
        if self._fd < 0:
            return
        now = self._clock()
        us = int((now if utc_s is None else utc_s) * 1e6) & ~_LOW_BITS
        if us < self._last_us:
            us = self._last_us
        self._last_us = us
        buf = self._buf
        buf += TIMESTAMP.pack(us | (bits & _LOW_BITS))
        buf += frame
        self.frames += 1
        self._pending += 1
        if len(buf) >= self._flush_bytes or now >= self._next_flush_s:
            self.flush()

    def sent(self, frame: bytes | bytearray) -> None:
        """Buffer ``frame`` as sent (link number :data:`SENT_LINK`), stamped now."""
        self.append(frame, SENT_LINK)

    def received(self, frame: bytes | bytearray, link: int = 0, utc_s: float | None = None) -> None:
        """Buffer ``frame`` as received on link ``link`` (link numbers 0, 1, 2; later links as 2)."""
        self.append(frame, min(link, SENT_LINK - 1), utc_s)

    def received_datagram(self, data: bytes | bytearray, link: int = 0) -> None:
        """Buffer every frame of ``data`` as received (cut by :func:`split_frames`, unchecked)."""
        for frame in split_frames(data):
            self.received(frame, link)

    def flush(self) -> None:
        """Write out what is buffered; a failure drops it (counted, logged once), never raises."""
        self._next_flush_s = self._clock() + self._flush_s
        if not self._buf or self._fd < 0:
            return
        try:
            while self._buf:  # a regular file takes it all at once; a short write is retried
                n = os.write(self._fd, self._buf)
                del self._buf[:n]
        except OSError as exc:
            self.errors += 1
            self.lost += self._pending  # a short write before it leaves a cut record: readers resynchronise
            if self.errors == 1:
                logger.error("tlog %s: write failed (%s): records are being lost", self.path, exc)
        finally:
            self._buf.clear()
            self._pending = 0

    def close(self) -> None:
        """Write out what is buffered and close the file (idempotent, never raises)."""
        if self._fd < 0:
            return
        self.flush()
        try:
            os.close(self._fd)
        except OSError as exc:  # NFS and the like report a failed write here
            self.errors += 1
            logger.error("tlog %s: closing failed (%s)", self.path, exc)
        self._fd = -1

