"""Atomic file replacement: a crash or an error leaves the old file or the new one, never a torn one.

:func:`write_atomic` writes to a temporary file in the same directory, flushes and
fsyncs it, gives it its mode, renames it over the target (``os.replace``) and fsyncs the
directory so that the rename itself survives a power loss. The parameter file
(:mod:`fcu.paramfile`) and the signing key and state (``mavlink_bridge.signing``) are
written with it. Standard library only: the MAVLink bridge imports it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


def write_atomic(path: Path, data: bytes, mode: int) -> None:
    """Replace ``path`` by a file holding ``data`` with permission bits ``mode``, atomically.

    Parameters
    ----------
    path : Path
        The file to write; its directory must exist.
    data : bytes
        The whole new content.
    mode : int
        Permission bits of the new file (for example ``0o644``, or ``0o600`` for a secret).

    Raises
    ------
    OSError
        The file could not be written; ``path`` is as it was and no temporary file is left.
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(directory: Path) -> None:
    """Make a rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


__all__ = ["write_atomic"]
