"""MAVLink 2 message signing: the key, the signing clock, outgoing signatures, incoming checks.

The frame (mavlink.io, "Message signing"): a signed MAVLink 2 frame has incompat flag
:data:`IFLAG_SIGNED` and :data:`SIGNATURE_LEN` more bytes after the checksum: the
sender's link id (1 byte), a timestamp (6 bytes, little-endian, in 10 µs units since
2015-01-01 00:00 UTC: :func:`timestamp_from_wall`) and the signature, the first 6 bytes
of SHA-256(key + header + payload + checksum + link id + timestamp).

What the emulator does, per link (``docs/mavlink.md``, "Signing"), as PX4 and ArduPilot do:

* **Outgoing**: once a key exists every frame on every link is signed
  (:class:`Signer`, each link with its own link id and strictly increasing timestamps
  from a :class:`SigningClock`). Clients without the key read signed frames all the
  same (pymavlink and the MAVLink C library check a signature only when they hold a key).
* **Incoming** (:meth:`SigningSession.check`): a link either *requires* signing or not.
  A signed frame is checked on every link: a bad signature, a signature with no key to
  check it against, a timestamp not newer than the last one of its stream (link id,
  system, component: a replay) or, for a stream not seen yet, more than
  :data:`NEW_STREAM_TOLERANCE` behind our *reference* time (below), is refused. On a link that requires
  signing an unsigned frame is refused too, except :data:`UNSIGNED_ALLOWED`
  (RADIO_STATUS: ArduPilot's list; PX4 also lets HEARTBEAT through, but here a
  ground station's HEARTBEAT resets the data-link-loss failsafe, so it must be signed).
  The signature is checked before the timestamp is recorded, so a forged frame cannot
  move a stream's timestamp.
* **SETUP_SIGNING** (:meth:`SigningSession.setup`): accepted when validly signed with
  the current key (PX4's rule for changing a key), or unsigned on a *trusted* link: a
  loopback link that does not require signing (ArduPilot trusts its USB channel, a local
  cable, the same way); never while armed (PX4). An all-zero key and timestamp turns
  signing off. The key is written to the key file (:class:`KeyStore`).
* **Restarts**: our timestamp, our reference time and every stream's last timestamp are
  saved beside the key file at a bounded rate, off the control loop (:class:`StateSaver`),
  and the streams' saved timestamps keep refusing the frames heard before the restart.
  On start our (outgoing) clock runs from :func:`restart_floor`: ``max(wall clock, saved +
  RESTART_MARGIN)`` (ArduPilot saves every 30 s and adds a minute) when the saved clock ran
  ahead of the wall clock, or the wall clock is now behind the saved reference; with a wall
  clock that kept going, from ``max(wall clock, saved + 1)``: a minute's lead would be
  adopted by every ground station (pymavlink and the C library raise their own timestamp
  to the newest they receive), and a ground station restarted within that minute would
  then be refused as a replay of itself. The reference time that judges a new stream's
  age is ``max(wall clock, saved reference)``, never with the margin, for the same reason.

This module is pure Python on bytes (``hashlib``); :mod:`mavlink_bridge.codec` frames with
it, and nothing here imports pymavlink.
"""

from __future__ import annotations

import hashlib
import json
import logging
import struct
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from fcu.atomicfile import write_atomic
from plant.errors import ConfigError

logger = logging.getLogger(__name__)

#: Permission bits of the key file and the state file: the owner's only (read, write).
_SECRET_MODE = 0o600
#: Bytes in a secret key.
KEY_LEN = 32
#: The incompat flag of a signed frame.
IFLAG_SIGNED = 0x01
#: Bytes after the checksum of a signed frame: link id, timestamp, signature.
SIGNATURE_LEN = 13
#: 2015-01-01 00:00:00 UTC as a Unix time, s: the signing timestamp's epoch.
EPOCH_S = 1420070400
#: Timestamp units per second (10 µs).
TICKS_PER_S = 100_000
#: Largest timestamp (48 bits).
MAX_TIMESTAMP = (1 << 48) - 1
#: How far behind our clock a stream not seen yet may start (60 s, as pymavlink and the
#: MAVLink C library): older frames may be recordings made before we started.
NEW_STREAM_TOLERANCE = 60 * TICKS_PER_S
#: Added to the saved timestamp on start (ArduPilot's minute): the clock may have run
#: past the last save before the process stopped.
RESTART_MARGIN = 60 * TICKS_PER_S
#: Streams (link id, system, component) remembered; beyond it the one heard least recently goes.
MAX_STREAMS = 256
#: Message ids accepted unsigned on a link that requires signing (RADIO_STATUS, from a
#: radio modem that cannot sign).
UNSIGNED_ALLOWED: frozenset[int] = frozenset({109})
#: Wall seconds between saves of the signing state (only when it changed).
SAVE_PERIOD_S = 1.0
#: The SETUP_SIGNING message id.
SETUP_SIGNING_ID = 256
_TS = struct.Struct("<Q")
_HEADER_LEN = 10


def timestamp_from_wall(wall_s: float) -> int:
    """A signing timestamp (10 µs units since 2015-01-01 UTC) of a Unix time ``wall_s`` (s).

    Examples
    --------
    >>> timestamp_from_wall(1420070401.5)
    150000
    """
    return max(0, min(MAX_TIMESTAMP, int((wall_s - EPOCH_S) * TICKS_PER_S)))


def passphrase_key(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup PASS`` and Mission Planner derive: SHA-256 of the text."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


class SigningClock:
    """Our signing timestamp: the wall clock at start (or a floor above it), then monotonic time.

    Parameters
    ----------
    floor : int
        Lowest timestamp to start from (our clock after a restart: :func:`restart_floor`;
        the reference clock: the saved reference).
    wall : callable
        Unix time, s (default :func:`time.time`).
    monotonic_ns : callable
        Monotonic time, ns (default :func:`time.monotonic_ns`): a wall clock stepped
        backwards never makes the timestamp go back.
    """

    def __init__(self, floor: int = 0, *, wall: Callable[[], float] = time.time,
                 monotonic_ns: Callable[[], int] = time.monotonic_ns) -> None:
        self._mono = monotonic_ns
        self._base = max(timestamp_from_wall(wall()), int(floor))
        self._t0 = monotonic_ns()

    def now(self) -> int:
        """The timestamp now (10 µs units since 2015-01-01)."""
        return min(MAX_TIMESTAMP, self._base + (self._mono() - self._t0) // 10_000)

    def raise_to(self, timestamp: int) -> None:
        """Never read below ``timestamp`` from now on (SETUP_SIGNING's initial timestamp)."""
        if timestamp > self.now():
            self._base, self._t0 = int(timestamp), self._mono()


class Signer:
    """Signs the frames of one outgoing link.

    Parameters
    ----------
    key : bytes
        The 32-byte secret key.
    link_id : int
        Our link id on this link (0..255; the link's index).
    clock : SigningClock
        Timestamp source; frames of this link get strictly increasing timestamps.
    """

    def __init__(self, key: bytes, link_id: int, clock: SigningClock) -> None:
        if len(key) != KEY_LEN:
            raise ConfigError(f"a signing key is {KEY_LEN} bytes, got {len(key)}")
        self._keyed = hashlib.sha256(key)
        self._link = bytes((link_id & 0xFF,))
        self._clock = clock
        self.last = 0

    def sign(self, frame: bytes) -> bytes:
        """``frame`` (header with :data:`IFLAG_SIGNED` set, payload, checksum) with its signature block."""
        ts = max(self._clock.now(), self.last + 1)
        self.last = ts
        tail = self._link + _TS.pack(ts)[:6]
        h = self._keyed.copy()
        h.update(frame)
        h.update(tail)
        return frame + tail + h.digest()[:6]


class Verdict(Enum):
    """What :meth:`SigningSession.check` decided about one incoming frame; the value is the
    refusal key counted in :attr:`mavlink_bridge.stats.BridgeStats.refused`."""

    SIGNED = "signed"
    """Validly signed with our key, timestamp fresh: accepted."""
    UNSIGNED_OK = "unsigned_ok"
    """Unsigned, on a link that does not require signing (or an allowed id): accepted."""
    UNSIGNED = "unsigned"
    """Unsigned on a link that requires signing: refused."""
    BAD_SIGNATURE = "bad_signature"
    """Signed, but not with our key (or damaged): refused."""
    NO_KEY = "signed_no_key"
    """Signed, and we have no key to check it: refused."""
    REPLAYED = "replayed"
    """Timestamp not newer than the last of its stream: refused."""
    STALE = "stale_timestamp"
    """A new stream whose timestamp is more than :data:`NEW_STREAM_TOLERANCE` behind our reference time."""

    @property
    def accepted(self) -> bool:
        """True for :attr:`SIGNED` and :attr:`UNSIGNED_OK`."""
        return self is Verdict.SIGNED or self is Verdict.UNSIGNED_OK


#: A stream: (sender's link id, system id, component id).
StreamKey = tuple[int, int, int]


@dataclass(frozen=True)
class SigningState:
    """What is saved beside the key file (10 µs units since 2015-01-01).

    Attributes
    ----------
    timestamp : int
        Our outgoing clock.
    reference : int
        Our reference time (the latest wall-clock time known).
    streams : Mapping
        Each stream's last accepted timestamp.
    """

    timestamp: int = 0
    reference: int = 0
    streams: Mapping[StreamKey, int] = field(default_factory=dict)


class SigningSession:
    """The signing state of one vehicle: key, per-link rules, clock and streams (see the module docstring).

    Parameters
    ----------
    key : bytes or None
        The secret key, or None (no key yet: signed frames are refused, nothing is signed).
    required : sequence of bool
        Per link (bridge order): whether unsigned frames are refused.
    trusted : sequence of bool
        Per link: whether an unsigned SETUP_SIGNING is accepted there (see :func:`trusted_links`).
    clock : SigningClock
        Our timestamp (outgoing frames, SETUP_SIGNING's initial timestamp).
    reference : SigningClock
        The time a new stream's first timestamp is judged against (default: the wall clock).
    streams : mapping
        Saved stream timestamps (:class:`SigningState`).
    store : KeyStore or None
        Where a key set by SETUP_SIGNING is written; None: SETUP_SIGNING is refused.
    """

    def __init__(self, key: bytes | None, required: Sequence[bool], *, trusted: Sequence[bool] | None = None,
                 clock: SigningClock | None = None, reference: SigningClock | None = None,
                 streams: Mapping[StreamKey, int] | None = None,
                 store: KeyStore | None = None) -> None:
        self._key: bytes | None = None
        self._keyed: hashlib._Hash | None = None
        self.set_key(key)
        self.required: tuple[bool, ...] = tuple(bool(r) for r in required)
        self.trusted: tuple[bool, ...] = (tuple(bool(t) for t in trusted) if trusted is not None
                                          else (False,) * len(self.required))
        if len(self.trusted) != len(self.required):
            raise ConfigError("signing: one 'trusted' flag per link")
        self.clock = clock if clock is not None else SigningClock()
        self.reference = reference if reference is not None else SigningClock()
        self._streams: dict[StreamKey, int] = dict(streams or {})
        self._store = store
        self._lock = threading.Lock()
        self._changes = 0

    @classmethod
    def unsigned(cls, n_links: int) -> SigningSession:
        """No key and no link requiring signing: unsigned frames pass, signed ones are refused."""
        return cls(None, (False,) * n_links)

    @property
    def key(self) -> bytes | None:
        """The secret key in force, or None."""
        return self._key

    def set_key(self, key: bytes | None) -> None:
        """Install ``key`` (None or all zero: no key)."""
        if key is not None and len(key) != KEY_LEN:
            raise ConfigError(f"a signing key is {KEY_LEN} bytes, got {len(key)}")
        if key is None or not any(key):
            self._key, self._keyed = None, None
        else:
            self._key, self._keyed = bytes(key), hashlib.sha256(key)

    @property
    def changes(self) -> int:
        """Incremented whenever the saved state would differ (:class:`StateSaver` polls it)."""
        return self._changes

    def check(self, link: int, frame: bytes | bytearray) -> Verdict:
        """Whether the raw MAVLink 2 ``frame`` that arrived on ``link`` may be acted on (module docstring).

        Parameters
        ----------
        link : int
            Index of the link it arrived on.
        frame : bytes
            The whole frame as received (header to signature; MAVLink 1 frames count as unsigned).
        """
        v2 = len(frame) >= _HEADER_LEN + 2 and frame[0] == 0xFD
        if not (v2 and frame[2] & IFLAG_SIGNED):
            if not self.required[link]:
                return Verdict.UNSIGNED_OK
            msg_id = frame[7] | frame[8] << 8 | frame[9] << 16 if v2 else -1
            return Verdict.UNSIGNED_OK if msg_id in UNSIGNED_ALLOWED else Verdict.UNSIGNED
        keyed = self._keyed
        if keyed is None:
            return Verdict.NO_KEY
        if len(frame) < _HEADER_LEN + 2 + SIGNATURE_LEN:
            return Verdict.BAD_SIGNATURE
        h = keyed.copy()
        h.update(frame[:-6])
        if h.digest()[:6] != frame[-6:]:
            return Verdict.BAD_SIGNATURE
        ts = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[-13], frame[5], frame[6])
        with self._lock:
            last = self._streams.get(stream)
            if last is not None:
                if ts <= last:
                    return Verdict.REPLAYED
            elif ts + NEW_STREAM_TOLERANCE < self.reference.now():
                return Verdict.STALE
            self._streams[stream] = ts
            if last is None and len(self._streams) > MAX_STREAMS:
                del self._streams[min(self._streams, key=self._streams.__getitem__)]
            self._changes += 1
        return Verdict.SIGNED

    def setup(self, link: int, signed: bool, key: bytes, initial_timestamp: int, *,
              armed: bool) -> tuple[bool, str]:
        """Apply SETUP_SIGNING from ``link``; ``(accepted, text for the ground station)``.

        Parameters
        ----------
        link : int
            The link it arrived on.
        signed : bool
            Whether it was validly signed with the current key (:attr:`Verdict.SIGNED`).
        key : bytes
            The new 32-byte key (all zero with ``initial_timestamp`` 0: signing off).
        initial_timestamp : int
            The sender's timestamp (10 µs units since 2015-01-01): our clock never reads below it.
        armed : bool
            Whether the vehicle is armed (a key is never changed then).
        """
        if armed:
            return False, "SETUP_SIGNING refused: disarm first"
        if not (signed or self.trusted[link]):
            return False, ("SETUP_SIGNING refused: sign it with the current key, or send it on a "
                           "loopback link that does not require signing")
        if self._store is None:
            return False, "SETUP_SIGNING refused: no key file (start fcu with --signing-key FILE)"
        key = bytes(key)
        if len(key) != KEY_LEN:
            return False, f"SETUP_SIGNING refused: the key must be {KEY_LEN} bytes"
        off = not any(key) and initial_timestamp == 0
        if not any(key) and not off:
            return False, "SETUP_SIGNING refused: an all-zero key (with timestamp 0 it turns signing off)"
        try:  # written at once, in the loop: SETUP_SIGNING is accepted only disarmed
            self._store.save_key(None if off else key)
        except ConfigError as exc:
            return False, f"SETUP_SIGNING failed: {exc}"
        self.set_key(None if off else key)
        self.clock.raise_to(int(initial_timestamp))
        with self._lock:
            self._changes += 1
        return True, "signing off" if off else "signing key set"

    def state(self) -> SigningState:
        """A copy of what is saved beside the key file."""
        with self._lock:
            return SigningState(self.clock.now(), self.reference.now(), dict(self._streams))


def trusted_links(required: Sequence[bool], loopback: Sequence[bool]) -> tuple[bool, ...]:
    """The links on which an unsigned SETUP_SIGNING is accepted: loopback, not requiring signing."""
    return tuple(not r and lb for r, lb in zip(required, loopback, strict=True))


@dataclass(frozen=True)
class LinkArg:
    """A ``--mavlink`` argument split into the device and its signing rule.

    Attributes
    ----------
    device : str
        ``udpin:HOST:PORT`` or ``udpout:HOST:PORT``.
    signing : bool or None
        ``,signed`` → True (unsigned frames refused), ``,unsigned`` → False, none → None
        (the default: required whenever ``--signing-key`` is given).
    """

    device: str
    signing: bool | None = None


def parse_link_arg(text: str) -> LinkArg:
    """Split ``DEVICE[,signed|,unsigned]``.

    Examples
    --------
    >>> parse_link_arg("udpin:0.0.0.0:14550,signed")
    LinkArg(device='udpin:0.0.0.0:14550', signing=True)
    """
    device, sep, option = text.strip().partition(",")
    if not sep:
        return LinkArg(device)
    option = option.strip().lower()
    if option not in ("signed", "unsigned"):
        raise ConfigError(f"link {text!r}: expected DEVICE, DEVICE,signed or DEVICE,unsigned")
    return LinkArg(device, option == "signed")


def read_key_file(path: Path) -> tuple[bytes | None, int]:
    """The key in ``path`` and a timestamp floor from it (0 if none); (None, 0) if there is no file.

    Formats: 32 raw bytes; 40 bytes as PX4's ``mavlink-signing-key.bin`` (key, then the
    timestamp as a little-endian uint64); or 64 hexadecimal digits (text). An all-zero key
    is no key.
    """
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None, 0
    except OSError as exc:
        raise ConfigError(f"signing key {path}: cannot read it: {exc.strerror or exc}") from None
    floor = 0
    text = raw.strip()
    if len(raw) == KEY_LEN + 8 and not _is_hex(text):
        key, floor = raw[:KEY_LEN], _TS.unpack(raw[KEY_LEN:])[0]
    elif len(raw) == KEY_LEN and not _is_hex(text):
        key = raw
    elif len(text) == 2 * KEY_LEN and _is_hex(text):
        key = bytes.fromhex(text.decode("ascii"))
    else:
        raise ConfigError(f"signing key {path}: expected {KEY_LEN} bytes, PX4's {KEY_LEN + 8}-byte "
                          f"key file, or {2 * KEY_LEN} hex digits (got {len(raw)} bytes)")
    return (key if any(key) else None), min(floor, MAX_TIMESTAMP)


def _is_hex(text: bytes) -> bool:
    return bool(text) and all(c in b"0123456789abcdefABCDEF" for c in text)


class KeyStore:
    """The key file and the signing state saved beside it (``FILE.state``, JSON).

    Parameters
    ----------
    path : Path
        The key file (``--signing-key``); it need not exist yet.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.state_path = self.path.with_name(self.path.name + ".state")
        if not self.path.parent.is_dir():
            raise ConfigError(f"signing key {self.path}: folder {self.path.parent} does not exist")

    def load(self) -> tuple[bytes | None, SigningState]:
        """The key (None if there is none yet) and the saved state (timestamp: the largest saved)."""
        key, floor = read_key_file(self.path)
        try:
            if key is not None and self.path.stat().st_mode & 0o077:
                logger.warning("signing key %s can be read by other users (chmod 600 it)", self.path)
        except OSError:
            pass
        state = SigningState(floor, floor, {})
        try:
            data = json.loads(self.state_path.read_text())
            streams = {(int(a), int(b), int(c)): int(ts) for a, b, c, ts in data.get("streams", [])}
            state = SigningState(max(floor, int(data.get("timestamp", 0))),
                                 max(floor, int(data.get("reference", 0))), streams)
        except FileNotFoundError:
            pass
        except (OSError, ValueError, TypeError, AttributeError) as exc:
            # The state only narrows a replay window: a damaged file costs that, not the start.
            logger.warning("signing state %s unreadable (%s): starting from the wall clock",
                           self.state_path, exc)
        return key, state

    def save_key(self, key: bytes | None) -> None:
        """Write ``key`` (None: 32 zero bytes, no key) to the key file. Raises ConfigError."""
        try:
            write_atomic(self.path, key if key is not None else bytes(KEY_LEN), _SECRET_MODE)
        except OSError as exc:
            raise ConfigError(f"cannot write {self.path}: {exc.strerror or exc}") from None

    def save_state(self, state: SigningState) -> None:
        """Write ``state`` beside the key file. Raises OSError."""
        streams = sorted([*k, ts] for k, ts in state.streams.items())
        text = json.dumps({"timestamp": state.timestamp, "reference": state.reference, "streams": streams})
        write_atomic(self.state_path, text.encode(), _SECRET_MODE)


def restart_floor(state: SigningState, wall: int) -> int:
    """Where our clock starts after a restart (module docstring), given the saved ``state`` and
    the wall clock ``wall`` (both in 10 µs units since 2015-01-01).

    Examples
    --------
    >>> restart_floor(SigningState(timestamp=1000, reference=1000), wall=5000)  # the wall clock went on
    1001
    >>> restart_floor(SigningState(timestamp=1000, reference=1000), wall=10) == 1000 + RESTART_MARGIN
    True
    """
    if not state.timestamp:
        return 0
    # A second of slack: the two clocks are read a moment apart.
    if state.timestamp > state.reference + TICKS_PER_S or wall < state.reference:
        return state.timestamp + RESTART_MARGIN
    return state.timestamp + 1


def open_session(path: Path, required: Sequence[bool],
                 trusted: Sequence[bool]) -> tuple[SigningSession, KeyStore]:
    """A session from the key file ``path`` and its saved state (clock from
    :func:`restart_floor`, reference from ``max(wall clock, saved reference)``).
    Raises ConfigError for an unreadable key."""
    store = KeyStore(path)
    key, state = store.load()
    floor = restart_floor(state, timestamp_from_wall(time.time()))
    session = SigningSession(key, required, trusted=trusted, clock=SigningClock(floor),
                             reference=SigningClock(state.reference), streams=state.streams, store=store)
    return session, store


class StateSaver:
    """Saves a session's state beside its key file every :data:`SAVE_PERIOD_S` when it changed
    or our clock has run half a :data:`RESTART_MARGIN` past the last save, from a thread of
    its own (never in the control loop), and once more at :meth:`close`.

    A failed save is logged (thinned) and retried at the next period; it never raises.
    """

    def __init__(self, session: SigningSession, store: KeyStore, period_s: float = SAVE_PERIOD_S) -> None:
        self._session, self._store, self._period = session, store, period_s
        self._stop = threading.Event()
        self._saved = -1
        self._last_ts = 0
        self.failures = 0
        self._thread = threading.Thread(target=self._run, name="fcu-signing-saver", daemon=True)
        self._thread.start()

    def _due(self) -> bool:
        # Our own clock advances without any change: save it at least every RESTART_MARGIN / 2.
        return (self._session.changes != self._saved
                or self._session.clock.now() - self._last_ts > RESTART_MARGIN // 2)

    def save(self) -> bool:
        """Save now; True on success."""
        changes = self._session.changes
        state = self._session.state()
        try:
            self._store.save_state(state)
        except OSError as exc:
            self.failures += 1
            if self.failures & (self.failures - 1) == 0:
                logger.warning("cannot save the signing state to %s (%s #%d)", self._store.state_path,
                               exc.strerror or exc, self.failures)
            return False
        self._saved, self._last_ts = changes, state.timestamp
        return True

    def _run(self) -> None:
        while not self._stop.wait(self._period):
            if self._due():
                self.save()

    def close(self) -> None:
        """Stop the thread and save a last time."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.save()
