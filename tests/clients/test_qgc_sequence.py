"""QGroundControl's connection sequence replayed by a pymavlink peer over loopback UDP.

QGC cannot run headless here, so a scripted peer sends what QGC sends, in QGC's order
(``src/Vehicle/InitialConnectStateMachine.cc``: AUTOPILOT_VERSION, standard modes,
component information, parameters, mission, then geofence and rally only if the
capabilities announce them), then switches modes the way QGC does on PX4 (the SET_MODE
message, no ACK; it watches the HEARTBEAT) and pings; and a plan as QGC uploads,
verifies and starts it. Every answer is checked against what QGC needs of a PX4 vehicle.
Everything runs against ``python -m fcu``, in real time (the plan's flight at 5×).
"""

from __future__ import annotations

import os
import struct
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

from tests.clients.conftest import EmulatorProcess, StartEmulator

mav = mavutil.mavlink
QGC_SYSID, QGC_COMPID = 255, mav.MAV_COMP_ID_MISSIONPLANNER  # 190
PX4_HOLD = 0x03040000  # AUTO.LOITER: main 4, sub 3
PX4_LAND = 0x06040000  # AUTO.LAND: main 4, sub 6
REQUIRED_CAPABILITIES = (
    mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
    mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT, mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
    mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
    mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
    mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
)


class QgcPeer:
    """A pymavlink ground station with QGC's ids that keeps its 1 Hz HEARTBEAT going while it waits."""

    def __init__(self, vehicle: EmulatorProcess) -> None:
        self.vehicle = vehicle
        port = vehicle.ports[0]
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=QGC_SYSID,
                                               source_component=QGC_COMPID)
        self.received: list[Any] = []
        self.commands_sent: Counter[int] = Counter()
        self._next_heartbeat = 0.0

    def close(self) -> None:
        self.conn.close()

    def _heartbeat_if_due(self) -> None:
        # udpin learns the emulator's address from its first datagram: send only after that.
        if self.received and time.monotonic() >= self._next_heartbeat:
            self.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mav.MAV_STATE_ACTIVE)
            self._next_heartbeat = time.monotonic() + 1.0

    def wait(self, match: Callable[[Any], bool], timeout_s: float, what: str) -> Any:
        """The first message from now on for which ``match`` holds; fails after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        seen: Counter[str] = Counter()
        while time.monotonic() < deadline:
            self._heartbeat_if_due()
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.received.append(msg)
            seen[msg.get_type()] += 1
            if match(msg):
                return msg
        pytest.fail(f"no {what} within {timeout_s} s; received meanwhile: {dict(seen)}; "
                    f"emulator log:\n{self.vehicle.log()[-3000:]}")

    def drain(self, seconds: float) -> None:
        """Receive (and record) whatever arrives for ``seconds``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self._heartbeat_if_due()
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.received.append(msg)

    def wait_type(self, kind: str, timeout_s: float, match: Callable[[Any], bool] = lambda m: True) -> Any:
        return self.wait(lambda m: m.get_type() == kind and match(m), timeout_s, kind)

    def command_long(self, command: int, *params: float) -> Any:
        """COMMAND_LONG to the autopilot (1, 1) as QGC sends it; returns its COMMAND_ACK."""
        p = (list(params) + [0.0] * 7)[:7]
        self.conn.mav.command_long_send(1, mav.MAV_COMP_ID_AUTOPILOT1, command, 0, *p)
        self.commands_sent[command] += 1
        ack = self.wait_type("COMMAND_ACK", 3.0, lambda m: m.command == command)  # QGC waits ~3 s
        assert (ack.target_system, ack.target_component) == (QGC_SYSID, QGC_COMPID)
        assert (ack.get_srcSystem(), ack.get_srcComponent()) == (1, 1)
        return ack

    def request_message(self, msg_id: int) -> Any:
        return self.command_long(mav.MAV_CMD_REQUEST_MESSAGE, float(msg_id))


@pytest.fixture
def vehicle(emulator: StartEmulator) -> EmulatorProcess:
    return emulator("paper")


@pytest.fixture
def qgc(vehicle: EmulatorProcess) -> Iterator[QgcPeer]:
    peer = QgcPeer(vehicle)
    yield peer
    peer.close()


def _int_from_param_float(value: float) -> int:
    """PX4's PARAM_ENCODE_BYTEWISE: the int32's bytes carried in the float."""
    return int(struct.unpack("<i", struct.pack("<f", value))[0])


def test_qgc_initial_connect_then_mode_switch_and_ping(vehicle: EmulatorProcess, qgc: QgcPeer) -> None:
    # The vehicle's HEARTBEAT: a PX4 quadrotor, MAVLink 2, sysid 1 / compid 1.
    hb = qgc.wait_type("HEARTBEAT", 15.0)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, mav.MAV_COMP_ID_AUTOPILOT1)
    assert (hb.type, hb.autopilot) == (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4)
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mav.MAV_STATE_STANDBY
    assert hb.get_msgbuf()[0] == 0xFD, "not a MAVLink 2 frame"
    qgc.wait_type("HEARTBEAT", 3.0)  # and again, at 1 Hz, now that our GCS HEARTBEAT went out

    # 1. REQUEST_MESSAGE AUTOPILOT_VERSION: ACK ACCEPTED, then the message.
    assert qgc.request_message(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == mav.MAV_RESULT_ACCEPTED
    av = qgc.wait_type("AUTOPILOT_VERSION", 2.0)
    for bit in REQUIRED_CAPABILITIES:
        assert av.capabilities & bit, f"AUTOPILOT_VERSION.capabilities lacks {bit:#x}"
    # No MISSION_FENCE / MISSION_RALLY: QGC then skips the geofence and rally downloads.
    assert not av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    assert not av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY

    # 2. Standard modes, 3. component metadata (then its older COMPONENT_INFORMATION): UNSUPPORTED.
    for msg_id in (435, 397, 395):  # AVAILABLE_MODES, COMPONENT_METADATA, COMPONENT_INFORMATION
        assert qgc.request_message(msg_id).result == mav.MAV_RESULT_UNSUPPORTED, msg_id

    # 4. PARAM_REQUEST_LIST (to MAV_COMP_ID_ALL): every index 0..N-1 exactly once, one param_count.
    qgc.conn.mav.param_request_list_send(1, 0)
    params: dict[int, Any] = {}
    counts: set[int] = set()

    def collect(m: Any) -> bool:
        if m.get_type() == "PARAM_VALUE":
            assert m.param_index not in params, f"index {m.param_index} sent twice"
            params[m.param_index] = m
            counts.add(m.param_count)
        return bool(counts) and len(params) >= max(counts)

    qgc.wait(collect, 10.0, "complete parameter list")
    (n,) = counts
    assert n > 50 and sorted(params) == list(range(n))
    by_name = {m.param_id: m for m in params.values()}
    assert len(by_name) == n and all(len(name) <= 16 for name in by_name)
    law = by_name["FCU_LAW"]
    assert law.param_type == mav.MAV_PARAM_TYPE_INT32
    assert _int_from_param_float(law.param_value) == 5  # PD2-LQR, the default --law, bytewise
    assert by_name["MIS_TAKEOFF_ALT"].param_type == mav.MAV_PARAM_TYPE_REAL32

    # 5. Mission download: MISSION_COUNT 0 of the same mission_type, addressed to us.
    qgc.conn.mav.mission_request_list_send(1, mav.MAV_COMP_ID_AUTOPILOT1, mav.MAV_MISSION_TYPE_MISSION)
    count = qgc.wait_type("MISSION_COUNT", 3.0)
    assert (count.count, count.mission_type) == (0, mav.MAV_MISSION_TYPE_MISSION)
    assert (count.target_system, count.target_component) == (QGC_SYSID, QGC_COMPID)

    # Arm (QGC: COMPONENT_ARM_DISARM), then mode changes with the SET_MODE message as QGC
    # sends them on PX4 (base_mode CUSTOM_MODE_ENABLED plus the armed bit it sees).
    assert qgc.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == mav.MAV_RESULT_ACCEPTED
    qgc.wait_type("HEARTBEAT", 3.0, lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    armed_base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED
    qgc.conn.mav.set_mode_send(1, armed_base, PX4_HOLD)
    hb = qgc.wait_type("HEARTBEAT", 3.0, lambda m: m.custom_mode == PX4_HOLD)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == mav.MAV_STATE_ACTIVE
    qgc.conn.mav.set_mode_send(1, armed_base, PX4_LAND)
    # The paper plant has no ground: AUTO.LAND ends (disarmed) within one HEARTBEAT period,
    # so the LAND HEARTBEAT itself may never be sent; the landing shows in the STATUSTEXT.
    qgc.wait_type("HEARTBEAT", 10.0, lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    texts = [m.text for m in qgc.received if m.get_type() == "STATUSTEXT"]
    assert any("LAND" in t for t in texts), texts

    # PING request (target 0/0): answered with the same time and seq, targeted at us.
    t_usec = int(time.time() * 1e6)
    qgc.conn.mav.ping_send(t_usec, 42, 0, 0)
    pong = qgc.wait_type("PING", 3.0, lambda m: m.seq == 42)
    assert (pong.time_usec, pong.target_system, pong.target_component) == (t_usec, QGC_SYSID, QGC_COMPID)
    assert (pong.get_srcSystem(), pong.get_srcComponent()) == (1, 1)

    # Exactly one COMMAND_ACK per COMMAND_LONG (late duplicates would confuse QGC's retry logic).
    qgc.drain(1.0)
    acks = Counter(m.command for m in qgc.received if m.get_type() == "COMMAND_ACK")
    assert acks == qgc.commands_sent
    # Everything the vehicle sent came from 1/1 as MAVLink 2.
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in qgc.received} == {(1, 1)}
    assert all(m.get_msgbuf()[0] == 0xFD for m in qgc.received)
    vehicle.assert_healthy()


def _qgc_item(seq: int, command: int, frame: int, params: tuple[float, float, float, float],
              lat_lon: tuple[float, float] | None, alt_m: float) -> Any:
    """A MISSION_ITEM_INT as QGroundControl's plan manager sends it to PX4 (autocontinue 1,
    current 0, GLOBAL_RELATIVE_ALT with integer degrees × 1e7, MISSION for DO and RTL items)."""
    lat, lon = (0, 0) if lat_lon is None else (round(lat_lon[0] * 1e7), round(lat_lon[1] * 1e7))
    return mav.MAVLink_mission_item_int_message(1, mav.MAV_COMP_ID_AUTOPILOT1, seq, frame, command, 0, 1,
                                                *params, lat, lon, alt_m, mav.MAV_MISSION_TYPE_MISSION)


def test_qgc_plan_upload_download_and_flight(emulator: StartEmulator) -> None:
    """A plan as QGC uploads it (take-off, waypoint, speed change, return), read back item by
    item as QGC verifies it, started with MISSION_START and flown to the landing at home."""
    vehicle = emulator("nonlinear", 1, "--speedup", "5")
    qgc = QgcPeer(vehicle)
    try:
        home = qgc.wait_type("HOME_POSITION", 10.0)
        lat0, lon0 = home.latitude / 1e7, home.longitude / 1e7
        north = (lat0 + 10.0 / 6378137.0 * 57.29577951308232, lon0)  # 10 m north of home
        rel, mission = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_MISSION
        nan = float("nan")
        plan = [_qgc_item(0, mav.MAV_CMD_NAV_TAKEOFF, rel, (0.0, 0.0, 0.0, nan), (lat0, lon0), 5.0),
                _qgc_item(1, mav.MAV_CMD_DO_CHANGE_SPEED, mission, (1.0, 3.0, -1.0, 0.0), None, 0.0),
                _qgc_item(2, mav.MAV_CMD_NAV_WAYPOINT, rel, (0.0, 0.0, 0.0, nan), north, 5.0),
                _qgc_item(3, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, mission, (0.0, 0.0, 0.0, 0.0), None, 0.0)]
        qgc.conn.mav.param_set_send(1, mav.MAV_COMP_ID_AUTOPILOT1, b"RTL_RETURN_ALT", 5.0,
                                    mav.MAV_PARAM_TYPE_REAL32)
        qgc.wait_type("PARAM_VALUE", 3.0, lambda m: m.param_id == "RTL_RETURN_ALT" and m.param_value == 5.0)

        # Upload: MISSION_COUNT, then each MISSION_REQUEST_INT answered, then MISSION_ACK.
        qgc.conn.mav.mission_count_send(1, mav.MAV_COMP_ID_AUTOPILOT1, len(plan),
                                        mav.MAV_MISSION_TYPE_MISSION)
        for item in plan:
            req = qgc.wait_type("MISSION_REQUEST_INT", 3.0)
            assert (req.seq, req.target_system, req.target_component) == (item.seq, QGC_SYSID, QGC_COMPID)
            qgc.conn.mav.send(item)
        ack = qgc.wait_type("MISSION_ACK", 3.0)
        assert (ack.type, ack.mission_type) == (mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION)

        # Download, as QGC reads a vehicle's plan: every item comes back as sent.
        qgc.conn.mav.mission_request_list_send(1, mav.MAV_COMP_ID_AUTOPILOT1, mav.MAV_MISSION_TYPE_MISSION)
        assert qgc.wait_type("MISSION_COUNT", 3.0).count == len(plan)
        for item in plan:
            qgc.conn.mav.mission_request_int_send(1, mav.MAV_COMP_ID_AUTOPILOT1, item.seq,
                                                  mav.MAV_MISSION_TYPE_MISSION)
            back = qgc.wait_type("MISSION_ITEM_INT", 3.0, lambda m, s=item.seq: m.seq == s)
            for name in ("frame", "command", "x", "y", "autocontinue"):
                assert getattr(back, name) == getattr(item, name), (item.seq, name)
            assert back.z == pytest.approx(item.z)
            for name in ("param1", "param2", "param3", "param4"):
                a, b = getattr(back, name), getattr(item, name)
                assert (a != a and b != b) or a == pytest.approx(b), (item.seq, name)
        qgc.conn.mav.mission_ack_send(1, mav.MAV_COMP_ID_AUTOPILOT1, mav.MAV_MISSION_ACCEPTED,
                                      mav.MAV_MISSION_TYPE_MISSION)

        # Fly it: arm, MISSION_START (QGC's "Start Mission" on PX4); every item reached in order.
        assert qgc.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == mav.MAV_RESULT_ACCEPTED
        assert qgc.command_long(mav.MAV_CMD_MISSION_START, 0.0, 0.0).result == mav.MAV_RESULT_ACCEPTED
        qgc.wait_type("HEARTBEAT", 30.0, lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        reached = [m.seq for m in qgc.received if m.get_type() == "MISSION_ITEM_REACHED"]
        assert reached == [0, 1, 2, 3], reached
        position = qgc.wait_type("LOCAL_POSITION_NED", 3.0)
        assert abs(position.x) < 1.0 and abs(position.y) < 1.0 and abs(position.z) < 0.1  # landed at home
        vehicle.assert_healthy()
    finally:
        qgc.close()


#: QGroundControl's log download chunk (LogDownloadController: 512 bins of one LOG_DATA).
QGC_CHUNK = 512 * 90


def _qgc_download(qgc: QgcPeer, log_id: int, size: int) -> bytes:
    """Download log ``log_id`` of ``size`` bytes as QGC does: a LOG_REQUEST_DATA per chunk,
    the chunk's missing bins asked for again, a LOG_REQUEST_END at the end."""
    data = bytearray(size)
    for start in range(0, size, QGC_CHUNK):
        count = min(QGC_CHUNK, size - start)
        missing = set(range(start, start + count, 90))
        for _attempt in range(5):
            qgc.conn.mav.log_request_data_send(1, mav.MAV_COMP_ID_AUTOPILOT1, log_id, min(missing),
                                               start + count - min(missing))
            deadline = time.monotonic() + 3.0
            while missing and time.monotonic() < deadline:
                msg = qgc.conn.recv_match(type="LOG_DATA", blocking=True, timeout=0.2)
                if msg is None or msg.id != log_id:
                    continue
                data[msg.ofs:msg.ofs + msg.count] = bytes(msg.data[:msg.count])
                missing.discard(msg.ofs)
                if msg.ofs + msg.count >= start + count:
                    break
            if not missing:
                break
        assert not missing, f"chunk at {start}: {len(missing)} bins missing"
    qgc.conn.mav.log_request_end_send(1, mav.MAV_COMP_ID_AUTOPILOT1)
    return bytes(data)


def test_qgc_lists_and_downloads_a_flight_log(emulator: StartEmulator, tmp_path: Path) -> None:
    from pyulog import ULog

    vehicle = emulator("paper", 1, "--log", str(tmp_path / "log"))
    qgc = QgcPeer(vehicle)
    try:
        qgc.wait_type("HEARTBEAT", 15.0)
        qgc.wait_type("HEARTBEAT", 3.0)
        # A short flight: armed, held, landed (the paper plant's landing disarms): one log.
        assert qgc.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == mav.MAV_RESULT_ACCEPTED
        qgc.drain(1.0)
        assert qgc.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0).result == \
            mav.MAV_RESULT_ACCEPTED
        qgc.wait_type("HEARTBEAT", 3.0, lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        (path,) = sorted((tmp_path / "log").glob("*/*.ulg"))
        # QGC's log page: LOG_REQUEST_LIST(0, 0xFFFF), then every LOG_ENTRY.
        qgc.conn.mav.log_request_list_send(1, mav.MAV_COMP_ID_AUTOPILOT1, 0, 0xFFFF)
        entries: dict[int, Any] = {}

        def listed(m: Any) -> bool:
            if m.get_type() == "LOG_ENTRY":
                entries[m.id] = m
            return bool(entries) and len(entries) == next(iter(entries.values())).num_logs

        qgc.wait(listed, 5.0, "every LOG_ENTRY")
        assert sorted(entries) == [0, 1]  # the ring (log 0) and the flight's file
        entry = entries[1]
        assert entry.last_log_num == 1 and entry.size == path.stat().st_size and entry.time_utc > 1.7e9
        blob = _qgc_download(qgc, 1, entry.size)
        assert blob == path.read_bytes()
        (tmp_path / "downloaded.ulg").write_bytes(blob)
        ulog = ULog(str(tmp_path / "downloaded.ulg"))
        assert not ulog.file_corruption
        rows = ulog.get_dataset("fcu_loop").data
        assert 0.8e6 <= rows["timestamp"][-1] - rows["timestamp"][0] <= 3e6  # the second armed, in µs
        assert ulog.logged_messages[0].message == "armed"  # the log opens with its arming
        vehicle.assert_healthy()
    finally:
        qgc.close()
