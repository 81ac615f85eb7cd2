"""Where the vehicle's log files go: PX4's layout, ``DIR/YYYY-MM-DD/HH_MM_SS.ulg``.

Each file is named by the UTC wall time it was opened at, in a folder per day, as PX4
names its flight logs (``log/2026-12-24/15_30_22.ulg``). A loop faster than real time
may open several in one second: the later ones get ``_1``, ``_2``, ... before the suffix.
Standard library only, so every layer (and the send process) can name its file.
"""

from __future__ import annotations

import time
from pathlib import Path

#: Suffixes of the logs the vehicle writes: flight logs (ULog) and telemetry logs (tlog).
ULOG_SUFFIX = ".ulg"
TLOG_SUFFIX = ".tlog"


def new_log_path(directory: Path, suffix: str, utc_s: float | None = None) -> Path:
    """A path for a new log under ``directory`` (created with its day folder), not taken yet.

    Parameters
    ----------
    directory : Path
        The log folder (``fcu --log DIR``).
    suffix : str
        :data:`ULOG_SUFFIX` or :data:`TLOG_SUFFIX`.
    utc_s : float, optional
        The wall time to name it by, s since 1970 (default now).

    Raises
    ------
    OSError
        The folders cannot be created.
    """
    stamp = time.gmtime(time.time() if utc_s is None else utc_s)
    day = directory / time.strftime("%Y-%m-%d", stamp)
    day.mkdir(parents=True, exist_ok=True)
    base = time.strftime("%H_%M_%S", stamp)
    path = day / f"{base}{suffix}"
    n = 0
    while path.exists():
        n += 1
        path = day / f"{base}_{n}{suffix}"
    return path


def check_log_dir(directory: Path) -> str | None:
    """Why logs cannot be written under ``directory`` (created if missing), or None if they can."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"cannot create the log folder {directory}: {exc.strerror or exc}"
    if not directory.is_dir():
        return f"the log folder {directory} is not a folder"
    import os

    if not os.access(directory, os.W_OK | os.X_OK):
        return f"the log folder {directory} is not writable"
    return None
