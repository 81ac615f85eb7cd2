"""MAV_CMD_INJECT_FAILURE over the bridge, as PX4 answers it, and the link fault on the wire."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.faults import FailureType, FailureUnit, Fault
from mavlink_bridge.params import int32_to_wire
from tests.mavlink_bridge.helpers import GCS_ADDR, NAN, FakeRig, Peer, Rig

ACCEPTED, DENIED, UNSUPPORTED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED, mav.MAV_RESULT_UNSUPPORTED
INJECT = mav.MAV_CMD_INJECT_FAILURE


def _inject(rig: Rig, peer: Peer, unit: float, ftype: float, instance: float = NAN) -> tuple[int, list[str]]:
    peer.command_long(INJECT, unit, ftype, instance)
    rig.poll()
    rig.step(2)
    acks = peer.acks()
    assert len(acks) == 1 and acks[0].command == INJECT, acks
    return int(acks[0].result), peer.texts()


def test_denied_while_sys_failure_en_is_0_then_accepted_after_a_param_set() -> None:
    rig = Rig(plant="nonlinear")
    rig.step(5)
    gcs = rig.peer(GCS_ADDR)
    result, texts = _inject(rig, gcs, mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF, 0)
    assert result == DENIED and any("SYS_FAILURE_EN is 0" in t for t in texts), texts
    assert not rig.fw.faults.active
    one = int32_to_wire(1)  # INT32 bytewise in the float, as MAVSDK and QGC send it to PX4
    gcs.send(mav.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", one, mav.MAV_PARAM_TYPE_INT32))
    rig.poll()
    assert [m.param_value for m in gcs.take("PARAM_VALUE")] == [one]
    result, texts = _inject(rig, gcs, mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF, 0)
    assert result == ACCEPTED and "failure injected: gps off" in texts, texts
    assert rig.fw.faults.active == (Fault(FailureUnit.GPS, FailureType.OFF, 1),)
    result, texts = _inject(rig, gcs, mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OK)
    assert result == ACCEPTED and "failure cleared: gps ok" in texts and not rig.fw.faults.active


@pytest.mark.parametrize(("plant", "unit", "ftype", "instance"), [
    ("nonlinear", mav.FAILURE_UNIT_SYSTEM_BATTERY, mav.FAILURE_TYPE_OFF, 0),
    ("nonlinear", mav.FAILURE_UNIT_SENSOR_AIRSPEED, mav.FAILURE_TYPE_WRONG, 0),
    ("nonlinear", mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 5),
    ("nonlinear", mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL, mav.FAILURE_TYPE_GARBAGE, 0),
    ("nonlinear", mav.FAILURE_UNIT_SENSOR_GYRO, mav.FAILURE_TYPE_OFF, 2),
    ("nonlinear", 42, mav.FAILURE_TYPE_OFF, 0),
    ("paper", mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 1),
    ("paper", mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF, 0),
])
def test_what_is_not_simulated_is_unsupported(plant: str, unit: int, ftype: int, instance: int) -> None:
    rig = Rig(plant=plant, SYS_FAILURE_EN=1)
    rig.step(5)
    gcs = rig.peer(GCS_ADDR)
    result, texts = _inject(rig, gcs, unit, ftype, instance)
    assert result == UNSUPPORTED and any("failure injection refused" in t for t in texts), texts
    assert not rig.fw.faults.active


@pytest.mark.parametrize(("unit", "ftype", "instance"), [
    (mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_WRONG, 2),
    (mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 0),
    (mav.FAILURE_UNIT_SENSOR_GYRO, mav.FAILURE_TYPE_STUCK, 1),
    (mav.FAILURE_UNIT_SENSOR_ACCEL, mav.FAILURE_TYPE_GARBAGE, NAN),
    (mav.FAILURE_UNIT_SENSOR_MAG, mav.FAILURE_TYPE_SLOW, 0),
    (mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_DELAYED, 0),
    (mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_INTERMITTENT, 0),
    (mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL, mav.FAILURE_TYPE_INTERMITTENT, 0),
])
def test_what_is_simulated_is_accepted(unit: int, ftype: int, instance: float) -> None:
    rig = Rig(plant="nonlinear", SYS_FAILURE_EN=1)
    rig.step(5)
    gcs = rig.peer(GCS_ADDR)
    result, texts = _inject(rig, gcs, unit, ftype, instance)
    assert result == ACCEPTED and any(t.startswith("failure injected: ") for t in texts), texts
    units = {f.unit for f in rig.fw.faults.active}
    assert units == {FailureUnit(unit)}


def test_a_parameter_that_is_not_a_number_is_denied() -> None:
    rig = Rig(plant="nonlinear", SYS_FAILURE_EN=1)
    rig.step(5)
    gcs = rig.peer(GCS_ADDR)
    result, texts = _inject(rig, gcs, NAN, mav.FAILURE_TYPE_OFF)
    assert result == DENIED and any("param1 (failure unit)" in t for t in texts), texts


def test_a_link_fault_stops_input_and_output_and_the_data_link_failsafe_follows() -> None:
    rig = Rig(plant="nonlinear", SYS_FAILURE_EN=1, COM_DL_LOSS_T=1.0, NAV_DLL_ACT=3)
    rig.step(5)
    gcs = rig.peer(GCS_ADDR)
    heartbeat = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    gcs.send(heartbeat)
    rig.poll()
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    rig.poll()
    rig.step(10)
    assert rig.fw.state.armed and len(gcs.acks()) == 1
    result, _ = _inject(rig, gcs, mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL, mav.FAILURE_TYPE_OFF, 0)
    assert result == ACCEPTED  # the ACK went out before the link went down
    gcs.take()
    for _ in range(20):  # 2 s: the GCS keeps sending heartbeats, none arrives
        gcs.send(heartbeat)
        rig.run(0.1)
    assert gcs.take() == []  # nothing out, not even HEARTBEAT
    assert rig.bridge.stats().refused.get("link_fault", 0) >= 20
    assert not rig.fw.state.armed  # NAV_DLL_ACT 3 after COM_DL_LOSS_T: landed where it stood, disarmed
    rig.fw.inject_failure(FailureUnit.MAVLINK_SIGNAL, FailureType.OK, 0)  # the scenario's "ok"
    rig.run(1.5)  # a HEARTBEAT a second
    got = gcs.take()
    assert any(m.get_type() == "HEARTBEAT" for m in got)
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert "GCS link lost: LAND" in texts, texts  # what happened meanwhile, once the link is back


def test_the_command_hands_the_firmware_unit_type_and_instance() -> None:
    rig = FakeRig()
    gcs = rig.peer(GCS_ADDR)
    gcs.command_long(INJECT, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_WRONG, 3)
    rig.poll()
    gcs.command_long(INJECT, mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_OFF)  # instance NaN: all
    rig.poll()
    assert [c.args for c in rig.fw.named("inject_failure")] == [(101, 4, 3), (3, 1, 0)]
    assert [a.result for a in gcs.acks()] == [ACCEPTED, ACCEPTED]


def test_a_lost_sensor_is_unhealthy_in_sys_status_as_on_px4() -> None:
    rig = Rig(plant="nonlinear", SYS_FAILURE_EN=1)
    rig.step(5)
    gcs = rig.peer(GCS_ADDR)
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.poll()
    rig.run(1.1)
    before = gcs.take("SYS_STATUS")[-1]
    gps, baro = mav.MAV_SYS_STATUS_SENSOR_GPS, mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    prearm = mav.MAV_SYS_STATUS_PREARM_CHECK
    assert before.onboard_control_sensors_health & (gps | baro | prearm) == gps | baro | prearm
    _inject(rig, gcs, mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF, 0)
    _inject(rig, gcs, mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_STUCK, 0)  # not detected
    rig.run(1.1)
    after = gcs.take("SYS_STATUS")[-1]
    assert after.onboard_control_sensors_present & gps
    assert after.onboard_control_sensors_health & (gps | baro | prearm) == baro
