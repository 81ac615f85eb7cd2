"""The loop recorder: one row per tick, what the emulator did, in fixed memory."""

from __future__ import annotations

import io
import math
import tracemalloc
from types import SimpleNamespace

import numpy as np
import pytest
from pyulog import ULog

from fcu.control import Actuation
from fcu.emulator import Emulator, ScriptedCommand
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.laws import LawTerms
from fcu.loop import LoopConfig
from fcu.modes import FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.recorder import MODE_CODES, RING_LOG_ID, ROW_BYTES, STATE_CODES, LoopRecorder, ring_ticks
from fcu.telemetry import Snapshot
from plant.airframe import load_airframe
from plant.errors import ConfigError

RATE_HZ = 1000.0


def _firmware(plant: str = "paper") -> Firmware:
    return Firmware(ParamValues.from_gains(load_gain_set(plant), load_airframe()), plant)


def _step_script() -> list[ScriptedCommand]:
    """Arm, then an offboard roll step of 0.1 rad at t = 0.2 s (paper plant)."""
    def offboard(fw: Firmware) -> None:
        fw.set_attitude_target(0.0, 0.0, None)
        fw.set_mode(FlightMode.OFFBOARD)
    return [ScriptedCommand(0.0, lambda fw: fw.arm()), ScriptedCommand(0.05, offboard),
            ScriptedCommand(0.2, lambda fw: fw.set_attitude_target(0.1, 0.0, None))]


def _data(log: bytes) -> dict[str, np.ndarray]:
    return ULog(io.BytesIO(log)).get_dataset("fcu_loop").data


def test_each_row_is_what_the_emulator_did_at_that_tick() -> None:
    fw = _firmware()
    rec = LoopRecorder(fw, 2000)
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=1.0), script=_step_script(),
                   recorder=rec)
    snaps: list[Snapshot] = []
    emu.run(after_tick=snaps.append)
    d = _data(rec.freeze())
    n = len(snaps)
    assert rec.rows == n == 1000 and len(d["timestamp"]) == n
    # Row k is tick k at t = k·dt: the snapshot after tick k carries its setpoint, u, mode and
    # state; the vehicle's output at t is the snapshot after tick k-1 (telemetry's y at t).
    assert list(d["timestamp"]) == [round(k * 1e6 / RATE_HZ) for k in range(n)]
    sp = np.array([s.setpoint for s in snaps])
    u = np.array([s.u for s in snaps])
    y = np.array([(0.0, 0.0, 0.0, 0.0)] + [(s.roll_rad, s.pitch_rad, s.yaw_rad, s.z_m) for s in snaps[:-1]])
    for i in range(4):
        np.testing.assert_allclose(d[f"setpoint[{i}]"], sp[:, i].astype(np.float32), rtol=0, atol=0)
        np.testing.assert_allclose(d[f"u[{i}]"], u[:, i].astype(np.float32), rtol=0, atol=0)
        np.testing.assert_allclose(d[f"y[{i}]"], y[:, i].astype(np.float32), rtol=0, atol=0)
    assert list(d["saturated"]) == [int(s.saturated) for s in snaps]
    # Each u is the sum of its parts, the law's own: PD2-LQR has no integral, and its
    # state feedback and feed-forward are live.
    for i in range(4):
        parts = sum(d[f"{part}[{i}]"].astype(np.float64) for part in ("ff", "p", "i", "d", "sf"))
        np.testing.assert_allclose(parts, d[f"u[{i}]"], rtol=1e-5, atol=1e-6)
    assert not d["i[0]"].any() and d["sf[0]"].any() and d["ff[0]"].any() and d["d[0]"].any()
    assert list(d["mode"]) == [MODE_CODES[s.mode] for s in snaps]
    assert list(d["state"]) == [STATE_CODES[s.state] for s in snaps]
    step = int(np.argmax(d["setpoint[0]"] > 0.05))
    assert d["timestamp"][step] == 200_000  # the step instant, exact
    assert 0.05 < d["y[0]"][-1] < 0.2  # and the response to it
    assert d["mode"][-1] == 14
    assert d["state"][-1] in (STATE_CODES[VehicleState.ARMED], STATE_CODES[VehicleState.AIRBORNE])


def test_the_ring_keeps_the_last_ticks_in_fixed_memory() -> None:
    fw = _firmware()
    rec = LoopRecorder(fw, 500)
    assert rec.nbytes == 500 * ROW_BYTES == 500 * 145
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=2.0), script=_step_script(),
                   recorder=rec)
    emu.run()
    assert rec.rows == 500 and rec.recorded == 2000 and rec.nbytes == 500 * 145
    t = _data(rec.freeze())["timestamp"]
    assert list(t) == [1000 * k for k in range(1500, 2000)]  # the last 500 ticks, oldest first
    # A long run: the ring and whatever the recording allocates stay the same size.
    emu.config = LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=5.0)
    emu.run()  # warm-up (allocator caches, the firmware's first-time paths)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        emu.run()
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 16_384, f"{grown} bytes allocated and kept over 5000 recorded ticks"
    assert rec.rows == 500 and rec.recorded == 12_000
    # A frozen log keeps at most the ring's rows, then nothing more.
    rec.list_logs()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        emu.run()
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert 500 * ROW_BYTES <= grown < 500 * ROW_BYTES + 16_384


def test_as_a_log_source_it_freezes_the_ring_as_log_0() -> None:
    fw = _firmware()
    rec = LoopRecorder(fw, 100, version="9.9.9", utc_clock=lambda: 1_700_000_000.5)
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), recorder=rec)
    for _ in range(30):
        emu.tick()
    (entry,) = rec.list_logs()
    assert (entry.id, entry.time_utc) == (RING_LOG_ID, 1_700_000_000) and RING_LOG_ID == 0
    frozen = rec.log_bytes(RING_LOG_ID)
    assert frozen is not None and len(frozen) == entry.size
    log = bytes(frozen)
    assert log == rec.freeze()
    for _ in range(30):
        emu.tick()
    assert rec.log_bytes(RING_LOG_ID) is frozen and bytes(frozen) == log  # frozen until the next list
    ulog = ULog(io.BytesIO(log))
    assert len(ulog.get_dataset("fcu_loop").data["timestamp"]) == 30
    assert ulog.msg_info_dict["ver_sw"] == "9.9.9"
    assert ulog.initial_parameters["FCU_LAW"] == fw.params.get("FCU_LAW")
    assert set(ulog.initial_parameters) == set(fw.params.table.names())
    assert rec.log_bytes(1) is None
    (again,) = rec.list_logs()
    assert again.size == entry.size + 30 * ROW_BYTES
    rec.erase_logs()
    assert rec.rows == 0 and rec.ring_bytes() == b""
    empty = rec.log_bytes(RING_LOG_ID)  # listed again on demand: the definitions, no rows
    assert empty is not None and len(empty) == entry.size - 30 * ROW_BYTES


@pytest.mark.parametrize("ticks_before", [40, 100, 250])
def test_the_frozen_log_never_changes_while_the_ring_moves_on(ticks_before: int) -> None:
    # Frozen with the ring partly filled (40), full (100) and wrapped (250): the recorder
    # keeps each frozen row just before overwriting it, and copies nothing at the freeze.
    fw = _firmware()
    rec = LoopRecorder(fw, 100)
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), script=_step_script(), recorder=rec)
    for _ in range(ticks_before):
        emu.tick()
    expected = rec.freeze()
    rec.list_logs()
    frozen = rec.log_bytes(RING_LOG_ID)
    assert frozen is not None and len(frozen) == len(expected)
    for n in (1, 37, 60, 99, 100, 101, 350):
        while rec.recorded < ticks_before + n:
            emu.tick()
        assert bytes(frozen) == expected, n
        for a, b in ((0, 90), (len(expected) - 200, len(expected) - 110), (len(expected) - 30, len(expected)),
                     (len(expected) - 6400 - 13, len(expected) - 6400 + 77)):
            assert frozen[a:b] == expected[a:b]
    t = _data(bytes(frozen))["timestamp"]
    first = max(0, ticks_before - 100)
    assert list(t) == [1000 * k for k in range(first, ticks_before)]


def test_an_unrecordable_value_never_raises() -> None:
    fw = SimpleNamespace(setpoint=[1e39, -1e39, math.nan, 0.5], mode=FlightMode.OFFBOARD,
                         state=VehicleState.AIRBORNE, params=_firmware().params,
                         core=SimpleNamespace(terms=(LawTerms(),) * 4), faults=SimpleNamespace(units_mask=32))
    rec = LoopRecorder(fw, 4)
    axis = SimpleNamespace(y=2.0)
    rec.record(0.001, {"roll": axis}, Actuation((1e300, 0.0, 0.0, 0.0), None, True))
    fw.mode = "a mode without a code"
    rec.record(0.002, {}, Actuation((0.0, 0.0, 0.0, 0.0), None, False))
    d = _data(rec.freeze())
    assert list(d["timestamp"]) == [1000, 2000]
    assert d["setpoint[0]"][0] == math.inf and d["setpoint[1]"][0] == -math.inf
    assert math.isnan(d["setpoint[2]"][0]) and d["u[0]"][0] == math.inf
    assert d["y[0]"][0] == 2.0 and math.isnan(d["y[1]"][0]) and math.isnan(d["y[0]"][1])
    assert list(d["mode"]) == [14, 255] and list(d["saturated"]) == [1, 0]
    assert list(d["failures"]) == [32, 32]


def test_ring_length() -> None:
    assert ring_ticks(120.0, 1000.0) == 120_000
    assert ring_ticks(0.0, 1000.0) == 0
    for bad in (-1.0, math.nan, 601.0):
        with pytest.raises(ConfigError):
            ring_ticks(bad, 1000.0)
    with pytest.raises(ConfigError):
        LoopRecorder(_firmware(), 0)


def test_every_flight_mode_has_px4s_nav_state_code() -> None:
    """The log's mode column names every mode as PX4's vehicle_status.nav_state does."""
    px4 = {"ALTCTL": 1, "POSCTL": 2, "AUTO_MISSION": 3, "AUTO_LOITER": 4, "AUTO_RTL": 5, "OFFBOARD": 14,
           "STABILIZED": 15, "AUTO_TAKEOFF": 17, "AUTO_LAND": 18}
    assert {m.name: c for m, c in MODE_CODES.items()} == px4 and set(MODE_CODES) == set(FlightMode)
