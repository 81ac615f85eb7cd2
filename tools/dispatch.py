"""Where the tools' independent tasks run: in this process, on local worker processes, or on a cluster.

The one module that knows Dask (``dask.distributed``, the ``dask`` extra). A command that
has many independent tasks (the flights of a campaign, the tuner's entries and
multi-starts) adds :func:`add_dispatch_options` to its parser, turns the parsed
arguments into :class:`DispatchSettings` with :func:`settings_from_args` and runs its
tasks with :func:`run_tasks`:

* ``--workers 0``: serially, in this process (no Dask needed);
* ``--workers N``: on ``N`` local worker processes (one thread each) of a cluster started
  and closed by :func:`run_tasks`; the default (no option) is one per core, or serial
  when Dask is not installed;
* ``--scheduler tcp://HOST:PORT``: on the workers of a running Dask cluster (``dask
  scheduler`` and ``dask worker`` processes, e.g. the compose file of ``docker/``).

Results are the same, bit for bit, whichever is chosen: a task is a module-level
function of one item, seeded by its item and never by worker state, and the results
come back in the order of the items. Many small tasks travel in chunks (about
:data:`CHUNKS_PER_WORKER` per worker) so that the scheduler's cost per task stays small
against the work.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from tools import cli

__all__ = ["CHUNKS_PER_WORKER", "WORKER_CONFIG", "DispatchSettings", "Session", "add_dispatch_options",
           "chunked", "dask_available", "progress_lines", "run_tasks", "settings_from_args"]

T = TypeVar("T")
R = TypeVar("R")

#: Tasks per worker a long list of items is cut into (a chunk is one Dask task): enough that
#: the last chunks finish close together, few enough that the per-task cost (≈ 1 ms) stays small.
CHUNKS_PER_WORKER = 48

#: How long a run waits for a cluster's first worker, s.
WORKER_TIMEOUT_S = 120.0

#: Dask settings of the local workers. Their statistical profiler (a stack sample every 10 ms,
#: for the dashboard's profile page) and their 20 ms event-loop tick and 100 ms memory check
#: cost a worker's other threads about 8 % of the CPU its flights take; with one worker per
#: core that CPU comes out of the flights. Nobody reads the profile here, and a flight's memory
#: (a few MB) needs no fast memory check.
WORKER_CONFIG: dict[str, object] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
}

_ADDRESS = re.compile(r"^(tcp|tls)://[A-Za-z0-9._\-\[\]:]+:\d{1,5}$")


@dataclass(frozen=True)
class DispatchSettings:
    """Where :func:`run_tasks` runs the tasks.

    Attributes
    ----------
    workers : int or None
        Local worker processes: None = one per core (serial if Dask is not installed),
        0 = serially in this process, N >= 1 = N processes.
    scheduler : str or None
        Address ``tcp://HOST:PORT`` of a running Dask scheduler; when given, its workers
        run the tasks and ``workers`` is ignored.
    """

    workers: int | None = None
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, int)
                                         or self.workers < 0):
            raise cli.UsageError(f"--workers must be a whole number >= 0, got {self.workers!r}")
        if self.scheduler is not None and not _ADDRESS.match(self.scheduler):
            raise cli.UsageError(f"--scheduler must be an address such as tcp://HOST:8786, "
                                 f"got {self.scheduler!r}")

    @property
    def serial(self) -> bool:
        """True if the tasks run in this process (``--workers 0``, or the default without Dask)."""
        if self.scheduler is not None:
            return False
        return self.workers == 0 or (self.workers is None and not dask_available())

    def describe(self) -> str:
        """Where the tasks run, in words (``serially``, ``on 2 local workers``, ``on tcp://…``)."""
        if self.scheduler is not None:
            return f"on the cluster at {self.scheduler}"
        if self.serial:
            return "serially"
        n = local_workers(self)
        return f"on {n} local worker{'s' if n != 1 else ''}"


def dask_available() -> bool:
    """True if ``dask.distributed`` can be imported (without importing it)."""
    from importlib.util import find_spec

    return find_spec("distributed") is not None


def local_workers(settings: DispatchSettings) -> int:
    """How many local worker processes ``settings`` asks for: ``workers``, else one per core."""
    if settings.workers:
        return settings.workers
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def add_dispatch_options(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS`` (exclusive) on ``parser``."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=None, metavar="N",
                       help="local worker processes (Dask); 0 = serially in this process; default one "
                            "per core (serially if dask is not installed). Results do not depend on it")
    group.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on the workers of a running Dask cluster, e.g. tcp://HOST:8786")


def settings_from_args(args: argparse.Namespace) -> DispatchSettings:
    """The :class:`DispatchSettings` of parsed ``--workers``/``--scheduler``.

    Raises cli.UsageError on a bad value, or if the options need Dask and it is not installed.
    """
    settings = DispatchSettings(workers=getattr(args, "workers", None),
                                scheduler=getattr(args, "scheduler", None))
    if settings.scheduler is not None:
        cli.require_module("distributed", "--scheduler", "dask")
    elif settings.workers:
        cli.require_module("distributed", "--workers", "dask")
    return settings


def progress_lines(report: Callable[[str], None] | None, noun: str, *, every_s: float = 2.0,
                   clock: Callable[[], float] = time.monotonic) -> Callable[[int, int], None] | None:
    """A ``progress(done, total)`` for :func:`run_tasks` that hands ``report`` a line
    ``"<noun>s 480 of 10008; elapsed 1m00s, ETA 20m00s"`` at most every ``every_s`` seconds
    of wall time (``clock``, s) and once at the end; None if ``report`` is None."""
    if report is None:
        return None
    started = clock()
    last = [-math.inf]

    def progress(done: int, total: int) -> None:
        now = clock()
        if done < total and now - last[0] < every_s:
            return
        last[0] = now
        elapsed = now - started
        eta = elapsed / done * (total - done) if done else math.nan
        eta_text = cli.clock(eta) if math.isfinite(eta) else "?"
        report(f"{noun}s {done} of {total}; elapsed {cli.clock(elapsed)}, ETA {eta_text}")

    return progress


def chunked(items: Sequence[T], size: int) -> list[list[T]]:
    """``items`` cut into consecutive lists of ``size`` (the last may be shorter); ``size`` >= 1."""
    return [list(items[i:i + size]) for i in range(0, len(items), size)]


def _run_chunk(fn: Callable[[T], R], chunk: Sequence[T]) -> list[R]:
    """One Dask task: ``fn`` of each item of ``chunk``, in order."""
    return [fn(item) for item in chunk]


def run_tasks(fn: Callable[[T], R], items: Iterable[T], settings: DispatchSettings | None = None, *,
              progress: Callable[[int, int], None] | None = None) -> list[R]:
    """``[fn(item) for item in items]``, run where ``settings`` says; results in the order of ``items``.

    Parameters
    ----------
    fn : callable
        A module-level (picklable) function of one item. It must depend on its item only
        (seed any randomness from the item), so that every setting gives the same results.
    items : iterable
        The tasks' inputs (picklable).
    settings : DispatchSettings, optional
        Default: one local worker per core (serially if Dask is not installed).
    progress : callable, optional
        ``progress(done, total)`` is called in this process as results arrive (items
        done of the total), at least once at the end.

    Returns
    -------
    list
        ``fn(item)`` for every item, in order. An exception raised by ``fn`` propagates
        (with its own type), and the remaining tasks are cancelled.

    Raises
    ------
    OSError
        If the scheduler cannot be reached or has no worker within :data:`WORKER_TIMEOUT_S`.
    """
    work = list(items)
    if not work:
        if progress is not None:
            progress(0, 0)
        return []
    with Session(settings) as session:
        return session.run(fn, work, progress=progress)


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, run in each local worker process as it starts (``preload=`` of
    :class:`Session`'s cluster): the worker ignores SIGINT.

    A terminal's Ctrl-C goes to the whole process group; the process that started the
    workers handles it and closes them, instead of each worker dying with a traceback.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def sigint_held() -> Iterator[None]:
    """SIGINT blocked in this (the main) thread for the block, then let through.

    Around the start of the local workers: the threads and processes started meanwhile
    inherit the blocked signal, so a Ctrl-C cannot reach a worker still importing (before
    :func:`dask_setup` makes it ignore SIGINT), which would end with a traceback of its own;
    the Ctrl-C stays pending for this process and raises :class:`KeyboardInterrupt` as the
    block ends, once the workers can be closed. Elsewhere than in the main thread, or without
    ``signal.pthread_sigmask``, the block runs as it is.
    """
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    # multiprocessing's resource tracker, the first time a process uses it, unblocks SIGINT in the
    # thread that starts it (after starting its own process with it blocked): start it first.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


class Session:
    """Where several :func:`run_tasks`-like runs go, the local cluster (or the connection to a
    scheduler) started once on entry and closed on exit; :meth:`run` is :func:`run_tasks`.

    For a command that dispatches several batches (and a benchmark that times the work
    without the cluster's start): ``with Session(settings) as s: a = s.run(fn, xs); b = s.run(fn, ys)``.
    A serial session starts nothing.
    """

    def __init__(self, settings: DispatchSettings | None = None) -> None:
        self.settings = settings or DispatchSettings()
        self._cluster: Any = None
        self._client: Any = None

    def __enter__(self) -> Session:
        if self.settings.serial:
            return self
        import logging

        import dask
        from distributed import Client, LocalCluster

        s = self.settings
        if s.scheduler is not None:
            try:
                self._client = Client(s.scheduler, timeout=30, set_as_default=False)
                self._client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
            except (OSError, TimeoutError) as exc:
                self.__exit__()
                raise OSError(f"Dask scheduler {s.scheduler}: {exc}") from exc
            return self
        # The scheduler's HTTP server on a free port (":0"): the default 8787 may be another cluster's.
        # Its logs stay quiet (a task's error reaches the caller as the exception itself; a heartbeat
        # that races the close on a busy machine is no news).
        # The workers ignore Ctrl-C (born with it held, then dask_setup above), this process closes
        # them. They take WORKER_CONFIG with the rest of the configuration when they are spawned.
        try:
            with dask.config.set(WORKER_CONFIG), sigint_held():
                self._cluster = LocalCluster(n_workers=local_workers(s), threads_per_worker=1,
                                             processes=True, dashboard_address=":0",
                                             silence_logs=logging.CRITICAL, preload=[__name__])
            self._client = Client(self._cluster, set_as_default=False)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def run(self, fn: Callable[[T], R], items: Iterable[T], *,
            progress: Callable[[int, int], None] | None = None) -> list[R]:
        """``[fn(item) for item in items]`` on this session's workers (see :func:`run_tasks`)."""
        work = list(items)
        total = len(work)
        if total == 0:
            if progress is not None:
                progress(0, 0)
            return []
        if self._client is None:
            if not self.settings.serial:
                raise RuntimeError("Session.run outside its with block")
            results = []
            for k, item in enumerate(work, start=1):
                results.append(fn(item))
                if progress is not None:
                    progress(k, total)
            return results
        workers = max(1, len(self._client.scheduler_info().get("workers", {})))
        size = max(1, math.ceil(total / (CHUNKS_PER_WORKER * workers)))
        return _gather(self._client, fn, chunked(work, size), total, progress)


def _gather(client: Any, fn: Callable[[T], R], chunks: list[list[T]], total: int,
            progress: Callable[[int, int], None] | None) -> list[R]:
    from distributed import as_completed

    futures = [client.submit(_run_chunk, fn, chunk, pure=False) for chunk in chunks]
    index = {f.key: i for i, f in enumerate(futures)}
    out: list[list[R] | None] = [None] * len(chunks)
    done = 0
    try:
        for future in as_completed(futures, loop=client.loop):
            i = index[future.key]
            out[i] = future.result()
            done += len(chunks[i])
            if progress is not None:
                progress(done, total)
    finally:
        client.cancel([f for f in futures if not f.done()])
    return [r for part in out if part is not None for r in part]
