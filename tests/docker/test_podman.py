"""The container image grades a step with no hardware, run for real.

``.ci/podman_grade`` installs Podman from apt, builds the debootstrap base image when it is
not cached, downloads the wheels, builds ``docker/Dockerfile`` offline, runs
``docker/compose.yaml`` (emulator + ``stepcmd --junit``) with podman-compose and cleans up.
That takes minutes (about 5 on a fresh machine, 2 with the base image cached) and needs root
and the package registries, so it runs only with ``FCU_PODMAN_TESTS=1``; the normal test run
skips it at once.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / ".ci" / "podman_grade"
#: Wall-clock bound for the whole script; each of its steps has its own, smaller bound.
TIMEOUT_S = float(os.environ.get("FCU_PODMAN_TIMEOUT_S", "2400"))
#: After a timeout: time the script gets to clean up (SIGTERM runs its trap) before SIGKILL.
CLEANUP_S = 240.0


def _skip_reason() -> str | None:
    if os.environ.get("FCU_PODMAN_TESTS") != "1":
        have = "podman is installed" if shutil.which("podman") else "podman is not installed"
        return f"container test: set FCU_PODMAN_TESTS=1 to build the image and grade a step ({have}; minutes)"
    if not sys.platform.startswith("linux") or os.geteuid() != 0:
        return ".ci/podman_grade needs root on Linux (apt-get, debootstrap, rootful podman)"
    if shutil.which("podman") is None and shutil.which("apt-get") is None:
        return "podman is not installed and there is no apt-get to install it"
    return None


pytestmark = pytest.mark.skipif(_skip_reason() is not None, reason=_skip_reason() or "")


def _run_bounded(cmd: list[str], env: dict[str, str], timeout_s: float) -> tuple[int, str]:
    """Run ``cmd`` in its own session; on timeout SIGTERM the session (the script's clean-up trap
    runs once its current step has stopped), then SIGKILL."""
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            out, _ = proc.communicate(timeout=CLEANUP_S)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        tail = out.decode(errors="replace")[-6000:]
        pytest.fail(f"{SCRIPT.name} did not finish in {timeout_s:g} s:\n{tail}")
    return proc.returncode, out.decode(errors="replace")


def test_podman_grade_builds_runs_and_writes_a_passing_junit_report(tmp_path: Path) -> None:
    # Given the repository and a fresh report folder
    out_dir = tmp_path / "out"
    env = {**os.environ, "FCU_OUT": str(out_dir)}

    # When the image is built and the compose grading runs under Podman
    code, log = _run_bounded([str(SCRIPT)], env, TIMEOUT_S)
    print(log)  # the script's step-by-step timings (shown with -s or -rP)

    # Then the grading passed, and its JUnit report parses and records one passing step
    assert code == 0, f"{SCRIPT.name} exited {code}:\n{log[-6000:]}"
    junit = out_dir / "junit.xml"
    assert junit.is_file(), f"no {junit}:\n{log[-3000:]}"
    suite = ET.parse(junit).getroot()
    assert suite.tag == "testsuite"
    cases = suite.findall("testcase")
    assert len(cases) == 1 and cases[0].get("classname") == "stepcmd.roll"
    assert suite.get("failures") == "0" and cases[0].find("failure") is None
    assert (out_dir / "step.json").is_file() and (out_dir / "step.png").is_file()
