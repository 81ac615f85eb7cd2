"""The parameter saver: off the caller's thread, coalescing, failure-tolerant, no rewrite when unchanged."""

from __future__ import annotations

import errno
import os
import threading
import time
from pathlib import Path

import pytest
import yaml

from fcu.events import Severity
from fcu.gains import load_gain_set
from fcu.paramfile import save_values
from fcu.paramsaver import ParamSaver
from fcu.paramvalues import ParamValues
from plant.airframe import load_airframe
from plant.errors import ConfigError

BASE = ParamValues.from_gains(load_gain_set("paper"), load_airframe())


def _alt(m: float) -> ParamValues:
    return BASE.with_value("MIS_TAKEOFF_ALT", m)


def _until(cond: object, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():  # type: ignore[operator]
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


class _Recorder:
    """A writer that records what it is given and on which thread, optionally held or failing."""

    def __init__(self) -> None:
        self.written: list[ParamValues] = []
        self.threads: set[int] = set()
        self.hold = threading.Event()
        self.hold.set()
        self.started = threading.Event()
        self.fail: Exception | None = None

    def __call__(self, path: Path, values: ParamValues) -> None:
        self.threads.add(threading.get_ident())
        self.started.set()
        self.hold.wait(10)
        if self.fail is not None:
            raise self.fail
        self.written.append(values)


def test_writes_on_its_own_thread_and_coalesces(tmp_path: Path) -> None:
    rec = _Recorder()
    saver = ParamSaver(tmp_path / "p.yaml", BASE, write=rec, min_interval_s=0.0)
    rec.hold.clear()
    saver.submit(_alt(3.0))
    assert rec.started.wait(5)
    for m in (4.0, 5.0, 6.0):  # while the first write is held: these become one write
        saver.submit(_alt(m))
    rec.hold.set()
    _until(lambda: saver.saves == 2)
    assert [v.get("MIS_TAKEOFF_ALT") for v in rec.written] == [3.0, 6.0]
    assert threading.get_ident() not in rec.threads
    assert saver.close(_alt(6.0)) is None  # unchanged since the last save: no write
    assert len(rec.written) == 2 and saver.failures == 0 and not saver.has_events


def test_the_interval_between_writes_coalesces_a_storm(tmp_path: Path) -> None:
    rec = _Recorder()
    saver = ParamSaver(tmp_path / "p.yaml", BASE, write=rec, min_interval_s=0.3)
    for i in range(200):
        saver.submit(_alt(3.0 + i / 100))
    _until(lambda: saver.saves >= 1)
    time.sleep(0.5)
    assert 1 <= saver.saves <= 2 and rec.written[-1].get("MIS_TAKEOFF_ALT") == pytest.approx(4.99)
    saver.close(rec.written[-1])


def test_a_failing_write_is_reported_counted_and_retried(tmp_path: Path) -> None:
    rec = _Recorder()
    rec.fail = ConfigError(f"{tmp_path}/p.yaml: cannot write: No space left on device")
    saver = ParamSaver(tmp_path / "p.yaml", BASE, write=rec, retry_min_s=0.005, retry_max_s=0.02)
    saver.submit(_alt(3.0))
    _until(lambda: saver.failures >= 40)
    events = saver.drain_events()
    warnings = [e for e in events if e.severity is Severity.WARNING]
    # reported on the first failure and at powers of two: a bounded rate
    assert 1 <= len(warnings) <= 7 and "No space left on device" in warnings[0].text
    assert "retry in" in warnings[0].text and "(1 failure(s))" in warnings[0].text
    assert not saver.has_events and saver.drain_events() == ()
    rec.fail = None  # the disk has room again: the retry saves the latest values
    _until(lambda: saver.saves == 1)
    assert rec.written[-1].get("MIS_TAKEOFF_ALT") == 3.0
    _until(lambda: saver.has_events)
    (notice,) = saver.drain_events()
    assert notice.severity is Severity.NOTICE and "saved again after" in notice.text
    assert saver.close(_alt(3.0)) is None


def test_any_exception_of_the_writer_is_a_failure_not_a_dead_thread(tmp_path: Path) -> None:
    rec = _Recorder()
    rec.fail = RuntimeError("surprise")
    saver = ParamSaver(tmp_path / "p.yaml", BASE, write=rec, retry_min_s=0.01, retry_max_s=0.01)
    saver.submit(_alt(3.0))
    _until(lambda: saver.failures >= 2)
    rec.fail = None
    _until(lambda: saver.saves == 1)
    saver.close(_alt(3.0))


def test_close_writes_only_what_changed_and_reports_a_failed_final_write(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    rec = _Recorder()
    assert ParamSaver(path, BASE, write=rec).close(BASE) is None
    assert ParamSaver(path, BASE, write=rec).close(BASE.with_value("FCU_LAW", 5)) is None  # same value
    assert rec.written == []
    assert ParamSaver(path, None, write=rec).close(BASE) is None  # no file yet: created
    assert rec.written == [BASE]
    rec.fail = ConfigError(f"{path}: cannot write: Read-only file system")
    saver = ParamSaver(path, BASE, write=rec)
    why = saver.close(_alt(3.0))
    assert why is not None and "Read-only file system" in why and "not saved" in why
    assert saver.failures == 1


def test_a_full_disk_under_the_real_writer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "p.yaml"
    save_values(path, BASE)
    old = path.read_bytes()

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    saver = ParamSaver(path, BASE, retry_min_s=0.01, retry_max_s=0.01)
    saver.submit(_alt(3.0))
    _until(lambda: saver.failures >= 3)
    assert path.read_bytes() == old and list(tmp_path.iterdir()) == [path]  # nothing recorded lost
    assert "No space left on device" in saver.drain_events()[0].text
    monkeypatch.undo()
    _until(lambda: saver.saves == 1)
    assert yaml.safe_load(path.read_text())["MIS_TAKEOFF_ALT"] == 3.0
    assert saver.close(_alt(3.0)) is None
