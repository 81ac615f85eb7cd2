"""A small MAVLink ground-station client for the tools (heartbeat, commands, params, modes).

It talks to any PX4-style autopilot, not only to this project's emulator. pymavlink's
``mavutil`` opens the connection from a device string (``udpin:…``, ``udpout:…``,
``tcp:…``, a serial port) and carries raw bytes; the MAVLink itself is the bridge's
codec (:mod:`mavlink_bridge.codec`): messages are parsed by
:func:`~mavlink_bridge.codec.parse_datagram` (a UDP datagram whole) or a
:class:`~mavlink_bridge.codec.StreamParser`, and framed by a
:class:`~mavlink_bridge.codec.FrameEncoder` (our ids 255/190, bit for bit: no float
is sanitised on the way out). Parameter values use the bridge's wire encoding
(:mod:`mavlink_bridge.params`). Time is the autopilot's: every received ATTITUDE /
LOCAL_POSITION_NED carries ``time_boot_ms``, and :attr:`Telemetry.sim_s`
(``GroundLink.t.sim_s``) follows it, so waits can be expressed in the vehicle's
(simulated) seconds.

Every datagram may be lost: a command is resent (``confirmation`` 0, 1, 2 ... as
MAVLink's command protocol says) until its COMMAND_ACK arrives or telemetry shows it
took effect, a parameter read is repeated until answered, and a PARAM_SET is resent
until the PARAM_VALUE echo carries the value (:attr:`GroundLink.stats` counts the
retries).

Frames on the wire are MAVLink's: NED, FRD body; the tools grade in that frame, except
altitude, which is reported up (``z_up = −z_ned``).

With ``tlog`` (``stepcmd --tlog FILE``) the link records every frame it sends and every
frame it receives in a telemetry log (:class:`mavlink_bridge.tlog.TlogWriter`, MAVProxy's
format: ``mavlogdump.py``, MAVExplorer), received ones as parsed (bad checksums left out)
and the datagrams :meth:`GroundLink.catch_up` discards unparsed cut into frames by their
headers.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from mavlink_bridge.codec import FrameEncoder, StreamParser, mav, parse_datagram
from mavlink_bridge.frames import quaternion_from_euler
from mavlink_bridge.params import int32_to_wire, wire_to_int32
from mavlink_bridge.tlog import TlogWriter
from mavlink_bridge.transport import DEVICE_FORMS, parse_device
from plant.errors import ConfigError, EmulatorError

#: PX4 (main, sub) of the modes the tools use.
PX4_OFFBOARD = (6, 0)
PX4_HOLD = (4, 3)
PX4_TAKEOFF = (4, 2)
PX4_LAND = (4, 6)


def custom_mode(main_sub: tuple[int, int]) -> int:
    """PX4's HEARTBEAT ``custom_mode`` of a (main, sub) mode: ``main << 16 | sub << 24``."""
    return main_sub[0] << 16 | main_sub[1] << 24
#: Only z of SET_POSITION_TARGET_LOCAL_NED is used: every other field is ignored.
Z_ONLY_MASK = 1 | 2 | 8 | 16 | 32 | 64 | 128 | 256 | 1024 | 2048
#: SET_ATTITUDE_TARGET: the attitude only (body rates and thrust ignored), so the altitude
#: stays with the vehicle's z law on the z target (stepcmd's steps, one law per axis).
ATTITUDE_ONLY_MASK = 1 | 2 | 4 | 64
RECV_BUFFER_BYTES = 8 * 1024 * 1024
#: Longest one :meth:`GroundLink.pump` keeps parsing while messages keep arriving, s
#: (well inside the 60 s of vehicle time stepcmd allows between setpoints, even at 100x).
PUMP_SLICE_S = 0.02
#: Longest one :meth:`GroundLink.catch_up` keeps discarding, s (a lockstep backlog of several
#: MiB takes a few ms).
CATCH_UP_SLICE_S = 0.05
#: Our MAVLink ids: a ground station (255) and MAV_COMP_ID_MISSIONPLANNER (190).
SOURCE_SYSTEM, SOURCE_COMPONENT = 255, 190
#: Sends of one command (COMMAND_LONG, confirmation 0, 1, ...) or parameter request
#: before giving up. At 30 % loss each way a round trip fails with p = 0.51; fifteen
#: failures in a row happen once in 24 000 exchanges.
COMMAND_ATTEMPTS = 15
PARAM_ATTEMPTS = 15
#: Echoes in a row with another value that make a PARAM_SET refused.
PARAM_MISMATCHES = 3
#: Wall seconds allowed for a HEARTBEAT to confirm a state (1 Hz in real time: at 30 %
#: loss, 10 heartbeats in a row are lost once in 170 000 waits).
HEARTBEAT_WAIT_S = 10.0


def attempt_timeout_s(attempt: int) -> float:
    """Wall seconds to wait for the answer to send number ``attempt`` (0 = the first), s.

    0.25 s, growing by a half each retry up to 1.5 s: a lost datagram is retried
    quickly, a slow (busy lockstep) vehicle still gets time to answer. Fifteen attempts
    wait at most ~17 s in all.
    """
    return min(0.25 * 1.5 ** attempt, 1.5)


def _number(value: float, kind: int) -> float:
    """A PARAM_VALUE's value as a number (INT32 decoded bytewise, PX4 style)."""
    return float(wire_to_int32(value)) if kind == mav.MAV_PARAM_TYPE_INT32 else float(value)


@dataclass
class LinkStats:
    """What the ground link had to resend (counts).

    Attributes
    ----------
    commands_sent, command_retries : int
        COMMAND_LONGs sent, and how many of them were retries.
    param_requests : int
        PARAM_REQUEST_READs sent.
    param_sets, param_retries : int
        PARAM_SETs sent, and how many of them were retries.
    """

    commands_sent: int = 0
    command_retries: int = 0
    param_requests: int = 0
    param_sets: int = 0
    param_retries: int = 0

    def describe(self) -> str:
        """One line of the counts."""
        return (f"{self.commands_sent} commands sent ({self.command_retries} retries), "
                f"{self.param_sets} PARAM_SETs ({self.param_retries} retries), "
                f"{self.param_requests} parameter reads")


#: What :attr:`GroundLink.on_sample` is called with: the graded samples, the setpoint
#: echoes, and the NAMED_VALUE_INT that carries the step instant (``SP_TIME_MS``).
_SAMPLE_KINDS = frozenset(("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED",
                           "NAMED_VALUE_INT"))


class GroundError(EmulatorError):
    """The autopilot did not answer, or refused what the tool needs."""


@dataclass
class Telemetry:
    """The latest values received (MAVLink frames; altitude up).

    Attributes
    ----------
    sim_s : float
        Vehicle time of the latest ATTITUDE / LOCAL_POSITION_NED, s.
    roll, pitch, yaw : float
        FRD Euler angles, rad.
    z_up_m : float
        Altitude above the local origin, m (−LOCAL_POSITION_NED.z).
    armed : bool
        From the latest HEARTBEAT.
    custom_mode : int
        PX4 custom mode from the latest HEARTBEAT.
    heartbeats : int
        HEARTBEATs received from the vehicle.
    landed_state : int
        MAV_LANDED_STATE from EXTENDED_SYS_STATE (0 = unknown).
    """

    sim_s: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    z_up_m: float = 0.0
    armed: bool = False
    custom_mode: int = 0
    heartbeats: int = 0
    landed_state: int = 0
    statustext: list[str] = field(default_factory=list)


#: The connection forms :func:`parse_url` accepts (named in its error message).
#: The connection forms :func:`parse_url` takes: the bridge's UDP forms, and TCP (pymavlink's and MAVSDK's).
URL_FORMS = (*DEVICE_FORMS, "tcp:HOST:PORT", "tcp://HOST:PORT")


def parse_url(text: str) -> str:
    """The ``mavutil`` device string of a connection URL (pymavlink's or MAVSDK's form).

    UDP links are read as the vehicle reads them (:func:`mavlink_bridge.transport.parse_device`:
    MAVSDK's ``udpin://``, ``udpout://`` and ``udp://[HOST]:PORT``, which listens, on every
    interface without a host); ``tcp:HOST:PORT`` and ``tcp://HOST:PORT`` are pymavlink's TCP.

    Raises
    ------
    GroundError
        Anything else, with one line naming the accepted forms (:data:`URL_FORMS`).

    Examples
    --------
    >>> parse_url("udpin://127.0.0.1:14560"), parse_url("udp://:14540")
    ('udpin:127.0.0.1:14560', 'udpin:0.0.0.0:14540')
    >>> parse_url("udpout:127.0.0.1:14550"), parse_url("tcp://127.0.0.1:5760")
    ('udpout:127.0.0.1:14550', 'tcp:127.0.0.1:5760')
    """
    refused = GroundError(f"--connect {text!r}: expected one of {', '.join(URL_FORMS)} (PORT 1..65535)")
    stripped = text.strip()
    for prefix in ("tcp://", "tcp:"):
        if stripped.startswith(prefix):
            host, colon, port_text = stripped[len(prefix):].rpartition(":")
            if host and colon and ":" not in host and port_text.isdigit() and 1 <= int(port_text) <= 65535:
                return f"tcp:{host}:{int(port_text)}"
            raise refused
    try:
        device = parse_device(stripped)
    except ConfigError:
        raise refused from None
    if device.port == 0:
        raise refused
    return str(device)


class GroundLink:
    """One ground-station connection to one vehicle.

    Parameters
    ----------
    url : str
        ``mavutil`` device string (``udpin:127.0.0.1:14540``; :func:`parse_url` accepts MAVSDK's forms too).
    on_sample : callable, optional
        Called with every message of the kinds in ``_SAMPLE_KINDS`` (recording).
    target_system : int, optional
        The vehicle's system id: only its heartbeat ends :meth:`wait_heartbeat` (default:
        the first autopilot heard). Commands, parameters and setpoints go to it, and only
        its messages are handled.
    tlog : Path, optional
        Record every frame sent and received in this telemetry log (replaced if it exists).

    Raises
    ------
    GroundError
        The connection cannot be opened.
    OSError
        The tlog cannot be opened.
    """

    def __init__(self, url: str, on_sample: Callable[[Any], None] | None = None, *,
                 target_system: int | None = None, tlog: Path | None = None) -> None:
        #: The telemetry log (None: none).
        self.tlog = TlogWriter(tlog, truncate=True) if tlog is not None else None
        try:
            self.conn = mavutil.mavlink_connection(url, source_system=SOURCE_SYSTEM,
                                                   source_component=SOURCE_COMPONENT, autoreconnect=False)
        except (OSError, ValueError) as exc:
            if self.tlog is not None:
                self.tlog.close()
            raise GroundError(f"cannot open {url}: {exc}") from exc
        port = getattr(self.conn, "port", None)
        #: UDP: datagrams are read and parsed whole (see :meth:`_next_messages`).
        self._datagrams = isinstance(self.conn, mavutil.mavudp) and isinstance(port, socket.socket)
        self._stream = StreamParser()
        self._encoder = FrameEncoder(SOURCE_SYSTEM, SOURCE_COMPONENT)
        if isinstance(port, socket.socket):
            # Lockstep runs send telemetry much faster than real time: a large buffer
            # keeps the kernel from dropping samples while Python parses.
            port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER_BYTES)
        self.url = url
        self.t = Telemetry()
        self.on_sample = on_sample
        self._wanted_system = target_system
        self.target_system = 1 if target_system is None else target_system
        self.target_component = 1
        self._last_hb_wall = 0.0
        self._acks: dict[int, int] = {}
        self._params: dict[str, tuple[float, int]] = {}
        self._types: dict[str, int] = {}
        self._listeners: dict[str, Callable[[Any], None]] = {}
        self.stats = LinkStats()
        #: Called at the end of every :meth:`pump`, so also while a command or parameter
        #: waits for its answer: a session in OFFBOARD streams its setpoints from here, as
        #: MAVSDK's offboard plugin streams in the background. A lockstep emulator's clock
        #: runs ~100x faster than this tool's, and its telemetry can queue up ahead of an
        #: ACK for a second or more; no wait may starve the vehicle of setpoints meanwhile.
        self.keepalive: Callable[[], None] | None = None

    def close(self) -> None:
        """Close the connection (and write out the tlog)."""
        self.conn.close()
        if self.tlog is not None:
            self.tlog.close()

    # ---------------------------------------------------------------- receiving
    def catch_up(self) -> int:
        """Discard, unparsed, every datagram already waiting (at most :data:`CATCH_UP_SLICE_S`
        of wall time); the number discarded.

        A lockstep emulator sends telemetry faster than this tool parses it, so whatever
        waits in the socket can be many vehicle seconds old. Called before a request (the
        answer then queues behind fresh telemetry only) and before a step's hold (the
        hold judges fresh samples). Reading a datagram without parsing it costs ~1 µs
        (cutting it into frames for the tlog, a few µs more).
        """
        if not self._datagrams:
            return 0
        n = 0
        stop = time.monotonic() + CATCH_UP_SLICE_S
        tlog = self.tlog
        while n % 256 or time.monotonic() < stop:
            data = self.conn.recv()
            if not data:
                break
            n += 1
            if tlog is not None:
                tlog.received_datagram(data)
        if self.keepalive is not None:
            self.keepalive()
        return n

    def pump(self, timeout_s: float = 0.0) -> int:
        """Handle the messages waiting (blocking up to ``timeout_s`` s for the first); count.

        Returns within ``max(timeout_s, PUMP_SLICE_S)`` of wall time even while messages
        keep arriving: a lockstep emulator can send faster than this tool parses, and
        the caller must get back to streaming its setpoints (or the vehicle fails over
        to HOLD). Unread messages wait in the socket buffer for the next call.
        """
        n = 0
        start = time.monotonic()
        deadline = start + timeout_s
        stop = start + max(timeout_s, PUMP_SLICE_S)
        while True:
            msgs = self._next_messages()
            if msgs is None:
                if n or time.monotonic() >= deadline:
                    break
                time.sleep(0.0005)
                continue
            for msg in msgs:
                n += 1
                self._handle(msg)
            if time.monotonic() >= stop:
                break
        self.heartbeat()
        if self.keepalive is not None:
            self.keepalive()
        return n

    def _next_messages(self) -> list[Any] | None:
        """The messages of the next datagram (UDP) or read (a byte stream); None if nothing waits.

        Over UDP every datagram is parsed whole: pymavlink's ``recv_match`` reads a datagram
        per message it returns, so with packetised telemetry (several messages a datagram)
        its buffer grows without bound whenever data keeps arriving, and what it returns
        falls further and further behind.
        """
        data = self.conn.recv()
        if not data:
            return None
        msgs = parse_datagram(data)[0] if self._datagrams else self._stream.feed(data)
        if self.tlog is not None:
            for msg in msgs:
                if msg.get_type() != "BAD_DATA":
                    self.tlog.received(msg.get_msgbuf())
        return msgs

    def _send(self, msg: Any) -> None:
        """Frame ``msg`` with our ids and the next sequence number and send it (and log it)."""
        frame = self._encoder.encode(msg, sanitize=False)[0]
        self.conn.write(frame)
        if self.tlog is not None:
            self.tlog.sent(frame)

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA" or (msg.get_srcSystem() != self.target_system and kind != "HEARTBEAT"):
            return
        if kind == "ATTITUDE":
            self.t.sim_s = msg.time_boot_ms / 1000.0
            self.t.roll, self.t.pitch, self.t.yaw = msg.roll, msg.pitch, msg.yaw
        elif kind == "LOCAL_POSITION_NED":
            self.t.sim_s = msg.time_boot_ms / 1000.0
            self.t.z_up_m = -msg.z
        elif kind == "HEARTBEAT":
            if msg.get_srcSystem() == self.target_system and msg.get_srcComponent() == self.target_component:
                self.t.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
                self.t.custom_mode = msg.custom_mode
                self.t.heartbeats += 1
        elif kind == "EXTENDED_SYS_STATE":
            self.t.landed_state = msg.landed_state
        elif kind == "COMMAND_ACK":
            self._acks[msg.command] = msg.result
        elif kind == "PARAM_VALUE":
            self._params[msg.param_id] = (msg.param_value, msg.param_type)
        elif kind == "STATUSTEXT":
            self.t.statustext.append(msg.text)
        listener = self._listeners.get(kind)
        if listener is not None:
            listener(msg)
        if self.on_sample is not None and kind in _SAMPLE_KINDS:
            self.on_sample(msg)

    def listen(self, kind: str, callback: Callable[[Any], None] | None) -> None:
        """Call ``callback`` with every message of type ``kind`` from the vehicle (None: stop)."""
        if callback is None:
            self._listeners.pop(kind, None)
        else:
            self._listeners[kind] = callback

    def send(self, msg: Any) -> None:
        """Send a pymavlink message object to the vehicle (framed with our ids)."""
        self._send(msg)

    def heartbeat(self, force: bool = False) -> None:
        """Send our GCS HEARTBEAT once a wall second (the autopilot's link-loss timer)."""
        now = time.monotonic()
        if force or now - self._last_hb_wall >= 1.0:
            self._send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
            self._last_hb_wall = now

    def wait_heartbeat(self, timeout_s: float, abort: Callable[[], str | None] | None = None) -> None:
        """Wait for the autopilot's HEARTBEAT; :class:`GroundError` after ``timeout_s`` wall s.

        ``abort`` (optional) is polled while waiting; a string it returns ends the wait
        with that reason (a spawned emulator that exited).
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            reason = abort() if abort is not None else None
            if reason:
                raise GroundError(reason)
            self.heartbeat()
            msgs = self._next_messages()
            if msgs is None:
                self.conn.select(0.2)
                continue
            for i, msg in enumerate(msgs):
                if (msg.get_type() == "HEARTBEAT" and msg.type != mav.MAV_TYPE_GCS
                        and self._wanted_system in (None, msg.get_srcSystem())):
                    self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
                    for rest in msgs[i:]:  # the vehicle's messages that came with its heartbeat
                        self._handle(rest)
                    return
        whose = "" if self._wanted_system is None else f" from system {self._wanted_system}"
        raise GroundError(f"no heartbeat{whose} on {self.url} within {timeout_s:g} s")

    def wait(self, predicate: Callable[[], bool], *, wall_timeout_s: float, what: str) -> None:
        """Pump until ``predicate()`` holds; :class:`GroundError` naming ``what`` on timeout."""
        deadline = time.monotonic() + wall_timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise GroundError(f"timed out waiting for {what}")
            self.pump(0.01)

    def wait_sim(self, seconds: float, *, wall_timeout_s: float) -> None:
        """Pump until the vehicle's clock has advanced ``seconds``."""
        start = self.t.sim_s
        self.wait(lambda: self.t.sim_s - start >= seconds, wall_timeout_s=wall_timeout_s,
                  what=f"{seconds:g} s of vehicle time")

    # ---------------------------------------------------------------- commands
    def command(self, command: int, *params: float, attempts: int = COMMAND_ATTEMPTS,
                done: Callable[[], bool] | None = None, timeout_s: float | None = None,
                resend_after_heartbeat: bool = False) -> int:
        """COMMAND_LONG and its ACK (MAV_RESULT), retried as MAVLink's command protocol says.

        Each attempt waits :func:`attempt_timeout_s` for the COMMAND_ACK; without one the
        command is sent again with ``confirmation`` one higher, up to ``attempts`` sends.
        MAV_RESULT_IN_PROGRESS keeps waiting without resending. ``done`` (optional) tells
        from telemetry whether the command already took effect (the vehicle is armed, in
        the mode asked for...): an attempt whose ACK was lost then counts as ACCEPTED
        instead of sending the command once more. With ``resend_after_heartbeat``
        (for a command that is not idempotent, such as a take-off, which climbs again
        from where it is), a retry also waits for a HEARTBEAT sent after the previous
        attempt arrived (up to :data:`HEARTBEAT_WAIT_S`), so ``done`` judges the state
        the command left. ``timeout_s`` (optional) bounds the whole exchange in wall
        seconds.

        Raises
        ------
        GroundError
            No ACK after ``attempts`` sends.
        """
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.catch_up()
        end = math.inf if timeout_s is None else time.monotonic() + timeout_s
        tries = 0
        for confirmation in range(attempts):
            if time.monotonic() >= end:
                break
            if done is not None and done():
                return mav.MAV_RESULT_ACCEPTED
            tries += 1
            self._acks.pop(command, None)
            self._send(mav.MAVLink_command_long_message(self.target_system, self.target_component, command,
                                                        min(confirmation, 255), *p))
            self.stats.commands_sent += 1
            self.stats.command_retries += confirmation > 0
            sent = time.monotonic()
            deadline = min(sent + attempt_timeout_s(confirmation), end)
            heartbeats = self.t.heartbeats
            while True:
                now = time.monotonic()
                if now >= deadline and (not resend_after_heartbeat or self.t.heartbeats > heartbeats + 1
                                        or now >= min(sent + HEARTBEAT_WAIT_S, end)):
                    break
                self.pump(0.005)
                if command in self._acks:
                    result = self._acks.pop(command)
                    if result != mav.MAV_RESULT_IN_PROGRESS:
                        return result
                    deadline = time.monotonic() + attempt_timeout_s(confirmation)
                if done is not None and done():
                    return mav.MAV_RESULT_ACCEPTED
        raise GroundError(f"no COMMAND_ACK for command {command} after {tries} tries")

    def require(self, command: int, *params: float, what: str, done: Callable[[], bool] | None = None,
                resend_after_heartbeat: bool = False) -> None:
        """:meth:`command` that must be ACCEPTED (or ``done``, see there)."""
        result = self.command(command, *params, done=done, resend_after_heartbeat=resend_after_heartbeat)
        if result != mav.MAV_RESULT_ACCEPTED:
            raise self.refused(what, result)

    def refused(self, what: str, result: int) -> GroundError:
        """The error of a command refused with MAV_RESULT ``result`` (with the latest STATUSTEXT)."""
        return GroundError(f"{what} refused: MAV_RESULT {result}{self._last_statustext()}")

    def _last_statustext(self) -> str:
        """`` (TEXT)`` of the latest STATUSTEXT, "" if none came."""
        return f" ({self.t.statustext[-1]})" if self.t.statustext else ""

    def set_mode(self, main: int, sub: int, what: str) -> None:
        """PX4 mode by DO_SET_MODE, confirmed by the HEARTBEAT (a lost ACK is fine if it shows the mode)."""
        want = custom_mode((main, sub))
        self.require(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub, what=what,
                     done=lambda: self.t.custom_mode == want)
        self.wait(lambda: self.t.custom_mode == want, wall_timeout_s=HEARTBEAT_WAIT_S, what=f"mode {what}")

    def set_interval(self, msg_id: int, rate_hz: float) -> None:
        """SET_MESSAGE_INTERVAL (ACK checked)."""
        self.require(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / rate_hz, what=f"stream {msg_id} rate")

    # ---------------------------------------------------------------- parameters
    def get_param(self, name: str, attempts: int = PARAM_ATTEMPTS) -> tuple[float, int]:
        """(wire value, MAV_PARAM_TYPE) of a parameter (PARAM_REQUEST_READ, retried)."""
        self.catch_up()
        for attempt in range(attempts):
            self._params.pop(name, None)
            self._send(mav.MAVLink_param_request_read_message(self.target_system, self.target_component,
                                                              name.encode(), -1))
            self.stats.param_requests += 1
            deadline = time.monotonic() + attempt_timeout_s(attempt)
            while time.monotonic() < deadline:
                self.pump(0.005)
                if name in self._params:
                    value = self._params[name]
                    self._types[name] = value[1]
                    return value
        raise GroundError(f"parameter {name} not answered after {attempts} tries")

    def get_number(self, name: str) -> float:
        """A parameter as a number (INT32 decoded bytewise, PX4 style)."""
        value, kind = self.get_param(name)
        return _number(value, kind)

    def set_number(self, name: str, number: float, attempts: int = PARAM_ATTEMPTS) -> None:
        """Set a parameter (its own type), verified by the PARAM_VALUE echo.

        PARAM_SET is sent again until an echo carries ``number`` (as MAVSDK does on a
        mismatch): a lost PARAM_SET or a lost echo costs an attempt, up to ``attempts``
        sends. An echo with another value is the vehicle's refusal (it answers with the
        value it kept) only when :data:`PARAM_MISMATCHES` echoes in a row say so: one
        could be a stale answer to an earlier request.

        Raises
        ------
        GroundError
            Refused, or no matching echo after ``attempts`` sends.
        """
        kind = self._types.get(name)
        if kind is None:
            kind = self.get_param(name)[1]
        wire = int32_to_wire(int(number)) if kind == mav.MAV_PARAM_TYPE_INT32 else float(number)
        self.catch_up()
        mismatches = 0
        got: float | None = None
        for attempt in range(attempts):
            self._params.pop(name, None)
            self._send(mav.MAVLink_param_set_message(self.target_system, self.target_component, name.encode(),
                                                     wire, kind))
            self.stats.param_sets += 1
            self.stats.param_retries += attempt > 0
            deadline = time.monotonic() + attempt_timeout_s(attempt)
            while time.monotonic() < deadline and name not in self._params:
                self.pump(0.005)
            if name not in self._params:
                continue
            got = _number(*self._params[name])
            if math.isclose(got, number, rel_tol=1e-6, abs_tol=1e-9):
                return
            mismatches += 1
            if mismatches >= PARAM_MISMATCHES:
                break
        if got is None:
            raise GroundError(f"{name} = {number:g}: no PARAM_VALUE after {attempts} tries")
        raise GroundError(f"{name} = {number:g} refused, still {got:g}{self._last_statustext()}")

    # ---------------------------------------------------------------- setpoints
    def send_attitude(self, roll: float, pitch: float, yaw: float) -> None:
        """Offboard attitude setpoint, FRD Euler angles in rad."""
        q = quaternion_from_euler(roll, pitch, yaw)
        self._send(mav.MAVLink_set_attitude_target_message(
            int(self.t.sim_s * 1000) & 0xFFFFFFFF, self.target_system, self.target_component,
            ATTITUDE_ONLY_MASK, list(q), 0.0, 0.0, 0.0, 0.0))

    def send_z(self, z_up_m: float) -> None:
        """Offboard altitude setpoint, m up (sent as NED z = −z_up)."""
        self._send(mav.MAVLink_set_position_target_local_ned_message(
            int(self.t.sim_s * 1000) & 0xFFFFFFFF, self.target_system, self.target_component,
            mav.MAV_FRAME_LOCAL_NED, Z_ONLY_MASK, 0.0, 0.0, -z_up_m, 0, 0, 0, 0, 0, 0, 0, 0))
