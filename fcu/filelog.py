"""Flight logs on disk: ULog files of the loop record, per arming as PX4 writes them.

With ``fcu --log DIR`` a :class:`FlightLogger` takes every row the loop recorder builds
(:attr:`fcu.recorder.LoopRecorder.sink`: the same ``fcu_loop`` rows as the ring, so a
file and the ring never differ in content) and writes them to a ULog file under ``DIR``,
named as PX4 names its logs (:func:`fcu.logpaths.new_log_path`:
``DIR/YYYY-MM-DD/HH_MM_SS.ulg``, UTC). A file holds:

* the definitions: file header, the ``fcu_loop`` format, ``sys_name``, ``ver_sw``,
  ``ver_hw`` (``SIM_PAPER`` / ``SIM_NONLINEAR``), and every parameter in force when it
  started (pyulog's ``initial_parameters``);
* one ``fcu_loop`` row every n-th tick (``SDLOG_RATE_HZ``; 0: every tick), with the
  setpoint, the output, u and its terms, saturation, mode and state codes;
* every firmware event (arming, mode changes, refusals, failsafes: what is also sent as
  STATUSTEXT) as a ULog logged string at the time of the tick it happened in, with its
  severity (pyulog's ``logged_messages``);
* every parameter changed in flight as a ``'P'`` message after the rows before the
  change (pyulog's ``changed_parameters``).

When (``SDLOG_MODE``, PX4's values): -1 never; 0 (default) from arming until disarm, a
file per arming; 1 from the first tick until the first disarm, then per arming; 2 from
the first tick until the logger closes (the end of the run). The mode is read when a log
would start, so a change applies to the next one.

Writing never stops the loop: rows go to a buffer written out every :data:`FLUSH_BYTES`
(a write to the page cache, ~0.1 ms), when a log is listed and when it ends; a failed
open or write (disk full, folder removed) ends that log with one warning event
(STATUSTEXT) and logging resumes with the next one. Memory is that buffer, whatever the
length of the flight.

As the vehicle's log source for the MAVLink log protocol
(:class:`mavlink_bridge.interfaces.LogSource`): log 0 is the recorder's ring (the step
record ``stepcmd`` fetches; absent with ``SDLOG_RING_S`` 0), logs 1..n are the ``.ulg``
files under ``DIR`` oldest first (the one being written as far as it is written when
listed). LOG_ERASE empties the ring and deletes the files but the one being written.
"""

from __future__ import annotations

import logging
import os
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from enum import IntEnum
from pathlib import Path
from typing import Protocol

from fcu.events import Event, Severity
from fcu.logpaths import ULOG_SUFFIX, new_log_path
from fcu.modes import VehicleState
from fcu.paramvalues import ParamValues
from fcu.recorder import RING_LOG_ID, FrozenLog, LogEntry, LoopRecorder
from fcu.ulog import info_message, logged_string, parameter_message

logger = logging.getLogger(__name__)

#: Bytes of rows buffered before they are written out.
FLUSH_BYTES = 256 * 1024


class SdlogMode(IntEnum):
    """``SDLOG_MODE``: when a flight log is written (PX4's values)."""

    DISABLED = -1
    WHILE_ARMED = 0
    BOOT_UNTIL_DISARM = 1
    BOOT_UNTIL_SHUTDOWN = 2


class LoggedFirmware(Protocol):
    """What the flight logger reads of the firmware (:class:`fcu.firmware.Firmware`)."""

    event_listeners: list[Callable[[Event], object]]

    @property
    def state(self) -> VehicleState: ...
    @property
    def params(self) -> ParamValues: ...
    @property
    def plant(self) -> object: ...

    def report(self, severity: Severity, text: str) -> None: ...


def decimation(rate_hz: float, loop_rate_hz: float) -> int:
    """Ticks per logged row for ``SDLOG_RATE_HZ`` ``rate_hz`` at ``loop_rate_hz`` (0: every tick)."""
    if not rate_hz > 0.0 or rate_hz >= loop_rate_hz:
        return 1
    return max(1, round(loop_rate_hz / rate_hz))


class _LogFile:
    """One ULog file being written: a buffer of messages and the open file."""

    def __init__(self, path: Path, head: bytes, mode: SdlogMode, every: int) -> None:
        self.path = path
        self.mode = mode
        self.every = every
        # "x": never append to (or replace) a log already there. Open for the log's lifetime.
        self._file = open(path, "xb")
        self.buf = bytearray(head)
        self.written = 0
        try:
            self.flush()
        except OSError:
            self._file.close()
            raise

    def flush(self) -> None:
        """Write the buffer out. Raises OSError."""
        if self.buf:
            self._file.write(self.buf)
            self._file.flush()
            self.written += len(self.buf)
            self.buf.clear()

    def close(self) -> None:
        """Write the buffer out and close. Raises OSError."""
        try:
            self.flush()
        finally:
            self._file.close()


class FileLogData:
    """A listed log file's first ``size`` bytes, read by slices (``mavlink_bridge`` reads
    90 bytes per LOG_DATA); a read that fails gives no bytes (the download ends short)."""

    def __init__(self, path: Path, size: int) -> None:
        self.path = path
        self._size = size
        self._fd: int | None = None

    def __len__(self) -> int:
        return self._size

    def __getitem__(self, index: slice) -> bytes:
        start, stop, step = index.indices(self._size)
        if step != 1:
            raise ValueError("a log file is read by contiguous slices")
        if stop <= start:
            return b""
        try:
            if self._fd is None:
                self._fd = os.open(self.path, os.O_RDONLY)
            return os.pread(self._fd, stop - start, start)
        except OSError as exc:
            logger.warning("cannot read the flight log %s: %s", self.path, exc)
            return b""

    def close(self) -> None:
        """Close the file if it was opened."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class FlightLogger:
    """Writes flight logs under ``directory`` and serves them with the ring (see the module docstring).

    Parameters
    ----------
    recorder : LoopRecorder
        The loop recorder whose rows are logged (this logger becomes its ``sink``).
    firmware : LoggedFirmware
        The firmware: its state starts and ends logs, its parameters and events are logged.
    directory : Path
        The log folder (``fcu --log DIR``; checked by :func:`fcu.logpaths.check_log_dir`).
    loop_rate_hz : float
        The loop rate, Hz (``SDLOG_RATE_HZ``'s decimation).
    serve_ring : bool
        Offer the recorder's ring as log 0 (False when ``SDLOG_RING_S`` is 0).
    utc_clock : callable
        Wall clock, s since 1970 (file names).
    """

    def __init__(self, recorder: LoopRecorder, firmware: LoggedFirmware, directory: Path, *,
                 loop_rate_hz: float, serve_ring: bool = True,
                 utc_clock: Callable[[], float] = time.time) -> None:
        self._rec = recorder
        self._fw = firmware
        self.directory = directory
        self._loop_rate_hz = loop_rate_hz
        self._serve_ring = serve_ring
        self._utc = utc_clock
        self._file: _LogFile | None = None
        self._state: object = None  # the state at the last row (None: no row yet)
        self._params = firmware.params
        self._events: deque[Event] = deque(maxlen=64)  # this tick's (bounded: a storm keeps the last)
        self._countdown = 1
        self._listed: dict[int, FileLogData] = {}
        #: Logs started since construction.
        self.started = 0
        recorder.sink = self
        firmware.event_listeners.append(self.event)

    @property
    def current_path(self) -> Path | None:
        """The file being written, or None."""
        return None if self._file is None else self._file.path

    # -- the loop's side -------------------------------------------------------------
    def row(self, t_us: int, row: memoryview) -> None:
        """One recorded row (:class:`fcu.recorder.RowSink`): starts and ends logs on the
        vehicle's state and appends the row, after the tick's events, when one is being
        written."""
        state = self._fw.state
        if state is not self._state:
            self._on_state(state, t_us)
        f = self._file
        if self._events:
            if f is not None:
                for event in self._events:
                    f.buf += logged_string(int(event.severity), t_us, event.text)
            self._events.clear()
        if f is None:
            return
        params = self._fw.params
        if params is not self._params:
            self._log_params(params)
        self._countdown -= 1
        if self._countdown <= 0:
            self._countdown = f.every
            f.buf += row
            if len(f.buf) >= FLUSH_BYTES:
                self._flush()

    def event(self, event: Event) -> None:
        """A firmware event: logged with the row of its tick (the tick that arms opens the
        log, so its "armed" is in it), at that tick's time."""
        self._events.append(event)

    def _on_state(self, state: object, t_us: int) -> None:
        first = self._state is None
        self._state = state
        disarmed = state is VehicleState.DISARMED
        if self._file is not None:
            if disarmed and self._file.mode is not SdlogMode.BOOT_UNTIL_SHUTDOWN:
                self._end()
            return
        mode = self._mode()
        if first and mode in (SdlogMode.BOOT_UNTIL_DISARM, SdlogMode.BOOT_UNTIL_SHUTDOWN):
            self._start(mode, t_us)  # from boot
        elif not disarmed and mode is not SdlogMode.DISABLED:  # an arming
            self._start(SdlogMode.BOOT_UNTIL_SHUTDOWN if mode is SdlogMode.BOOT_UNTIL_SHUTDOWN
                        else SdlogMode.WHILE_ARMED, t_us)

    def _mode(self) -> SdlogMode:
        try:
            return SdlogMode(int(self._fw.params.get("SDLOG_MODE")))
        except (KeyError, ValueError):
            return SdlogMode.WHILE_ARMED

    def _start(self, mode: SdlogMode, t_us: int) -> None:
        params = self._fw.params
        self._params = params
        plant = str(getattr(self._fw.plant, "value", self._fw.plant))
        head = self._rec.definitions(t_us) + info_message("ver_hw", f"SIM_{plant.upper()}")
        try:
            path = new_log_path(self.directory, ULOG_SUFFIX, self._utc())
            self._file = _LogFile(path, head, mode, decimation(float(params.get("SDLOG_RATE_HZ")),
                                                               self._loop_rate_hz))
        except OSError as exc:
            self._failed(f"flight log not started: {exc.strerror or exc}")
            return
        self._countdown = 1
        self.started += 1
        logger.info("flight log %s started", path)

    def _end(self) -> None:
        f = self._file
        self._file = None
        if f is None:
            return
        try:
            f.close()
        except OSError as exc:
            self._failed(f"flight log {f.path.name} ended short: {exc.strerror or exc}")
            return
        logger.info("flight log %s: %d bytes", f.path, f.written)

    def _flush(self) -> None:
        f = self._file
        if f is None:
            return
        try:
            f.flush()
        except OSError as exc:
            self._file = None
            try:
                f.close()
            except OSError:
                pass
            self._failed(f"flight log {f.path.name} ended short: {exc.strerror or exc}")

    def _failed(self, text: str) -> None:
        logger.warning("%s", text)
        self._fw.report(Severity.WARNING, text)

    def _log_params(self, params: ParamValues) -> None:
        f = self._file
        assert f is not None
        old, self._params = self._params, params
        kinds: Mapping[str, str] = {s.name: s.kind for s in params.table}
        for name in params.changed_since(old):
            f.buf += parameter_message(name, params.get(name), kinds[name])

    def close(self) -> None:
        """End the log being written (the end of the run) and close what a listing opened."""
        self._end()
        self._release_listed()

    def _release_listed(self) -> None:
        """Close the files the last listing opened and forget it."""
        for data in self._listed.values():
            data.close()
        self._listed = {}

    # -- the log source --------------------------------------------------------------
    def _files(self) -> list[Path]:
        try:
            return sorted(p for p in self.directory.glob(f"*/*{ULOG_SUFFIX}") if p.is_file())
        except OSError:
            return []

    def list_logs(self) -> Sequence[LogEntry]:
        """The ring (log 0) and the log files (1..n, oldest first), the one being written
        as far as it is written now."""
        entries: list[LogEntry] = []
        if self._serve_ring:
            entries += self._rec.list_logs()
        self._flush()
        self._release_listed()
        for k, path in enumerate(self._files(), start=1):
            try:
                st = path.stat()
            except OSError:
                continue
            # The open log was just flushed: its size on disk is what it has written.
            self._listed[k] = FileLogData(path, st.st_size)
            entries.append(LogEntry(k, st.st_size, int(st.st_mtime)))
        return tuple(entries)

    def log_bytes(self, log_id: int) -> FrozenLog | FileLogData | None:
        """Log ``log_id`` as last listed (listed now if it was not); None if there is none."""
        if log_id == RING_LOG_ID:
            return self._rec.log_bytes(log_id) if self._serve_ring else None
        if not self._listed:
            self.list_logs()
        return self._listed.get(log_id)

    def erase_logs(self) -> None:
        """Empty the ring and delete every log file but the one being written."""
        self._rec.erase_logs()
        self._release_listed()
        current = self.current_path
        for path in self._files():
            if path != current:
                try:
                    path.unlink()
                except OSError as exc:
                    logger.warning("cannot erase %s: %s", path, exc)
