"""tools.dispatch: serial and local Dask workers give the same results, in order; errors propagate."""

from __future__ import annotations

import argparse
import math
import operator
from functools import partial

import pytest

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
