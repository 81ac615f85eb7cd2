"""Who the bridge listens to: peers from valid frames only, live ground stations never
evicted, no commands from our own system id, the data-link timer kept by ground stations only."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.loop import LoopConfig
from mavlink_bridge import MavlinkBridge, MemoryLink, UdpLink
from mavlink_bridge.transport import MAX_PEERS, PEER_STALE_S, Addr
from tests.mavlink_bridge.helpers import GCS_ADDR, NAN, RATE_HZ, Rig, drain


class FakeClock:
    """Wall time for peer liveness, advanced by the test."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _stranger(port: int) -> Addr:
    return ("127.0.0.1", 40000 + port)


def _heartbeat(gcs_type: int = mav.MAV_TYPE_GCS) -> mav.MAVLink_heartbeat_message:
    return mav.MAVLink_heartbeat_message(gcs_type, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def test_garbage_does_not_make_a_peer() -> None:
    rig = Rig()
    for data in (b"x", b"\xfd\x09garbage", b"hello, not mavlink", b""):
        rig.link.deliver(data, _stranger(1))
    rig.run(0.1)
    assert rig.link.peers() == []
    assert not rig.link.take()  # no telemetry to a sender of garbage
    gcs = rig.peer()
    gcs.send(_heartbeat())
    rig.run(0.1)
    assert rig.link.peers() == [GCS_ADDR] and gcs.take("ATTITUDE")


def test_bad_crc_or_unknown_id_does_not_make_a_peer() -> None:
    rig = Rig()
    good = rig.peer(_stranger(1)).frame(_heartbeat())
    rig.link.deliver(good[:-1] + bytes([good[-1] ^ 0x55]), _stranger(1))  # bad CRC
    rig.link.deliver(good[:-2], _stranger(2))  # truncated
    rig.run(0.05)
    assert rig.link.peers() == []


def test_strangers_cannot_evict_a_live_ground_station() -> None:
    clock = FakeClock()
    rig = Rig()
    rig.link = MemoryLink("test", clock=clock)
    rig.bridge = MavlinkBridge(rig.fw, [rig.link], loop_rate_hz=RATE_HZ, input_budget_s=None)
    rig.emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=rig.bridge)
    gcs = rig.peer()
    gcs.send(_heartbeat())
    rig.run(0.01)
    # Nine strangers, each with a valid frame from its own port.
    for port in range(9):
        rig.peer(_stranger(port)).send(_heartbeat())
    rig.run(0.01)
    assert GCS_ADDR in rig.link.peers() and len(rig.link.peers()) == MAX_PEERS
    assert rig.link.stats().peers_refused == 2
    gcs.take()
    rig.run(0.1)
    assert gcs.take("ATTITUDE")  # telemetry still flows to the ground station
    # The strangers go quiet, the ground station keeps talking: newcomers replace stale strangers.
    clock.t += PEER_STALE_S + 1.0
    gcs.send(_heartbeat())
    rig.run(0.01)
    for port in range(100, 103):
        rig.peer(_stranger(port)).send(_heartbeat())
    rig.run(0.01)
    peers = rig.link.peers()
    assert GCS_ADDR in peers and all(_stranger(p) in peers for p in range(100, 103))
    assert rig.link.stats().peers_refused == 2


def test_a_silent_ground_station_is_replaced_only_when_the_table_is_full() -> None:
    clock = FakeClock()
    link = MemoryLink("m", clock=clock)
    link.learn_peer(GCS_ADDR)
    clock.t += 60.0  # silent for a minute: still a peer while there is room
    for port in range(MAX_PEERS - 1):
        assert link.learn_peer(_stranger(port))
    assert GCS_ADDR in link.peers()
    assert link.learn_peer(_stranger(99))  # full: the stale one goes
    assert GCS_ADDR not in link.peers() and len(link.peers()) == MAX_PEERS


def test_nine_one_byte_datagrams_over_udp_leave_the_ground_station_its_telemetry() -> None:
    # The attack from the field: a ground station on a udpin port, then nine one-byte
    # datagrams from nine ports; the ground station must keep receiving telemetry.
    with UdpLink("udpin:127.0.0.1:0") as link:
        rig = Rig()
        bridge = MavlinkBridge(rig.fw, [link], loop_rate_hz=RATE_HZ)
        emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=bridge)
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        strangers = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(9)]
        try:
            gcs.bind(("127.0.0.1", 0))
            gcs.setblocking(False)
            gcs.sendto(_heartbeat().pack(mav.MAVLink(None, 255, 190)), link.local_addr)
            _tick_until(emu, lambda: gcs.getsockname() in link.peers())
            for s in strangers:
                s.bind(("127.0.0.1", 0))
                s.sendto(b"\x01", link.local_addr)
            _tick_until(emu, lambda: bridge.stats().garbage >= 9)
            drain(gcs)
            emu_ticks(emu, 200)
            got = drain(gcs)
            assert any(m.get_type() == "ATTITUDE" for m in got)
            assert link.peers() == [gcs.getsockname()]
            for s in strangers:  # none of them gets anything
                s.setblocking(False)
                assert drain(s) == []
        finally:
            gcs.close()
            for s in strangers:
                s.close()
            bridge.close()


def emu_ticks(emu: Emulator, n: int) -> None:
    for _ in range(n):
        emu.tick()
    time.sleep(0.02)  # loopback delivery


def _tick_until(emu: Emulator, done: object, limit_s: float = 5.0) -> None:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        emu.tick()
        if done():  # type: ignore[operator]
            return
        time.sleep(0.0005)
    raise AssertionError("condition not reached")


def test_commands_from_our_own_system_id_are_refused() -> None:
    rig = Rig()
    rig.step()
    impostor = rig.peer(sysid=1, compid=190)
    impostor.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    impostor.send(mav.MAVLink_set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0x00060000),
                  mav.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 7.0, mav.MAV_PARAM_TYPE_REAL32),
                  mav.MAVLink_set_attitude_target_message(0, 1, 1, 0b111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5),
                  mav.MAVLink_set_position_target_local_ned_message(
                      0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111111011, 0, 0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0),
                  mav.MAVLink_command_int_message(1, 1, 0, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, NAN, NAN, NAN, NAN,
                                                  0, 0, NAN))
    rig.run(0.05)
    assert not rig.fw.state.armed
    assert rig.fw.params.get("MIS_TAKEOFF_ALT") == 2.5
    assert impostor.acks() == [] and impostor.take("PARAM_VALUE") == []
    assert rig.bridge.stats().refused["own_sysid"] == 6
    assert rig.link.peers() == []  # nor is it a ground station to send telemetry to
    gcs = rig.peer()  # the same command from a ground station is obeyed
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    rig.step()
    assert rig.fw.state.armed and len(gcs.acks()) == 1


def _count_gcs_heartbeats(rig: Rig) -> list[int]:
    calls: list[int] = []
    real = rig.fw.gcs_heartbeat

    def counted() -> None:
        calls.append(1)
        real()
    rig.fw.gcs_heartbeat = counted  # type: ignore[method-assign]
    return calls


def test_only_ground_station_heartbeats_keep_the_data_link_alive() -> None:
    rig = Rig()
    calls = _count_gcs_heartbeats(rig)
    rig.peer(_stranger(1), sysid=42).send(_heartbeat(mav.MAV_TYPE_QUADROTOR))  # another vehicle
    rig.peer(_stranger(2), sysid=43, compid=191).send(_heartbeat(mav.MAV_TYPE_ONBOARD_CONTROLLER))
    rig.peer(_stranger(3), sysid=1).send(_heartbeat())  # claims to be us
    rig.step()
    assert calls == []
    rig.peer().send(_heartbeat())
    rig.step()
    assert calls == [1]


def test_mav_gcs_sysid_names_the_one_ground_station_that_counts() -> None:
    rig = Rig(MAV_GCS_SYSID=200)
    calls = _count_gcs_heartbeats(rig)
    rig.peer(sysid=255).send(_heartbeat())
    rig.step()
    assert calls == [] and rig.bridge.stats().refused["not_my_gcs"] == 1
    rig.peer(_stranger(1), sysid=200).send(_heartbeat())
    rig.step()
    assert calls == [1]


def test_data_link_loss_fires_while_only_strangers_send_heartbeats() -> None:
    rig = Rig(COM_DL_LOSS_T=1.0, NAV_DLL_ACT=1)
    gcs = rig.peer()
    gcs.send(_heartbeat())
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    gcs.command_long(mav.MAV_CMD_NAV_TAKEOFF)
    rig.step()
    assert rig.fw.state.armed
    vehicle = rig.peer(_stranger(1), sysid=42)
    for _ in range(15):  # 1.5 s of another vehicle's heartbeats at 10 Hz
        vehicle.send(_heartbeat(mav.MAV_TYPE_QUADROTOR))
        rig.run(0.1)
    assert any("link" in t.lower() for t in gcs.texts())
