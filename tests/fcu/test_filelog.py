"""Flight logs on disk: a ULog file per arming (SDLOG_MODE), read back with pyulog."""

from __future__ import annotations

import errno
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from fcu.emulator import Emulator, ScriptedCommand
from fcu.filelog import FLUSH_BYTES, FlightLogger, SdlogMode, _LogFile, decimation
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.loop import LoopConfig
from fcu.modes import FlightMode
from fcu.paramvalues import ParamValues
from fcu.recorder import RING_LOG_ID, LoopRecorder
from plant.airframe import load_airframe

RATE_HZ = 1000.0


def _firmware(**values: float) -> Firmware:
    params = ParamValues.from_gains(load_gain_set("paper"), load_airframe())
    for name, value in values.items():
        params = params.with_value(name, value)
    return Firmware(params, "paper")


def _offboard(fw: Firmware) -> None:
    fw.set_attitude_target(0.0, 0.0, None)
    fw.set_mode(FlightMode.OFFBOARD)


def _fly(fw: Firmware, tmp_path: Path, script: list[ScriptedCommand], duration_s: float,
         ring_ticks: int = 2000) -> FlightLogger:
    rec = LoopRecorder(fw, ring_ticks)
    logger = FlightLogger(rec, fw, tmp_path, loop_rate_hz=RATE_HZ, utc_clock=lambda: 1_766_590_222.0)
    Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=duration_s), script=script,
             recorder=rec).run()
    return logger


def _two_flights() -> list[ScriptedCommand]:
    """Arm, a roll step at 0.2 s, a gain change at 0.3 s, disarm at 0.5 s; arm again at 0.7 s."""
    return [ScriptedCommand(0.0, lambda fw: fw.arm()), ScriptedCommand(0.05, _offboard),
            ScriptedCommand(0.2, lambda fw: fw.set_attitude_target(0.1, 0.0, None)),
            ScriptedCommand(0.3, lambda fw: fw.set_param("PD2_R_P", 2.5)),
            ScriptedCommand(0.5, lambda fw: fw.disarm(force=True)),
            ScriptedCommand(0.7, lambda fw: fw.arm())]


def _logs(tmp_path: Path) -> list[Path]:
    return sorted(tmp_path.glob("*/*.ulg"))


def test_a_log_per_arming_holds_rows_terms_events_and_parameter_changes(tmp_path: Path) -> None:
    fw = _firmware()
    logger = _fly(fw, tmp_path, _two_flights(), 1.0)
    assert logger.current_path is not None  # the second flight is still being written
    logger.close()
    first, second = _logs(tmp_path)
    # PX4's naming, UTC: the day's folder and the time, a suffix for a second log in that second.
    assert (first.parent.name, first.name, second.name) == ("2025-12-24", "15_30_22.ulg", "15_30_22_1.ulg")
    ulog = ULog(str(first))
    assert not ulog.file_corruption
    assert ulog.msg_info_dict["sys_name"] == "fcu-emulator" and ulog.msg_info_dict["ver_hw"] == "SIM_PAPER"
    assert ulog.initial_parameters["PD2_R_P"] != pytest.approx(2.5)
    assert ulog.initial_parameters["FCU_LAW"] == int(fw.law)
    d = ulog.get_dataset("fcu_loop").data
    # Every tick from the arming (t = 0) to the disarm (t = 0.5 s), one row each.
    t = d["timestamp"]
    assert t[0] == 0 and 499_000 <= t[-1] <= 501_000 and set(np.diff(t)) == {1000}
    step = int(np.argmax(d["setpoint[0]"] > 0.05))
    assert t[step] == 200_000 and d["y[0]"][-1] > 0.05
    parts = sum(d[f"{p}[0]"].astype(np.float64) for p in ("ff", "p", "i", "d", "sf"))
    np.testing.assert_allclose(parts, d["u[0]"], rtol=1e-5, atol=1e-6)
    # The gain change at 0.3 s, and the firmware's events with their severity.
    changed = [(ts, name, value) for ts, name, value in ulog.changed_parameters if name == "PD2_R_P"]
    assert len(changed) == 1 and changed[0][2] == pytest.approx(2.5) and 299_000 <= changed[0][0] <= 301_000
    texts = [m.message for m in ulog.logged_messages]
    assert texts[0] == "armed" and ulog.logged_messages[0].timestamp == 0  # the tick that armed
    assert any("OFFBOARD" in text for text in texts), texts
    assert all(m.log_level_str() in ("INFO", "NOTICE", "WARNING") for m in ulog.logged_messages)
    # The second log starts at the second arming and runs to the end of the run.
    t2 = ULog(str(second)).get_dataset("fcu_loop").data["timestamp"]
    assert 699_000 <= t2[0] <= 701_000 and t2[-1] >= 998_000


def test_sdlog_mode_decides_when_logs_start_and_end(tmp_path: Path) -> None:
    for mode, expect in ((SdlogMode.DISABLED, []), (SdlogMode.BOOT_UNTIL_DISARM, [(0, 500), (700, 1000)]),
                         (SdlogMode.BOOT_UNTIL_SHUTDOWN, [(0, 1000)])):
        folder = tmp_path / mode.name
        folder.mkdir()
        fw = _firmware(SDLOG_MODE=int(mode))
        script = [ScriptedCommand(0.02, lambda fw: fw.arm()), *_two_flights()[1:]]  # boot at 0, armed at 0.02
        _fly(fw, folder, script, 1.0).close()
        spans = []
        for path in _logs(folder):
            t = ULog(str(path)).get_dataset("fcu_loop").data["timestamp"]
            spans.append((round(t[0] / 1000 / 100) * 100, round(t[-1] / 1000 / 100) * 100))
        assert spans == expect, mode


def test_sdlog_rate_logs_every_nth_tick(tmp_path: Path) -> None:
    assert decimation(0.0, 1000.0) == 1 and decimation(100.0, 1000.0) == 10 and decimation(5e3, 1e3) == 1
    fw = _firmware(SDLOG_RATE_HZ=100.0)
    _fly(fw, tmp_path, [*_two_flights()[:1], ScriptedCommand(0.3, lambda fw: fw.disarm(force=True))], 0.5)
    t = ULog(str(_logs(tmp_path)[0])).get_dataset("fcu_loop").data["timestamp"]
    assert set(np.diff(t)) == {10_000} and len(t) == 30


def test_the_logs_are_served_with_the_ring_and_erased_but_the_open_one(tmp_path: Path) -> None:
    fw = _firmware()
    logger = _fly(fw, tmp_path, _two_flights(), 1.0)
    entries = logger.list_logs()
    assert [e.id for e in entries] == [RING_LOG_ID, 1, 2]
    first, second = _logs(tmp_path)
    assert entries[1].size == first.stat().st_size
    data = logger.log_bytes(1)
    assert data is not None and data[0:len(data)] == first.read_bytes()
    # The open log is listed as far as it is written, and what is listed does not change.
    live = logger.log_bytes(2)
    assert live is not None and len(live) == entries[2].size == second.stat().st_size
    head = live[0:len(live)]
    Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=0.2), recorder=logger._rec).run()
    assert live[0:len(live)] == head
    assert logger.log_bytes(3) is None
    logger.erase_logs()
    assert _logs(tmp_path) == [second]  # the one being written stays
    assert [e.id for e in logger.list_logs()] == [RING_LOG_ID, 1]
    logger.close()
    ring_off = FlightLogger(LoopRecorder(fw, 1), fw, tmp_path, loop_rate_hz=RATE_HZ, serve_ring=False)
    assert [e.id for e in ring_off.list_logs()] == [1] and ring_off.log_bytes(RING_LOG_ID) is None


def test_a_failed_write_ends_the_log_with_a_warning_and_never_stops_the_loop(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fw = _firmware()

    def full(self: _LogFile) -> None:
        if len(self.buf) >= FLUSH_BYTES:
            raise OSError(errno.ENOSPC, "No space left on device")
        _LogFile.flush.__wrapped__(self)  # type: ignore[attr-defined]

    original = _LogFile.flush
    full.__wrapped__ = original  # type: ignore[attr-defined]
    monkeypatch.setattr(_LogFile, "flush", full)
    logger = _fly(fw, tmp_path, _two_flights()[:2], 3.0)  # armed for 3 s: > FLUSH_BYTES of rows
    assert logger.current_path is None
    texts = [e.text for e in fw.drain_events()]
    assert any("ended short: No space left on device" in t for t in texts), texts
    # The next arming starts a new log.
    monkeypatch.setattr(_LogFile, "flush", original)
    Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, duration_s=0.1),
             script=[ScriptedCommand(0.0, lambda fw: fw.disarm(force=True)),
                     ScriptedCommand(0.05, lambda fw: fw.arm())], recorder=logger._rec).run()
    assert logger.current_path is not None and logger.started == 2
    logger.close()


def test_a_log_folder_that_cannot_be_written_is_a_warning_not_a_crash(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    fw = _firmware()
    logger = _fly(fw, blocker, _two_flights()[:1], 0.1)
    assert logger.current_path is None and logger.started == 0
    assert any("flight log not started" in e.text for e in fw.drain_events())


def test_the_logging_benchmark_runs_and_prints_every_figure(capsys: pytest.CaptureFixture[str]) -> None:
    from bench.bench_logging import main

    assert main(["--seconds", "0.05", "--repeats", "1", "--plant", "paper"]) == 0
    out = capsys.readouterr().out
    for name in ("baseline", "ring", "ring + file", "x baseline", "kB/s"):
        assert name in out, out
