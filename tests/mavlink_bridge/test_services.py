"""PING, TIMESYNC, MAVLink-FTP, GCS heartbeat, offboard setpoints, STATUSTEXT."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.events import Severity
from fcu.modes import FlightMode
from tests.mavlink_bridge.helpers import Rig


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.step(3)
    return r


def test_ping_reply_mavsdk_style(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_ping_message(123456789, 42, 0, 0))
    gcs.send(mav.MAVLink_ping_message(5, 43, 1, 1))  # a reply to someone's ping: not answered
    rig.poll()
    (pong,) = gcs.take("PING")
    assert (pong.time_usec, pong.seq, pong.target_system, pong.target_component) == (123456789, 42, 255, 190)


def test_timesync_reply_carries_simulated_ns(rig: Rig) -> None:
    gcs = rig.peer()
    rig.step(997)  # t = 1.0 s
    gcs.send(mav.MAVLink_timesync_message(0, 777))
    gcs.send(mav.MAVLink_timesync_message(5, 778))  # a reply: ignored
    rig.poll()
    (ts,) = gcs.take("TIMESYNC")
    assert (ts.tc1, ts.ts1) == (1_000_000_000, 777)


def test_ftp_is_nak_file_not_found(rig: Rig) -> None:
    gcs = rig.peer()
    payload = [0] * 251
    payload[0:2] = [0xFF, 0xFF]  # seq 65535: the reply's seq wraps to 0
    payload[2], payload[3], payload[4] = 3, 4, 16  # session, OpenFileRO, size
    path = b"@PARAM/param.pck"
    payload[12:12 + len(path)] = list(path)
    gcs.send(mav.MAVLink_file_transfer_protocol_message(0, 1, 1, payload))
    rig.poll()
    (nak,) = gcs.take("FILE_TRANSFER_PROTOCOL")
    p = nak.payload
    assert (p[0] | p[1] << 8, p[2], p[3], p[4], p[5], p[12]) == (0, 3, 129, 1, 4, 10)
    assert (nak.target_system, nak.target_component) == (255, 190)
    payload[0:2], payload[3] = [7, 0], 129  # a NAK from the peer is not answered
    gcs.send(mav.MAVLink_file_transfer_protocol_message(0, 1, 1, payload))
    rig.poll()
    assert gcs.take("FILE_TRANSFER_PROTOCOL") == []


def test_gcs_heartbeat_feeds_the_link_loss_failsafe() -> None:
    rig = Rig(COM_DL_LOSS_T=1.0, NAV_DLL_ACT=1)
    gcs = rig.peer()
    rig.fw.arm()
    gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_ONBOARD_CONTROLLER, 8, 0, 0, 4, 3))  # not a GCS
    rig.run(2.0)
    assert rig.fw.mode is FlightMode.STABILIZED  # no GCS heartbeat seen yet: no failsafe armed
    for _ in range(3):
        gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 8, 0, 0, 4, 3))
        rig.run(0.5)
    assert rig.fw.mode is FlightMode.STABILIZED
    rig.run(1.2)  # heartbeats stop
    assert rig.fw.mode is FlightMode.AUTO_LOITER
    assert "GCS link lost: HOLD" in gcs.texts()


def _q(roll: float) -> list[float]:
    return [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]


def test_offboard_setpoints_and_their_refusals(rig: Rig) -> None:
    gcs = rig.peer()
    rig.fw.arm()
    gcs.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, 7, _q(0.2), 0, 0, 0, 0.5),
             mav.MAVLink_set_position_target_local_ned_message(
                 0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0xFFF & ~4, 0, 0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 129.0, 6.0)
    rig.step(2)
    assert rig.fw.mode is FlightMode.OFFBOARD
    assert rig.fw.setpoint == pytest.approx([0.2, 0.0, 0.0, 3.0])
    assert gcs.texts() == ["armed", "mode OFFBOARD"]
    refused = [
        mav.MAVLink_set_attitude_target_message(0, 1, 1, 7, [math.nan, 0, 0, 1], 0, 0, 0, 0.5),
        mav.MAVLink_set_attitude_target_message(0, 1, 1, 7, [0.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5),
        mav.MAVLink_set_attitude_target_message(0, 1, 1, 7, [2.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5),
        # attitude and every body rate ignored: nothing to fly
        mav.MAVLink_set_attitude_target_message(0, 1, 1, 128 | 7, _q(0.5), 0, 0, 0, 0.5),
        mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0xFFF & ~4, 0, 0, math.inf,
                                                          0, 0, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0xFFF, 0, 0, -9.0,
                                                          0, 0, 0, 0, 0, 0, 0, 0),  # all ignored
        mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, mav.MAV_FRAME_BODY_NED, 0xFFF & ~4, 0, 0,
                                                          -9.0, 0, 0, 0, 0, 0, 0, 0, 0),
    ]
    gcs.send(*refused)
    gcs.send(*refused)  # again at once: counted, but one STATUSTEXT per reason per second
    rig.step(2)
    assert rig.fw.setpoint == pytest.approx([0.2, 0.0, 0.0, 3.0])
    assert rig.bridge.stats().refused == {"bad_quaternion": 6, "attitude_ignored": 2, "nan_setpoint": 2,
                                          "nothing_given": 2, "unsupported_frame": 2}
    assert len(gcs.texts()) == 5
    gcs.send(mav.MAVLink_set_position_target_local_ned_message(  # 1 m up from where it is now
        0, 1, 1, mav.MAV_FRAME_LOCAL_OFFSET_NED, 0xFFF & ~4, 0, 0, -1.0, 0, 0, 0, 0, 0, 0, 0, 0))
    z_now = rig.emu.snapshot.z_m
    rig.step()
    assert rig.fw.setpoint[3] == pytest.approx(z_now + 1.0)


def test_long_firmware_events_are_chunked(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.poll()
    text = "control failure (a very long explanation that does not fit in fifty bytes): motors stopped"
    rig.fw._event(Severity.CRITICAL, text)  # queued as the firmware's own failsafe queues it
    rig.step()
    msgs = gcs.take("STATUSTEXT")
    assert len(msgs) == 2 and {m.id for m in msgs} != {0} and [m.chunk_seq for m in msgs] == [0, 1]
    assert {m.severity for m in msgs} == {2}
    assert "".join(m.text for m in msgs) == text
    assert not rig.fw.has_events  # drained
