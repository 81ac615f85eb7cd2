"""A loopback UDP proxy that impairs a link: loss, duplication, reordering and delay.

::

    python -m tools.linkproxy --listen 127.0.0.1:14550 --forward 127.0.0.1:14551
                              [--loss P] [--duplicate P] [--reorder P] [--delay S] [--jitter S]
                              [--loss-out P] [--loss-back P] [--seed N] [--duration S]

It sits between two MAVLink peers on loopback (or any two UDP peers) and carries their
datagrams both ways, whole, as a lossy network would:

* **out**: every datagram received on the *listen* address is sent on to the *forward*
  address (from a socket of the proxy's own, the *forward socket*); the sender is
  remembered as the *client*;
* **back**: every datagram the forward socket receives from the forward address is sent
  to the latest client from the listen address.

So a vehicle sending ``udpout`` to the listen port reaches a ground station listening
(``udpin``) on the forward port, and the ground station's replies go back to the
vehicle; or a ground station sending to the listen port reaches a vehicle's ``udpin``.

Each direction has its own :class:`Impairment`, applied per datagram with its own
random stream (both spawned from one seed, so a seed gives the same decisions on every
run; what arrives also depends on timing, which no seed fixes):

1. lost with probability ``loss``;
2. otherwise delayed by ``delay_s`` plus a uniform ``[0, jitter_s)`` (a jitter larger
   than the gap between datagrams reorders them too);
3. with probability ``reorder``, held back until the next datagram of that direction
   has been sent (or :data:`MAX_HOLD_S` has passed), so the two swap places;
4. with probability ``duplicate``, sent twice.

As a library (the tests run it in-process, on a thread)::

    with LinkProxy(("127.0.0.1", 0), ("127.0.0.1", port), out=Impairment(loss=0.1),
                   back=Impairment(loss=0.1), seed=1) as proxy:
        ...  # peers send to proxy.listen_address
    print(proxy.stats())

Only loopback addresses are accepted: the proxy is a test harness, not a relay.
"""

from __future__ import annotations

import argparse
import heapq
import ipaddress
import math
import selectors
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any

import numpy as np

from tools import cli

#: Longest a datagram chosen for reordering waits for the next one to overtake it, s.
MAX_HOLD_S = 0.05
#: Longest the proxy's thread sleeps without checking whether it was closed, s.
POLL_S = 0.02
#: Largest UDP payload.
MAX_DATAGRAM = 65535
#: Receive buffer of each socket, bytes (as the ground link's).
RECV_BUFFER_BYTES = 8 * 1024 * 1024
#: Longest :meth:`LinkProxy.close` waits for the thread, s.
CLOSE_TIMEOUT_S = 2.0


class Direction(Enum):
    """Which way a datagram goes."""

    OUT = "out"  #: listen address → forward address
    BACK = "back"  #: forward address → the latest client


@dataclass(frozen=True)
class Impairment:
    """What happens to the datagrams of one direction.

    Attributes
    ----------
    loss : float
        Probability that a datagram is dropped, 0..1.
    duplicate : float
        Probability that a datagram is sent twice, 0..1.
    reorder : float
        Probability that a datagram is held back behind the next one, 0..1.
    delay_s : float
        Fixed delay, s (≥ 0).
    jitter_s : float
        Extra delay, uniform in ``[0, jitter_s)``, s (≥ 0).
    """

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{f.name} must be a finite number >= 0, got {value!r}")
        for name in ("loss", "duplicate", "reorder"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"{name} is a probability (0..1), got {getattr(self, name)!r}")
        if self.delay_s > 10.0 or self.jitter_s > 10.0:
            raise ValueError("delay and jitter must be at most 10 s")


@dataclass
class DirectionStats:
    """Counters of one direction (datagrams).

    Attributes
    ----------
    received : int
        Datagrams that entered the proxy.
    dropped : int
        Lost on purpose.
    duplicated : int
        Sent a second time.
    reordered : int
        Held back behind a later datagram.
    sent : int
        Datagrams sent on (duplicates included).
    send_errors : int
        Sends the operating system refused (for example nobody listening yet).
    """

    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    sent: int = 0
    send_errors: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters by name."""
        return {f.name: int(getattr(self, f.name)) for f in fields(self)}


@dataclass(order=True)
class _Due:
    """A datagram scheduled for sending (ordered by time, then arrival)."""

    at_s: float
    order: int
    direction: Direction = field(compare=False)
    data: bytes = field(compare=False)


def _loopback(addr: tuple[str, int], what: str) -> tuple[str, int]:
    host, port = addr
    try:
        resolved = socket.gethostbyname(host)
    except OSError as exc:
        raise ValueError(f"{what}: cannot resolve {host!r}: {exc}") from exc
    if not ipaddress.ip_address(resolved).is_loopback:
        raise ValueError(f"{what}: {host} is not a loopback address (the proxy is loopback only)")
    if not 0 <= int(port) <= 65535:
        raise ValueError(f"{what}: port {port} out of range")
    return resolved, int(port)


class LinkProxy:
    """A UDP proxy between two loopback peers, impairing each direction (see the module doc).

    Parameters
    ----------
    listen : (host, port)
        Where the proxy receives the client's datagrams (port 0: any free port, see
        :attr:`listen_address`).
    forward : (host, port)
        Where it sends them.
    out, back : Impairment
        What happens to the datagrams of each direction (default: nothing).
    seed : int
        Seeds both directions' random streams.

    Start it with :meth:`start` (or ``with``); :meth:`close` stops the thread and closes
    the sockets.
    """

    def __init__(self, listen: tuple[str, int], forward: tuple[str, int], *,
                 out: Impairment | None = None, back: Impairment | None = None, seed: int = 0) -> None:
        self.forward_address = _loopback(forward, "forward")
        listen = _loopback(listen, "listen")
        self.impairments = {Direction.OUT: out or Impairment(), Direction.BACK: back or Impairment()}
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2)]
        self._rng = dict(zip((Direction.OUT, Direction.BACK), rngs, strict=True))
        self._stats = {d: DirectionStats() for d in Direction}
        self._lock = threading.Lock()
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._forward = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._listen.bind(listen)
            self._forward.bind((listen[0], 0))
        except OSError:
            self._listen.close()
            self._forward.close()
            raise
        for s in (self._listen, self._forward):
            s.setblocking(False)
            # A lockstep vehicle sends in bursts: the proxy, not the kernel, decides what is lost.
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER_BYTES)
        self.listen_address: tuple[str, int] = self._listen.getsockname()
        self.client: tuple[str, int] | None = None
        self._queue: list[_Due] = []
        self._order = 0
        self._held: dict[Direction, _Due | None] = {d: None for d in Direction}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="linkproxy", daemon=True)
        self.error: BaseException | None = None

    def __enter__(self) -> LinkProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> LinkProxy:
        """Start carrying datagrams (on a daemon thread); returns self."""
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread (within :data:`CLOSE_TIMEOUT_S`) and close both sockets."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(CLOSE_TIMEOUT_S)
        self._listen.close()
        self._forward.close()

    def stats(self) -> dict[str, dict[str, int]]:
        """Counters per direction (``{"out": {...}, "back": {...}}``, see :class:`DirectionStats`)."""
        with self._lock:
            return {d.value: s.as_dict() for d, s in self._stats.items()}

    # ---------------------------------------------------------------- the thread
    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._listen, selectors.EVENT_READ, Direction.OUT)
        sel.register(self._forward, selectors.EVENT_READ, Direction.BACK)
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                self._send_due(now)
                wait = POLL_S
                if self._queue:
                    wait = min(wait, max(self._queue[0].at_s - now, 0.0))
                for held in self._held.values():
                    if held is not None:
                        wait = min(wait, max(held.at_s - now, 0.0))
                for key, _ in sel.select(wait):
                    self._drain(key.fileobj, key.data)  # type: ignore[arg-type]
        except OSError as exc:  # a socket closed under us: stop, say why
            if not self._stop.is_set():
                self.error = exc
        finally:
            sel.close()

    def _drain(self, sock: socket.socket, direction: Direction) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # ICMP of an earlier send: nobody listened there
                continue
            if direction is Direction.OUT:
                self.client = addr
            elif addr != self.forward_address:
                continue  # only the forward peer talks back
            self._admit(direction, data)

    def _admit(self, direction: Direction, data: bytes) -> None:
        imp, rng, st = self.impairments[direction], self._rng[direction], self._stats[direction]
        draws = rng.random(4)  # always four: one datagram's fate never shifts the next one's
        with self._lock:
            st.received += 1
            if draws[0] < imp.loss:
                st.dropped += 1
                return
        now = time.monotonic()
        at = now + imp.delay_s + imp.jitter_s * draws[1]
        copies = 2 if draws[3] < imp.duplicate else 1
        if copies == 2:
            with self._lock:
                st.duplicated += 1
        dues = [self._due(at, direction, data) for _ in range(copies)]
        if draws[2] < imp.reorder and self._held[direction] is None:
            with self._lock:
                st.reordered += 1
            held = dues.pop(0)
            held.at_s = max(at, now + MAX_HOLD_S)  # released by the next datagram, or then
            self._held[direction] = held
        else:
            previous = self._held[direction]
            if previous is not None:  # the held one goes right behind this one
                self._held[direction] = None
                previous.at_s = at
                dues.append(self._due(at, direction, previous.data))
        for d in dues:
            heapq.heappush(self._queue, d)
        self._send_due(now)

    def _due(self, at_s: float, direction: Direction, data: bytes) -> _Due:
        self._order += 1
        return _Due(at_s, self._order, direction, data)

    def _send_due(self, now: float) -> None:
        for direction, held in self._held.items():
            if held is not None and held.at_s <= now:
                self._held[direction] = None
                heapq.heappush(self._queue, held)
        while self._queue and self._queue[0].at_s <= now:
            self._send(heapq.heappop(self._queue))

    def _send(self, due: _Due) -> None:
        st = self._stats[due.direction]
        if due.direction is Direction.OUT:
            sock, addr = self._forward, self.forward_address
        else:
            if self.client is None:
                return
            sock, addr = self._listen, self.client
        try:
            sock.sendto(due.data, addr)
        except (BlockingIOError, ConnectionRefusedError):
            with self._lock:
                st.send_errors += 1
            return
        with self._lock:
            st.sent += 1


# ------------------------------------------------------------------------ command line
def _address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    try:
        return host, int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer, got {port!r}") from None


def _parser() -> cli.Parser:
    p = cli.Parser(prog="python -m tools.linkproxy", description=__doc__.split("\n\n")[0])
    p.add_argument("--listen", type=_address, required=True, metavar="HOST:PORT",
                   help="where the client sends (loopback)")
    p.add_argument("--forward", type=_address, required=True, metavar="HOST:PORT",
                   help="where its datagrams go (loopback)")
    for name, what in (("loss", "probability a datagram is lost"),
                       ("duplicate", "probability a datagram is sent twice"),
                       ("reorder", "probability a datagram is held behind the next"),
                       ("delay", "fixed delay, s"), ("jitter", "extra uniform delay up to this, s")):
        p.add_argument(f"--{name}", type=float, default=0.0, metavar="X", help=f"{what}, both ways (0)")
        for d in Direction:
            p.add_argument(f"--{name}-{d.value}", type=float, default=None, metavar="X",
                           help=f"{what}, {d.value} only (default: --{name})")
    p.add_argument("--seed", type=int, default=0, help="random seed (0)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S s (default: Ctrl-C)")
    return p


def impairment_from_args(args: argparse.Namespace, direction: Direction) -> Impairment:
    """The :class:`Impairment` the command line asks for in ``direction``."""
    def pick(name: str) -> float:
        own = getattr(args, f"{name}_{direction.value}")
        return float(getattr(args, name) if own is None else own)
    return Impairment(loss=pick("loss"), duplicate=pick("duplicate"), reorder=pick("reorder"),
                      delay_s=pick("delay"), jitter_s=pick("jitter"))


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: run until ``--duration``, Ctrl-C or SIGTERM, then print the counters."""
    def body() -> int:
        args = _parser().parse_args(argv)
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise cli.UsageError(f"--duration must be > 0 s, got {args.duration!r}")
        try:
            out, back = (impairment_from_args(args, d) for d in Direction)
            proxy = LinkProxy(args.listen, args.forward, out=out, back=back, seed=args.seed)
        except ValueError as exc:
            raise cli.UsageError(str(exc)) from None
        host, port = proxy.listen_address
        stop = threading.Event()
        previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())  # stop as on Ctrl-C
        sys.stderr.write(f"linkproxy: {host}:{port} -> {args.forward[0]}:{args.forward[1]}\n")
        sys.stderr.flush()  # the line says it is listening (and stoppable)
        try:
            with proxy:
                end = math.inf if args.duration is None else time.monotonic() + args.duration
                while time.monotonic() < end and proxy.error is None and not stop.is_set():
                    stop.wait(min(0.2, max(end - time.monotonic(), 0.0)))
        except KeyboardInterrupt:
            pass
        finally:
            signal.signal(signal.SIGTERM, previous)
        if proxy.error is not None:
            raise OSError(f"proxy stopped: {proxy.error}")
        stats: dict[str, Any] = proxy.stats()
        for d, counters in stats.items():
            print(f"{d:5s}" + "".join(f" {k}={v}" for k, v in counters.items()))
        return 0
    return cli.run("python -m tools.linkproxy", body)


if __name__ == "__main__":
    raise SystemExit(main())
