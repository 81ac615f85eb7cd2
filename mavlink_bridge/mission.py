"""The MAVLink mission protocol, as PX4 speaks it: upload, download, clear, set current.

:class:`MissionServer` keeps the protocol's state and answers each mission message with
the messages to send (:class:`Answer`); the bridge sends them and turns the refusals
into STATUSTEXT. The mission itself is the firmware's: an upload is converted item by
item into :class:`fcu.mission.MissionItem` (the paper frame about home) and handed over
whole with ``set_mission``; only an accepted mission is kept here, as the
MISSION_ITEM_INT fields it arrived with (:class:`WireItem`), for downloads.

Plans (``mission_type``): MISSION (0) is flown. FENCE (1) and RALLY (2) are not kept:
an upload of one or more items is refused at once with MISSION_ACK
``MAV_MISSION_UNSUPPORTED`` of that type (a client need not wait out its timeouts), an
upload of 0 items and MISSION_CLEAR_ALL are ACCEPTED (the plan is empty), and a
download answers MISSION_COUNT 0.

Upload (MISSION_COUNT, then MISSION_REQUEST_INT per seq, answered by MISSION_ITEM_INT
or the legacy MISSION_ITEM): every item is checked as it arrives
(:func:`convert_item`: :data:`ITEMS`, :data:`FRAMES`); the first bad one ends the
upload with MISSION_ACK of the reason (``UNSUPPORTED_FRAME``, ``UNSUPPORTED``,
``INVALID_PARAMn``...) and a STATUSTEXT naming the item. After the last item the
firmware gets the whole list; MISSION_ACK ``ACCEPTED`` only if it took it, else
``DENIED``, ``UNSUPPORTED`` or ``ERROR`` (the firmware says why in its own STATUSTEXT)
and the previous mission stays. An accepted mission starts at the item uploaded with
``current`` = 1 (PX4; MAVSDK and QGroundControl flag item 0).
A lost item is asked for again every :data:`RETRY_S` of **wall** time, at most
:data:`RETRIES` times, then the upload ends with MISSION_ACK ``ERROR``. Wall time,
because the client's timeouts are wall time: with ``fcu --speedup max`` simulated time
runs many times faster, and a simulated-time retry would flood the client (and give
up before it could answer). A new MISSION_COUNT from the same client restarts the
upload. The legacy MISSION_ITEM is accepted too (PX4 switches to MISSION_REQUEST from
then on, and so does this server; a client that answers MISSION_REQUEST_INT with
MISSION_ACK ``UNSUPPORTED`` gets MISSION_REQUEST as well).

Download: MISSION_REQUEST_LIST → MISSION_COUNT; MISSION_REQUEST_INT → MISSION_ITEM_INT
with every field as uploaded but ``current``, which marks the item being flown (PX4);
MISSION_REQUEST → MISSION_ITEM (latitude and longitude in degrees, as float32). The
client's MISSION_ACK ends the download, and so does :data:`TIMEOUT_S` of silence.

One transfer at a time: while one client uploads or downloads (and has been heard
within :data:`TIMEOUT_S`), another client's MISSION_COUNT, MISSION_REQUEST_LIST,
MISSION_REQUEST(_INT), MISSION_ITEM(_INT) and MISSION_CLEAR_ALL get MISSION_ACK
``MAV_MISSION_DENIED``.

MISSION_SET_CURRENT (and MAV_CMD_DO_SET_MISSION_CURRENT): the firmware's
``set_mission_current``; accepted, MISSION_CURRENT with the new seq at once.
MISSION_CURRENT is also streamed (:func:`mission_current_values`) and
MISSION_ITEM_REACHED sent when the firmware reaches an item (the bridge, from the
snapshot).

Everything here is pure Python (no numpy): only the vocabulary of :mod:`fcu.mission`
and :mod:`fcu.modes`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from types import MappingProxyType
from typing import Any, Generic, Protocol, TypeVar

from fcu.mission import MissionItem, NavCommand
from fcu.modes import CommandResult
from mavlink_bridge.codec import mav
from mavlink_bridge.frames import local_from_global, paper_from_ned, wrap_pi

logger = logging.getLogger(__name__)

#: Wall time after which an item not received is asked for again, s (PX4's retry timeout).
RETRY_S = 0.25
#: Requests of one item sent again before the upload is given up (5 s at :data:`RETRY_S`).
RETRIES = 20
#: A transfer whose client has not been heard for this long (wall time, s) is over (PX4's 5 s).
TIMEOUT_S = 5.0
#: Most items a mission may have (MISSION_COUNT beyond it: MAV_MISSION_NO_SPACE).
MAX_ITEMS = 1000
#: Farthest an item may be from home, m: the flat-earth frame (:mod:`mavlink_bridge.frames`)
#: is meant for a few kilometres, and a waypoint farther away is a mistake (a wrong home).
MAX_RANGE_M = 10_000.0
#: MISSION_CURRENT.total when there is no mission (the MAVLink spec's "no mission").
NO_MISSION_TOTAL = 0xFFFF
#: MISSION_CURRENT.mission_mode: in a mode that flies the mission, or not (suspended).
MISSION_MODE_IN_MISSION, MISSION_MODE_SUSPENDED = 1, 2

_ACCEPTED = int(mav.MAV_MISSION_ACCEPTED)
_ERROR = int(mav.MAV_MISSION_ERROR)
_UNSUPPORTED_FRAME = int(mav.MAV_MISSION_UNSUPPORTED_FRAME)
_UNSUPPORTED = int(mav.MAV_MISSION_UNSUPPORTED)
_NO_SPACE = int(mav.MAV_MISSION_NO_SPACE)
_INVALID = int(mav.MAV_MISSION_INVALID)
_INVALID_PARAM = (0, int(mav.MAV_MISSION_INVALID_PARAM1), int(mav.MAV_MISSION_INVALID_PARAM2),
                  int(mav.MAV_MISSION_INVALID_PARAM3), int(mav.MAV_MISSION_INVALID_PARAM4),
                  int(mav.MAV_MISSION_INVALID_PARAM5_X), int(mav.MAV_MISSION_INVALID_PARAM6_Y),
                  int(mav.MAV_MISSION_INVALID_PARAM7))
_INVALID_SEQUENCE = int(mav.MAV_MISSION_INVALID_SEQUENCE)
_DENIED = int(mav.MAV_MISSION_DENIED)
_CANCELLED = int(mav.MAV_MISSION_OPERATION_CANCELLED)
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
#: The MISSION_ACK for a mission the firmware refused (MAVSDK reports ERROR as a protocol error).
_FIRMWARE_REFUSAL: Mapping[CommandResult, int] = MappingProxyType({
    CommandResult.DENIED: _DENIED, CommandResult.TEMPORARILY_REJECTED: _DENIED,
    CommandResult.UNSUPPORTED: _UNSUPPORTED})


class PlanType(IntEnum):
    """MAV_MISSION_TYPE: which plan a mission message is about."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


#: What each plan type's upload, download and clear do (for the docs).
PLANS: Mapping[PlanType, str] = MappingProxyType({
    PlanType.MISSION: "kept and flown: items checked and converted, the whole mission to the firmware; "
                      "download as uploaded; clear: the firmware's mission cleared",
    PlanType.FENCE: "not kept: an upload of items MISSION_ACK UNSUPPORTED at once, of 0 items ACCEPTED; "
                    "download MISSION_COUNT 0; clear ACCEPTED",
    PlanType.RALLY: "as FENCE",
    PlanType.ALL: "MISSION_CLEAR_ALL only (the mission cleared); upload and download: MISSION_ACK INVALID",
})


def result_name(result: int) -> str:
    """MAV_MISSION_RESULT's name without the prefix (``UNSUPPORTED_FRAME``)."""
    entry = mav.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name.removeprefix("MAV_MISSION_") if entry is not None else str(result)


def frame_name(frame: int) -> str:
    """MAV_FRAME's name without the prefix (``GLOBAL_RELATIVE_ALT_INT``), or the number."""
    entry = mav.enums["MAV_FRAME"].get(frame)
    return entry.name.removeprefix("MAV_FRAME_") if entry is not None else str(frame)


def command_name(command: int) -> str:
    """MAV_CMD's name without the prefix (``NAV_WAYPOINT``), or the number."""
    entry = mav.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(command)


# -- the items as they travel ---------------------------------------------------------
@dataclass(frozen=True, slots=True)
class WireItem:
    """One uploaded item: MISSION_ITEM_INT's fields (``target_*`` and ``mission_type`` aside).

    A legacy MISSION_ITEM is held in the same form (:meth:`from_message`): latitude and
    longitude of a global frame as degrees × 1e7, other ``x``/``y`` rounded to integers.
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @classmethod
    def from_message(cls, msg: Any) -> WireItem:
        """From a received MISSION_ITEM_INT, or a MISSION_ITEM (float ``x``/``y``)."""
        if msg.get_msgId() == mav.MAVLINK_MSG_ID_MISSION_ITEM_INT:
            x, y = int(msg.x), int(msg.y)
        else:
            scale = 1e7 if int(msg.frame) in _GLOBAL_FRAMES else 1.0
            x, y = _to_int32(float(msg.x) * scale), _to_int32(float(msg.y) * scale)
        return cls(int(msg.seq), int(msg.frame), int(msg.command), int(msg.current),
                   int(msg.autocontinue), float(msg.param1), float(msg.param2), float(msg.param3),
                   float(msg.param4), x, y, float(msg.z))

    def message(self, target: tuple[int, int], current: bool, legacy: bool) -> mav.MAVLink_message:
        """MISSION_ITEM_INT (or, ``legacy``, MISSION_ITEM) of this item for ``target`` (sysid, compid)."""
        if legacy:
            scale = 1e-7 if self.frame in _GLOBAL_FRAMES else 1.0
            return mav.MAVLink_mission_item_message(
                target[0], target[1], self.seq, self.frame, self.command, int(current), self.autocontinue,
                self.param1, self.param2, self.param3, self.param4, self.x * scale, self.y * scale, self.z,
                PlanType.MISSION)
        return mav.MAVLink_mission_item_int_message(
            target[0], target[1], self.seq, self.frame, self.command, int(current), self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z, PlanType.MISSION)


def _to_int32(value: float) -> int:
    """``value`` rounded into int32 (NaN: 0, beyond the range: the bound)."""
    if math.isnan(value):
        return 0
    return max(_INT32_MIN, min(_INT32_MAX, round(value))) if math.isfinite(value) else (
        _INT32_MAX if value > 0 else _INT32_MIN)


# -- what is accepted -----------------------------------------------------------------
class AltitudeReference(IntEnum):
    """What a frame's ``z`` is measured from."""

    NONE = 0  # no position (MISSION frame)
    HOME = 1  # relative to home
    AMSL = 2  # above mean sea level: the home altitude is subtracted


@dataclass(frozen=True)
class FrameSpec:
    """One accepted MAV_FRAME.

    Attributes
    ----------
    frame : int
        MAV_FRAME value.
    altitude : AltitudeReference
        What ``z`` is measured from (NONE: the frame carries no position).
    does : str
        How the item's position is read (for the docs).
    """

    frame: int
    altitude: AltitudeReference
    does: str

    @property
    def name(self) -> str:
        """MAV_FRAME's name without the prefix."""
        return frame_name(self.frame)


#: The frames accepted, by value; any other is MAV_MISSION_UNSUPPORTED_FRAME.
FRAMES: Mapping[int, FrameSpec] = MappingProxyType({f.frame: f for f in (
    FrameSpec(int(mav.MAV_FRAME_GLOBAL), AltitudeReference.AMSL,
              "latitude, longitude (deg; × 1e7 in MISSION_ITEM_INT), z m AMSL (home altitude subtracted)"),
    FrameSpec(int(mav.MAV_FRAME_GLOBAL_RELATIVE_ALT), AltitudeReference.HOME,
              "latitude, longitude (deg; × 1e7 in MISSION_ITEM_INT), z m above home"),
    FrameSpec(int(mav.MAV_FRAME_GLOBAL_INT), AltitudeReference.AMSL,
              "as GLOBAL"),
    FrameSpec(int(mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), AltitudeReference.HOME,
              "as GLOBAL_RELATIVE_ALT (what MAVSDK and QGroundControl send)"),
    FrameSpec(int(mav.MAV_FRAME_MISSION), AltitudeReference.NONE,
              "no position: for the items that take none (x, y, z unused)"),
)})
_GLOBAL_FRAMES = frozenset(f.frame for f in FRAMES.values() if f.altitude is not AltitudeReference.NONE)


class ItemRefused(Exception):
    """An item that cannot be flown: the MAV_MISSION_RESULT to answer and why (one line)."""

    def __init__(self, result: int, reason: str) -> None:
        super().__init__(reason)
        self.result, self.reason = result, reason


@dataclass(frozen=True)
class _Fields:
    """An item's values already checked against its frame (SI units, paper frame)."""

    x_m: float | None
    y_m: float | None
    z_m: float | None


def _param(item: WireItem, i: int) -> float:
    return (item.param1, item.param2, item.param3, item.param4)[i - 1]


def _optional(item: WireItem, i: int, what: str, *, minimum: float | None = None) -> float | None:
    """param ``i`` (1..4): NaN = not given (None); otherwise finite and at least ``minimum``."""
    v = _param(item, i)
    if math.isnan(v):
        return None
    if not math.isfinite(v) or (minimum is not None and v < minimum):
        bound = "" if minimum is None else f" >= {minimum:g}"
        raise ItemRefused(_INVALID_PARAM[i], f"param{i} ({what}) must be a number{bound} or NaN, got {v:g}")
    return v


def _required(item: WireItem, i: int, what: str, *, minimum: float) -> float:
    v = _param(item, i)
    if not (math.isfinite(v) and v >= minimum):
        raise ItemRefused(_INVALID_PARAM[i], f"param{i} ({what}) must be a number >= {minimum:g}, got {v:g}")
    return v


def _yaw(item: WireItem) -> float | None:
    """param4 heading (deg, clockwise from north; NaN: keep) as the paper yaw (rad)."""
    deg = _optional(item, 4, "yaw deg")
    return None if deg is None else wrap_pi(-math.radians(deg))


def _position(item: WireItem, home: tuple[float, float, float], *, needs_height: bool) -> _Fields:
    """x, y (lat, lon) and z of a global frame in the paper frame about home.

    ``x = y = 0`` (MISSION_ITEM_INT's "not given") is no horizontal position: the item
    is flown where the vehicle is. z NaN is no height (the current one, or the take-off
    default).
    """
    spec = FRAMES[item.frame]
    if item.x == 0 and item.y == 0:
        x_m = y_m = None
    else:
        lat, lon = item.x * 1e-7, item.y * 1e-7
        if not -90.0 <= lat <= 90.0:
            raise ItemRefused(_INVALID_PARAM[5], f"latitude {lat:g} deg is not in [-90, 90]")
        if not -180.0 <= lon <= 180.0:
            raise ItemRefused(_INVALID_PARAM[6], f"longitude {lon:g} deg is not in [-180, 180]")
        north, east, _ = local_from_global(lat, lon, home[2], home)
        if math.hypot(north, east) > MAX_RANGE_M:
            raise ItemRefused(_INVALID_PARAM[5], f"position {math.hypot(north, east) / 1e3:.1f} km from "
                                                 f"home (at most {MAX_RANGE_M / 1e3:g} km)")
        x_m, y_m, _ = paper_from_ned(north, east, 0.0)
    z = item.z
    if math.isnan(z):
        z_m = None
    elif not math.isfinite(z):
        raise ItemRefused(_INVALID_PARAM[7], f"altitude must be a number or NaN, got {z:g}")
    else:
        z_m = z - home[2] if spec.altitude is AltitudeReference.AMSL else z
        if needs_height and z_m < 0.0:
            raise ItemRefused(_INVALID_PARAM[7], f"altitude {z_m:g} m is below home")
    return _Fields(x_m, y_m, z_m)


def _waypoint(item: WireItem, home: tuple[float, float, float]) -> MissionItem:
    hold = _optional(item, 1, "hold s", minimum=0.0)
    radius = _optional(item, 2, "acceptance radius m", minimum=0.0)
    p = _position(item, home, needs_height=True)
    return MissionItem(item.seq, NavCommand.WAYPOINT, p.x_m, p.y_m, p.z_m, hold_s=hold or 0.0,
                       acceptance_radius_m=radius or 0.0, yaw_rad=_yaw(item))


def _loiter_time(item: WireItem, home: tuple[float, float, float]) -> MissionItem:
    hold = _required(item, 1, "loiter time s", minimum=0.0)
    p = _position(item, home, needs_height=True)
    return MissionItem(item.seq, NavCommand.LOITER_TIME, p.x_m, p.y_m, p.z_m, hold_s=hold)


def _return_to_launch(item: WireItem, home: tuple[float, float, float]) -> MissionItem:
    return MissionItem(item.seq, NavCommand.RETURN_TO_LAUNCH)


def _land(item: WireItem, home: tuple[float, float, float]) -> MissionItem:
    p = _position(item, home, needs_height=False)  # z is the ground: the vehicle lands on it
    return MissionItem(item.seq, NavCommand.LAND, p.x_m, p.y_m, None, yaw_rad=_yaw(item))


def _takeoff(item: WireItem, home: tuple[float, float, float]) -> MissionItem:
    p = _position(item, home, needs_height=True)
    if p.z_m is not None and p.z_m <= 0.0:
        raise ItemRefused(_INVALID_PARAM[7], f"take-off altitude {p.z_m:g} m must be above home")
    return MissionItem(item.seq, NavCommand.TAKEOFF, p.x_m, p.y_m, p.z_m, yaw_rad=_yaw(item))


def _change_speed(item: WireItem, home: tuple[float, float, float]) -> MissionItem:
    kind = _optional(item, 1, "speed type")
    if kind not in (None, 0.0, 1.0):
        raise ItemRefused(_INVALID_PARAM[1], f"param1 (speed type) {kind:g}: only 0 airspeed or 1 ground "
                                             "speed (the same here: no wind)")
    speed = _param(item, 2)
    if not (math.isnan(speed) or speed == -1.0 or (math.isfinite(speed) and speed > 0.0)):
        raise ItemRefused(_INVALID_PARAM[2],
                          f"param2 (speed m/s) must be > 0, or -1 for no change, got {speed:g}")
    relative = _optional(item, 4, "relative")
    if relative not in (None, 0.0):
        raise ItemRefused(_INVALID_PARAM[4], "param4 (relative) must be 0: only absolute speeds")
    return MissionItem(item.seq, NavCommand.DO_CHANGE_SPEED,
                       speed_mps=speed if math.isfinite(speed) and speed > 0.0 else None)


@dataclass(frozen=True)
class ItemSpec:
    """One accepted mission item (MAV_CMD).

    Attributes
    ----------
    command : NavCommand
        The command (the firmware's vocabulary).
    positional : bool
        It needs a global frame (x, y, z are its position); otherwise it takes any
        accepted frame and its x, y, z are unused.
    does : str
        Its parameters as read here (for the docs).
    convert : callable
        ``(item, home) -> MissionItem``; raises :class:`ItemRefused`.
    """

    command: NavCommand
    positional: bool
    does: str
    convert: Callable[[WireItem, tuple[float, float, float]], MissionItem]


#: The items accepted, by MAV_CMD; any other is MAV_MISSION_UNSUPPORTED.
ITEMS: Mapping[int, ItemSpec] = MappingProxyType({s.command: s for s in (
    ItemSpec(NavCommand.WAYPOINT, True,
             "fly to the position (lat = lon = 0: where the vehicle is; z NaN: current height); "
             "param1 hold s, param2 acceptance radius m (0 or NaN: NAV_ACC_RAD), param4 yaw deg (NaN: keep)",
             _waypoint),
    ItemSpec(NavCommand.LOITER_TIME, True,
             "fly to the position and hold param1 s (required); param2-4 unused (a multicopter holds "
             "the point)", _loiter_time),
    ItemSpec(NavCommand.RETURN_TO_LAUNCH, False, "return home and land (the mission ends); params unused",
             _return_to_launch),
    ItemSpec(NavCommand.LAND, True,
             "land at the position (lat = lon = 0: where the vehicle is; z unused); param4 yaw deg", _land),
    ItemSpec(NavCommand.TAKEOFF, True,
             "take off (from the ground) and climb to z above home (NaN: MIS_TAKEOFF_ALT); param4 yaw deg",
             _takeoff),
    ItemSpec(NavCommand.DO_CHANGE_SPEED, False,
             "horizontal speed of the following legs: param1 0 or 1 (air = ground speed), param2 m/s "
             "(-1: no change), param4 0 (absolute)", _change_speed),
)})


def convert_item(item: WireItem, home: tuple[float, float, float]) -> MissionItem:
    """The firmware's :class:`~fcu.mission.MissionItem` for one uploaded item.

    Parameters
    ----------
    item : WireItem
        As received (MAVLink's frames: latitude/longitude, altitude per its frame).
    home : tuple of float
        ``(lat_deg, lon_deg, alt_m)`` AMSL of the local origin.

    Returns
    -------
    MissionItem
        In the paper frame about home (x north, y west, z up, m); yaw as the paper's ψ.

    Raises
    ------
    ItemRefused
        With the MAV_MISSION_RESULT for the MISSION_ACK and a one-line reason:
        UNSUPPORTED_FRAME (a frame not in :data:`FRAMES`, or without a position for an
        item that needs one), UNSUPPORTED (a command not in :data:`ITEMS`),
        INVALID_PARAMn (a value out of its range).
    """
    frame = FRAMES.get(item.frame)
    if frame is None:
        raise ItemRefused(_UNSUPPORTED_FRAME, f"frame {item.frame} ({frame_name(item.frame)}) not supported")
    spec = ITEMS.get(item.command)
    if spec is None:
        raise ItemRefused(_UNSUPPORTED,
                          f"command {item.command} ({command_name(item.command)}) not supported")
    if spec.positional and frame.altitude is AltitudeReference.NONE:
        raise ItemRefused(_UNSUPPORTED_FRAME, f"{spec.command.label} needs a global frame, not {frame.name}")
    converted = spec.convert(item, home)
    if not converted.valid():
        raise ItemRefused(_INVALID, f"{spec.command.label}: values out of range")
    return converted


# -- MISSION_CURRENT ------------------------------------------------------------------
def mission_state(total: int, current: int, reached: int, in_mission_mode: bool, final: int) -> int:
    """MISSION_STATE from the mission's size, the items flown and reached, and the mode.

    NO_MISSION without items; COMPLETE once the last item is reached, or the last item
    with a position (``final``) is (what may follow it, DO_CHANGE_SPEED or
    NAV_RETURN_TO_LAUNCH, the firmware does at once or hands over to AUTO.RTL without
    reporting it reached) while the current item is not before it (a mission set back to
    an earlier item is not complete); ACTIVE while a mission mode flies it; NOT_STARTED
    before any item is reached in another mode; PAUSED after that (PX4's rule).
    """
    if total <= 0:
        return int(mav.MISSION_STATE_NO_MISSION)
    if reached >= total - 1 or (0 <= final <= reached and current >= final):
        return int(mav.MISSION_STATE_COMPLETE)
    if in_mission_mode:
        return int(mav.MISSION_STATE_ACTIVE)
    return int(mav.MISSION_STATE_NOT_STARTED if reached < 0 else mav.MISSION_STATE_PAUSED)


def mission_current_values(seq: int, total: int, reached: int, in_mission_mode: bool,
                           final: int = -1) -> tuple[int, ...]:
    """MISSION_CURRENT's fields (seq, total, mission_state, mission_mode) for its constructor.

    ``total`` is the mission's item count; 0 goes out as :data:`NO_MISSION_TOTAL`, the
    spec's "no mission". ``final``: the seq of the last item with a position, -1 if none
    (:func:`mission_state`).
    """
    return (max(0, min(seq, 0xFFFF)), total if 0 < total <= 0xFFFF else NO_MISSION_TOTAL,
            mission_state(total, seq, reached, in_mission_mode, final),
            MISSION_MODE_IN_MISSION if in_mission_mode else MISSION_MODE_SUSPENDED)


# -- the protocol ---------------------------------------------------------------------
class Peer(Protocol):
    """A client's MAVLink address (the bridge's :class:`~mavlink_bridge.bridge.Sender`)."""

    @property
    def sysid(self) -> int: ...
    @property
    def compid(self) -> int: ...


class MissionFirmware(Protocol):
    """What the protocol needs of the firmware (:class:`fcu.firmware.Firmware`)."""

    def set_mission(self, items: Sequence[MissionItem]) -> tuple[CommandResult, str]:
        """Replace the whole mission (empty: clear it)."""
        ...

    def set_mission_current(self, seq: int) -> tuple[CommandResult, str]:
        """Make item ``seq`` the one to fly next."""
        ...


D = TypeVar("D", bound=Peer)


@dataclass(frozen=True)
class Answer(Generic[D]):
    """What to send for one mission message or one :meth:`MissionServer.pump`.

    Attributes
    ----------
    sends : tuple of (destination, message)
        Messages, each to its client, in order.
    refusal : str
        A stats key when something was refused (``""`` otherwise).
    text : str
        A one-line reason for STATUSTEXT (``""``: none, or the firmware says it).
    """

    sends: tuple[tuple[D, mav.MAVLink_message], ...] = ()
    refusal: str = ""
    text: str = ""


@dataclass(frozen=True)
class _Upload(Generic[D]):
    """An upload in progress."""

    partner: D
    count: int
    items: tuple[WireItem, ...] = ()
    converted: tuple[MissionItem, ...] = ()
    legacy: bool = False  # ask with MISSION_REQUEST (the client sent MISSION_ITEM)
    sent_s: float = 0.0  # when the request for the next item went out (wall s)
    retries: int = 0
    heard_s: float = 0.0

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass(frozen=True)
class _Download(Generic[D]):
    """A download in progress."""

    partner: D
    heard_s: float
    count: int
    served: frozenset[int] = frozenset()

    @property
    def complete(self) -> bool:
        """Every item has gone out: all that is missing is the client's MISSION_ACK,
        which some clients never send (MAVProxy's ``wp list``)."""
        return len(self.served) >= self.count


def _key(peer: Peer) -> tuple[int, int]:
    """A client's (system, component): who a transfer is with, and the replies' target."""
    return (peer.sysid, peer.compid)


class MissionServer(Generic[D]):
    """The mission protocol's state for one vehicle (see the module docstring).

    Parameters
    ----------
    firmware : MissionFirmware
        Gets every accepted upload (``set_mission``), clear and set-current.
    home : tuple of float
        ``(lat_deg, lon_deg, alt_m)`` AMSL of the local origin.
    clock : callable
        Wall clock, s (``time.perf_counter``): the retry and timeout clock.
    """

    def __init__(self, firmware: MissionFirmware, home: tuple[float, float, float],
                 clock: Callable[[], float]) -> None:
        self._firmware = firmware
        self._home = home
        self._clock = clock
        self._items: tuple[WireItem, ...] = ()
        self._transfer: _Upload[D] | _Download[D] | None = None
        # The last upload that was accepted: a client whose final ACK was lost sends the
        # last item again and gets the ACK again (PX4).
        self._done: tuple[tuple[int, int], int] | None = None

    # -- state --------------------------------------------------------------------
    @property
    def count(self) -> int:
        """Items of the mission in force (as last accepted)."""
        return len(self._items)

    @property
    def final(self) -> int:
        """Seq of the mission's last item with a position (-1: none): once it is reached the
        mission is complete (:func:`mission_state`)."""
        return max((i.seq for i in self._items if ITEMS[i.command].positional), default=-1)

    @property
    def items(self) -> tuple[WireItem, ...]:
        """The mission in force as uploaded."""
        return self._items

    @property
    def busy(self) -> bool:
        """A transfer is in progress (:meth:`pump` has work: retries, timeouts)."""
        return self._transfer is not None

    def _active(self, now: float) -> _Upload[D] | _Download[D] | None:
        """The transfer in progress; a download whose client has been silent for
        :data:`TIMEOUT_S` is over (an upload ends by its retries, :meth:`pump`)."""
        t = self._transfer
        if isinstance(t, _Download) and now - t.heard_s > TIMEOUT_S:
            logger.info("mission download by %s timed out", t.partner)
            self._transfer = t = None
        return t

    def _busy_with_other(self, peer: D, now: float) -> bool:
        """A transfer with another client is in progress (a download that has sent every
        item is over for another client: it only waits for an ACK that may never come)."""
        t = self._active(now)
        if isinstance(t, _Download) and t.complete and _key(t.partner) != _key(peer):
            self._transfer = t = None
        return t is not None and _key(t.partner) != _key(peer)

    # -- replies ------------------------------------------------------------------
    @staticmethod
    def _ack(peer: D, result: int, plan: int, refusal: str = "", text: str = "") -> Answer[D]:
        ack = mav.MAVLink_mission_ack_message(peer.sysid, peer.compid, result, plan)
        return Answer(((peer, ack),), refusal, text)

    def _denied(self, peer: D, plan: int, what: str) -> Answer[D]:
        return self._ack(peer, _DENIED, plan, "mission_busy",
                         f"Mission: {what} denied, a transfer with another client is in progress")

    def _request(self, up: _Upload[D], now: float) -> tuple[_Upload[D], tuple[D, mav.MAVLink_message]]:
        peer, seq = up.partner, up.next_seq
        cls = mav.MAVLink_mission_request_message if up.legacy else mav.MAVLink_mission_request_int_message
        request = cls(peer.sysid, peer.compid, seq, PlanType.MISSION)
        return dataclasses.replace(up, sent_s=now), (peer, request)

    # -- upload -------------------------------------------------------------------
    def on_count(self, peer: D, count: int, plan: int) -> Answer[D]:
        """MISSION_COUNT: start (or restart) an upload of ``count`` items of plan ``plan``."""
        now = self._clock()
        if plan in (PlanType.FENCE, PlanType.RALLY):
            if count == 0:
                return self._ack(peer, _ACCEPTED, plan)
            return self._ack(peer, _UNSUPPORTED, plan, "mission_upload",
                             f"Mission: {PlanType(plan).name.lower()} plans are not supported")
        if plan != PlanType.MISSION:
            return self._ack(peer, _INVALID, plan, "mission_type", f"Mission: upload of unknown type {plan}")
        if self._busy_with_other(peer, now):
            return self._denied(peer, plan, "upload")
        self._transfer = None
        if count == 0:
            return self._install(peer, (), ())
        if count > MAX_ITEMS:
            return self._ack(peer, _NO_SPACE, plan, "mission_too_long",
                             f"Mission: {count} items, at most {MAX_ITEMS}")
        up, request = self._request(_Upload(peer, count, heard_s=now), now)
        self._transfer = up
        return Answer((request,))

    def on_item(self, peer: D, item: WireItem, plan: int, legacy: bool) -> Answer[D]:
        """MISSION_ITEM_INT (``legacy``: MISSION_ITEM) during an upload."""
        now = self._clock()
        t = self._active(now)
        if not isinstance(t, _Upload) or _key(t.partner) != _key(peer):
            if t is not None:
                return self._denied(peer, plan, "mission item")
            if self._done == (_key(peer), item.seq + 1) and plan == PlanType.MISSION:
                return self._ack(peer, _ACCEPTED, plan)  # our final ACK was lost: once more
            return self._ack(peer, _ERROR, plan, "mission_no_transfer",
                             f"Mission item {item.seq}: no upload in progress")
        if plan != PlanType.MISSION:
            self._transfer = None
            return self._ack(peer, _ERROR, plan, "mission_type",
                             f"Mission item {item.seq}: of type {plan} in a mission upload")
        up = dataclasses.replace(t, heard_s=now, legacy=legacy)
        if item.seq >= up.count:
            self._transfer = None
            return self._ack(peer, _INVALID_SEQUENCE, plan, "mission_sequence",
                             f"Mission item {item.seq}: beyond the {up.count} items announced")
        if item.seq != up.next_seq:
            # A duplicate or one ahead of its turn: ask for the one expected (at once if
            # it was skipped; a duplicate only shows that our next request is in flight).
            self._transfer = up
            if item.seq < up.next_seq:
                return Answer()
            up, request = self._request(up, now)
            self._transfer = up
            return Answer((request,), "mission_sequence")
        try:
            converted = convert_item(item, self._home)
        except ItemRefused as refused:
            self._transfer = None
            return self._ack(peer, refused.result, plan, "mission_item",
                             f"Mission item {item.seq} refused ({result_name(refused.result)}): "
                             f"{refused.reason}")
        up = dataclasses.replace(up, items=(*up.items, item), converted=(*up.converted, converted), retries=0)
        if up.next_seq < up.count:
            up, request = self._request(up, now)
            self._transfer = up
            return Answer((request,))
        self._transfer = None
        return self._install(peer, up.items, up.converted)

    def _install(self, peer: D, items: tuple[WireItem, ...], converted: tuple[MissionItem, ...]) -> Answer[D]:
        """Hand a complete mission to the firmware; ACK ACCEPTED if it took it."""
        result, why = self._firmware.set_mission(converted)
        if result is not CommandResult.ACCEPTED:
            logger.info("mission of %d items refused by the firmware: %s", len(items), why)
            return self._ack(peer, _FIRMWARE_REFUSAL.get(result, _ERROR), PlanType.MISSION,
                             "firmware_refused")  # the firmware's event says why
        self._items = items
        self._done = (_key(peer), len(items)) if items else None
        start = next((i.seq for i in items if i.current), 0)
        if start:  # the firmware starts a new mission at item 0
            self._firmware.set_mission_current(start)
        return self._ack(peer, _ACCEPTED, PlanType.MISSION)

    # -- download -----------------------------------------------------------------
    def on_request_list(self, peer: D, plan: int) -> Answer[D]:
        """MISSION_REQUEST_LIST: MISSION_COUNT of plan ``plan``."""
        now = self._clock()
        if plan not in (PlanType.MISSION, PlanType.FENCE, PlanType.RALLY):
            return self._ack(peer, _INVALID, plan, "mission_type",
                             f"Mission: download of unknown type {plan}")
        if plan == PlanType.MISSION and self._busy_with_other(peer, now):
            return self._denied(peer, plan, "download")
        count = self.count if plan == PlanType.MISSION else 0
        if plan == PlanType.MISSION:
            self._transfer = _Download(peer, now, count) if count else None
        return Answer(((peer, mav.MAVLink_mission_count_message(peer.sysid, peer.compid, count, plan)),))

    def on_request(self, peer: D, seq: int, plan: int, legacy: bool, current: int) -> Answer[D]:
        """MISSION_REQUEST_INT (``legacy``: MISSION_REQUEST): the item ``seq``.

        ``current`` is the seq the firmware flies now: that item goes out with
        ``current`` = 1. Served during this client's download and also when no transfer
        is in progress (harmless, and some clients read single items); ignored during
        this client's own upload.
        """
        now = self._clock()
        if self._busy_with_other(peer, now):
            return self._denied(peer, plan, "item request")
        t = self._transfer
        if isinstance(t, _Upload):
            return Answer()
        count = self.count if plan == PlanType.MISSION else 0
        if not 0 <= seq < count:
            self._transfer = None
            return self._ack(peer, _INVALID_SEQUENCE, plan, "mission_sequence",
                             f"Mission: item {seq} requested, the plan has {count}")
        if t is not None:
            self._transfer = dataclasses.replace(t, heard_s=now, served=t.served | {seq})
        return Answer(((peer, self._items[seq].message(_key(peer), seq == current, legacy)),))

    def on_ack(self, peer: D, result: int, plan: int) -> Answer[D]:
        """MISSION_ACK from a client: ends its download; UNSUPPORTED during an upload asks
        for the other item message (MISSION_REQUEST ⇄ MISSION_REQUEST_INT), CANCELLED ends it."""
        now = self._clock()
        t = self._active(now)
        if t is None or _key(t.partner) != _key(peer) or plan != PlanType.MISSION:
            return Answer()
        if isinstance(t, _Download):
            self._transfer = None
            return Answer()
        if result == _UNSUPPORTED:
            up, request = self._request(dataclasses.replace(t, legacy=not t.legacy, heard_s=now), now)
            self._transfer = up
            return Answer((request,))
        if result == _CANCELLED:
            self._transfer = None
        return Answer()

    # -- clear, current -----------------------------------------------------------
    def on_clear_all(self, peer: D, plan: int) -> Answer[D]:
        """MISSION_CLEAR_ALL of plan ``plan`` (ALL: every plan)."""
        now = self._clock()
        if plan not in (PlanType.MISSION, PlanType.FENCE, PlanType.RALLY, PlanType.ALL):
            return self._ack(peer, _INVALID, plan, "mission_type", f"Mission: clear of unknown type {plan}")
        if plan in (PlanType.FENCE, PlanType.RALLY):
            return self._ack(peer, _ACCEPTED, plan)  # nothing is kept: already empty
        if self._busy_with_other(peer, now):
            return self._denied(peer, plan, "clear")
        self._transfer = None
        result, why = self._firmware.set_mission(())
        if result is not CommandResult.ACCEPTED:
            logger.info("mission clear refused by the firmware: %s", why)
            return self._ack(peer, _FIRMWARE_REFUSAL.get(result, _ERROR), plan, "firmware_refused")
        self._items = ()
        self._done = None
        return self._ack(peer, _ACCEPTED, plan)

    def current_refusal(self) -> str:
        """Why MISSION_SET_CURRENT cannot be taken now (an upload is in progress, as PX4), or ``""``."""
        if isinstance(self._active(self._clock()), _Upload):
            return "Mission: set current refused during an upload"
        return ""

    # -- time ---------------------------------------------------------------------
    def pump(self) -> Answer[D]:
        """Ask again for an item not received within :data:`RETRY_S`; give up after
        :data:`RETRIES` (MISSION_ACK ERROR); end a download silent for :data:`TIMEOUT_S`."""
        now = self._clock()
        t = self._active(now)
        if not isinstance(t, _Upload) or now - t.sent_s < RETRY_S:
            return Answer()
        if t.retries >= RETRIES:
            self._transfer = None
            return self._ack(t.partner, _ERROR, PlanType.MISSION, "mission_timeout",
                             f"Mission upload cancelled: item {t.next_seq} not received")
        up, request = self._request(dataclasses.replace(t, retries=t.retries + 1), now)
        self._transfer = up
        return Answer((request,))
