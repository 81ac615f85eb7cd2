"""``fcu --params``: the path checked before flying, saving off the loop and failure-tolerant,
no rewrite of an unchanged file."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

from fcu.emulator import Emulator
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.loop import LoopConfig
from fcu.paramsaver import ParamSaver
from fcu.paramvalues import ParamValues
from plant.airframe import load_airframe
from tools.fcu_main import persist_hook

ROOT = os.geteuid() == 0


def _fcu(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "fcu", *args], capture_output=True, text=True,
                          timeout=60, check=False)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stat(path: Path) -> tuple[int, int, int, bytes]:
    st = path.stat()
    return st.st_ino, st.st_mode, st.st_mtime_ns, path.read_bytes()


def _unreadable(tmp_path: Path) -> str:
    if ROOT:  # root reads any mode: a regular file whose read fails
        return "/proc/self/mem"
    f = tmp_path / "secret.yaml"
    f.write_text("FCU_LAW: 1\n")
    f.chmod(0)
    return str(f)


@pytest.mark.parametrize(("case", "match"), [
    ("missing-dir", "directory /nonexistent/dir does not exist"),
    ("directory", "is a directory"),
    ("unreadable", "cannot read"),
])
def test_a_params_path_no_run_can_use_is_one_line_and_exit_2_before_flying(
        tmp_path: Path, case: str, match: str) -> None:
    path = {"missing-dir": "/nonexistent/dir/x.yaml", "directory": str(tmp_path)}.get(case) \
        or _unreadable(tmp_path)
    started = time.monotonic()
    proc = _fcu("--params", path, "--mavlink", "none", "--duration", "20", "-v")
    assert proc.returncode == 2, proc.stderr
    assert match in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0  # one line
    assert "running" not in proc.stderr and time.monotonic() - started < 15  # never flew


@pytest.mark.parametrize("mode", [0o644, 0o444])
def test_an_unchanged_run_leaves_the_file_untouched(tmp_path: Path, mode: int) -> None:
    f = tmp_path / "params.yaml"
    args = ("--params", str(f), "--duration", "0.3", "--speedup", "max", "--mavlink", "none")
    first = _fcu(*args)
    assert first.returncode == 0 and f.exists(), first.stderr  # no file yet: created at exit
    f.chmod(mode)
    before = _stat(f)
    time.sleep(0.02)  # a rewrite would show in the mtime
    again = _fcu(*args)
    assert again.returncode == 0, again.stderr
    assert "Traceback" not in again.stderr
    assert _stat(f) == before  # same inode, mode, mtime and bytes


@contextlib.contextmanager
def _tiny_tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A 64 KiB tmpfs (root only), unmounted afterwards."""
    where = tmp_path / "tiny"
    where.mkdir()
    if not ROOT or shutil.which("mount") is None or subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)],
            capture_output=True, check=False).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _fill(directory: Path) -> Path:
    filler = directory / "filler"
    with open(filler, "wb", buffering=0) as f, contextlib.suppress(OSError):
        while True:
            f.write(b"\0" * 512)
    return filler


def _statustext(gcs: mavutil.mavfile, needle: str, timeout_s: float) -> mavutil.mavlink.MAVLink_message:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
        if msg is not None and needle in msg.text:
            return msg
    raise AssertionError(f"no STATUSTEXT with {needle!r} within {timeout_s} s")


def _param(gcs: mavutil.mavfile, name: str) -> float:
    gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        msg = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if msg is not None and msg.param_id == name:
            return float(msg.param_value)
    raise AssertionError(f"no PARAM_VALUE {name}")


@pytest.mark.parametrize("case", ["read-only file", "unwritable directory", "full disk"])
def test_a_failing_save_in_flight_is_a_warning_and_the_vehicle_keeps_flying(tmp_path: Path,
                                                                            case: str) -> None:
    with contextlib.ExitStack() as stack:
        filler: Path | None = None
        if case == "read-only file":
            f = tmp_path / "params.yaml"
            assert _fcu("--params", str(f), "--duration", "0.1", "--speedup", "max",
                        "--mavlink", "none").returncode == 0
            f.chmod(0o444)
        elif case == "unwritable directory":
            if ROOT:  # root writes any mode: a directory where no file can be created
                f = Path(f"/proc/fcu-test-{os.getpid()}.yaml")
            else:
                d = tmp_path / "ro"
                d.mkdir(mode=0o555)
                f = d / "params.yaml"
        else:
            tiny = stack.enter_context(_tiny_tmpfs(tmp_path))
            f = tiny / "params.yaml"
            assert _fcu("--params", str(f), "--duration", "0.1", "--speedup", "max",
                        "--mavlink", "none").returncode == 0
            filler = _fill(tiny)
        before = _stat(f) if f.exists() else None
        port = _free_udp_port()
        proc = subprocess.Popen([sys.executable, "-m", "fcu", "--params", str(f), "--mavlink",
                                 f"udpout:127.0.0.1:{port}", "--duration", "120"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
            stack.callback(gcs.close)
            assert gcs.wait_heartbeat(timeout=15)
            gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 4.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
            warning = _statustext(gcs, "parameters not saved", 10)
            assert warning.severity == mavutil.mavlink.MAV_SEVERITY_WARNING
            time.sleep(1.0)  # a retry or two fail too: still flying and answering
            assert proc.poll() is None
            assert _param(gcs, "MIS_TAKEOFF_ALT") == pytest.approx(4.0)
            if before is not None:
                assert _stat(f) == before  # nothing recorded is lost, the file is not replaced
            if filler is not None:  # room again: the next retry saves
                filler.unlink()
                _statustext(gcs, "parameters saved again", 15)
                assert yaml.safe_load(f.read_text())["MIS_TAKEOFF_ALT"] == 4.0
        finally:
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err  # the run was fine; the save failures were warnings
    assert "Traceback" not in err and "parameters not saved" in err
    if filler is None:  # the final save fails too: one warning line, the file as it was
        assert [line for line in err.splitlines() if line.startswith("fcu: warning:")] != []
        assert (_stat(f) == before) if before is not None else not f.exists()


def test_saving_never_runs_on_the_loop_thread() -> None:
    firmware = Firmware(ParamValues.from_gains(load_gain_set("paper"), load_airframe()), "paper")
    held, entered = threading.Event(), threading.Event()
    threads: list[int] = []

    def write(path: Path, values: ParamValues) -> None:
        threads.append(threading.get_ident())
        entered.set()
        held.wait(30)

    saver = ParamSaver("/unused/p.yaml", firmware.params, write=write)
    hook = persist_hook(firmware, saver)
    ticks = iter(range(1 << 30))

    def on_tick() -> None:
        if next(ticks) == 100:
            assert firmware.set_param("MIS_TAKEOFF_ALT", 3.0).accepted
        hook()

    emu = Emulator(firmware, LoopConfig(rate_hz=1000.0, speedup=None, duration_s=1.0))
    stats = emu.run(on_tick=on_tick)  # a write blocked on the saver's thread never holds the loop
    assert stats.ticks == 1000 and entered.wait(10)
    assert threads and threading.get_ident() not in threads
    held.set()
    assert saver.close(firmware.params) is None
