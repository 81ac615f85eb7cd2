"""One link's sequence numbers leave in order: replies and packetised telemetry alike.

A parameter download with telemetry on, over a real UDP link on 127.0.0.1, received by
pymavlink's own connection (``mavutil``, which MAVProxy uses): it counts every skipped or
repeated sequence number as lost, so a reply that overtakes broadcasts framed before it
shows as loss on a link that lost nothing. Signed, it is worse: the overtaken frames carry
older signing timestamps, and pymavlink refuses them as replays.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Iterator, Sequence

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.loop import LoopConfig
from mavlink_bridge import MavlinkBridge, MemoryLink, UdpLink
from mavlink_bridge.codec import FrameEncoder
from mavlink_bridge.offload import OffloadedOutbound
from mavlink_bridge.outbound import InlineOutbound, Outbound
from mavlink_bridge.signing import SigningSession
from mavlink_bridge.transport import Link
from tests.mavlink_bridge.helpers import RATE_HZ, Rig, decode

WALL_LIMIT_S = 15.0
KEY = hashlib.sha256(b"the sequence test's key").digest()
OutboundFactory = Callable[[Sequence[Link], int, int], Outbound]


@pytest.fixture
def gcs(monkeypatch: pytest.MonkeyPatch) -> Iterator[mavutil.mavudp]:
    monkeypatch.setenv("MAVLINK20", "1")  # mavutil speaks MAVLink 2 (and can sign) only then
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255, source_component=190,
                                      dialect="common")
    yield conn
    conn.close()


def _gaps(msgs: Sequence[mav.MAVLink_message]) -> list[tuple[int, int]]:
    """Every (previous, next) sequence pair of one source that is not a step of +1 (mod 256)."""
    last: dict[tuple[int, int], int] = {}
    bad = []
    for m in msgs:
        src = (m.get_srcSystem(), m.get_srcComponent())
        if src in last and m.get_seq() != (last[src] + 1) % 256:
            bad.append((last[src], m.get_seq()))
        last[src] = m.get_seq()
    return bad


@pytest.mark.parametrize("factory", [InlineOutbound, OffloadedOutbound], ids=["inline", "send-process"])
@pytest.mark.parametrize(("io_every", "signed"), [(1, False), (10, False), (10, True)],
                         ids=["every-tick", "io-every-10", "io-every-10-signed"])
def test_a_parameter_download_with_telemetry_on_leaves_in_sequence(gcs: mavutil.mavudp,
                                                                   factory: OutboundFactory,
                                                                   io_every: int, signed: bool) -> None:
    port = gcs.port.getsockname()[1]
    rig = Rig()
    if signed:
        gcs.setup_signing(KEY, sign_outgoing=True)
    bridge = MavlinkBridge(rig.fw, [UdpLink(f"udpout:127.0.0.1:{port}")], loop_rate_hz=RATE_HZ,
                           outbound=factory, signing=SigningSession(KEY, (True,)) if signed else None)
    bad = 0
    emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, io_every=io_every), io=bridge)
    got: list[mav.MAVLink_message] = []

    def run(ticks: int) -> None:
        nonlocal bad
        for _ in range(ticks):
            emu.tick()
            while (m := gcs.recv_match(blocking=False)) is not None:
                if m.get_type() == "BAD_DATA":
                    bad += 1  # a refused signature among them
                else:
                    got.append(m)

    try:
        deadline = time.monotonic() + WALL_LIMIT_S
        while not got and time.monotonic() < deadline:  # telemetry flows: the GCS knows our address
            run(10)
            time.sleep(0.001)
        n_params = 0  # param_count, from the first PARAM_VALUE
        for _ in range(2):  # two downloads, back to back
            gcs.mav.param_request_list_send(1, 1)
            start = len(got)
            while time.monotonic() < deadline:
                values = [m for m in got[start:] if m.get_type() == "PARAM_VALUE"]
                n_params = values[0].param_count if values else 0
                if values and len(values) >= n_params:
                    break
                run(10)
                time.sleep(0.0005)
        run(50)
        time.sleep(0.05)  # what the send process has not sent yet
        run(1)
    finally:
        bridge.close()
    values = [m for m in got if m.get_type() == "PARAM_VALUE"]
    assert len(values) == 2 * n_params > 20 and {v.param_count for v in values} == {n_params}
    # Signed, pymavlink refuses a frame older than the last it accepted (BAD_DATA), a replay.
    assert bad == 0
    assert _gaps(got) == []  # no gap, no backward jump
    assert gcs.mav_loss == 0 and gcs.mav_count == len(got)  # pymavlink's own loss count
    assert all(m.get_signed() for m in got) if signed else not any(m.get_signed() for m in got)
    kinds = [m.get_type() for m in got]
    first, last = kinds.index("PARAM_VALUE"), len(kinds) - kinds[::-1].index("PARAM_VALUE")
    assert len(set(kinds[first:last])) > 5  # telemetry on during the downloads


def test_a_reply_leaves_after_the_broadcasts_framed_before_it() -> None:
    link = MemoryLink(default_peer=("127.0.0.1", 14555))
    out = InlineOutbound([link], 1, 1)
    enc = FrameEncoder(1, 1)
    att = enc.prepare(mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    out.broadcast(att)
    out.broadcast(att)
    out.send_to(0, ("127.0.0.1", 14555), enc.prepare(mav.MAVLink_param_value_message(b"X", 1.0, 9, 1, 0)))
    out.broadcast(att)
    out.flush()
    seqs = [m.get_seq() for data, _ in link.take() for m in decode(data)]
    assert seqs == [0, 1, 2, 3]
    assert not out.queued
