"""The mission protocol (mavlink_bridge.mission) with pymavlink peers: upload, download,
clear, set current, refusals, retries; the conversion of items into the paper frame."""

from __future__ import annotations

import math
import socket
import struct
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.loop import LoopConfig
from fcu.mission import MissionItem, NavCommand
from fcu.modes import CommandResult, FlightMode
from mavlink_bridge import MavlinkBridge, MemoryLink, UdpLink
from mavlink_bridge.frames import global_from_local
from mavlink_bridge.mission import (
    MAX_RANGE_M,
    RETRIES,
    RETRY_S,
    TIMEOUT_S,
    ItemRefused,
    WireItem,
    convert_item,
    mission_current_values,
    mission_state,
)
from tests.mavlink_bridge.helpers import GCS_ADDR, RATE_HZ, Peer, Rig, drain, snapshot

HOME = (47.397742, 8.545594, 488.0)
NAN = math.nan
REL, AMSL, MISSION = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_INT,
                      mav.MAV_FRAME_MISSION)
OTHER_GCS: tuple[str, int] = ("127.0.0.1", 14551)


class FakeClock:
    """Wall time the test advances (the mission protocol's retry clock)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class MissionRig(Rig):
    """A Rig on the nonlinear plant (it flies missions) whose bridge has a fake wall clock."""

    def __init__(self) -> None:
        super().__init__(plant="nonlinear", home=HOME)
        self.clock = FakeClock()
        self.link = MemoryLink("test")
        self.bridge = MavlinkBridge(self.fw, [self.link], home=HOME, loop_rate_hz=RATE_HZ,
                                    input_budget_s=None, clock=self.clock)
        self.emu = Emulator(self.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=self.bridge)
        self.step(1)


@pytest.fixture
def rig() -> MissionRig:
    return MissionRig()


def latlon(north_m: float, east_m: float) -> tuple[int, int]:
    lat, lon, _ = global_from_local(north_m, east_m, 0.0, HOME)
    return round(lat * 1e7), round(lon * 1e7)


def item(seq: int, command: int = mav.MAV_CMD_NAV_WAYPOINT, frame: int = REL, *,
         params: tuple[float, float, float, float] = (0.0, 1.0, 0.0, NAN), north: float = 0.0,
         east: float = 0.0, z: float = 10.0, current: int | None = None,
         mission_type: int = mav.MAV_MISSION_TYPE_MISSION) -> mav.MAVLink_mission_item_int_message:
    x, y = (0, 0) if frame == MISSION else latlon(north, east)
    return mav.MAVLink_mission_item_int_message(1, 1, seq, frame, command, int(seq == 0) if current is None
                                                else current, 1, *params, x, y, z, mission_type)


def plan() -> list[mav.MAVLink_mission_item_int_message]:
    """What MAVSDK's mission example uploads, plus each other accepted item."""
    return [
        item(0, mav.MAV_CMD_NAV_TAKEOFF, params=(NAN, NAN, NAN, NAN), z=5.0),
        item(1, north=10.0, east=5.0, params=(0.0, 3.0, 0.0, NAN)),
        item(2, mav.MAV_CMD_DO_CHANGE_SPEED, MISSION, params=(1.0, 4.0, -1.0, 0.0), z=NAN),
        item(3, mav.MAV_CMD_NAV_LOITER_TIME, AMSL, north=-5.0, east=10.0, z=HOME[2] + 8.0,
             params=(2.0, 0.0, 0.0, 0.0)),
        item(4, north=0.0, east=-7.0, params=(1.5, 0.0, 0.0, 90.0)),
        item(5, mav.MAV_CMD_NAV_LAND, params=(NAN, NAN, NAN, NAN), north=2.0, east=2.0, z=0.0),
        item(6, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, MISSION, params=(NAN, NAN, NAN, NAN), z=0.0),
    ]


def fields(msg: mav.MAVLink_message) -> tuple[object, ...]:
    """An item's fields but its targets, floats as their float32 bits (NaN equals NaN)."""
    out: list[object] = []
    for name in msg.get_fieldnames():
        if name in ("target_system", "target_component"):
            continue
        v = getattr(msg, name)
        out.append(struct.pack("<f", v) if isinstance(v, float) else v)
    return tuple(out)


def upload(rig: Rig, gcs: Peer, items: list[mav.MAVLink_message]) -> mav.MAVLink_message:
    """The whole upload as a client does it; the final MISSION_ACK."""
    gcs.send(mav.MAVLink_mission_count_message(1, 1, len(items), mav.MAV_MISSION_TYPE_MISSION))
    rig.poll()
    for it in items:
        (req,) = gcs.take("MISSION_REQUEST_INT")
        assert (req.seq, req.mission_type, req.target_system, req.target_component) == (
            it.seq, 0, gcs.mav.srcSystem, gcs.mav.srcComponent)
        gcs.send(it)
        rig.poll()
    assert gcs.take("MISSION_REQUEST_INT") == []
    (ack,) = gcs.take("MISSION_ACK")
    return ack


def download(rig: Rig, gcs: Peer,
             mission_type: int = mav.MAV_MISSION_TYPE_MISSION) -> list[mav.MAVLink_message]:
    gcs.send(mav.MAVLink_mission_request_list_message(1, 1, mission_type))
    rig.poll()
    (count,) = gcs.take("MISSION_COUNT")
    assert (count.mission_type, count.target_system, count.target_component) == (
        mission_type, gcs.mav.srcSystem, gcs.mav.srcComponent)
    got = []
    for seq in range(count.count):
        gcs.send(mav.MAVLink_mission_request_int_message(1, 1, seq, mission_type))
        rig.poll()
        (it,) = gcs.take("MISSION_ITEM_INT")
        got.append(it)
    gcs.send(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_ACCEPTED, mission_type))
    rig.poll()
    return got


# -- conversion -----------------------------------------------------------------------
def wire(msg: mav.MAVLink_message) -> WireItem:
    return WireItem.from_message(msg)


def test_items_convert_into_the_paper_frame_about_home() -> None:
    got = [convert_item(wire(m), HOME) for m in plan()]
    takeoff, wp, speed, loiter, wp2, land, rtl = got
    assert takeoff == MissionItem(0, NavCommand.TAKEOFF, pytest.approx(0.0, abs=0.01),
                                  pytest.approx(0.0, abs=0.01), 5.0)
    assert wp.command is NavCommand.WAYPOINT
    # x north, y WEST: 10 m north and 5 m east is (10, -5); 1e-7 deg is 1.1 cm
    assert (wp.x_m, wp.y_m, wp.z_m) == (pytest.approx(10.0, abs=0.02), pytest.approx(-5.0, abs=0.02), 10.0)
    assert (wp.hold_s, wp.acceptance_radius_m, wp.yaw_rad) == (0.0, 3.0, None)
    assert speed == MissionItem(2, NavCommand.DO_CHANGE_SPEED, speed_mps=4.0)
    assert loiter.command is NavCommand.LOITER_TIME and loiter.hold_s == 2.0
    assert loiter.z_m == pytest.approx(8.0)  # AMSL less the home altitude
    assert (loiter.x_m, loiter.y_m) == (pytest.approx(-5.0, abs=0.02), pytest.approx(-10.0, abs=0.02))
    # heading 90 deg (east, clockwise from north) is the paper's yaw -pi/2 (y is west)
    assert wp2.yaw_rad == pytest.approx(-math.pi / 2) and wp2.hold_s == 1.5
    assert land.command is NavCommand.LAND and land.z_m is None
    assert rtl == MissionItem(6, NavCommand.RETURN_TO_LAUNCH)
    assert all(i.valid() for i in got)


def test_nan_and_zero_mean_not_given() -> None:
    """MAVSDK sends NaN for unused params; lat = lon = 0 is "where the vehicle is"."""
    m = mav.MAVLink_mission_item_int_message(1, 1, 0, REL, mav.MAV_CMD_NAV_WAYPOINT, 1, 1, NAN, NAN, NAN,
                                             NAN, 0, 0, NAN, 0)
    assert convert_item(wire(m), HOME) == MissionItem(0, NavCommand.WAYPOINT)
    assert convert_item(wire(item(0, mav.MAV_CMD_NAV_TAKEOFF, z=NAN, params=(NAN,) * 4)), HOME).z_m is None
    keep = convert_item(wire(item(0, mav.MAV_CMD_DO_CHANGE_SPEED, MISSION, params=(1.0, -1.0, -1.0, 0.0))),
                        HOME)
    assert keep.speed_mps is None


@pytest.mark.parametrize(("msg", "result"), [
    (item(0, frame=mav.MAV_FRAME_LOCAL_NED), mav.MAV_MISSION_UNSUPPORTED_FRAME),
    (item(0, frame=mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), mav.MAV_MISSION_UNSUPPORTED_FRAME),
    (item(0, frame=77), mav.MAV_MISSION_UNSUPPORTED_FRAME),
    (item(0, frame=MISSION), mav.MAV_MISSION_UNSUPPORTED_FRAME),  # a waypoint needs a position
    (item(0, mav.MAV_CMD_NAV_DELAY, MISSION, params=(5.0, -1.0, -1.0, -1.0)), mav.MAV_MISSION_UNSUPPORTED),
    (item(0, mav.MAV_CMD_NAV_LOITER_UNLIM), mav.MAV_MISSION_UNSUPPORTED),
    (item(0, 65000), mav.MAV_MISSION_UNSUPPORTED),
    (item(0, params=(-1.0, 0.0, 0.0, NAN)), mav.MAV_MISSION_INVALID_PARAM1),
    (item(0, params=(0.0, -2.0, 0.0, NAN)), mav.MAV_MISSION_INVALID_PARAM2),
    (item(0, params=(0.0, 0.0, 0.0, math.inf)), mav.MAV_MISSION_INVALID_PARAM4),
    (item(0, mav.MAV_CMD_NAV_LOITER_TIME, params=(NAN, 0.0, 0.0, 0.0)), mav.MAV_MISSION_INVALID_PARAM1),
    (item(0, mav.MAV_CMD_DO_CHANGE_SPEED, MISSION, params=(2.0, 1.0, -1.0, 0.0)),
     mav.MAV_MISSION_INVALID_PARAM1),
    (item(0, mav.MAV_CMD_DO_CHANGE_SPEED, MISSION, params=(1.0, 0.0, -1.0, 0.0)),
     mav.MAV_MISSION_INVALID_PARAM2),
    (item(0, mav.MAV_CMD_DO_CHANGE_SPEED, MISSION, params=(1.0, 3.0, -1.0, 1.0)),
     mav.MAV_MISSION_INVALID_PARAM4),
    (item(0, north=MAX_RANGE_M + 100.0), mav.MAV_MISSION_INVALID_PARAM5_X),
    (item(0, z=-3.0), mav.MAV_MISSION_INVALID_PARAM7),
    (item(0, frame=AMSL, z=HOME[2] - 1.0), mav.MAV_MISSION_INVALID_PARAM7),
    (item(0, z=math.inf), mav.MAV_MISSION_INVALID_PARAM7),
    (item(0, mav.MAV_CMD_NAV_TAKEOFF, z=0.0), mav.MAV_MISSION_INVALID_PARAM7),
])
def test_unsupported_or_bad_items_are_refused_with_the_protocols_reason(
        msg: mav.MAVLink_message, result: int) -> None:
    with pytest.raises(ItemRefused) as refused:
        convert_item(wire(msg), HOME)
    assert refused.value.result == result
    assert refused.value.reason and "\n" not in refused.value.reason


def test_latitude_beyond_the_poles_is_refused() -> None:
    m = mav.MAVLink_mission_item_int_message(1, 1, 0, REL, 16, 1, 1, 0, 0, 0, NAN, 950_000_000, 1, 5.0, 0)
    with pytest.raises(ItemRefused) as refused:
        convert_item(wire(m), HOME)
    assert refused.value.result == mav.MAV_MISSION_INVALID_PARAM5_X


def test_mission_state_follows_px4() -> None:
    assert mission_state(0, 0, -1, False, -1) == mav.MISSION_STATE_NO_MISSION
    assert mission_state(3, 0, -1, False, 2) == mav.MISSION_STATE_NOT_STARTED
    assert mission_state(3, 0, -1, True, 2) == mav.MISSION_STATE_ACTIVE
    assert mission_state(3, 1, 0, False, 2) == mav.MISSION_STATE_PAUSED
    assert mission_state(3, 2, 2, True, 2) == mav.MISSION_STATE_COMPLETE
    assert mission_current_values(0, 0, -1, False)[1] == 0xFFFF  # total: "no mission"


def test_a_mission_is_complete_once_its_last_position_is_reached() -> None:
    """The firmware does the items after the last position (DO_CHANGE_SPEED at once, the
    final NAV_RETURN_TO_LAUNCH by handing over to AUTO.RTL) without reporting them reached,
    and at the end of a mission without a return it stays in AUTO.MISSION; MAVSDK's
    mission_progress counts a mission finished only on COMPLETE."""
    # MAVSDK's example with RTL: WP 0, speed 1, WP 2, speed 3, WP 4, speed 5, RTL 6
    assert mission_state(7, 6, 4, False, 4) == mav.MISSION_STATE_COMPLETE  # AUTO.RTL flies the return
    assert mission_state(7, 5, 4, True, 4) == mav.MISSION_STATE_COMPLETE  # speed 5 done at once
    assert mission_state(7, 4, 2, True, 4) == mav.MISSION_STATE_ACTIVE
    assert mission_state(7, 4, 2, False, 4) == mav.MISSION_STATE_PAUSED  # HOLD on the way to WP 4
    assert mission_state(7, 0, 4, True, 4) == mav.MISSION_STATE_ACTIVE  # set back to item 0: flown again
    assert mission_state(6, 5, 4, True, 4) == mav.MISSION_STATE_COMPLETE  # no RTL: still AUTO.MISSION
    assert mission_state(5, 4, -1, False, 3) == mav.MISSION_STATE_NOT_STARTED


def test_the_final_item_with_a_position(rig: MissionRig) -> None:
    gcs = rig.peer()
    upload(rig, gcs, plan())
    assert rig.bridge._mission.final == 5  # NAV_LAND; the RTL after it has no position
    upload(rig, gcs, plan()[:3])
    assert rig.bridge._mission.final == 1


# -- upload and download --------------------------------------------------------------
def test_upload_then_download_gives_back_exactly_what_was_uploaded(rig: MissionRig) -> None:
    gcs = rig.peer()
    items = plan()
    ack = upload(rig, gcs, items)
    assert (ack.type, ack.mission_type, ack.target_system, ack.target_component) == (
        mav.MAV_MISSION_ACCEPTED, 0, 255, 190)
    assert rig.fw.mission_count == len(items)
    got = download(rig, gcs)
    assert [fields(m) for m in got] == [fields(m) for m in items]
    assert {(m.target_system, m.target_component) for m in got} == {(255, 190)}
    assert rig.bridge.stats().handler_errors == 0


def test_download_over_udp_loopback_with_a_pymavlink_peer() -> None:
    """The same round trip through a real UDP socket (udpin link, the peer's own port)."""
    rig = Rig(plant="nonlinear", home=HOME)
    link = UdpLink("udpin:127.0.0.1:0")
    bridge = MavlinkBridge(rig.fw, [link], home=HOME, loop_rate_hz=RATE_HZ)
    emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=bridge)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    me = mav.MAVLink(None, 255, 190)
    inbox: list[mav.MAVLink_message] = []

    def send(msg: mav.MAVLink_message) -> None:
        sock.sendto(msg.pack(me), link.local_addr)
        me.seq = (me.seq + 1) % 256

    def wait(kind: str) -> mav.MAVLink_message:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            emu.tick()
            inbox.extend(drain(sock))
            for m in inbox:
                if m.get_type() == kind:
                    inbox.remove(m)
                    return m
        raise AssertionError(f"no {kind}")

    try:
        items = plan()
        send(mav.MAVLink_mission_count_message(1, 1, len(items), 0))
        for it in items:
            assert wait("MISSION_REQUEST_INT").seq == it.seq
            send(it)
        assert wait("MISSION_ACK").type == mav.MAV_MISSION_ACCEPTED
        send(mav.MAVLink_mission_request_list_message(1, 1, 0))
        assert wait("MISSION_COUNT").count == len(items)
        for it in items:
            send(mav.MAVLink_mission_request_int_message(1, 1, it.seq, 0))
            assert fields(wait("MISSION_ITEM_INT")) == fields(it)
        send(mav.MAVLink_mission_ack_message(1, 1, 0, 0))
        assert bridge.stats().handler_errors == 0
    finally:
        sock.close()
        bridge.close()


def test_qgroundcontrol_plan_upload_and_download(rig: MissionRig) -> None:
    """QGroundControl's sequence: MISSION_ITEM_INT in GLOBAL_RELATIVE_ALT (3, not the _INT
    frame), takeoff with the vehicle's position, RTL in the MISSION frame; it reads the
    mission back after the upload; fence and rally it asks for only with MISSION_FENCE /
    MISSION_RALLY, which are not advertised."""
    gcs = rig.peer(compid=mav.MAV_COMP_ID_MISSIONPLANNER)
    frame = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT
    items = [item(0, mav.MAV_CMD_NAV_TAKEOFF, frame, params=(0.0, 0.0, 0.0, NAN), z=15.0, current=0),
             item(1, frame=frame, north=40.0, east=0.0, z=15.0, params=(0.0, 0.0, 0.0, NAN), current=0),
             item(2, frame=frame, north=40.0, east=30.0, z=20.0, params=(0.0, 0.0, 0.0, NAN), current=0),
             item(3, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, MISSION, params=(0.0, 0.0, 0.0, 0.0), z=0.0,
                  current=0)]
    assert upload(rig, gcs, items).type == mav.MAV_MISSION_ACCEPTED
    got = download(rig, gcs)
    at = mav.MAVLink_mission_item_int_message.fieldnames.index("current") - 2  # fields() drops the targets
    assert [fields(m)[:at] + fields(m)[at + 1:] for m in got] == [fields(m)[:at] + fields(m)[at + 1:]
                                                                 for m in items]
    assert [m.current for m in got] == [1, 0, 0, 0]  # all as uploaded but current: the item flown next
    flown = convert_item(wire(items[2]), HOME)
    assert (flown.x_m, flown.y_m, flown.z_m) == (pytest.approx(40.0, abs=0.02),
                                                 pytest.approx(-30.0, abs=0.02), 20.0)


def test_the_item_uploaded_as_current_is_flown_first(rig: MissionRig) -> None:
    gcs = rig.peer()
    items = [item(k, north=10.0 * k, current=int(k == 2)) for k in range(4)]
    assert upload(rig, gcs, items).type == mav.MAV_MISSION_ACCEPTED
    assert rig.fw.mission_current == 2


def test_legacy_mission_item_upload_and_mission_request_download(rig: MissionRig) -> None:
    gcs = rig.peer()
    lat, lon = latlon(20.0, -10.0)
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [0]
    gcs.send(mav.MAVLink_mission_item_message(1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 1, 1, 0.0, 2.0,
                                              0.0, NAN, lat * 1e-7, lon * 1e-7, 12.0, 0))
    rig.poll()
    (req,) = gcs.take("MISSION_REQUEST")  # the client speaks MISSION_ITEM: so do we now
    assert req.seq == 1 and gcs.take("MISSION_REQUEST_INT") == []
    gcs.send(mav.MAVLink_mission_item_message(1, 1, 1, MISSION, 20, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0))
    rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_ACCEPTED
    gcs.send(mav.MAVLink_mission_request_message(1, 1, 0, 0))
    rig.poll()
    (back,) = gcs.take("MISSION_ITEM")
    assert (back.command, back.frame, back.z) == (16, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, 12.0)
    assert (back.x, back.y) == (pytest.approx(lat * 1e-7, abs=1e-5), pytest.approx(lon * 1e-7, abs=1e-5))


def test_a_client_answering_unsupported_gets_the_other_request_message(rig: MissionRig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 1, 0))
    rig.poll()
    assert len(gcs.take("MISSION_REQUEST_INT")) == 1
    gcs.send(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_UNSUPPORTED, 0))
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST")] == [0]


def test_a_new_count_restarts_the_upload(rig: MissionRig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 3, 0))
    rig.poll()
    gcs.send(plan()[0])
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [0, 1]
    ack = upload(rig, gcs, plan()[:2])
    assert ack.type == mav.MAV_MISSION_ACCEPTED and rig.fw.mission_count == 2


def test_an_empty_upload_clears_the_mission(rig: MissionRig) -> None:
    gcs = rig.peer()
    upload(rig, gcs, plan())
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 0, 0))
    rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_ACCEPTED
    assert rig.fw.mission_count == 0 and download(rig, gcs) == []


def test_too_many_items_is_no_space(rig: MissionRig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 60000, 0))
    rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_NO_SPACE
    assert gcs.take("MISSION_REQUEST_INT") == []


# -- refusals in the protocol ---------------------------------------------------------
@pytest.mark.parametrize(("bad", "result"), [
    (item(1, frame=mav.MAV_FRAME_LOCAL_NED), mav.MAV_MISSION_UNSUPPORTED_FRAME),
    (item(1, mav.MAV_CMD_DO_SET_SERVO, MISSION), mav.MAV_MISSION_UNSUPPORTED),
    (item(1, params=(-5.0, 0.0, 0.0, NAN)), mav.MAV_MISSION_INVALID_PARAM1),
])
def test_a_refused_item_ends_the_upload_with_its_reason_and_keeps_the_old_mission(
        rig: MissionRig, bad: mav.MAVLink_message, result: int) -> None:
    gcs = rig.peer()
    upload(rig, gcs, plan()[:2])
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 3, 0))
    rig.poll()
    gcs.send(plan()[0])
    rig.poll()
    gcs.send(bad)
    rig.poll()
    (ack,) = gcs.take("MISSION_ACK")
    assert (ack.type, ack.mission_type) == (result, 0)
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [0, 1]  # nothing asked after the refusal
    texts = gcs.texts()
    assert any(t.startswith("Mission item 1 refused") for t in texts), texts
    assert rig.fw.mission_count == 2 and len(download(rig, gcs)) == 2


def test_fence_and_rally_are_refused_at_once_and_empty_ones_accepted(rig: MissionRig) -> None:
    gcs = rig.peer()
    for plan_type in (mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY):
        gcs.send(mav.MAVLink_mission_count_message(1, 1, 4, plan_type))
        rig.poll()
        (ack,) = gcs.take("MISSION_ACK")
        assert (ack.type, ack.mission_type) == (mav.MAV_MISSION_UNSUPPORTED, plan_type)
        assert gcs.take("MISSION_REQUEST_INT") == []
        gcs.send(mav.MAVLink_mission_count_message(1, 1, 0, plan_type))
        rig.poll()
        assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_ACCEPTED
        assert download(rig, gcs, plan_type) == []
        gcs.send(mav.MAVLink_mission_clear_all_message(1, 1, plan_type))
        rig.poll()
        (ack,) = gcs.take("MISSION_ACK")
        assert (ack.type, ack.mission_type) == (mav.MAV_MISSION_ACCEPTED, plan_type)


def test_a_second_client_is_denied_while_a_transfer_runs(rig: MissionRig) -> None:
    gcs, other = rig.peer(), rig.peer(OTHER_GCS, sysid=254)
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    rig.poll()
    for msg in (mav.MAVLink_mission_count_message(1, 1, 1, 0),
                mav.MAVLink_mission_request_list_message(1, 1, 0),
                mav.MAVLink_mission_clear_all_message(1, 1, 0), plan()[0]):
        other.send(msg)
        rig.poll()
        (ack,) = other.take("MISSION_ACK")
        assert ack.type == mav.MAV_MISSION_DENIED and (ack.target_system, ack.target_component) == (254, 190)
    for it in plan()[:2]:
        gcs.send(it)
        rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_ACCEPTED
    assert upload(rig, other, plan()[:1]).type == mav.MAV_MISSION_ACCEPTED  # free again


def test_clear_all_clears_the_firmwares_mission(rig: MissionRig) -> None:
    gcs = rig.peer()
    upload(rig, gcs, plan())
    gcs.send(mav.MAVLink_mission_clear_all_message(1, 1, mav.MAV_MISSION_TYPE_MISSION))
    rig.poll()
    (ack,) = gcs.take("MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mav.MAV_MISSION_ACCEPTED, 0)
    assert rig.fw.mission_count == 0 and download(rig, gcs) == []


def test_the_paper_plant_refuses_a_mission_in_the_ack() -> None:
    """The firmware decides: on the paper plant (no position control) the upload ends
    MAV_MISSION_UNSUPPORTED, with the firmware's reason as STATUSTEXT."""
    rig = Rig(home=HOME)
    gcs = rig.peer()
    ack = upload(rig, gcs, plan()[:2])
    assert ack.type == mav.MAV_MISSION_UNSUPPORTED
    rig.step(1)
    assert any("mission refused" in t for t in gcs.texts())


# -- set current, MISSION_CURRENT, MISSION_ITEM_REACHED --------------------------------
def test_set_current_replies_mission_current(rig: MissionRig) -> None:
    gcs = rig.peer()
    upload(rig, gcs, plan())
    gcs.send(mav.MAVLink_mission_set_current_message(1, 1, 3))
    rig.poll()
    (cur,) = gcs.take("MISSION_CURRENT")
    assert (cur.seq, cur.total) == (3, len(plan()))
    assert rig.fw.mission_current == 3
    gcs.send(mav.MAVLink_mission_set_current_message(1, 1, 40))  # beyond the mission
    rig.poll()
    rig.step(1)
    assert [m.seq for m in gcs.take("MISSION_CURRENT") if m.seq == 40] == []
    assert any("40" in t for t in gcs.texts())
    gcs.command_long(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 1.0)
    rig.poll()
    assert [(a.command, a.result) for a in gcs.acks()] == [(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 0)]
    assert rig.fw.mission_current == 1


def test_set_current_is_refused_during_an_upload(rig: MissionRig) -> None:
    gcs = rig.peer()
    upload(rig, gcs, plan())
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    rig.poll()
    gcs.command_long(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 2.0)
    rig.poll()
    assert [a.result for a in gcs.acks()] == [mav.MAV_RESULT_DENIED]
    assert any("during an upload" in t for t in gcs.texts())


def heard(rig: Rig) -> Peer:
    """A ground station the link has heard from (broadcasts reach it)."""
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 8, 0, 0, 4, 3))
    rig.poll()
    return gcs


def test_mission_current_streams_at_1_hz_with_the_total(rig: MissionRig) -> None:
    gcs = heard(rig)
    rig.run(2.0)
    before = gcs.take("MISSION_CURRENT")
    assert 1 <= len(before) <= 3 and before[-1].total == 0xFFFF  # no mission yet
    assert before[-1].mission_state == mav.MISSION_STATE_NO_MISSION
    upload(rig, gcs, plan())
    rig.run(2.0)
    after = gcs.take("MISSION_CURRENT")
    assert 1 <= len(after) <= 3
    assert (after[-1].seq, after[-1].total, after[-1].mission_state) == (
        0, len(plan()), mav.MISSION_STATE_NOT_STARTED)


def test_mission_item_reached_is_sent_when_the_snapshot_says_so(rig: MissionRig) -> None:
    gcs = heard(rig)
    t = rig.emu.t_s
    for k, reached in enumerate((-1, -1, 0, 0, 1, 3)):
        now = t + 0.1 * k  # faster than MISSION_CURRENT's 1 Hz
        rig.bridge.publish(snapshot(time_s=now, mission_reached=reached, mission_current=reached + 1,
                                    mode=FlightMode.AUTO_MISSION), now)
    rig.deliver()
    assert [m.seq for m in gcs.take("MISSION_ITEM_REACHED")] == [0, 1, 3]
    # MISSION_CURRENT at once whenever the current item changes, not only at 1 Hz
    seqs = [m.seq for m in gcs.take("MISSION_CURRENT")]
    assert [s for k, s in enumerate(seqs) if k == 0 or s != seqs[k - 1]][-3:] == [1, 2, 4]


def test_mission_start_and_autopilot_version(rig: MissionRig) -> None:
    gcs = rig.peer()
    gcs.command_long(mav.MAV_CMD_MISSION_START, NAN, NAN)
    rig.poll()
    (ack,) = gcs.acks()
    assert ack.command == mav.MAV_CMD_MISSION_START  # with no mission the firmware decides
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    rig.poll()
    rig.step(1)
    (av,) = gcs.take("AUTOPILOT_VERSION")
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert not av.capabilities & (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                                  | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)


# -- lost, repeated, out-of-order and garbage input ------------------------------------
def test_a_lost_item_is_asked_for_again_by_wall_time_then_given_up(rig: MissionRig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [0]
    rig.run(5.0)  # simulated time alone does not resend: the client's timeouts are wall time
    assert gcs.take("MISSION_REQUEST_INT") == []
    rig.clock.t += RETRY_S + 0.01
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [0]
    gcs.send(plan()[0])  # the item arrives after the resend: the next one is asked for
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [1]
    for _ in range(RETRIES):
        rig.clock.t += RETRY_S + 0.01
        rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [1] * RETRIES
    assert gcs.take("MISSION_ACK") == []
    rig.clock.t += RETRY_S + 0.01
    rig.poll()
    (ack,) = gcs.take("MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_ERROR
    assert any("not received" in t for t in gcs.texts())
    assert rig.fw.mission_count == 0
    assert upload(rig, gcs, plan()[:1]).type == mav.MAV_MISSION_ACCEPTED  # idle again


def test_a_silent_download_times_out(rig: MissionRig) -> None:
    gcs, other = rig.peer(), rig.peer(OTHER_GCS, sysid=254)
    upload(rig, gcs, plan())
    gcs.send(mav.MAVLink_mission_request_list_message(1, 1, 0))
    rig.poll()
    other.send(mav.MAVLink_mission_request_list_message(1, 1, 0))
    rig.poll()
    assert other.take("MISSION_ACK")[0].type == mav.MAV_MISSION_DENIED
    rig.clock.t += TIMEOUT_S + 0.1
    other.send(mav.MAVLink_mission_request_list_message(1, 1, 0))
    rig.poll()
    assert other.take("MISSION_COUNT")[0].count == len(plan())


def test_a_download_that_sent_everything_does_not_block_another_client(rig: MissionRig) -> None:
    """MAVProxy's ``wp list`` asks for several items at once and sends no MISSION_ACK."""
    gcs, other = rig.peer(), rig.peer(OTHER_GCS, sysid=254)
    upload(rig, gcs, plan())
    gcs.send(mav.MAVLink_mission_request_list_message(1, 1, 0))
    gcs.send(*(mav.MAVLink_mission_request_int_message(1, 1, seq, 0) for seq in reversed(range(len(plan())))))
    rig.poll()
    assert sorted(m.seq for m in gcs.take("MISSION_ITEM_INT")) == list(range(len(plan())))
    assert upload(rig, other, plan()[:2]).type == mav.MAV_MISSION_ACCEPTED


def test_out_of_order_duplicate_and_stray_items(rig: MissionRig) -> None:
    gcs = rig.peer()
    items = plan()
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 3, 0))
    rig.poll()
    gcs.take("MISSION_REQUEST_INT")
    gcs.send(items[2])  # ahead of its turn: item 0 is asked for again
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [0]
    gcs.send(items[0])
    gcs.send(items[0])  # a duplicate: ignored
    rig.poll()
    assert [m.seq for m in gcs.take("MISSION_REQUEST_INT")] == [1]
    gcs.send(item(7))  # beyond the count
    rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_INVALID_SEQUENCE
    gcs.send(items[1])  # no upload any more
    rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_ERROR
    gcs.send(mav.MAVLink_mission_request_int_message(1, 1, 9, 0))  # nothing to download
    rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_INVALID_SEQUENCE
    assert rig.bridge.stats().handler_errors == 0


def test_the_last_item_again_gets_the_ack_again(rig: MissionRig) -> None:
    """A client whose final MISSION_ACK was lost sends its last item again (PX4 re-acks)."""
    gcs = rig.peer()
    items = plan()[:2]
    upload(rig, gcs, items)
    gcs.send(items[-1])
    rig.poll()
    assert gcs.take("MISSION_ACK")[0].type == mav.MAV_MISSION_ACCEPTED


def test_messages_for_another_vehicle_are_ignored(rig: MissionRig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_mission_count_message(7, 1, 3, 0), mav.MAVLink_mission_request_list_message(7, 1, 0))
    rig.poll()
    assert gcs.take() == []


_u8 = st.integers(0, 255)
_u16 = st.integers(0, 0xFFFF)
_i32 = st.integers(-(2**31), 2**31 - 1)
_f = st.floats(width=32, allow_nan=True, allow_infinity=True)
_mission_msgs = st.one_of(
    st.builds(mav.MAVLink_mission_count_message, st.just(1), st.just(1), st.integers(0, 8), _u8),
    st.builds(mav.MAVLink_mission_item_int_message, st.just(1), st.just(1), st.integers(0, 9), _u8, _u16, _u8,
              _u8, _f, _f, _f, _f, _i32, _i32, _f, st.sampled_from([0, 1, 2, 255, 7])),
    st.builds(mav.MAVLink_mission_item_message, st.just(1), st.just(1), st.integers(0, 9), _u8, _u16, _u8,
              _u8, _f, _f, _f, _f, _f, _f, _f, _u8),
    st.builds(mav.MAVLink_mission_request_int_message, st.just(1), st.just(1), _u16, _u8),
    st.builds(mav.MAVLink_mission_request_message, st.just(1), st.just(1), _u16, _u8),
    st.builds(mav.MAVLink_mission_request_list_message, st.just(1), st.just(1), _u8),
    st.builds(mav.MAVLink_mission_ack_message, st.just(1), st.just(1), _u8, _u8),
    st.builds(mav.MAVLink_mission_clear_all_message, st.just(1), st.just(1), _u8),
    st.builds(mav.MAVLink_mission_set_current_message, st.just(1), st.just(1), _u16),
)


@settings(max_examples=60, deadline=None)
@given(st.lists(_mission_msgs, min_size=1, max_size=25))
def test_any_mission_traffic_is_answered_without_a_traceback(msgs: list[mav.MAVLink_message]) -> None:
    rig = MissionRig()
    gcs = rig.peer(GCS_ADDR)
    for msg in msgs:
        gcs.send(msg)
        rig.poll()
        rig.clock.t += 0.1
    rig.step(20)
    assert rig.bridge.stats().handler_errors == 0
    for m in gcs.take():
        assert all(math.isfinite(v) for v in (getattr(m, f) for f in m.get_fieldnames())
                   if isinstance(v, float)) or m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM")


def test_every_item_flown_is_reported_reached_even_when_they_follow_within_a_tick(rig: MissionRig) -> None:
    """The real firmware flies the plan from the ground: each item, DO_CHANGE_SPEED (reached as
    soon as it is flown) and a zero-hold waypoint followed at once by the next item included,
    gets one MISSION_ITEM_REACHED, in order."""
    gcs = heard(rig)
    items = [item(0, mav.MAV_CMD_NAV_TAKEOFF, params=(NAN, NAN, NAN, NAN), z=3.0),
             item(1, mav.MAV_CMD_DO_CHANGE_SPEED, MISSION, params=(1.0, 4.0, -1.0, 0.0), z=NAN),
             item(2, north=6.0, east=0.0, z=3.0, params=(0.0, 1.0, 0.0, NAN)),
             item(3, mav.MAV_CMD_DO_CHANGE_SPEED, MISSION, params=(1.0, 2.0, -1.0, 0.0), z=NAN),
             item(4, north=6.0, east=4.0, z=3.0, params=(0.0, 1.0, 0.0, NAN)),
             item(5, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, MISSION, params=(NAN, NAN, NAN, NAN), z=0.0)]
    assert upload(rig, gcs, items).type == mav.MAV_MISSION_ACCEPTED
    assert rig.fw.set_param("RTL_RETURN_ALT", 3.0).accepted
    rig.fw.arm()
    assert rig.fw.start_mission()[0] is CommandResult.ACCEPTED
    rig.run(60.0)
    assert [m.seq for m in gcs.take("MISSION_ITEM_REACHED")] == [0, 1, 2, 3, 4, 5]
    assert not rig.fw.state.armed  # returned and landed
