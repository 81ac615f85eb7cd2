"""The MAVLink parameter protocol over the firmware's parameter values.

The table and the values in force are read from their owner, the firmware
(:class:`mavlink_bridge.interfaces.ParamOwnerLike`): its values are immutable and
replaced by every accepted change, so each PARAM_VALUE reads the values in force at
the time it is sent.

* PARAM_REQUEST_LIST: every parameter as PARAM_VALUE with ``param_count`` = N and
  ``param_index`` 0..N-1 in the table's stable order. The list is not sent at once:
  :meth:`ParamServer.pump` sends at most a budget per tick (round-robin between
  requesters), so a long table never stalls the loop. A repeated request restarts
  that requester's list.
* PARAM_REQUEST_READ: by ``param_index``, or by ``param_id`` when the index is −1.
  Unknown names or indices get no answer (as PX4), only a count.
* PARAM_SET: applied through the firmware (which rebuilds its control core when a law
  depends on the value); the answer is always a PARAM_VALUE with the value now in
  force, in the parameter's own type, and on refusal a STATUSTEXT with the reason. An
  unknown name gets only the STATUSTEXT (there is no value to echo).

Values travel as :func:`encode_value` says: REAL32 as float32, INT32 bytewise in the
float (PX4's PARAM_ENCODE_BYTEWISE); this module is the one place that encodes them,
for the bridge and for the ground link (:mod:`tools.ground`). A REAL32 PARAM_SET is
decoded to the float32-rounded value, so the firmware holds exactly what was sent and
the PARAM_VALUE echo equals it. A PARAM_SET whose ``param_type`` differs from the
parameter's own is decoded by the sender's type (a REAL32 ``5.0`` for an INT32
parameter means 5), then validated by the firmware.
"""

from __future__ import annotations

import math
import struct
from collections import OrderedDict
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

from fcu.paramspec import ParamSpec
from mavlink_bridge.codec import mav
from mavlink_bridge.interfaces import ParamOwnerLike
from plant.errors import ConfigError

#: PARAM_VALUEs a list request may send per :meth:`ParamServer.pump` call (per tick).
PARAM_BATCH = 10
#: MAVLink ``MAV_PARAM_TYPE_INT32`` and ``MAV_PARAM_TYPE_REAL32``: the two types of the table.
MAV_PARAM_TYPE_INT32 = int(mav.MAV_PARAM_TYPE_INT32)
MAV_PARAM_TYPE_REAL32 = int(mav.MAV_PARAM_TYPE_REAL32)

#: Where a list goes (the bridge's reply address); opaque here.
D = TypeVar("D", bound=Hashable)

_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_F32 = struct.Struct("<f")
_I32 = struct.Struct("<i")


# -- the wire encoding ----------------------------------------------------------------
def mav_type(spec: ParamSpec) -> int:
    """The MAVLink ``param_type``: ``MAV_PARAM_TYPE_INT32`` (6) or ``MAV_PARAM_TYPE_REAL32`` (9)."""
    return MAV_PARAM_TYPE_INT32 if spec.kind == "INT32" else MAV_PARAM_TYPE_REAL32


def _float32(x: float) -> float:
    """``x`` rounded to the nearest float32 (±inf beyond its range)."""
    try:
        return float(_F32.unpack(_F32.pack(x))[0])
    except OverflowError:
        return math.copysign(math.inf, x)


def encode_value(spec: ParamSpec, value: float | int) -> float:
    """The ``param_value`` float that carries ``value`` on MAVLink.

    REAL32: the value rounded to float32. INT32: the integer's four bytes read as a
    float32 (``struct.unpack('<f', struct.pack('<i', v))``), as PX4 sends them; the
    result is often a denormal or a NaN, which is intended.

    Raises
    ------
    ConfigError
        If an INT32 value is not an integer in the int32 range.

    Examples
    --------
    >>> spec = ParamSpec("X", "INT32", 0, -10, 10, "", "", "")
    >>> decode_value(spec, encode_value(spec, -3))
    -3
    """
    if spec.kind == "REAL32":
        return _float32(float(value))
    if isinstance(value, bool) or not float(value).is_integer() or not _INT32_MIN <= value <= _INT32_MAX:
        raise ConfigError(f"{spec.name}: {value!r} is not an int32")
    return int32_to_wire(int(value))


def decode_value(spec: ParamSpec, wire: float) -> float | int:
    """The value carried by a received ``param_value`` (the inverse of :func:`encode_value`).

    REAL32 gives the float32-rounded float, INT32 the integer in the float's bytes.
    A REAL32 equal to the float32 of a range bound is that bound: a documented minimum
    such as 1e-9 travels as 9.9999997e-10 and must still be settable (the echo is then
    the same float32 the client sent). Integers whose bytes form a signalling NaN
    (0x7F800001–0x7FBFFFFF and their negatives) do not survive a Python float; no
    parameter's range contains them.
    """
    if spec.kind == "REAL32":
        value = _float32(float(wire))
        for bound in (spec.min, spec.max):
            if value == _float32(float(bound)):
                return float(bound)
        return value
    return wire_to_int32(wire)


def int32_to_wire(v: int) -> float:
    """An int32 parameter's four bytes read as the float32 ``param_value`` (PX4's
    PARAM_ENCODE_BYTEWISE); ``v`` must be in the int32 range."""
    return float(_F32.unpack(_I32.pack(v))[0])


def wire_to_int32(wire: float) -> int:
    """The int32 carried bytewise in a ``param_value`` (inverse of :func:`int32_to_wire`)."""
    return int(_I32.unpack(_F32.pack(float(wire)))[0])


def decode_wire(spec: ParamSpec, wire: float, wire_type: int) -> float | int | None:
    """The value a PARAM_SET carries for ``spec``, decoded by the sender's ``param_type``.

    Returns None for a ``param_type`` other than INT32 or REAL32 (not used by this
    firmware's table).
    """
    if wire_type == mav_type(spec):
        return decode_value(spec, wire)
    if wire_type == MAV_PARAM_TYPE_REAL32:
        return float(wire)
    if wire_type == MAV_PARAM_TYPE_INT32:
        try:
            return wire_to_int32(wire)
        except (OverflowError, struct.error):
            return None
    return None


@dataclass(frozen=True)
class SetOutcome:
    """What a PARAM_SET produced.

    Attributes
    ----------
    echo : MAVLink message or None
        The PARAM_VALUE to send back (None for an unknown name).
    reason : str
        Refusal reason for STATUSTEXT, ``""`` if accepted.
    refusal : str
        Stats key, ``""`` if accepted.
    """

    echo: mav.MAVLink_param_value_message | None
    reason: str = ""
    refusal: str = ""


class ParamServer(Generic[D]):
    """The parameter protocol for the parameters of one owner (see the module docstring).

    Parameters
    ----------
    owner : ParamOwnerLike
        Holds the values in force and sets them (:class:`fcu.firmware.Firmware`); its
        table is read once and must stay the same.
    batch : int
        PARAM_VALUEs per :meth:`pump` call.
    """

    def __init__(self, owner: ParamOwnerLike, batch: int = PARAM_BATCH) -> None:
        self._owner = owner
        table = owner.params.table
        self._names = tuple(table.names())
        self._specs = tuple(table.spec(n) for n in self._names)
        self._index = {n: i for i, n in enumerate(self._names)}
        self._batch = max(1, int(batch))
        self._lists: OrderedDict[D, int] = OrderedDict()

    @property
    def count(self) -> int:
        """Number of parameters (``param_count``)."""
        return len(self._names)

    def value_message(self, index: int) -> mav.MAVLink_param_value_message:
        """PARAM_VALUE for ``param_index`` ``index`` with its value now in force."""
        name, spec = self._names[index], self._specs[index]
        wire = encode_value(spec, self._owner.params.get(name))
        return mav.MAVLink_param_value_message(name.encode("ascii"), wire, mav_type(spec), self.count, index)

    # -- list --------------------------------------------------------------------------
    def request_list(self, dest: D) -> None:
        """Start (or restart) sending the whole list to ``dest``."""
        self._lists[dest] = 0
        self._lists.move_to_end(dest)

    @property
    def busy(self) -> bool:
        """A list is still being sent."""
        return bool(self._lists)

    def pump(self, budget: int | None = None) -> list[tuple[D, mav.MAVLink_param_value_message]]:
        """The next PARAM_VALUEs of the pending lists, at most ``budget`` (default: the batch)."""
        left = self._batch if budget is None else budget
        out: list[tuple[D, mav.MAVLink_param_value_message]] = []
        while left > 0 and self._lists:
            dest, index = next(iter(self._lists.items()))
            out.append((dest, self.value_message(index)))
            left -= 1
            if index + 1 >= self.count:
                del self._lists[dest]
            else:
                self._lists[dest] = index + 1
                self._lists.move_to_end(dest)
        return out

    # -- read / set --------------------------------------------------------------------
    def read(self, index: int, name: str) -> mav.MAVLink_param_value_message | None:
        """PARAM_REQUEST_READ: by ``index``, or by ``name`` if ``index`` is −1; None if unknown."""
        if index == -1:
            i = self._index.get(name)
            return None if i is None else self.value_message(i)
        if 0 <= index < self.count:
            return self.value_message(index)
        return None

    def set(self, name: str, wire: float, wire_type: int) -> SetOutcome:
        """PARAM_SET: apply and echo (see the module docstring)."""
        index = self._index.get(name)
        if index is None:
            return SetOutcome(None, f"PARAM_SET: unknown parameter {name!r}", "unknown_param")
        spec = self._specs[index]
        value = decode_wire(spec, wire, wire_type)
        if value is None:
            return SetOutcome(self.value_message(index),
                              f"{name}: param_type {wire_type} not supported (INT32 6 or REAL32 9)",
                              "bad_param_type")
        if isinstance(value, float) and not math.isfinite(value):
            return SetOutcome(self.value_message(index), f"{name}: must be finite, got {value}", "nan_param")
        result = self._owner.set_param(name, value)
        echo = self.value_message(index)
        if not result.accepted:
            return SetOutcome(echo, result.reason or f"{name}: refused", "param_refused")
        return SetOutcome(echo)
