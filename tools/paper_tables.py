"""``paper-tables``: simulate the paper's 24 law × axis step runs and print Tables 8–12.

Every run is a unit step at t = 0 from rest over the paper's 3 s horizon, flown by the
firmware's own law code at the loop rate against the exactly ZOH-stepped paper plant
(:func:`tools.flights.fly_paper`), and graded with :mod:`tools.grading`. Each cell is
printed next to the paper's value (from the packaged ``plant/data/paper_data.yaml``) and its
relative deviation. Simulated values show no digit below :data:`NOISE_FLOOR` (smaller
ones print as "< 1e-9" and count as 0 in the percentages; a percentage of a value below
it is "—"), so the tables are the same on every machine (:func:`round_decimal`).

Usage::

    paper-tables [--gains paper|FILE] [--rate HZ] [--prefilter] [--json FILE] [--plot FILE.png]
                 [--markdown FILE]

Exit codes: 0 success, 2 bad usage or input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from decimal import ROUND_HALF_EVEN, Context, Decimal
from pathlib import Path
from typing import TYPE_CHECKING

from fcu.laws import Law
from plant.axes import AXES, Axis
from plant.config import load_package_yaml
from plant.errors import EmulatorError
from tools import cli
from tools.grading import METRIC_KEYS, StepMetrics, StepSpec, step_metrics

if TYPE_CHECKING:  # the gain sets and the flights load SciPy: imported where they are used
    from fcu.gains import GainSet
    from fcu.simulate import StepRun

#: The paper's table number for each axis.
TABLE_OF_AXIS: dict[str, int] = {"pitch": 8, "roll": 9, "yaw": 10, "z": 11}
#: Table 12's metric names, in the order of :data:`tools.grading.METRIC_KEYS`.
IMPROVEMENT_KEYS: tuple[str, ...] = ("rise", "settling", "overshoot", "sse", "rmse")
#: Row order of Tables 8–11; Table 12's columns are the first five.
PAPER_ORDER: tuple[Law, ...] = (Law.PD, Law.PID, Law.LQR, Law.P_LQR, Law.PD_LQR, Law.PD2_LQR)
#: Rise and settling within this relative deviation count as "reproduced".
REPRODUCED_TOL = 0.02
HORIZON_S = 3.0
#: No generated number shows a digit below this, in its own unit, and a simulated value
#: of smaller magnitude prints as "< 1e-9": the responses are exact to far better than
#: that, but their digits near 1e-12 differ between machines, BLAS builds and library
#: versions (a steady-state error of 4e-16 on one is 7e-16 on another).
NOISE_FLOOR = 1e-9
_FLOOR_PLACE = -9  # the exponent of NOISE_FLOOR


def round_decimal(v: float, digits: int, place: float | None = None) -> Decimal | None:
    """``v`` rounded as the generated documents print it, in exact decimal arithmetic.

    Rounded half-even to ``digits`` significant digits, or further, down to the decimal
    place of ``place`` (a power of ten, e.g. a metric's tie resolution) when that is
    finer, but never to a place below :data:`NOISE_FLOOR`. The rounding starts from the
    float's exact binary value, so it is the same on every machine.

    Returns
    -------
    Decimal or None
        None if ``v`` is not finite; 0 if ``|v| < NOISE_FLOOR``; otherwise the rounded
        value, its exponent the last place kept.

    Examples
    --------
    >>> round_decimal(0.9900000008894481, 4), round_decimal(0.14148558839, 4, place=1e-5)
    (Decimal('0.9900'), Decimal('0.14149'))
    >>> round_decimal(1.0686e-09, 4), round_decimal(6.7e-16, 4)
    (Decimal('1E-9'), Decimal('0'))
    """
    if not math.isfinite(v):
        return None
    if abs(v) < NOISE_FLOOR:
        return Decimal(0)
    exact = Decimal(v)
    last = exact.adjusted() - digits + 1
    if place is not None:
        last = min(last, Decimal(repr(place)).adjusted())
    last = max(last, _FLOOR_PLACE)
    context = Context(prec=max(28, exact.adjusted() - last + 2))
    rounded = exact.quantize(Decimal(1).scaleb(last), rounding=ROUND_HALF_EVEN, context=context)
    if rounded.adjusted() > exact.adjusted() and last == exact.adjusted() - digits + 1:
        # carried into a new leading digit (9.9996 -> 10.000): keep ``digits`` digits
        rounded = rounded.quantize(Decimal(1).scaleb(last + 1), context=context)
    return rounded


def floored(v: float) -> float:
    """``v``, or 0.0 if its magnitude is below :data:`NOISE_FLOOR` (rounding noise)."""
    return 0.0 if abs(v) < NOISE_FLOOR else v


def shown(v: float, digits: int = 4, place: float | None = None, *, below: str = "< 1e-9",
          exponent: bool = False) -> str:
    """A simulated value as text: :func:`round_decimal`, then its digits (``g`` style).

    ``"nan"`` if ``v`` is not finite, ``below`` if it rounds to 0; with ``exponent`` the
    digits are written ``e`` style (``6.1e-08``, ``2.617e-04``).
    """
    d = round_decimal(v, digits, place)
    if d is None:
        return "nan"
    if d == 0:
        return below
    sig = len(d.as_tuple().digits)  # the digits kept
    return f"{float(d):.{sig - 1}e}" if exponent else f"{float(d):.{sig}g}"


@dataclass(frozen=True)
class Cell:
    """One law × axis run: the simulated response and its metrics."""

    run: StepRun
    metrics: StepMetrics


def run_all(gains: GainSet, *, rate_hz: float = 1000.0, prefilter: bool | None = None,
            horizon_s: float = HORIZON_S) -> dict[Axis, dict[Law, Cell]]:
    """Simulate and grade all 24 runs on the paper plants.

    Parameters
    ----------
    gains : GainSet
        The gains to fly (``load_gain_set("paper")`` for the printed ones).
    rate_hz : float
        Loop rate, Hz (the firmware's default 1000).
    prefilter : bool, optional
        Force the unit-DC reference prefilter on or off; default: the gain set's.
    horizon_s : float
        Simulated time per run, s (the paper's 3 s).

    Returns
    -------
    dict
        ``{axis: {Law: Cell}}`` for every axis of :data:`plant.linear.AXES`.
    """
    from plant.linear import paper_plants  # SciPy (the plants' ZOH): not needed by --help
    from tools.flights import fly_paper

    plants = paper_plants()
    use_prefilter = gains.prefilter if prefilter is None else prefilter
    dt = 1.0 / rate_hz
    out: dict[Axis, dict[Law, Cell]] = {}
    for axis in AXES:
        row: dict[Law, Cell] = {}
        for law in PAPER_ORDER:
            entry = gains.gains(law, axis)
            if prefilter is not None:
                entry = replace(entry, prefilter=prefilter)
            run = fly_paper(law, entry, plants[axis], prefilter=use_prefilter, dt=dt, horizon_s=horizon_s)
            row[law] = Cell(run, step_metrics(run.t_s, run.y, reference=run.reference))
        out[axis] = row
    return out


def paper_results() -> dict[str, dict[str, list[float]]]:
    """Tables 8–11 of the paper as ``{axis: {law label: [5 metrics]}}``."""
    data: dict[str, dict[str, list[float]]] = load_package_yaml("plant", "paper_data.yaml")["results"]
    return data


def paper_improvements() -> dict[str, dict[str, list[float]]]:
    """Table 12 of the paper as ``{axis: {metric: [vs PD, PID, LQR, P-LQR, PD-LQR]}}``."""
    data: dict[str, dict[str, list[float]]] = load_package_yaml("plant", "paper_data.yaml")[
        "improvement_pct"]
    return data


def deviation_pct(ours: float, paper: float) -> float:
    """Relative deviation ``100 (ours − paper) / |paper|``, %; nan when the paper's value is 0."""
    if paper == 0.0 or not math.isfinite(ours):
        return math.nan
    return 100.0 * (ours - paper) / abs(paper)


def improvement_pct(other: float, pd2: float) -> float:
    """Table 12's improvement of PD2-LQR over another law, ``100 (other − pd2) / other``, %."""
    if other == 0.0 or not (math.isfinite(other) and math.isfinite(pd2)):
        return math.nan
    return 100.0 * (other - pd2) / other


def reproduced(metrics: StepMetrics, paper_row: Sequence[float]) -> bool:
    """True if rise and settling time are within :data:`REPRODUCED_TOL` of the paper's."""
    return all(
        abs(deviation_pct(getattr(metrics, key), paper_row[i])) <= 100 * REPRODUCED_TOL
        for i, key in enumerate(METRIC_KEYS[:2])
    )


def _num(v: float) -> str:
    """A number as printed exactly (the paper's values, percentages)."""
    if not math.isfinite(v):
        return "nan"
    if v == 0.0:
        return "0"
    return f"{v:.5g}" if 1e-3 <= abs(v) < 1e5 else f"{v:.3e}"


def _ours(v: float) -> str:
    """A simulated value in :func:`_num`'s layout, with no digit below :data:`NOISE_FLOOR`."""
    plain = 1e-3 <= abs(v) < 1e5
    return shown(v, 5 if plain else 4, exponent=not plain)


def _dev(v: float) -> str:
    if not math.isfinite(v):
        return "—"
    return f"{v:+.1f}%" if abs(v) < 1e4 else f"{v:+.1e}%"


def _percent_of(ours: float, of: float) -> float:
    """:func:`deviation_pct` of a simulated value (noise as 0); nan against a value below the noise floor."""
    return math.nan if abs(of) < NOISE_FLOOR else deviation_pct(floored(ours), of)


def _rows(results: Mapping[Axis, Mapping[Law, Cell]], axis: Axis) -> list[list[str]]:
    paper = paper_results()[axis]
    rows = []
    for law, cell in results[axis].items():
        m = cell.metrics.as_dict()
        ref = paper[law.label]
        row = [law.label]
        for i, key in enumerate(METRIC_KEYS):
            row.append(f"{_ours(m[key])} / {_num(ref[i])} ({_dev(_percent_of(m[key], ref[i]))})")
        row.append("yes" if reproduced(cell.metrics, ref) else "no")
        rows.append(row)
    return rows


def _improvement_rows(results: Mapping[Axis, Mapping[Law, Cell]], axis: Axis) -> list[list[str]]:
    pd2 = results[axis][Law.PD2_LQR].metrics.as_dict()
    paper = paper_improvements()[axis]
    rows = []
    for i, key in enumerate(METRIC_KEYS):
        row = [IMPROVEMENT_KEYS[i]]
        for j, law in enumerate(PAPER_ORDER[:5]):
            # Noise is 0 on both sides: a percentage of rounding noise means nothing ("—").
            ours = improvement_pct(floored(results[axis][law].metrics.as_dict()[key]), floored(pd2[key]))
            text = _num(round(ours, 1)) if math.isfinite(ours) else "—"
            row.append(f"{text} ({paper[IMPROVEMENT_KEYS[i]][j]})")
        rows.append(row)
    return rows


_HEADER = ["law", *(f"{k}: ours / paper (dev)" for k in METRIC_KEYS), "reproduced"]
_IMPR_HEADER = ["metric", *(f"vs {law.label}" for law in PAPER_ORDER[:5])]


def _text_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def format_tables(results: Mapping[Axis, Mapping[Law, Cell]], *, markdown: bool = False,
                  title: str = "") -> str:
    """Tables 8–11 and Table 12 as text (or Markdown), ours next to the paper's."""
    table = _md_table if markdown else _text_table
    heading = "### " if markdown else ""
    parts = [title] if title else []
    for axis in sorted(AXES, key=TABLE_OF_AXIS.__getitem__):
        parts.append(f"{heading}Table {TABLE_OF_AXIS[axis]} — {axis}")
        parts.append(table(_HEADER, _rows(results, axis)))
    parts.append(f"{heading}Table 12 — improvement of PD2-LQR over each law, % (ours, paper in brackets)")
    for axis in sorted(AXES, key=TABLE_OF_AXIS.__getitem__):
        parts.append(f"{axis}:" if not markdown else f"**{axis}**")
        parts.append(table(_IMPR_HEADER, _improvement_rows(results, axis)))
    n_repro = sum(reproduced(c.metrics, paper_results()[axis][law.label])
                  for axis, row in results.items() for law, c in row.items())
    parts.append(f"rows reproduced (rise and settling within {100 * REPRODUCED_TOL:g} %): "
                 f"{n_repro} of {sum(len(r) for r in results.values())}")
    return "\n\n".join(parts) + "\n"


def to_json(results: Mapping[Axis, Mapping[Law, Cell]]) -> dict[str, dict[str, dict[str, float | None]]]:
    """``{axis: {law label: {metric: value}}}``; nan becomes null (strict JSON)."""
    return {
        axis: {law.label: {k: (v if math.isfinite(v) else None) for k, v in c.metrics.as_dict().items()}
               for law, c in row.items()}
        for axis, row in results.items()
    }


def write_plot(results: Mapping[Axis, Mapping[Law, Cell]], path: Path) -> None:
    """One PNG with a panel per axis in the style of Figures 10–13: each the six laws'
    responses and the §4 envelope (:func:`tools.plots.write_step_figure`), as
    ``stepcmd --all --plot`` draws the graded steps."""
    from tools import plots  # matplotlib only when a plot is asked for

    panels = []
    for axis, row in results.items():
        curves = [plots.Curve(law.label, cell.run.t_s, cell.run.y) for law, cell in row.items()]
        unit = "m" if axis == "z" else "rad"
        panels.append(plots.Panel(f"Step response, {axis} (Table {TABLE_OF_AXIS[axis]})", curves,
                                  ylabel=f"{axis} ({unit})"))
    plots.write_step_figure(panels, path, spec=StepSpec.paper(), xlabel="time (s)")


#: The tool's name in its messages: as started (``fcu-tables`` or ``paper-tables``).
PROG = cli.prog("paper-tables", "fcu-tables")


def _parser() -> argparse.ArgumentParser:
    p = cli.Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {cli.version()}")
    p.add_argument("--gains", default="paper", help="shipped gain set name or gain-set YAML (default paper)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="loop rate, Hz (default 1000)")
    p.add_argument("--prefilter", action=argparse.BooleanOptionalAction, default=None,
                   help="force the unit-DC reference prefilter on or off (default: the gain set's)")
    p.add_argument("--json", type=Path, metavar="FILE", help="write {axis: {law: metrics}} as JSON")
    p.add_argument("--plot", type=Path, metavar="FILE.png",
                   help="write the responses as one PNG, a panel per axis (as stepcmd --all --plot)")
    p.add_argument("--markdown", type=Path, metavar="FILE", help="also write the tables as Markdown")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit code."""
    return cli.run(PROG, lambda: _main(_parser().parse_args(argv)))


def _main(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and 10.0 <= args.rate <= 1e6):
        raise EmulatorError(f"--rate must be between 10 and 1e6 Hz, got {args.rate!r}")
    for path, option in ((args.json, "--json"), (args.markdown, "--markdown"), (args.plot, "--plot")):
        if path is not None:  # before flying 24 loops: a typo must not cost the run
            cli.check_output(path, option)
    if args.plot is not None:
        cli.require_module("matplotlib", "--plot", "plot")
    from fcu.gains import load_gain_set  # SciPy (the LQR design): after the arguments are checked

    gains = load_gain_set(args.gains)
    if gains.plant != "paper":
        raise EmulatorError(f"gain set '{gains.name}' is for the {gains.plant} plant; "
                            f"paper-tables flies the paper plants")
    results = run_all(gains, rate_hz=args.rate, prefilter=args.prefilter)
    title = (f"Paper plants, gains '{gains.name}', {args.rate:g} Hz loop, unit step, "
             f"{HORIZON_S:g} s horizon, prefilter "
             f"{'on' if (gains.prefilter if args.prefilter is None else args.prefilter) else 'off'}")
    sys.stdout.write(format_tables(results, title=title))
    if args.json:
        args.json.write_text(json.dumps(to_json(results), indent=2, allow_nan=False) + "\n")
    if args.markdown:
        args.markdown.write_text(format_tables(results, markdown=True, title=title))
    if args.plot:
        write_plot(results, args.plot)
        sys.stdout.write(f"wrote {args.plot}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
