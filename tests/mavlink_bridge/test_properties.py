"""Property tests: hostile field values in every accepted message never raise and get the right answer.

The hostile values: NaN, inf, float32 extremes, negative and huge integers, wrong targets.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from mavlink_bridge.bridge import ACCEPTED
from mavlink_bridge.commands import COMMANDS
from mavlink_bridge.frames import QUATERNION_NORM_TOLERANCE
from tests.mavlink_bridge.helpers import GCS_ADDR, FakeRig, Rig, all_floats, snapshot

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

f32 = st.one_of(st.floats(width=32), st.sampled_from([math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 0.0,
                                                        1.0, -1.0, 21196.0, 1e-45]))
u8 = st.integers(0, 255)
u16 = st.integers(0, 2**16 - 1)
u32 = st.integers(0, 2**32 - 1)
i32 = st.integers(-(2**31), 2**31 - 1)
i64 = st.integers(-(2**63), 2**63 - 1)
u64 = st.integers(0, 2**64 - 1)
target_sys = st.one_of(st.sampled_from([0, 1, 2, 255]), u8)
target_comp = st.one_of(st.sampled_from([0, 1, 100, 190]), u8)
command_id = st.one_of(st.sampled_from(sorted(COMMANDS)), u16)
name = st.one_of(st.sampled_from(["FCU_LAW", "MIS_TAKEOFF_ALT", "NAV_DLL_ACT", "AF_MASS", "PID_Z_P", ""]),
                 st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=16))

MESSAGES: dict[str, st.SearchStrategy[Any]] = {
    "HEARTBEAT": st.builds(mav.MAVLink_heartbeat_message, u8, u8, u8, u32, u8, u8),
    "COMMAND_LONG": st.builds(mav.MAVLink_command_long_message, target_sys, target_comp, command_id, u8,
                              f32, f32, f32, f32, f32, f32, f32),
    "COMMAND_INT": st.builds(mav.MAVLink_command_int_message, target_sys, target_comp, u8, command_id, u8, u8,
                             f32, f32, f32, f32, i32, i32, f32),
    "SET_MODE": st.builds(mav.MAVLink_set_mode_message, target_sys, u8, u32),
    "SET_ATTITUDE_TARGET": st.builds(mav.MAVLink_set_attitude_target_message, u32, target_sys, target_comp,
                                     u8, st.lists(f32, min_size=4, max_size=4), f32, f32, f32, f32),
    "SET_POSITION_TARGET_LOCAL_NED": st.builds(
        mav.MAVLink_set_position_target_local_ned_message, u32, target_sys, target_comp, u8, u16,
        f32, f32, f32, f32, f32, f32, f32, f32, f32, f32, f32),
    "SET_POSITION_TARGET_GLOBAL_INT": st.builds(
        mav.MAVLink_set_position_target_global_int_message, u32, target_sys, target_comp, u8, u16, i32, i32,
        f32, f32, f32, f32, f32, f32, f32, f32, f32),
    "MANUAL_CONTROL": st.builds(mav.MAVLink_manual_control_message, target_sys,
                                *[st.one_of(st.sampled_from([-1000, 0, 500, 1000, 1001, 2**15 - 1]),
                                            st.integers(-(2**15), 2**15 - 1))] * 4, u16),
    "PARAM_REQUEST_LIST": st.builds(mav.MAVLink_param_request_list_message, target_sys, target_comp),
    "PARAM_REQUEST_READ": st.builds(mav.MAVLink_param_request_read_message, target_sys, target_comp,
                                    name.map(str.encode), st.integers(-(2**15), 2**15 - 1)),
    "PARAM_SET": st.builds(mav.MAVLink_param_set_message, target_sys, target_comp, name.map(str.encode), f32,
                           st.one_of(st.sampled_from([6, 9]), u8)),
    "MISSION_REQUEST_LIST": st.builds(mav.MAVLink_mission_request_list_message, target_sys, target_comp, u8),
    "MISSION_COUNT": st.builds(mav.MAVLink_mission_count_message, target_sys, target_comp, u16, u8),
    "MISSION_CLEAR_ALL": st.builds(mav.MAVLink_mission_clear_all_message, target_sys, target_comp, u8),
    "MISSION_ITEM_INT": st.builds(mav.MAVLink_mission_item_int_message, target_sys, target_comp, u16, u8, u16,
                                  u8, u8, f32, f32, f32, f32, i32, i32, f32, u8),
    "MISSION_ITEM": st.builds(mav.MAVLink_mission_item_message, target_sys, target_comp, u16, u8, u16, u8, u8,
                              f32, f32, f32, f32, f32, f32, f32, u8),
    "MISSION_REQUEST_INT": st.builds(mav.MAVLink_mission_request_int_message, target_sys, target_comp, u16,
                                     u8),
    "MISSION_REQUEST": st.builds(mav.MAVLink_mission_request_message, target_sys, target_comp, u16, u8),
    "MISSION_ACK": st.builds(mav.MAVLink_mission_ack_message, target_sys, target_comp, u8, u8),
    "MISSION_SET_CURRENT": st.builds(mav.MAVLink_mission_set_current_message, target_sys, target_comp, u16),
    "PING": st.builds(mav.MAVLink_ping_message, u64, u32, target_sys, target_comp),
    "TIMESYNC": st.builds(mav.MAVLink_timesync_message, i64, i64),
    "FILE_TRANSFER_PROTOCOL": st.builds(mav.MAVLink_file_transfer_protocol_message, u8, target_sys,
                                        target_comp, st.lists(u8, min_size=251, max_size=251)),
    "LOG_REQUEST_LIST": st.builds(mav.MAVLink_log_request_list_message, target_sys, target_comp, u16, u16),
    "LOG_REQUEST_DATA": st.builds(mav.MAVLink_log_request_data_message, target_sys, target_comp, u16,
                                  st.one_of(st.sampled_from([0, 89, 90, 2**32 - 1]), u32),
                                  st.one_of(st.sampled_from([0, 1, 90, 2**32 - 1]), u32)),
    "LOG_REQUEST_END": st.builds(mav.MAVLink_log_request_end_message, target_sys, target_comp),
    "LOG_ERASE": st.builds(mav.MAVLink_log_erase_message, target_sys, target_comp),
    "SETUP_SIGNING": st.builds(mav.MAVLink_setup_signing_message, target_sys, target_comp,
                               st.lists(u8, min_size=32, max_size=32), st.integers(0, 2**64 - 1)),
}


def test_every_accepted_message_has_a_hostile_strategy() -> None:
    assert set(MESSAGES) == {a.name for a in ACCEPTED}


def _check_outgoing(rig: Rig) -> None:
    s = rig.bridge.stats()
    assert (s.handler_errors, s.encode_errors) == (0, 0)
    for _dest, msg in rig.sent:
        # An INT32 PARAM_VALUE may look like a NaN (its encoding); a downloaded mission item
        # echoes the uploaded one, NaN ("not given") included.
        if msg.get_type() not in ("PARAM_VALUE", "MISSION_ITEM_INT", "MISSION_ITEM"):
            assert all(math.isfinite(f) for f in all_floats(msg)), msg
    rig.sent.clear()


def test_hostile_fields_in_any_accepted_message_never_raise() -> None:
    rig = Rig()
    gcs = rig.peer()

    @SETTINGS
    @given(st.lists(st.one_of(*MESSAGES.values()), min_size=1, max_size=4))
    def feed(msgs: list[Any]) -> None:
        gcs.send(*msgs)
        rig.step(2)
        gcs.take()
        _check_outgoing(rig)

    feed()


def _required_nan(cmd: int, p: tuple[float, ...]) -> bool:
    """Commands whose required parameter is not finite (MAV_RESULT_DENIED expected)."""
    required = {mav.MAV_CMD_COMPONENT_ARM_DISARM: (0,), mav.MAV_CMD_DO_SET_MODE: (0, 1),
                mav.MAV_CMD_REQUEST_MESSAGE: (0,), mav.MAV_CMD_SET_MESSAGE_INTERVAL: (0, 1),
                mav.MAV_CMD_GET_MESSAGE_INTERVAL: (0,)}
    if cmd == mav.MAV_CMD_NAV_TAKEOFF:
        return math.isinf(p[6])
    return any(not math.isfinite(p[i]) for i in required.get(cmd, ()))


def test_commands_get_exactly_one_right_ack_or_none() -> None:
    rig = Rig()
    gcs = rig.peer()
    rig.step()

    @SETTINGS
    @given(MESSAGES["COMMAND_LONG"])
    def one(msg: Any) -> None:
        gcs.send(msg)
        rig.poll()
        acks = gcs.acks()
        if msg.target_system not in (0, 1) or msg.target_component not in (0, 1):
            assert acks == []
            return
        assert len(acks) == 1
        ack = acks[0]
        assert (ack.command, ack.target_system, ack.target_component) == (msg.command, 255, 190)
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        if msg.command not in COMMANDS:
            assert ack.result == mav.MAV_RESULT_UNSUPPORTED
        elif _required_nan(msg.command, p):
            assert ack.result == mav.MAV_RESULT_DENIED
            assert gcs.texts(), "a DENIED for a non-finite parameter says why"
        else:
            assert ack.result in (0, 1, 2, 3, 4)
        rig.step()
        gcs.take()
        _check_outgoing(rig)

    one()


def _unit(q: list[float]) -> bool:
    if not all(math.isfinite(c) for c in q):
        return False
    return abs(math.sqrt(sum(c * c for c in q)) - 1) <= QUATERNION_NORM_TOLERANCE


def _attitude_valid(msg: Any) -> bool:
    """SET_ATTITUDE_TARGET flyable, written out from MAVLink's type_mask definition (an oracle)."""
    mask = msg.type_mask
    if mask & 32:  # THRUST_BODY_SET
        return False
    if not mask & 128:
        flies = _unit(list(msg.q))
    else:
        used = [v for bit, v in zip((1, 2, 4), (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate),
                                    strict=True) if not mask & bit]
        flies = bool(used) and all(math.isfinite(v) for v in used)
    return flies and (bool(mask & 64) or (math.isfinite(msg.thrust) and 0.0 <= msg.thrust <= 1.0))


def test_attitude_setpoints_are_refused_exactly_when_invalid() -> None:
    rig = FakeRig()
    gcs = rig.peer()
    rig.publish()
    unit_q = st.tuples(st.floats(-3, 3), st.floats(-1.5, 1.5), st.floats(-3, 3)).map(
        lambda e: [math.cos(e[0] / 2), math.sin(e[0] / 2), 0.0, 0.0])
    masks = st.one_of(st.sampled_from([7, 7 | 64, 128, 128 | 7, 0, 32]), u8)
    msgs = st.builds(mav.MAVLink_set_attitude_target_message, u32, st.sampled_from([0, 1]),
                     st.sampled_from([0, 1]), masks,
                     st.one_of(unit_q, st.lists(f32, min_size=4, max_size=4)), f32, f32, f32,
                     st.one_of(st.floats(0.0, 1.0), f32))

    @SETTINGS
    @given(msgs)
    def one(msg: Any) -> None:
        before = sum(rig.bridge.stats().refused.values())
        flown = len(rig.fw.calls)
        gcs.send(msg)
        rig.poll()
        refused = sum(rig.bridge.stats().refused.values()) - before
        valid = _attitude_valid(msg)
        assert refused == (0 if valid else 1)
        assert len(rig.fw.calls) - flown == (1 if valid else 0)

    one()


def test_param_set_always_echoes_a_known_parameter_in_its_own_type() -> None:
    rig = Rig()
    gcs = rig.peer()
    types = {n: rig.table.spec(n).kind for n in rig.table.names()}

    @SETTINGS
    @given(st.builds(mav.MAVLink_param_set_message, st.just(1), st.just(1), name.map(str.encode), f32,
                     st.one_of(st.sampled_from([6, 9]), u8)))
    def one(msg: Any) -> None:
        gcs.send(msg)
        rig.poll()
        echoes = gcs.take("PARAM_VALUE")
        if msg.param_id in types:
            (echo,) = echoes
            assert echo.param_id == msg.param_id
            assert echo.param_type == (6 if types[msg.param_id] == "INT32" else 9)
        else:
            assert echoes == []
        rig.step()
        gcs.take()
        _check_outgoing(rig)

    one()


def _any_float() -> st.SearchStrategy[float]:
    return st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                     st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300]))


def test_telemetry_never_carries_a_nan_whatever_the_snapshot() -> None:
    rig = Rig()
    rig.peer()
    rig.link.deliver(rig.peers[GCS_ADDR].frame(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)), GCS_ADDR)
    rig.poll()
    fields = ("time_s", "roll_rad", "pitch_rad", "yaw_rad", "roll_rate_radps", "pitch_rate_radps",
              "yaw_rate_radps", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "setpoint_time_s")
    t = [1.0]

    @SETTINGS
    @given(st.fixed_dictionaries({f: _any_float() for f in fields}),
           st.tuples(*[_any_float()] * 4), st.tuples(*[_any_float()] * 4),
           st.sampled_from(["paper", "nonlinear"]))
    def one(values: dict[str, float], rotors: tuple[float, ...], setpoint: tuple[float, ...],
            plant: str) -> None:
        t[0] += 2.0  # every stream due
        snap: Callable[[], object] = lambda: snapshot(**values, rotor_radps=rotors, setpoint=setpoint,  # noqa: E731
                                                      plant=plant)
        before = rig.bridge.stats().nonfinite_sanitized
        rig.bridge.publish(snap, t[0])  # type: ignore[arg-type]
        rig.deliver()
        bad = sum(1 for v in (*values.values(), *rotors, *setpoint) if not math.isfinite(v))
        assert rig.bridge.stats().nonfinite_sanitized - before >= bad
        sent = {m.get_type() for _, m in rig.sent}
        assert {"ATTITUDE", "GLOBAL_POSITION_INT", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW"} <= sent
        _check_outgoing(rig)

    one()
