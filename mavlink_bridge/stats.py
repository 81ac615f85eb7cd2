"""The bridge's counters: a mutable tally inside, a frozen :class:`BridgeStats` outside."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field

from mavlink_bridge.signing import Verdict
from mavlink_bridge.transport import LinkStats

#: The refusal keys of MAVLink 2 signing (:class:`~mavlink_bridge.signing.Verdict` values).
SIGNING_REFUSALS: tuple[str, ...] = tuple(v.value for v in Verdict if not v.accepted)


@dataclass(frozen=True)
class BridgeStats:
    """A snapshot of :meth:`mavlink_bridge.MavlinkBridge.stats` (all counts since start).

    Attributes
    ----------
    datagrams_in, bytes_in : int
        Received on every link.
    parsed : int
        MAVLink frames decoded (valid CRC, known id), including those then refused.
    bad_crc : int
        Frames dropped for a CRC mismatch.
    garbage : int
        Dropped bytes runs that were not MAVLink (bad prefix, impossible length,
        bad incompat flags).
    truncated : int
        Datagrams that ended inside a frame (the partial frame is dropped).
    unknown_ids : int
        Frames with an id the common dialect does not define (no CRC check possible).
    not_for_us : int
        Messages addressed to another system or component (ignored, no reply).
    ignored : int
        Valid messages the bridge has no handler for (another node's telemetry...).
    shed : int
        Datagrams read and dropped unparsed because their link was flooded (the input
        budget of :class:`~mavlink_bridge.bridge.MavlinkBridge`); the kernel's own drops
        are :attr:`LinkStats.kernel_drops`.
    refused : Mapping[str, int]
        Requests refused, by reason key (``"nan_param"``, ``"bad_quaternion"``...;
        ``"own_sysid"``: a command claiming our own system id; ``"not_my_gcs"``: a GCS
        HEARTBEAT from another system than ``MAV_GCS_SYSID``; the signing refusals of
        :data:`SIGNING_REFUSALS`, summed by :attr:`signing_refused`).
    handler_errors : int
        Exceptions raised while handling a message (a bug: logged with traceback).
    sent : int
        Messages sent (one per message, whatever the number of peers).
    encode_errors : int
        Outgoing messages that could not be packed (dropped; a bug if non-zero).
    backlog_dropped : int
        Queued STATUSTEXTs or early replies dropped because their bounded queue was full
        (the oldest goes), and messages the send process could not take
        (:class:`~mavlink_bridge.offload.OffloadedOutbound`: it lagged in paced mode, or died).
    nonfinite_sanitized : int
        Telemetry values made sendable: non-finite snapshot values replaced by 0
        (:func:`~mavlink_bridge.telemetry.sanitize_snapshot`), and outgoing floats
        beyond the float32 range clamped.
    transport_errors : int
        Send and receive errors of every link (:attr:`LinkStats.errors`).
    links : tuple of LinkStats
        Per-link counters, in the order the links were given.
    """

    datagrams_in: int
    bytes_in: int
    parsed: int
    bad_crc: int
    garbage: int
    truncated: int
    unknown_ids: int
    not_for_us: int
    ignored: int
    shed: int
    refused: Mapping[str, int]
    handler_errors: int
    sent: int
    encode_errors: int
    backlog_dropped: int
    nonfinite_sanitized: int
    transport_errors: int
    links: tuple[LinkStats, ...] = field(default=())

    @property
    def kernel_drops(self) -> int:
        """Datagrams the kernel dropped on every link (full receive buffers)."""
        return sum(s.kernel_drops for s in self.links)

    @property
    def signing_refused(self) -> int:
        """Frames refused by MAVLink 2 signing (:data:`SIGNING_REFUSALS`; ``docs/mavlink.md``, Signing)."""
        return sum(self.refused.get(k, 0) for k in SIGNING_REFUSALS)

    @property
    def dropped(self) -> int:
        """Input that never reached a handler: bad CRC, garbage, truncated, unknown ids."""
        return self.bad_crc + self.garbage + self.truncated + self.unknown_ids


class Tally:
    """The mutable counters behind :class:`BridgeStats` (owned by one bridge)."""

    _FIELDS = ("parsed", "bad_crc", "garbage", "truncated", "unknown_ids", "not_for_us", "ignored", "shed",
               "handler_errors", "sent", "encode_errors", "backlog_dropped", "nonfinite_sanitized")

    def __init__(self) -> None:
        self.counts: dict[str, int] = dict.fromkeys(self._FIELDS, 0)
        self.refused: Counter[str] = Counter()

    def add(self, key: str, n: int = 1) -> None:
        """Add ``n`` to counter ``key`` (one of :attr:`_FIELDS`)."""
        self.counts[key] += n

    def refuse(self, reason: str) -> None:
        """Count a refusal by reason key."""
        self.refused[reason] += 1

    def snapshot(self, links: tuple[LinkStats, ...]) -> BridgeStats:
        """Freeze the counters together with the links' own."""
        return BridgeStats(
            datagrams_in=sum(s.datagrams_in for s in links), bytes_in=sum(s.bytes_in for s in links),
            refused=dict(self.refused), transport_errors=sum(s.errors for s in links), links=links,
            **self.counts)
