"""Datagram transports for the bridge: UDP sockets and an in-memory link for tests.

Device strings are parsed in one place, :func:`parse_device`:

``udpout:HOST:PORT``
    Send to ``HOST:PORT`` (the default peer) from an ephemeral local port, and also
    reply to whoever sends a valid frame to that socket (PX4 SITL's GCS link:
    ``udpout:127.0.0.1:14550`` for QGroundControl and MAVProxy).
``udpin:HOST:PORT``
    Bind ``HOST:PORT`` and reply to the ground stations that have sent valid frames (up to
    :data:`MAX_PEERS`); nothing is sent before someone has spoken (MAVSDK's
    ``udpout://`` connections talk to such a port).

Both are loopback-only unless ``allow_remote=True``: a non-loopback host (``0.0.0.0``
included) is refused with :class:`plant.errors.ConfigError`. ``fcu`` opens a remote link
only when it requires signing, or with ``--allow-unsigned-remote`` (``docs/mavlink.md``).

Every transport implements the :class:`Link` protocol: a non-blocking, bounded
:meth:`Link.recv`, :meth:`Link.send` (``addr=None`` = every known peer), :meth:`Link.close`
and :meth:`Link.stats`. Transport errors are counted (and logged, with the log thinned
to powers of two per kind so a dead peer cannot flood it); they never raise out of
``recv``/``send``, so the control loop keeps running.

Peers. A link does not learn a peer from a datagram: any process can send one. The
bridge tells it (:meth:`Link.learn_peer`) once a datagram held a valid frame (parsed,
checksum right, and validly signed where the link requires signing). The table holds
at most :data:`MAX_PEERS`; a peer heard from within :data:`PEER_STALE_S` (wall time) is
live and is never evicted: when the table is full a newcomer replaces the stalest peer
only if that one is stale, otherwise it is not added (counted in
:attr:`LinkStats.peers_refused`). Strangers sending valid frames from many ports can
therefore take the free places, but never the place of a ground station that keeps
talking (every client sends HEARTBEAT at 1 Hz).

Kernel drops. A UDP socket whose receive buffer is full drops datagrams in the kernel.
On Linux the link asks for the socket's drop counter (``SO_RXQ_OVFL``, which the kernel
attaches to each datagram as it queues it) and reads it from one datagram in every
:data:`DROPS_EVERY` reads and from the first one after the socket was found empty
(:attr:`LinkStats.kernel_drops`).
"""

from __future__ import annotations

import ipaddress
import logging
import socket
import struct
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

from plant.errors import ConfigError, EmulatorError

logger = logging.getLogger(__name__)

#: A UDP address: ``(host, port)``.
Addr = tuple[str, int]
#: Most peers a link remembers.
MAX_PEERS = 8
#: A peer not heard from (valid frames) for this long, wall s, may be replaced by a newcomer.
PEER_STALE_S = 5.0
#: Default bound of :meth:`Link.recv`: datagrams read per call.
RECV_BATCH = 64
#: Largest datagram read (a UDP payload can be this long; MAVLink frames are ≤ 280 bytes).
MAX_DATAGRAM = 65535
#: Linux's ``SO_RXQ_OVFL`` (not in Python's socket module): ancillary data with the
#: socket's count of datagrams dropped for a full receive buffer.
SO_RXQ_OVFL = 40
#: The kernel's drop counter is read from one datagram in this many.
DROPS_EVERY = 128
_U32 = struct.Struct("=I")


class TransportError(EmulatorError):
    """A socket could not be opened (bad address, port in use)."""


@dataclass(frozen=True)
class Device:
    """A parsed device string.

    Attributes
    ----------
    kind : {'udpin', 'udpout'}
        ``udpin`` binds ``host:port``; ``udpout`` sends to it.
    host : str
        IPv4 address or host name.
    port : int
        UDP port, 0..65535 (0 with ``udpin`` picks a free port).
    """

    kind: Literal["udpin", "udpout"]
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


#: The link forms :func:`parse_device` takes: pymavlink's, then MAVSDK's.
DEVICE_FORMS = ("udpin:HOST:PORT", "udpout:HOST:PORT", "udpin://HOST:PORT", "udpout://HOST:PORT",
                "udp://[HOST]:PORT")


def parse_device(text: str) -> Device:
    """Parse a UDP link: pymavlink's ``udpin:HOST:PORT`` / ``udpout:HOST:PORT`` or MAVSDK's
    ``udpin://HOST:PORT`` / ``udpout://HOST:PORT`` / ``udp://[HOST]:PORT``.

    MAVSDK's older ``udp://`` listens (MAVSDK 2 calls it ``udpin://``), on every interface
    when the host is empty (``udp://:14540`` is ``udpin:0.0.0.0:14540``).

    Examples
    --------
    >>> parse_device("udpout:127.0.0.1:14550")
    Device(kind='udpout', host='127.0.0.1', port=14550)
    >>> parse_device("udpin://127.0.0.1:14560"), parse_device("udp://:14540")
    (Device(kind='udpin', host='127.0.0.1', port=14560), Device(kind='udpin', host='0.0.0.0', port=14540))
    """
    forms = ", ".join(DEVICE_FORMS)
    scheme, sep, rest = text.strip().partition("://")
    if sep:
        kind_text = {"udpin": "udpin", "udpout": "udpout", "udp": "udpin"}.get(scheme, "")
        host, colon, port_text = rest.rpartition(":")
        if scheme == "udp" and colon and not host:
            host = "0.0.0.0"  # MAVSDK: no host, every interface
        parts = [kind_text, host, port_text] if colon and ":" not in host else []
    else:
        parts = text.strip().split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout") or not parts[1]:
        raise ConfigError(f"device {text!r}: expected one of {forms}")
    kind, host, port_text = parts
    try:
        port = int(port_text)
    except ValueError:
        raise ConfigError(f"device {text!r}: port {port_text!r} is not an integer") from None
    if not 0 <= port <= 65535 or (kind == "udpout" and port == 0):
        raise ConfigError(f"device {text!r}: port {port} out of range")
    return Device(kind, host, port)  # type: ignore[arg-type]


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and addresses in 127.0.0.0/8 (or ``::1``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class LinkStats:
    """Counters of one link (monotonic since it was opened).

    Attributes
    ----------
    datagrams_in, datagrams_out : int
        Datagrams received / sent.
    bytes_in, bytes_out : int
        Payload bytes received / sent.
    recv_errors, send_errors : int
        Socket errors other than "would block" (counted, logged, not raised).
    unreachable : int
        ICMP port-unreachable reports (nobody listens at a peer yet): normal while a
        ground station is not running, so counted apart from the errors.
    no_peer : int
        Broadcast sends dropped because no peer is known yet (``udpin`` before anyone spoke).
    peers_refused : int
        Senders of valid frames not added as peers: the table was full of live peers.
    kernel_drops : int
        Datagrams the kernel dropped because the socket's receive buffer was full (Linux,
        ``SO_RXQ_OVFL``; last value read, so it lags by up to :data:`DROPS_EVERY` reads).
    """

    datagrams_in: int = 0
    datagrams_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    recv_errors: int = 0
    send_errors: int = 0
    unreachable: int = 0
    no_peer: int = 0
    peers_refused: int = 0
    kernel_drops: int = 0

    @property
    def errors(self) -> int:
        """Transport errors: ``recv_errors + send_errors``."""
        return self.recv_errors + self.send_errors

    def __add__(self, other: LinkStats) -> LinkStats:
        """Field-wise sum (one link's counters kept by two processes: receiving and sending)."""
        return LinkStats(*(getattr(self, f) + getattr(other, f) for f in LINK_STAT_FIELDS))


#: The counters of :class:`LinkStats`, in declaration order (a fixed layout for shared memory).
LINK_STAT_FIELDS: tuple[str, ...] = tuple(LinkStats.__dataclass_fields__)


class Link(Protocol):
    """What the bridge needs of a transport."""

    name: str

    def recv(self, max_datagrams: int = RECV_BATCH) -> list[tuple[bytes, Addr]]:
        """Up to ``max_datagrams`` waiting datagrams with their senders; never blocks."""
        ...

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Send one datagram to ``addr``, or to every known peer if None."""
        ...

    def learn_peer(self, addr: Addr) -> bool:
        """``addr`` sent a valid frame: keep (or refresh) it as a peer. False if refused
        (the table is full of live peers; see the module docstring)."""
        ...

    def knows_peer(self, addr: Addr) -> bool:
        """True if ``addr`` is a learned peer (or the default peer)."""
        ...

    def close(self) -> None:
        """Release the transport; later calls do nothing."""
        ...

    def fileno(self) -> int | None:
        """The OS file descriptor to wait on for input (None: call :meth:`recv` every poll)."""
        ...

    def stats(self) -> LinkStats:
        """A snapshot of the counters."""
        ...


class _Counters:
    """Mutable counters behind :class:`LinkStats`, with log thinning."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.values = dict.fromkeys(LinkStats.__dataclass_fields__, 0)

    def add(self, key: str, n: int = 1) -> None:
        self.values[key] += n

    def error(self, key: str, what: str, exc: BaseException | None = None) -> None:
        """Count an error and log it when its count is a power of two."""
        self.values[key] += 1
        count = self.values[key]
        if count & (count - 1) == 0:
            level = logging.DEBUG if key in ("unreachable", "no_peer") else logging.WARNING
            logger.log(level, "%s: %s (%s #%d): %s", self.name, what, key, count, exc or "")

    def snapshot(self) -> LinkStats:
        return LinkStats(**self.values)


class _Peers:
    """Peers learned from valid frames: at most :data:`MAX_PEERS`, live ones never evicted.

    ``clock`` gives wall time, s (monotonic): liveness is a property of the network, not
    of simulated time (a lockstep run's simulated seconds pass in milliseconds).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._seen: dict[Addr, float] = {}  # insertion order: a stable list for broadcasts

    def __contains__(self, addr: object) -> bool:
        return addr in self._seen

    def learn(self, addr: Addr) -> bool:
        """Add or refresh ``addr``; False if the table is full of live peers."""
        seen = self._seen
        now = self._clock()
        if addr in seen:
            seen[addr] = now
            return True
        if len(seen) >= MAX_PEERS:
            stalest = min(seen, key=seen.__getitem__)
            if now - seen[stalest] < PEER_STALE_S:
                return False
            del seen[stalest]
        seen[addr] = now
        return True

    def all(self) -> list[Addr]:
        return list(self._seen)

    def replace(self, addrs: list[Addr]) -> None:
        now = self._clock()
        self._seen = dict.fromkeys(addrs[-MAX_PEERS:], now)


def _targets(addr: Addr | None, peers: list[Addr], counters: _Counters) -> list[Addr]:
    """Where a send goes: ``addr``, else every known peer; counts a send with no peer."""
    targets = [addr] if addr is not None else peers
    if not targets:
        counters.error("no_peer", "no peer to send to")
    return targets


class _PeerLink:
    """The peer half of a link, shared by :class:`UdpLink` and :class:`MemoryLink`: the
    default peer (``udpout``) and the peers learned from valid frames."""

    default_peer: Addr | None
    _peers: _Peers
    _counters: _Counters

    def peers(self) -> list[Addr]:
        """Where ``send(data)`` goes: the default peer (``udpout``) and the learned peers."""
        peers = [self.default_peer] if self.default_peer is not None else []
        return peers + [p for p in self._peers.all() if p not in peers]

    def learn_peer(self, addr: Addr) -> bool:
        """Keep ``addr`` as a peer (it sent a valid frame); False if refused (counted)."""
        if addr == self.default_peer:
            return True
        if self._peers.learn(addr):
            return True
        self._counters.error("peers_refused", f"peer table full of live peers; {addr} not added")
        return False

    def knows_peer(self, addr: Addr) -> bool:
        """True if ``addr`` is the default peer or a learned one."""
        return addr in self._peers or addr == self.default_peer


class UdpLink(_PeerLink):
    """A UDP socket as a :class:`Link` (see the module docstring for the two kinds).

    Parameters
    ----------
    device : str or Device
        ``udpin:HOST:PORT`` or ``udpout:HOST:PORT``.
    allow_remote : bool
        Permit a non-loopback host (default: loopback only).

    Attributes
    ----------
    local_addr : Addr
        The bound address (useful with ``udpin:127.0.0.1:0``).
    default_peer : Addr or None
        The ``udpout`` target.
    """

    def __init__(self, device: str | Device, *, allow_remote: bool = False) -> None:
        device = device if isinstance(device, Device) else parse_device(device)
        if not allow_remote and not is_loopback(device.host):
            raise ConfigError(f"{device}: not a loopback address (require signing on it, or pass "
                              f"allow_remote=True: fcu's --allow-unsigned-remote)")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if device.kind == "udpin":
                # No SO_REUSEADDR: on Linux it would let a second instance bind the same UDP
                # port and silently share (steal) its datagrams; a busy port must be an error.
                sock.bind((device.host, device.port))
                default_peer: Addr | None = None
            else:
                sock.bind(("127.0.0.1" if is_loopback(device.host) else "", 0))
                default_peer = (socket.gethostbyname(device.host), device.port)
        except OSError as exc:
            sock.close()
            raise TransportError(f"{device}: cannot open socket: {exc}") from exc
        self._attach(sock, device, default_peer)

    def _attach(self, sock: socket.socket, device: Device, default_peer: Addr | None) -> None:
        self.device = device
        self.name = str(device)
        self._counters = _Counters(self.name)
        self._peers = _Peers()
        self._closed = False
        sock.setblocking(False)
        try:
            sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
            self._reads_to_drops = 0  # read the drop counter with the first datagram
        except OSError:  # not Linux: the kernel's drops are not known
            self._reads_to_drops = -1
        self._sock = sock
        self.local_addr: Addr = sock.getsockname()[:2]
        self.default_peer = default_peer

    @classmethod
    def adopt(cls, sock: socket.socket, device: Device, default_peer: Addr | None) -> UdpLink:
        """A link over an already open UDP socket (the send process of
        :mod:`mavlink_bridge.offload` shares the loop process's sockets, so that replies
        from ground stations come back to the same port).

        ``device`` is what the socket was opened for; ``default_peer`` is the resolved
        ``udpout`` target, or None.
        """
        self = cls.__new__(cls)
        self._attach(sock, device, default_peer)
        return self

    def set_peers(self, addrs: list[Addr]) -> None:
        """Replace the learned peers (the send process mirrors what the receiving side learned)."""
        self._peers.replace([a for a in addrs if a != self.default_peer])

    def recv(self, max_datagrams: int = RECV_BATCH) -> list[tuple[bytes, Addr]]:
        """Read up to ``max_datagrams`` waiting datagrams; never blocks (peers are not learned here)."""
        out: list[tuple[bytes, Addr]] = []
        recvfrom = self._sock.recvfrom
        n_bytes = 0
        while not self._closed and len(out) < max_datagrams:
            try:
                if self._reads_to_drops == 0:
                    data, addr = self._recv_with_drops()
                else:
                    data, addr = recvfrom(MAX_DATAGRAM)
                    self._reads_to_drops -= 1
            except BlockingIOError:
                if self._reads_to_drops > 0:  # the next datagram, queued after any drops, tells
                    self._reads_to_drops = 0
                break
            except ConnectionRefusedError as exc:  # ICMP from an earlier send: keep reading
                self._counters.error("unreachable", "peer port unreachable", exc)
                continue
            except OSError as exc:
                self._counters.error("recv_errors", "recvfrom failed", exc)
                break
            n_bytes += len(data)
            out.append((data, (addr[0], addr[1])))
        if out:
            self._counters.add("datagrams_in", len(out))
            self._counters.add("bytes_in", n_bytes)
        return out

    def _recv_with_drops(self) -> tuple[bytes, tuple[str, int]]:
        """One datagram by ``recvmsg``, updating :attr:`LinkStats.kernel_drops` from its
        ``SO_RXQ_OVFL`` ancillary data (present once the kernel has dropped any)."""
        data, ancdata, _flags, addr = self._sock.recvmsg(MAX_DATAGRAM, socket.CMSG_SPACE(_U32.size))
        self._reads_to_drops = DROPS_EVERY
        for level, kind, value in ancdata:
            if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(value) >= _U32.size:
                self._counters.values["kernel_drops"] = _U32.unpack_from(value)[0]
        return data, addr

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Send to ``addr``, or to every peer in :meth:`peers`; errors are counted."""
        if self._closed:
            return
        for target in _targets(addr, self.peers(), self._counters):
            try:
                self._sock.sendto(data, target)
            except ConnectionRefusedError as exc:
                self._counters.error("unreachable", f"peer {target} unreachable", exc)
                continue
            except BlockingIOError as exc:  # socket buffer full: the datagram is lost
                self._counters.error("send_errors", f"send buffer full for {target}", exc)
                continue
            except OSError as exc:
                self._counters.error("send_errors", f"sendto {target} failed", exc)
                continue
            self._counters.add("datagrams_out")
            self._counters.add("bytes_out", len(data))

    def fileno(self) -> int | None:
        """The socket's file descriptor (None once closed): the bridge polls all links in one syscall."""
        return None if self._closed else self._sock.fileno()

    def close(self) -> None:
        """Close the socket."""
        if not self._closed:
            self._closed = True
            self._sock.close()

    def stats(self) -> LinkStats:
        """A snapshot of the counters."""
        return self._counters.snapshot()

    def __enter__(self) -> UdpLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MemoryLink(_PeerLink):
    """An in-memory :class:`Link` for tests: the test plays the network.

    The test puts datagrams in with :meth:`deliver` (as if ``addr`` had sent them) and
    takes what the bridge sent with :meth:`take`. Peers are learned exactly as
    :class:`UdpLink` learns them (:meth:`learn_peer`), plus an optional default peer.

    Parameters
    ----------
    name : str
        A label for logs.
    default_peer : Addr or None
        Where broadcasts go before anyone has spoken (like ``udpout``).
    clock : callable
        Wall time, s, for peer liveness (:data:`PEER_STALE_S`); injectable for tests.
    """

    def __init__(self, name: str = "memory", default_peer: Addr | None = None, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.name = name
        self.default_peer = default_peer
        self._inbox: deque[tuple[bytes, Addr]] = deque()
        self._outbox: deque[tuple[bytes, Addr]] = deque()
        self._peers = _Peers(clock)
        self._counters = _Counters(name)
        self._closed = False

    def deliver(self, data: bytes, addr: Addr) -> None:
        """Queue a datagram from ``addr`` for the next :meth:`recv`."""
        self._inbox.append((bytes(data), addr))

    def take(self) -> list[tuple[bytes, Addr]]:
        """Everything sent since the last call, as ``(datagram, destination)``."""
        out = list(self._outbox)
        self._outbox.clear()
        return out

    @property
    def waiting(self) -> int:
        """Datagrams delivered and not yet read (a socket's receive queue)."""
        return len(self._inbox)

    def recv(self, max_datagrams: int = RECV_BATCH) -> list[tuple[bytes, Addr]]:
        """Up to ``max_datagrams`` delivered datagrams (peers are learned by :meth:`learn_peer`)."""
        out: list[tuple[bytes, Addr]] = []
        while not self._closed and self._inbox and len(out) < max_datagrams:
            data, addr = self._inbox.popleft()
            self._counters.add("datagrams_in")
            self._counters.add("bytes_in", len(data))
            out.append((data, addr))
        return out

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Record a datagram for every target (``addr`` or every known peer)."""
        if self._closed:
            return
        for target in _targets(addr, self.peers(), self._counters):
            self._outbox.append((bytes(data), target))
            self._counters.add("datagrams_out")
            self._counters.add("bytes_out", len(data))

    def close(self) -> None:
        """Stop sending and receiving."""
        self._closed = True

    def fileno(self) -> int | None:
        """None: there is no descriptor; the bridge calls :meth:`recv` every poll."""
        return None

    def stats(self) -> LinkStats:
        """A snapshot of the counters."""
        return self._counters.snapshot()


def open_link(device: str, *, allow_remote: bool = False) -> UdpLink:
    """Open a :class:`UdpLink` from a device string (the composition root's entry point)."""
    return UdpLink(device, allow_remote=allow_remote)
