"""The shipped nonlinear gain set meets the §4 spec on the nonlinear plant (issue 2, item 4)."""

from __future__ import annotations

import pytest

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.airframe import load_airframe
from plant.linear import AXES
from tools.grading import StepSpec, check_spec, step_metrics
from tools.nonlinear_gains import fly, yaw_reach_bound

AF = load_airframe()


def test_set_is_for_the_nonlinear_plant_with_prefilter() -> None:
    gs = load_gain_set("nonlinear")
    assert gs.plant == "nonlinear" and gs.prefilter is True


@pytest.mark.parametrize("law", list(Law), ids=lambda v: v.label)
@pytest.mark.parametrize("axis", AXES)
def test_nonlinear_set_meets_the_paper_spec(law: Law, axis: str) -> None:
    run = fly(law, axis, load_gain_set("nonlinear").gains(law, axis), AF, dt=1e-3)
    m = step_metrics(run.t_s, run.y, reference=run.reference)
    failed = [(c.name, c.detail) for c in check_spec(run.t_s, run.y, m, StepSpec.paper()) if not c.passed]
    assert not failed


def test_unit_yaw_step_is_physically_impossible_inside_the_envelope() -> None:
    # Why yaw is graded at 10°: full yaw authority cannot reach 0.9 rad in 0.5 s.
    demanded = max(seg.y_min for seg in StepSpec.paper().lower_envelope if seg.t0_s <= 0.5)
    assert yaw_reach_bound(AF) < demanded == 0.9
