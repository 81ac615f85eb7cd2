"""Real MAVLink clients (MAVProxy, MAVSDK, QGroundControl's sequence) against the emulator over loopback UDP.

The ``emulator`` fixture starts ``python -m fcu`` as a subprocess whose links send to
free loopback ports (``--mavlink udpout:127.0.0.1:PORT``, one per client), so each
client listens with ``udpin:127.0.0.1:PORT`` and the emulator replies to whoever
talks to it. The process runs in real time (clients' own timeouts assume wall time),
logs its firmware events (``-v``) to a file that failing assertions quote, and is
stopped (SIGINT, then SIGKILL) by the fixture's finalizer whatever the test did.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
#: How long the emulator has to stop after SIGINT before it is killed, s.
STOP_TIMEOUT_S = 10.0


def free_udp_ports(n: int) -> list[int]:
    """``n`` distinct loopback UDP ports that were free a moment ago."""
    with ExitStack() as stack:
        socks = [stack.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) for _ in range(n)]
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in socks]


@dataclass
class EmulatorProcess:
    """A running ``python -m fcu``: its process, the ports its links send to, its log."""

    proc: subprocess.Popen[bytes]
    ports: list[int]
    log_path: Path

    def log(self) -> str:
        """Everything the emulator wrote so far (stdout and stderr, firmware events with ``-v``)."""
        return self.log_path.read_text(errors="replace")

    def wait_log(self, text: str, timeout_s: float) -> bool:
        """Whether ``text`` appears in the log within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.log():
                return True
            time.sleep(0.05)
        return text in self.log()

    def assert_healthy(self) -> None:
        """Still running and no traceback in the log."""
        assert self.proc.poll() is None, f"emulator exited with {self.proc.returncode}:\n{self.log()}"
        assert "Traceback" not in self.log(), self.log()


StartEmulator = Callable[..., EmulatorProcess]


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[StartEmulator]:
    """Factory: ``emulator(plant="paper", links=1, *extra_args)`` starts one emulator process."""
    started: list[EmulatorProcess] = []

    def start(plant: str = "paper", links: int = 1, *extra: str) -> EmulatorProcess:
        ports = free_udp_ports(links)
        log_path = tmp_path / f"fcu-{len(started)}.log"
        args = [sys.executable, "-m", "fcu", "--plant", plant, "-v", *extra]
        for port in ports:
            args += ["--mavlink", f"udpout:127.0.0.1:{port}"]
        with log_path.open("wb") as log:
            proc = subprocess.Popen(args, cwd=REPO, stdin=subprocess.DEVNULL, stdout=log,
                                    stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        emu = EmulatorProcess(proc, ports, log_path)
        started.append(emu)
        return emu

    yield start
    for emu in started:
        if emu.proc.poll() is None:
            emu.proc.send_signal(signal.SIGINT)
            try:
                emu.proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                emu.proc.kill()
                emu.proc.wait(timeout=STOP_TIMEOUT_S)
