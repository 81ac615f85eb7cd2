"""Offboard setpoints and manual control from the wire: type masks, frames, NED → paper, refusals.

The bridge runs against a recording firmware (:class:`~tests.mavlink_bridge.helpers.FakeRig`),
so each test checks exactly what the firmware was asked to fly.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.modes import FlightMode
from fcu.setpoints import Sticks, Target
from mavlink_bridge import describe
from mavlink_bridge.frames import global_from_local, quaternion_from_euler
from mavlink_bridge.setpoints import (
    ATTITUDE_GROUPS,
    GLOBAL_FRAMES,
    LOCAL_FRAMES,
    POSITION_GROUPS,
    Pose,
    Refusal,
    Rule,
    local_ned_target,
)
from tests.mavlink_bridge.helpers import NAN, FakeRig, Peer, Rig
from tools.ground import ATTITUDE_ONLY_MASK, Z_ONLY_MASK

HOME = (47.397742, 8.545594, 488.0)
#: The masks MAVSDK's offboard plugin sends (position + yaw, velocity NED + yaw, body velocity + yaw rate).
MAVSDK_POSITION_NED = 8 | 16 | 32 | 64 | 128 | 256 | 2048
MAVSDK_VELOCITY_NED = 1 | 2 | 4 | 64 | 128 | 256 | 2048
MAVSDK_VELOCITY_BODY = 1 | 2 | 4 | 64 | 128 | 256 | 1024
#: Position x, y, z only; velocity only.
POSITION_ONLY = 0xFF8
VELOCITY_ONLY = 0xFFF & ~(8 | 16 | 32)


@pytest.fixture
def rig() -> FakeRig:
    r = FakeRig(home=HOME)
    r.publish()
    return r


def _attitude(peer: Peer, mask: int, q: list[float], rates: tuple[float, float, float] = (0.0, 0.0, 0.0),
              thrust: float = 0.5) -> None:
    peer.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust))


def _local(peer: Peer, frame: int, mask: int, pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
           vel: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0, yaw_rate: float = 0.0,
           acc: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
    peer.send(mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *pos, *vel, *acc, yaw,
                                                                 yaw_rate))


def _global(peer: Peer, frame: int, mask: int, lat_int: int, lon_int: int, alt: float,
            vel: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0,
            yaw_rate: float = 0.0) -> None:
    peer.send(mav.MAVLink_set_position_target_global_int_message(0, 1, 1, frame, mask, lat_int, lon_int, alt,
                                                                  *vel, 0, 0, 0, yaw, yaw_rate))


def _one(rig: FakeRig, name: str) -> tuple:
    rig.poll()
    calls = rig.fw.named(name)
    assert len(calls) == 1, rig.fw.calls
    rig.fw.calls.clear()
    return calls[0].args + tuple(sorted(calls[0].kwargs.items()))


def _target(rig: FakeRig) -> Target:
    (target,) = _one(rig, "set_position_target")
    return target


def _refused(rig: FakeRig, peer: Peer, key: str, *words: str) -> None:
    rig.poll()
    assert [c.name for c in rig.fw.calls] == [], rig.fw.calls
    assert rig.bridge.stats().refused.get(key, 0) >= 1, rig.bridge.stats().refused
    rig.publish()
    texts = peer.texts()
    assert len(texts) == 1, texts
    assert all(w in texts[0] for w in words), texts[0]


# ---------------------------------------------------------------- SET_ATTITUDE_TARGET
def test_attitude_with_thrust_is_the_mavsdk_offboard_attitude_setpoint(rig: FakeRig) -> None:
    gcs = rig.peer()
    # FRD roll 0.2, pitch 0.1, yaw 0.3: the paper's (0.2, -0.1, -0.3); 70 % thrust.
    _attitude(gcs, 1 | 2 | 4, list(quaternion_from_euler(0.2, 0.1, 0.3)), thrust=0.7)
    roll, pitch, yaw, rates, thrust = _one(rig, "set_attitude_target")
    assert (roll, pitch, yaw) == pytest.approx((0.2, -0.1, -0.3))
    assert rates == ("rates_radps", None) and thrust == ("thrust", pytest.approx(0.7))


def test_the_ground_tools_attitude_mask_leaves_the_altitude_to_the_z_law(rig: FakeRig) -> None:
    assert ATTITUDE_ONLY_MASK == 1 | 2 | 4 | 64
    gcs = rig.peer()
    _attitude(gcs, ATTITUDE_ONLY_MASK, list(quaternion_from_euler(0.0, 0.0, 0.0)), thrust=0.9)
    *_, thrust = _one(rig, "set_attitude_target")
    assert thrust == ("thrust", None)


@pytest.mark.parametrize(("mask", "rates"), [
    (128, (0.1, -0.2, -0.3)),  # FRD p, q, r → the paper's Euler rates (p, -q, -r)
    (128 | 2, (0.1, 0.0, -0.3)),  # an ignored rate is 0: that angle is held
    (128 | 1 | 4, (0.0, -0.2, 0.0)),
])
def test_body_rates_when_the_attitude_is_ignored(rig: FakeRig, mask: int, rates: tuple[float, ...]) -> None:
    gcs = rig.peer()
    _attitude(gcs, mask, [0.0, 0.0, 0.0, 0.0], rates=(0.1, 0.2, 0.3), thrust=0.6)
    roll, pitch, yaw, got_rates, thrust = _one(rig, "set_attitude_target")
    assert (roll, pitch, yaw) == (None, None, None)
    assert got_rates[1] == pytest.approx(rates) and thrust == ("thrust", pytest.approx(0.6))


def test_attitude_given_the_rates_are_not_used(rig: FakeRig) -> None:
    gcs = rig.peer()
    _attitude(gcs, 0, [1.0, 0.0, 0.0, 0.0], rates=(1.0, 1.0, 1.0), thrust=0.5)
    roll, pitch, yaw, rates, _ = _one(rig, "set_attitude_target")
    assert (roll, pitch, yaw) == pytest.approx((0.0, 0.0, 0.0)) and rates == ("rates_radps", None)


@pytest.mark.parametrize(("mask", "q", "rates", "thrust", "key", "words"), [
    (128 | 7, [1.0, 0, 0, 0], (0.0, 0.0, 0.0), 0.5, "attitude_ignored", ("0x87", "nothing to fly")),
    (128 | 7 | 64, [1.0, 0, 0, 0], (0.0, 0.0, 0.0), 0.5, "attitude_ignored", ("nothing to fly",)),
    (7 | 32, [1.0, 0, 0, 0], (0.0, 0.0, 0.0), 0.5, "unsupported_mask", ("thrust_body", "not supported")),
    (7, [1.0, 0, 0, 0], (0.0, 0.0, 0.0), 1.5, "bad_thrust", ("thrust 1.5", "[0, 1]")),
    (7, [1.0, 0, 0, 0], (0.0, 0.0, 0.0), -0.1, "bad_thrust", ("thrust -0.1",)),
    (7, [1.0, 0, 0, 0], (0.0, 0.0, 0.0), NAN, "bad_thrust", ("thrust nan",)),
    (7, [2.0, 0, 0, 0], (0.0, 0.0, 0.0), 0.5, "bad_quaternion", ("unit quaternion",)),
    (7, [NAN, 0, 0, 1], (0.0, 0.0, 0.0), 0.5, "bad_quaternion", ("unit quaternion",)),
    (128, [0.0, 0, 0, 0], (NAN, 0.0, 0.0), 0.5, "nan_setpoint", ("body rates",)),
])
def test_attitude_refusals_name_what_is_refused(rig: FakeRig, mask: int, q: list[float],
                                                rates: tuple[float, float, float], thrust: float, key: str,
                                                words: tuple[str, ...]) -> None:
    gcs = rig.peer()
    _attitude(gcs, mask, q, rates=rates, thrust=thrust)
    _refused(rig, gcs, key, "SET_ATTITUDE_TARGET", *words)


def test_a_firmware_refusal_is_reported_once_per_second(rig: FakeRig) -> None:
    gcs = rig.peer()
    rig.fw.accept = False
    for _ in range(3):
        _attitude(gcs, 7, [1.0, 0.0, 0.0, 0.0])
    rig.poll()
    assert len(rig.fw.named("set_attitude_target")) == 3
    assert rig.bridge.stats().refused == {"firmware_refused": 3}
    rig.publish()
    assert gcs.texts() == ["SET_ATTITUDE_TARGET: refused by the firmware (attitude, thrust 0.5)"]
    rig.t_s += 1.0  # the next refusal text of that kind a second later
    _local(gcs, mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY, pos=(3.0, 4.0, -5.0))
    rig.poll()
    rig.publish()
    assert gcs.texts() == ["SET_POSITION_TARGET_LOCAL_NED: refused by the firmware (x 3, y -4, z 5)"]


# ---------------------------------------------------------------- SET_POSITION_TARGET_LOCAL_NED
def test_local_ned_position_to_the_paper_frame(rig: FakeRig) -> None:
    gcs = rig.peer()
    _local(gcs, mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY, pos=(3.0, 4.0, -5.0))
    assert _target(rig) == Target(x_m=3.0, y_m=-4.0, z_m=5.0)


def test_mavsdk_position_ned_with_yaw(rig: FakeRig) -> None:
    gcs = rig.peer()
    _local(gcs, mav.MAV_FRAME_LOCAL_NED, MAVSDK_POSITION_NED, pos=(0.0, 0.0, -5.0), yaw=math.radians(90.0))
    assert _target(rig) == Target(x_m=0.0, y_m=-0.0, z_m=5.0, yaw_rad=pytest.approx(-math.pi / 2))


def test_mavsdk_velocity_ned_with_yaw(rig: FakeRig) -> None:
    gcs = rig.peer()
    _local(gcs, mav.MAV_FRAME_LOCAL_NED, MAVSDK_VELOCITY_NED, vel=(1.0, 2.0, -0.5), yaw=0.5)
    assert _target(rig) == Target(vx_mps=1.0, vy_mps=-2.0, vz_mps=0.5, yaw_rad=-0.5)


def test_mavsdk_velocity_body_turns_with_the_heading(rig: FakeRig) -> None:
    gcs = rig.peer()
    rig.publish(yaw_rad=-math.pi / 2)  # facing east (FRD yaw +90°)
    _local(gcs, mav.MAV_FRAME_BODY_NED, MAVSDK_VELOCITY_BODY, vel=(2.0, 1.0, -0.5), yaw_rate=0.2)
    t = _target(rig)
    # forward 2 m/s = east, right 1 m/s = south: north -1, east 2 → paper vx -1, vy -2.
    assert (t.vx_mps, t.vy_mps, t.vz_mps) == pytest.approx((-1.0, -2.0, 0.5))
    assert t.yaw_rate_radps == pytest.approx(-0.2) and t.yaw_rad is None and t.x_m is None


def test_z_alone_is_a_z_target(rig: FakeRig) -> None:
    gcs = rig.peer()
    _local(gcs, mav.MAV_FRAME_LOCAL_NED, Z_ONLY_MASK, pos=(7.0, 7.0, -2.5))
    assert _target(rig) == Target(z_m=2.5)


def test_offsets_are_from_the_current_position(rig: FakeRig) -> None:
    gcs = rig.peer()
    rig.publish(x_m=10.0, y_m=20.0, z_m=5.0, yaw_rad=-math.pi / 2)
    _local(gcs, mav.MAV_FRAME_LOCAL_OFFSET_NED, POSITION_ONLY, pos=(1.0, 2.0, -1.0))
    assert _target(rig) == Target(x_m=11.0, y_m=18.0, z_m=6.0)
    # The same offset along the heading (facing east): forward 1 = east, right 2 = south.
    _local(gcs, mav.MAV_FRAME_BODY_OFFSET_NED, POSITION_ONLY, pos=(1.0, 2.0, -1.0))
    t = _target(rig)
    assert (t.x_m, t.y_m, t.z_m) == pytest.approx((10.0 - 2.0, 20.0 - 1.0, 6.0))


@pytest.mark.parametrize(("frame", "mask", "kwargs", "key", "words"), [
    (mav.MAV_FRAME_GLOBAL, POSITION_ONLY, {}, "unsupported_frame",
     ("frame 0 not supported", "LOCAL_NED 1", "LOCAL_OFFSET_NED 7", "BODY_OFFSET_NED 9")),
    (mav.MAV_FRAME_BODY_FRD, POSITION_ONLY, {}, "unsupported_frame", ("frame 12",)),
    (mav.MAV_FRAME_BODY_NED, Z_ONLY_MASK, {}, "unsupported_frame", ("BODY_NED 8", "velocities only")),
    (mav.MAV_FRAME_LOCAL_NED, 0xFFF & ~1, {}, "unsupported_mask", ("x, y", "given in part")),
    (mav.MAV_FRAME_LOCAL_NED, 0xFFF & ~8, {}, "unsupported_mask", ("vx, vy", "given in part")),
    (mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY & ~64, {}, "unsupported_mask",
     ("afx, afy, afz", "not supported")),
    (mav.MAV_FRAME_LOCAL_NED, 0xFFF, {}, "nothing_given", ("0x0fff", "nothing to fly")),
    (mav.MAV_FRAME_LOCAL_NED, 0xFFF & ~1024, {}, "nothing_given", ("nothing to fly",)),  # yaw alone
    (mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY, {"pos": (NAN, 0.0, -1.0)}, "nan_setpoint", ("x, y",)),
    (mav.MAV_FRAME_LOCAL_NED, Z_ONLY_MASK, {"pos": (0.0, 0.0, math.inf)}, "nan_setpoint", ("z must",)),
    (mav.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, {"vel": (0.0, 0.0, NAN)}, "nan_setpoint", ("vz must",)),
    (mav.MAV_FRAME_LOCAL_NED, MAVSDK_POSITION_NED, {"yaw": NAN}, "nan_setpoint", ("yaw must",)),
])
def test_local_ned_refusals_name_what_is_refused(rig: FakeRig, frame: int, mask: int, kwargs: dict,
                                                 key: str, words: tuple[str, ...]) -> None:
    gcs = rig.peer()
    _local(gcs, frame, mask, **kwargs)
    _refused(rig, gcs, key, "SET_POSITION_TARGET_LOCAL_NED", *words)


def test_force_set_with_the_accelerations_ignored_is_accepted(rig: FakeRig) -> None:
    gcs = rig.peer()
    _local(gcs, mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY | 512, pos=(1.0, 1.0, -1.0))
    assert _target(rig) == Target(x_m=1.0, y_m=-1.0, z_m=1.0)


def test_every_mask_and_frame_is_flown_or_refused_never_dropped() -> None:
    """All 4096 masks × every local frame (and one refused frame): a Target or a Refusal with a text."""
    pose = Pose(1.0, 2.0, 3.0, 0.4)
    flown = 0
    for frame in (*(f.frame for f in LOCAL_FRAMES), mav.MAV_FRAME_GLOBAL_INT):
        for mask in range(4096):
            out = local_ned_target(frame, mask, (1.0, 2.0, -3.0), (0.5, -0.5, 0.1), 0.3, 0.1, pose)
            if isinstance(out, Refusal):
                assert out.key and out.text.startswith("SET_POSITION_TARGET_LOCAL_NED: ")
            else:
                assert out.valid() and any(v is not None for v in (out.x_m, out.z_m, out.vx_mps, out.vz_mps))
                flown += 1
    # Per frame with positions: 2 (x, y) × 2 (z) × 2 (vx, vy) × 2 (vz) − 1 (nothing) = 15 combinations,
    # × 2 (yaw) × 2 (yaw rate) × 2 (FORCE_SET) = 8; BODY_NED flies only the 3 velocity-only ones.
    assert flown == 3 * 15 * 8 + 3 * 8


# ---------------------------------------------------------------- SET_POSITION_TARGET_GLOBAL_INT
def _e7(deg: float) -> int:
    return round(deg * 1e7)


def test_global_relative_alt_at_home(rig: FakeRig) -> None:
    gcs = rig.peer()
    _global(gcs, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY, _e7(HOME[0]), _e7(HOME[1]), 10.0)
    t = _target(rig)
    assert (t.x_m, t.y_m, t.z_m) == pytest.approx((0.0, 0.0, 10.0), abs=1e-6)


def test_global_amsl_point_round_trips_to_local(rig: FakeRig) -> None:
    gcs = rig.peer()
    lat, lon, _ = global_from_local(100.0, 50.0, 0.0, HOME)  # 100 m north, 50 m east
    _global(gcs, mav.MAV_FRAME_GLOBAL_INT, POSITION_ONLY, _e7(lat), _e7(lon), HOME[2] + 12.0)
    t = _target(rig)
    # 1e-7 deg is 1.1 cm of latitude, 0.75 cm of longitude here.
    assert (t.x_m, t.y_m, t.z_m) == pytest.approx((100.0, -50.0, 12.0), abs=0.01)


def test_global_velocity_and_yaw_rate(rig: FakeRig) -> None:
    gcs = rig.peer()
    _global(gcs, mav.MAV_FRAME_GLOBAL_INT, MAVSDK_VELOCITY_NED, 0, 0, 0.0, vel=(3.0, -1.0, 0.0), yaw=1.0)
    assert _target(rig) == Target(vx_mps=3.0, vy_mps=1.0, vz_mps=-0.0, yaw_rad=-1.0)


@pytest.mark.parametrize(("frame", "mask", "lat", "lon", "key", "words"), [
    (mav.MAV_FRAME_GLOBAL, POSITION_ONLY, 0, 0, "unsupported_frame",
     ("frame 0 not supported", "GLOBAL_INT 5", "GLOBAL_RELATIVE_ALT_INT 6")),
    (mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, POSITION_ONLY, 0, 0, "unsupported_frame", ("frame 11",)),
    (mav.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 0, 0, "unsupported_frame", ("frame 1",)),
    (mav.MAV_FRAME_GLOBAL_INT, POSITION_ONLY, 950_000_000, 0, "bad_position", ("lat 95", "out of range")),
    (mav.MAV_FRAME_GLOBAL_INT, 0xFFF & ~2, 0, 0, "unsupported_mask", ("given in part",)),
    (mav.MAV_FRAME_GLOBAL_INT, 0xFFF, 0, 0, "nothing_given", ("nothing to fly",)),
])
def test_global_refusals(rig: FakeRig, frame: int, mask: int, lat: int, lon: int, key: str,
                         words: tuple[str, ...]) -> None:
    gcs = rig.peer()
    _global(gcs, frame, mask, lat, lon, 10.0)
    _refused(rig, gcs, key, "SET_POSITION_TARGET_GLOBAL_INT", *words)


# ---------------------------------------------------------------- MANUAL_CONTROL
def _sticks(peer: Peer, x: int, y: int, z: int, r: int, target: int = 1) -> None:
    peer.send(mav.MAVLink_manual_control_message(target, x, y, z, r, 0))


def test_manual_control_scales_as_mavsdk_sends_it(rig: FakeRig) -> None:
    gcs = rig.peer()
    # MAVSDK's set_manual_control_input(0.25, -1.0, 0.5, 0.0) sends each axis × 1000 (z in 0..1).
    _sticks(gcs, 250, -1000, 500, 0)
    assert _one(rig, "manual_control") == (Sticks(pitch=0.25, roll=-1.0, throttle=0.5, yaw=0.0),)
    _sticks(gcs, -1000, 1000, 1000, -1000)
    assert _one(rig, "manual_control") == (Sticks(pitch=-1.0, roll=1.0, throttle=1.0, yaw=-1.0),)


def test_manual_control_for_another_system_is_ignored(rig: FakeRig) -> None:
    gcs = rig.peer()
    _sticks(gcs, 0, 0, 500, 0, target=2)
    rig.poll()
    assert rig.fw.calls == [] and rig.bridge.stats().not_for_us == 1


@pytest.mark.parametrize(("axes", "words"), [
    ((0, 0, -1, 0), ("z -1",)),
    ((1001, 0, 500, 0), ("x 1001",)),
    ((0, -1001, 500, 2000), ("y -1001", "r 2000")),
    ((0, 0, 32767, 0), ("z 32767",)),  # INT16_MAX: "axis not sent"
])
def test_manual_control_out_of_range_is_refused(rig: FakeRig, axes: tuple[int, int, int, int],
                                               words: tuple[str, ...]) -> None:
    gcs = rig.peer()
    _sticks(gcs, *axes)
    _refused(rig, gcs, "bad_sticks", "MANUAL_CONTROL", "out of range", *words)


# ---------------------------------------------------------------- the declaration and its docs
def test_the_declaration_covers_every_bit_once() -> None:
    for groups, every in ((ATTITUDE_GROUPS, 0x80 | 0x40 | 0x20 | 0x07), (POSITION_GROUPS, 0xFFF)):
        bits = [g.bits for g in groups]
        assert sum(bits) == every and all(a & b == 0 for i, a in enumerate(bits) for b in bits[i + 1:])
    assert {r.frame for r in GLOBAL_FRAMES} == {mav.MAV_FRAME_GLOBAL_INT,
                                                mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
    assert any(g.rule is Rule.REFUSED for g in POSITION_GROUPS)


def test_the_docs_table_is_the_declaration() -> None:
    text = describe.markdown()
    for group in (*ATTITUDE_GROUPS, *POSITION_GROUPS):
        assert f"| {group.fields} | 0x{group.bits:03x} |" in text, group.fields
    for rule in (*LOCAL_FRAMES, *GLOBAL_FRAMES):
        assert f"| {rule.name} | {rule.frame} |" in text, rule.name


# ---------------------------------------------------------------- flown by the real firmware
def test_a_global_target_is_flown_by_the_nonlinear_vehicle() -> None:
    """SET_POSITION_TARGET_GLOBAL_INT streamed at 10 Hz in OFFBOARD: the vehicle gets there."""
    rig = Rig(plant="nonlinear")
    gcs = rig.peer()
    rig.fw.arm()
    rig.fw.takeoff(3.0)
    rig.run(8.0)
    lat, lon, _ = global_from_local(10.0, 5.0, 0.0, rig.bridge.home)  # 10 m north, 5 m east
    for i in range(200):
        _global(gcs, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY, _e7(lat), _e7(lon), 4.0)
        if i == 1:
            gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0)
        rig.run(0.1)
    s = rig.emu.snapshot
    assert rig.fw.mode is FlightMode.OFFBOARD
    assert (s.x_m, s.y_m, s.z_m) == pytest.approx((10.0, -5.0, 4.0), abs=0.3)
    assert rig.bridge.stats().refused == {}


def test_body_rates_turn_the_nonlinear_vehicle() -> None:
    """SET_ATTITUDE_TARGET rates only (thrust ignored): a yaw rate of 0.5 rad/s FRD for 2 s turns it 1 rad."""
    rig = Rig(plant="nonlinear")
    gcs = rig.peer()
    rig.fw.arm()
    rig.fw.takeoff(3.0)
    rig.run(8.0)
    yaw0, z0 = rig.emu.snapshot.yaw_rad, rig.emu.snapshot.z_m
    for i in range(20):
        _attitude(gcs, 128 | 64, [0.0, 0.0, 0.0, 0.0], rates=(0.0, 0.0, 0.5))
        if i == 1:
            gcs.command_long(mav.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0)
        rig.run(0.1)
    s = rig.emu.snapshot
    assert rig.fw.mode is FlightMode.OFFBOARD and rig.bridge.stats().refused == {}
    assert s.yaw_rad - yaw0 == pytest.approx(-0.5 * 1.9, abs=0.2)  # turning clockwise seen from above
    assert s.z_m == pytest.approx(z0, abs=0.3)
