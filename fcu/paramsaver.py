"""Saving the parameters off the control loop, tolerant of a file that cannot be written.

The loop thread hands every new :class:`~fcu.paramvalues.ParamValues` to
:meth:`ParamSaver.submit`, which only keeps a reference and wakes the saver's thread
(values are immutable: a change is a new object, so nothing is copied). That thread
writes the latest values with :func:`fcu.paramfile.save_values` (atomic, fsynced), at
most once per :data:`MIN_INTERVAL_S`: changes that arrive during a write or before the
next one are coalesced into it. The 1 kHz tick never formats, writes or fsyncs.

A write that fails (a read-only file, an unwritable directory or mount, a full disk) is
counted (:attr:`ParamSaver.failures`), reported, and retried with a back-off doubling
from :data:`RETRY_MIN_S` to :data:`RETRY_MAX_S`; the saver never raises into the loop
and never ends the process. The report is a WARNING event on the first failure and
again when the failure count reaches a power of two or the reason changes (so a disk
that stays full costs a bounded number of messages), and a NOTICE when a save succeeds
again. The events are collected by the loop thread (:meth:`ParamSaver.drain_events`,
the :class:`fcu.events.EventSource` interface) and passed to the firmware, whose event
queue only the loop thread touches; they are logged here too.

:meth:`ParamSaver.close` stops the thread and writes the final values only if they
differ from the last ones saved (or loaded from the file), so an unchanged run never
rewrites the file; it returns the reason if that final write fails, for the caller's
one-line warning, and the file keeps the last values saved.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from fcu.events import Event, Severity
from fcu.paramfile import save_values
from fcu.paramvalues import ParamValues

logger = logging.getLogger(__name__)

#: Least wall time between two writes, s: a PARAM_SET storm costs one write per this.
MIN_INTERVAL_S = 0.5
#: First retry delay after a failed write, wall s (doubled after each further failure).
RETRY_MIN_S = 1.0
#: Longest retry delay, wall s.
RETRY_MAX_S = 60.0
#: Longest :meth:`ParamSaver.close` waits for a write in progress, wall s.
CLOSE_TIMEOUT_S = 10.0

#: Writes ``values`` to ``path`` or raises (:func:`fcu.paramfile.save_values`).
Writer = Callable[[Path, ParamValues], None]


class ParamSaver:
    """Writes submitted parameter values to a file from a background thread (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The parameter file.
    saved : ParamValues or None
        The values the file holds now (loaded from it), or None if it does not exist:
        what "changed" is measured against.
    write : callable, optional
        ``write(path, values)``, raising on failure; :func:`fcu.paramfile.save_values`.
    min_interval_s, retry_min_s, retry_max_s : float, optional
        Least time between writes, and the retry back-off's first and longest delay,
        wall s.

    Attributes
    ----------
    saves : int
        Successful writes.
    failures : int
        Failed writes (each retry that fails counts).
    has_events : bool
        True while :meth:`drain_events` has something to return (a plain attribute: the
        loop thread reads it every tick).
    """

    def __init__(self, path: str | Path, saved: ParamValues | None, *, write: Writer = save_values,
                 min_interval_s: float = MIN_INTERVAL_S, retry_min_s: float = RETRY_MIN_S,
                 retry_max_s: float = RETRY_MAX_S) -> None:
        self.path = Path(path)
        self._write = write
        self._saved = saved
        self._min_interval_s = min_interval_s
        self._retry_min_s = retry_min_s
        self._retry_max_s = retry_max_s
        self._cond = threading.Condition()
        self._latest: ParamValues | None = None  # submitted, not yet written
        self._next_s = 0.0  # monotonic time before which nothing is written
        self._stopping = False
        self._streak = 0  # failures since the last success
        self._last_reason = ""
        self._events: deque[Event] = deque(maxlen=16)
        self.has_events = False
        self.saves = 0
        self.failures = 0
        self._thread = threading.Thread(target=self._run, name="fcu-param-saver", daemon=True)
        self._thread.start()

    # -- the loop thread's side --------------------------------------------------------
    def submit(self, values: ParamValues) -> None:
        """Have ``values`` written soon (the latest submitted wins); returns at once."""
        with self._cond:
            self._latest = values
            self._cond.notify()

    def drain_events(self) -> tuple[Event, ...]:
        """The reports queued since the last drain, oldest first (see the module docstring)."""
        self.has_events = False  # before popping: a report queued meanwhile sets it again
        out: list[Event] = []
        while True:
            try:
                out.append(self._events.popleft())
            except IndexError:
                return tuple(out)

    def close(self, final: ParamValues) -> str | None:
        """Stop the thread, then write ``final`` if it differs from the last values saved.

        Returns
        -------
        str or None
            Why ``final`` could not be saved (the file keeps the last values saved), or
            None if it was saved or did not need to be.
        """
        with self._cond:
            self._stopping = True
            self._cond.notify()
        self._thread.join(CLOSE_TIMEOUT_S)
        if self._thread.is_alive():
            return f"{self.path}: a save still runs after {CLOSE_TIMEOUT_S:g} s; the last changes may be lost"
        if not self._changed(final):
            return None
        try:
            self._write(self.path, final)
        except Exception as exc:  # any failure is the warning; nothing recorded is lost
            self.failures += 1
            return f"{exc}; this run's parameter changes are not saved"
        self._saved = final
        self.saves += 1
        return None

    # -- the saver's thread ------------------------------------------------------------
    def _changed(self, values: ParamValues) -> bool:
        saved = self._saved
        return saved is None or (values is not saved and values.values != saved.values)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._stopping:
                    wait_s = self._next_s - time.monotonic()
                    if self._latest is not None and wait_s <= 0:
                        break
                    self._cond.wait(None if self._latest is None else wait_s)
                if self._stopping:
                    return
                values, self._latest = self._latest, None
            assert values is not None
            if self._changed(values):
                self._save(values)

    def _save(self, values: ParamValues) -> None:
        try:
            self._write(self.path, values)
        except Exception as exc:  # any failure is reported and retried: the loop must not stop
            self._failed(values, exc)
            return
        self._saved = values
        self.saves += 1
        self._next_s = time.monotonic() + self._min_interval_s
        if self._streak:
            self._report(Severity.NOTICE, f"parameters saved again after {self._streak} failed attempt(s)")
            self._streak = 0
            self._last_reason = ""

    def _failed(self, values: ParamValues, exc: Exception) -> None:
        self.failures += 1
        self._streak += 1
        delay = min(self._retry_max_s, self._retry_min_s * 2.0 ** (self._streak - 1))
        self._next_s = time.monotonic() + delay
        with self._cond:
            if self._latest is None:  # nothing newer: retry these
                self._latest = values
        reason = " ".join(str(exc).splitlines()) or type(exc).__name__
        if self._streak & (self._streak - 1) == 0 or reason != self._last_reason:
            self._report(Severity.WARNING, f"parameters not saved ({self._streak} failure(s)): {reason}; "
                                           f"retry in {delay:g} s")
        self._last_reason = reason

    def _report(self, severity: Severity, text: str) -> None:
        logger.log(logging.WARNING if severity <= Severity.WARNING else logging.INFO, "%s", text)
        self._events.append(Event(severity, text))
        self.has_events = True


__all__ = ["MIN_INTERVAL_S", "RETRY_MAX_S", "RETRY_MIN_S", "ParamSaver", "Writer"]
