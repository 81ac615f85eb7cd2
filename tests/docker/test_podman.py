"""The container image grades a step and runs a campaign on a Dask cluster, for real.

``.ci/podman_grade`` installs Podman from apt, builds the debootstrap base image when it is
not cached, downloads the wheels, builds ``docker/Dockerfile`` offline, runs
``docker/compose.yaml`` (emulator + ``stepcmd --junit``) with podman-compose, then, with the
same image, ``docker/compose.cluster.yaml`` (a Dask scheduler, two workers and an ``fcu-mc
--scheduler`` client) and cleans up. The script runs once for both tests (a module fixture).
That takes minutes (about 5 on a fresh machine, 3.5 with the base image cached) and needs root
and the package registries, so it runs only with ``FCU_PODMAN_TESTS=1``; the normal test run
skips it at once and only checks that the compose file's campaign is one ``fcu-mc`` accepts.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / ".ci" / "podman_grade"
CLUSTER_COMPOSE = ROOT / "docker" / "compose.cluster.yaml"
#: Keys of fcu-mc's JSON report that say where and how fast it ran (the rest is the campaign).
RUN_KEYS = frozenset({"run"})
#: What the module's one run of the script gives: exit code, log, report folder.
PodmanRun = tuple[int, str, Path]
#: Wall-clock bound for the whole script; each of its steps has its own, smaller bound.
TIMEOUT_S = float(os.environ.get("FCU_PODMAN_TIMEOUT_S", "2400"))
#: After a timeout: time the script gets to clean up (SIGTERM runs its trap) before SIGKILL.
CLEANUP_S = 240.0


def _skip_reason() -> str | None:
    if os.environ.get("FCU_PODMAN_TESTS") != "1":
        have = "podman is installed" if shutil.which("podman") else "podman is not installed"
        return (f"container test: set FCU_PODMAN_TESTS=1 to build the image, grade a step and run a cluster "
                f"campaign ({have}; minutes)")
    if not sys.platform.startswith("linux") or os.geteuid() != 0:
        return ".ci/podman_grade needs root on Linux (apt-get, debootstrap, rootful podman)"
    if shutil.which("podman") is None and shutil.which("apt-get") is None:
        return "podman is not installed and there is no apt-get to install it"
    return None


#: The two tests that build and run the containers (the argument check below always runs).
needs_podman = pytest.mark.skipif(_skip_reason() is not None, reason=_skip_reason() or "")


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


@pytest.fixture(scope="module")
def podman_run(tmp_path_factory: pytest.TempPathFactory) -> PodmanRun:
    """The script's exit code, log and report folder (the grading's; the campaign's in cluster/)."""
    out_dir = tmp_path_factory.mktemp("podman") / "out"
    env = {**os.environ, "FCU_OUT": str(out_dir)}
    code, log = _run_bounded([str(SCRIPT)], env, TIMEOUT_S)
    print(log)  # the script's step-by-step timings (shown with -s or -rP)
    return code, log, out_dir


def _step_exit(log: str, step: str) -> int | None:
    """The exit code the script logged for ``step`` ("grade: exit 0, 12 s"), None if not logged."""
    found = re.findall(rf"\] {step}: exit (\d+),", log)
    return int(found[-1]) if found else None


@needs_podman
def test_podman_grade_builds_runs_and_writes_a_passing_junit_report(podman_run: PodmanRun) -> None:
    # Given the image built and the compose grading run under Podman
    code, log, out_dir = podman_run

    # Then the grading passed, and its JUnit report parses and records one passing step
    assert _step_exit(log, "grade") == 0, f"{SCRIPT.name} exited {code}:\n{log[-6000:]}"
    junit = out_dir / "junit.xml"
    assert junit.is_file(), f"no {junit}:\n{log[-3000:]}"
    suite = ET.parse(junit).getroot()
    assert suite.tag == "testsuite"
    cases = suite.findall("testcase")
    assert len(cases) == 1 and cases[0].get("classname") == "stepcmd.roll"
    assert suite.get("failures") == "0" and cases[0].find("failure") is None
    assert (out_dir / "step.json").is_file() and (out_dir / "step.png").is_file()


def _cluster_campaign_argv(out_dir: Path) -> list[str]:
    """The client's fcu-mc arguments in docker/compose.cluster.yaml, run here serially instead:
    ``--scheduler=...`` becomes ``--workers=0`` and the container's /out/ is ``out_dir``."""
    command = yaml.safe_load(CLUSTER_COMPOSE.read_text())["services"]["campaign"]["command"]
    assert any(a.startswith("--scheduler=tcp://scheduler:") for a in command)
    return ["--workers=0" if a.startswith("--scheduler=") else a.replace("/out/", f"{out_dir}/")
            for a in command]


def _results(report: dict[str, Any]) -> dict[str, Any]:
    """The campaign's results in its JSON report: everything but where and how fast it ran."""
    return {k: v for k, v in report.items() if k not in RUN_KEYS}


@needs_podman
def test_the_cluster_campaign_runs_across_containers_and_equals_the_serial_campaign(
        podman_run: PodmanRun, tmp_path: Path) -> None:
    from tools import campaign

    # Given the campaign of docker/compose.cluster.yaml run on its scheduler and two worker containers
    code, log, out_dir = podman_run
    assert _step_exit(log, "cluster") == 0, f"{SCRIPT.name} exited {code}:\n{log[-6000:]}"
    assert code == 0
    assert "cluster: 2 workers joined" in log
    cluster_json = out_dir / "cluster" / "campaign.json"
    assert cluster_json.is_file(), f"no {cluster_json}:\n{log[-3000:]}"
    on_cluster = json.loads(cluster_json.read_text())

    # When the same campaign (same arguments, same seed) runs serially in this process
    argv = _cluster_campaign_argv(tmp_path)
    assert campaign.main(argv) == 0
    serial = json.loads((tmp_path / "campaign.json").read_text())

    # Then the two reports hold the same results, bit for bit (floats survive JSON exactly),
    # and the same Markdown report
    assert on_cluster["run"]["where"] == "on the cluster at tcp://scheduler:8786"
    assert serial["run"]["where"] == "serially"
    assert _results(on_cluster) == _results(serial)
    assert serial["campaign"]["flights"] == len(serial["flights"]) > 0
    assert (out_dir / "cluster" / "campaign.md").read_text() == (tmp_path / "campaign.md").read_text()


def test_the_cluster_campaign_arguments_are_fcu_mc_options(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """Without Podman: the compose file's campaign is one fcu-mc accepts (no vehicle drawn here)."""
    from tools import campaign

    # Given the client's arguments of docker/compose.cluster.yaml, serially and with no draws
    argv = [*_cluster_campaign_argv(tmp_path), "--draws=0"]

    # When fcu-mc parses and runs them
    code = campaign.main(argv)

    # Then it accepts every option and writes its reports where the compose file asks
    assert code == 0, capsys.readouterr().err
    assert json.loads((tmp_path / "campaign.json").read_text())["campaign"]["seed"] >= 0
    assert (tmp_path / "campaign.md").is_file()
