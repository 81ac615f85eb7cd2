"""The parameter file: parameter values read from and written to YAML (``fcu --params FILE``).

:func:`load_values` applies a file to some values, all or nothing, and lists every
problem if it refuses; :func:`save_values` writes every value atomically (a crash
leaves the old file or the new one, never a torn one), one commented line per
parameter in table order::

    FCU_LAW: 5  # active control law on every axis Values: 0 (PID), 1 (PD), ...
    MIS_TAKEOFF_ALT: 2.5  # [m] takeoff altitude above the takeoff point

A file whose mode has no write permission (``chmod a-w``) is the user's way of fixing
the parameters: :func:`save_values` refuses to replace it (even for root, whom the
rename would not stop). :func:`check_path` refuses, before anything starts, a path
that no run could use (no such directory, a directory, not a regular file).
:func:`save_values` formats each value itself (as PyYAML's ``safe_dump`` does, a
hundredth of its time) because it runs beside the 1 kHz loop
(:mod:`fcu.paramsaver`), whose thread waits for the interpreter while it formats.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> from fcu.gains import load_gain_set
>>> from plant.airframe import load_airframe
>>> values = ParamValues.from_gains(load_gain_set("paper"), load_airframe()).with_value("FCU_LAW", 1)
>>> with tempfile.TemporaryDirectory() as d:
...     save_values(Path(d) / "p.yaml", values)
...     again = load_values(Path(d) / "p.yaml", ParamValues.defaults(values.table))
>>> again == values
True
"""

from __future__ import annotations

import logging
import math
import os
import stat
from pathlib import Path

import yaml

from fcu.atomicfile import write_atomic
from fcu.paramvalues import ParamValues
from plant.errors import ConfigError

logger = logging.getLogger(__name__)


def load_values(path: str | Path, values: ParamValues) -> ParamValues:
    """``values`` with a YAML file mapping parameter names to values applied, all or nothing.

    Every entry is validated as :meth:`fcu.paramvalues.ParamValues.with_value` would
    (and the airframe values together); names missing from the file keep their values.
    An empty file is an empty mapping.

    Parameters
    ----------
    path : str or Path
        The file (as written by :func:`save_values`).
    values : ParamValues
        The values the file's entries replace.

    Returns
    -------
    ParamValues
        The new values (``values`` itself if the file changes none;
        :meth:`~fcu.paramvalues.ParamValues.changed_since` lists what it changed).

    Raises
    ------
    ConfigError
        If the file cannot be read or parsed, or lists every problem
        (``FILE:NAME: reason``, one per line) if any entry is unknown or invalid.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of parameter names to values, "
                          f"got {type(data).__name__}")
    table = values.table
    problems: list[str] = []
    new: dict[str, float | int] = {}
    for key, value in data.items():
        if not isinstance(key, str) or key not in table:
            problems.append(f"{p}:{table.unknown(key)}")
            continue
        try:
            new[key] = table.spec(key).check(value)
        except ConfigError as exc:
            problems.append(f"{p}:{exc}")
    loaded = values
    if not problems:
        try:
            loaded = values.with_values(new)
        except ConfigError as exc:
            problems.append(f"{p}:{exc}")
    if problems:
        raise ConfigError(f"{p}: {len(problems)} invalid parameter(s), nothing applied:\n"
                          + "\n".join(problems))
    logger.info("%s: loaded %d parameter(s), %d changed", p, len(new), len(loaded.changed_since(values)))
    return loaded


def check_path(path: str | Path) -> bool:
    """Refuse a parameter file path that no run could use; say whether the file exists.

    Checked before anything starts, so a bad ``--params`` is one line and exit 2
    instead of a failed save in flight. A missing file in an existing directory is
    fine (the first save creates it); whether it can be written is only known by
    writing (a full disk, a read-only mount), so that is the saver's to report.

    Parameters
    ----------
    path : str or Path
        The parameter file.

    Returns
    -------
    bool
        True if the file exists (and is a regular file, to be loaded).

    Raises
    ------
    ConfigError
        With the one-line reason: the directory does not exist or is not a
        directory, the path is a directory or not a regular file.
    """
    p = Path(path)
    parent = p.parent
    if p.is_dir():
        raise ConfigError(f"{p}: is a directory, not a parameter file")
    if not parent.exists():
        raise ConfigError(f"{p}: directory {parent} does not exist")
    if not parent.is_dir():
        raise ConfigError(f"{p}: {parent} is not a directory")
    if p.exists() and not p.is_file():
        raise ConfigError(f"{p}: not a regular file")
    return p.exists()


def unwritable(path: str | Path) -> str | None:
    """Why saving to ``path`` will fail, if that can be told without writing (else None).

    A read-only file (no write permission bit, see the module docstring) or a directory
    this process may not write to. A full disk or a read-only mount only shows when
    writing (:func:`save_values` raises then).
    """
    p = Path(path)
    try:
        if p.exists() and (reason := _read_only(p, stat.S_IMODE(p.stat().st_mode))):
            return reason
        if not os.access(p.parent, os.W_OK | os.X_OK):
            return f"{p}: directory {p.parent} is not writable"
    except OSError as exc:
        return f"{p}: {exc.strerror or exc}"
    return None


def _read_only(p: Path, mode: int) -> str | None:
    """Why the existing file ``p`` with permission bits ``mode`` is read-only (the module
    docstring's rule: no write bit, or this process may not write it), else None."""
    if not mode & 0o222 or not os.access(p, os.W_OK):
        return f"{p}: read-only file (mode {mode:04o})"
    return None


def format_values(values: ParamValues) -> str:
    """The parameter file's text for ``values`` (see the module docstring)."""
    lines = ["# FCU parameters (fcu.paramfile), written by fcu; load with --params.\n"]
    for s, value in zip(values.table, values.values, strict=True):
        unit = f"[{s.unit}] " if s.unit else ""
        choices = f" Values: {s.values_text()}." if s.values else ""
        lines.append(f"{s.name}: {_scalar(value)}  # {unit}{s.description}{choices}\n")
    return "".join(lines)


def _scalar(value: float | int) -> str:
    """``value`` as PyYAML's ``safe_dump`` writes it (YAML 1.1: a float needs a dot, so
    ``1e-09`` is ``1.0e-09``); values are finite (:class:`ParamValues` checks)."""
    if type(value) is int:
        return str(value)
    text = repr(float(value)).lower()
    if not math.isfinite(value):
        return yaml.safe_dump(value).split("\n", 1)[0]
    if "." not in text and "e" in text:
        text = text.replace("e", ".0e", 1)
    return text


def save_values(path: str | Path, values: ParamValues) -> None:
    """Write every value to a YAML file, atomically, in table order.

    The file is written to a temporary file in the same directory, flushed and
    fsynced, then renamed over ``path`` (``os.replace``): a crash or error leaves
    either the old file or the new one, never a torn one. Each line is
    ``NAME: value  # [unit] description`` (and the allowed values of an enumerated
    parameter); values are plain YAML ints and floats. An existing file keeps its
    permissions; a read-only one (see :func:`unwritable`) is never replaced.

    Raises
    ------
    ConfigError
        If the file cannot be written (the old file is left as it was).
    """
    p = Path(path)
    text = format_values(values)
    try:
        exists = p.exists()
        mode = stat.S_IMODE(p.stat().st_mode) if exists else 0o644
        if exists and (reason := _read_only(p, mode)):
            raise ConfigError(f"{reason}: not replaced")
        write_atomic(p, text.encode("utf-8"), mode)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot write: {exc.strerror or exc}") from exc
    logger.info("%s: saved %d parameters", p, len(values.values))


__all__ = ["check_path", "format_values", "load_values", "save_values", "unwritable"]
