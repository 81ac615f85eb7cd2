"""Compile the quadcopter's written-out step (``plant/quadstep.py``) with mypyc, in place.

Usage::

    python bench/build_kernel.py [--remove]

Builds the C extension of :mod:`plant.quadstep` (mypyc, from the ``lint`` extra's mypy, and a
C compiler) in a temporary directory and copies it beside its source in ``plant/``, where
Python imports it instead of the source: the offline rig and the emulator then step the
nonlinear plant on C doubles, with the same results to the last bit
(``tests/plant/test_quadcopter.py`` holds the imported step to its source; run it after a
build). Nothing needs it; ``bench/bench_rig.py`` prints which step ran. ``--remove`` deletes
a built extension (rebuild it after changing ``plant/quadstep.py``: Python would go on
importing the old one). On a failure, one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

PLANT = Path(__file__).resolve().parents[1] / "plant"
SOURCE = PLANT / "quadstep.py"


def built() -> list[Path]:
    """The extension files of :mod:`plant.quadstep` in ``plant/`` (none: the source is imported)."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    return sorted(p for p in PLANT.glob(f"quadstep*{suffix}"))


def build() -> list[Path]:
    """Compile :data:`SOURCE` and copy the extension into ``plant/``; return the files copied.

    mypyc runs in a temporary directory (it would read the project's ``pyproject.toml`` in
    the repository root); its log is shown only if it fails.
    """
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "plant").mkdir()  # where mypyc's in-place build copies the package's files
        # No fused multiply-add (GCC contracts a*b + c into one where the target has it, as
        # -march=native may): each operation rounded on its own, as Python rounds it.
        env = {**os.environ, "CFLAGS": f"{os.environ.get('CFLAGS', '')} -ffp-contract=off".strip()}
        done = subprocess.run([sys.executable, "-m", "mypyc", str(SOURCE)], cwd=tmp, capture_output=True,
                              text=True, check=False, env=env)
        made = sorted((Path(tmp) / "plant").glob("quadstep*"))
        if done.returncode != 0 or not made:
            log = (done.stdout + done.stderr)[-2000:]
            raise RuntimeError(f"mypyc failed (exit {done.returncode}): {log}")
        for old in built():
            old.unlink()
        for f in made:
            shutil.copy2(f, PLANT / f.name)
        return [PLANT / f.name for f in made]


def main(argv: list[str] | None = None) -> int:
    """Entry point: build (or ``--remove``) the extension; 0, or 2 with one line on stderr."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--remove", action="store_true", help="delete the built extension instead")
    args = ap.parse_args(argv)
    if args.remove:
        for f in built():
            f.unlink()
            print(f"removed {f}")
        return 0
    try:
        files = build()
    except (OSError, RuntimeError) as exc:
        print(f"build_kernel: {' '.join(str(exc).split())[:400]}", file=sys.stderr)
        return 2
    for f in files:
        print(f"built {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
