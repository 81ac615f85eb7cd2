"""Hostile input is dropped and counted, never raised."""

from __future__ import annotations

import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from tests.mavlink_bridge.helpers import GCS_ADDR, Rig


def _arm_frame(rig: Rig) -> bytes:
    gcs = rig.peers.get(GCS_ADDR) or rig.peer()
    return gcs.frame(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))


def _unknown_id_frame(msg_id: int = 50_000) -> bytes:
    payload = b"\x01\x02\x03"
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 255, 190, msg_id & 0xFFFF, msg_id >> 16)
    return header + payload + b"\x00\x00"


def test_garbage_bad_crc_truncated_and_unknown_ids_are_counted() -> None:
    rig = Rig()
    rig.step()
    link = rig.link
    good = _arm_frame(rig)
    link.deliver(b"hello, not mavlink", GCS_ADDR)
    link.deliver(good[:-1] + bytes([good[-1] ^ 0xFF]), GCS_ADDR)  # bad CRC
    link.deliver(good[:-3], GCS_ADDR)  # truncated
    link.deliver(_unknown_id_frame(), GCS_ADDR)
    link.deliver(b"", GCS_ADDR)
    rig.poll()
    s = rig.bridge.stats()
    assert (s.garbage, s.bad_crc, s.truncated, s.unknown_ids) == (1, 1, 1, 1)
    assert (s.parsed, s.handler_errors) == (0, 0)
    assert s.dropped == 4 and not rig.fw.state.armed
    link.deliver(b"\x00\x01junk" + good, GCS_ADDR)  # garbage before a good frame, and after a truncated one
    rig.poll()
    s = rig.bridge.stats()
    assert (s.garbage, s.parsed) == (2, 1) and rig.fw.state.armed
    assert len(rig.peers[GCS_ADDR].acks()) == 1


def test_mavlink1_frames_are_understood() -> None:
    rig = Rig()
    gcs = rig.peer()
    rig.link.deliver(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(
        gcs.mav, force_mavlink1=True), GCS_ADDR)
    rig.poll()
    assert rig.fw.state.armed and len(gcs.acks()) == 1


def test_messages_we_do_not_handle_are_counted_as_ignored() -> None:
    rig = Rig()
    gcs = rig.peer()
    gcs.send(mav.MAVLink_system_time_message(1, 2), mav.MAVLink_command_ack_message(400, 0))
    rig.poll()
    assert rig.bridge.stats().ignored == 1  # COMMAND_ACK from a peer is expected noise


def test_many_datagrams_are_read_in_bounded_batches() -> None:
    rig = Rig()
    gcs = rig.peer()
    for i in range(200):
        gcs.send(mav.MAVLink_ping_message(i, i % 256, 0, 0))
    rig.poll()
    assert len(gcs.take("PING")) == 64
    rig.poll()
    rig.poll()
    rig.poll()
    assert len(gcs.take("PING")) == 136


def test_random_bytes_never_raise() -> None:
    rig = Rig()
    rig.step()
    good = _arm_frame(rig)

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(st.lists(st.one_of(st.binary(max_size=300),
                              st.binary(max_size=40).map(lambda b: b"\xfd" + b),
                              st.binary(max_size=40).map(lambda b: b"\xfe" + b),
                              st.integers(0, len(good)).map(lambda n: good[:n]),
                              st.tuples(st.integers(0, len(good) - 1), st.integers(1, 255)).map(
                                  lambda t: good[:t[0]] + bytes([good[t[0]] ^ t[1]]) + good[t[0] + 1:])),
                    min_size=1, max_size=5))
    def feed(datagrams: list[bytes]) -> None:
        for d in datagrams:
            rig.link.deliver(d, GCS_ADDR)
        rig.step()
        assert rig.bridge.stats().handler_errors == 0
        assert rig.bridge.stats().encode_errors == 0

    feed()
