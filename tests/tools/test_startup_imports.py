"""What each command loads to answer ``--help`` (docs/architecture.md, "Start-up and imports"):
the heavy libraries come only once the arguments are checked. Structural, not timed: the
times are ``bench/bench_startup.py``'s."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "scipy", "control", "matplotlib", "pymavlink", "pyulog", "yaml", "dask", "distributed")
#: What each console script's module may have loaded after ``--help``, beyond the standard library.
ALLOWED: dict[str, set[str]] = {
    "tools.fcu_main": {"pymavlink"},  # the bridge's dialect; the firmware (numpy, SciPy) loads in build
    "tools.stepcmd": set(),
    "tools.logplot": set(),
    "tools.tune": {"numpy", "yaml"},  # the optimiser computes with numpy throughout; SciPy deferred
    "tools.paper_tables": {"numpy", "yaml"},  # the tables' grading; the flights (SciPy) deferred
    "tools.robustness": {"numpy", "yaml"},
    "tools.campaign": {"numpy", "yaml"},  # as tools.robustness, whose cases it draws; Dask only to run
}

_PROBE = """
import contextlib, io, sys
from {module} import {function}
with contextlib.redirect_stdout(io.StringIO()):
    try:
        {function}(["--help"])
    except SystemExit:
        pass
print(",".join(m for m in {heavy!r} if m in sys.modules))
"""


def _loaded(module: str, function: str = "main") -> set[str]:
    code = _PROBE.format(module=module, function=function, heavy=HEAVY)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          check=False, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return set(filter(None, proc.stdout.strip().split(",")))


def test_every_console_script_is_covered() -> None:
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    assert {target.split(":")[0] for target in scripts.values()} <= ALLOWED.keys()


@pytest.mark.parametrize(("module", "allowed"), sorted(ALLOWED.items()))
def test_help_loads_no_heavy_library_it_does_not_need(module: str, allowed: set[str]) -> None:
    assert _loaded(module) <= allowed
