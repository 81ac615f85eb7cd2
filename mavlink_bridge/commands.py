"""MAV_CMD handling for COMMAND_LONG and COMMAND_INT: one table, one handler per command.

:func:`handle_command` turns a :class:`CommandRequest` into a :class:`CommandOutcome`
(the MAV_RESULT for the single COMMAND_ACK, an optional reason the bridge sends as
STATUSTEXT, and the messages to send after the ACK). :data:`COMMANDS` is the one list
of supported commands (``mavlink_bridge.describe`` documents it); anything else is
MAV_RESULT_UNSUPPORTED.

NaN parameters are normal — MAVSDK fills unused fields with NaN — so each handler
decides per parameter: where a value is optional, NaN means "default"; where a number
is required, NaN or ±inf is refused with MAV_RESULT_DENIED and a STATUSTEXT naming
the parameter. Refusals decided by the firmware (not armed, pre-arm...) come back with
the firmware's own event as STATUSTEXT, so the outcome carries no second reason.

NAV_TAKEOFF altitude (param7, or COMMAND_INT's ``z``): MAVLink defines it as AMSL, but
MAVProxy's ``takeoff 5`` sends the height above home and MAVSDK on PX4 sends NaN:

* NaN → ``MIS_TAKEOFF_ALT`` above the take-off point;
* COMMAND_INT with a ``GLOBAL_RELATIVE_ALT`` frame → relative; with a ``GLOBAL``
  frame → AMSL, minus the home altitude;
* otherwise (COMMAND_LONG): AMSL if the home altitude is at least 1 m and the value
  is above it, else relative. The only ambiguous case is a relative altitude above
  the home altitude (home at 488 m, ``takeoff 500`` reads as 12 m); use COMMAND_INT
  with a frame to be exact.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Protocol

from fcu.modes import CommandResult, FlightMode
from fcu.setpoints import Target
from mavlink_bridge.codec import mav
from mavlink_bridge.frames import local_from_global, paper_from_ned
from mavlink_bridge.interfaces import FirmwareLike
from mavlink_bridge.setpoints import INT32_UNSET

#: ARM_DISARM param2 values that force (PX4's 21196; 2989 is ArduPilot's).
FORCE_CODES = (21196.0, 2989.0)
#: REQUEST_MESSAGE param7 value for "broadcast the response".
RESPONSE_BROADCAST = 2.0

_RELATIVE_FRAMES = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
_AMSL_FRAMES = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)


@dataclass(frozen=True)
class CommandRequest:
    """One received command.

    Attributes
    ----------
    command : int
        MAV_CMD id.
    params : tuple of 7 float
        param1..param7; COMMAND_INT's ``x``, ``y`` (int32) arrive as floats in 5 and 6
        and ``z`` in 7.
    frame : int or None
        COMMAND_INT's MAV_FRAME; None for COMMAND_LONG.
    """

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None = None


@dataclass(frozen=True)
class Followup:
    """A message to send after the ACK.

    Attributes
    ----------
    msg_id : int
        The message (AUTOPILOT_VERSION, HOME_POSITION, MESSAGE_INTERVAL, any stream).
    arg : int
        MESSAGE_INTERVAL: the message id it reports on; otherwise 0.
    broadcast : bool
        Send to every peer instead of the requester.
    """

    msg_id: int
    arg: int = 0
    broadcast: bool = False


@dataclass(frozen=True)
class CommandOutcome:
    """What to answer.

    Attributes
    ----------
    result : int
        MAV_RESULT of the COMMAND_ACK.
    reason : str
        If not empty, sent as STATUSTEXT (a refusal decided by the bridge).
    refusal : str
        Stats key when not accepted (``""`` when accepted).
    followups : tuple of Followup
        Messages to send after the ACK.
    note : str
        If not empty, sent as an INFO STATUSTEXT with an accepted command (a parameter
        that was ignored).
    """

    result: int
    reason: str = ""
    refusal: str = ""
    followups: tuple[Followup, ...] = ()
    note: str = ""


class CommandHost(Protocol):
    """What the handlers need of the bridge."""

    @property
    def firmware(self) -> FirmwareLike: ...
    @property
    def home(self) -> tuple[float, float, float]: ...
    def can_send(self, msg_id: int) -> bool:
        """True if REQUEST_MESSAGE for ``msg_id`` can be answered."""
        ...

    def set_stream_interval(self, msg_id: int, interval_us: int) -> int | None:
        """Apply SET_MESSAGE_INTERVAL; the interval now in force, or None if not a stream."""
        ...

    def set_mission_current(self, seq: int) -> tuple[CommandResult, str]:
        """Fly mission item ``seq`` next; a refusal's reason for STATUSTEXT (``""``: the firmware's own)."""
        ...


class _Refused(Exception):
    """Raised inside a handler: answer ``result`` and send ``reason`` as STATUSTEXT."""

    def __init__(self, reason: str, refusal: str = "bad_param", result: int = mav.MAV_RESULT_DENIED) -> None:
        super().__init__(reason)
        self.reason, self.refusal, self.result = reason, refusal, result


def _name(command: int) -> str:
    spec = COMMANDS.get(command)
    return spec.name if spec is not None else f"command {command}"


def _number(req: CommandRequest, i: int, what: str) -> float:
    """param ``i`` (1-based), which must be finite."""
    v = req.params[i - 1]
    if not math.isfinite(v):
        raise _Refused(f"{_name(req.command)}: param{i} ({what}) must be a number, got {v}", "nan_param")
    return v


def _integer(req: CommandRequest, i: int, what: str, lo: int, hi: int) -> int:
    """param ``i``, which must be a finite integer in ``[lo, hi]``."""
    v = _number(req, i, what)
    if not v.is_integer() or not lo <= v <= hi:
        raise _Refused(f"{_name(req.command)}: param{i} ({what}) {v:g} is not an integer in [{lo}, {hi}]")
    return int(v)


def _firmware(result: tuple[CommandResult, str]) -> CommandOutcome:
    code, _why = result  # the firmware queued its own STATUSTEXT event for a refusal
    return CommandOutcome(int(code), refusal="" if code is CommandResult.ACCEPTED else "firmware_refused")


def _arm_disarm(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    arm = _number(req, 1, "1 arm / 0 disarm")
    if arm not in (0.0, 1.0):
        raise _Refused(f"ARM_DISARM: param1 must be 1 (arm) or 0 (disarm), got {arm:g}")
    force = req.params[1] in FORCE_CODES
    fw = host.firmware
    return _firmware(fw.arm(force) if arm == 1.0 else fw.disarm(force))


def takeoff_altitude(value: float, frame: int | None, home_alt_m: float) -> float | None:
    """Take-off height above home (m) from NAV_TAKEOFF's altitude; None = the default.

    See the module docstring for the rule. Raises ``_Refused`` for ±inf.
    """
    if math.isnan(value):
        return None
    if not math.isfinite(value):
        raise _Refused(f"NAV_TAKEOFF: altitude must be a number or NaN (default), got {value}", "nan_param")
    if frame in _RELATIVE_FRAMES:
        return value
    if frame in _AMSL_FRAMES or (home_alt_m >= 1.0 and value > home_alt_m):
        return value - home_alt_m
    return value


def _takeoff(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    alt = takeoff_altitude(req.params[6], req.frame, host.home[2])
    return _firmware(host.firmware.takeoff(alt))


def _land(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    return _firmware(host.firmware.land())


def _return_to_launch(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    return _firmware(host.firmware.return_to_launch())


def _optional(req: CommandRequest, i: int, what: str) -> float | None:
    """param ``i`` (1-based): None for NaN (not given), refused for ±inf."""
    v = req.params[i - 1]
    if math.isnan(v):
        return None
    if not math.isfinite(v):
        raise _Refused(f"{_name(req.command)}: param{i} ({what}) must be a number or NaN, got {v}",
                       "nan_param")
    return v


def reposition_target(req: CommandRequest, home: tuple[float, float, float]) -> Target:
    """DO_REPOSITION's point as a :class:`~fcu.setpoints.Target` (paper frame, about ``home``).

    * param5/6 latitude/longitude: COMMAND_LONG in degrees, COMMAND_INT in 1e-7 degrees;
      both NaN, both 0, or (COMMAND_INT) both INT32_MAX = keep the horizontal position.
    * param7 altitude (NaN = keep): COMMAND_LONG AMSL (as PX4 reads it); COMMAND_INT
      per its frame, GLOBAL / GLOBAL_INT AMSL, GLOBAL_RELATIVE_ALT(_INT) above home; other
      frames are refused.
    * param4 yaw, rad (as MAVSDK's ``goto_location`` sends it and PX4 reads it; FRD,
      clockwise from north), NaN = keep.
    * param1 ground speed, param2 flags, param3 radius: not used (the vehicle always
      holds at the point, as PX4 with MAV_DO_REPOSITION_FLAGS_CHANGE_MODE).

    Raises ``_Refused`` for a value it cannot use.

    Examples
    --------
    >>> home = (47.397742, 8.545594, 488.0)
    >>> t = reposition_target(CommandRequest(192, (-1.0, 1.0, 0.0, math.nan, 0.0, 0.0, 498.0)), home)
    >>> t.x_m, t.y_m, t.z_m, t.yaw_rad
    (None, None, 10.0, None)
    """
    frame = req.frame
    if frame is not None and frame not in (*_AMSL_FRAMES, *_RELATIVE_FRAMES):
        raise _Refused(f"DO_REPOSITION: frame {frame} not supported (GLOBAL, GLOBAL_INT, "
                       "GLOBAL_RELATIVE_ALT, GLOBAL_RELATIVE_ALT_INT)", "unsupported_frame")
    yaw = _optional(req, 4, "yaw rad")
    lat, lon = req.params[4], req.params[5]
    unset = (lat == 0.0 and lon == 0.0) or (math.isnan(lat) and math.isnan(lon)) or (
        frame is not None and lat == lon == INT32_UNSET)
    x = y = None
    if not unset:
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise _Refused(f"DO_REPOSITION: latitude and longitude must both be numbers (or both NaN), "
                           f"got {lat}, {lon}", "nan_param")
        if frame is not None:
            lat, lon = lat / 1e7, lon / 1e7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise _Refused(f"DO_REPOSITION: latitude {lat:g}, longitude {lon:g} out of range")
        north, east, _ = local_from_global(lat, lon, home[2], home)
        x, y, _ = paper_from_ned(north, east, 0.0)
    alt = _optional(req, 7, "altitude m")
    z = None
    if alt is not None:
        z = alt if frame in _RELATIVE_FRAMES else alt - home[2]
    return Target(x_m=x, y_m=y, z_m=z, yaw_rad=None if yaw is None else -yaw)


def _reposition(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    outcome = _firmware(host.firmware.reposition(reposition_target(req, host.home)))
    speed = req.params[0]
    if outcome.result == mav.MAV_RESULT_ACCEPTED and math.isfinite(speed) and speed > 0.0:
        return dataclasses.replace(outcome, note=f"DO_REPOSITION: ground speed {speed:g} m/s ignored "
                                                 "(the position controller's speed limits apply)")
    return outcome


def _do_set_mode(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    base = _integer(req, 1, "base mode", 0, 255)
    if not base & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        raise _Refused("DO_SET_MODE: only custom (PX4) modes are supported: set base mode bit 1")
    main = _integer(req, 2, "PX4 main mode", 0, 255)
    sub = 0 if math.isnan(req.params[2]) else _integer(req, 3, "PX4 sub mode", 0, 255)
    mode = FlightMode.from_px4(main, sub)
    if mode is None:
        raise _Refused(f"DO_SET_MODE: PX4 mode {main}.{sub} is not available", "unknown_mode")
    return _firmware(host.firmware.set_mode(mode))


def _request_message(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    msg_id = _integer(req, 1, "message id", 0, 2**24 - 1)
    if not host.can_send(msg_id):
        return CommandOutcome(mav.MAV_RESULT_UNSUPPORTED, refusal="unsupported_message")
    arg = 0
    if msg_id == mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL:  # its message_id field is 16 bits
        arg = _integer(req, 2, "message id of the interval", 0, 2**16 - 1)
    broadcast = req.params[6] == RESPONSE_BROADCAST
    return CommandOutcome(mav.MAV_RESULT_ACCEPTED, followups=(Followup(msg_id, arg, broadcast),))


def _set_message_interval(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    msg_id = _integer(req, 1, "message id", 0, 2**24 - 1)
    interval = _number(req, 2, "interval us, -1 off, 0 default")
    if interval != -1.0 and interval < 0.0:
        raise _Refused(f"SET_MESSAGE_INTERVAL: interval {interval:g} us: expected -1, 0 or > 0")
    us = int(interval) if interval in (-1.0, 0.0) else max(1, min(round(interval), 2**31 - 1))
    in_force = host.set_stream_interval(msg_id, us)
    if in_force is None:
        return CommandOutcome(mav.MAV_RESULT_UNSUPPORTED, refusal="unsupported_message")
    return CommandOutcome(mav.MAV_RESULT_ACCEPTED,
                          followups=(Followup(mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL, msg_id),))


def _get_message_interval(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    msg_id = _integer(req, 1, "message id", 0, 2**16 - 1)  # MESSAGE_INTERVAL.message_id is 16 bits
    return CommandOutcome(mav.MAV_RESULT_ACCEPTED,
                          followups=(Followup(mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL, msg_id),))


def _mission_item(req: CommandRequest) -> int | None:
    """param1 as a mission item seq; None for NaN or -1 (no change)."""
    if math.isnan(req.params[0]) or req.params[0] == -1.0:
        return None
    return _integer(req, 1, "mission item, -1 or NaN: unchanged", 0, 0xFFFF)


def _set_current(host: CommandHost, seq: int) -> CommandOutcome | None:
    """Make ``seq`` current; the refusal's outcome, or None if accepted."""
    result, reason = host.set_mission_current(seq)
    if result is CommandResult.ACCEPTED:
        return None
    if reason:
        return CommandOutcome(int(result), reason, "mission_current")
    return _firmware((result, ""))


def _do_set_mission_current(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    seq = _mission_item(req)
    refused = None if seq is None else _set_current(host, seq)
    return refused or CommandOutcome(mav.MAV_RESULT_ACCEPTED)


def _mission_start(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    seq = _mission_item(req)
    refused = None if seq is None else _set_current(host, seq)
    return refused or _firmware(host.firmware.start_mission())


def _inject_failure(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    unit = _integer(req, 1, "failure unit", 0, 255)
    ftype = _integer(req, 2, "failure type", 0, 255)
    instance = 0 if math.isnan(req.params[2]) else _integer(req, 3, "instance, 0 = all", 0, 255)
    return _firmware(host.firmware.inject_failure(unit, ftype, instance))


def _get_home_position(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    return CommandOutcome(mav.MAV_RESULT_ACCEPTED, followups=(Followup(mav.MAVLINK_MSG_ID_HOME_POSITION),))


def _autopilot_capabilities(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    return CommandOutcome(mav.MAV_RESULT_ACCEPTED,
                          followups=(Followup(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION),))


@dataclass(frozen=True)
class CommandSpec:
    """One supported command.

    Attributes
    ----------
    command : int
        MAV_CMD id.
    name : str
        MAV_CMD name without the prefix.
    does : str
        What the bridge does with it (for the docs).
    handle : callable
        ``(host, request) -> CommandOutcome``.
    """

    command: int
    name: str
    does: str
    handle: Callable[[CommandHost, CommandRequest], CommandOutcome]


#: Every supported command, by id.
COMMANDS: Mapping[int, CommandSpec] = MappingProxyType({s.command: s for s in (
    CommandSpec(mav.MAV_CMD_COMPONENT_ARM_DISARM, "COMPONENT_ARM_DISARM",
                "param1 1 arm / 0 disarm; param2 21196 (or 2989) forces (pre-arm skipped, disarm in flight)",
                _arm_disarm),
    CommandSpec(mav.MAV_CMD_NAV_TAKEOFF, "NAV_TAKEOFF",
                "AUTO.TAKEOFF; param7 altitude (NaN: MIS_TAKEOFF_ALT; AMSL or relative, see commands.py)",
                _takeoff),
    CommandSpec(mav.MAV_CMD_NAV_LAND, "NAV_LAND", "AUTO.LAND at the current position (params ignored)",
                _land),
    CommandSpec(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, "NAV_RETURN_TO_LAUNCH", "AUTO.RTL (params ignored)",
                _return_to_launch),
    CommandSpec(mav.MAV_CMD_DO_REPOSITION, "DO_REPOSITION",
                "HOLD at the point: param5/6 lat/lon (COMMAND_LONG deg, COMMAND_INT 1e-7 deg; NaN or 0: "
                "keep), param7 alt (AMSL; COMMAND_INT per frame, relative frames above home; NaN: keep), "
                "param4 yaw rad (NaN: keep); param1 ground speed ignored (STATUSTEXT note)", _reposition),
    CommandSpec(mav.MAV_CMD_DO_SET_MODE, "DO_SET_MODE",
                "param1 base mode with CUSTOM_MODE_ENABLED, param2 PX4 main mode, param3 sub mode (NaN: 0); "
                "the modes table lists them",
                _do_set_mode),
    CommandSpec(mav.MAV_CMD_DO_SET_MISSION_CURRENT, "DO_SET_MISSION_CURRENT",
                "param1 mission item to fly next (-1 or NaN: unchanged; MISSION_CURRENT follows); param2 "
                "ignored", _do_set_mission_current),
    CommandSpec(mav.MAV_CMD_MISSION_START, "MISSION_START",
                "AUTO.MISSION from the current item (param1: from that item, -1 or NaN: the current one; "
                "param2 ignored)", _mission_start),
    CommandSpec(mav.MAV_CMD_REQUEST_MESSAGE, "REQUEST_MESSAGE",
                "ACK, then the message (param1 id; MESSAGE_INTERVAL: param2 = the id; param7 2 = broadcast); "
                "UNSUPPORTED for ids not served", _request_message),
    CommandSpec(mav.MAV_CMD_SET_MESSAGE_INTERVAL, "SET_MESSAGE_INTERVAL",
                "param1 stream id, param2 interval us (0 default, -1 off, clamped to the loop period); "
                "replies MESSAGE_INTERVAL", _set_message_interval),
    CommandSpec(mav.MAV_CMD_GET_MESSAGE_INTERVAL, "GET_MESSAGE_INTERVAL",
                "replies MESSAGE_INTERVAL for param1 (0 = not available)", _get_message_interval),
    CommandSpec(mav.MAV_CMD_INJECT_FAILURE, "INJECT_FAILURE",
                "param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance (0 or NaN: all; motors 1..4): "
                "DENIED while SYS_FAILURE_EN is 0, UNSUPPORTED for what is not simulated (docs/faults.md)",
                _inject_failure),
    CommandSpec(mav.MAV_CMD_GET_HOME_POSITION, "GET_HOME_POSITION", "ACK, then HOME_POSITION",
                _get_home_position),
    CommandSpec(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, "REQUEST_AUTOPILOT_CAPABILITIES",
                "ACK, then AUTOPILOT_VERSION", _autopilot_capabilities),
)})


def handle_command(host: CommandHost, req: CommandRequest) -> CommandOutcome:
    """The outcome of one command (never raises for any parameter values)."""
    spec = COMMANDS.get(req.command)
    if spec is None:
        return CommandOutcome(mav.MAV_RESULT_UNSUPPORTED, refusal="unsupported_command")
    try:
        return spec.handle(host, req)
    except _Refused as exc:
        return CommandOutcome(exc.result, exc.reason, exc.refusal)
