"""``python -m fcu``: the entry shim of the ``fcu`` command.

Its only job is to call the composition root, :func:`tools.fcu_main.main`, which sits
above both the firmware and the MAVLink bridge. This is the one import in ``fcu`` that
runs up the layers (the import contract in ``pyproject.toml`` allows exactly it).
"""

from __future__ import annotations

from tools.fcu_main import main

__all__ = ["main"]

if __name__ == "__main__":
    raise SystemExit(main())
