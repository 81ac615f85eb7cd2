"""``tools.comparison``: ties, winners, the paper's own counts, and text that is the same on every machine."""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Iterator
from dataclasses import replace
from decimal import Decimal
from typing import Any

import numpy as np
import pytest

from fcu.gains import GainSet, load_gain_set
from fcu.laws import Law
from fcu.simulate import StepRun
from tools import comparison as cmp
from tools import gendocs
from tools import paper_tables as pt
from tools import robustness as rb
from tools.grading import METRIC_KEYS, step_metrics


def test_values_within_the_resolution_tie() -> None:
    values = {Law.PD: 0.1005, Law.PID: 0.1, Law.LQR: 0.2, Law.PD2_LQR: math.nan}
    assert cmp.winners(values, "rise_s") == [Law.PD, Law.PID]  # 0.5 ms apart: one sample
    assert cmp.winners({Law.PD: 3e-14, Law.PID: 0.0}, "overshoot_pct") == [Law.PD, Law.PID]
    assert cmp.winners({Law.PD: 0.002, Law.PID: 0.0}, "overshoot_pct") == [Law.PID]
    assert cmp.winners({Law.PD: math.inf}, "rmse") == []


def test_relative_is_table_12s_improvement() -> None:
    # Table 12, pitch rise vs PD: (0.22726 - 0.11860) / 0.22726 = 47.8 %.
    paper = pt.paper_results()["pitch"]
    assert round(cmp.relative_pct(paper["PD2-LQR"][0], paper["PD"][0]), 1) == 47.8
    assert cmp.relative_pct(0.2, 0.1) == -100.0


def test_paper_claims_counted_from_its_tables() -> None:
    """From the paper's own Tables 8–11, PD2-LQR is not best in the cells its text concedes."""
    lost = []
    for axis in cmp.TABLE_AXES:
        values = cmp._paper_values(axis)
        for key in METRIC_KEYS:
            if Law.PD2_LQR not in cmp.winners({law: v[key] for law, v in values.items()}, key):
                lost.append((axis, key))
    # §5: PID/PD/PD-LQR beat it in overshoot on pitch, roll and z; PD in RMSE on pitch and
    # roll; PD in steady-state error on yaw; PID in steady-state error on z.
    assert lost == [("pitch", "overshoot_pct"), ("pitch", "rmse"), ("roll", "overshoot_pct"),
                    ("roll", "rmse"), ("yaw", "steady_state_error"), ("z", "overshoot_pct"),
                    ("z", "steady_state_error")]


def test_j_ties_are_relative() -> None:
    assert cmp.winners_j({Law.PD: 1.0, Law.PID: 1.00001, Law.LQR: 2.0}) == [Law.PD, Law.PID]
    assert cmp.winners_j({Law.LQR: 1.00001, Law.PD: 1.0 + 1e-13}) == [Law.PD, Law.LQR]


# --- ties are reported by a fixed rule, not by the last bits --------------------------------

def test_a_tie_names_the_same_law_whichever_value_is_lower_in_the_last_bits() -> None:
    """Given two laws whose values differ by 1e-13, either way round, the verdict text is the same."""
    base = {Law.PD: 0.0285, Law.PID: 0.0301, Law.LQR: 0.0296, Law.P_LQR: 0.0289, Law.PD_LQR: 0.0285,
            Law.PD2_LQR: 0.0289}
    rows = set()
    for eps in (1e-13, -1e-13):
        for law in (Law.PD, Law.PD_LQR):
            values = {**base, law: base[law] + eps}
            assert cmp.winners(values, "rise_s") == [Law.PD, Law.P_LQR, Law.PD_LQR, Law.PD2_LQR]
            assert cmp.best_other(values, "rise_s") is Law.PD  # the first in the paper's order
            rows.add(cmp.describe(values, "rise_s"))
    assert rows == {("PD, P-LQR, PD-LQR, PD2-LQR", "tie with PD (0.0289)", True, False)}


def test_rounding_noise_is_interchangeable() -> None:
    """Steady-state errors of 4e-16 and 7e-16 (one machine's noise and another's) read the same."""
    noise = [6.661338147750939e-16, 4.440892098500626e-16, 1.1546319456101628e-14, 0.0, 6.7e-16]
    rows = set()
    for shift in range(len(noise)):
        order = noise[shift:] + noise[:shift]
        values = {Law.PD: order[0], Law.PID: 0.001221, Law.LQR: order[1], Law.P_LQR: order[2],
                  Law.PD_LQR: order[3], Law.PD2_LQR: order[4]}
        rows.add(cmp.describe(values, "steady_state_error"))
    assert rows == {("PD, LQR, P-LQR, PD-LQR, PD2-LQR", "tie with PD (< 1e-9)", True, False)}


def test_winners_come_in_the_papers_order() -> None:
    assert cmp.winners({Law.PD2_LQR: 0.0, Law.PD_LQR: 0.0, Law.PD: 0.0}, "rmse") == [
        Law.PD, Law.PD_LQR, Law.PD2_LQR]
    assert cmp.winners_j({Law.PD2_LQR: 0.5, Law.LQR: 0.5}) == [Law.LQR, Law.PD2_LQR]


def test_values_are_compared_as_printed() -> None:
    # 4 significant digits, finer where the resolution needs it (RMSE to 1e-5), none below 1e-9.
    assert cmp.shown_value(0.14148558839007241, "rmse") == Decimal("0.14149")
    assert cmp.shown_value(0.9900000008894481, "overshoot_pct") == Decimal("0.9900")
    assert cmp.shown_value(4.034838330113644e-08, "steady_state_error") == Decimal("4.0e-8")
    assert cmp.shown_value(6.661338147750939e-16, "steady_state_error") == 0
    assert cmp.shown_value(math.nan, "rise_s") is None
    # Exactly one resolution apart in print ties, though the floats' difference is 1.0000000000000009e-3.
    assert cmp.winners({Law.PD: 0.02941, Law.PID: 0.02841}, "rise_s") == [Law.PD, Law.PID]


def test_printing_has_no_digit_below_the_noise_floor() -> None:
    assert [pt.shown(v) for v in (1.0686e-09, 6.117e-08, 0.9900000008894481, 6.7e-16, math.inf)] == [
        "1e-09", "6.1e-08", "0.99", "< 1e-9", "nan"]
    assert pt.shown(0.00099996, exponent=True) == "1.000e-03"  # a carry keeps 4 digits
    assert pt.shown(2.1e-12, 2, below="0") == "0"


# --- every generated block is the same when the simulations differ in their last bits ---------

#: How each simulated sample is perturbed: (kind, direction). Each sample gets its own
#: sign (seeded from the array), times the direction, so both directions reach every
#: sample and neighbouring laws move apart rather than together.
PERTURBATIONS = [("relative", 1.0), ("relative", -1.0), ("ulp", 1.0), ("ulp", -1.0)]
#: Blocks whose runs go through ``tools.paper_tables.run_all`` or ``tools.robustness.fly``.
BLOCK_NAMES = [*cmp.BLOCKS, "tables-1khz", "rates", "prefilter"]


def _perturbed(a: np.ndarray, kind: str, direction: float) -> np.ndarray:
    rng = np.random.default_rng(zlib.crc32(a.tobytes()))
    signs = direction * np.where(rng.random(a.shape) < 0.5, -1.0, 1.0)
    return a * (1.0 + 1e-12 * signs) if kind == "relative" else np.nextafter(a, signs * np.inf)


class _Replay:
    """Stands in for the simulations: flies each run once, then hands it out perturbed.

    Replaces :func:`tools.paper_tables.run_all` (re-grading each perturbed run) and
    :func:`tools.robustness.fly`, so the comparison, its verdict, J and the robustness
    grades are all recomputed from the perturbed responses.
    """

    def __init__(self) -> None:
        self.run_all = pt.run_all
        self.fly = rb.fly
        self.tables: dict[Any, dict[str, dict[Law, pt.Cell]]] = {}
        self.flights: dict[Any, StepRun | Exception] = {}
        self.perturb: Callable[[StepRun], StepRun] = lambda run: run

    def fake_run_all(self, gains: GainSet, **kw: Any) -> dict[str, dict[Law, pt.Cell]]:
        key = (gains.name, tuple(sorted(kw.items())))
        if key not in self.tables:
            self.tables[key] = self.run_all(gains, **kw)
        out = {}
        for axis, row in self.tables[key].items():
            runs = {law: self.perturb(cell.run) for law, cell in row.items()}
            out[axis] = {law: pt.Cell(r, step_metrics(r.t_s, r.y, reference=r.reference))
                         for law, r in runs.items()}
        return out

    def fake_fly(self, gains: GainSet, law: Law, axis: str, case: rb.Case, *, dt: float = 1e-3,
                 horizon_s: float = 3.0, **kw: Any) -> StepRun:
        key = (gains.name, law, axis, case, dt, horizon_s)
        if key not in self.flights:
            try:
                self.flights[key] = self.fly(gains, law, axis, case, dt=dt, horizon_s=horizon_s, **kw)
            except Exception as exc:  # replayed as it was raised (a diverged run)
                self.flights[key] = exc
        found = self.flights[key]
        if isinstance(found, Exception):
            raise found
        return self.perturb(found)

    def render(self, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
        monkeypatch.setattr(pt, "run_all", self.fake_run_all)
        monkeypatch.setattr(rb, "fly", self.fake_fly)
        cmp.clear_cache()
        try:
            return {name: gendocs.BLOCKS[name]() for name in BLOCK_NAMES}
        finally:
            cmp.clear_cache()
            monkeypatch.undo()


@pytest.fixture(scope="module")
def replay() -> Iterator[tuple[_Replay, dict[str, str]]]:
    r = _Replay()
    with pytest.MonkeyPatch.context() as mp:
        base = r.render(mp)
    yield r, base
    cmp.clear_cache()


@pytest.mark.parametrize(("kind", "direction"), PERTURBATIONS, ids=lambda v: str(v))
def test_generated_blocks_do_not_depend_on_the_last_bits(replay: tuple[_Replay, dict[str, str]], kind: str,
                                                         direction: float,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """Given every simulated sample moved by 1e-12 relative or 1 ulp, each block's text is unchanged."""
    r, base = replay
    r.perturb = lambda run: replace(run, y=_perturbed(run.y, kind, direction),
                                    u=_perturbed(run.u, kind, direction))
    try:
        # The perturbation has teeth: it reorders values that tie (which of two equal
        # steady-state errors is the smaller), as another machine's arithmetic does.
        tuned = r.tables[(cmp.TUNED, (("rate_hz", 1000.0),))]
        moved = r.fake_run_all(load_gain_set(cmp.TUNED), rate_hz=1000.0)
        assert any(_lowest(tuned[axis], key) != _lowest(moved[axis], key)
                   for axis in tuned for key in METRIC_KEYS)
        assert r.render(monkeypatch) == base
    finally:
        r.perturb = lambda run: run


def _lowest(row: dict[Law, pt.Cell], key: str) -> Law:
    """The law a plain ``min`` of the unrounded values would call best (what the verdict must not use)."""
    return min(row, key=lambda law: getattr(row[law].metrics, key))


def test_metric_values_moved_in_their_last_bits_give_the_same_verdict() -> None:
    """Given each metric and J moved by ±1e-12 relative or 1 ulp, per law, the verdict rows are unchanged."""
    for axis in cmp.TABLE_AXES:
        tuned = cmp._tuned_values(axis)
        j = cmp.objective_values()[axis]
        for key in METRIC_KEYS:
            values = {law: v[key] for law, v in tuned.items()}
            expected = cmp.describe(values, key)
            expected_j = cmp.winners_j(j)
            for kind, direction in PERTURBATIONS:
                for law_sign in (1.0, -1.0):  # neighbouring laws moved apart, then the other way
                    signs = {law: direction * law_sign * (-1.0) ** i for i, law in enumerate(values)}
                    moved = {law: _moved(v, kind, signs[law]) for law, v in values.items()}
                    assert cmp.describe(moved, key) == expected, (axis, key, kind, direction)
                    moved_j = {law: _moved(v, kind, signs[law]) for law, v in j.items()}
                    assert cmp.winners_j(moved_j) == expected_j


def _moved(v: float, kind: str, sign: float) -> float:
    return v * (1.0 + sign * 1e-12) if kind == "relative" else float(np.nextafter(v, sign * np.inf))
