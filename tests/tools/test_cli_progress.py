"""Progress of the long runs: "k of N", elapsed and ETA on stderr (:func:`tools.cli.progress_line`,
:func:`tools.dispatch.progress_lines`), shown on a terminal or with --progress, never with --quiet."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from fcu.gains import load_gain_set
from tools import cli
from tools import robustness as rb

ROOT = Path(__file__).resolve().parents[2]
LINE = re.compile(r"^flights (\d+) of (\d+); elapsed \d+s, ETA (\d+s|\?)$")


def test_robustness_reports_flights_done_with_elapsed_and_eta() -> None:
    lines: list[str] = []
    rb.robustness(load_gain_set("paper"), rate_hz=100.0, cases=rb.CASES[:2], report=lines.append)
    matches = [LINE.match(line) for line in lines]
    assert lines and all(matches), lines
    done = [int(m.group(1)) for m in matches if m]
    assert done == sorted(done) and done[0] >= 1 and lines[-1].startswith("flights 48 of 48; ")


def test_robustness_progress_goes_to_stderr_and_quiet_drops_it(capsys: pytest.CaptureFixture[str]) -> None:
    """The table stays on stdout; stderr gets the lines with --progress (it is not a terminal
    here: without it, as with --quiet, none)."""
    assert rb.main(["--gains", "paper", "--rate", "100", "--workers", "0", "--progress"]) == 0
    out, err = capsys.readouterr()
    assert "Runs meeting the §4 specification" in out and "flights" not in out
    lines = err.splitlines()
    assert lines and all(map(LINE.match, lines)) and lines[-1].startswith("flights 144 of 144; "), err
    assert rb.main(["--gains", "paper", "--rate", "100", "--workers", "0"]) == 0
    assert capsys.readouterr().err == ""
    assert rb.main(["--gains", "paper", "--rate", "100", "--workers", "0", "--quiet"]) == 0
    quiet_out, quiet_err = capsys.readouterr()
    assert quiet_out == out and quiet_err == ""


def test_progress_is_one_flushed_line_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    cli.progress(cli.progress_line("entry", 1, 4, "PD roll", "feasible", 10.0))
    assert capsys.readouterr() == ("", "entry 1 of 4 (PD roll): feasible; elapsed 10s, ETA 30s\n")


@pytest.mark.parametrize("module", ["tools.stepcmd", "tools.tune", "tools.robustness", "tools.campaign"])
def test_every_long_run_offers_quiet_and_progress(module: str) -> None:
    proc = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True,
                          timeout=60, check=False, cwd=ROOT)
    assert proc.returncode == 0 and "--quiet" in proc.stdout and "--progress" in proc.stdout


def test_progress_shows_on_a_terminal_unless_quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    import argparse

    p = argparse.ArgumentParser()
    cli.add_progress_options(p, "k of N")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert cli.progress_reporter(p.parse_args([])) is cli.progress
    assert cli.progress_reporter(p.parse_args(["--quiet"])) is None
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert cli.progress_reporter(p.parse_args([])) is None
    assert cli.progress_reporter(p.parse_args(["--progress"])) is cli.progress
    with pytest.raises(SystemExit):  # one or the other
        p.parse_args(["--quiet", "--progress"])
