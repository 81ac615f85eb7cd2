"""The MAVLink 2 bridge: ground-station messages in, firmware calls and telemetry out.

:class:`MavlinkBridge` sits between :class:`fcu.firmware.Firmware` and any number of
:class:`~mavlink_bridge.transport.Link` s. The loop calls two methods each tick, both
bounded and non-blocking (``fcu.emulator`` order: ``poll``, firmware tick, ``publish``):

* :meth:`MavlinkBridge.poll` asks the OS once which links have input (one
  ``poll(2)`` over every socket, so an idle tick costs one syscall however many links
  there are), reads at most ``recv_batch`` datagrams per ready link within the input
  budget (below), parses them (:func:`~mavlink_bridge.codec.parse_datagram`), and
  dispatches each message to its handler in :data:`ACCEPTED`. Replies go to the link
  and address the request came from, with ``target_system``/``target_component`` set
  to its sender.
* :meth:`MavlinkBridge.publish` sends the streams of
  :data:`mavlink_bridge.telemetry.STREAMS` that are due by simulated time, pending
  one-shot replies, the next batch of a parameter list or of a log download
  (:mod:`mavlink_bridge.logs`), and STATUSTEXT for the firmware's events.

The bridge hands the due streams with their input (the sanitised snapshot, mode,
state, home), and every other message packed once (:class:`~mavlink_bridge.codec.Prepared`),
to its :class:`~mavlink_bridge.outbound.Outbound`, which packs the streams, frames
every message per link and sends it. Broadcasts (telemetry, STATUSTEXT) are **packetised** as
ArduPilot's UDP links do: the frames one :meth:`~MavlinkBridge.poll` or
:meth:`~MavlinkBridge.publish` call broadcasts go out together, several whole frames
per datagram (at most :data:`~mavlink_bridge.outbound.DATAGRAM_BUDGET` bytes, never
splitting a frame). This cuts the ``sendto`` calls per simulated second by ~3x at the
default rates. Directed replies go out at once, one frame per datagram, after the
link's queued broadcasts (frames leave a link in sequence order). The default
outbound (:class:`~mavlink_bridge.outbound.InlineOutbound`) sends from this process;
``fcu`` passes :class:`~mavlink_bridge.offload.OffloadedOutbound`, which does all of
that in a child process, off the control loop's core.

Identity (``docs/mavlink.md``): a PX4 quadrotor, MAVLink 2 only (the messages of
:mod:`mavlink_bridge.codec`). Each link has its own sequence counter.

Signing (:mod:`mavlink_bridge.signing`): every parsed frame is judged by the bridge's
:class:`~mavlink_bridge.signing.SigningSession` before anything acts on it or learns its
sender; refused frames are counted by reason (``unsigned``, ``bad_signature``,
``signed_no_key``, ``replayed``, ``stale_timestamp``) with at most one STATUSTEXT per
reason per :data:`REFUSAL_TEXT_INTERVAL_S`. SETUP_SIGNING installs a new key where the
session allows it, and the outbound signs with it from then on.

Telemetry log: when the outbound records a tlog (:attr:`~mavlink_bridge.outbound.Outbound.recording`,
``fcu --log DIR``), every received frame that passed the signing check is handed to it
(:meth:`~mavlink_bridge.outbound.Outbound.received`) before it is acted on, so the log
holds a request before its reply; garbage, bad checksums, unknown ids and refused frames
are not logged.

Peers and senders: a link learns a sender as a telemetry peer only from a datagram
with a valid frame (:meth:`~mavlink_bridge.transport.Link.learn_peer`; see
:mod:`mavlink_bridge.transport` for why a live ground station is never evicted).
Messages that act on the vehicle (:attr:`Accepted.controls`) from our own system id
are refused and counted (``own_sysid``), as PX4 and ArduPilot ignore traffic claiming
to be themselves. Only a ground station's HEARTBEAT (type GCS, from ``MAV_GCS_SYSID``
when that parameter is not 0, as ArduPilot's ``SYSID_MYGCS``) resets the firmware's
data-link-loss timer.

Input budget: a flood must not stop the loop. Each :meth:`~MavlinkBridge.poll` reads
and handles input for at most ``input_budget_s`` of wall time (default
:data:`INPUT_BUDGET_S`, shared among the ready links; checked every few datagrams, so
it can be overrun by one small batch; a tenth of it while a paced loop catches up after
falling behind wall time, so the ticks it owes come first); what is left stays in the
socket, whose buffer the kernel drops when full. A link whose share ran out is
**shedding** until a poll empties it: it then reads up to :data:`SHED_READ` datagrams
per poll, parses at most :data:`PEER_QUOTA` from each known peer and
:data:`STRANGER_QUOTA` from unknown senders in all (so a new ground station can still
join); a known peer's datagrams beyond its quota wait for the next polls (up to
:data:`DEFER_MAX` a link, so a ground station's burst is delayed, not lost), and the
rest are dropped unparsed (``shed``). Reading a datagram costs ~1 µs, parsing one
8–15 µs, so a shedding link empties its socket at ~200 k datagrams/s or more while a
ground station's own commands are parsed first. Shed datagrams and the kernel's drops
(:attr:`~mavlink_bridge.transport.LinkStats.kernel_drops`) are reported as one
STATUSTEXT warning and log line when shedding starts and then at most once per
:data:`SHED_REPORT_S` while it lasts.

Robustness: garbage, bad CRCs, truncated frames and unknown ids are dropped and
counted (a datagram that ends inside a frame drops the partial frame: UDP datagrams
carry whole frames); messages for other systems are ignored; no input raises out of
:meth:`MavlinkBridge.poll` — a handler exception is a bug, logged with its
traceback and counted in ``handler_errors``. Every refusal is counted by reason
(:meth:`MavlinkBridge.stats`); refusals of streamed setpoints send at most one
STATUSTEXT per reason per :data:`REFUSAL_TEXT_INTERVAL_S` of simulated time.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import select
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from fcu.events import Severity
from fcu.modes import CommandResult, FlightMode
from fcu.setpoints import Target
from fcu.telemetry import Snapshot
from mavlink_bridge.codec import Prepared, mav, parse_datagram, raw_frame
from mavlink_bridge.commands import CommandOutcome, CommandRequest, Followup, handle_command
from mavlink_bridge.interfaces import FirmwareLike, LogSource
from mavlink_bridge.logs import LOG_BATCH, LogServer
from mavlink_bridge.mission import Answer, MissionServer, WireItem, mission_current_values
from mavlink_bridge.outbound import InlineOutbound, Outbound
from mavlink_bridge.params import PARAM_BATCH, ParamServer
from mavlink_bridge.scheduler import OFF, StreamRate, StreamScheduler
from mavlink_bridge.setpoints import (
    ATTITUDE_MESSAGE,
    GLOBAL_MESSAGE,
    LOCAL_MESSAGE,
    Pose,
    Refusal,
    attitude_target,
    given_fields,
    global_int_target,
    local_ned_target,
    sticks,
)
from mavlink_bridge.signing import SigningSession, Verdict
from mavlink_bridge.stats import BridgeStats, Tally
from mavlink_bridge.statustext import statustext_messages
from mavlink_bridge.telemetry import (
    PACKER_COUNTS,
    PID_MASK_ALL,
    PID_MASK_PARAM,
    SENSOR_BITS,
    STREAMS,
    STREAMS_BY_ID,
    StreamPacker,
    TelemetryInput,
    sanitize_snapshot,
)
from mavlink_bridge.transport import RECV_BATCH, Addr, Link
from plant.errors import ConfigError

logger = logging.getLogger(__name__)

#: PX4 SITL's default home (Zurich): QGroundControl ignores lat = lon = 0.
DEFAULT_HOME: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
#: AUTOPILOT_VERSION capabilities; not FTP, MISSION_FENCE or MISSION_RALLY.
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
#: Messages other than the streams that REQUEST_MESSAGE can ask for.
ONE_SHOT_MESSAGES: Mapping[int, str] = MappingProxyType({
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: "AUTOPILOT_VERSION",
    mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL: "MESSAGE_INTERVAL",
})
#: STATUSTEXT messages (chunks) sent per poll/publish call; the rest wait.
TEXT_BATCH = 16
#: Least simulated time between two STATUSTEXTs for the same streamed-setpoint refusal, s.
REFUSAL_TEXT_INTERVAL_S = 1.0
#: FTP opcodes and the NAK we send.
FTP_ACK, FTP_NAK, FTP_ERR_FILE_NOT_FOUND = 128, 129, 10
#: Incoming messages of these types are replies or telemetry from other nodes: not counted as ignored.
_QUIET = frozenset({"COMMAND_ACK", "RADIO_STATUS"})
#: The STATUSTEXT for each refused signing verdict.
_SIGNING_TEXTS: Mapping[Verdict, str] = MappingProxyType({
    Verdict.UNSIGNED: "Signing: unsigned message refused (this link requires signing)",
    Verdict.BAD_SIGNATURE: "Signing: message with a wrong signature refused",
    Verdict.NO_KEY: "Signing: signed message refused (no signing key set)",
    Verdict.REPLAYED: "Signing: replayed message refused (timestamp not newer)",
    Verdict.STALE: "Signing: message refused (timestamp too old)",
})
#: Wall time per :meth:`MavlinkBridge.poll` for reading and handling input, s (a third
#: of a 1 kHz tick: the tick itself and telemetry need most of the rest).
INPUT_BUDGET_S = 0.5e-3
#: Datagrams read per ``recv`` call between two checks of the budget (normal, shedding).
CHECK_EVERY = 8
SHED_CHECK_EVERY = 32
#: A shedding link: datagrams read per poll, parsed per known peer, parsed from strangers.
SHED_READ = 1024
PEER_QUOTA = 8
STRANGER_QUOTA = 2
#: Datagrams from known peers beyond their quota kept per link for the next polls (more are shed).
DEFER_MAX = 128
#: Least simulated time between two reports of shed input, s.
SHED_REPORT_S = 5.0
#: A paced loop this far behind wall time (s) is catching up: input gets :data:`CATCH_UP_SHARE`
#: of its budget, so the ticks it owes run first. Beyond :data:`fcu.loop.MAX_BEHIND_TICKS`
#: (50 ms at 1 kHz) the loop re-anchors its schedule, and so does this estimate.
CATCH_UP_S = 2e-3
CATCH_UP_SHARE = 0.1
REANCHOR_S = 0.05
#: The parameter naming the one ground station whose HEARTBEAT keeps the link alive (0 = any).
GCS_SYSID_PARAM = "MAV_GCS_SYSID"
_MAGIC_V2, _MAGIC_V1 = 0xFD, 0xFE


@dataclass(frozen=True)
class Sender:
    """Where a message came from: the reply address.

    Attributes
    ----------
    link : int
        Index of the link in the bridge's list.
    addr : Addr
        Transport address of the sender.
    sysid, compid : int
        MAVLink system and component of the sender.
    """

    link: int
    addr: Addr
    sysid: int
    compid: int


def _flight_sw_version() -> int:
    """This package's version as MAVLink's ``major << 24 | minor << 16 | patch << 8 | 255``."""
    # Imported on use: importlib.metadata costs ~20 ms, which the send process (importing
    # this package, not making a bridge) need not pay before its first frame.
    from importlib import metadata

    try:
        parts = [int(p) for p in metadata.version("fcu-emulator").split(".")[:3]]
    except (metadata.PackageNotFoundError, ValueError):
        parts = [0, 0, 0]
    major, minor, patch = ([*parts, 0, 0, 0])[:3]
    return ((major & 0xFF) << 24) | ((minor & 0xFF) << 16) | ((patch & 0xFF) << 8) | 0xFF


class MavlinkBridge:
    """MAVLink 2 between one firmware and its links (see the module docstring).

    Parameters
    ----------
    firmware : FirmwareLike
        The autopilot (:class:`fcu.firmware.Firmware`); the parameter protocol reads
        its table and the values in force from it, and sets values through it.
    links : iterable of Link
        Transports (:class:`~mavlink_bridge.transport.UdpLink`, or
        :class:`~mavlink_bridge.transport.MemoryLink` in tests). The bridge owns them:
        :meth:`close` closes them.
    sysid, compid : int
        Our MAVLink system and component id (1, 1 = MAV_COMP_ID_AUTOPILOT1).
    home : tuple of float
        ``(lat_deg, lon_deg, alt_m)`` AMSL of the local origin (default
        :data:`DEFAULT_HOME`).
    loop_rate_hz : float
        The loop rate, Hz: the fastest any stream can go.
    recv_batch : int
        Datagrams read per link per :meth:`poll`.
    param_batch : int
        PARAM_VALUEs sent per :meth:`publish` while a list is requested.
    logs : LogSource, optional
        The vehicle's logs for the log protocol (:mod:`mavlink_bridge.logs`;
        ``fcu`` passes its :class:`fcu.recorder.LoopRecorder`); None: no logs.
    log_batch : int
        LOG_ENTRY / LOG_DATA messages sent per link service while a download runs.
    outbound : callable
        ``(links, sysid, compid) -> Outbound``: frames and sends (default
        :class:`~mavlink_bridge.outbound.InlineOutbound`, in this process).
    input_budget_s : float or None
        Wall time per :meth:`poll` for input, s (see the module docstring); None = no
        time limit (deterministic tests: the work done then depends on the input only).
    clock : callable
        Wall clock for the input budget, s (``time.perf_counter``, the loop's clock).
    speedup : float or None
        The paced loop's simulated seconds per wall second
        (:attr:`fcu.loop.LoopConfig.speedup`): with it, a poll of a loop that is behind
        wall time (catching up after a stall) gets a tenth of the budget. None (lockstep
        or unknown): always the whole budget.
    signing : SigningSession or None
        Per-link signing rules and key (:mod:`mavlink_bridge.signing`); None: no key and
        no link requiring signing (unsigned frames are accepted, signed ones refused:
        there is no key to check them).
    """

    def __init__(self, firmware: FirmwareLike, links: Iterable[Link], *, sysid: int = 1, compid: int = 1,
                 home: tuple[float, float, float] = DEFAULT_HOME, loop_rate_hz: float,
                 recv_batch: int = RECV_BATCH, param_batch: int = PARAM_BATCH,
                 logs: LogSource | None = None, log_batch: int = LOG_BATCH,
                 outbound: Callable[[tuple[Link, ...], int, int], Outbound] = InlineOutbound,
                 input_budget_s: float | None = INPUT_BUDGET_S,
                 clock: Callable[[], float] = time.perf_counter, speedup: float | None = None,
                 signing: SigningSession | None = None) -> None:
        if not (1 <= sysid <= 255 and 1 <= compid <= 255):
            raise ConfigError(f"sysid and compid must be 1..255, got {sysid}, {compid}")
        if len(home) != 3 or not all(math.isfinite(v) for v in home) or not (
                -90.0 <= home[0] <= 90.0 and -180.0 <= home[1] <= 180.0):
            raise ConfigError(f"home must be finite (lat -90..90, lon -180..180, alt m), got {home!r}")
        self._firmware = firmware
        self._home = (float(home[0]), float(home[1]), float(home[2]))
        self.sysid, self.compid = sysid, compid
        self.links: tuple[Link, ...] = tuple(links)
        self._packer = StreamPacker(sysid, compid)  # one-shot messages (the outbound packs the streams)
        # One poll(2) set over every link with a descriptor; the others are read every poll.
        self._poller = select.poll()
        self._fd_link: dict[int, int] = {}
        self._unpolled: list[int] = []
        for i, link in enumerate(self.links):
            fd = link.fileno()
            if fd is None:
                self._unpolled.append(i)
            else:
                self._poller.register(fd, select.POLLIN)
                self._fd_link[fd] = i
        self._recv_batch = max(1, int(recv_batch))
        if input_budget_s is not None and not (math.isfinite(input_budget_s) and input_budget_s > 0):
            raise ConfigError(f"input_budget_s must be a positive number of seconds or None, "
                              f"got {input_budget_s!r}")
        self._budget_s = input_budget_s
        self._clock = clock
        if speedup is not None and not (math.isfinite(speedup) and speedup > 0):
            raise ConfigError(f"speedup must be a positive number or None, got {speedup!r}")
        self._speedup = speedup
        self._anchor: tuple[float, float] | None = None  # (wall s, simulated s) of an on-time poll
        self._shedding = [False] * len(self.links)
        self._deferred: list[deque[tuple[bytes, Addr]]] = [deque() for _ in self.links]
        self._first_link = 0  # the ready links take turns at going first
        self._shed_report_s: float | None = None  # when shedding was last reported (simulated s)
        self._shed_window_s = 0.0  # start of the losses the next report counts (simulated s)
        self._shed_reported = 0  # shed + kernel drops before that window
        self._tally = Tally()
        self._scheduler = StreamScheduler((StreamRate(s.msg_id, s.default_rate_hz) for s in STREAMS),
                                          loop_rate_hz)
        self._params: ParamServer[Sender] = ParamServer(firmware, param_batch)
        self._logs: LogServer[Sender] = LogServer(logs, log_batch)
        # Retries and timeouts by wall time: the client's clock (see mavlink_bridge.mission).
        self._mission: MissionServer[Sender] = MissionServer(firmware, self._home, clock)
        # The snapshot's mission_reached and mission_current last reported.
        self._reached, self._flown = -1, 0
        self._source: Callable[[], Snapshot] | None = None
        self._raw: Snapshot | None = None  # the snapshot _clean was made from
        self._pid_params: object = None  # the parameter values _pid_mask_value was read from
        self._pid_mask_value = 0
        self._clean: Snapshot | None = None
        #: The loop may skip :meth:`publish` before this simulated time (s) when it is not
        #: flushing and the firmware has no new events: nothing is due or queued until then.
        self.next_publish_s = -math.inf
        self._pending: deque[tuple[Followup, Sender]] = deque(maxlen=64)
        self._texts: deque[tuple[int, str]] = deque(maxlen=64)
        #: An injected link fault has the link down (:meth:`_link_fault`): nothing in, nothing out.
        self._link_down = False
        self._text_id = 0
        self._text_times: dict[str, float] = {}
        self._now_s = 0.0
        self._flight_sw_version = _flight_sw_version()
        self._signing = signing if signing is not None else SigningSession.unsigned(len(self.links))
        if len(self._signing.required) != len(self.links):
            raise ConfigError(f"signing: rules for {len(self._signing.required)} links, "
                              f"but there are {len(self.links)}")
        self._frame_signed = False  # the frame being handled was validly signed (SETUP_SIGNING)
        # Built last: an offloaded outbound starts a process, which a later error would leak.
        self._out: Outbound = outbound(self.links, sysid, compid)
        if self._signing.key is not None:
            self._out.set_signing(self._signing.key, self._signing.clock.now())

    # ------------------------------------------------------------------ properties
    @property
    def firmware(self) -> FirmwareLike:
        """The firmware this bridge drives."""
        return self._firmware

    @property
    def home(self) -> tuple[float, float, float]:
        """``(lat_deg, lon_deg, alt_m)`` of the local origin."""
        return self._home

    def stats(self) -> BridgeStats:
        """A frozen snapshot of every counter (see :class:`~mavlink_bridge.stats.BridgeStats`)."""
        snap = self._tally.snapshot(self._out.link_stats())
        out = self._out.counters()  # the streams are packed (and counted) by the outbound
        counts = {k: getattr(snap, k) + self._packer.counts[k] + out[k] for k in PACKER_COUNTS}
        return dataclasses.replace(snap, backlog_dropped=snap.backlog_dropped + self._out.dropped, **counts)

    def interval_us(self, msg_id: int) -> int:
        """A stream's interval now in force, µs (−1 off, 0 if ``msg_id`` is not a stream)."""
        return self._scheduler.interval_us(msg_id) if msg_id in self._scheduler else 0

    def close(self) -> None:
        """Send what is queued, stop the outbound (its process, if any) and close every link."""
        self._out.close()

    # ------------------------------------------------------------------ loop entry points
    def poll(self, now_s: float) -> None:
        """Handle pending input (bounded: ``recv_batch`` datagrams per link and the input
        budget, see the module docstring); never blocks or raises.

        Parameters
        ----------
        now_s : float
            Simulated time, s (TIMESYNC replies and refusal-text throttling use it).
        """
        self._now_s = now_s
        down = self._link_fault(now_s)
        ready = self._unpolled
        if self._fd_link:
            events = self._poller.poll(0)
            if events:
                fd_link = self._fd_link
                ready = sorted({*ready, *(fd_link[fd] for fd, _ in events if fd in fd_link)})
        if ready:
            self._read(ready)
        if down:  # what arrived was read and dropped; nothing goes out
            self._plan_next_publish()
            return
        if self._mission.busy:  # re-ask for a lost mission item (wall-time retries)
            self._answer_mission(self._mission.pump())
        self._flush_texts()
        if self._out.queued:
            self._out.flush()
        self._plan_next_publish()

    def publish(self, snapshot: Snapshot | Callable[[], Snapshot], now_s: float, *,
                flush: bool = True) -> None:
        """Send what is due at simulated time ``now_s`` (see the module docstring).

        Parameters
        ----------
        snapshot : Snapshot or callable returning one
            The state after the last tick (paper frame). A callable
            (:class:`fcu.emulator.Emulator` passes one) is called only when something
            needs the state, and may be called again until the next ``publish`` (a
            REQUEST_MESSAGE or LOCAL_OFFSET_NED setpoint during the next :meth:`poll`).
            Non-finite values are replaced by 0 and counted (``nonfinite_sanitized``).
        now_s : float
            Simulated time, s: the stream schedule's clock.
        flush : bool
            Send the queued broadcasts now (default). False lets a lockstep loop gather
            several ticks' telemetry into fewer datagrams (:attr:`fcu.loop.LoopConfig.io_every`);
            the next flushing publish or :meth:`poll` sends them.
        """
        self._now_s = now_s
        self._source = snapshot if callable(snapshot) else (lambda: snapshot)
        due = self._scheduler.due(now_s)
        if self._link_fault(now_s):  # the streams due are lost; events and replies wait for the link
            self._plan_next_publish()
            return
        if due and self.links:
            self._out.broadcast_streams(due, self._telemetry_input(self._current()))
        if self.links and (due or self._firmware.has_events):
            # The firmware reports each item reached as an event too: a publish for that
            # tick sees it, so no item reached between two stream instants goes unsaid.
            self._report_mission_progress()
        if self._pending or self._params.busy or self._texts or self._firmware.has_events:
            while self._pending:
                followup, sender = self._pending.popleft()
                self._send_followup(followup, sender)
            if self._params.busy:
                for dest, msg in self._params.pump():
                    self._send_to(dest, msg)
            if self._texts or self._firmware.has_events:
                self._flush_texts()
        if flush and self._logs.busy:  # once per link service, so a download never floods the loop
            for dest, prepared in self._logs.pump():
                self._out.send_to(dest.link, dest.addr, prepared)
                self._tally.add("sent")
        if flush and self._out.queued:
            self._out.flush()
        self._plan_next_publish()

    def _current(self) -> Snapshot:
        """The sanitised state after the last tick (sanitised once per snapshot); needs a publish first."""
        assert self._source is not None
        raw = self._source()
        if raw is not self._raw or self._clean is None:
            clean, bad = sanitize_snapshot(raw)
            if bad:
                self._tally.add("nonfinite_sanitized", bad)
            self._raw, self._clean = raw, clean
        return self._clean

    def _plan_next_publish(self) -> None:
        """Set :attr:`next_publish_s`: now if work is queued, else when the next stream is due."""
        if self._pending or self._params.busy or self._texts:
            self.next_publish_s = -math.inf
        else:
            # 1 µs early: the scheduler rounds the publish time to whole µs.
            self.next_publish_s = (self._scheduler.next_due_us - 1.0) / 1e6

    # ------------------------------------------------------------------ receiving
    def _read(self, ready: list[int]) -> None:
        """Read and handle the ready links' input within the budget (see the module docstring)."""
        clock = self._clock
        budget = self._budget_s
        t0 = clock()
        if budget is not None and self._speedup is not None and self._behind_s(t0) > CATCH_UP_S:
            budget *= CATCH_UP_SHARE
        n = len(ready)
        first = self._first_link % n
        self._first_link += 1
        for j in range(n):
            i = ready[(first + j) % n]
            # Each link's share ends at its fraction of the budget: time a link leaves unused
            # passes to the next one.
            deadline = math.inf if budget is None else t0 + budget * (j + 1) / n
            if self._shedding[i] or self._deferred[i]:
                self._read_shedding(i, deadline)
            else:
                self._read_normal(i, deadline)
        if self._shed_report_s is not None:
            self._report_shedding()

    def _behind_s(self, wall_s: float) -> float:
        """How far this poll is behind its paced wall time, s, from an earlier on-time poll."""
        assert self._speedup is not None
        if self._anchor is not None:
            wall0, sim0 = self._anchor
            behind = (wall_s - wall0) - (self._now_s - sim0) / self._speedup
            if 0.0 <= behind <= REANCHOR_S:
                return behind
        # The first poll, one earlier than the anchor says (the anchor was late), or after the
        # loop re-anchored its own schedule: this poll is the reference now.
        self._anchor = (wall_s, self._now_s)
        return 0.0

    def _read_normal(self, i: int, deadline: float) -> None:
        link, clock = self.links[i], self._clock
        left = self._recv_batch
        while left > 0:
            batch = link.recv(min(left, CHECK_EVERY))
            for data, addr in batch:
                self._on_datagram(i, data, addr)
            left -= len(batch)
            if len(batch) < CHECK_EVERY:
                return  # the link is empty
            if clock() > deadline:
                self._start_shedding(i)
                return

    def _read_shedding(self, i: int, deadline: float) -> None:
        link, clock = self.links[i], self._clock
        knows = link.knows_peer
        per_peer: dict[Addr, int] = {}
        deferred = self._deferred[i]
        # First what known peers sent beyond their quota in earlier polls, in the order sent.
        for _ in range(len(deferred)):
            data, addr = deferred.popleft()
            count = per_peer.get(addr, 0)
            if count < PEER_QUOTA:
                per_peer[addr] = count + 1
                self._on_datagram(i, data, addr)
            else:
                deferred.append((data, addr))
        strangers = 0
        shed = 0
        left = max(SHED_READ, self._recv_batch)
        try:
            while left > 0:
                batch = link.recv(min(left, SHED_CHECK_EVERY))
                for data, addr in batch:
                    if knows(addr):
                        count = per_peer.get(addr, 0)
                        if count < PEER_QUOTA:
                            per_peer[addr] = count + 1
                            self._on_datagram(i, data, addr)
                            continue
                        if len(deferred) < DEFER_MAX:  # a peer's burst waits for the next polls
                            per_peer[addr] = count + 1
                            deferred.append((data, addr))
                            continue
                    elif strangers < STRANGER_QUOTA:
                        strangers += 1
                        self._on_datagram(i, data, addr)
                        continue
                    shed += 1
                left -= len(batch)
                if len(batch) < SHED_CHECK_EVERY:
                    self._shedding[i] = False  # emptied within its share: the flood is over
                    return
                if clock() > deadline:
                    return
        finally:
            self._tally.add("shed", shed)

    def _start_shedding(self, i: int) -> None:
        self._shedding[i] = True
        if self._shed_report_s is None:  # a new flood: report as soon as something is dropped
            self._shed_report_s = -math.inf
            self._shed_window_s = self._now_s
            self._shed_reported = self._tally.counts["shed"] + self._kernel_drops()

    def _kernel_drops(self) -> int:
        """Datagrams the kernel has dropped on every link so far."""
        return sum(link.stats().kernel_drops for link in self.links)

    def _report_shedding(self) -> None:
        """While input is shed: one STATUSTEXT and log line at most every :data:`SHED_REPORT_S`."""
        assert self._shed_report_s is not None
        if self._now_s - self._shed_report_s < SHED_REPORT_S:
            return
        shed = self._tally.counts["shed"]
        kernel = self._kernel_drops()
        lost = shed + kernel - self._shed_reported
        if lost == 0:
            if not any(self._shedding) and self._now_s - self._shed_window_s >= SHED_REPORT_S:
                self._shed_report_s = None  # nothing lost for a while, no link over budget: over
                logger.info("input flood over: %d datagrams shed, %d dropped by the kernel since start",
                            shed, kernel)
            return
        text = f"Input flood: {lost} datagrams dropped in {self._now_s - self._shed_window_s:.1f} s"
        self._shed_report_s = self._shed_window_s = self._now_s
        self._shed_reported = shed + kernel
        logger.warning("%s (since start: %d shed unread, %d dropped by the kernel)", text, shed, kernel)
        self._text(Severity.WARNING, text)

    def _authentic(self, i: int, msg: mav.MAVLink_message) -> bool:
        """True if ``msg`` may be acted on and its sender learned on link ``i``.

        The signing session judges the frame (:meth:`~mavlink_bridge.signing.SigningSession.check`);
        a refusal is counted by its reason.
        """
        verdict = self._signing.check(i, raw_frame(msg))
        self._frame_signed = verdict is Verdict.SIGNED
        if verdict.accepted:
            return True
        self._refuse(verdict.value, _SIGNING_TEXTS[verdict], throttle=True)
        return False

    def _link_fault(self, now_s: float) -> bool:
        """Whether an injected link fault (``mavlink_signal``, :mod:`fcu.faults`) has the link down
        at ``now_s``, as the firmware's fault injector says; remembered for the receive path."""
        faults = getattr(self._firmware, "faults", None)
        down = bool(faults is not None and faults.link and faults.link_down(now_s))
        self._link_down = down
        return down

    def _on_datagram(self, i: int, data: bytes, addr: Addr) -> None:
        if self._link_down:  # an injected link fault: nothing comes in
            self._tally.refuse("link_fault")
            return
        if _MAGIC_V2 not in data and _MAGIC_V1 not in data:  # no frame can start: skip the parser
            if data:
                self._tally.add("garbage")
            return
        try:
            msgs, truncated = parse_datagram(data)
        except Exception:  # pymavlink raised despite robust mode: drop the datagram, count, log
            logger.warning("parser raised on a datagram from %s", addr, exc_info=True)
            self._tally.add("garbage")
            msgs, truncated = [], False
        if truncated:  # the datagram ended inside a frame
            self._tally.add("truncated")
        learned = False
        recording = self._out.recording
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self._tally.add("bad_crc" if "CRC" in str(getattr(msg, "reason", "")) else "garbage")
                continue
            if kind.startswith("UNKNOWN_"):
                self._tally.add("unknown_ids")
                continue
            if not self._authentic(i, msg):
                continue
            if recording:  # the tlog: every frame taken in, before the replies it causes
                self._out.received(i, raw_frame(msg))
            self._tally.add("parsed")
            sender = Sender(i, addr, msg.get_srcSystem(), msg.get_srcComponent())
            own = sender.sysid == self.sysid
            if not learned and not own:  # a valid frame from someone else: a peer
                learned = True
                self.links[i].learn_peer(addr)
            spec = _DISPATCH.get(msg.get_msgId())
            if spec is None:
                if kind not in _QUIET:
                    self._tally.add("ignored")
                continue
            if own and spec.controls:
                self._tally.refuse("own_sysid")
                continue
            try:
                spec.handle(self, msg, sender)
            except Exception:  # a bug in a handler must not stop the loop: count and log it
                logger.exception("handler for %s raised", kind)
                self._tally.add("handler_errors")

    def _for_us(self, target_system: int, target_component: int | None = None) -> bool:
        ok = target_system in (0, self.sysid) and (target_component is None
                                                   or target_component in (0, self.compid))
        if not ok:
            self._tally.add("not_for_us")
        return ok

    # ------------------------------------------------------------------ sending
    def _prepare(self, msg: mav.MAVLink_message) -> Prepared | None:
        """Pack ``msg`` once for any link (:meth:`StreamPacker.message`: sanitised, counted)."""
        return self._packer.message(msg)

    def _send_to(self, dest: Sender, msg: mav.MAVLink_message) -> None:
        prepared = self._prepare(msg)
        if prepared is not None:
            self._out.send_to(dest.link, dest.addr, prepared)
            self._tally.add("sent")

    def _broadcast(self, msg: mav.MAVLink_message) -> None:
        """Queue ``msg`` for every link; the next flush sends it (packetised)."""
        prepared = self._prepare(msg)
        if prepared is not None:
            self._broadcast_prepared(prepared)

    def _broadcast_prepared(self, prepared: Prepared) -> None:
        if self.links:
            self._out.broadcast(prepared)
            self._tally.add("sent")

    def _ack(self, sender: Sender, command: int, outcome: CommandOutcome) -> None:
        self._send_to(sender, mav.MAVLink_command_ack_message(command, outcome.result, 0, 0,
                                                              sender.sysid, sender.compid))

    # ------------------------------------------------------------------ STATUSTEXT
    def _text(self, severity: int, text: str) -> None:
        if len(self._texts) == self._texts.maxlen:
            self._tally.add("backlog_dropped")
        self._texts.append((severity, text))

    def _refuse(self, key: str, text: str = "", *, throttle: bool = False) -> None:
        """Count a refusal; queue ``text`` as STATUSTEXT (throttled per key if asked)."""
        self._tally.refuse(key)
        logger.info("refused (%s): %s", key, text)
        if not text:
            return
        if throttle:
            last = self._text_times.get(key)
            if last is not None and self._now_s - last < REFUSAL_TEXT_INTERVAL_S:
                return
            self._text_times[key] = self._now_s
        self._text(Severity.WARNING, text)

    def _flush_texts(self) -> None:
        if self._firmware.has_events:  # behind the texts already queued: in the order they happened
            for event in self._firmware.drain_events():
                self._text(event.severity, event.text)
        budget = TEXT_BATCH
        while budget > 0 and self._texts:
            severity, text = self._texts.popleft()
            self._text_id = self._text_id % 0xFFFF + 1
            for msg in statustext_messages(severity, text, self._text_id):
                self._broadcast(msg)
                budget -= 1

    # ------------------------------------------------------------------ replies
    def _telemetry_input(self, snap: Snapshot) -> TelemetryInput:
        omega_max = float(self._firmware.airframe.omega_max_radps)
        faults = getattr(self._firmware, "faults", None)
        lost = faults.lost if faults is not None else ()
        return TelemetryInput(snap, self._firmware.mode, self._firmware.state, self._home,
                              omega_max if math.isfinite(omega_max) else 0.0, self._mission.count,
                              self._mission.final, self._pid_mask(),
                              sum(SENSOR_BITS.get(int(u), 0) for u in lost) if lost else 0)

    def _pid_mask(self) -> int:
        """``GCS_PID_MASK`` (the axes PID_TUNING reports), 0 if the firmware has no such parameter;
        read again only when the parameter values are replaced (a change)."""
        params = self._firmware.params
        if params is not self._pid_params:
            try:
                self._pid_mask_value = int(params.get(PID_MASK_PARAM)) & PID_MASK_ALL
            except ConfigError:
                self._pid_mask_value = 0
            self._pid_params = params
        return self._pid_mask_value

    def can_send(self, msg_id: int) -> bool:
        """True if REQUEST_MESSAGE for ``msg_id`` is served (a stream or :data:`ONE_SHOT_MESSAGES`)."""
        return msg_id in STREAMS_BY_ID or msg_id in ONE_SHOT_MESSAGES

    def set_stream_interval(self, msg_id: int, interval_us: int) -> int | None:
        """Apply SET_MESSAGE_INTERVAL; the interval now in force (µs), or None if not a stream."""
        if msg_id not in self._scheduler:
            return None
        return self._scheduler.set_interval(msg_id, interval_us)

    def _autopilot_version(self) -> mav.MAVLink_message:
        return mav.MAVLink_autopilot_version_message(
            CAPABILITIES, self._flight_sw_version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)

    def _send_followup(self, followup: Followup, sender: Sender) -> None:
        msg_id = followup.msg_id
        msg: mav.MAVLink_message
        if msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            msg = self._autopilot_version()
        elif msg_id == mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            interval = self.interval_us(followup.arg)
            msg = mav.MAVLink_message_interval_message(followup.arg, OFF if interval == OFF else interval)
        elif msg_id in STREAMS_BY_ID:
            if self._source is None:  # nothing to report before the first tick: answer at the first publish
                if len(self._pending) == self._pending.maxlen:
                    self._tally.add("backlog_dropped")
                self._pending.append((followup, sender))
                return
            for msg in STREAMS_BY_ID[msg_id].messages(self._telemetry_input(self._current())):
                self._reply(followup, sender, msg)
            return
        else:
            return
        self._reply(followup, sender, msg)

    def _reply(self, followup: Followup, sender: Sender, msg: mav.MAVLink_message) -> None:
        if followup.broadcast:
            self._broadcast(msg)
        else:
            self._send_to(sender, msg)

    # ------------------------------------------------------------------ handlers
    def _on_heartbeat(self, msg: Any, sender: Sender) -> None:
        if msg.type != mav.MAV_TYPE_GCS or sender.sysid == self.sysid:
            return  # another vehicle, a companion, or a copy of our own
        gcs = int(self._firmware.params.get(GCS_SYSID_PARAM))
        if gcs and sender.sysid != gcs:
            self._tally.refuse("not_my_gcs")
            return
        self._firmware.gcs_heartbeat()

    def _on_setup_signing(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        ok, text = self._signing.setup(sender.link, self._frame_signed, bytes(msg.secret_key),
                                       int(msg.initial_timestamp), armed=self._firmware.state.armed)
        if not ok:
            self._refuse("setup_signing", text, throttle=True)
            return
        logger.warning("%s (SETUP_SIGNING from system %d on %s)", text, sender.sysid,
                       self.links[sender.link].name)
        self._out.set_signing(self._signing.key, self._signing.clock.now())
        self._text(Severity.NOTICE, text)

    def _on_command(self, msg: Any, sender: Sender, req: CommandRequest) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        outcome = handle_command(self, req)
        self._ack(sender, req.command, outcome)
        if outcome.refusal:
            self._refuse(outcome.refusal, outcome.reason)
        if outcome.note:
            self._text(Severity.INFO, outcome.note)
        for followup in outcome.followups:
            self._send_followup(followup, sender)

    def _on_command_long(self, msg: Any, sender: Sender) -> None:
        params = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                  float(msg.param5), float(msg.param6), float(msg.param7))
        self._on_command(msg, sender, CommandRequest(msg.command, params))

    def _on_command_int(self, msg: Any, sender: Sender) -> None:
        params = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                  float(msg.x), float(msg.y), float(msg.z))
        self._on_command(msg, sender, CommandRequest(msg.command, params, msg.frame))

    def _on_set_mode(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system):
            return
        if not msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._refuse("unknown_mode", "SET_MODE: only custom (PX4) modes are supported")
            return
        mode = FlightMode.from_custom_mode(msg.custom_mode)
        if mode is None:
            self._refuse("unknown_mode",
                         f"SET_MODE: PX4 custom_mode 0x{msg.custom_mode:08x} is not available")
            return
        result, _why = self._firmware.set_mode(mode)  # a refusal arrives as the firmware's event
        if result is not CommandResult.ACCEPTED:
            self._tally.refuse("firmware_refused")

    def _pose(self) -> Pose:
        """The vehicle now (paper frame) for offsets and body frames; the origin before the first tick."""
        if self._source is None:
            return Pose()
        snap = self._current()
        return Pose(snap.x_m, snap.y_m, snap.z_m, snap.yaw_rad)

    def _on_set_attitude_target(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        rates = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
        target = attitude_target(int(msg.type_mask), tuple(msg.q), rates, float(msg.thrust))
        if isinstance(target, Refusal):
            self._refuse(target.key, target.text, throttle=True)
            return
        roll, pitch, yaw = (None, None, None) if target.attitude_rad is None else target.attitude_rad
        if not self._firmware.set_attitude_target(roll, pitch, yaw, thrust=target.thrust,
                                                  rates_radps=target.rates_radps):
            self._refuse("firmware_refused", f"{ATTITUDE_MESSAGE}: refused by the firmware "
                         f"({given_fields(target)})", throttle=True)

    def _fly(self, target: Target | Refusal, message: str) -> None:
        """Send a decoded position target to the firmware, or refuse it."""
        if isinstance(target, Refusal):
            self._refuse(target.key, target.text, throttle=True)
            return
        if not self._firmware.set_position_target(target):
            self._refuse("firmware_refused", f"{message}: refused by the firmware ({given_fields(target)})",
                         throttle=True)

    def _on_set_position_target_local_ned(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        self._fly(local_ned_target(int(msg.coordinate_frame), int(msg.type_mask),
                                   (float(msg.x), float(msg.y), float(msg.z)),
                                   (float(msg.vx), float(msg.vy), float(msg.vz)),
                                   float(msg.yaw), float(msg.yaw_rate), self._pose()), LOCAL_MESSAGE)

    def _on_set_position_target_global_int(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        self._fly(global_int_target(int(msg.coordinate_frame), int(msg.type_mask), int(msg.lat_int),
                                    int(msg.lon_int), float(msg.alt),
                                    (float(msg.vx), float(msg.vy), float(msg.vz)),
                                    float(msg.yaw), float(msg.yaw_rate), self._home, self._pose()),
                  GLOBAL_MESSAGE)

    def _on_manual_control(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target):
            return
        got = sticks(int(msg.x), int(msg.y), int(msg.z), int(msg.r))
        if isinstance(got, Refusal):
            self._refuse(got.key, got.text, throttle=True)
            return
        if not self._firmware.manual_control(got):
            self._refuse("firmware_refused", "MANUAL_CONTROL: refused by the firmware", throttle=True)

    def _on_param_request_list(self, msg: Any, sender: Sender) -> None:
        if self._for_us(msg.target_system, msg.target_component):
            self._params.request_list(sender)

    def _on_param_request_read(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        reply = self._params.read(int(msg.param_index), str(msg.param_id))
        if reply is None:
            self._refuse("unknown_param")
            return
        self._send_to(sender, reply)

    def _on_param_set(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        outcome = self._params.set(str(msg.param_id), float(msg.param_value), int(msg.param_type))
        if outcome.echo is not None:
            self._send_to(sender, outcome.echo)
        if outcome.refusal:
            self._refuse(outcome.refusal, outcome.reason)

    def _on_log_request_list(self, msg: Any, sender: Sender) -> None:
        if self._for_us(msg.target_system, msg.target_component):
            refusal = self._logs.request_list(sender, int(msg.start), int(msg.end))
            if refusal:
                self._refuse(refusal)

    def _on_log_request_data(self, msg: Any, sender: Sender) -> None:
        if self._for_us(msg.target_system, msg.target_component):
            refusal = self._logs.request_data(sender, int(msg.id), int(msg.ofs), int(msg.count))
            if refusal:
                self._refuse(refusal)

    def _on_log_request_end(self, msg: Any, sender: Sender) -> None:
        if self._for_us(msg.target_system, msg.target_component):
            self._logs.end(sender)

    def _on_log_erase(self, msg: Any, sender: Sender) -> None:
        if self._for_us(msg.target_system, msg.target_component):
            self._logs.erase()

    # -- the mission protocol (mavlink_bridge.mission keeps its state and decides the replies)
    def _mission_for_us(self, msg: Any) -> bool:
        # PX4 also takes mission messages addressed to the mission planner component (190).
        comp = int(msg.target_component)
        return self._for_us(msg.target_system, 0 if comp == mav.MAV_COMP_ID_MISSIONPLANNER else comp)

    def _answer_mission(self, answer: Answer[Sender]) -> None:
        for dest, reply in answer.sends:
            self._send_to(dest, reply)
        if answer.refusal:
            self._refuse(answer.refusal, answer.text, throttle=True)

    def _on_mission_count(self, msg: Any, sender: Sender) -> None:
        if self._mission_for_us(msg):
            self._answer_mission(self._mission.on_count(sender, int(msg.count), int(msg.mission_type)))

    def _on_mission_item(self, msg: Any, sender: Sender) -> None:
        if self._mission_for_us(msg):
            legacy = msg.get_msgId() == mav.MAVLINK_MSG_ID_MISSION_ITEM
            self._answer_mission(self._mission.on_item(sender, WireItem.from_message(msg),
                                                       int(msg.mission_type), legacy))

    def _on_mission_request_list(self, msg: Any, sender: Sender) -> None:
        if self._mission_for_us(msg):
            self._answer_mission(self._mission.on_request_list(sender, int(msg.mission_type)))

    def _on_mission_request(self, msg: Any, sender: Sender) -> None:
        if self._mission_for_us(msg):
            legacy = msg.get_msgId() == mav.MAVLINK_MSG_ID_MISSION_REQUEST
            current = self._current().mission_current if self._source is not None else 0
            self._answer_mission(self._mission.on_request(sender, int(msg.seq), int(msg.mission_type),
                                                          legacy, current))

    def _on_mission_ack(self, msg: Any, sender: Sender) -> None:
        if self._mission_for_us(msg):
            self._answer_mission(self._mission.on_ack(sender, int(msg.type), int(msg.mission_type)))

    def _on_mission_clear_all(self, msg: Any, sender: Sender) -> None:
        if self._mission_for_us(msg):
            self._answer_mission(self._mission.on_clear_all(sender, int(msg.mission_type)))

    def _on_mission_set_current(self, msg: Any, sender: Sender) -> None:
        if self._mission_for_us(msg):
            result, reason = self.set_mission_current(int(msg.seq))
            if result is not CommandResult.ACCEPTED:
                self._refuse("mission_current" if reason else "firmware_refused", reason, throttle=True)

    def set_mission_current(self, seq: int) -> tuple[CommandResult, str]:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: fly item ``seq`` next.

        Accepted: MISSION_CURRENT with the new seq goes to every peer at once. Refused: the
        reason to send as STATUSTEXT (``""`` when the firmware sends its own).
        """
        refusal = self._mission.current_refusal()
        if refusal:
            return CommandResult.DENIED, refusal
        result, _why = self._firmware.set_mission_current(seq)  # a refusal arrives as the firmware's event
        if result is CommandResult.ACCEPTED:
            reached = self._current().mission_reached if self._source is not None else -1
            flying = self._firmware.mode is FlightMode.AUTO_MISSION
            mission = self._mission
            values = mission_current_values(seq, mission.count, reached, flying, mission.final)
            self._broadcast(mav.MAVLink_mission_current_message(*values))
        return result, ""

    def _report_mission_progress(self) -> None:
        """To every peer, as PX4 does: MISSION_ITEM_REACHED when the snapshot's last reached
        item changes, MISSION_CURRENT at once (not only at its 1 Hz) when the current one does."""
        snap = self._current()
        reached = snap.mission_reached
        if reached != self._reached:
            self._reached = reached
            if reached >= 0:
                self._broadcast(mav.MAVLink_mission_item_reached_message(min(reached, 0xFFFF)))
        if snap.mission_current != self._flown:
            self._flown = snap.mission_current
            current = STREAMS_BY_ID[mav.MAVLINK_MSG_ID_MISSION_CURRENT]
            self._broadcast(current.build(self._telemetry_input(snap)))

    def _on_ping(self, msg: Any, sender: Sender) -> None:
        if msg.target_system == 0 and msg.target_component == 0:  # a request (replies name their target)
            reply = mav.MAVLink_ping_message(msg.time_usec, msg.seq, sender.sysid, sender.compid)
            self._send_to(sender, reply)

    def _on_timesync(self, msg: Any, sender: Sender) -> None:
        if msg.tc1 == 0:  # a request (a reply carries the responder's time in tc1)
            now_ns = round(self._now_s * 1e9) if math.isfinite(self._now_s) else 0
            self._send_to(sender, mav.MAVLink_timesync_message(max(1, min(now_ns, 2**63 - 1)), msg.ts1))

    def _on_file_transfer_protocol(self, msg: Any, sender: Sender) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        payload = list(msg.payload)
        seq, session, opcode = payload[0] | (payload[1] << 8), payload[2], payload[3]
        if opcode in (FTP_ACK, FTP_NAK):
            return
        seq = (seq + 1) & 0xFFFF
        reply = [seq & 0xFF, seq >> 8, session, FTP_NAK, 1, opcode, 0, 0, 0, 0, 0, 0, FTP_ERR_FILE_NOT_FOUND]
        reply += [0] * (251 - len(reply))
        self._send_to(sender, mav.MAVLink_file_transfer_protocol_message(0, sender.sysid, sender.compid,
                                                                         reply))


@dataclass(frozen=True)
class Accepted:
    """One accepted message type.

    Attributes
    ----------
    name : str
        MAVLink message name.
    msg_id : int
        Message id.
    does : str
        What the bridge does with it (for the docs).
    handle : callable
        ``(bridge, message, sender) -> None``.
    controls : bool
        It acts on the vehicle (commands, modes, parameters, setpoints): refused from our
        own system id.
    """

    name: str
    msg_id: int
    does: str
    handle: Callable[[MavlinkBridge, Any, Sender], None]
    controls: bool = False


#: Every message the bridge acts on.
ACCEPTED: tuple[Accepted, ...] = (
    Accepted("HEARTBEAT", mav.MAVLINK_MSG_ID_HEARTBEAT,
             "from a GCS (type 6; from MAV_GCS_SYSID unless it is 0): resets the data-link-loss timer",
             MavlinkBridge._on_heartbeat),
    Accepted("COMMAND_LONG", mav.MAVLINK_MSG_ID_COMMAND_LONG,
             "one COMMAND_ACK to the sender; see the command table", MavlinkBridge._on_command_long,
             controls=True),
    Accepted("COMMAND_INT", mav.MAVLINK_MSG_ID_COMMAND_INT,
             "as COMMAND_LONG (x, y as params 5, 6; z as 7; the frame disambiguates takeoff altitude)",
             MavlinkBridge._on_command_int, controls=True),
    Accepted("SET_MODE", mav.MAVLINK_MSG_ID_SET_MODE,
             "PX4 custom_mode → flight mode (QGroundControl's mode switch); no ACK",
             MavlinkBridge._on_set_mode, controls=True),
    Accepted("SET_ATTITUDE_TARGET", mav.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
             "offboard attitude or body rates, and thrust, per type_mask (see *Setpoints*); STATUSTEXT on "
             "refusal",
             MavlinkBridge._on_set_attitude_target, controls=True),
    Accepted("SET_POSITION_TARGET_LOCAL_NED", mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
             "offboard position / velocity / yaw per type_mask and frame (see *Setpoints*); STATUSTEXT on "
             "refusal", MavlinkBridge._on_set_position_target_local_ned, controls=True),
    Accepted("SET_POSITION_TARGET_GLOBAL_INT", mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
             "as SET_POSITION_TARGET_LOCAL_NED, lat/lon about home (GLOBAL_INT or GLOBAL_RELATIVE_ALT_INT)",
             MavlinkBridge._on_set_position_target_global_int, controls=True),
    Accepted("MANUAL_CONTROL", mav.MAVLINK_MSG_ID_MANUAL_CONTROL,
             "for our system: x pitch, y roll, r yaw in [-1000, 1000], z throttle in [0, 1000] (500 centre) "
             "→ sticks / 1000 (POSCTL, ALTCTL); out of range: refused (STATUSTEXT)",
             MavlinkBridge._on_manual_control, controls=True),
    Accepted("PARAM_REQUEST_LIST", mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
             "every PARAM_VALUE, spread over ticks", MavlinkBridge._on_param_request_list),
    Accepted("PARAM_REQUEST_READ", mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
             "one PARAM_VALUE by index, or by name with index -1", MavlinkBridge._on_param_request_read),
    Accepted("PARAM_SET", mav.MAVLINK_MSG_ID_PARAM_SET,
             "apply via the firmware; echo PARAM_VALUE in force; STATUSTEXT on refusal",
             MavlinkBridge._on_param_set, controls=True),
    Accepted("MISSION_COUNT", mav.MAVLINK_MSG_ID_MISSION_COUNT,
             "start an upload (mission): MISSION_REQUEST_INT per item; fence, rally: 0 items ACCEPTED, more "
             "UNSUPPORTED at once (see *Missions*)", MavlinkBridge._on_mission_count, controls=True),
    Accepted("MISSION_ITEM_INT", mav.MAVLINK_MSG_ID_MISSION_ITEM_INT,
             "one uploaded item, checked (mission items table); the last: the mission to the firmware, "
             "MISSION_ACK", MavlinkBridge._on_mission_item, controls=True),
    Accepted("MISSION_ITEM", mav.MAVLINK_MSG_ID_MISSION_ITEM,
             "as MISSION_ITEM_INT, lat/lon in float degrees (legacy; later requests are MISSION_REQUEST)",
             MavlinkBridge._on_mission_item, controls=True),
    Accepted("MISSION_REQUEST_LIST", mav.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
             "MISSION_COUNT of that mission_type (fence, rally: 0)", MavlinkBridge._on_mission_request_list),
    Accepted("MISSION_REQUEST_INT", mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
             "MISSION_ITEM_INT as uploaded (`current` marks the item flown); beyond the plan: MISSION_ACK "
             "INVALID_SEQUENCE", MavlinkBridge._on_mission_request),
    Accepted("MISSION_REQUEST", mav.MAVLINK_MSG_ID_MISSION_REQUEST,
             "as MISSION_REQUEST_INT, answered with MISSION_ITEM (legacy)",
             MavlinkBridge._on_mission_request),
    Accepted("MISSION_ACK", mav.MAVLINK_MSG_ID_MISSION_ACK,
             "ends the sender's download; during its upload UNSUPPORTED switches MISSION_REQUEST_INT ⇄ "
             "MISSION_REQUEST, CANCELLED ends it", MavlinkBridge._on_mission_ack),
    Accepted("MISSION_CLEAR_ALL", mav.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
             "mission (or ALL): the firmware's mission cleared, MISSION_ACK ACCEPTED; fence, rally: ACCEPTED "
             "(none kept)", MavlinkBridge._on_mission_clear_all, controls=True),
    Accepted("MISSION_SET_CURRENT", mav.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
             "fly item seq next: MISSION_CURRENT at once; refused: STATUSTEXT",
             MavlinkBridge._on_mission_set_current, controls=True),
    Accepted("PING", mav.MAVLINK_MSG_ID_PING,
             "reply with the same time and seq, targeted at the sender", MavlinkBridge._on_ping),
    Accepted("TIMESYNC", mav.MAVLINK_MSG_ID_TIMESYNC,
             "request (tc1 = 0): reply tc1 = simulated ns, ts1 echoed", MavlinkBridge._on_timesync),
    Accepted("SETUP_SIGNING", mav.MAVLINK_MSG_ID_SETUP_SIGNING,
             "new signing key (all zero: off) if signed with the current key or sent on a trusted link, "
             "and disarmed; STATUSTEXT either way (docs/mavlink.md, Signing)",
             MavlinkBridge._on_setup_signing, controls=True),
    Accepted("FILE_TRANSFER_PROTOCOL", mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL,
             "MAVLink-FTP: NAK FileNotFound to every request (no file system)",
             MavlinkBridge._on_file_transfer_protocol),
    Accepted("LOG_REQUEST_LIST", mav.MAVLINK_MSG_ID_LOG_REQUEST_LIST,
             "freeze the loop record as log 0 (ULog); one LOG_ENTRY per log in start..end, spread over ticks",
             MavlinkBridge._on_log_request_list),
    Accepted("LOG_REQUEST_DATA", mav.MAVLINK_MSG_ID_LOG_REQUEST_DATA,
             "LOG_DATA of 90 bytes from ofs, count bytes (0xFFFFFFFF: to the end), spread over ticks; "
             "replaces the requester's transfer", MavlinkBridge._on_log_request_data),
    Accepted("LOG_REQUEST_END", mav.MAVLINK_MSG_ID_LOG_REQUEST_END,
             "stop the requester's log transfer", MavlinkBridge._on_log_request_end),
    Accepted("LOG_ERASE", mav.MAVLINK_MSG_ID_LOG_ERASE,
             "drop the frozen log and empty the loop record", MavlinkBridge._on_log_erase, controls=True),
)
_DISPATCH: Mapping[int, Accepted] = MappingProxyType({a.msg_id: a for a in ACCEPTED})
