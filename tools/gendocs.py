"""Regenerate the generated parts of ``docs/`` from the code: ``python -m tools.gendocs``.

The documents' prose is hand-written; every number or list that the code determines
sits between markers ``<!-- generated:NAME -->`` and ``<!-- /generated:NAME -->`` and
is rewritten by this tool from a fresh run (reproduction tables, the parameter table,
...). ``--check`` exits 1 (and says which block) if a document is stale; the test
suite runs it, so the documents cannot drift from the code.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from fcu.gains import build_law, load_gain_set
from fcu.laws import GainKind, Law
from plant.airframe import load_airframe
from plant.errors import EmulatorError
from plant.linear import AXES, paper_plants
from tools import cli, comparison
from tools import paper_tables as pt
from tools.flights import STEP_AMPLITUDE, fly_paper
from tools.grading import METRIC_KEYS, step_metrics

DOCS_DIR = Path(__file__).resolve().parents[1] / "docs"
DEFAULT_DOCS = (DOCS_DIR / "reproduction.md", DOCS_DIR / "parameters.md", DOCS_DIR / "mavlink.md",
                DOCS_DIR / "comparison.md")
_BLOCK = re.compile(r"(<!-- generated:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /generated:(?P=name) -->)",
                    re.DOTALL)


def _fmt(v: float) -> str:
    # 4 significant digits but none below 1e-9: smaller magnitudes (and digits) are
    # rounding noise that differs between machines; the document says "< 1e-9" instead.
    return pt.shown(v)


def block_tables_1khz() -> str:
    """Tables 8–12 at the firmware's 1 kHz with the paper's gains (Markdown)."""
    results = pt.run_all(load_gain_set("paper"), rate_hz=1000.0)
    return pt.format_tables(results, markdown=True,
                            title="Paper gains, 1 kHz loop, unit step, 3 s, prefilter off. "
                                  "Each cell: ours / paper (relative deviation).")


#: How an equation writes the term of a scalar gain of each derivative order (sign, factor).
_TERM = {-1: ("+", "∫e dt"), 0: ("+", "e"), 1: ("−", "ẏ_f"), 2: ("−", "ÿ_f")}


def _equation(law: Law, axis: str) -> str:
    """The law with the paper's gains substituted, term by term from its gain schema."""
    g = load_gain_set("paper").gains(law, axis)
    terms: list[tuple[str, str]] = []
    if law.uses_lqr:
        k = getattr(build_law(law, g, paper_plants()[axis]), "k", ())
        terms.append(("+", "r − [" + ", ".join(f"{v:.4f}" for v in k) + "]·x"))
    for gain in law.gains:
        if gain.order is not None:
            sign, factor = _TERM[gain.order]
            terms.append((sign, f"{g[gain.key]}·{factor}"))
    head = terms[0][1] if terms[0][0] == "+" else f"−{terms[0][1]}"
    n = g.of_kind(GainKind.FILTER)
    return "u = " + head + "".join(f" {sign} {term}" for sign, term in terms[1:]) + (
        f", N = {n:g} rad/s" if n else "")


def block_loops() -> str:
    """The closed loop of every row, with the paper's gains substituted (e = r − y)."""
    lines = ["| axis | law | control law flown (plant: eq 44–47, x its canonical state) |", "|---|---|---|"]
    for axis in sorted(AXES, key=pt.TABLE_OF_AXIS.__getitem__):
        for law in pt.PAPER_ORDER:
            lines.append(f"| {axis} | {law.label} | {_equation(law, axis)} |")
    return "\n".join(lines)


def block_rates() -> str:
    """Rise/settling deviation of every row at 1 kHz and 5 kHz: the discretisation effect."""
    gains = load_gain_set("paper")
    r1 = pt.run_all(gains, rate_hz=1000.0)
    r5 = pt.run_all(gains, rate_hz=5000.0)
    paper = pt.paper_results()
    lines = ["| law | axis | rise dev 1 kHz | settling dev 1 kHz | rise dev 5 kHz | settling dev 5 kHz |"
             " reproduced at 5 kHz |", "|---|---|---|---|---|---|---|"]
    for axis in AXES:
        for law in pt.PAPER_ORDER:
            ref = paper[axis][law.label]
            devs = [pt.deviation_pct(getattr(r.metrics, k), ref[i])
                    for r in (r1[axis][law], r5[axis][law]) for i, k in enumerate(METRIC_KEYS[:2])]
            ok = "yes" if pt.reproduced(r5[axis][law].metrics, ref) else "no"
            lines.append(f"| {law.label} | {axis} | " + " | ".join(f"{d:+.2f} %" for d in devs)
                         + f" | {ok} |")
    n5 = sum(pt.reproduced(r5[a][law].metrics, paper[a][law.label]) for a in AXES for law in Law)
    n1 = sum(pt.reproduced(r1[a][law].metrics, paper[a][law.label]) for a in AXES for law in Law)
    lines.append("")
    lines.append(f"Rows reproduced (rise and settling within 2 %): {n1} of 24 at 1 kHz, {n5} of 24 at 5 kHz.")
    return "\n".join(lines)


def block_highgain() -> str:
    """PD-LQR in the high-loop-gain limit: the first-order lag τ = Kd/Kp the printed ratio fixes."""
    gains = load_gain_set("paper")
    paper = pt.paper_results()
    lines = ["| axis | τ = Kd/Kp (s) | rise τ·ln 9 | settling τ·ln 50 | paper rise / settling | deviation |",
             "|---|---|---|---|---|---|"]
    for axis in sorted(AXES, key=pt.TABLE_OF_AXIS.__getitem__):
        g = gains.gains(Law.PD_LQR, axis)
        tau = g.by_order(1) / g.by_order(0)
        rise, settle = tau * math.log(9.0), tau * math.log(50.0)
        ref = paper[axis][Law.PD_LQR.label]
        lines.append(f"| {axis} | {tau:.5f} | {rise:.5f} | {settle:.5f} | {ref[0]} / {ref[1]} | "
                     f"{pt.deviation_pct(rise, ref[0]):+.1f} % / {pt.deviation_pct(settle, ref[1]):+.1f} % |")
    return "\n".join(lines)


def block_scale() -> str:
    """The common factor s on the printed outer gains that brings each hybrid row closest."""
    gains = load_gain_set("paper")
    plants = paper_plants()
    paper = pt.paper_results()
    factors = [float(f) for f in np.geomspace(1.0, 3000.0, 25)]
    lines = ["| law | axis | best s | rise dev | settling dev | at s = 1 (rise / settling dev) |",
             "|---|---|---|---|---|---|"]
    for law in (Law.P_LQR, Law.PD_LQR, Law.PD2_LQR):
        for axis in sorted(AXES, key=pt.TABLE_OF_AXIS.__getitem__):
            ref = paper[axis][law.label]
            g0 = gains.gains(law, axis)
            best: tuple[float, float, float, float] | None = None
            first: tuple[float, float] | None = None
            for f in factors:
                g = g0.replace(**{gain.key: g0.by_order(gain.order) * f
                                  for gain in law.gains if gain.order is not None})
                try:
                    run = fly_paper(law, g, plants[axis], prefilter=False, dt=1e-3)
                    m = step_metrics(run.t_s, run.y)
                except EmulatorError:
                    continue
                dr, ds = pt.deviation_pct(m.rise_s, ref[0]), pt.deviation_pct(m.settling_s, ref[1])
                if first is None:
                    first = (dr, ds)
                err = max(abs(dr), abs(ds)) if math.isfinite(dr + ds) else math.inf
                if best is None or err < best[0]:
                    best = (err, f, dr, ds)
            if best is None or first is None:
                continue
            lines.append(f"| {law.label} | {axis} | {best[1]:.3g} | {best[2]:+.1f} % | {best[3]:+.1f} % | "
                         f"{first[0]:+.0f} % / {first[1]:+.0f} % |")
    return "\n".join(lines)


def block_prefilter() -> str:
    """Steady-state error |r − y(3 s)| with and without the unit-DC prefilter."""
    gains = load_gain_set("paper")
    off = pt.run_all(gains, prefilter=False)
    on = pt.run_all(gains, prefilter=True)
    lines = ["| law | " + " | ".join(f"{a} off → on" for a in AXES) + " |", "|---|" + "---|" * len(AXES)]
    for law in pt.PAPER_ORDER:
        cells = [f"{_fmt(off[a][law].metrics.steady_state_error)} → "
                 f"{_fmt(on[a][law].metrics.steady_state_error)}" for a in AXES]
        lines.append(f"| {law.label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def block_nonlinear() -> str:
    """The shipped nonlinear set graded as the firmware flies it (one law on all axes), 1 kHz."""
    from tools.nonlinear_gains import STEPCMD_AMPLITUDE, grade_set, yaw_reach_bound

    af = load_airframe()
    gs = load_gain_set("nonlinear")
    tuned = {(g.law, g.axis): g for g in grade_set(gs, af, amplitudes=(STEP_AMPLITUDE,))}
    small = {(g.law, g.axis): g for g in grade_set(gs, af, amplitudes=(STEPCMD_AMPLITUDE,))}
    lines = ["| law | axis | step | " + " | ".join(METRIC_KEYS) + " | §4 spec | at 10° / 1 m |",
             "|---|" * 1 + "---|" * 9]
    for law in pt.PAPER_ORDER:
        for axis in AXES:
            g, s = tuned[law, axis], small[law, axis]
            step = f"{g.amplitude:g} m" if axis == "z" else f"{math.degrees(g.amplitude):.4g}°"
            verdict, v_small = (_verdict(x.failed) for x in (g, s))
            values = " | ".join(_fmt(v) for v in g.metrics.as_dict().values())
            lines.append(f"| {law.label} | {axis} | {step} | {values} | {verdict} | {v_small} |")
    lines.append("")
    lines.append(f"Yaw bound: from rest at full yaw authority the vehicle reaches at most "
                 f"{yaw_reach_bound(af):.3f} rad in 0.5 s, below the 0.9 rad the envelope demands of a "
                 f"1 rad step.")
    return "\n".join(lines)


def _verdict(failed: Sequence[tuple[str, str]]) -> str:
    return "pass" if not failed else "FAIL: " + ", ".join(name for name, _ in failed)


def block_params() -> str:
    """The firmware's parameter table for the default gain set (``tuned`` on the paper plant)."""
    from fcu.gains import default_gain_set
    from fcu.paramtable import build_param_table, markdown_table

    return markdown_table(build_param_table(default_gain_set("paper"), load_airframe()))


def block_mavlink() -> str:
    """Messages sent and accepted and the commands handled, from the bridge's tables."""
    from mavlink_bridge.describe import markdown

    return markdown()


BLOCKS: dict[str, Callable[[], str]] = {
    "params": block_params,
    "mavlink": block_mavlink,
    "loops": block_loops,
    "tables-1khz": block_tables_1khz,
    "rates": block_rates,
    "prefilter": block_prefilter,
    "highgain": block_highgain,
    "scale": block_scale,
    "nonlinear": block_nonlinear,
    **comparison.BLOCKS,  # docs/comparison.md
}


def render(text: str) -> str:
    """``text`` with every generated block rewritten; unknown block names are an error."""
    def repl(m: re.Match[str]) -> str:
        name = m.group("name")
        if name not in BLOCKS:
            raise EmulatorError(f"unknown generated block '{name}'; known: {sorted(BLOCKS)}")
        return m.group(1) + BLOCKS[name]().rstrip("\n") + "\n" + m.group(4)
    return _BLOCK.sub(repl, text)


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrite (or with ``--check`` verify) the generated blocks of the documents."""
    p = argparse.ArgumentParser(prog="python -m tools.gendocs", description=__doc__.split("\n\n")[0])
    p.add_argument("docs", nargs="*", type=Path,
                   help=f"documents (default: {[d.name for d in DEFAULT_DOCS]})")
    p.add_argument("--check", action="store_true", help="exit 1 if a document is stale")
    args = p.parse_args(argv)
    return cli.run("gendocs", lambda: _main(args))


def _main(args: argparse.Namespace) -> int:
    status = 0
    for doc in args.docs or DEFAULT_DOCS:
        text = doc.read_text(encoding="utf-8")
        new = render(text)
        if not args.check:
            doc.write_text(new, encoding="utf-8")
        elif new != text:
            stale = [m.group("name") for m, n in zip(_BLOCK.finditer(text), _BLOCK.finditer(new), strict=True)
                     if m.group("body") != n.group("body")]
            sys.stderr.write(f"gendocs: {doc} is stale in block(s) {stale}; run python -m tools.gendocs\n")
            status = 1
    return status


if __name__ == "__main__":
    raise SystemExit(main())
