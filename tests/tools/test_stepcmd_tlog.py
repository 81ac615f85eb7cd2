"""``stepcmd --tlog FILE``: the ground side's telemetry log, read back with pymavlink."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

from mavlink_bridge.tlog import SENT_LINK
from tests.mavlink_bridge.helpers import read_tlog

ROOT = Path(__file__).resolve().parents[2]
MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"


def _run(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "tools" / "stepcmd"), *args], capture_output=True,
                          text=True, timeout=timeout, check=False, cwd=ROOT)


def test_stepcmd_tlog_records_what_it_sent_and_received(tmp_path: Path) -> None:
    path = tmp_path / "ground.tlog"
    path.write_bytes(b"old contents")  # replaced
    proc = _run("--axis", "roll", "--tlog", str(path), "--spawn", "--speedup", "max")
    assert proc.returncode == 0, proc.stderr
    msgs = read_tlog(path)
    sent = Counter(m.get_type() for m in msgs if m._link == SENT_LINK)
    received = Counter(m.get_type() for m in msgs if m._link != SENT_LINK)
    assert {"HEARTBEAT", "COMMAND_LONG", "PARAM_SET", "SET_ATTITUDE_TARGET"} <= set(sent)
    assert {"HEARTBEAT", "ATTITUDE", "COMMAND_ACK", "PARAM_VALUE", "LOG_DATA"} <= set(received)
    assert all(m.get_srcSystem() == 255 for m in msgs if m._link == SENT_LINK)
    assert all(m.get_srcSystem() == 1 for m in msgs if m._link != SENT_LINK)
    # Every command sent has its ACK after it, in the file's order.
    commands = [(i, m.command) for i, m in enumerate(msgs) if m.get_type() == "COMMAND_LONG"]
    acks = [(i, m.command, m.result) for i, m in enumerate(msgs) if m.get_type() == "COMMAND_ACK"]
    for i, command in commands:
        assert any(j > i and c == command and r == mav.MAV_RESULT_ACCEPTED for j, c, r in acks), command
    # The step is in it: the roll setpoint stepped by 10 degrees, and the vehicle followed.
    rolls = [m.roll for m in msgs if m.get_type() == "ATTITUDE"]
    assert max(rolls) > 0.15
    stamps = [m._timestamp for m in msgs]
    assert stamps == sorted(stamps)
    out = subprocess.run([sys.executable, str(MAVLOGDUMP), "--types", "COMMAND_ACK", str(path)],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.count("COMMAND_ACK") == len(acks) > 0


def test_a_bad_tlog_path_is_one_line_and_exit_2_before_spawning(tmp_path: Path) -> None:
    proc = _run("--axis", "roll", "--tlog", str(tmp_path / "no" / "such.tlog"), "--spawn", "--speedup", "max",
                timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "--tlog" in proc.stderr and "does not exist" in proc.stderr
    assert "spawning" not in proc.stderr


def test_help_documents_tlog() -> None:
    out = _run("--help", timeout=60).stdout
    assert "--tlog FILE" in out and "mavlogdump.py" in out
