"""The ground link returns to its caller even when messages never stop arriving."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import pytest

from mavlink_bridge.codec import mav, parse_datagram
from tools.ground import PUMP_SLICE_S, GroundError, GroundLink, parse_url


class _Flood:
    """A connection whose socket always has another ATTITUDE waiting (a lockstep flood)."""

    def __init__(self) -> None:
        self.until = time.monotonic() + 3.0  # then dry up, so an unbounded pump fails instead of hanging
        self.vehicle = mav.MAVLink(None, 1, 1)
        self.n = 0
        self.sent: list[bytes] = []

    def write(self, data: bytes) -> None:
        """What the ground link sends (heartbeats, commands): kept, never answered."""
        self.sent.append(data)

    def recv(self, n: int | None = None) -> bytes:
        """A datagram of ten ATTITUDE frames from system 1, as a packetising autopilot sends them."""
        if time.monotonic() > self.until:
            return b""
        out = b""
        for _ in range(10):
            self.n += 1
            out += mav.MAVLink_attitude_message(self.n, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(self.vehicle)
        return out

    def close(self) -> None:
        pass


def test_pump_is_bounded_in_wall_time_under_a_flood() -> None:
    link = GroundLink("udpin:127.0.0.1:0")
    real = link.conn
    link.conn = _Flood()  # type: ignore[assignment]
    try:
        t0 = time.monotonic()
        n = link.pump(0.0)
        took = time.monotonic() - t0
        assert n > 0 and took < PUMP_SLICE_S + 0.5
        assert link.t.sim_s > 0.0  # the messages were handled
    finally:
        link.conn = real
        link.close()


def test_setpoints_keep_streaming_while_a_command_waits_for_its_ack() -> None:
    """A flooded link delays the ACK; the keepalive (stepcmd's setpoint stream) runs meanwhile."""
    link = GroundLink("udpin:127.0.0.1:0")
    real = link.conn
    flood = _Flood()
    flood.until = time.monotonic() + 0.6
    link.conn = flood  # type: ignore[assignment]
    calls: list[float] = []
    link.keepalive = lambda: calls.append(time.monotonic())
    try:
        t0 = time.monotonic()
        try:
            link.command(mav.MAV_CMD_DO_SET_MODE, 1, 4, 3, timeout_s=0.6)  # never acknowledged
        except GroundError:
            pass
        else:
            raise AssertionError("no ACK was ever sent")
        gaps = [b - a for a, b in zip([t0, *calls], [*calls, time.monotonic()], strict=True)]
        assert len(calls) >= 10 and max(gaps) < 0.2  # never a wait without the stream
    finally:
        link.conn = real
        link.close()


class _Vehicle:
    """A ground link on a free port and a socket that sends it ATTITUDEs from system 1."""

    def __init__(self) -> None:
        self.link = GroundLink("udpin:127.0.0.1:0")
        self.port = self.link.conn.port.getsockname()[1]  # type: ignore[attr-defined]
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.mav = mav.MAVLink(None, 1, 1)

    def send(self, *time_boot_ms: int) -> None:
        """One datagram with an ATTITUDE per time stamp (packetised, as the emulator sends)."""
        self.sock.sendto(b"".join(mav.MAVLink_attitude_message(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(self.mav)
                                  for t in time_boot_ms), ("127.0.0.1", self.port))

    def close(self) -> None:
        self.sock.close()
        self.link.close()


@pytest.fixture
def vehicle() -> Iterator[_Vehicle]:
    v = _Vehicle()
    yield v
    v.close()


def test_catch_up_discards_the_backlog_so_the_next_answer_is_fresh(vehicle: _Vehicle) -> None:
    for i in range(500):  # stale telemetry queued ahead of anything new
        vehicle.send(i)
    time.sleep(0.05)
    assert vehicle.link.catch_up() == 500
    assert vehicle.link.catch_up() == 0
    vehicle.send(9999)
    vehicle.link.pump(1.0)
    assert vehicle.link.t.sim_s == 9.999  # the first message parsed is the fresh one


def test_every_message_of_a_packetised_datagram_is_handled_at_once(vehicle: _Vehicle) -> None:
    """pymavlink's recv_match would return one message per datagram read and fall behind."""
    for k in range(50):
        vehicle.send(*(20 * k + i for i in range(20)))
    time.sleep(0.05)
    assert vehicle.link.pump(0.5) == 1000 and vehicle.link.t.sim_s == 0.999  # all of them, the newest last


def test_the_ground_link_frames_like_pymavlink_with_its_own_ids() -> None:
    """The codec frames what the tools send: a PX4 autopilot reads what pymavlink would send."""
    link = GroundLink("udpin:127.0.0.1:0")
    real = link.conn
    flood = _Flood()
    flood.until = 0.0  # nothing arrives
    link.conn = flood  # type: ignore[assignment]
    try:
        link.heartbeat(force=True)
        link.send_z(2.0)
        reference = mav.MAVLink(None, 255, 190)
        expected = [mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
                    mav.MAVLink_set_position_target_local_ned_message(
                        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0xDFB, 0.0, 0.0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0)]
        for seq, (data, msg) in enumerate(zip(flood.sent, expected, strict=True)):
            reference.seq = seq
            assert data == msg.pack(reference)
            (got,), truncated = parse_datagram(data)
            assert not truncated and (got.get_srcSystem(), got.get_srcComponent()) == (255, 190)
    finally:
        link.conn = real
        link.close()


@pytest.mark.parametrize(("url", "device"), [
    ("udpin:127.0.0.1:14540", "udpin:127.0.0.1:14540"),
    ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14550"),
    ("udpin://127.0.0.1:14560", "udpin:127.0.0.1:14560"),  # MAVSDK 2
    ("udpout://10.0.0.2:14550", "udpout:10.0.0.2:14550"),
    ("udp://:14540", "udpin:0.0.0.0:14540"),  # MAVSDK 1: listen, on every interface
    ("udp://127.0.0.1:14540", "udpin:127.0.0.1:14540"),
    ("tcp://localhost:5760", "tcp:localhost:5760"),
])
def test_pymavlink_and_mavsdk_urls_become_device_strings(url: str, device: str) -> None:
    assert parse_url(url) == device


@pytest.mark.parametrize("url", ["foo:bar", "udpin:127.0.0.1:x", "udpin:127.0.0.1", "udpin:127.0.0.1:0",
                                 "udpin:127.0.0.1:70000", "serial:/dev/ttyS0", "udpin://:14540", "udp://"])
def test_a_malformed_url_names_the_accepted_forms(url: str) -> None:
    with pytest.raises(GroundError, match=r"expected one of udpin:HOST:PORT, .*udp://\[HOST\]:PORT") as info:
        parse_url(url)
    assert "loopback" not in str(info.value) and "\n" not in str(info.value)


def _heartbeat_from(system: int) -> bytes:
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 0, 3).pack(
        mav.MAVLink(None, system, 1))


def test_target_system_waits_for_that_vehicle_and_ignores_the_others() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    link = GroundLink(f"udpin:127.0.0.1:{port}", target_system=2)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle:
            vehicle.sendto(_heartbeat_from(1), ("127.0.0.1", port))
            with pytest.raises(GroundError, match="no heartbeat from system 2"):
                link.wait_heartbeat(0.5)
            vehicle.sendto(_heartbeat_from(1), ("127.0.0.1", port))
            vehicle.sendto(_heartbeat_from(2), ("127.0.0.1", port))
            link.wait_heartbeat(2.0)
        assert link.target_system == 2
    finally:
        link.close()


def test_without_target_system_the_first_autopilot_heard_is_the_target() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    link = GroundLink(f"udpin:127.0.0.1:{port}")
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle:
            vehicle.sendto(_heartbeat_from(3), ("127.0.0.1", port))
            link.wait_heartbeat(2.0)
        assert link.target_system == 3
    finally:
        link.close()
