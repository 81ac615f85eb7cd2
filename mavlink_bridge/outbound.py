"""The send side of the bridge: stream packing, per-link framing, packetised broadcasts.

:class:`InlineOutbound` packs the due telemetry streams
(:class:`~mavlink_bridge.telemetry.StreamPacker`), frames and sends in the calling
process. It owns each link's MAVLink sequence counter
(:class:`~mavlink_bridge.codec.FrameEncoder`) and an outbox of broadcast frames per
link; :meth:`InlineOutbound.flush` sends each outbox **packetised** as ArduPilot's UDP
links do: several whole frames per datagram, at most :data:`DATAGRAM_BUDGET` bytes,
never splitting a frame, which every MAVLink parser (pymavlink, MAVSDK,
QGroundControl) reads as a byte stream. Directed replies
go out at once, one frame per datagram, to the link and address of the request, after
that link's queued broadcasts: frames leave each link in the order of their sequence
numbers, as they were framed.
Once a signing key is set (:meth:`InlineOutbound.set_signing`) every frame on every link
is signed, link ``i`` with link id ``i`` (:class:`~mavlink_bridge.signing.Signer`).

With a tlog (:class:`~mavlink_bridge.tlog.TlogWriter`) the outbound records every frame
as it frames it: a broadcast once, as framed for link 0, a reply as sent; and the frames
the bridge received, which it hands over (:meth:`Outbound.received`). The one process
that frames is the one writer, so the log keeps the order of the wire.

:class:`mavlink_bridge.offload.OffloadedOutbound` has the same interface
(:class:`Outbound`) and runs an :class:`InlineOutbound` in a child process, so the
stream packing, the framing and the ``sendto`` calls leave the control loop's core.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

from mavlink_bridge.codec import FrameEncoder, Prepared
from mavlink_bridge.signing import Signer, SigningClock
from mavlink_bridge.telemetry import StreamPacker, TelemetryInput
from mavlink_bridge.tlog import TlogWriter
from mavlink_bridge.transport import Addr, Link, LinkStats

#: Largest broadcast datagram, bytes: a 1500-byte Ethernet MTU less IPv4 and UDP headers
#: (1472) with room to spare, so packetised telemetry is never IP-fragmented off loopback.
DATAGRAM_BUDGET = 1400


class Outbound(Protocol):
    """Where the bridge's prepared messages go (every method is non-blocking and never raises)."""

    #: Messages dropped because they could not be handed over (counted in ``backlog_dropped``).
    dropped: int
    #: True if a tlog records the frames: only then is :meth:`received` worth calling.
    recording: bool

    def broadcast(self, prepared: Prepared) -> None:
        """Queue ``prepared`` for every link's peers; :meth:`flush` sends the queue."""
        ...

    def broadcast_streams(self, due: Sequence[int], inp: TelemetryInput) -> None:
        """Pack the ``due`` telemetry streams for ``inp`` (:class:`~mavlink_bridge.telemetry.StreamPacker`)
        and queue them as :meth:`broadcast` does."""
        ...

    def send_to(self, link: int, addr: Addr, prepared: Prepared) -> None:
        """Send ``prepared`` now to ``addr`` on link ``link`` (a reply), in order with the broadcasts."""
        ...

    def received(self, link: int, frame: bytes | bytearray) -> None:
        """Record ``frame``, received on link ``link`` now, in the tlog (in order with what is
        sent; nothing without a tlog)."""
        ...

    def counters(self) -> Mapping[str, int]:
        """The stream packer's counts (:data:`~mavlink_bridge.telemetry.PACKER_COUNTS`)."""
        ...

    @property
    def queued(self) -> bool:
        """True if broadcasts wait for :meth:`flush`."""
        ...

    def flush(self) -> None:
        """Send the queued broadcasts."""
        ...

    def link_stats(self) -> tuple[LinkStats, ...]:
        """Per-link counters, in link order (receive side included)."""
        ...

    def set_signing(self, key: bytes | None, timestamp: int) -> None:
        """Sign every frame from now on with ``key`` (None: unsigned), with timestamps from
        ``timestamp`` (10 µs units since 2015-01-01) upwards."""
        ...

    def close(self) -> None:
        """Send what is queued and release the links (and the tlog)."""
        ...


def packetise(frames: Sequence[bytes], budget: int = DATAGRAM_BUDGET) -> list[bytes]:
    """Whole ``frames`` joined into datagrams of at most ``budget`` bytes (a longer frame alone)."""
    out: list[bytes] = []
    chunk: list[bytes] = []
    size = 0
    for frame in frames:
        if chunk and size + len(frame) > budget:
            out.append(b"".join(chunk))
            chunk, size = [], 0
        chunk.append(frame)
        size += len(frame)
    if chunk:
        out.append(b"".join(chunk))
    return out


class InlineOutbound:
    """Frames and sends in this process (see the module docstring).

    Parameters
    ----------
    links : sequence of Link
        The transports; :meth:`close` closes them.
    sysid, compid : int
        Our MAVLink system and component id.
    tlog : Path or None
        Record every frame in this .tlog (appended to; :mod:`mavlink_bridge.tlog`); None: no log.

    Raises
    ------
    OSError
        The tlog cannot be opened.
    """

    def __init__(self, links: Sequence[Link], sysid: int, compid: int, *, tlog: Path | None = None) -> None:
        self.links = tuple(links)
        self._encoders = [FrameEncoder(sysid, compid) for _ in self.links]
        self._streams = StreamPacker(sysid, compid)
        self._outbox: list[list[bytes]] = [[] for _ in self.links]
        self._queued = False
        self.dropped = 0  # nothing is ever dropped here: the links count their own errors
        #: The tlog writer (None: no log).
        self.tlog = TlogWriter(tlog) if tlog is not None else None
        self.recording = self.tlog is not None

    @property
    def queued(self) -> bool:
        """True if broadcasts wait for :meth:`flush`."""
        return self._queued

    def broadcast(self, prepared: Prepared) -> None:
        """Frame ``prepared`` for every link (each with its own sequence number) and queue it."""
        if not self.links:
            return
        for enc, box in zip(self._encoders, self._outbox, strict=True):
            box.append(enc.frame(prepared))
        if self.tlog is not None:
            self.tlog.sent(self._outbox[0][-1])
        self._queued = True

    def broadcast_streams(self, due: Sequence[int], inp: TelemetryInput) -> None:
        """Pack the due streams (their unchanged-key cache lives here) and queue them for every link."""
        if self.links:
            for prepared in self._streams.streams(due, inp):
                self.broadcast(prepared)

    def received(self, link: int, frame: bytes | bytearray, utc_s: float | None = None) -> None:
        """Record ``frame``, received on link ``link`` at ``utc_s`` (wall s since 1970; default
        now), in the tlog."""
        if self.tlog is not None:
            self.tlog.received(frame, link, utc_s)

    def counters(self) -> Mapping[str, int]:
        """The stream packer's counts."""
        return self._streams.counts

    def send_to(self, link: int, addr: Addr, prepared: Prepared) -> None:
        """Send link ``link``'s queued broadcasts, then ``prepared`` framed with its next
        sequence number to ``addr``.

        The queued frames carry earlier sequence numbers: sent after the reply they would
        arrive out of order, which a ground station counts as lost frames.
        """
        if self._outbox[link]:
            self._send_box(link)
            self._queued = any(self._outbox)
        frame = self._encoders[link].frame(prepared)
        self.links[link].send(frame, addr)
        if self.tlog is not None:
            self.tlog.sent(frame)

    def _send_box(self, i: int) -> None:
        """Send link ``i``'s queued frames, packetised (:func:`packetise`), to its peers."""
        link, box = self.links[i], self._outbox[i]
        if len(box) == 1:
            link.send(box[0], None)
        else:
            for datagram in packetise(box):
                link.send(datagram, None)
        box.clear()

    def flush(self) -> None:
        """Send each link's queued frames, packetised (:func:`packetise`), to its peers."""
        for i, box in enumerate(self._outbox):
            if box:
                self._send_box(i)
        self._queued = False

    def link_stats(self) -> tuple[LinkStats, ...]:
        """Each link's own counters."""
        return tuple(link.stats() for link in self.links)

    def set_signing(self, key: bytes | None, timestamp: int) -> None:
        """Sign link ``i``'s frames with ``key`` and link id ``i`` from now on (None: unsigned);
        timestamps from ``max(timestamp, wall clock)`` upwards, strictly increasing per link."""
        clock = SigningClock(timestamp)
        for i, enc in enumerate(self._encoders):
            enc.signer = None if key is None else Signer(key, i, clock)

    def close(self) -> None:
        """Flush, then close every link and the tlog."""
        self.flush()
        for link in self.links:
            link.close()
        if self.tlog is not None:
            self.tlog.close()
