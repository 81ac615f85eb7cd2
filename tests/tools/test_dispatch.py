"""tools.dispatch: serial and local Dask workers give the same results, in order; errors propagate."""

from __future__ import annotations

import argparse
import contextlib
import math
import operator
import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest

from tests.tools.helpers import default_sigint
from tools import cli, dispatch
from tools.dispatch import DispatchSettings, chunked, run_tasks, settings_from_args

distributed = pytest.importorskip("distributed")


def _parse(*argv: str) -> argparse.Namespace:
    p = cli.Parser(prog="t")
    dispatch.add_dispatch_options(p)
    return p.parse_args(list(argv))


def test_serial_and_two_local_workers_give_the_same_results_in_order() -> None:
    items = [float(i) * 0.37 for i in range(300)]
    seen: list[tuple[int, int]] = []
    serial = run_tasks(math.expm1, items, DispatchSettings(workers=0))
    parallel = run_tasks(math.expm1, items, DispatchSettings(workers=2),
                         progress=lambda done, total: seen.append((done, total)))
    assert serial == [math.expm1(x) for x in items]
    assert parallel == serial
    assert seen[-1] == (300, 300)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen) and len(seen) > 1


def test_an_error_of_a_task_propagates_with_its_type() -> None:
    with pytest.raises(ValueError, match="math domain error"):
        run_tasks(math.sqrt, [4.0, -1.0, 9.0], DispatchSettings(workers=0))
    with pytest.raises(ValueError, match="math domain error"):
        run_tasks(math.sqrt, [4.0, -1.0, 9.0], DispatchSettings(workers=1))


def test_serial_progress_and_no_items() -> None:
    seen: list[tuple[int, int]] = []
    out = run_tasks(partial(operator.mul, 3), [1, 2, 3], DispatchSettings(workers=0),
                    progress=lambda d, n: seen.append((d, n)))
    assert out == [3, 6, 9] and seen == [(1, 3), (2, 3), (3, 3)]
    assert run_tasks(abs, [], DispatchSettings(workers=2)) == []


def test_chunks_keep_order_and_cover_every_item() -> None:
    assert chunked(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]
    assert chunked([], 2) == []


def test_options_and_bad_values() -> None:
    assert settings_from_args(_parse()) == DispatchSettings()
    assert settings_from_args(_parse("--workers", "0")).serial
    s = settings_from_args(_parse("--scheduler", "tcp://scheduler:8786"))
    assert s.scheduler == "tcp://scheduler:8786" and not s.serial
    assert "cluster" in s.describe() and DispatchSettings(workers=2).describe() == "on 2 local workers"
    with pytest.raises(cli.UsageError, match="--workers"):
        settings_from_args(_parse("--workers", "-1"))
    with pytest.raises(cli.UsageError, match="--scheduler"):
        settings_from_args(_parse("--scheduler", "scheduler"))
    with pytest.raises(cli.UsageError, match="not allowed with"):
        _parse("--workers", "2", "--scheduler", "tcp://h:8786")


def test_a_session_runs_several_batches_on_one_cluster() -> None:
    with dispatch.Session(DispatchSettings(workers=2)) as s:
        a = s.run(math.log1p, [0.5, 1.5, 2.5])
        b = s.run(math.log1p, [3.5] * 130)
    assert a == [math.log1p(x) for x in (0.5, 1.5, 2.5)] and b == [math.log1p(3.5)] * 130
    with dispatch.Session(DispatchSettings(workers=0)) as s:
        assert s.run(abs, [-1, 2]) == [1, 2]


@pytest.mark.parametrize("when", ["running", "starting"])
@pytest.mark.parametrize("command", [
    ("tools.campaign", "-n", "40", "--laws", "PD", "--axes", "roll"),
    ("tools.tune", "--all", "--plant", "paper", "--maxiter", "5"),
], ids=["fcu-mc", "fcu-tune"])
def test_ctrl_c_on_local_workers_ends_the_command_quietly(command: tuple[str, ...], when: str,
                                                          tmp_path: Path) -> None:
    """A terminal's Ctrl-C (SIGINT to the whole process group) once the workers run, or the moment
    the first worker process exists (still importing): the command closes them and exits 130 with
    one line, no traceback (neither its own nor a worker's), and no process of the group is left."""
    argv = [sys.executable, "-m", *command, "--workers", "2", "--progress"]
    with subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          start_new_session=True, preexec_fn=default_sigint) as proc:
        try:
            assert proc.stderr is not None
            if when == "running":
                first = proc.stderr.readline()  # the first progress line: the workers are running tasks
                assert first, "no progress line"
            else:
                assert _first_worker(proc.pid, timeout_s=60.0), "no worker process started"
            os.killpg(proc.pid, signal.SIGINT)
            sent = time.monotonic()
            rest = proc.stderr.read()
            rc = proc.wait(timeout=30)
            took = time.monotonic() - sent
            left = _group_alive(proc.pid, wait_s=5.0)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
    prog = "fcu-mc" if command[0] == "tools.campaign" else "fcu-tune"
    assert rc == cli.EXIT_INTERRUPTED, rest
    assert "Traceback" not in rest and rest.rstrip().splitlines()[-1].endswith(f"{prog}: interrupted"), rest
    assert took < 10.0
    assert not left, "a worker outlived the command"


def test_a_ctrl_c_while_sigint_is_held_arrives_as_the_block_ends() -> None:
    """In the main thread the Ctrl-C is held, not lost: KeyboardInterrupt after the block's last line."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # whatever the suite inherited
    finished = False
    try:
        with pytest.raises(KeyboardInterrupt), dispatch.sigint_held():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # long enough for an unheld signal to have interrupted the block
            finished = True
    finally:
        signal.signal(signal.SIGINT, previous)
    assert finished
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, set())  # let through again


def _first_worker(pid: int, timeout_s: float) -> bool:
    """Wait until process ``pid`` has a child started by multiprocessing's spawn (a Dask worker,
    not its resource tracker); True once it has, False after ``timeout_s`` s or if ``pid`` ended."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for stat in Path("/proc").glob("[0-9]*/stat"):
            with contextlib.suppress(OSError, ValueError, IndexError):
                if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:  # its parent's pid
                    if b"spawn_main" in (stat.parent / "cmdline").read_bytes():
                        return True
        if not Path(f"/proc/{pid}").exists():
            return False
        time.sleep(0.002)
    return False


def _group_alive(pgid: int, wait_s: float) -> bool:
    """True if a process of group ``pgid`` is still there after ``wait_s`` s."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return False
        if time.monotonic() > deadline:
            return True
        time.sleep(0.1)


def _worker_settings(_: object) -> dict[str, object]:
    import dask

    return {key: dask.config.get(key) for key in dispatch.WORKER_CONFIG}


def test_local_workers_and_the_compose_cluster_workers_run_with_the_worker_config() -> None:
    import dask
    import yaml

    assert run_tasks(_worker_settings, [0], DispatchSettings(workers=1)) == [dispatch.WORKER_CONFIG]
    compose = yaml.safe_load((Path(__file__).resolve().parents[2] / "docker" / "compose.cluster.yaml")
                             .read_text(encoding="utf-8"))
    env = dict(item.split("=", 1) for item in compose["services"]["worker"]["environment"] if "=" in item)
    collected = dask.config.collect_env({k: v for k, v in env.items() if k.startswith("DASK_")})
    with dask.config.set(collected):
        assert _worker_settings(None) == dispatch.WORKER_CONFIG
