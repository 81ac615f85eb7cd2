"""The fair re-run of the paper's comparison: the six laws all tuned by ``fcu-tune``.

The generated blocks of ``docs/comparison.md`` (rewritten by
``python -m tools.gendocs``, verified by ``python -m tools.gendocs --check`` and the
test suite) come from here:

* ``comparison-gains``: the shipped ``tuned`` gain set, entry by entry;
* ``comparison-tables``: Tables 8–11's layout (rise time, settling time, overshoot,
  steady-state error, RMSE per law, one table per axis) for the tuned set on the paper
  plants at 1 kHz, each cell next to the paper's claim, plus the tuning objective J
  and the §4 verdict;
* ``comparison-table12``: Table 12's layout, the improvement of PD2-LQR over each law;
* ``comparison-verdict``: which law is best per axis and metric, for the tuned set and
  for the paper's own numbers, and the resulting answer to "does PD2-LQR still win";
* ``robustness-tuned`` / ``robustness-nonlinear``: :mod:`tools.robustness` of the tuned
  set (paper plants) and of the shipped ``nonlinear`` set.

Ties: two values closer than :data:`RESOLUTION` of their metric are equal. For times
that is the paper's ``time_precision_s`` (1 ms, also the loop period: a rise time is
only known to one sample); for the others it is well below what the §4 spec can tell
apart (1e-3 % overshoot, 1e-6 of the step in steady-state error, 1e-5 in RMSE), so that
rounding noise such as an overshoot of 3e-14 % never "wins" a metric.

The blocks must come out the same on every machine and library version, whose results
differ in the last bits. So every value is compared as printed (:func:`shown_value`:
:data:`DIGITS` significant digits, at least down to the metric's resolution, nothing
below :data:`tools.paper_tables.NOISE_FLOOR`), in exact decimal arithmetic; tied laws
are listed in the paper's order (:data:`tools.paper_tables.PAPER_ORDER`), and "the best
other law" is the first in that order of those with the lowest printed value. Nothing
is decided by which of two values equal to within rounding happens to be smaller.
Percentages are computed from the unrounded values, with values below the noise floor
taken as 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from decimal import Decimal
from functools import lru_cache

from fcu.gains import GainSet, load_gain_set
from fcu.laws import GainKind, Law
from plant.axes import AXES, Axis
from plant.config import load_package_yaml
from tools import paper_tables as pt
from tools import robustness as rb
from tools import tune as tn
from tools.grading import METRIC_KEYS, StepSpec, check_spec

#: Name of the shipped gain set compared.
TUNED = "tuned"
#: Axes in the paper's table order (Tables 8, 9, 10, 11).
TABLE_AXES: tuple[Axis, ...] = tuple(sorted(AXES, key=pt.TABLE_OF_AXIS.__getitem__))
_METRIC_TITLE = {"rise_s": "rise time, s", "settling_s": "settling time, s", "overshoot_pct": "overshoot, %",
                 "steady_state_error": "steady-state error", "rmse": "RMSE"}


def _resolution() -> dict[str, float]:
    spec = load_package_yaml("plant", "paper_data.yaml")["spec"]
    t = float(spec["time_precision_s"])
    return {"rise_s": t, "settling_s": t, "overshoot_pct": 1e-3, "steady_state_error": 1e-6, "rmse": 1e-5}


#: Values of one metric closer than this are ties (units of the metric).
RESOLUTION: dict[str, float] = _resolution()
#: Significant digits of a metric value in the tables (more where its resolution needs them).
DIGITS = 4
_ORDER = {law: i for i, law in enumerate(pt.PAPER_ORDER)}


def _paper_order(laws: Iterable[Law]) -> list[Law]:
    return sorted(laws, key=_ORDER.__getitem__)


def _resolution_of(metric: str) -> Decimal:
    return Decimal(repr(RESOLUTION[metric]))


def shown_value(v: float, metric: str) -> Decimal | None:
    """``v`` of ``metric`` exactly as the tables print it (None if not finite).

    :func:`tools.paper_tables.round_decimal` to :data:`DIGITS` significant digits, or
    down to the decimal place of :data:`RESOLUTION` ``[metric]`` if that is finer; 0 below
    the noise floor. Every comparison of this module is between these values.
    """
    return pt.round_decimal(v, DIGITS, RESOLUTION[metric])


def _metric(v: float, metric: str) -> str:
    return pt.shown(v, DIGITS, RESOLUTION[metric])


def winners(values: Mapping[Law, float], metric: str) -> list[Law]:
    """The laws whose ``metric`` is lowest (all five metrics: lower is better), ties included.

    ``values`` maps each law to its value; non-finite values never win. A law ties with
    the best if its printed value (:func:`shown_value`) is within :data:`RESOLUTION`
    ``[metric]`` of the lowest printed value. Returned in the paper's law order.
    """
    shown = {law: d for law, v in values.items() if (d := shown_value(v, metric)) is not None}
    if not shown:
        return []
    best = min(shown.values())
    return [law for law in _paper_order(shown) if shown[law] - best <= _resolution_of(metric)]


def best_other(values: Mapping[Law, float], metric: str, law: Law = Law.PD2_LQR) -> Law | None:
    """The law other than ``law`` with the lowest printed value; the first in the paper's order on a tie.

    None if no other law has a finite value.
    """
    shown = {k: d for k, v in values.items() if k is not law and (d := shown_value(v, metric)) is not None}
    if not shown:
        return None
    best = min(shown.values())
    return next(k for k in _paper_order(shown) if shown[k] == best)


def _tie(a: float, b: float, metric: str) -> bool:
    da, db = shown_value(a, metric), shown_value(b, metric)
    return da is not None and db is not None and abs(da - db) <= _resolution_of(metric)


def relative_pct(pd2: float, other: float, metric: str | None = None) -> float:
    """``100 (other − pd2) / other``: Table 12's improvement of PD2-LQR (negative: PD2-LQR worse).

    Values below the noise floor count as 0. With ``metric`` given, nan when ``other``
    is printed within :data:`RESOLUTION` of 0 (a percentage of rounding noise means
    nothing; the absolute difference is shown instead).
    """
    if metric is not None and _tie(other, 0.0, metric):
        return math.nan
    return pt.improvement_pct(pt.floored(other), pt.floored(pd2))


@lru_cache(maxsize=1)
def tuned_results() -> dict[Axis, dict[Law, pt.Cell]]:
    """The tuned set's 24 runs on the paper plants at 1 kHz (:func:`tools.paper_tables.run_all`)."""
    return pt.run_all(load_gain_set(TUNED), rate_hz=1000.0)


@lru_cache(maxsize=1)
def objective_values() -> dict[str, dict[Law, float]]:
    """J of every tuned run (:func:`tools.tune.objective` with the tuner's reference and rho)."""
    gains = load_gain_set(TUNED)
    out: dict[str, dict[Law, float]] = {}
    for axis in AXES:
        problem = tn.build_problem(plant="paper", axis=axis, law=Law.PD, gains=gains, spec=StepSpec.paper(),
                                   bounds=tn.gain_bounds())
        out[axis] = {law: tn.objective(cell.run, problem.ise_ref, problem.effort_ref, problem.effort_weight)
                     for law, cell in tuned_results()[axis].items()}
    return out


def _paper_values(axis: str) -> dict[Law, dict[str, float]]:
    paper = pt.paper_results()[axis]
    return {law: dict(zip(METRIC_KEYS, paper[law.label], strict=True)) for law in pt.PAPER_ORDER}


def _tuned_values(axis: Axis) -> dict[Law, dict[str, float]]:
    return {law: cell.metrics.as_dict() for law, cell in tuned_results()[axis].items()}


def _gain(v: float) -> str:
    """A gain of the shipped set (data, not simulated: printed as it is)."""
    return f"{v:.4g}"


def _pct(v: float) -> str:
    if not math.isfinite(v):
        return "—"
    return f"{v:+.1f} %" if abs(v) >= 0.1 else f"{v:+.2g} %"


def _versus(pd2: float, other: float, metric: str) -> str:
    """PD2-LQR's value against another's: ``tie``, a Table 12 percentage, or an absolute difference."""
    a, b = shown_value(pd2, metric), shown_value(other, metric)
    if a is None or b is None:
        return "—"
    if abs(a - b) <= _resolution_of(metric):
        return "tie"
    rel = relative_pct(pd2, other, metric)
    diff = abs(pt.floored(pd2) - pt.floored(other))
    return _pct(rel) if math.isfinite(rel) else f"{'−' if a > b else '+'}{_metric(diff, metric)} abs"


#: The derivative orders of the scalar gains (:attr:`fcu.laws.Gain.order`), in the
#: column order of :func:`block_gains`.
_GAIN_ORDERS = (0, -1, 1, 2)


def block_gains() -> str:
    """The tuned set: every entry's gains (Markdown table)."""
    gains = load_gain_set(TUNED)
    # One column per derivative order of the scalar gains, titled with the laws' keys.
    titles = [" / ".join(sorted({gain.key for law in Law for gain in law.gains if gain.order == order}))
              for order in _GAIN_ORDERS]
    lines = ["| law | axis | " + " | ".join(titles) + " | Q diagonal (R = 1) | N, rad/s |",
             "|---|---|" + "---|" * (len(titles) + 2)]
    for law in pt.PAPER_ORDER:
        orders = {gain.order for gain in law.gains}
        for axis in TABLE_AXES:
            g = gains.gains(law, axis)
            cells = [_gain(g.by_order(order)) if order in orders else "" for order in _GAIN_ORDERS]
            weights = g.lqr_weights()
            q = ", ".join(f"{v:.4g}" for v in weights[0]) if weights else ""
            filt = g.of_kind(GainKind.FILTER)
            n = f"{filt:g}" if filt else ""
            lines.append(f"| {law.label} | {axis} | " + " | ".join(cells) + f" | {q} | {n} |")
    lines.append("")
    lines.append(f"Prefilter (unit-DC reference gain) {'on' if gains.prefilter else 'off'} for every law.")
    return "\n".join(lines)


def block_tables() -> str:
    """Tables 8–11 for the tuned set: each cell tuned / paper; J and the §4 verdict."""
    spec = StepSpec.paper()
    parts = []
    for axis in TABLE_AXES:
        tuned, paper = _tuned_values(axis), _paper_values(axis)
        j = objective_values()[axis]
        lines = [f"**Table {pt.TABLE_OF_AXIS[axis]} — {axis}** (tuned / paper)", "",
                 "| law | " + " | ".join(_METRIC_TITLE[k] for k in METRIC_KEYS) + " | J | §4 spec |",
                 "|---|" + "---|" * (len(METRIC_KEYS) + 2)]
        for law in pt.PAPER_ORDER:
            cell = tuned_results()[axis][law]
            checks = check_spec(cell.run.t_s, cell.run.y, cell.metrics, spec)
            failed = [c.name for c in checks if not c.passed]
            verdict = "pass" if not failed else "FAIL: " + ", ".join(failed)
            values = " | ".join(f"{_metric(tuned[law][k], k)} / {_metric(paper[law][k], k)}"
                               for k in METRIC_KEYS)
            lines.append(f"| {law.label} | {values} | {_j(j[law])} | {verdict} |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def block_table12() -> str:
    """Table 12 for the tuned set: improvement of PD2-LQR over each law, %, paper's in brackets."""
    paper12 = pt.paper_improvements()
    parts = []
    for axis in TABLE_AXES:
        tuned = _tuned_values(axis)
        header = " | ".join(f"vs {law.label}" for law in pt.PAPER_ORDER[:5])
        lines = [f"**{axis}**", "", f"| metric | {header} |", "|---|" + "---|" * 5]
        for i, key in enumerate(METRIC_KEYS):
            cells = []
            for j, law in enumerate(pt.PAPER_ORDER[:5]):
                ours = _versus(tuned[Law.PD2_LQR][key], tuned[law][key], key)
                cells.append(f"{ours} ({paper12[axis][pt.IMPROVEMENT_KEYS[i]][j]})")
            lines.append(f"| {_METRIC_TITLE[key]} | " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
    parts.append("Positive: PD2-LQR lower (better) by that fraction of the other law's value, as in "
                 "Table 12; negative: PD2-LQR worse; tie: within the resolution of the metric; "
                 "\"abs\": the other law's value is 0 to within the resolution, so the absolute "
                 "difference is given (− PD2-LQR worse).")
    return "\n\n".join(parts)


def describe(values: Mapping[Law, float], metric: str) -> tuple[str, str, bool, bool]:
    """One verdict row: (best laws, PD2-LQR vs the best other law, PD2 among the best, PD2 alone best).

    Decided on the printed values only (:func:`winners`, :func:`best_other`), so values
    that differ only in their last bits give the same text.
    """
    win = winners(values, metric)
    other_law = best_other(values, metric)
    pd2 = values[Law.PD2_LQR]
    a = shown_value(pd2, metric)
    if other_law is None or a is None:
        versus = "—"
    else:
        other = values[other_law]
        b = shown_value(other, metric)
        assert b is not None  # best_other returns only a law with a finite value
        if abs(a - b) <= _resolution_of(metric):
            versus = f"tie with {other_law.label} ({_metric(pd2, metric)})"
        else:
            rel = relative_pct(pd2, other, metric)
            word = "better" if a < b else "worse"
            diff = abs(pt.floored(pd2) - pt.floored(other))
            size = _pct(abs(rel)).lstrip("+") if math.isfinite(rel) else f"by {_metric(diff, metric)}"
            versus = f"{_metric(pd2, metric)} vs {other_law.label} {_metric(other, metric)}: {word}, {size}"
    names = ", ".join(law.label for law in win)
    return names, versus, Law.PD2_LQR in win, win == [Law.PD2_LQR]


def block_verdict() -> str:
    """Who is best per axis and metric (tuned, paper) and the computed answer to "does PD2-LQR win"."""
    lines = ["| axis | metric | best, tuned set | PD2-LQR vs the best other law, tuned "
             "| best, paper's tables |", "|---|---|---|---|---|"]
    count = {"tuned": [0, 0], "paper": [0, 0]}
    lost: list[str] = []
    for axis in TABLE_AXES:
        tuned, paper = _tuned_values(axis), _paper_values(axis)
        for key in METRIC_KEYS:
            t_names, t_vs, t_in, t_alone = describe({law: v[key] for law, v in tuned.items()}, key)
            p_names, _, p_in, p_alone = describe({law: v[key] for law, v in paper.items()}, key)
            count["tuned"][0] += t_in
            count["tuned"][1] += t_alone
            count["paper"][0] += p_in
            count["paper"][1] += p_alone
            if not t_in:
                lost.append(f"{axis} {_METRIC_TITLE[key]} ({t_names})")
            lines.append(f"| {axis} | {_METRIC_TITLE[key]} | {t_names} | {t_vs} | {p_names} |")
    n = len(TABLE_AXES) * len(METRIC_KEYS)
    j = objective_values()
    j_best = {axis: winners_j(j[axis]) for axis in TABLE_AXES}
    j_pd2 = [axis for axis in TABLE_AXES if Law.PD2_LQR in j_best[axis]]
    lines += ["",
              f"**Does PD2-LQR still win?** In the paper's own Tables 8–11 PD2-LQR is best (ties "
              f"included) in {count['paper'][0]} of {n} axis × metric cells, alone in "
              f"{count['paper'][1]}. With all six laws tuned by the same method it is best in "
              f"{count['tuned'][0]} of {n}, alone in {count['tuned'][1]}."]
    if lost:
        lines.append("")
        lines.append("Where it does not win (the best law in brackets): " + "; ".join(lost) + ".")
    lines.append("")
    lines.append("On the objective every law was tuned to minimise (J, lower is better), the best law "
                 "per axis is: " + "; ".join(f"{axis} {', '.join(law.label for law in j_best[axis])} "
                                             f"(J = {_j(min(j[axis].values()))}; PD2-LQR "
                                             f"{_j(j[axis][Law.PD2_LQR])})" for axis in TABLE_AXES)
                 + f". PD2-LQR has the lowest J on {len(j_pd2)} of {len(TABLE_AXES)} axes"
                 + (f" ({', '.join(j_pd2)})." if j_pd2 else "."))
    return "\n".join(lines)


#: Relative tolerance for ties in J (its SLSQP convergence tolerance is 1e-6).
J_TIE = 1e-4
#: Significant digits of J in the tables: enough to show a relative :data:`J_TIE`.
J_DIGITS = 5


def _j(v: float) -> str:
    return pt.shown(v, J_DIGITS)


def winners_j(values: Mapping[Law, float]) -> list[Law]:
    """Laws whose objective J is lowest, within a relative :data:`J_TIE`, in the paper's order.

    Compared as printed (:data:`J_DIGITS` significant digits), like :func:`winners`.
    """
    shown = {law: d for law, v in values.items() if (d := pt.round_decimal(v, J_DIGITS)) is not None}
    if not shown:
        return []
    best = min(shown.values())
    return [law for law in _paper_order(shown) if shown[law] - best <= best * Decimal(repr(J_TIE))]


@lru_cache(maxsize=2)
def _robustness(name: str) -> dict[str, dict[Law, dict[str, rb.Outcome]]]:
    return rb.robustness(load_gain_set(name))


def _robustness_block(gains: GainSet, results: Mapping[str, Mapping[Law, Mapping[str, rb.Outcome]]]) -> str:
    head = (f"Gain set '{gains.name}' on the {gains.plant} plant"
            + (" (steps of tools.flights.STEP_AMPLITUDE)" if gains.plant == "nonlinear" else "")
            + ", 1 kHz.")
    return head + "\n\n" + rb.format_table(results)


def block_robustness_tuned() -> str:
    """Robustness of the tuned set on the paper plants (:mod:`tools.robustness`)."""
    return _robustness_block(load_gain_set(TUNED), _robustness(TUNED))


def block_robustness_nonlinear() -> str:
    """Robustness of the shipped nonlinear set on the nonlinear plant (:mod:`tools.robustness`)."""
    return _robustness_block(load_gain_set("nonlinear"), _robustness("nonlinear"))


#: Blocks of docs/comparison.md, merged into :data:`tools.gendocs.BLOCKS`.
BLOCKS: dict[str, Callable[[], str]] = {
    "comparison-gains": block_gains,
    "comparison-tables": block_tables,
    "comparison-table12": block_table12,
    "comparison-verdict": block_verdict,
    "robustness-tuned": block_robustness_tuned,
    "robustness-nonlinear": block_robustness_nonlinear,
}


def clear_cache() -> None:
    """Forget the cached runs (after the shipped gain sets change in-process, e.g. in tests)."""
    for f in (tuned_results, objective_values, _robustness):
        f.cache_clear()


__all__: Sequence[str] = ["BLOCKS", "DIGITS", "J_DIGITS", "RESOLUTION", "best_other", "block_verdict",
                          "clear_cache", "describe", "relative_pct", "shown_value", "tuned_results",
                          "winners", "winners_j"]
