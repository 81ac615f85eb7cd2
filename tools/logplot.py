"""Plot a flight log's step responses and law terms: the ``fcu_loop`` topic of a ULog file.

Usage::

    python -m tools.logplot LOG.ulg --out FILE.png [--axis AXIS ...] [--start S] [--end S]

The log is a ULog file with the vehicle's loop record: the ``fcu_loop`` topic, one row
per tick (the vehicle's flight logs and the record its log protocol serves). The figure
(:func:`tools.plots.log_figure`) has a column per ``--axis`` (roll, pitch, yaw, z;
default: those whose setpoint or response moves in the span, all four if none). Above:
the setpoint and the response ``y`` against log time (s; rad in the paper's frame for
the angles, m up for z). Below: the control input ``u`` with the law terms ``ff``,
``p``, ``i``, ``d``, ``sf`` (``u = ff + p + i + d + sf``) when the log carries them (a
log without them shows ``u`` alone), and the ticks where the mixer saturated shaded.
The log's messages (ULog logged strings: mode changes, failsafes) are vertical
markers, annotated with their text. ``--start`` / ``--end`` keep the samples of that
span of log time (s).

Needs matplotlib (the ``plot`` extra). Exit codes: 0 written, 2 bad usage or input
(one line on stderr: a missing or unreadable file, not a ULog, no ``fcu_loop`` topic,
an unknown axis, an empty or inverted time span, an output folder that does not exist).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from plant.axes import AXES
from tools import cli

if TYPE_CHECKING:
    import numpy as np

    from tools.plots import LoopSeries

#: The tool's name in its messages: as started (the ``fcu-logplot`` console script or ``python -m``).
PROG = cli.prog("python -m tools.logplot", "fcu-logplot")
#: The loop record's topic (:data:`tools.looplog.TOPIC`, not imported: it would load pyulog's module).
TOPIC = "fcu_loop"
#: The fields every loop record has (arrays of 4 in AXES order).
REQUIRED_ARRAYS: tuple[str, ...] = ("setpoint", "y", "u")


def _parser() -> argparse.ArgumentParser:
    p = cli.Parser(prog=PROG, description=__doc__.split("\n\n")[0].replace("``", ""))
    p.add_argument("--version", action="version", version=f"%(prog)s {cli.version()}")
    p.add_argument("log", type=Path, metavar="LOG.ulg", help="ULog file with the fcu_loop topic")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.png", help="the PNG to write")
    p.add_argument("--axis", action="extend", nargs="+", choices=[str(a) for a in AXES], metavar="AXIS",
                   help="roll, pitch, yaw or z, one or more (default: the axes whose setpoint or "
                   "response moves in the span, else all four)")
    p.add_argument("--start", type=float, metavar="S", help="first log time plotted, s (default: the log's)")
    p.add_argument("--end", type=float, metavar="S", help="last log time plotted, s (default: the log's)")
    return p


def read_loop(path: Path) -> tuple[dict[str, np.ndarray], list[tuple[float, str]]]:
    """The ``fcu_loop`` fields of the ULog file ``path`` (pyulog's names: ``u[0]``; the
    timestamp in µs) and its logged messages as ``(log time s, text)``
    (:func:`tools.looplog.read_loop_topic`).

    Raises
    ------
    cli.UsageError
        Not a ULog file, no ``fcu_loop`` data in it, or a field missing.
    OSError
        The file cannot be read.
    """
    from tools.looplog import LoopLogError, read_loop_topic

    try:
        topic = read_loop_topic(path)
    except LoopLogError as exc:
        raise cli.UsageError(f"{path}: {exc}") from exc
    data = topic.data
    missing = [f for f in ("timestamp", *(f"{name}[{k}]" for name in REQUIRED_ARRAYS for k in range(4)))
               if f not in data]
    if missing:
        raise cli.UsageError(f"{path}: the {TOPIC} topic lacks the field {missing[0]}")
    return data, topic.messages


def loop_series(data: dict[str, np.ndarray], events: Sequence[tuple[float, str]], start_s: float | None,
                end_s: float | None) -> LoopSeries:
    """The samples and events of ``[start_s, end_s]`` (s; None: the log's first / last) as a
    :class:`tools.plots.LoopSeries` (terms only those the log carries).

    Raises
    ------
    cli.UsageError
        No sample in the span.
    """
    import numpy as np

    from tools.plots import TERM_NAMES, LoopSeries

    t = np.asarray(data["timestamp"], dtype=float) / 1e6
    lo = float(t[0]) if start_s is None else start_s
    hi = float(t[-1]) if end_s is None else end_s
    keep = (t >= lo) & (t <= hi)
    if not np.any(keep):
        raise cli.UsageError(f"no samples between {lo:g} and {hi:g} s: the log spans "
                             f"{t[0]:g} to {t[-1]:g} s")

    def quad(name: str) -> np.ndarray:
        return np.column_stack([np.asarray(data[f"{name}[{k}]"], dtype=float)[keep] for k in range(4)])

    terms = {name: quad(name) for name in TERM_NAMES if all(f"{name}[{k}]" in data for k in range(4))}
    sat = np.asarray(data["saturated"], dtype=bool)[keep] if "saturated" in data else None
    return LoopSeries(t_s=t[keep], setpoint=quad("setpoint"), y=quad("y"), u=quad("u"), terms=terms,
                      saturated=sat, events=[(ts, m) for ts, m in events if lo <= ts <= hi])


def moving_axes(series: LoopSeries) -> list[str]:
    """The axes whose setpoint or response changes in ``series`` (all four if none does)."""
    import numpy as np

    moving = [str(a) for k, a in enumerate(AXES)
              if np.ptp(series.setpoint[:, k]) > 0 or np.ptp(series.y[:, k]) > 0]
    return moving or [str(a) for a in AXES]


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit code."""
    return cli.run(PROG, lambda: _main(_parser().parse_args(argv)))


def _main(args: argparse.Namespace) -> int:
    for value, option in ((args.start, "--start"), (args.end, "--end")):
        if value is not None and not math.isfinite(value):
            raise cli.UsageError(f"{option} must be a finite time in s, got {value!r}")
    if args.start is not None and args.end is not None and not args.start < args.end:
        raise cli.UsageError(f"--start {args.start:g} must be before --end {args.end:g}")
    if not args.log.exists():
        raise cli.UsageError(f"{args.log}: no such file")
    if not args.log.is_file():
        raise cli.UsageError(f"{args.log}: not a file")
    cli.check_output(args.out, "--out")
    cli.require_module("matplotlib", "--out", "plot")
    data, events = read_loop(args.log)
    series = loop_series(data, events, args.start, args.end)
    axes = list(dict.fromkeys(args.axis)) if args.axis else moving_axes(series)
    t = series.t_s
    from tools.plots import write_log_figure

    write_log_figure(series, axes, args.out, title=f"{args.log.name}: {TOPIC}, {t[0]:.3f} to {t[-1]:.3f} s")
    sys.stdout.write(f"wrote {args.out}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
