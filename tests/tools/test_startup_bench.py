"""``bench/bench_startup.py`` in its quickest form: one run prints every start-up figure next to
the baseline (the figures themselves are the bench's to judge, not a unit test's)."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_one_run_prints_every_figure_against_python_c_pass() -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_startup.py"), "--repeats", "1"],
                          capture_output=True, text=True, timeout=300, check=False, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert re.match(r"start-up, 1 run\(s\) each \(baseline: python -c pass, best \d+ ms", lines[0]), lines[0]
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    labels = [line for line in lines[1:] if not line.startswith("  ")]
    helped = {name for label in labels if label.endswith(" --help") for name in label[:-7].split(" / ")}
    assert helped == set(scripts)  # every console script, aliases under one figure
    assert [label for label in labels if not label.endswith(" --help")] == [
        "fcu --plant paper: first HEARTBEAT", "fcu --plant nonlinear: first HEARTBEAT",
        "stepcmd --spawn: first HEARTBEAT"]
    figures = [line for line in lines[1:] if line.startswith("  ")]
    assert len(figures) == len(labels)
    for line in figures:
        assert re.search(r"this checkout +best +\d+ ms +median +\d+ ms +\( *[\d.]+x / +[\d.]+x baseline; "
                         r"target \d+ ms\)$", line), line
