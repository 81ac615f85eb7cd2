"""PID_TUNING: each law's terms per axis, desired and achieved, at a settable rate, off by default."""

from __future__ import annotations

import dataclasses
import math
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mav

from fcu.laws import Law
from fcu.modes import FlightMode, VehicleState
from mavlink_bridge import offload
from mavlink_bridge.telemetry import (
    MSG_ID_PID_TUNING,
    PID_MASK_PARAM,
    PID_TUNING_AXES,
    PID_TUNING_PDMOD,
    STREAMS_BY_ID,
    TelemetryInput,
)
from plant.axes import AXES

from .helpers import GCS_ADDR, Peer, Rig, snapshot

ACCEPTED = 0
#: PID_TUNING's sign per axis: FRD roll, pitch, yaw (as ATTITUDE), z up (ArduPilot's ACCZ).
SIGNS = (1.0, -1.0, -1.0, 1.0)
INT32 = mav.MAV_PARAM_TYPE_INT32


def _f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def _pid_tuning(peer: Peer) -> list[apm.MAVLink_pid_tuning_message]:
    """The PID_TUNING messages the peer received (common's parser reads them as UNKNOWN_194:
    decoded again with ArduPilot's dialect, as MAVProxy reads them)."""
    out = []
    for raw in peer.take("UNKNOWN_194"):
        parser = apm.MAVLink(None)
        (msg,) = parser.parse_buffer(bytes(raw.get_msgbuf()))
        out.append(msg)
    return out


def _flying(law: Law = Law.PD2_LQR, **params: float) -> tuple[Rig, Peer]:
    """A paper-plant rig armed in OFFBOARD, stepping roll, pitch, yaw and z, with a GCS peer."""
    rig = Rig(FCU_LAW=int(law), **params)
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.step()
    fw = rig.fw
    assert fw.arm()[0] == ACCEPTED
    assert fw.set_attitude_target(0.2, -0.1, 0.3)
    assert fw.set_mode(FlightMode.OFFBOARD)[0] == ACCEPTED
    fw.set_z_target(1.0)
    gcs.take()
    return rig, gcs


def _keep_flying(rig: Rig, seconds: float) -> None:
    for _ in range(round(seconds / 0.1)):
        rig.fw.set_attitude_target(0.2, -0.1, 0.3)
        rig.fw.set_z_target(1.0)
        rig.run(0.1)


def test_off_by_default_as_ardupilot() -> None:
    rig, gcs = _flying()
    assert rig.fw.params.get(PID_MASK_PARAM) == 0
    _keep_flying(rig, 1.0)
    assert _pid_tuning(gcs) == []
    assert rig.bridge.interval_us(MSG_ID_PID_TUNING) == 100_000  # scheduled: the mask selects no axis


@pytest.mark.parametrize("law", [Law.PID, Law.PD, Law.LQR, Law.PD2_LQR], ids=lambda law: law.label)
def test_fields_are_the_law_terms_and_sum_to_the_axis_input(law: Law) -> None:
    rig, gcs = _flying(law, GCS_PID_MASK=15)
    seen = 0
    for _ in range(1500):  # 1.5 s of a step: every message against the laws' terms of its tick
        if rig.emu.t_s % 0.1 < 1e-9:
            rig.fw.set_attitude_target(0.2, -0.1, 0.3)
            rig.fw.set_z_target(1.0)
        rig.step()
        msgs = _pid_tuning(gcs)
        if not msgs:
            continue
        snap = rig.emu.snapshot
        assert [m.axis for m in msgs] == list(PID_TUNING_AXES) == [1, 2, 3, 4]  # ROLL, PITCH, YAW, ACCZ
        achieved = (snap.roll_rad, snap.pitch_rad, snap.yaw_rad, snap.z_m)
        for k, (axis, msg) in enumerate(zip(AXES, msgs, strict=True)):
            terms = rig.fw.core.laws[axis].terms
            sign = SIGNS[k]
            assert msg.desired == _f32(sign * snap.setpoint[k])
            assert msg.achieved == _f32(sign * achieved[k])
            assert (msg.FF, msg.P, msg.I, msg.D, msg.SRate) == tuple(_f32(sign * v) for v in terms.as_tuple())
            assert msg.PDmod == PID_TUNING_PDMOD
            total = msg.FF + msg.P + msg.I + msg.D + msg.SRate
            assert total == pytest.approx(sign * snap.u[k], rel=1e-5, abs=1e-5 * (1.0 + abs(snap.u[k])))
        seen += 1
    assert seen == 15  # 10 Hz
    last = {m.axis: m for m in msgs}
    roll = last[1]
    if law.uses_lqr:
        assert roll.SRate != 0.0 and roll.FF == _f32(rig.fw.core.laws["roll"].prefilter * 0.2)
    else:
        assert roll.SRate == 0.0 and roll.FF == 0.0
    assert (roll.I != 0.0) is (law is Law.PID)
    assert last[2].desired == pytest.approx(0.1) and last[3].desired == pytest.approx(-0.3)  # FRD
    assert last[4].desired == pytest.approx(1.0)  # z, m up


def test_the_mask_selects_axes_and_is_refused_out_of_range() -> None:
    rig, gcs = _flying()
    result = rig.fw.set_param(PID_MASK_PARAM, 0b1010)  # pitch and z
    assert result.accepted
    core = rig.fw.core
    _keep_flying(rig, 1.0)
    assert rig.fw.core is core  # a telemetry setting: the laws were not rebuilt (nor restarted)
    msgs = _pid_tuning(gcs)
    assert len(msgs) == 2 * 10 and {m.axis for m in msgs} == {2, 4}
    for bad in (16, -1, 2.5):
        assert not rig.fw.set_param(PID_MASK_PARAM, bad).accepted
    assert rig.fw.params.get(PID_MASK_PARAM) == 0b1010
    # Over MAVLink as MAVProxy's `param set GCS_PID_MASK 1` does (INT32 in a float's bytes).
    as_float = struct.unpack("<f", struct.pack("<i", 1))[0]
    gcs.send(mav.MAVLink_param_set_message(1, 1, PID_MASK_PARAM.encode(), as_float, INT32))
    _keep_flying(rig, 1.0)
    assert {m.axis for m in _pid_tuning(gcs)} == {1}
    gcs.send(mav.MAVLink_param_set_message(1, 1, PID_MASK_PARAM.encode(),
                                           struct.unpack("<f", struct.pack("<i", 99))[0], INT32))
    rig.poll()
    assert any(PID_MASK_PARAM in t and "outside" in t for t in gcs.texts())
    assert rig.fw.params.get(PID_MASK_PARAM) == 1


def _set_interval(rig: Rig, gcs: Peer, interval_us: float) -> tuple[int, int]:
    gcs.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_ID_PID_TUNING, interval_us)
    rig.poll()
    (ack,) = gcs.acks()
    (reply,) = gcs.take("MESSAGE_INTERVAL")
    return ack.result, reply.interval_us


def test_rate_by_set_message_interval_one_message_per_axis_per_period() -> None:
    rig, gcs = _flying(GCS_PID_MASK=15)
    assert _set_interval(rig, gcs, 4000) == (ACCEPTED, 4000)  # 250 Hz
    gcs.take()
    _keep_flying(rig, 1.0)
    msgs = _pid_tuning(gcs)
    assert len(msgs) == 4 * 250 and [m.axis for m in msgs[:8]] == [1, 2, 3, 4, 1, 2, 3, 4]
    assert _set_interval(rig, gcs, -1) == (ACCEPTED, -1)
    gcs.take()
    _keep_flying(rig, 0.5)
    assert _pid_tuning(gcs) == []
    assert _set_interval(rig, gcs, 0) == (ACCEPTED, 100_000)  # the default: 10 Hz
    gcs.take()
    _keep_flying(rig, 1.0)
    assert len(_pid_tuning(gcs)) == 4 * 10


def test_request_message_answers_each_selected_axis() -> None:
    rig, gcs = _flying(GCS_PID_MASK=0b0101)
    _set_interval(rig, gcs, -1)
    _keep_flying(rig, 0.3)
    gcs.take()
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, float(MSG_ID_PID_TUNING))
    rig.poll()
    rig.step()
    assert [a.result for a in gcs.acks()] == [ACCEPTED]
    assert [m.axis for m in _pid_tuning(gcs)] == [1, 3]


def test_terms_are_zero_while_disarmed() -> None:
    rig, gcs = _flying(GCS_PID_MASK=15)
    _keep_flying(rig, 0.5)
    assert any(m.P != 0.0 for m in _pid_tuning(gcs))
    assert rig.fw.disarm(force=True)[0] == ACCEPTED
    rig.run(0.3)
    assert rig.fw.state is VehicleState.DISARMED
    msgs = _pid_tuning(gcs)[-4:]
    assert [m.axis for m in msgs] == [1, 2, 3, 4]
    assert all((m.FF, m.P, m.I, m.D, m.SRate) == (0.0,) * 5 for m in msgs)


def test_builder_frames_and_the_send_process_record() -> None:
    """From a hand-built snapshot: FRD signs, the z law as ACCZ in m up, and the terms and
    mask cross to the send process (its record holds every field)."""
    snap = snapshot(state=VehicleState.AIRBORNE, setpoint=(0.1, 0.2, 0.3, 4.0), roll_rad=0.01,
                    pitch_rad=0.02, yaw_rad=0.03, z_m=3.5, ff=(1.0, 2.0, 3.0, 4.0), p=(0.5, 0.5, 0.5, 0.5),
                    i=(0.0, 0.0, 0.0, 0.25), d=(-0.1, -0.2, -0.3, -0.4), sf=(-1.5, -2.5, -3.5, -4.5))
    inp = TelemetryInput(snap, FlightMode.OFFBOARD, VehicleState.AIRBORNE, (47.0, 8.0, 400.0), 0.0,
                         pid_mask=0b1110)
    stream = STREAMS_BY_ID[MSG_ID_PID_TUNING]
    assert stream.cls is apm.MAVLink_pid_tuning_message and stream.name == "PID_TUNING"
    msgs = stream.messages(inp)
    assert [m.axis for m in msgs] == [apm.PID_TUNING_PITCH, apm.PID_TUNING_YAW, apm.PID_TUNING_ACCZ]
    pitch, yaw, z = msgs
    assert (pitch.desired, pitch.achieved, pitch.FF, pitch.P, pitch.D, pitch.SRate) == (
        -0.2, -0.02, -2.0, -0.5, 0.2, 2.5)
    assert (yaw.desired, yaw.achieved, yaw.SRate) == (-0.3, -0.03, 3.5)
    assert (z.desired, z.achieved, z.FF, z.P, z.I, z.D, z.SRate) == (4.0, 3.5, 4.0, 0.5, 0.25, -0.4, -4.5)
    with pytest.raises(TypeError, match="messages"):
        stream.build(inp)
    assert stream.messages(dataclasses.replace(inp, pid_mask=0)) == []
    record = offload.encode_streams([MSG_ID_PID_TUNING], inp)
    (decoded,), _ = offload.decode_records(record)
    assert decoded.inp == inp and list(decoded.due) == [MSG_ID_PID_TUNING]


def test_every_message_is_finite_when_the_terms_are_not() -> None:
    bad = snapshot(state=VehicleState.AIRBORNE, p=(math.nan, 0.0, 0.0, 0.0), sf=(0.0, math.inf, 0.0, 0.0))
    rig = Rig(GCS_PID_MASK=15)
    gcs = rig.peer(GCS_ADDR)
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.poll()
    rig.bridge.publish(bad, 1.0)
    msgs = _pid_tuning(gcs)
    assert len(msgs) == 4 and msgs[0].P == 0.0 and msgs[1].SRate == 0.0
    assert rig.bridge.stats().nonfinite_sanitized == 2


def test_nonlinear_plant_terms_in_newtons_sum_to_the_z_input() -> None:
    """On the quadcopter the terms are forces and moments (the z law's in N, before the hover
    feed-forward): after a take-off to 2 m they still sum to the axis inputs."""
    rig = Rig(plant="nonlinear", GCS_PID_MASK=15)
    gcs = rig.peer()
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    rig.step()
    assert rig.fw.arm()[0] == ACCEPTED and rig.fw.takeoff(2.0)[0] == ACCEPTED
    rig.run(4.0)
    snap = rig.emu.snapshot
    msgs = _pid_tuning(gcs)[-4:]
    assert [m.axis for m in msgs] == [1, 2, 3, 4] and snap.state is VehicleState.AIRBORNE
    z = msgs[3]
    assert z.desired == pytest.approx(snap.setpoint[3], abs=1e-6)
    assert z.achieved == pytest.approx(2.0, abs=0.05)
    parts = (z.FF, z.P, z.I, z.D, z.SRate)
    assert max(map(abs, parts)) > 10.0  # newtons: large terms that nearly cancel in hover
    assert sum(parts) == pytest.approx(snap.u[3], abs=1e-6 * sum(map(abs, parts)))
