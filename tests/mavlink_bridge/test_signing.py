"""MAVLink 2 signing: our frames as pymavlink signs them, incoming frames judged per link,
SETUP_SIGNING only where it is allowed, and the signing state kept across restarts."""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from fcu.modes import VehicleState
from mavlink_bridge import MavlinkBridge, MemoryLink
from mavlink_bridge.codec import FrameEncoder
from mavlink_bridge.offload import SIGNING, apply_records, decode_records, encode_signing
from mavlink_bridge.outbound import InlineOutbound
from mavlink_bridge.signing import (
    KEY_LEN,
    NEW_STREAM_TOLERANCE,
    RESTART_MARGIN,
    TICKS_PER_S,
    KeyStore,
    LinkArg,
    Signer,
    SigningClock,
    SigningSession,
    SigningState,
    StateSaver,
    Verdict,
    open_session,
    parse_link_arg,
    passphrase_key,
    read_key_file,
    restart_floor,
    timestamp_from_wall,
)
from plant.errors import ConfigError
from tests.mavlink_bridge.helpers import RATE_HZ, Peer, Rig, decode

KEY = hashlib.sha256(b"the vehicle's key").digest()
OTHER_KEY = hashlib.sha256(b"somebody else's key").digest()
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
TRIES = 1000


def fixed_clock(ts: int) -> SigningClock:
    """A clock that reads ``ts`` (10 µs units) and never moves."""
    return SigningClock(ts, wall=lambda: 0.0, monotonic_ns=lambda: 0)


def signing_peer(peer: Peer, key: bytes, link_id: int = 0, timestamp: int | None = None) -> Peer:
    """Make ``peer`` sign as pymavlink does (its ``MAVLink.signing`` fields)."""
    peer.mav.signing.secret_key = key
    peer.mav.signing.sign_outgoing = True
    peer.mav.signing.link_id = link_id
    peer.mav.signing.timestamp = timestamp_from_wall(time.time()) if timestamp is None else timestamp
    return peer


class SignedRig(Rig):
    """:class:`Rig` whose bridge has a signing session on its one link."""

    def __init__(self, *, required: bool = True, trusted: bool = False, key: bytes | None = KEY,
                 store: KeyStore | None = None, clock: SigningClock | None = None) -> None:
        super().__init__()
        self.bridge.close()
        self.session = SigningSession(key, (required,), trusted=(trusted,), clock=clock, store=store)
        self.link = MemoryLink("test")
        self.bridge = MavlinkBridge(self.fw, [self.link], loop_rate_hz=RATE_HZ, signing=self.session)
        self.emu.io = self.bridge

    def feed(self, frames: list[bytes], addr: tuple[str, int]) -> None:
        """Deliver ``frames`` a few per poll: well within any input budget, so none is shed."""
        for i in range(0, len(frames), 4):
            for data in frames[i:i + 4]:
                self.link.deliver(data, addr)
            self.poll()


def arm_frame(peer: Peer) -> bytes:
    return peer.frame(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))


# ----------------------------------------------------------------------------- outgoing
def test_our_signed_frames_are_byte_for_byte_pymavlinks() -> None:
    ts = 300_000_000_000
    enc = FrameEncoder(1, 1, Signer(KEY, 3, fixed_clock(ts)))
    ref = mav.MAVLink(None, 1, 1)
    ref.signing.secret_key, ref.signing.sign_outgoing, ref.signing.link_id = KEY, True, 3
    ref.signing.timestamp = ts
    for msg in (mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3),
                mav.MAVLink_statustext_message(4, b"hello"),
                mav.MAVLink_attitude_message(1, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0)):
        ours, _ = enc.encode(msg)
        assert ours == bytes(msg.pack(ref))
        ref.seq = (ref.seq + 1) % 256


def test_pymavlink_with_the_key_accepts_our_frames_and_with_another_refuses_them() -> None:
    enc = FrameEncoder(1, 1, Signer(KEY, 0, SigningClock()))
    frame, _ = enc.encode(mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3))
    good = mav.MAVLink(None)
    good.signing.secret_key = KEY
    msg = good.parse_char(frame)
    assert msg is not None and msg.get_signed()
    bad = mav.MAVLink(None)
    bad.signing.secret_key = OTHER_KEY
    with pytest.raises(mav.MAVError, match="signature"):
        bad.parse_char(frame)


def test_timestamps_strictly_increase_per_link_even_on_a_stopped_clock() -> None:
    signer = Signer(KEY, 0, fixed_clock(1000))
    stamps = [int.from_bytes(signer.sign(b"\xfd" + bytes(11))[-12:-6], "little") for _ in range(5)]
    assert stamps == [1000, 1001, 1002, 1003, 1004]


def test_outbound_signs_every_link_with_its_own_link_id_once_a_key_is_set() -> None:
    links = [MemoryLink("a", ("127.0.0.1", 1)), MemoryLink("b", ("127.0.0.1", 2))]
    out = InlineOutbound(links, 1, 1)
    msg = mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)
    prepared = FrameEncoder(1, 1).prepare(msg)
    out.broadcast(prepared)
    out.flush()
    assert all(not data[2] & 1 for link in links for data, _ in link.take())
    out.set_signing(KEY, 0)
    out.broadcast(prepared)
    out.flush()
    for link_id, link in enumerate(links):
        (data, _), = link.take()
        assert data[2] & 1 and data[-13] == link_id


def test_the_send_process_record_carries_the_key() -> None:
    records, used = decode_records(encode_signing(KEY, 1234) + encode_signing(None, 0))
    assert used == len(encode_signing(KEY, 1234)) + len(encode_signing(None, 0))
    assert [(r.kind, r.key, r.timestamp) for r in records] == [(SIGNING, KEY, 1234), (SIGNING, None, 0)]
    link = MemoryLink("a", ("127.0.0.1", 1))
    out = InlineOutbound([link], 1, 1)
    apply_records(out, records[:1])
    out.broadcast(FrameEncoder(1, 1).prepare(mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)))
    out.flush()
    (data, _), = link.take()
    assert data[2] & 1


# ----------------------------------------------------------------------------- incoming
def test_unsigned_commands_on_a_link_that_requires_signing_are_refused() -> None:
    rig = SignedRig()
    gcs = rig.peer()
    rig.feed([arm_frame(gcs) for _ in range(TRIES)], gcs.addr)
    assert rig.fw.state is VehicleState.DISARMED
    assert gcs.acks() == []
    assert rig.bridge.stats().refused["unsigned"] == TRIES
    assert rig.bridge.stats().signing_refused == TRIES


def test_wrongly_signed_commands_are_refused_on_every_link() -> None:
    for required in (True, False):
        rig = SignedRig(required=required)
        gcs = signing_peer(rig.peer(), OTHER_KEY)
        rig.feed([arm_frame(gcs) for _ in range(TRIES)], gcs.addr)
        assert rig.fw.state is VehicleState.DISARMED
        assert gcs.acks() == []
        assert rig.bridge.stats().refused["bad_signature"] == TRIES


def test_signed_frames_are_refused_when_there_is_no_key_to_check_them() -> None:
    rig = SignedRig(required=False, key=None)
    gcs = signing_peer(rig.peer(), OTHER_KEY)
    gcs.send(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    rig.poll()
    assert rig.fw.state is VehicleState.DISARMED
    assert rig.bridge.stats().refused["signed_no_key"] == 1


def test_the_default_bridge_refuses_a_frame_signed_with_an_unknown_key() -> None:
    rig = Rig()
    gcs = signing_peer(rig.peer(), OTHER_KEY)
    gcs.command_long(ARM, 1)
    rig.poll()
    assert rig.fw.state is VehicleState.DISARMED
    assert rig.bridge.stats().refused["signed_no_key"] == 1


def test_signed_commands_are_obeyed_arm_and_param_set() -> None:
    rig = SignedRig()
    gcs = signing_peer(rig.peer(), KEY)
    gcs.send(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    rig.poll()
    assert rig.fw.state.armed
    (ack,) = gcs.acks()
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    gcs.send(mav.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 3.5, mav.MAV_PARAM_TYPE_REAL32))
    rig.poll()
    assert rig.fw.params.get("MIS_TAKEOFF_ALT") == pytest.approx(3.5)
    assert [m.param_id for m in gcs.take("PARAM_VALUE")] == ["MIS_TAKEOFF_ALT"]


def test_replayed_commands_are_refused() -> None:
    rig = SignedRig()
    gcs = signing_peer(rig.peer(), KEY)
    first = gcs.frame(mav.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 3.5, mav.MAV_PARAM_TYPE_REAL32))
    second = gcs.frame(mav.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 4.5,
                                                     mav.MAV_PARAM_TYPE_REAL32))
    rig.feed([first, second] + [first] * TRIES, gcs.addr)
    assert rig.fw.params.get("MIS_TAKEOFF_ALT") == pytest.approx(4.5)
    assert rig.bridge.stats().refused["replayed"] == TRIES


def test_a_new_stream_older_than_the_tolerance_is_refused_and_a_recent_one_accepted() -> None:
    now = timestamp_from_wall(time.time())
    rig = SignedRig()
    old = signing_peer(rig.peer(("127.0.0.1", 1)), KEY, link_id=1, timestamp=now - NEW_STREAM_TOLERANCE - 500)
    old.send(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    rig.poll()
    assert rig.fw.state is VehicleState.DISARMED
    assert rig.bridge.stats().refused["stale_timestamp"] == 1
    recent = signing_peer(rig.peer(("127.0.0.1", 2)), KEY, link_id=2,
                          timestamp=now - NEW_STREAM_TOLERANCE // 2)
    recent.send(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    rig.poll()
    assert rig.fw.state.armed


def test_a_forged_frame_cannot_move_a_streams_timestamp() -> None:
    session = SigningSession(KEY, (True,))
    good = mav.MAVLink(None, 255, 190)
    forger = mav.MAVLink(None, 255, 190)
    now = timestamp_from_wall(time.time())
    for m, key, ts in ((good, KEY, now), (forger, OTHER_KEY, now + 10**9)):
        m.signing.secret_key, m.signing.sign_outgoing, m.signing.timestamp = key, True, ts
    hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert session.check(0, bytes(hb.pack(forger))) is Verdict.BAD_SIGNATURE
    assert session.check(0, bytes(hb.pack(good))) is Verdict.SIGNED


def test_radio_status_may_arrive_unsigned_but_not_heartbeat() -> None:
    session = SigningSession(KEY, (True,))
    radio = mav.MAVLink(None, 51, 68)
    assert session.check(0, bytes(mav.MAVLink_radio_status_message(1, 2, 3, 4, 5, 6, 7).pack(radio))) \
        is Verdict.UNSIGNED_OK
    assert session.check(0, bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(radio))) \
        is Verdict.UNSIGNED


def test_an_unsigned_gcs_heartbeat_does_not_keep_a_signed_link_alive() -> None:
    rig = SignedRig()
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 8, 0, 0, 0, 3))
    rig.poll()
    assert rig.bridge.stats().refused["unsigned"] == 1


def test_unsigned_frames_pass_on_a_link_that_does_not_require_signing() -> None:
    rig = SignedRig(required=False)
    gcs = rig.peer()
    gcs.command_long(ARM, 1)
    rig.poll()
    assert rig.fw.state.armed
    # What we send there is signed all the same (a key exists), and the client reads it.
    assert any(data[2] & 1 for data, _ in rig.link.take())


# ----------------------------------------------------------------------------- SETUP_SIGNING
def setup_msg(key: bytes, ts: int = 1) -> mav.MAVLink_setup_signing_message:
    return mav.MAVLink_setup_signing_message(1, 1, list(key), ts)


def test_setup_signing_on_a_trusted_link_sets_and_stores_the_key(tmp_path: Path) -> None:
    store = KeyStore(tmp_path / "key")
    rig = SignedRig(required=False, trusted=True, key=None, store=store)
    gcs = rig.peer()
    gcs.send(setup_msg(KEY))
    rig.poll()
    assert rig.session.key == KEY
    assert (tmp_path / "key").read_bytes() == KEY
    assert (tmp_path / "key").stat().st_mode & 0o077 == 0
    assert any("signing key set" in t for t in gcs.texts())
    # From now on a frame signed with another key is refused there, the right one obeyed.
    signing_peer(gcs, OTHER_KEY).command_long(ARM, 1)
    rig.poll()
    assert rig.fw.state is VehicleState.DISARMED
    signing_peer(gcs, KEY).command_long(ARM, 1)
    rig.poll()
    assert rig.fw.state.armed


def test_setup_signing_unsigned_on_an_untrusted_link_is_refused(tmp_path: Path) -> None:
    rig = SignedRig(required=False, trusted=False, store=KeyStore(tmp_path / "key"))
    gcs = rig.peer()
    gcs.send(setup_msg(OTHER_KEY))
    rig.poll()
    assert rig.session.key == KEY
    assert not (tmp_path / "key").exists()
    assert rig.bridge.stats().refused["setup_signing"] == 1
    assert any("SETUP_SIGNING refused" in t for t in gcs.texts())


def test_setup_signing_signed_with_the_current_key_rotates_it_and_zero_turns_it_off(tmp_path: Path) -> None:
    rig = SignedRig(required=True, store=KeyStore(tmp_path / "key"))
    gcs = signing_peer(rig.peer(), KEY)
    gcs.send(setup_msg(OTHER_KEY))
    rig.poll()
    assert rig.session.key == OTHER_KEY
    signing_peer(gcs, OTHER_KEY, link_id=1)
    gcs.send(setup_msg(bytes(KEY_LEN), 0))
    rig.poll()
    assert rig.session.key is None
    assert read_key_file(tmp_path / "key") == (None, 0)


def test_setup_signing_is_refused_while_armed(tmp_path: Path) -> None:
    rig = SignedRig(required=False, trusted=True, store=KeyStore(tmp_path / "key"))
    gcs = rig.peer()
    gcs.command_long(ARM, 1)
    rig.poll()
    assert rig.fw.state.armed
    gcs.send(setup_msg(OTHER_KEY))
    rig.poll()
    assert rig.session.key == KEY
    assert any("disarm first" in t for t in gcs.texts())


# ----------------------------------------------------------------------------- storage
def test_key_file_formats(tmp_path: Path) -> None:
    path = tmp_path / "k"
    path.write_bytes(KEY)
    assert read_key_file(path) == (KEY, 0)
    path.write_bytes(KEY + (123456).to_bytes(8, "little"))  # PX4's mavlink-signing-key.bin
    assert read_key_file(path) == (KEY, 123456)
    path.write_text(KEY.hex() + "\n")
    assert read_key_file(path) == (KEY, 0)
    assert read_key_file(tmp_path / "missing") == (None, 0)
    path.write_bytes(b"short")
    with pytest.raises(ConfigError, match="expected 32 bytes"):
        read_key_file(path)


def test_passphrase_key_is_mavproxys() -> None:
    assert passphrase_key("secret") == hashlib.sha256(b"secret").digest()


def test_link_arguments() -> None:
    assert parse_link_arg("udpout:127.0.0.1:14550") == LinkArg("udpout:127.0.0.1:14550", None)
    assert parse_link_arg("udpin:0.0.0.0:14550,signed") == LinkArg("udpin:0.0.0.0:14550", True)
    assert parse_link_arg("udpin:0.0.0.0:14550,unsigned") == LinkArg("udpin:0.0.0.0:14550", False)
    with pytest.raises(ConfigError, match="DEVICE,signed"):
        parse_link_arg("udpin:0.0.0.0:14550,maybe")


def test_a_restart_starts_the_clock_past_the_saved_timestamp_and_keeps_the_streams(tmp_path: Path) -> None:
    path = tmp_path / "key"
    path.write_bytes(KEY)
    session, store = open_session(path, (True,), (False,))
    gcs = mav.MAVLink(None, 255, 190)
    gcs.signing.secret_key, gcs.signing.sign_outgoing = KEY, True
    gcs.signing.timestamp = timestamp_from_wall(time.time())
    frame = bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(gcs))
    assert session.check(0, frame) is Verdict.SIGNED
    future = timestamp_from_wall(time.time()) + 10**9  # a saved clock far ahead of the wall clock
    session.clock.raise_to(future)
    saver = StateSaver(session, store, period_s=0.05)
    saver.close()
    saved = json.loads(store.state_path.read_text())
    assert saved["timestamp"] >= future and saved["streams"]
    again, _ = open_session(path, (True,), (False,))
    assert again.clock.now() >= future + RESTART_MARGIN  # it ran ahead of the wall clock: ArduPilot's margin
    assert again.check(0, frame) is Verdict.REPLAYED  # heard before the restart
    # A ground station that starts now is not judged against the clock's margin.
    fresh = mav.MAVLink(None, 254, 190)
    fresh.signing.secret_key, fresh.signing.sign_outgoing = KEY, True
    fresh.signing.timestamp = timestamp_from_wall(time.time())
    hb = bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(fresh))
    assert again.check(0, hb) is Verdict.SIGNED


def test_restart_floor() -> None:
    wall = timestamp_from_wall(time.time())
    # The wall clock went on: start from it (no minute's lead for ground stations to adopt).
    assert restart_floor(SigningState(wall - 500, wall - 500), wall) == wall - 499
    # It is behind what we saw (a clock reset), or our clock ran ahead of it: the margin.
    assert restart_floor(SigningState(wall + 500, wall + 500), wall) == wall + 500 + RESTART_MARGIN
    ahead = wall - 500 + 2 * TICKS_PER_S  # our clock 2 s ahead of the reference when saved
    assert restart_floor(SigningState(ahead, wall - 500), wall + 3 * TICKS_PER_S) == ahead + RESTART_MARGIN
    assert restart_floor(SigningState(), wall) == 0


def test_a_ground_station_restarted_at_once_is_not_refused_as_a_replay_of_itself(tmp_path: Path) -> None:
    path = tmp_path / "key"
    path.write_bytes(KEY)
    for _ in range(3):  # vehicle restarts in a row must not push its clock ahead of the wall clock
        session, store = open_session(path, (True,), (False,))
        StateSaver(session, store, period_s=10.0).close()
    vehicle = Signer(KEY, 0, session.clock)
    frame = vehicle.sign(b"\xfd\x01\x01\x00\x00\x01\x01\x00\x00\x00\x00" + bytes(2))
    gcs = mav.MAVLink(None, 255, 190)
    gcs.signing.secret_key, gcs.signing.sign_outgoing = KEY, True
    gcs.signing.timestamp = timestamp_from_wall(time.time())
    gcs.signing.timestamp = max(gcs.signing.timestamp, int.from_bytes(frame[-12:-6], "little"))  # adopts ours
    hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert session.check(0, bytes(hb.pack(gcs))) is Verdict.SIGNED
    restarted = mav.MAVLink(None, 255, 190)  # the same ground station, started again
    restarted.signing.secret_key, restarted.signing.sign_outgoing = KEY, True
    restarted.signing.timestamp = timestamp_from_wall(time.time()) + 100  # 1 ms later
    assert session.check(0, bytes(hb.pack(restarted))) is Verdict.SIGNED


def test_the_saver_writes_from_its_thread_when_the_state_changes(tmp_path: Path) -> None:
    path = tmp_path / "key"
    path.write_bytes(KEY)
    session, store = open_session(path, (True,), (False,))
    saver = StateSaver(session, store, period_s=0.02)
    try:
        deadline = time.monotonic() + 5.0
        while not store.state_path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert store.state_path.exists()
    finally:
        saver.close()


def test_a_damaged_state_file_costs_only_the_saved_state(tmp_path: Path) -> None:
    path = tmp_path / "key"
    path.write_bytes(KEY)
    (tmp_path / "key.state").write_text("{not json")
    session, _ = open_session(path, (True,), (False,))
    assert session.key == KEY


def test_received_signed_frames_decode_for_a_client_without_a_key() -> None:
    rig = SignedRig()
    gcs = signing_peer(rig.peer(), KEY)
    gcs.command_long(ARM, 1)
    rig.poll()
    sent = [data for data, _ in rig.link.take()]
    assert sent and all(data[2] & 1 for data in sent)
    assert any(m.get_type() == "COMMAND_ACK" for data in sent for m in decode(data))


def test_any_bytes_get_a_verdict_never_an_exception() -> None:
    import random

    rng = random.Random(7)
    sessions = [SigningSession(KEY, (True,)), SigningSession(None, (False,)), SigningSession(KEY, (False,))]
    for _ in range(20_000):
        frame = bytearray(rng.randbytes(rng.randrange(0, 300)))
        if frame and rng.random() < 0.8:
            frame[0] = 0xFD
        if len(frame) > 2 and rng.random() < 0.5:
            frame[2] |= 1
        for session in sessions:
            assert isinstance(session.check(0, frame), Verdict)
