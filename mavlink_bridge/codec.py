"""MAVLink 2 for the bridge: the one module that imports pymavlink.

Everything else in :mod:`mavlink_bridge` (and the ground link, :mod:`tools.ground`)
takes its MAVLink from here:

* :data:`mav`: pymavlink's ``common`` dialect for MAVLink 2 (message classes
  ``mav.MAVLink_<name>_message``, ids ``mav.MAVLINK_MSG_ID_<NAME>``, enums). It always
  frames MAVLink 2, so no ``MAVLINK20`` environment variable is needed.
* :func:`message_class`: the class of a message id, from ``common`` or, for the few
  messages we send that only ArduPilot's dialect defines (:data:`ARDUPILOT_MESSAGES`:
  PID_TUNING), from pymavlink's ``ardupilotmega`` dialect, imported on first use (it
  costs ~13 ms, and nothing needs it while those messages are off). Our parsers read
  ``common``: such a message comes back from them as ``UNKNOWN_<id>`` (ground stations
  such as MAVProxy and QGroundControl read ArduPilot's dialect).
* Reading: :func:`parse_datagram` (a UDP datagram carries whole frames) and
  :class:`StreamParser` (a byte stream, where frames span reads), both pymavlink's
  robust parser.
* Sending: :class:`FrameEncoder` packs and frames messages for one link, the bytes
  pymavlink would send (``tests/mavlink_bridge/test_codec.py`` compares them byte for
  byte); :class:`Prepared` is a packed message as plain data (id, ``crc_extra``,
  payload), so one packing serves every link and another process can frame it
  (:func:`frame_payload`, :mod:`mavlink_bridge.offload`).

Why a framer of our own: pymavlink packs a message object into one frame for one
sequence counter. The bridge packs each telemetry message once from its field values,
without building the object (:meth:`FrameEncoder.prepare_fields`), and frames that
payload per link, in this process or the send process; pymavlink has no public way to
frame a payload packed earlier. From field values this is about 1.8x faster than
building the object and packing it with pymavlink (``bench/bench_codec.py``). The frame:

* payload: the fields in wire order (``ordered_fieldnames``, arrays flattened) packed
  with the class's ``struct`` format, trailing zero bytes stripped (MAVLink 2, at least
  one byte kept);
* header ``0xFD, len, incompat 0, compat 0, seq, sysid, compid, msgid (24 bit)``;
* checksum CRC-16/MCRF4XX over header (without the magic byte), payload and the
  message's ``crc_extra`` byte (:func:`x25_crc`: ``fastcrc``, the C implementation
  pymavlink itself uses).

Messages with ``char`` fields (STATUSTEXT, PARAM_VALUE, ...) are rare: pymavlink packs
their payload, and they are framed like every other message. A link with a
:class:`~mavlink_bridge.signing.Signer` gets signed frames (incompat flag 0x01 in the
header the checksum covers, then link id, timestamp and signature:
:mod:`mavlink_bridge.signing`). Float fields can be sanitised on the way
(NaN/inf → 0, beyond the float32 range → clamped), which is how the bridge guarantees
that no non-finite value is ever sent.
"""

from __future__ import annotations

import functools
import inspect
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

from fastcrc import crc16
from pymavlink.dialects.v20 import common as mav

from mavlink_bridge.signing import IFLAG_SIGNED, Signer

#: The largest finite float32, for clamping float fields.
FLOAT32_MAX = 3.4028234663852886e38

#: Every byte value as a one-byte ``bytes`` (a message's crc_extra, appended per frame).
_BYTE = tuple(bytes((b,)) for b in range(256))
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_MAGIC_V2 = 0xFD
#: Bytes before the payload in an unsigned MAVLink 2 frame.
HEADER_LEN = 10
_mcrf4xx = crc16.mcrf4xx


def x25_crc(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's checksum (CRC-16/MCRF4XX, "X.25") of ``data``, continuing from ``crc``.

    Examples
    --------
    >>> hex(x25_crc(b"123456789"))  # the catalogue check value of CRC-16/MCRF4XX
    '0x6f91'
    """
    return _mcrf4xx(data, crc)


#: Ids of the messages we send that ``common`` lacks: their classes come from ``ardupilotmega``.
ARDUPILOT_MESSAGES = frozenset({194})  # PID_TUNING


@functools.cache
def message_class(msg_id: int) -> type[mav.MAVLink_message]:
    """The pymavlink class of message ``msg_id`` (see the module docstring); KeyError if unknown."""
    cls = mav.mavlink_map.get(msg_id)
    if cls is not None:
        return cls
    if msg_id not in ARDUPILOT_MESSAGES:
        raise KeyError(msg_id)
    from pymavlink.dialects.v20 import ardupilotmega  # lazy: see the module docstring

    return ardupilotmega.mavlink_map[msg_id]


def _robust_parser() -> mav.MAVLink:
    """A pymavlink parser that reports bad input as BAD_DATA messages instead of raising."""
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    return parser


def parse_datagram(data: bytes) -> tuple[list[mav.MAVLink_message], bool]:
    """Every message in one UDP datagram, and whether it ended inside a frame.

    A datagram carries whole frames, so each is parsed by a parser of its own (~2 µs,
    a tenth of decoding one message; pymavlink has no public way to reset a parser's
    buffer): a partial frame (dropped) cannot swallow the next
    datagram, and nothing waits in the parser for a later read (pymavlink's own reading
    returns one message per datagram read and, fed packetised datagrams, keeps the rest
    in an ever-growing buffer). Bad input comes back as ``BAD_DATA`` messages (their
    ``reason`` names a bad CRC) and unknown ids as ``UNKNOWN_<id>``.
    """
    parser = _robust_parser()
    msgs = parser.parse_buffer(data) or []
    return msgs, parser.buf_len() > 0


def raw_frame(msg: mav.MAVLink_message) -> bytes | bytearray:
    """The whole frame ``msg`` was decoded from, header to signature (what signing checks).

    The parsers here hold no key, so pymavlink decodes a signed frame without judging its
    signature and keeps it in the frame (:meth:`mavlink_bridge.signing.SigningSession.check`
    judges it).
    """
    return msg.get_msgbuf()


class StreamParser:
    """Messages from a byte stream (TCP, serial), where a frame may span reads."""

    def __init__(self) -> None:
        self._parser = _robust_parser()

    def feed(self, data: bytes) -> list[mav.MAVLink_message]:
        """The messages completed by ``data`` (bad input as ``BAD_DATA`` messages, as
        :func:`parse_datagram`); a partial frame waits for the next call."""
        return self._parser.parse_buffer(data) or []


def wire_float(value: float) -> float:
    """``value`` as a float32 field can carry it: NaN, ±inf → 0; beyond ±:data:`FLOAT32_MAX` → clamped."""
    if not math.isfinite(value):
        return 0.0
    return max(-FLOAT32_MAX, min(FLOAT32_MAX, value))


@dataclass(frozen=True)
class _Plan:
    """How to frame one message class (from its pymavlink metadata)."""

    names: tuple[str, ...]  # fields in wire order
    declared: tuple[int, ...]  # per wire position: the field's index in constructor order
    defaults: tuple[object, ...]  # the constructor's default per field (extensions have one)
    arrays: tuple[int, ...]  # array length per field (0: scalar)
    floats: tuple[int, ...]  # positions of float/double values in the flattened list
    packer: struct.Struct
    crc_extra: int
    msg_id: int


def _plan(cls: type[mav.MAVLink_message]) -> _Plan | None:
    """The framing plan of ``cls``, or None if it has char fields (pymavlink packs those)."""
    names = tuple(cls.ordered_fieldnames)
    by_name = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    types = [by_name[n] for n in names]
    if any(t == "char" for t in types):
        return None
    arrays = tuple(int(n) for n in cls.array_lengths)
    floats: list[int] = []
    pos = 0
    for t, n in zip(types, arrays, strict=True):
        width = max(n, 1)
        if t in ("float", "double"):
            floats.extend(range(pos, pos + width))
        pos += width
    declared = tuple(cls.fieldnames.index(n) for n in names)
    params = inspect.signature(cls.__init__).parameters
    defaults = tuple(params[n].default if n in params else inspect.Parameter.empty for n in cls.fieldnames)
    return _Plan(names, declared, defaults, arrays, tuple(floats), cls.unpacker, int(cls.crc_extra),
                 int(cls.id))


class FrameEncoder:
    """Frames messages for one link: its sequence counter and our system/component id.

    Parameters
    ----------
    sysid, compid : int
        Our MAVLink system and component id (1..255).
    signer : Signer or None
        Signs every frame of this link (None: unsigned frames).
    """

    def __init__(self, sysid: int, compid: int, signer: Signer | None = None) -> None:
        self.sysid, self.compid = int(sysid), int(compid)
        #: Sequence number of the next frame (0..255, wraps).
        self.seq = 0
        #: Signs this link's frames (None: unsigned); may be replaced at any time.
        self.signer = signer
        self._plans: dict[type, _Plan | None] = {}
        self._fallback = mav.MAVLink(None, self.sysid, self.compid)  # packs char-field payloads

    def encode(self, msg: mav.MAVLink_message, *, sanitize: bool = True) -> tuple[bytes, int]:
        """The MAVLink 2 frame of ``msg`` and how many float values were sanitised.

        With ``sanitize`` every float field is made sendable (:func:`wire_float`) and the
        replacements are counted; without it floats go out bit for bit (an INT32
        PARAM_VALUE travels in a float's bytes and may look like a NaN).
        Raises ``struct.error`` / ``OverflowError`` for an integer field out of its
        wire range (a builder bug: the caller counts and drops the message).
        """
        prepared = self.prepare(msg, sanitize=sanitize)
        return self.frame(prepared), prepared.sanitized

    def prepare(self, msg: mav.MAVLink_message, *, sanitize: bool = True) -> Prepared:
        """The link-independent part of framing ``msg`` (payload, sanitising; see :meth:`encode`).

        A broadcast prepares once and frames the result for every link (:meth:`frame`).
        """
        plan = self._plan_of(type(msg))
        if plan is None:
            bad = _sanitize_fields(msg) if sanitize else 0
            # pymavlink frames it (header, payload, CRC); only the payload is kept.
            payload = bytes(msg.pack(self._fallback)[HEADER_LEN:-2])
            return Prepared(int(msg.get_msgId()), int(msg.crc_extra), payload, bad)
        values: list[object] = []
        for name, n in zip(plan.names, plan.arrays, strict=True):
            v = getattr(msg, name)
            if n:
                values.extend(v)
            else:
                values.append(v)
        return self._pack(plan, values, sanitize)

    def prepare_fields(self, cls: type[mav.MAVLink_message], fields: Sequence[object], *,
                       sanitize: bool = True) -> Prepared:
        """As :meth:`prepare` for ``cls(*fields)``, without building the message object.

        ``fields`` are the values in the constructor's order (arrays as sequences). The
        telemetry streams take this path; the bytes are those of :meth:`prepare`
        (``tests/mavlink_bridge/test_codec.py``).
        """
        plan = self._plan_of(cls)
        if plan is None:
            return self.prepare(cls(*fields), sanitize=sanitize)
        if len(fields) < len(plan.defaults):  # trailing extension fields left at their defaults
            fields = (*fields, *plan.defaults[len(fields):])
            if inspect.Parameter.empty in fields:
                raise TypeError(f"{cls.__name__}: a field without a default is missing")
        values: list[object] = []
        for i, n in zip(plan.declared, plan.arrays, strict=True):
            if n:
                values.extend(fields[i])  # type: ignore[arg-type]
            else:
                values.append(fields[i])
        return self._pack(plan, values, sanitize)

    def _plan_of(self, cls: type[mav.MAVLink_message]) -> _Plan | None:
        try:
            return self._plans[cls]
        except KeyError:
            plan = self._plans[cls] = _plan(cls)
            return plan

    @staticmethod
    def _pack(plan: _Plan, values: list[object], sanitize: bool) -> Prepared:
        """Sanitise (see :meth:`encode`) and pack the wire-order ``values``."""
        bad = 0
        if sanitize:
            # Fast path: a sum is finite exactly when every term is (short of overflow, which
            # takes the slow path too), and packing refuses floats beyond the float32 range.
            try:
                if math.isfinite(sum(values)):  # type: ignore[arg-type]
                    payload = trim_payload(plan.packer.pack(*values))
                    return Prepared(plan.msg_id, plan.crc_extra, payload, 0)
            except (OverflowError, TypeError):
                pass
            for i in plan.floats:
                v = values[i]
                if not -FLOAT32_MAX <= v <= FLOAT32_MAX:  # type: ignore[operator]
                    values[i] = wire_float(float(v))  # type: ignore[arg-type]
                    bad += 1
        return Prepared(plan.msg_id, plan.crc_extra, trim_payload(plan.packer.pack(*values)), bad)

    def frame(self, prepared: Prepared) -> bytes:
        """Frame a prepared message with this link's next sequence number.

        An unsigned frame is a pure function of the payload, the ids and the sequence
        number, so the last one built from ``prepared`` is reused when those match (a
        broadcast to links whose counters agree frames once). A signed frame is new every
        time (its timestamp).
        """
        key = (self.seq, self.sysid, self.compid)
        self.seq = (self.seq + 1) & 0xFF
        if self.signer is not None:
            return self.signer.sign(frame_payload(prepared.msg_id, prepared.crc_extra, prepared.payload, *key,
                                                  incompat=IFLAG_SIGNED))
        if prepared.frame_key == key:
            return prepared.frame
        frame = frame_payload(prepared.msg_id, prepared.crc_extra, prepared.payload, *key)
        prepared.frame_key, prepared.frame = key, frame
        return frame


def trim_payload(packed: bytes) -> bytes:
    """A packed payload as MAVLink 2 sends it: trailing zero bytes trimmed, at least one byte kept."""
    return packed.rstrip(b"\0") or b"\0"


def frame_payload(msg_id: int, crc_extra: int, payload: bytes, seq: int, sysid: int, compid: int, *,
                  incompat: int = 0) -> bytes:
    """The MAVLink 2 frame of ``payload`` (already packed and zero-trimmed), without a signature.

    ``msg_id`` is 24 bit, ``crc_extra`` the message's CRC seed byte, ``seq`` 0..255;
    ``incompat`` the header's incompat flags (``IFLAG_SIGNED`` when a signature follows:
    :meth:`mavlink_bridge.signing.Signer.sign` appends it).
    """
    body = _HEADER.pack(_MAGIC_V2, len(payload), incompat, 0, seq, sysid, compid,
                        msg_id & 0xFFFF, msg_id >> 16) + payload
    # One checksum over header (without the magic byte), payload and crc_extra.
    return body + _CRC.pack(_mcrf4xx(body[1:] + _BYTE[crc_extra]))


@dataclass(slots=True)
class Prepared:
    """A message ready to frame on any link (:meth:`FrameEncoder.prepare`): plain data.

    Attributes
    ----------
    msg_id : int
        The message id (24 bit).
    crc_extra : int
        The message's CRC seed byte (``crc_extra`` of its pymavlink class).
    payload : bytes
        The packed, zero-trimmed payload (at least one byte).
    sanitized : int
        How many float values were replaced.
    frame_key, frame : tuple and bytes
        The last frame built from it and its ``(seq, sysid, compid)`` (see
        :meth:`FrameEncoder.frame`).
    """

    msg_id: int
    crc_extra: int
    payload: bytes
    sanitized: int = 0
    frame_key: tuple[int, int, int] = (-1, -1, -1)
    frame: bytes = b""


def _sanitize_fields(msg: mav.MAVLink_message) -> int:
    """Make the float fields of ``msg`` sendable in place (:func:`wire_float`); how many changed."""
    bad = 0
    for name, t in zip(type(msg).fieldnames, type(msg).fieldtypes, strict=True):
        if t not in ("float", "double"):
            continue
        value = getattr(msg, name)
        if isinstance(value, list):
            n_bad = sum(1 for v in value if not -FLOAT32_MAX <= v <= FLOAT32_MAX)
            if n_bad:
                setattr(msg, name, [wire_float(float(v)) for v in value])
                bad += n_bad
        elif not -FLOAT32_MAX <= value <= FLOAT32_MAX:
            setattr(msg, name, wire_float(float(value)))
            bad += 1
    return bad
