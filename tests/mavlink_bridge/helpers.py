"""Test rigs for the bridge: a real firmware and emulator (:class:`Rig`) or a recording fake
(:class:`FakeRig`), and a scripted pymavlink peer over MemoryLink."""

from __future__ import annotations

import dataclasses
import math
import socket
import typing
from collections.abc import Iterable
from dataclasses import replace
from enum import Enum
from pathlib import Path
from typing import Any

from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.loop import LoopConfig
from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.telemetry import Snapshot
from mavlink_bridge import MavlinkBridge, MemoryLink
from mavlink_bridge.transport import Addr
from plant.airframe import load_airframe
from plant.axes import PlantKind

NAN = math.nan
RATE_HZ = 1000.0
DT = 1.0 / RATE_HZ
GCS_ADDR: Addr = ("127.0.0.1", 14550)
API_ADDR: Addr = ("127.0.0.1", 14540)


def new_parser() -> mav.MAVLink:
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    return parser


def decode(data: bytes) -> list[mav.MAVLink_message]:
    """Every message in one datagram (a fresh parser: datagrams carry whole frames)."""
    return [m for m in (new_parser().parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]


def drain(sock: socket.socket) -> list[mav.MAVLink_message]:
    """Every message waiting on a non-blocking UDP socket (:func:`decode` per datagram)."""
    out: list[mav.MAVLink_message] = []
    while True:
        try:
            data, _ = sock.recvfrom(65535)
        except BlockingIOError:
            return out
        out += decode(data)


def read_tlog(path: Path) -> list[mav.MAVLink_message]:
    """Every message of a .tlog as pymavlink reads it (each with ``_timestamp`` and ``_link``)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path))
    msgs = []
    try:
        while (msg := log.recv_msg()) is not None:
            if msg.get_type() != "BAD_DATA":
                msgs.append(msg)
    finally:
        log.close()
    return msgs


def backlog_drops() -> int:
    """Packets the kernel dropped before any socket saw them, machine-wide since boot.

    A loopback datagram waits in a per-CPU input backlog (``netdev_max_backlog``) until the
    kernel delivers it; when a busy machine defers that work, the backlog overflows and the
    datagram is dropped there, counted in ``/proc/net/softnet_stat`` (second column, hex)
    but in no socket's drop count. Other traffic counts too, so a difference of two
    readings bounds from above what a test's own datagrams lost there. 0 where the file
    cannot be read (no such drops can then be bounded: callers compare exactly).
    """
    try:
        with open("/proc/net/softnet_stat", encoding="ascii") as f:
            return sum(int(line.split()[1], 16) for line in f if line.strip())
    except (OSError, ValueError, IndexError):
        return 0


def assert_every_datagram_accounted(read: int, socket_drops: int, sent: int, backlog_before: int) -> None:
    """Every one of ``sent`` datagrams was read, dropped by the socket (SO_RXQ_OVFL) or
    dropped in the kernel's input backlog since ``backlog_before`` (:func:`backlog_drops`)."""
    backlog = backlog_drops() - backlog_before
    assert sent - backlog <= read + socket_drops <= sent, (read, socket_drops, sent, backlog)


class Peer:
    """A scripted ground station on a MemoryLink: packs with its own ids, reads what is sent to it."""

    def __init__(self, rig: Rig, addr: Addr, sysid: int = 255, compid: int = 190) -> None:
        self.rig, self.addr = rig, addr
        self.mav = mav.MAVLink(None, sysid, compid)
        self.inbox: list[mav.MAVLink_message] = []

    def frame(self, msg: mav.MAVLink_message) -> bytes:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return bytes(data)

    def send(self, *msgs: mav.MAVLink_message) -> None:
        for msg in msgs:
            self.rig.link.deliver(self.frame(msg), self.addr)

    def command_long(self, command: int, *params: float, target: tuple[int, int] = (1, 1)) -> None:
        """COMMAND_LONG with MAVSDK's NaN for every parameter not given."""
        p = (list(params) + [NAN] * 7)[:7]
        self.send(mav.MAVLink_command_long_message(target[0], target[1], command, 0, *p))

    def take(self, kind: str | None = None) -> list[mav.MAVLink_message]:
        """Messages received so far (optionally of one type), removing them from the inbox."""
        self.rig.deliver()
        if kind is None:
            out, self.inbox = self.inbox, []
            return out
        out = [m for m in self.inbox if m.get_type() == kind]
        self.inbox = [m for m in self.inbox if m.get_type() != kind]
        return out

    def acks(self) -> list[mav.MAVLink_message]:
        return self.take("COMMAND_ACK")

    def texts(self) -> list[str]:
        """STATUSTEXTs received, chunked ones (same non-zero ``id``) reassembled."""
        out: list[str] = []
        chunks: dict[int, list[tuple[int, str]]] = {}
        for m in self.take("STATUSTEXT"):
            if m.id == 0:
                out.append(m.text)
            else:
                chunks.setdefault(m.id, []).append((m.chunk_seq, m.text))
        out += ["".join(t for _, t in sorted(parts)) for parts in chunks.values()]
        return out


class Rig:
    """Firmware (paper plant) + Emulator + MavlinkBridge on one MemoryLink.

    ``peer()`` adds ground stations; ``step(n)`` runs n ticks through the emulator
    (``poll`` before the firmware tick, ``publish`` after); what the bridge sent is
    routed to the peers by destination.
    """

    def __init__(self, *, home: tuple[float, float, float] = (47.397742, 8.545594, 488.0),
                 plant: str = "paper", **params: float) -> None:
        gains = load_gain_set("paper" if plant == "paper" else "nonlinear")
        self.fw = Firmware(ParamValues.from_gains(gains, load_airframe()).with_values(params), plant)
        #: The parameter table (fixed for the run).
        self.table = self.fw.params.table
        self.link = MemoryLink("test")
        # No wall-time input budget: what a poll handles depends on the input alone.
        self.bridge = MavlinkBridge(self.fw, [self.link], home=home, loop_rate_hz=RATE_HZ,
                                    input_budget_s=None)
        self.emu = Emulator(self.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=self.bridge)
        self.peers: dict[Addr, Peer] = {}
        self.sent: list[tuple[Addr, mav.MAVLink_message]] = []

    def peer(self, addr: Addr = GCS_ADDR, sysid: int = 255, compid: int = 190) -> Peer:
        p = Peer(self, addr, sysid, compid)
        self.peers[addr] = p
        return p

    def deliver(self) -> None:
        for data, dest in self.link.take():
            for msg in decode(data):
                self.sent.append((dest, msg))
                if dest in self.peers:
                    self.peers[dest].inbox.append(msg)

    def poll(self) -> None:
        """Only the bridge's poll (no tick): handlers run, replies go out."""
        self.bridge.poll(self.emu.t_s)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.emu.tick()

    def run(self, seconds: float) -> None:
        self.step(round(seconds * RATE_HZ))


def snapshot(**overrides: object) -> Snapshot:
    """A hand-built snapshot (paper frame) with every field settable."""
    base = Snapshot(
        time_s=1.0, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, roll_rate_radps=0.0, pitch_rate_radps=0.0,
        yaw_rate_radps=0.0, x_m=0.0, y_m=0.0, z_m=0.0, vx_mps=0.0, vy_mps=0.0, vz_mps=0.0,
        rotor_radps=(0.0, 0.0, 0.0, 0.0), u=(0.0, 0.0, 0.0, 0.0), setpoint=(0.0, 0.0, 0.0, 0.0),
        setpoint_time_s=0.0, mode=FlightMode.STABILIZED, state=VehicleState.DISARMED, law_value=5,
        saturated=False, plant=PlantKind.PAPER)
    return replace(base, **overrides)  # type: ignore[arg-type]


def all_floats(msg: mav.MAVLink_message) -> Iterable[float]:
    """Every float (scalar or array element) of a message."""
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        if isinstance(value, float):
            yield value
        elif isinstance(value, list):
            yield from (v for v in value if isinstance(v, float))


def values_of(hint: Any, floats: st.SearchStrategy[float]) -> st.SearchStrategy[Any]:
    """Hypothesis values of a field type of a telemetry record (``floats`` for each float;
    a dataclass: instances, field by field from its type hints)."""
    if hint is float:
        return floats
    if hint is bool:
        return st.booleans()
    if hint is int:
        return st.integers(-(2**63), 2**63 - 1)
    if typing.get_origin(hint) is tuple:
        return st.tuples(*(values_of(a, floats) for a in typing.get_args(hint)))
    if isinstance(hint, type) and issubclass(hint, Enum):
        return st.sampled_from(list(hint))
    assert dataclasses.is_dataclass(hint), hint
    return st.builds(hint, **{k: values_of(v, floats) for k, v in typing.get_type_hints(hint).items()})


@dataclasses.dataclass(frozen=True)
class Call:
    """One recorded firmware call: method name, positional and keyword arguments."""

    name: str
    args: tuple[Any, ...]
    kwargs: dict[str, Any]


class _NoParams:
    """An empty parameter table and values (the recording firmware has no parameters)."""

    table = property(lambda self: self)

    def __len__(self) -> int:
        return 0

    def names(self) -> list[str]:
        return []

    def index(self, name: str) -> int:
        raise KeyError(name)

    def spec(self, name: str) -> Any:
        raise KeyError(name)

    def get(self, name: str) -> float:
        return 0.0


class RecordingFirmware:
    """A fake firmware that records every command and setpoint call the bridge makes.

    ``accept`` is what the setpoint methods return, ``result`` what the commands return;
    ``calls`` lists every call in order (:class:`Call`).
    """

    def __init__(self) -> None:
        self.calls: list[Call] = []
        self.accept = True
        self.result: tuple[CommandResult, str] = (CommandResult.ACCEPTED, "")
        self.mode = FlightMode.OFFBOARD
        self.state = VehicleState.AIRBORNE
        self.params = _NoParams()
        self.airframe = type("Airframe", (), {"omega_max_radps": 1000.0})()
        self.has_events = False
        self.mission_current, self.mission_reached, self.mission_count = 0, -1, 0

    def drain_events(self) -> tuple[()]:
        return ()

    def named(self, name: str) -> list[Call]:
        """The recorded calls of one method."""
        return [c for c in self.calls if c.name == name]

    def _bool(self, name: str, *args: Any, **kwargs: Any) -> bool:
        self.calls.append(Call(name, args, kwargs))
        return self.accept

    def _command(self, name: str, *args: Any, **kwargs: Any) -> tuple[CommandResult, str]:
        self.calls.append(Call(name, args, kwargs))
        return self.result

    def set_attitude_target(self, roll_rad: Any, pitch_rad: Any, yaw_rad: Any, **kwargs: Any) -> bool:
        return self._bool("set_attitude_target", roll_rad, pitch_rad, yaw_rad, **kwargs)

    def set_z_target(self, z_m: float) -> bool:
        return self._bool("set_z_target", z_m)

    def set_position_target(self, target: Any) -> bool:
        return self._bool("set_position_target", target)

    def manual_control(self, sticks: Any) -> bool:
        return self._bool("manual_control", sticks)

    def reposition(self, target: Any) -> tuple[CommandResult, str]:
        return self._command("reposition", target)

    def return_to_launch(self) -> tuple[CommandResult, str]:
        return self._command("return_to_launch")

    def set_mode(self, mode: FlightMode) -> tuple[CommandResult, str]:
        return self._command("set_mode", mode)

    def arm(self, force: bool = False) -> tuple[CommandResult, str]:
        return self._command("arm", force)

    def disarm(self, force: bool = False) -> tuple[CommandResult, str]:
        return self._command("disarm", force)

    def takeoff(self, altitude_m: float | None = None) -> tuple[CommandResult, str]:
        return self._command("takeoff", altitude_m)

    def land(self) -> tuple[CommandResult, str]:
        return self._command("land")

    def set_mission(self, items: Any) -> tuple[CommandResult, str]:
        return self._command("set_mission", tuple(items))

    def set_mission_current(self, seq: int) -> tuple[CommandResult, str]:
        return self._command("set_mission_current", seq)

    def start_mission(self) -> tuple[CommandResult, str]:
        return self._command("start_mission")

    def inject_failure(self, unit: int, failure_type: int, instance: int = 0) -> tuple[CommandResult, str]:
        return self._command("inject_failure", unit, failure_type, instance)

    def set_param(self, name: str, value: float) -> Any:
        raise KeyError(name)

    def gcs_heartbeat(self) -> None:
        self.calls.append(Call("gcs_heartbeat", (), {}))


class FakeRig:
    """A :class:`RecordingFirmware` behind a MavlinkBridge on one MemoryLink, no emulator.

    ``publish(**snapshot_fields)`` gives the bridge the vehicle's state (:func:`snapshot`);
    ``poll()`` handles what the peers sent. Same peer interface as :class:`Rig`.
    """

    def __init__(self, *, home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)) -> None:
        self.fw = RecordingFirmware()
        self.link = MemoryLink("test")
        self.bridge = MavlinkBridge(self.fw, [self.link], home=home, loop_rate_hz=RATE_HZ,
                                    input_budget_s=None)
        self.peers: dict[Addr, Peer] = {}
        self.sent: list[tuple[Addr, mav.MAVLink_message]] = []
        self.t_s = 0.0

    peer = Rig.peer
    deliver = Rig.deliver

    def poll(self) -> None:
        self.bridge.poll(self.t_s)

    def publish(self, **fields: object) -> None:
        self.t_s += DT
        self.bridge.publish(snapshot(time_s=self.t_s, **fields), self.t_s)
