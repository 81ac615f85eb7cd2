"""The MAVLink parameter protocol over the firmware's parameter store.

* PARAM_REQUEST_LIST: every parameter as PARAM_VALUE with ``param_count`` = N and
  ``param_index`` 0..N-1 in the store's stable order. The list is not sent at once:
  :meth:`ParamServer.pump` sends at most a budget per tick (round-robin between
  requesters), so a long table never stalls the loop. A repeated request restarts
  that requester's list.
* PARAM_REQUEST_READ: by ``param_index``, or by ``param_id`` when the index is −1.
  Unknown names or indices get no answer (as PX4), only a count.
* PARAM_SET: applied through the firmware (which rebuilds the laws); the answer is
  always a PARAM_VALUE with the value now in force, in the parameter's own type, and
  on refusal a STATUSTEXT with the reason. An unknown name gets only the STATUSTEXT
  (there is no value to echo).

Values travel as :func:`fcu.params.encode_value` says: REAL32 as float32, INT32
bytewise in the float (PX4's PARAM_ENCODE_BYTEWISE). A PARAM_SET whose
``param_type`` differs from the parameter's own is decoded by the sender's type (a
REAL32 ``5.0`` for an INT32 parameter means 5), then validated by the store.
"""

from __future__ import annotations

import math
import struct
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

from pymavlink.dialects.v20 import common as mav

from fcu.params import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    ParamSpec,
    decode_value,
    encode_value,
    mav_type,
    wire_to_int32,
)
from mavlink_bridge.interfaces import ParamResultLike, ParamStoreLike

#: PARAM_VALUEs a list request may send per :meth:`ParamServer.pump` call (per tick).
PARAM_BATCH = 10

#: Where a list goes (the bridge's reply address); opaque here.
D = TypeVar("D", bound=Hashable)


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
    """The parameter protocol for one store (see the module docstring).

    Parameters
    ----------
    store : ParamStoreLike
        The table and the values in force (its table must not change afterwards).
    set_param : callable
        ``(name, value) -> result`` applying a value (:meth:`fcu.firmware.Firmware.set_param`).
    batch : int
        PARAM_VALUEs per :meth:`pump` call.
    """

    def __init__(self, store: ParamStoreLike, set_param: Callable[[str, float], ParamResultLike],
                 batch: int = PARAM_BATCH) -> None:
        self._store = store
        self._set = set_param
        self._names = tuple(store.names())
        self._index = {n: i for i, n in enumerate(self._names)}
        self._batch = max(1, int(batch))
        self._lists: OrderedDict[D, int] = OrderedDict()

    @property
    def count(self) -> int:
        """Number of parameters (``param_count``)."""
        return len(self._names)

    def value_message(self, index: int) -> mav.MAVLink_param_value_message:
        """PARAM_VALUE for ``param_index`` ``index`` with its value now in force."""
        name = self._names[index]
        spec = self._store.spec(name)
        wire = encode_value(spec, self._store.get(name))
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
        spec = self._store.spec(name)
        value = decode_wire(spec, wire, wire_type)
        if value is None:
            return SetOutcome(self.value_message(index),
                              f"{name}: param_type {wire_type} not supported (INT32 6 or REAL32 9)",
                              "bad_param_type")
        if isinstance(value, float) and not math.isfinite(value):
            return SetOutcome(self.value_message(index), f"{name}: must be finite, got {value}", "nan_param")
        result = self._set(name, value)
        echo = self.value_message(index)
        if not result.accepted:
            return SetOutcome(echo, result.reason or f"{name}: refused", "param_refused")
        return SetOutcome(echo)
