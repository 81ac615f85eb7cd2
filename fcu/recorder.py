"""The vehicle's loop-rate record: a fixed ring of the last seconds, served as a ULog file.

:class:`LoopRecorder` keeps one row per tick of the last ``capacity`` ticks
(``SDLOG_RING_S`` seconds at the loop rate) in one preallocated buffer, so its memory
is fixed at construction however long the run (:attr:`LoopRecorder.nbytes`: 145 bytes
a tick, 17 MB for 120 s at 1 kHz). Each row is already a ULog ``'D'`` message of the
:data:`fcu.ulog.FCU_LOOP` topic (header, msg_id, then the record: 5 + 140 bytes), so
recording a tick is one ``struct.pack_into`` into its slot, and the ring's rows in
order are a ULog data section as they stand.

Row of tick k (simulated time ``t = k·dt``; :meth:`LoopRecorder.record`):

* ``timestamp``: t in µs (rounded), the clock of telemetry's ``time_boot_ms`` /
  ``time_usec``;
* ``setpoint``: the setpoint the tick's laws used (roll, pitch, yaw rad; z m up);
* ``y``: the vehicle's outputs at t, the same order and units — the true values the
  firmware's measurement was taken from (before the ``SIM_NOISE_*`` sensor noise,
  identical to it when the noise is off, as by default): what telemetry reports as the
  attitude and altitude at t;
* ``u``: the control input computed at t and held over the next period (the axis laws'
  outputs, :attr:`fcu.control.Actuation.u`);
* ``ff``, ``p``, ``i``, ``d``, ``sf``: the parts of each axis's ``u``
  (:class:`fcu.laws.LawTerms`: reference feed-forward, proportional, integral,
  derivative, state feedback; 0 for an axis the core does not fly);
* ``saturated``: 1 if the mixer saturated at this tick;
* ``mode``: PX4's ``vehicle_status.nav_state`` code of the flight mode
  (:data:`MODE_CODES`: 1 ALTCTL, 2 POSCTL, 3 AUTO.MISSION, 4 AUTO.LOITER, 5 AUTO.RTL,
  14 OFFBOARD, 15 STABILIZED, 17 AUTO.TAKEOFF, 18 AUTO.LAND; 255 for a mode without one);
* ``state``: the vehicle state (:data:`STATE_CODES`: 0 disarmed, 1 armed, 2 airborne,
  3 landing; 255 otherwise);
* ``failures``: the units with an injected fault in force at this tick, bit k for
  :data:`fcu.faults.RECORDED_UNITS` [k] (1 gyro, 2 accel, 4 mag, 8 baro, 16 GPS,
  32 motor, 64 MAVLink link).

Floats are stored as float32 (the ULog fields' type); a value beyond the float32 range
is stored as ±inf, a NaN as NaN.

As a log source (what the bridge's log protocol serves, through
``mavlink_bridge.interfaces.LogSource``): :meth:`LoopRecorder.list_logs` freezes the ring
as log 0 (a ULog file: the parameters in force, ``sys_name`` and ``ver_sw``, then the
ring's rows oldest first) and lists it; :meth:`LoopRecorder.log_bytes` returns that
:class:`FrozenLog` until the next list; :meth:`LoopRecorder.erase_logs` drops it and
empties the ring. Freezing copies nothing (a full ring's copy would stall the loop for
several ms): the frozen log reads its rows from the ring, and :meth:`LoopRecorder.record`
hands it each row it still needs just before overwriting that slot, so its content never
changes and it grows to at most the ring's size. At most one frozen log exists at a time.

A :class:`RowSink` (the flight logger, :class:`fcu.filelog.FlightLogger`) may take every
row as it is recorded (:attr:`LoopRecorder.sink`): the ring is the one place a row is
built.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

from fcu.control import Actuation
from fcu.laws import LawTerms, Measurement
from fcu.modes import FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.ulog import FCU_LOOP, ulog_bytes
from plant.axes import AXES
from plant.errors import ConfigError

_ROLL, _PITCH, _YAW, _Z = AXES

#: The ULog msg_id of the loop record.
FCU_LOOP_MSG_ID = 0
#: The id the frozen ring is listed under (log ids are numbered from 0, as PX4 numbers them).
RING_LOG_ID = 0
#: PX4's ``vehicle_status.nav_state`` of each flight mode.
MODE_CODES: Mapping[FlightMode, int] = {
    FlightMode.ALTCTL: 1, FlightMode.POSCTL: 2, FlightMode.AUTO_MISSION: 3, FlightMode.AUTO_LOITER: 4,
    FlightMode.AUTO_RTL: 5, FlightMode.OFFBOARD: 14, FlightMode.STABILIZED: 15, FlightMode.AUTO_TAKEOFF: 17,
    FlightMode.AUTO_LAND: 18,
}
#: The code of each vehicle state.
STATE_CODES: Mapping[VehicleState, int] = {
    VehicleState.DISARMED: 0, VehicleState.ARMED: 1, VehicleState.AIRBORNE: 2, VehicleState.LANDING: 3,
}
#: Code of a mode or state without one.
UNKNOWN_CODE = 255
#: Longest ring, s (``SDLOG_RING_S``'s maximum).
MAX_RING_S = 600.0

_FLOAT32_MAX = 3.4028234663852886e38
_RECORD = FCU_LOOP.record
_PREFIX = FCU_LOOP.data_prefix(FCU_LOOP_MSG_ID)
#: Bytes of one row: the 'D' message's prefix and the record.
ROW_BYTES = len(_PREFIX) + _RECORD.size
assert len(_PREFIX) == 5  # record() writes the record at this offset into its slot


class _Core(Protocol):
    @property
    def terms(self) -> tuple[LawTerms, ...]: ...


class _Faults(Protocol):
    units_mask: int


class RecordedFirmware(Protocol):
    """What the recorder reads of the firmware (:class:`fcu.firmware.Firmware`)."""

    setpoint: list[float]

    @property
    def core(self) -> _Core: ...

    @property
    def mode(self) -> FlightMode: ...
    @property
    def state(self) -> VehicleState: ...
    @property
    def params(self) -> ParamValues: ...
    @property
    def faults(self) -> _Faults: ...


@dataclass(frozen=True)
class LogEntry:
    """One log the vehicle offers.

    Attributes
    ----------
    id : int
        Log id (from 0).
    size : int
        Bytes.
    time_utc : int
        When it was made, s since 1970 (UTC); 0 if unknown.
    """

    id: int
    size: int
    time_utc: int


class RowSink(Protocol):
    """Takes each row as it is recorded (:class:`fcu.filelog.FlightLogger`)."""

    def row(self, t_us: int, row: memoryview) -> None:
        """Row of tick ``t_us`` (µs): a whole ULog ``'D'`` message, valid only during the call."""
        ...


def ring_ticks(ring_s: float, rate_hz: float) -> int:
    """Rows of a ring of ``ring_s`` seconds at ``rate_hz`` (0 turns recording off).

    Raises
    ------
    ConfigError
        ``ring_s`` outside 0..:data:`MAX_RING_S` or ``rate_hz`` not positive.
    """
    if not (math.isfinite(ring_s) and 0.0 <= ring_s <= MAX_RING_S):
        raise ConfigError(f"ring length must be 0..{MAX_RING_S:g} s, got {ring_s!r}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"loop rate must be positive, got {rate_hz!r}")
    return round(ring_s * rate_hz)


def _f32(v: float) -> float:
    """``v`` as float32 can hold it: beyond its range ±inf (NaN stays NaN)."""
    return v if not abs(v) > _FLOAT32_MAX else math.copysign(math.inf, v)


class LoopRecorder:
    """The ring of the last ``capacity`` ticks (see the module docstring).

    Parameters
    ----------
    firmware : RecordedFirmware
        The firmware whose setpoint, mode and state each row reads, and whose
        parameters a frozen log carries.
    capacity : int
        Rows kept (ticks); at least 1 (:func:`ring_ticks`).
    version : str, optional
        The software version written as the log's ``ver_sw`` (default: the installed
        ``fcu-emulator`` package's, read at the first freeze).
    utc_clock : callable
        Wall clock, s since 1970 (the listed log's ``time_utc``).
    """

    def __init__(self, firmware: RecordedFirmware, capacity: int, *, version: str | None = None,
                 utc_clock: Callable[[], float] = time.time) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise ConfigError(f"recorder capacity must be a positive number of ticks, got {capacity!r}")
        self._fw = firmware
        self.capacity = capacity
        self._buf = bytearray(_PREFIX + bytes(_RECORD.size)) * capacity
        self._end = capacity * ROW_BYTES
        self._next = 0  # byte offset of the next row's slot
        self._wrapped = False
        #: Rows recorded since the start (or the last erase), including overwritten ones.
        self.recorded = 0
        self._version = version
        self._utc = utc_clock
        self._mode: object = None
        self._state: object = None
        self._mode_code = self._state_code = UNKNOWN_CODE
        self._frozen: tuple[LogEntry, FrozenLog] | None = None
        #: Byte offset of the ring slot whose row the frozen log must keep before it is
        #: overwritten (-1: none).
        self._keep_at = -1
        #: Takes every row as it is recorded (None: none).
        self.sink: RowSink | None = None

    @property
    def nbytes(self) -> int:
        """Bytes of the ring (fixed at construction)."""
        return len(self._buf)

    @property
    def rows(self) -> int:
        """Rows held now (≤ :attr:`capacity`)."""
        return self.capacity if self._wrapped else self._next // ROW_BYTES

    def record(self, t_s: float, truth: Mapping[str, Measurement], act: Actuation) -> None:
        """Record tick ``t_s`` (s): the firmware's setpoint, mode and state after its tick,
        ``truth[axis].y`` for every axis (read before the vehicle moves) and ``act``.

        Never raises: a missing axis is recorded as NaN.
        """
        fw = self._fw
        mode, state = fw.mode, fw.state
        if mode is not self._mode or state is not self._state:
            self._codes(mode, state)
        sp = fw.setpoint
        u = act.u
        tr, tp, ty, tz = fw.core.terms
        i = self._next
        if i == self._keep_at:  # the frozen log still needs the row this slot holds
            self._keep_row(i)
        t_us = int(t_s * 1e6 + 0.5)
        try:
            _RECORD.pack_into(self._buf, i + 5, t_us, sp[0], sp[1], sp[2], sp[3],
                              truth[_ROLL].y, truth[_PITCH].y, truth[_YAW].y, truth[_Z].y,
                              u[0], u[1], u[2], u[3], tr.ff, tp.ff, ty.ff, tz.ff, tr.p, tp.p, ty.p, tz.p,
                              tr.i, tp.i, ty.i, tz.i, tr.d, tp.d, ty.d, tz.d, tr.sf, tp.sf, ty.sf, tz.sf,
                              act.saturated, self._mode_code, self._state_code, fw.faults.units_mask)
        except (OverflowError, KeyError, IndexError, TypeError, ValueError, struct.error):
            t_us = self._record_checked(i, t_s, truth, act)
        if self.sink is not None:
            self.sink.row(t_us, memoryview(self._buf)[i:i + ROW_BYTES])
        i += ROW_BYTES
        if i == self._end:
            i = 0
            self._wrapped = True
        self._next = i
        self.recorded += 1

    def _codes(self, mode: object, state: object) -> None:
        self._mode, self._state = mode, state
        self._mode_code = MODE_CODES.get(mode, UNKNOWN_CODE)  # type: ignore[call-overload]
        self._state_code = STATE_CODES.get(state, UNKNOWN_CODE)  # type: ignore[call-overload]

    def _record_checked(self, i: int, t_s: float, truth: Mapping[str, Measurement], act: Actuation) -> int:
        """The slow path of :meth:`record`: every value checked (out of float32 range, missing
        axis); returns the row's timestamp, µs."""
        def num(get: Callable[[], object]) -> float:
            try:
                return _f32(float(get()))  # type: ignore[arg-type]
            except (KeyError, IndexError, TypeError, ValueError, OverflowError):
                return math.nan
        sp = self._fw.setpoint
        values = [num(lambda k=k: sp[k]) for k in range(4)]  # type: ignore[misc]
        values += [num(lambda a=a: truth[a].y) for a in AXES]  # type: ignore[misc]
        values += [num(lambda k=k: act.u[k]) for k in range(4)]  # type: ignore[misc]
        for part in ("ff", "p", "i", "d", "sf"):
            values += [num(lambda t=t, part=part: getattr(t, part))  # type: ignore[misc]
                       for t in self._fw.core.terms]
        t_us = min(int(t_s * 1e6 + 0.5) if math.isfinite(t_s) and t_s >= 0 else 0, 2**64 - 1)
        _RECORD.pack_into(self._buf, i + 5, t_us, *values, 1 if act.saturated else 0,
                          self._mode_code, self._state_code, self._fw.faults.units_mask)
        return t_us

    # -- the log source --------------------------------------------------------------
    def _ring_parts(self) -> tuple[memoryview, ...]:
        """The rows held, oldest first: views of the ring (valid until the next row)."""
        view, n = memoryview(self._buf), self._next
        return (view[n:], view[:n]) if self._wrapped else (view[:n],)

    def ring_bytes(self) -> bytes:
        """The rows held, oldest first, as ULog ``'D'`` messages."""
        return b"".join(self._ring_parts())

    def freeze(self) -> bytes:
        """A ULog file of the ring now (see the module docstring); its header's timestamp
        is the first row's (0 for an empty ring). One copy of the ring."""
        parts = self._ring_parts()
        return self._definitions(parts[0]) + b"".join(parts)

    def _definitions(self, first: memoryview) -> bytes:
        """The ULog file's definitions (everything before the rows); ``first`` starts with
        the oldest row (or is empty)."""
        return self.definitions(_RECORD.unpack_from(first, 5)[0] if len(first) else 0)

    def definitions(self, t0_us: int) -> bytes:
        """The definitions of a ULog file of rows from ``t0_us`` (µs) on: header, the loop
        topic, ``sys_name`` and ``ver_sw``, the parameters in force now."""
        params = self._fw.params
        return ulog_bytes(
            timestamp_us=t0_us, info={"sys_name": "fcu-emulator", "ver_sw": self._software_version()},
            params=((s.name, params.get(s.name), s.kind) for s in params.table),
            topics={FCU_LOOP_MSG_ID: FCU_LOOP}, data=())

    def _software_version(self) -> str:
        if self._version is None:
            # Read on first use: importlib.metadata costs ~20 ms, which start-up need not pay.
            from importlib import metadata

            try:
                self._version = metadata.version("fcu-emulator")
            except metadata.PackageNotFoundError:
                self._version = ""
        return self._version

    def list_logs(self) -> tuple[LogEntry, ...]:
        """Freeze the ring as log :data:`RING_LOG_ID` (replacing the last frozen log) and list it.

        Nothing is copied now (a copy of a full ring would stall the loop for several
        ms): the frozen log reads the rows from the ring, and :meth:`record` keeps each
        row it still needs just before the ring overwrites it (145 bytes a tick until
        every row is kept, at most the ring's size).
        """
        first = self._next // ROW_BYTES if self._wrapped else 0
        head = self._definitions(self._ring_parts()[0])
        log = FrozenLog(head, self._buf, first, self.rows)
        self._frozen = (LogEntry(RING_LOG_ID, len(log), max(0, int(self._utc()))), log)
        self._keep_at = log.keep_at()
        return (self._frozen[0],)

    def _keep_row(self, i: int) -> None:
        assert self._frozen is not None
        log = self._frozen[1]
        log.keep(i)
        self._keep_at = log.keep_at()

    def log_bytes(self, log_id: int) -> FrozenLog | None:
        """The frozen log ``log_id`` (frozen now if no list came first); None if there is none."""
        if log_id != RING_LOG_ID:
            return None
        if self._frozen is None:
            self.list_logs()
        assert self._frozen is not None
        return self._frozen[1]

    def erase_logs(self) -> None:
        """Drop the frozen log and empty the ring."""
        self._frozen = None
        self._keep_at = -1
        self._next = 0
        self._wrapped = False
        self.recorded = 0


class FrozenLog:
    """Log :data:`RING_LOG_ID` as it was listed: the ULog definitions, then the rows the ring held then.

    Rows the ring still holds are read from it; the recorder hands over each row before
    overwriting its slot (:meth:`keep`, oldest first), so the content never changes.
    Read it by slices (``log[a:b]`` is bytes) and ``len``; ``bytes(log)`` is the file.

    Parameters
    ----------
    head : bytes
        The definitions.
    ring : bytearray
        The recorder's ring (:data:`ROW_BYTES` a slot).
    first : int
        The slot of the oldest row.
    rows : int
        Rows frozen.
    """

    def __init__(self, head: bytes, ring: bytearray, first: int, rows: int) -> None:
        self._head = head
        self._ring = ring
        self._slots = len(ring) // ROW_BYTES
        self._first = first
        self.rows = rows
        self._kept = bytearray()  # rows 0..k-1, handed over by the recorder
        self._size = len(head) + rows * ROW_BYTES

    def __len__(self) -> int:
        return self._size

    def keep_at(self) -> int:
        """Byte offset of the ring slot whose row is to be kept next (-1: every row is kept)."""
        k = len(self._kept) // ROW_BYTES
        return -1 if k >= self.rows else ((self._first + k) % self._slots) * ROW_BYTES

    def keep(self, offset: int) -> None:
        """Keep the row in the ring slot at byte ``offset`` (the one :meth:`keep_at` names)."""
        self._kept += self._ring[offset:offset + ROW_BYTES]

    def __getitem__(self, index: slice) -> bytes:
        start, stop, step = index.indices(self._size)
        if step != 1:
            raise ValueError("a frozen log is read by contiguous slices")
        head = len(self._head)
        out = [self._head[start:stop]] if start < head else []
        pos = max(start, head)
        kept_end = head + len(self._kept)
        if pos < min(stop, kept_end):
            out.append(bytes(self._kept[pos - head:min(stop, kept_end) - head]))
            pos = min(stop, kept_end)
        while pos < stop:  # rows still in the ring, up to two runs of slots (it wraps)
            row, within = divmod(pos - head, ROW_BYTES)
            slot = (self._first + row) % self._slots
            a = slot * ROW_BYTES + within
            b = min(len(self._ring), a + (stop - pos))
            out.append(bytes(self._ring[a:b]))
            pos += b - a
        return b"".join(out)

    def __bytes__(self) -> bytes:
        return self[0:self._size]
