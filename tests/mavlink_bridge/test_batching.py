"""Packetised broadcasts and lockstep I/O every ``io_every`` ticks."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

from fcu.loop import LoopConfig
from mavlink_bridge.outbound import DATAGRAM_BUDGET

from .helpers import RATE_HZ, Rig, decode


def _heartbeat() -> mav.MAVLink_message:
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def test_one_publish_sends_its_frames_together_within_the_budget() -> None:
    rig = Rig()
    rig.peer().send(_heartbeat())
    rig.step(1)  # the first publish: every stream is due at once
    datagrams = rig.link.take()
    msgs = [m for data, _ in datagrams for m in decode(data)]
    assert len(msgs) >= 13 and len(datagrams) < len(msgs)
    assert all(len(data) <= DATAGRAM_BUDGET for data, _ in datagrams)
    # Sequence numbers run on without a gap across the datagrams of the link.
    seqs = [m.get_seq() for m in msgs]
    assert seqs == [(seqs[0] + i) % 256 for i in range(len(seqs))]


def test_lockstep_io_every_gathers_ticks_and_reads_commands_only_on_io_ticks() -> None:
    rig = Rig()
    every = 20
    rig.emu.config = LoopConfig(rate_hz=RATE_HZ, speedup=None, io_every=every)
    gcs = rig.peer()
    gcs.send(_heartbeat())
    rig.step(every)  # ticks 0..19: read at tick 0, flushed after tick 19
    first = rig.link.take()
    gcs.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    rig.step(every - 1)  # ticks 20..38: read at tick 20
    assert [a.result for a in gcs.acks()] == [mav.MAV_RESULT_ACCEPTED]
    rig.step(1)
    gathered = rig.link.take()
    # The telemetry of ticks 20..39 went out together after tick 39, in few datagrams,
    # each message stamped with its own simulated time.
    msgs = [m for data, _ in gathered for m in decode(data)]
    assert [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"] == [21]
    assert {m.get_type() for m in msgs} >= {"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"}
    assert [m.time_boot_ms for m in decode(first[0][0]) if m.get_type() == "ATTITUDE"] == [1]
    assert len(gathered) < len(msgs)


def test_a_bad_io_every_is_refused() -> None:
    import pytest

    from plant.errors import ConfigError

    for bad in (0, -1, 1001, 2.5, True):
        with pytest.raises(ConfigError, match="io_every"):
            LoopConfig(io_every=bad)  # type: ignore[arg-type]


def test_a_request_between_due_ticks_answers_with_the_latest_state() -> None:
    """Idle ticks skip publish; a REQUEST_MESSAGE must still see the newest snapshot."""
    rig = Rig()
    every = 20
    rig.emu.config = LoopConfig(rate_hz=RATE_HZ, speedup=None, io_every=every)
    gcs = rig.peer()
    gcs.send(_heartbeat())
    rig.step(2 * every - 5)  # the last ATTITUDE went out at t = 21 ms; ticks up to 35 ms run
    gcs.take()
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, float(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED))
    rig.step(every)  # read at tick 40 and answered there, from the state after tick 39
    times = [m.time_boot_ms for m in gcs.take("LOCAL_POSITION_NED")]
    # The stream's own message at 35 ms, then the reply with the newest state (40 ms), not
    # the 35 ms snapshot the last publish had sanitised.
    assert times == [35, 40]
