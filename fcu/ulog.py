"""A small writer of PX4's ULog format: the file the vehicle's loop record is served as.

ULog (PX4's flight log, read by pyulog, PlotJuggler and Flight Review) is a 16-byte file
header followed by messages, each ``uint16 msg_size`` (bytes after the 3-byte header),
``uint8 msg_type``, then ``msg_size`` bytes, little-endian throughout:

* file header: ``"ULog"``, ``0x01 0x12 0x35``, version 1, ``uint64`` timestamp (µs);
* ``'B'`` flag bits (first message): 8 compat flags, 8 incompat flags, 3 ``uint64``
  appended-data offsets, all 0 here;
* ``'F'`` format: ``"name:type field;type field;..."`` (types ``uint64_t``, ``float``,
  ``uint8_t``, ..., arrays as ``float[4]``; fields packed with no padding);
* ``'I'`` info and ``'P'`` parameter: ``uint8 key_len``, the key ``"type name"``
  (``char[12] sys_name``, ``float MPC_LAND_SPEED``, ``int32_t FCU_LAW``), the value's bytes;
* ``'A'`` add logged message: ``uint8 multi_id``, ``uint16 msg_id``, the format's name;
* ``'L'`` logged string: ``uint8 log_level`` (ASCII ``'0'``..``'7'``), ``uint64`` timestamp
  (µs), the text (:func:`logged_string`); a ``'P'`` message after the definitions is a
  parameter changed in flight;
* ``'D'`` data: ``uint16 msg_id``, then one record of the format; the first field of a
  logged format is ``uint64_t timestamp`` (µs).

A :class:`Topic` is declared once (its fields); its ``'F'`` text and its ``struct``
record are derived from that declaration. :data:`FCU_LOOP` is the loop record
(:mod:`fcu.recorder`). Data messages are framed by the caller, who may write a record
straight into a preallocated ``'D'`` message (:meth:`Topic.data_prefix`):
:func:`ulog_bytes` joins definitions and already-framed data.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

from plant.errors import ConfigError

#: The first 7 bytes of every ULog file, then the version byte.
MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
#: Bytes of a message header (``uint16 msg_size``, ``uint8 msg_type``).
MSG_HEADER_LEN = 3

#: ULog scalar types and their ``struct`` codes (little-endian, no padding).
TYPE_CODES: Mapping[str, str] = {
    "int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i",
    "uint32_t": "I", "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d",
    "bool": "?", "char": "c",
}

_HEADER = struct.Struct("<HB")
_FIELD = re.compile(r"^([a-z0-9_]+)(?:\[([1-9][0-9]*)\])?$")


def _message(msg_type: bytes, payload: bytes) -> bytes:
    """One ULog message: header (size, type) and ``payload``."""
    if len(payload) > 0xFFFF:
        raise ConfigError(f"ULog message '{msg_type.decode()}' too long ({len(payload)} bytes)")
    return _HEADER.pack(len(payload), msg_type[0]) + payload


@dataclass(frozen=True)
class Topic:
    """A logged message format: its name and ``(type, name)`` fields, in record order.

    The first field must be ``uint64_t timestamp`` (µs), as ULog requires of logged data.
    """

    name: str
    fields: tuple[tuple[str, str], ...]
    _codes: str = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.fields or self.fields[0] != ("uint64_t", "timestamp"):
            raise ConfigError(f"topic {self.name!r}: the first field must be uint64_t timestamp")
        codes = []
        for type_text, _name in self.fields:
            m = _FIELD.match(type_text)
            if m is None or m.group(1) not in TYPE_CODES:
                raise ConfigError(f"topic {self.name!r}: unknown ULog type {type_text!r}")
            codes.append(f"{m.group(2) or ''}{TYPE_CODES[m.group(1)]}")
        object.__setattr__(self, "_codes", "".join(codes))

    @cached_property
    def record(self) -> struct.Struct:
        """The ``struct`` of one record (the fields, arrays flattened, no padding)."""
        return struct.Struct("<" + self._codes)

    @property
    def format_text(self) -> str:
        """The ``'F'`` message's text: ``name:type field;...;``."""
        return f"{self.name}:" + "".join(f"{t} {n};" for t, n in self.fields)

    def data_prefix(self, msg_id: int) -> bytes:
        """The first bytes of this topic's ``'D'`` message for ``msg_id``: header and msg_id.

        A data message is this prefix followed by one :attr:`record`.
        """
        return _HEADER.pack(2 + self.record.size, ord("D")) + struct.pack("<H", msg_id)

    def data_message(self, msg_id: int, *values: object) -> bytes:
        """One whole ``'D'`` message of ``values`` (the fields, arrays flattened)."""
        return self.data_prefix(msg_id) + self.record.pack(*values)


def file_header(timestamp_us: int) -> bytes:
    """The 16-byte file header with the log's start ``timestamp_us`` (µs)."""
    return MAGIC + bytes((VERSION,)) + struct.pack("<Q", max(0, int(timestamp_us)))


def flag_bits() -> bytes:
    """The ``'B'`` message: no compat or incompat flags, no appended data."""
    return _message(b"B", bytes(16) + bytes(24))


def format_message(topic: Topic) -> bytes:
    """The ``'F'`` message declaring ``topic``."""
    return _message(b"F", topic.format_text.encode("ascii"))


def _keyed(msg_type: bytes, type_text: str, key: str, value: bytes) -> bytes:
    k = f"{type_text} {key}".encode("ascii")
    if len(k) > 255:
        raise ConfigError(f"ULog key {key!r} too long")
    return _message(msg_type, bytes((len(k),)) + k + value)


def info_message(key: str, value: str | int) -> bytes:
    """An ``'I'`` message: a string as ``char[n]``, an int as ``int32_t``."""
    if isinstance(value, str):
        data = value.encode("utf-8")
        return _keyed(b"I", f"char[{len(data)}]", key, data)
    return _keyed(b"I", "int32_t", key, struct.pack("<i", value))


def parameter_message(name: str, value: float | int, kind: str) -> bytes:
    """A ``'P'`` message: ``kind`` ``"INT32"`` as ``int32_t``, ``"REAL32"`` as ``float``.

    A REAL32 value beyond the float32 range is written as ±inf.
    """
    if kind == "INT32":
        return _keyed(b"P", "int32_t", name, struct.pack("<i", int(value)))
    try:
        data = struct.pack("<f", float(value))
    except OverflowError:
        data = struct.pack("<f", float("inf") if value > 0 else float("-inf"))
    return _keyed(b"P", "float", name, data)


def add_logged_message(msg_id: int, topic: Topic, multi_id: int = 0) -> bytes:
    """The ``'A'`` message subscribing ``msg_id`` to ``topic`` (instance ``multi_id``)."""
    return _message(b"A", struct.pack("<BH", multi_id, msg_id) + topic.name.encode("ascii"))


def ulog_bytes(*, timestamp_us: int, info: Mapping[str, str | int],
               params: Iterable[tuple[str, float | int, str]],
               topics: Mapping[int, Topic], data: Iterable[bytes | memoryview]) -> bytes:
    """A whole ULog file.

    Parameters
    ----------
    timestamp_us : int
        The file header's timestamp, µs (the first record's, by convention).
    info : mapping of str to str or int
        ``'I'`` messages (``sys_name``, ``ver_sw``, ...).
    params : iterable of (name, value, kind)
        ``'P'`` messages of the parameters in force (kind ``"INT32"`` or ``"REAL32"``).
    topics : mapping of msg_id to Topic
        The logged formats: one ``'F'`` and one ``'A'`` message each.
    data : iterable of bytes-like
        Already-framed ``'D'`` messages (any number per chunk), in timestamp order.
    """
    parts: list[bytes | memoryview] = [file_header(timestamp_us), flag_bits()]
    parts += [format_message(t) for t in topics.values()]
    parts += [info_message(k, v) for k, v in info.items()]
    parts += [parameter_message(n, v, kind) for n, v, kind in params]
    parts += [add_logged_message(msg_id, t) for msg_id, t in topics.items()]
    parts += data
    return b"".join(parts)


#: The loop record, one message per tick (:mod:`fcu.recorder`): the tick's simulated time
#: (µs), setpoint (roll, pitch, yaw rad; z m up), the vehicle's output y in the same
#: order, the control input u (the axis laws' outputs), its parts (:class:`fcu.laws.LawTerms`:
#: reference feed-forward ff, proportional p, integral i, derivative d, state feedback sf;
#: u = ff + p + i + d + sf), the mixer's saturation flag (0/1), the mode and
#: vehicle-state codes and the flags of the units with a fault in force of :mod:`fcu.recorder`.
FCU_LOOP = Topic("fcu_loop", (("uint64_t", "timestamp"), ("float[4]", "setpoint"), ("float[4]", "y"),
                              ("float[4]", "u"), ("float[4]", "ff"), ("float[4]", "p"), ("float[4]", "i"),
                              ("float[4]", "d"), ("float[4]", "sf"), ("uint8_t", "saturated"),
                              ("uint8_t", "mode"), ("uint8_t", "state"), ("uint8_t", "failures")))


def logged_string(level: int, timestamp_us: int, text: str) -> bytes:
    """An ``'L'`` message: a line of text at ``timestamp_us`` (µs) with syslog ``level``
    0 (emergency) .. 7 (debug), the values of MAVLink's ``MAV_SEVERITY``; stored as the
    ASCII digit, as PX4 writes it (pyulog's ``logged_messages``)."""
    data = text.encode("utf-8")[:0xFFFF - 9]
    return _message(b"L", bytes((ord("0") + min(max(int(level), 0), 7),))
                    + struct.pack("<Q", max(0, int(timestamp_us))) + data)


def data_section_offset(data: bytes) -> int | None:
    """Where the data section of a ULog file written by :func:`ulog_bytes` begins: the
    offset just after its last ``'A'`` message (every ``'D'`` message follows it).

    ``data`` may be the file's beginning only (a partial download); None if the
    definitions it holds are not complete yet (no ``'D'`` message or end after them).
    Together with the fixed size of a record this lets a reader take the definitions and
    any run of whole ``'D'`` messages as a valid, shorter log.
    """
    ofs = len(MAGIC) + 9
    last_a = None
    while ofs + MSG_HEADER_LEN <= len(data):
        size, msg_type = _HEADER.unpack_from(data, ofs)
        if msg_type == ord("D"):
            return last_a
        end = ofs + MSG_HEADER_LEN + size
        if end > len(data):
            return None
        if msg_type == ord("A"):
            last_a = end
        ofs = end
    return last_a if ofs == len(data) and last_a is not None and last_a == ofs else None
