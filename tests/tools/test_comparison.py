"""``tools.comparison``: ties, winners and the paper's own counts."""

from __future__ import annotations

import math

from fcu.laws import Law
from tools import comparison as cmp
from tools import paper_tables as pt
from tools.grading import METRIC_KEYS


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
