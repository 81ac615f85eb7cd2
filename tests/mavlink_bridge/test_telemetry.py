"""Telemetry streams: rates by simulated time, SET_MESSAGE_INTERVAL, content and frames."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.modes import FlightMode, VehicleState
from mavlink_bridge import DEFAULT_HOME, MavlinkBridge, MemoryLink
from mavlink_bridge.frames import local_from_global, paper_euler_from_frd_quaternion
from mavlink_bridge.telemetry import (
    POSITION_TARGET_MASK,
    POSITION_TARGET_Z_ONLY_MASK,
    SETPOINT_TIME_NAME,
    STREAMS,
)
from plant.axes import PlantKind
from tests.mavlink_bridge.helpers import GCS_ADDR, NAN, Rig, all_floats, decode, snapshot

ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.peer().send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    r.step()
    r.peers[GCS_ADDR].take()
    return r


def test_default_rates_over_simulated_time(rig: Rig) -> None:
    rig.run(2.0)
    counts = Counter(m.get_type() for m in rig.peers[GCS_ADDR].take())
    expected = {s.name: s.default_rate_hz * 2.0 for s in STREAMS if not s.each}
    for name, n in expected.items():
        assert abs(counts[name] - n) <= 1, (name, counts[name], n)
    assert expected["ATTITUDE"] == 100 and expected["HEARTBEAT"] == 2
    assert counts["UNKNOWN_194"] == 0  # PID_TUNING (ArduPilot's dialect): no axis selected by default


def _set_interval(rig: Rig, msg_id: float, interval_us: float) -> tuple[int, int | None]:
    gcs = rig.peers[GCS_ADDR]
    gcs.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)
    rig.poll()
    (ack,) = gcs.acks()
    replies = gcs.take("MESSAGE_INTERVAL")
    return ack.result, (replies[0].interval_us if replies else None)


def _count_over(rig: Rig, kind: str, seconds: float) -> int:
    rig.peers[GCS_ADDR].take()
    rig.run(seconds)
    return len(rig.peers[GCS_ADDR].take(kind))


def test_set_message_interval_changes_the_rate(rig: Rig) -> None:
    assert _set_interval(rig, mav.MAVLINK_MSG_ID_ATTITUDE, 4000) == (ACCEPTED, 4000)  # the grader's 250 Hz
    assert _count_over(rig, "ATTITUDE", 1.0) == 250
    assert _set_interval(rig, mav.MAVLINK_MSG_ID_ATTITUDE_TARGET, 100) == (ACCEPTED, 1000)  # clamped
    assert _count_over(rig, "ATTITUDE_TARGET", 1.0) == 1000
    assert _set_interval(rig, mav.MAVLINK_MSG_ID_ATTITUDE, -1) == (ACCEPTED, -1)
    assert _count_over(rig, "ATTITUDE", 1.0) == 0
    assert _set_interval(rig, mav.MAVLINK_MSG_ID_ATTITUDE, 0) == (ACCEPTED, 20000)
    assert _count_over(rig, "ATTITUDE", 1.0) == 50
    assert _set_interval(rig, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 200_000) == (ACCEPTED, 200_000)  # MAVSDK
    assert _count_over(rig, "EXTENDED_SYS_STATE", 1.0) == 5


def test_set_message_interval_refusals(rig: Rig) -> None:
    assert _set_interval(rig, 435, 1000) == (UNSUPPORTED, None)
    assert _set_interval(rig, mav.MAVLINK_MSG_ID_ATTITUDE, NAN) == (DENIED, None)
    assert _set_interval(rig, NAN, 1000) == (DENIED, None)
    assert _set_interval(rig, mav.MAVLINK_MSG_ID_ATTITUDE, -2) == (DENIED, None)
    assert rig.bridge.interval_us(mav.MAVLINK_MSG_ID_ATTITUDE) == 20000


def test_message_interval_queries(rig: Rig) -> None:
    gcs = rig.peers[GCS_ADDR]
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL,
                     mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
    gcs.command_long(mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    rig.poll()
    replies = [(m.message_id, m.interval_us) for m in gcs.take("MESSAGE_INTERVAL")]
    assert replies == [(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 33333),
                       (mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0)]  # 0: not a stream
    # MESSAGE_INTERVAL.message_id is 16 bits: a larger id is refused, not a pack error (found by hypothesis).
    gcs.acks()
    gcs.command_long(mav.MAV_CMD_GET_MESSAGE_INTERVAL, 70000.0)
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL, 70000.0)
    rig.poll()
    assert [a.result for a in gcs.acks()] == [DENIED, DENIED]
    assert gcs.take("MESSAGE_INTERVAL") == [] and rig.bridge.stats().encode_errors == 0


def _publish_one(snap: object, **bridge_kw: object) -> dict[str, mav.MAVLink_message]:
    """Every stream's message for one hand-built snapshot."""
    rig = Rig()
    link = MemoryLink("one", default_peer=GCS_ADDR)
    bridge = MavlinkBridge(rig.fw, [link], loop_rate_hz=1000.0,
                           **bridge_kw)  # type: ignore[arg-type]
    bridge.publish(snap, 1.0)  # type: ignore[arg-type]
    out = {}
    for data, _ in link.take():
        for m in decode(data):
            out[m.get_type()] = m
    out["_stats"] = bridge.stats()  # type: ignore[assignment]
    return out


def test_frames_and_units_of_the_attitude_and_position_messages() -> None:
    snap = snapshot(roll_rad=0.1, pitch_rad=0.2, yaw_rad=0.3, roll_rate_radps=1.0, pitch_rate_radps=2.0,
                    yaw_rate_radps=3.0, x_m=111.0, y_m=-50.0, z_m=10.0, vx_mps=1.0, vy_mps=2.0, vz_mps=3.0,
                    time_s=12.3456)
    out = _publish_one(snap)
    att = out["ATTITUDE"]
    assert att.time_boot_ms == 12346
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((0.1, -0.2, -0.3), abs=1e-6)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((1.0, -2.0, -3.0), abs=1e-6)
    aq = out["ATTITUDE_QUATERNION"]
    assert paper_euler_from_frd_quaternion((aq.q1, aq.q2, aq.q3, aq.q4)) == pytest.approx((0.1, 0.2, 0.3),
                                                                                        abs=1e-6)
    lp = out["LOCAL_POSITION_NED"]
    assert (lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz) == pytest.approx((111.0, 50.0, -10.0, 1.0, -2.0, -3.0))
    gp = out["GLOBAL_POSITION_INT"]
    assert gp.lat == round((47.397742 + math.degrees(111.0 / 6378137.0)) * 1e7)
    assert gp.lon > 85455940  # east of home (y = -50 m is to the right)
    assert (gp.alt, gp.relative_alt) == (498000, 10000)
    assert (gp.vx, gp.vy, gp.vz) == (100, -200, -300)
    assert gp.hdg == round(math.degrees(-0.3) * 100) % 36000


def test_targets_carry_the_setpoint_and_the_current_time() -> None:
    snap = snapshot(setpoint=(0.1, -0.05, 0.2, 3.0), setpoint_time_s=0.5, time_s=0.75)
    out = _publish_one(snap)
    at = out["ATTITUDE_TARGET"]
    assert at.time_boot_ms == 750
    assert paper_euler_from_frd_quaternion(tuple(at.q)) == pytest.approx((0.1, -0.05, 0.2), abs=1e-6)
    pt = out["POSITION_TARGET_LOCAL_NED"]
    assert (pt.time_boot_ms, pt.coordinate_frame, pt.z) == (750, mav.MAV_FRAME_LOCAL_NED, -3.0)
    assert not pt.type_mask & mav.POSITION_TARGET_TYPEMASK_Z_IGNORE
    assert pt.type_mask & mav.POSITION_TARGET_TYPEMASK_X_IGNORE
    mark = out["NAMED_VALUE_INT"]
    assert (mark.time_boot_ms, mark.name, mark.value) == (750, SETPOINT_TIME_NAME, 500)


def test_position_targets_carry_the_outer_loops_reference() -> None:
    """Nonlinear plant: x, y and the velocity are the outer loop's references, z the altitude setpoint."""
    snap = snapshot(plant=PlantKind.NONLINEAR, setpoint=(0.0, 0.0, 0.3, 4.0),
                    target_position=(10.0, -5.0, 3.9), target_velocity=(1.0, 2.0, 0.5), target_active=True,
                    time_s=2.0)
    out = _publish_one(snap)
    pt = out["POSITION_TARGET_LOCAL_NED"]
    assert (pt.x, pt.y, pt.z, pt.vx, pt.vy, pt.vz) == pytest.approx((10.0, 5.0, -4.0, 1.0, -2.0, -0.5))
    assert pt.yaw == pytest.approx(-0.3) and pt.type_mask == POSITION_TARGET_MASK
    for bit in (1, 2, 4, 8, 16, 32, 1024):  # position, velocity and yaw given
        assert not pt.type_mask & bit
    gt = out["POSITION_TARGET_GLOBAL_INT"]
    assert (gt.time_boot_ms, gt.coordinate_frame, gt.type_mask) == (2000, mav.MAV_FRAME_GLOBAL_INT,
                                                                     POSITION_TARGET_MASK)
    north, east, up = local_from_global(gt.lat_int / 1e7, gt.lon_int / 1e7, gt.alt, DEFAULT_HOME)
    assert (north, east, up) == pytest.approx((10.0, 5.0, 4.0), abs=0.02)
    assert (gt.vx, gt.vy, gt.vz, gt.yaw) == pytest.approx((1.0, -2.0, -0.5, -0.3))
    # The outer loop not flying (OFFBOARD attitude): the altitude setpoint and yaw only.
    idle = _publish_one(dataclasses.replace(snap, target_active=False))["POSITION_TARGET_LOCAL_NED"]
    assert idle.type_mask == POSITION_TARGET_Z_ONLY_MASK and idle.z == pytest.approx(-4.0)


def test_a_setpoint_older_than_30_s_is_stamped_with_the_current_time() -> None:
    """MAVProxy prints "Time has wrapped" for a time_boot_ms 30 s behind its clock."""
    out = _publish_one(snapshot(setpoint=(0.1, 0.0, 0.0, 2.0), setpoint_time_s=1.0, time_s=45.0))
    for name in ("ATTITUDE", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "LOCAL_POSITION_NED",
                 "GLOBAL_POSITION_INT", "NAMED_VALUE_INT"):
        assert out[name].time_boot_ms == 45000, name
    assert out["NAMED_VALUE_INT"].value == 1000  # the step instant, in a message of its own


def test_the_step_instant_wraps_as_time_boot_ms() -> None:
    late = 2**32 / 1000.0 - 1.0  # 1 s before time_boot_ms wraps
    out = _publish_one(snapshot(setpoint_time_s=late, time_s=late + 2.0))
    assert out["NAMED_VALUE_INT"].value % 2**32 == round(late * 1000)
    assert out["ATTITUDE_TARGET"].time_boot_ms == round((late + 2.0) * 1000) % 2**32


def test_a_setpoint_step_time_is_readable_from_its_named_value(rig: Rig) -> None:
    gcs = rig.peers[GCS_ADDR]
    _set_interval(rig, mav.MAVLINK_MSG_ID_ATTITUDE_TARGET, 1000)
    _set_interval(rig, mav.MAVLINK_MSG_ID_NAMED_VALUE_INT, 1000)
    rig.fw.arm()
    rig.step(10)
    q = [math.cos(0.05), math.sin(0.05), 0.0, 0.0]  # FRD roll 0.1 rad
    gcs.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, 7, q, 0, 0, 0, 0.5))
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0)
    rig.step(50)
    targets = gcs.take("ATTITUDE_TARGET")
    stepped = [t for t in targets
               if paper_euler_from_frd_quaternion(tuple(t.q))[0] == pytest.approx(0.1, abs=1e-6)]
    assert stepped, "the new setpoint never showed"
    step_ms = round(rig.fw.setpoint_t_s * 1000)
    assert step_ms <= stepped[0].time_boot_ms <= step_ms + 1  # at 1 kHz: sent within a tick of the step
    assert [t.time_boot_ms for t in stepped] == sorted({t.time_boot_ms for t in stepped})  # the clock runs
    assert targets.index(stepped[0]) > 0  # earlier messages carried the old setpoint
    marks = [m for m in gcs.take("NAMED_VALUE_INT") if m.time_boot_ms >= stepped[0].time_boot_ms]
    assert marks and {m.value for m in marks} == {step_ms}


def test_extended_sys_state_landed_state(rig: Rig) -> None:
    """The paper plants have no ground: neither on it nor in the air (UNDEFINED), armed or not."""
    gcs = rig.peers[GCS_ADDR]

    def landed() -> int:
        rig.run(0.5)
        return int(gcs.take("EXTENDED_SYS_STATE")[-1].landed_state)

    assert landed() == mav.MAV_LANDED_STATE_UNDEFINED
    rig.fw.arm()
    assert landed() == mav.MAV_LANDED_STATE_UNDEFINED
    rig.fw.set_mode(FlightMode.AUTO_LAND)
    assert rig.fw.state is VehicleState.LANDING
    assert landed() == mav.MAV_LANDED_STATE_UNDEFINED


def test_extended_sys_state_landed_state_on_the_nonlinear_plant() -> None:
    """Armed on the ground it stays ON_GROUND (rotors idle) until it takes off."""
    rig = Rig(plant="nonlinear")
    rig.peer().send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.step()
    gcs = rig.peers[GCS_ADDR]

    def landed(seconds: float = 0.5) -> int:
        rig.run(seconds)
        return int(gcs.take("EXTENDED_SYS_STATE")[-1].landed_state)

    assert landed() == mav.MAV_LANDED_STATE_ON_GROUND
    rig.fw.arm()
    assert landed() == mav.MAV_LANDED_STATE_ON_GROUND
    rig.fw.takeoff(2.0)
    assert landed(1.0) == mav.MAV_LANDED_STATE_TAKEOFF
    assert landed(5.0) == mav.MAV_LANDED_STATE_IN_AIR
    rig.fw.land()
    assert landed() == mav.MAV_LANDED_STATE_LANDING
    assert landed(8.0) == mav.MAV_LANDED_STATE_ON_GROUND and not rig.fw.state.armed


def test_sys_status_battery_servo() -> None:
    out = _publish_one(snapshot())
    ss = out["SYS_STATUS"]
    for bit in (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO, mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                mav.MAV_SYS_STATUS_SENSOR_3D_MAG, mav.MAV_SYS_STATUS_SENSOR_GPS,
                mav.MAV_SYS_STATUS_PREARM_CHECK):
        assert ss.onboard_control_sensors_present & bit and ss.onboard_control_sensors_health & bit, bit
    assert not ss.onboard_control_sensors_enabled & mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS  # disarmed
    assert not ss.onboard_control_sensors_present & mav.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    fence = mav.MAV_SYS_STATUS_GEOFENCE  # no geofence is kept: not present, no health bit
    assert not (ss.onboard_control_sensors_present | ss.onboard_control_sensors_health) & fence
    assert (ss.voltage_battery, ss.battery_remaining) == (16800, 100)
    bs = out["BATTERY_STATUS"]
    assert bs.voltages[:5] == [4200, 4200, 4200, 4200, 65535] and bs.battery_remaining == 100
    assert out["SERVO_OUTPUT_RAW"].servo1_raw == 0  # paper plants: no rotors
    assert out["ACTUATOR_OUTPUT_STATUS"].active == 0
    xy = mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL  # no outer loop on the paper plants
    assert not (ss.onboard_control_sensors_present | ss.onboard_control_sensors_health) & xy
    nonlinear = _publish_one(snapshot(plant=PlantKind.NONLINEAR))["SYS_STATUS"]
    assert nonlinear.onboard_control_sensors_present & nonlinear.onboard_control_sensors_health & xy


def test_rotor_outputs_on_the_nonlinear_plant() -> None:
    rig = Rig(plant="nonlinear")
    top = rig.fw.airframe.omega_max_radps
    out = _publish_one(snapshot(plant="nonlinear", rotor_radps=(0.0, top / 2, top, 2 * top),
                                roll_rad=1.0))
    so = out["SERVO_OUTPUT_RAW"]
    assert (so.servo1_raw, so.servo2_raw, so.servo3_raw, so.servo4_raw) == (1000, 1500, 2000, 2000)
    ao = out["ACTUATOR_OUTPUT_STATUS"]
    assert ao.active == 0xF and ao.actuator[:4] == pytest.approx([0.0, top / 2, top, 2 * top])
    assert not out["SYS_STATUS"].onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK  # tilted


def test_non_finite_snapshot_values_never_reach_the_wire() -> None:
    snap = snapshot(roll_rad=math.nan, x_m=math.inf, vz_mps=-math.inf, time_s=math.nan,
                    rotor_radps=(math.nan, 1.0, 2.0, 3.0), setpoint=(math.nan, 0.0, 0.0, math.inf),
                    setpoint_time_s=math.nan, z_m=1e300, y_m=-1e300)
    out = _publish_one(snap)
    stats = out.pop("_stats")
    # 8 non-finite snapshot values; y, z = ±1e300 overflow float32 in LOCAL_POSITION_NED, z in VFR_HUD's alt.
    assert stats.nonfinite_sanitized == 8 + 2 + 1  # type: ignore[attr-defined]
    assert stats.encode_errors == 0  # type: ignore[attr-defined]
    assert set(out) >= {s.name for s in STREAMS if not s.each}  # PID_TUNING: no axis selected
    for msg in out.values():
        assert all(math.isfinite(f) for f in all_floats(msg)), msg
    assert out["GLOBAL_POSITION_INT"].relative_alt == 2**31 - 1  # huge but finite: clamped to the field


_keyed = [s for s in STREAMS if s.key is not None]


@pytest.mark.parametrize("stream", _keyed, ids=lambda s: s.name)
def test_equal_keys_build_equal_messages(stream: object) -> None:
    """A keyed stream's message depends on nothing but its key (the bridge re-sends it)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from mavlink_bridge.telemetry import Stream, TelemetryInput

    assert isinstance(stream, Stream) and stream.key is not None
    finite = st.floats(-10.0, 10.0)
    quad = st.tuples(finite, finite, finite, finite)
    modes, states = st.sampled_from(list(FlightMode)), st.sampled_from(list(VehicleState))

    @settings(max_examples=60, deadline=None)
    @given(a=st.tuples(finite, finite, finite, quad, quad, st.floats(0.0, 100.0), modes, states),
           b=st.tuples(finite, finite, finite, quad, quad, st.floats(0.0, 100.0), modes, states),
           plant=st.sampled_from(["paper", "nonlinear"]))
    def check(a: tuple, b: tuple, plant: str) -> None:  # type: ignore[type-arg]
        def inp(v: tuple) -> TelemetryInput:  # type: ignore[type-arg]
            snap = snapshot(time_s=v[5] + 1.0, roll_rad=v[0], pitch_rad=v[1], yaw_rad=v[2], rotor_radps=v[3],
                            setpoint=v[4], setpoint_time_s=v[5], plant=plant)
            return TelemetryInput(snap, v[6], v[7], (47.0, 8.0, 400.0), 575.0)
        ia, ib = inp(a), inp(b)
        assert stream.key is not None
        if stream.key(ia) == stream.key(ib):
            ma, mb = stream.build(ia), stream.build(ib)
            assert [getattr(ma, f) for f in ma.fieldnames] == [getattr(mb, f) for f in mb.fieldnames]

    check()
    # The key does see a change of what the message carries.
    base = TelemetryInput(snapshot(setpoint=(0.1, 0.2, 0.3, 4.0), setpoint_time_s=1.0), FlightMode.OFFBOARD,
                          VehicleState.AIRBORNE, (47.0, 8.0, 400.0), 575.0)
    moved = TelemetryInput(snapshot(setpoint=(0.2, 0.2, 0.3, 5.0), setpoint_time_s=2.0),
                           FlightMode.AUTO_LOITER, VehicleState.LANDING, (47.0, 8.0, 400.0), 575.0)
    if stream.name != "BATTERY_STATUS":  # a constant
        assert stream.key(base) != stream.key(moved)


def test_gps_raw_int_and_vfr_hud_from_the_state() -> None:
    rig = Rig(plant="nonlinear")
    top = rig.fw.airframe.omega_max_radps
    snap = snapshot(plant="nonlinear", x_m=111.0, y_m=-50.0, z_m=10.0, vx_mps=3.0, vy_mps=-4.0, vz_mps=1.5,
                    yaw_rad=-0.5, rotor_radps=(top / 2,) * 4, time_s=12.3456)
    out = _publish_one(snap)
    gps, gp, hud = out["GPS_RAW_INT"], out["GLOBAL_POSITION_INT"], out["VFR_HUD"]
    assert (gps.fix_type, gps.satellites_visible) == (mav.GPS_FIX_TYPE_3D_FIX, 10)
    assert (gps.lat, gps.lon, gps.alt) == (gp.lat, gp.lon, gp.alt) == (gp.lat, gp.lon, 498000)
    assert gps.time_usec == 12345600
    assert gps.vel == 500  # north 3, east 4 (y = -4 is to the right): 5 m/s
    assert gps.cog == round(math.degrees(math.atan2(4.0, 3.0)) * 100)
    assert (gps.eph, gps.epv) == (70, 110) and gps.h_acc > 0 and gps.v_acc > 0
    assert (hud.groundspeed, hud.airspeed) == pytest.approx((5.0, 5.0))
    assert hud.climb == pytest.approx(1.5) and hud.alt == pytest.approx(498.0)
    assert hud.heading == round(gp.hdg / 100) == round(math.degrees(0.5))
    assert hud.throttle == 25  # Ω = Ω_max / 2: a quarter of full thrust
    paper = _publish_one(snapshot(z_m=2.0))
    assert paper["VFR_HUD"].throttle == 0 and paper["VFR_HUD"].alt == pytest.approx(490.0)


def test_gps_raw_int_and_vfr_hud_stream_in_flight() -> None:
    """Over pymavlink, from a nonlinear vehicle taking off: sent, finite and consistent."""
    rig = Rig(plant="nonlinear")
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.step()
    assert rig.fw.arm()[0].name == "ACCEPTED"
    rig.fw.takeoff(5.0)
    rig.run(4.0)
    msgs = gcs.take()
    gps = [m for m in msgs if m.get_type() == "GPS_RAW_INT"]
    hud = [m for m in msgs if m.get_type() == "VFR_HUD"]
    assert 3 <= len(gps) <= 5 and 15 <= len(hud) <= 17  # 1 Hz and 4 Hz, PX4's defaults
    for m in gps + hud:
        assert all(math.isfinite(f) for f in all_floats(m)), m
    assert {m.fix_type for m in gps} == {mav.GPS_FIX_TYPE_3D_FIX}
    climbing = [m for m in hud if m.climb > 0.1]
    assert climbing and all(0 < m.throttle <= 100 for m in climbing)
    last_gp = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    assert hud[-1].alt == pytest.approx(last_gp.alt / 1000.0, abs=0.2)  # within 50 ms of each other
    assert hud[-1].climb == pytest.approx(-last_gp.vz / 100.0, abs=0.2)
    assert gps[-1].alt == pytest.approx(last_gp.alt, abs=1000)  # a second apart at most, climbing < 1 m/s
    assert abs(gps[-1].lat - last_gp.lat) < 100 and abs(gps[-1].lon - last_gp.lon) < 100
    assert gps[-1].time_usec // 1000 <= last_gp.time_boot_ms
    ss = [m for m in msgs if m.get_type() == "SYS_STATUS"][-1]
    assert ss.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS  # and GPS_RAW_INT is sent
