"""COMMAND_LONG / COMMAND_INT: exactly one ACK each, addressed to the sender."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.setpoints import Target
from mavlink_bridge.frames import global_from_local
from tests.mavlink_bridge.helpers import API_ADDR, GCS_ADDR, NAN, FakeRig, Peer, Rig

ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.step(5)
    return r


def _one_ack(peer: Peer, command: int) -> int:
    acks = peer.acks()
    assert len(acks) == 1, acks
    ack = acks[0]
    assert ack.command == command
    assert (ack.target_system, ack.target_component) == (peer.mav.srcSystem, peer.mav.srcComponent)
    assert (ack.get_srcSystem(), ack.get_srcComponent()) == (1, 1)
    return int(ack.result)


def test_arm_mavsdk_style_all_nan_and_the_ack_goes_to_the_sender_only(rig: Rig) -> None:
    gcs, api = rig.peer(GCS_ADDR), rig.peer(API_ADDR, sysid=245, compid=191)
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))  # both peers known to the link
    rig.poll()
    api.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    rig.poll()
    assert _one_ack(api, mav.MAV_CMD_COMPONENT_ARM_DISARM) == ACCEPTED
    assert gcs.acks() == []
    assert rig.fw.state.armed
    rig.step()
    assert "armed" in gcs.texts()  # firmware events are broadcast as STATUSTEXT


def test_arm_refusals_deny_with_a_reason(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM)  # param1 NaN: a number is required
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_COMPONENT_ARM_DISARM) == DENIED
    assert any("param1" in t and "must be a number" in t for t in gcs.texts())
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.5)
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_COMPONENT_ARM_DISARM) == DENIED
    assert any("1 (arm) or 0 (disarm)" in t for t in gcs.texts())
    assert not rig.fw.state.armed
    assert rig.bridge.stats().refused == {"nan_param": 1, "bad_param": 1}


@pytest.mark.parametrize("force", [21196.0, 2989.0])
def test_force_disarm_in_flight(rig: Rig, force: float) -> None:
    gcs = rig.peer()
    rig.fw.arm()
    assert rig.fw.state is VehicleState.AIRBORNE
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, force)
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_COMPONENT_ARM_DISARM) == ACCEPTED
    assert rig.fw.state is VehicleState.DISARMED
    rig.step()
    assert "disarmed (forced)" in gcs.texts()


def test_takeoff_altitudes(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_NAV_TAKEOFF)  # not armed: the firmware refuses, with its own text
    rig.step()
    assert _one_ack(gcs, mav.MAV_CMD_NAV_TAKEOFF) == DENIED
    assert "takeoff refused: not armed" in gcs.texts()
    rig.fw.arm()
    cases = [
        ((), None, "takeoff to 2.5 m"),              # MAVSDK: all NaN -> MIS_TAKEOFF_ALT
        ((NAN,) * 6 + (5.0,), None, "takeoff to 5 m"),  # MAVProxy `takeoff 5`: relative
        ((NAN,) * 6 + (493.0,), None, "takeoff to 5 m"),  # QGC: AMSL above the 488 m home
    ]
    for params, _frame, text in cases:
        rig.fw.set_mode(FlightMode.AUTO_LOITER)
        gcs.command_long(mav.MAV_CMD_NAV_TAKEOFF, *params)
        rig.step()
        assert _one_ack(gcs, mav.MAV_CMD_NAV_TAKEOFF) == ACCEPTED
        assert text in gcs.texts()
        assert rig.fw.mode in (FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_LOITER)
    rig.fw.set_mode(FlightMode.AUTO_LOITER)
    gcs.send(mav.MAVLink_command_int_message(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                             mav.MAV_CMD_NAV_TAKEOFF, 0, 0, NAN, NAN, NAN, NAN, 0, 0, 493.0))
    rig.step()
    assert _one_ack(gcs, mav.MAV_CMD_NAV_TAKEOFF) == ACCEPTED
    assert "takeoff to 493 m" in gcs.texts()  # the frame says relative: no guessing
    gcs.command_long(mav.MAV_CMD_NAV_TAKEOFF, *((NAN,) * 6), math.inf)
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_NAV_TAKEOFF) == DENIED
    assert any("altitude must be a number" in t for t in gcs.texts())


def test_land(rig: Rig) -> None:
    gcs = rig.peer()
    rig.fw.arm()
    gcs.command_long(mav.MAV_CMD_NAV_LAND)
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_NAV_LAND) == ACCEPTED
    assert rig.fw.mode is FlightMode.AUTO_LAND


def test_do_set_mode_offboard_needs_a_setpoint_and_shows_in_the_heartbeat(rig: Rig) -> None:
    gcs = rig.peer()
    rig.fw.arm()
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0)
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_DO_SET_MODE) == TEMP_REJECTED
    gcs.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5))
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 129.0, 6.0)  # sub NaN -> 0
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_DO_SET_MODE) == ACCEPTED
    assert rig.fw.mode is FlightMode.OFFBOARD
    rig.run(1.0)
    hb = gcs.take("HEARTBEAT")[-1]
    assert hb.custom_mode == 0x00060000 and hb.base_mode & 128


@pytest.mark.parametrize(("params", "why"), [
    ((1.0, NAN), "param2"),
    ((NAN, 6.0), "param1"),
    ((0.0, 6.0), "custom (PX4) modes"),
    ((1.0, 6.5), "not an integer"),
    ((1.0, 9.0, 0.0), "9.0 is not available"),
    ((1.0, 4.0, 99.0), "4.99 is not available"),
])
def test_do_set_mode_refusals(rig: Rig, params: tuple[float, ...], why: str) -> None:
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, *params)
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_DO_SET_MODE) == DENIED
    assert any(why in t for t in gcs.texts())
    assert rig.fw.mode is FlightMode.STABILIZED


def test_set_mode_message_like_qgc_has_no_ack(rig: Rig) -> None:
    gcs = rig.peer()
    rig.fw.arm()
    gcs.send(mav.MAVLink_set_mode_message(1, 1 | 128, FlightMode.AUTO_LOITER.custom_mode))
    rig.poll()
    assert rig.fw.mode is FlightMode.AUTO_LOITER
    gcs.send(mav.MAVLink_set_mode_message(1, 1, 0x00990000))
    rig.poll()
    assert gcs.acks() == []
    assert any("not available" in t for t in gcs.texts())
    gcs.send(mav.MAVLink_set_mode_message(2, 1, FlightMode.AUTO_LAND.custom_mode))  # another vehicle's
    rig.poll()
    assert rig.fw.mode is FlightMode.AUTO_LOITER


@pytest.mark.parametrize("command", [12345, mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION,
                                     mav.MAV_CMD_PREFLIGHT_CALIBRATION, 0])
def test_everything_else_is_unsupported(rig: Rig, command: int) -> None:
    gcs = rig.peer()
    gcs.command_long(command, 1.0)
    rig.poll()
    assert _one_ack(gcs, command) == UNSUPPORTED


def test_targets(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(7, 1))  # another system
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(1, 100))  # another component
    rig.poll()
    assert gcs.acks() == [] and not rig.fw.state.armed
    assert rig.bridge.stats().not_for_us == 2
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(1, 0))  # any component of ours
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_COMPONENT_ARM_DISARM) == ACCEPTED
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0, target=(0, 0))  # broadcast
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_COMPONENT_ARM_DISARM) == ACCEPTED


def test_command_int(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_command_int_message(1, 1, 0, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0,
                                             1.0, NAN, NAN, NAN, 0, 0, NAN))
    rig.poll()
    assert _one_ack(gcs, mav.MAV_CMD_COMPONENT_ARM_DISARM) == ACCEPTED
    gcs.send(mav.MAVLink_command_int_message(1, 1, 0, 31337, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    rig.poll()
    assert _one_ack(gcs, 31337) == UNSUPPORTED


# ---------------------------------------------------------------- RTL, reposition, modes (recording firmware)
HOME = (47.397742, 8.545594, 488.0)
INT32_MAX = 2**31 - 1


@pytest.fixture
def fake() -> FakeRig:
    r = FakeRig(home=HOME)
    r.publish()
    return r


def _command_int(peer: Peer, frame: int, command: int, p1_4: tuple[float, float, float, float],
                 x: int, y: int, z: float) -> None:
    peer.send(mav.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *p1_4, x, y, z))


def _reposition(fake: FakeRig, peer: Peer) -> Target:
    fake.poll()
    assert _one_ack(peer, mav.MAV_CMD_DO_REPOSITION) == ACCEPTED
    (call,) = fake.fw.named("reposition")
    fake.fw.calls.clear()
    (target,) = call.args
    return target


def test_return_to_launch(fake: FakeRig) -> None:
    gcs = fake.peer()
    gcs.command_long(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    fake.poll()
    assert _one_ack(gcs, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ACCEPTED
    assert [c.name for c in fake.fw.calls] == ["return_to_launch"]
    fake.fw.result = (CommandResult.DENIED, "rtl refused: not armed")
    gcs.command_long(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    fake.poll()
    assert _one_ack(gcs, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == DENIED
    assert fake.bridge.stats().refused == {"firmware_refused": 1}


def test_reposition_as_mavsdk_goto_location_sends_it(fake: FakeRig) -> None:
    """COMMAND_INT, frame GLOBAL_INT, lat/lon 1e-7 deg, z AMSL, param4 yaw in rad."""
    gcs = fake.peer()
    lat, lon, _ = global_from_local(30.0, -40.0, 0.0, HOME)  # 30 m north, 40 m west
    _command_int(gcs, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_DO_REPOSITION,
                 (NAN, 1.0, NAN, math.radians(90.0)), round(lat * 1e7), round(lon * 1e7), HOME[2] + 15.0)
    t = _reposition(fake, gcs)
    assert (t.x_m, t.y_m, t.z_m) == pytest.approx((30.0, 40.0, 15.0), abs=0.01)
    assert t.yaw_rad == pytest.approx(-math.pi / 2)  # facing east: ψ = −yaw
    assert t.vx_mps is None and t.yaw_rate_radps is None


def test_reposition_relative_altitude_and_kept_fields(fake: FakeRig) -> None:
    gcs = fake.peer()
    # QGroundControl style: relative frame; x = y = 0 keeps the horizontal position.
    _command_int(gcs, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION, (-1.0, 1.0, 0.0, NAN),
                 0, 0, 20.0)
    assert _reposition(fake, gcs) == Target(z_m=20.0)
    # INT32_MAX for x and y (PX4's "not given") and z NaN: only the yaw changes.
    _command_int(gcs, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_DO_REPOSITION, (NAN, NAN, NAN, 0.5),
                 INT32_MAX, INT32_MAX, NAN)
    assert _reposition(fake, gcs) == Target(yaw_rad=-0.5)


def test_reposition_by_command_long_is_in_degrees_amsl(fake: FakeRig) -> None:
    gcs = fake.peer()
    lat, lon, _ = global_from_local(-10.0, 5.0, 0.0, HOME)
    gcs.command_long(mav.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, NAN, lat, lon, HOME[2] + 3.0)
    t = _reposition(fake, gcs)
    # COMMAND_LONG carries lat/lon as float32 degrees: ~0.5 m of resolution at 47°, 8°.
    assert (t.x_m, t.y_m, t.z_m) == pytest.approx((-10.0, -5.0, 3.0), abs=0.6)
    gcs.command_long(mav.MAV_CMD_DO_REPOSITION, NAN, NAN, NAN, NAN, NAN, NAN, NAN)  # all NaN: hold here
    assert _reposition(fake, gcs) == Target()


def test_reposition_ground_speed_is_ignored_with_a_note(fake: FakeRig) -> None:
    gcs = fake.peer()
    gcs.command_long(mav.MAV_CMD_DO_REPOSITION, 5.0, 1.0, 0.0, NAN, NAN, NAN, HOME[2] + 3.0)
    assert _reposition(fake, gcs) == Target(z_m=pytest.approx(3.0))
    fake.publish()
    texts = gcs.texts()
    assert len(texts) == 1 and "ground speed 5 m/s ignored" in texts[0]


@pytest.mark.parametrize(("frame", "params", "xyz", "words"), [
    (mav.MAV_FRAME_LOCAL_NED, (NAN,) * 4, (0, 0, 5.0), ("frame 1 not supported", "GLOBAL_RELATIVE_ALT_INT")),
    (mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, (NAN,) * 4, (0, 0, 5.0), ("frame 11",)),
    (mav.MAV_FRAME_GLOBAL_INT, (NAN,) * 4, (950_000_000, 0, 5.0), ("latitude 95", "out of range")),
    (mav.MAV_FRAME_GLOBAL_INT, (NAN, NAN, NAN, math.inf), (0, 0, 5.0), ("param4", "yaw")),
    (mav.MAV_FRAME_GLOBAL_INT, (NAN,) * 4, (0, 0, math.inf), ("param7", "altitude")),
])
def test_reposition_refusals(fake: FakeRig, frame: int, params: tuple[float, ...],
                             xyz: tuple[int, int, float], words: tuple[str, ...]) -> None:
    gcs = fake.peer()
    _command_int(gcs, frame, mav.MAV_CMD_DO_REPOSITION, params, *xyz)
    fake.poll()
    assert _one_ack(gcs, mav.MAV_CMD_DO_REPOSITION) == DENIED
    assert fake.fw.calls == []
    fake.publish()
    texts = gcs.texts()
    assert len(texts) == 1 and texts[0].startswith("DO_REPOSITION: "), texts
    assert all(w in texts[0] for w in words), texts


def test_reposition_with_one_of_lat_lon_missing_is_refused(fake: FakeRig) -> None:
    gcs = fake.peer()
    gcs.command_long(mav.MAV_CMD_DO_REPOSITION, NAN, NAN, NAN, NAN, 47.4, NAN, NAN)
    fake.poll()
    assert _one_ack(gcs, mav.MAV_CMD_DO_REPOSITION) == DENIED
    assert fake.bridge.stats().refused == {"nan_param": 1}


@pytest.mark.parametrize(("main", "sub", "mode"), [
    (3, 0, FlightMode.POSCTL), (4, 4, FlightMode.AUTO_MISSION), (4, 5, FlightMode.AUTO_RTL),
    (2, 0, FlightMode.ALTCTL), (4, 3, FlightMode.AUTO_LOITER),
])
def test_do_set_mode_reaches_every_mode(fake: FakeRig, main: int, sub: int, mode: FlightMode) -> None:
    gcs = fake.peer()
    gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 129.0, float(main), float(sub))
    fake.poll()
    assert _one_ack(gcs, mav.MAV_CMD_DO_SET_MODE) == ACCEPTED
    assert [(c.name, c.args) for c in fake.fw.calls] == [("set_mode", (mode,))]
    gcs.send(mav.MAVLink_set_mode_message(1, 1, mode.custom_mode))  # QGroundControl's way
    fake.poll()
    assert [(c.name, c.args) for c in fake.fw.calls][1:] == [("set_mode", (mode,))]
