"""The codec: its frame encoder sends exactly the bytes pymavlink would; datagrams are parsed whole."""

from __future__ import annotations

import ast
import dataclasses
import math
import os
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mav

from mavlink_bridge.codec import (
    ARDUPILOT_MESSAGES,
    FLOAT32_MAX,
    FrameEncoder,
    StreamParser,
    parse_datagram,
    x25_crc,
)
from mavlink_bridge.telemetry import PID_MASK_ALL, STREAMS, TelemetryInput

from .helpers import Rig, decode


class _Sink:
    def __init__(self) -> None:
        self.frame = b""

    def write(self, data: bytes) -> None:
        self.frame = bytes(data)


def _reference(msg: mav.MAVLink_message, seq: int, sysid: int = 1, compid: int = 1) -> bytes:
    sink = _Sink()
    sender = mav.MAVLink(sink, sysid, compid)
    sender.seq = seq
    sender.send(msg)
    return sink.frame


def test_crc_matches_pymavlink_on_random_data() -> None:
    for n in range(0, 300, 7):
        data = os.urandom(n)
        assert x25_crc(data) == mav.x25crc(data).crc
    assert x25_crc(b"123456789") == 0x6F91  # the CRC-16/MCRF4XX check value


def _every_stream_input(rig: Rig) -> TelemetryInput:
    """The rig's telemetry input with every PID_TUNING axis selected and instruments' readings and
    an estimate (as with SIM_ESTIMATOR 1), so every stream sends."""
    snap = dataclasses.replace(
        rig.emu.snapshot, imu_valid=True, imu_gyro=(0.01, -0.02, 0.03), imu_accel=(0.2, -0.1, 9.7),
        imu_baro_m=1.5, estimate_position=(1.0, 2.0, 1.4), estimate_velocity=(0.1, 0.2, -0.3),
        estimate_attitude=(0.05, -0.04, 0.3), estimate_rates=(0.01, 0.02, 0.0),
        estimate_ratios=(0.1, 0.2, 0.3, 0.4), estimate_accuracy=(0.2, 0.14))
    return dataclasses.replace(rig.bridge._telemetry_input(snap), pid_mask=PID_MASK_ALL)


def test_every_stream_message_is_framed_byte_for_byte_like_pymavlink() -> None:
    rig = Rig()
    rig.run(0.05)
    inp = _every_stream_input(rig)
    enc = FrameEncoder(7, 1)
    ardupilot = apm.MAVLink(None)  # PID_TUNING is ArduPilot's: common's parser reads it as UNKNOWN_194
    for stream in STREAMS:
        msgs = stream.messages(inp)
        assert msgs, stream.name
        for msg in msgs:
            seq = enc.seq
            frame, bad = enc.encode(msg)
            assert bad == 0
            assert frame == _reference(msg, seq, 7, 1), stream.name
            apm_only = stream.msg_id in ARDUPILOT_MESSAGES
            parsed = ardupilot.parse_buffer(frame) if apm_only else decode(frame)
            assert [m.get_type() for m in parsed or []] == [stream.name]


def test_char_messages_go_through_pymavlink_and_share_the_sequence() -> None:
    enc = FrameEncoder(1, 1)
    enc.seq = 254
    text = mav.MAVLink_statustext_message(6, b"hello", 0, 0)
    frame, _ = enc.encode(text)
    assert frame == _reference(text, 254)
    att = mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    frame, _ = enc.encode(att)
    assert frame == _reference(att, 255) and enc.seq == 0  # wraps


def test_trailing_zeros_are_stripped_but_one_byte_kept() -> None:
    msg = mav.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    frame, _ = FrameEncoder(1, 1).encode(msg)
    assert frame == _reference(msg, 0) and frame[1] == 1


_floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([1e39, -1e39, FLOAT32_MAX])


@settings(max_examples=200, deadline=None)
@given(vals=st.lists(_floats, min_size=7, max_size=7), t=st.integers(0, 2**32 - 1))
def test_hostile_floats_are_sanitised_and_counted(vals: list[float], t: int) -> None:
    q = vals[:4]
    msg = mav.MAVLink_attitude_quaternion_message(t, *q, vals[4], vals[5], vals[6], [vals[0]] * 4)
    expected_bad = sum(1 for v in [*vals, vals[0], vals[0], vals[0], vals[0]]
                       if not -FLOAT32_MAX <= v <= FLOAT32_MAX)
    frame, bad = FrameEncoder(1, 1).encode(msg)
    assert bad == expected_bad
    (out,) = decode(frame)
    for name in ("q1", "q2", "q3", "q4", "rollspeed", "pitchspeed", "yawspeed"):
        assert math.isfinite(getattr(out, name))
    assert all(math.isfinite(v) for v in out.repr_offset_q)
    assert out.time_boot_ms == t


def test_unsanitised_floats_go_out_bit_for_bit() -> None:
    msg = mav.MAVLink_attitude_message(0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)
    frame, bad = FrameEncoder(1, 1).encode(msg, sanitize=False)
    assert bad == 0 and frame == _reference(msg, 0)


def test_integer_out_of_range_raises_for_the_caller_to_count() -> None:
    msg = mav.MAVLink_attitude_message(-1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(struct.error):
        FrameEncoder(1, 1).encode(msg)


def test_a_prepared_message_framed_on_several_links_matches_pymavlink_each_time() -> None:
    a, b = FrameEncoder(1, 1), FrameEncoder(1, 1)
    b.seq = 9
    msg = mav.MAVLink_attitude_message(5, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    prepared = a.prepare(msg)
    assert a.frame(prepared) == _reference(msg, 0)   # built
    assert b.frame(prepared) == _reference(msg, 9)   # other sequence: built again
    b.seq = 0
    assert b.frame(prepared) == _reference(msg, 0)   # same sequence and ids: reused
    assert (a.seq, b.seq) == (1, 1)


def test_streams_packed_from_field_values_equal_packing_the_message() -> None:
    rig = Rig()
    rig.run(0.05)
    inp = _every_stream_input(rig)
    enc = FrameEncoder(1, 1)
    for stream in STREAMS:
        for row in stream.rows(inp):
            fast = enc.prepare_fields(stream.cls, row)
            slow = enc.prepare(stream.cls(*row))
            assert (fast.payload, fast.sanitized) == (slow.payload, slow.sanitized), stream.name
            seq = enc.seq
            assert enc.frame(fast) == _reference(stream.cls(*row), seq), stream.name


def test_a_datagram_is_parsed_whole_and_a_partial_frame_is_dropped() -> None:
    enc = FrameEncoder(1, 1)
    att = enc.encode(mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))[0]
    hb = enc.encode(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3))[0]
    msgs, truncated = parse_datagram(att + hb)
    assert [m.get_type() for m in msgs] == ["ATTITUDE", "HEARTBEAT"] and not truncated
    msgs, truncated = parse_datagram(att + hb[:5])
    assert [m.get_type() for m in msgs] == ["ATTITUDE"] and truncated
    msgs, truncated = parse_datagram(hb)  # the partial frame did not swallow the next datagram
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] and not truncated


def test_bad_input_comes_back_as_bad_data() -> None:
    frame = bytearray(FrameEncoder(1, 1).encode(mav.MAVLink_attitude_message(1, 0.1, 0, 0, 0, 0, 0))[0])
    frame[-1] ^= 0xFF
    msgs, _ = parse_datagram(b"\x00garbage" + bytes(frame))
    assert [m.get_type() for m in msgs] == ["BAD_DATA", "BAD_DATA"]
    assert "CRC" in str(msgs[1].reason)


def test_a_stream_parser_joins_frames_across_reads() -> None:
    enc = FrameEncoder(1, 1)
    data = b"".join(enc.encode(mav.MAVLink_attitude_message(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))[0]
                    for t in range(3))
    parser = StreamParser()
    got = parser.feed(data[:20]) + parser.feed(data[20:50]) + parser.feed(data[50:])
    assert [m.time_boot_ms for m in got] == [0, 1, 2]


def test_only_the_codec_imports_pymavlink_on_the_vehicle_side() -> None:
    root = Path(__file__).resolve().parents[2]
    importers = []
    for path in sorted(p for pkg in ("plant", "fcu", "mavlink_bridge") for p in (root / pkg).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n == "pymavlink" or n.startswith("pymavlink.") for n in names):
                importers.append(path.relative_to(root).as_posix())
    assert sorted(set(importers)) == ["mavlink_bridge/codec.py"]
