"""A datagram flood costs the loop a bounded share of each tick: real time and telemetry
hold, a ground station's commands still get through, and the shed input is reported."""

from __future__ import annotations

import socket
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mav

from bench.bench_flood import run
from fcu.emulator import Emulator
from fcu.loop import LoopConfig
from mavlink_bridge import MavlinkBridge, MemoryLink, UdpLink
from mavlink_bridge.bridge import INPUT_BUDGET_S, PEER_QUOTA, SHED_READ, SHED_REPORT_S
from tests.mavlink_bridge.helpers import RATE_HZ, Rig, assert_every_datagram_accounted, backlog_drops

STRANGER = ("127.0.0.1", 40001)


class TickingClock:
    """A wall clock that advances ``step_s`` each time it is read (each budget check)."""

    def __init__(self, step_s: float) -> None:
        self.t, self.step_s = 0.0, step_s

    def __call__(self) -> float:
        self.t += self.step_s
        return self.t


def _budgeted_rig(clock: TickingClock) -> Rig:
    rig = Rig()
    rig.link = MemoryLink("test")
    rig.bridge = MavlinkBridge(rig.fw, [rig.link], loop_rate_hz=RATE_HZ, input_budget_s=INPUT_BUDGET_S,
                               clock=clock)
    rig.emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), io=rig.bridge)
    return rig


def test_a_flood_is_read_within_the_budget_and_the_ground_station_still_commands() -> None:
    clock = TickingClock(INPUT_BUDGET_S / 4)  # the budget runs out after a few checks
    rig = _budgeted_rig(clock)
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 0, 0, 0, 0, 4))
    rig.step()
    flooder = rig.peer(STRANGER, sysid=77)
    heartbeat = flooder.frame(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, 0, 0, 0, 0, 3))
    for _ in range(5_000):
        rig.link.deliver(heartbeat, STRANGER)
        rig.link.deliver(b"\x00garbage\x01", STRANGER)
    rig.step()  # the first poll runs out of budget: the link sheds from now on
    waiting = rig.link.waiting
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    before = rig.bridge.stats()
    rig.step(2)
    after = rig.bridge.stats()
    assert waiting - rig.link.waiting <= 2 * SHED_READ  # bounded work per poll
    # Parsed per poll: a quota per known peer (the flooder's valid frames made it one), 2 strangers.
    assert after.parsed - before.parsed <= 2 * (2 * PEER_QUOTA + 2)
    assert after.shed > before.shed  # the flooder's beyond its quota, once its deferred ones fill up
    # The command waits behind ~10 000 datagrams: shedding reads them cheaply until it is handled.
    for _ in range(1000):
        if rig.fw.state.armed:
            break
        rig.step()
    assert rig.fw.state.armed and len(gcs.acks()) == 1
    texts = [t for t in gcs.texts() if t.startswith("Input flood")]
    assert len(texts) == 1  # reported once so far (at most once per SHED_REPORT_S)
    rig.run(0.5)
    assert rig.link.waiting == 0
    shed = rig.bridge.stats().shed
    rig.run(2 * SHED_REPORT_S + 0.5)
    later = [t for t in gcs.texts() if t.startswith("Input flood")]
    assert len(later) == 1  # the rest of the flood, then nothing more
    assert rig.bridge.stats().shed == shed
    gcs.send(mav.MAVLink_ping_message(1, 1, 0, 0))  # after the flood every datagram is read again
    rig.step()
    assert len(gcs.take("PING")) == 1


class SteppedClock:
    """A wall clock that advances ``step_s`` per read and can jump (a stalled loop)."""

    def __init__(self, step_s: float) -> None:
        self.t, self.step_s = 0.0, step_s

    def __call__(self) -> float:
        self.t += self.step_s
        return self.t


def test_a_loop_catching_up_gives_input_a_smaller_share() -> None:
    clock = SteppedClock(20e-6)
    rig = Rig()
    rig.link = MemoryLink("test")
    rig.bridge = MavlinkBridge(rig.fw, [rig.link], loop_rate_hz=RATE_HZ, input_budget_s=INPUT_BUDGET_S,
                               clock=clock, speedup=1.0)
    gcs = rig.peer()

    def read_in_one_poll(now_s: float) -> int:
        for i in range(60):
            gcs.send(mav.MAVLink_ping_message(i, i % 256, 0, 0))
        waiting = rig.link.waiting
        rig.bridge.poll(now_s)
        read = waiting - rig.link.waiting
        rig.link.recv(10_000)  # empty the link between the cases
        return read

    on_time = read_in_one_poll(0.0)
    clock.t = 0.001
    assert read_in_one_poll(0.001) == on_time  # on time: the whole budget
    clock.t = 0.021  # stalled 20 ms: the poll for simulated 2 ms comes 19 ms late
    late = read_in_one_poll(0.002)
    assert late < on_time / 2
    clock.t = 0.2  # beyond the loop's re-anchoring: a new reference, the whole budget again
    assert read_in_one_poll(0.003) == on_time


def test_a_ground_stations_burst_is_delayed_not_lost() -> None:
    rig = _budgeted_rig(TickingClock(INPUT_BUDGET_S / 4))  # the burst overruns the budget: shedding
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 0, 0, 0, 0, 4))
    rig.step()
    for i in range(100):
        gcs.send(mav.MAVLink_ping_message(i, i % 256, 0, 0))
    rig.step(30)
    pongs = gcs.take("PING")
    assert [p.time_usec for p in pongs] == list(range(100)) and rig.bridge.stats().shed == 0


def test_without_a_flood_nothing_is_shed() -> None:
    rig = _budgeted_rig(TickingClock(1e-6))
    gcs = rig.peer()
    for i in range(200):
        gcs.send(mav.MAVLink_ping_message(i, i % 256, 0, 0))
    rig.run(0.1)
    s = rig.bridge.stats()
    assert s.shed == 0 and len(gcs.take("PING")) == 200


def test_a_200k_datagram_per_second_flood_keeps_real_time() -> None:
    # The field report: ~200 k datagrams/s into the udpin port made the simulated clock fall
    # seconds behind and telemetry drop to 36-41 Hz. A shorter flood than the benchmark's
    # 25 s (bench/bench_flood.py), through the real fcu, its send process and UDP.
    result = run(4.0, rate=200_000.0, payload="garbage", pre_s=2.0, post_s=0.5)
    print(result.summary())
    if result.achieved_rate < 150_000.0:  # a busy machine: the flooder itself is starved
        pytest.skip(f"the flooder reached only {result.achieved_rate:.0f} datagrams/s here")
    assert abs(result.lag_end_ms) <= 10.0  # the loop did not fall behind (an overrun would stay)
    assert result.telemetry_ratio >= 0.95
    # The ground station's datagrams share the socket's kernel buffer with the flood: when
    # the machine is busy and reads fall behind, the kernel drops some of them before any
    # budget can choose (21-29 of 29 answered here; ground stations resend, stepcmd does).
    assert result.commands_acked >= 0.6 * result.commands_sent
    assert result.shed_texts


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SO_RXQ_OVFL is Linux's")
def test_the_kernels_drops_are_counted() -> None:
    with UdpLink("udpin:127.0.0.1:0") as link:
        flooder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        backlog_before = backlog_drops()
        try:
            for _ in range(5000):  # far more than a default receive buffer holds
                flooder.sendto(b"\x01" * 32, link.local_addr)
            time.sleep(0.05)
            read = 0
            while batch := link.recv(1000):
                read += len(batch)
            # The kernel stamps its drop count on each datagram it queues: the next one tells.
            flooder.sendto(b"\x02", link.local_addr)
            time.sleep(0.01)
            read += len(link.recv())
            s = link.stats()
            assert s.kernel_drops > 0
            assert_every_datagram_accounted(read, s.kernel_drops, 5001, backlog_before)
        finally:
            flooder.close()
