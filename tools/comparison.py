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
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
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


def winners(values: Mapping[Law, float], metric: str) -> list[Law]:
    """The laws whose ``metric`` is lowest (all five metrics: lower is better), ties included.

    ``values`` maps each law to its value; non-finite values never win. A law ties with
    the best if it is within :data:`RESOLUTION` ``[metric]`` of it.
    """
    finite = {law: v for law, v in values.items() if math.isfinite(v)}
    if not finite:
        return []
    best = min(finite.values())
    return [law for law, v in finite.items() if v <= best + RESOLUTION[metric]]


def relative_pct(pd2: float, other: float, metric: str | None = None) -> float:
    """``100 (other − pd2) / other``: Table 12's improvement of PD2-LQR (negative: PD2-LQR worse).

    With ``metric`` given, nan when ``other`` is within :data:`RESOLUTION` of 0 (a
    percentage of rounding noise means nothing; the absolute difference is shown instead).
    """
    if metric is not None and abs(other) <= RESOLUTION[metric]:
        return math.nan
    return pt.improvement_pct(other, pd2)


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


def _num(v: float) -> str:
    if not math.isfinite(v):
        return "nan"
    if abs(v) < 1e-9:
        return "< 1e-9"  # rounding noise: its digits differ between float code paths
    return f"{v:.4g}"


def _pct(v: float) -> str:
    if not math.isfinite(v):
        return "—"
    return f"{v:+.1f} %" if abs(v) >= 0.1 else f"{v:+.2g} %"


def _versus(pd2: float, other: float, metric: str) -> str:
    """PD2-LQR's value against another's: ``tie``, a Table 12 percentage, or an absolute difference."""
    if abs(pd2 - other) <= RESOLUTION[metric]:
        return "tie"
    rel = relative_pct(pd2, other, metric)
    return _pct(rel) if math.isfinite(rel) else f"{'−' if pd2 > other else '+'}{_num(abs(pd2 - other))} abs"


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
            cells = [_num(g.by_order(order)) if order in orders else "" for order in _GAIN_ORDERS]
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
            values = " | ".join(f"{_num(tuned[law][k])} / {_num(paper[law][k])}" for k in METRIC_KEYS)
            lines.append(f"| {law.label} | {values} | {j[law]:.4g} | {verdict} |")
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


def _describe(values: Mapping[Law, float], metric: str) -> tuple[str, str, bool, bool]:
    """(best laws, PD2-LQR against the best other law, PD2 among the best, PD2 alone best)."""
    win = winners(values, metric)
    others = {law: v for law, v in values.items() if law is not Law.PD2_LQR and math.isfinite(v)}
    best_other = min(others, key=others.__getitem__)
    pd2, other = values[Law.PD2_LQR], others[best_other]
    if abs(pd2 - other) <= RESOLUTION[metric]:
        versus = f"tie with {best_other.label} ({_num(pd2)})"
    else:
        rel = relative_pct(pd2, other, metric)
        word = "better" if pd2 < other else "worse"
        size = _pct(abs(rel)).lstrip("+") if math.isfinite(rel) else f"by {_num(abs(pd2 - other))}"
        versus = f"{_num(pd2)} vs {best_other.label} {_num(other)}: {word}, {size}"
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
            t_names, t_vs, t_in, t_alone = _describe({law: v[key] for law, v in tuned.items()}, key)
            p_names, _, p_in, p_alone = _describe({law: v[key] for law, v in paper.items()}, key)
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
                                             f"(J = {min(j[axis].values()):.4g}; PD2-LQR "
                                             f"{j[axis][Law.PD2_LQR]:.4g})" for axis in TABLE_AXES)
                 + f". PD2-LQR has the lowest J on {len(j_pd2)} of {len(TABLE_AXES)} axes"
                 + (f" ({', '.join(j_pd2)})." if j_pd2 else "."))
    return "\n".join(lines)


#: Relative tolerance for ties in J (its SLSQP convergence tolerance is 1e-6).
J_TIE = 1e-4


def winners_j(values: Mapping[Law, float]) -> list[Law]:
    """Laws whose objective J is lowest, within a relative :data:`J_TIE`."""
    best = min(v for v in values.values() if math.isfinite(v))
    return [law for law, v in values.items() if math.isfinite(v) and v <= best * (1.0 + J_TIE)]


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


__all__: Sequence[str] = ["BLOCKS", "RESOLUTION", "block_verdict", "clear_cache", "relative_pct",
                          "tuned_results", "winners", "winners_j"]
