"""What QGroundControl, MAVSDK and MAVProxy send at connect, and the answers each needs."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.modes import FlightMode
from tests.mavlink_bridge.helpers import NAN, Rig

ACCEPTED, UNSUPPORTED = 0, 3


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.step(3)
    return r


def test_heartbeat_content_and_1_hz_by_simulated_time(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.run(5.0)
    hbs = gcs.take("HEARTBEAT")
    assert len(hbs) == 5  # first at the first publish after the peer is known, then every 1 s
    hb = hbs[0]
    assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status) == (
        mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        FlightMode.STABILIZED.custom_mode, mav.MAV_STATE_STANDBY)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    rig.fw.arm()
    rig.run(1.0)
    (hb,) = gcs.take("HEARTBEAT")
    assert hb.base_mode == mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mav.MAV_STATE_ACTIVE


def _ack_then(gcs_msgs: list[mav.MAVLink_message], kind: str) -> mav.MAVLink_message:
    kinds = [m.get_type() for m in gcs_msgs if m.get_type() in ("COMMAND_ACK", kind)]
    assert kinds == ["COMMAND_ACK", kind]  # the ACK first, then the message
    ack = next(m for m in gcs_msgs if m.get_type() == "COMMAND_ACK")
    assert ack.result == ACCEPTED
    return next(m for m in gcs_msgs if m.get_type() == kind)


@pytest.mark.parametrize("how", ["request_message", "capabilities_command"])
def test_autopilot_version(rig: Rig, how: str) -> None:
    gcs = rig.peer()
    if how == "request_message":
        gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    else:
        gcs.command_long(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0)
    rig.poll()
    av = _ack_then(gcs.take(), "AUTOPILOT_VERSION")
    caps = av.capabilities
    for bit in (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
                mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT, mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE):
        assert caps & bit, bit
    for bit in (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE, mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY,
                mav.MAV_PROTOCOL_CAPABILITY_FTP):
        assert not caps & bit, bit
    assert av.flight_sw_version & 0xFF == 0xFF  # release type


@pytest.mark.parametrize("msg_id", [435, 397, 395, 300, 12345])
def test_request_message_for_ids_not_served_is_unsupported(rig: Rig, msg_id: int) -> None:
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, float(msg_id))
    rig.poll()
    (ack,) = gcs.acks()
    assert ack.result == UNSUPPORTED
    assert [m.get_type() for m in gcs.take()] == []


def test_home_position_on_request_mavsdk_and_mavproxy(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)  # MAVSDK
    rig.poll()
    home = _ack_then(gcs.take(), "HOME_POSITION")
    assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)
    gcs.command_long(mav.MAV_CMD_GET_HOME_POSITION)  # MAVProxy, every 2 s
    rig.poll()
    _ack_then(gcs.take(), "HOME_POSITION")


def test_request_message_before_the_first_tick_answers_at_the_first_publish() -> None:
    rig = Rig()
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_ATTITUDE)
    rig.poll()
    assert [m.get_type() for m in gcs.take()] == ["COMMAND_ACK"]
    rig.step()
    assert gcs.take("ATTITUDE")


def test_request_message_broadcast_response(rig: Rig) -> None:
    gcs, other = rig.peer(), rig.peer(("127.0.0.1", 9999))
    other.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.poll()
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION,
                     NAN, NAN, NAN, NAN, NAN, 2.0)  # param7 2: broadcast
    rig.poll()
    assert gcs.take("HOME_POSITION") and other.take("HOME_POSITION")


def test_param_request_list_sends_every_parameter_spread_over_ticks(rig: Rig) -> None:
    gcs = rig.peer()
    names = rig.table.names()
    gcs.send(mav.MAVLink_param_request_list_message(1, 1))
    rig.step()
    first = gcs.take("PARAM_VALUE")
    assert 0 < len(first) < len(names)  # bounded per tick
    rig.step(len(names))
    values = first + gcs.take("PARAM_VALUE")
    assert [v.param_index for v in values] == list(range(len(names)))
    assert [v.param_id for v in values] == names
    assert {v.param_count for v in values} == {len(names)}
    assert {v.param_type for v in values} <= {mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32}
    assert len(names) > 50  # QGC needs a non-empty table


def test_mission_request_list_gets_count_zero_of_the_same_type(rig: Rig) -> None:
    gcs = rig.peer()
    for mission_type in (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE,
                         mav.MAV_MISSION_TYPE_RALLY):
        gcs.send(mav.MAVLink_mission_request_list_message(1, 1, mission_type))
        rig.poll()
        (count,) = gcs.take("MISSION_COUNT")
        assert (count.count, count.mission_type, count.target_system, count.target_component) == (
            0, mission_type, 255, 190)


def test_an_upload_is_refused_at_once_and_clear_all_is_accepted(rig: Rig) -> None:
    """A fence or rally upload (MISSION_COUNT) got no answer: clients waited out their
    timeouts. Now MISSION_ACK UNSUPPORTED at once; MISSION_CLEAR_ALL is ACCEPTED. (Missions
    are uploaded and flown: tests/mavlink_bridge/test_mission.py.)"""
    gcs = rig.peer()
    for mission_type in (mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY):
        gcs.send(mav.MAVLink_mission_count_message(1, 1, 3, mission_type))
        rig.poll()
        (ack,) = gcs.take("MISSION_ACK")
        assert (ack.type, ack.mission_type, ack.target_system, ack.target_component) == (
            mav.MAV_MISSION_UNSUPPORTED, mission_type, 255, 190)
        assert gcs.take("MISSION_REQUEST_INT") == []
        gcs.send(mav.MAVLink_mission_clear_all_message(1, 1, mission_type))
        rig.poll()
        (ack,) = gcs.take("MISSION_ACK")
        assert (ack.type, ack.mission_type) == (mav.MAV_MISSION_ACCEPTED, mission_type)
    gcs.send(mav.MAVLink_mission_count_message(7, 1, 3, mav.MAV_MISSION_TYPE_MISSION))  # another vehicle's
    rig.poll()
    assert gcs.take("MISSION_ACK") == []
    assert rig.bridge.stats().refused["mission_upload"] == 2


def test_qgc_connection_sequence(rig: Rig) -> None:
    """The order QGroundControl walks through: every step answered, parameters complete."""
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    gcs.command_long(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0)
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, 435.0)
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, 397.0)
    gcs.send(mav.MAVLink_param_request_list_message(1, 0))
    gcs.send(mav.MAVLink_mission_request_list_message(1, 1, mav.MAV_MISSION_TYPE_MISSION))
    rig.run(2.0)  # HOME_POSITION streams at 0.5 Hz
    msgs = gcs.take()
    acks = [(m.command, m.result) for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert acks == [(512, ACCEPTED), (520, ACCEPTED), (512, UNSUPPORTED), (512, UNSUPPORTED)]
    kinds = {m.get_type() for m in msgs}
    assert {"HEARTBEAT", "AUTOPILOT_VERSION", "MISSION_COUNT", "SYS_STATUS", "ATTITUDE",
            "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "HOME_POSITION", "EXTENDED_SYS_STATE"} <= kinds
    params = [m for m in msgs if m.get_type() == "PARAM_VALUE"]
    assert sorted(p.param_index for p in params) == list(range(len(rig.table.names())))
    assert all(math.isfinite(f) for m in msgs if m.get_type() != "PARAM_VALUE"
               for f in (getattr(m, n) for n in m.get_fieldnames()) if isinstance(f, float))
