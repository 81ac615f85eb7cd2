"""The bridge over real UDP sockets on 127.0.0.1.

``udpout`` as PX4 SITL talks to QGroundControl; ``udpin`` as a port MAVSDK sends to.
"""

from __future__ import annotations

import math
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.loop import LoopConfig
from mavlink_bridge import MavlinkBridge, UdpLink
from tests.mavlink_bridge.helpers import RATE_HZ, Rig, drain

WALL_LIMIT_S = 10.0


@pytest.fixture
def gcs_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))  # a free port
    s.setblocking(False)
    yield s  # type: ignore[misc]
    s.close()


def _run_until(emu: Emulator, sock: socket.socket, want: str,
               got: list[mav.MAVLink_message]) -> mav.MAVLink_message:
    deadline = time.monotonic() + WALL_LIMIT_S
    while time.monotonic() < deadline:
        emu.tick()
        got += drain(sock)
        for m in got:
            if m.get_type() == want:
                return m
        time.sleep(0.0002)
    raise AssertionError(f"no {want} within {WALL_LIMIT_S} s")


def _rig_with(link: UdpLink) -> tuple[Rig, Emulator]:
    rig = Rig()
    bridge = MavlinkBridge(rig.fw, [link], loop_rate_hz=RATE_HZ)
    emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=bridge)
    return rig, emu


def test_udpout_streams_to_the_gcs_port_and_answers_commands(gcs_socket: socket.socket) -> None:
    gcs_port = gcs_socket.getsockname()[1]
    link = UdpLink(f"udpout:127.0.0.1:{gcs_port}")
    rig, emu = _rig_with(link)
    try:
        got: list[mav.MAVLink_message] = []
        hb = _run_until(emu, gcs_socket, "HEARTBEAT", got)  # unprompted, like PX4 SITL to QGC
        assert (hb.autopilot, hb.type, hb.get_srcSystem()) == (mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_QUADROTOR,
                                                               1)
        peer = mav.MAVLink(None, 255, 190)
        cmd = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0,
                                               *[math.nan] * 6)
        gcs_socket.sendto(cmd.pack(peer), link.local_addr)
        got.clear()
        ack = _run_until(emu, gcs_socket, "COMMAND_ACK", got)
        assert (ack.command, ack.result, ack.target_system, ack.target_component) == (400, 0, 255, 190)
        assert rig.fw.state.armed
        stats = emu.io.stats()  # type: ignore[union-attr]
        assert stats.parsed == 1 and stats.transport_errors == 0
    finally:
        link.close()


def test_udpin_replies_to_whoever_spoke(gcs_socket: socket.socket) -> None:
    link = UdpLink("udpin:127.0.0.1:0")
    _rig, emu = _rig_with(link)
    try:
        emu.tick()
        assert drain(gcs_socket) == []  # nobody has spoken: nothing sent
        peer = mav.MAVLink(None, 245, 191)
        gcs_socket.sendto(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(peer), link.local_addr)
        peer.seq += 1
        request = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148.0,
                                                   *[math.nan] * 6)
        gcs_socket.sendto(request.pack(peer), link.local_addr)
        got: list[mav.MAVLink_message] = []
        av = _run_until(emu, gcs_socket, "AUTOPILOT_VERSION", got)
        assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        ack = next(m for m in got if m.get_type() == "COMMAND_ACK")
        assert (ack.command, ack.result, ack.target_system, ack.target_component) == (512, 0, 245, 191)
        _run_until(emu, gcs_socket, "ATTITUDE", got)  # streams now flow to the sender
    finally:
        link.close()
