"""LQR design reproduces Table 4; the prefilter gives unit DC gain (issue 2, item 3)."""

from __future__ import annotations

from typing import Any

import pytest

from fcu.design import lqr_gain, unit_dc_prefilter
from fcu.gains import build_law, load_gain_set
from fcu.laws import Law
from fcu.simulate import simulate_step
from plant.errors import ConfigError
from plant.linear import AXES, paper_plants


@pytest.mark.parametrize("axis", AXES)
def test_lqr_gain_equals_table_4(paper: dict[str, Any], axis: str) -> None:
    table = paper["gains"]["LQR"][axis]
    k = lqr_gain(paper_plants()[axis], table["Q_diag"], 1.0)
    assert [round(v, 4) for v in k] == table["K"]


def test_lqr_refuses_bad_weights() -> None:
    p = paper_plants()["pitch"]
    with pytest.raises(ConfigError, match="3 diagonal weights"):
        lqr_gain(p, [1.0, 2.0], 1.0)
    with pytest.raises(ConfigError, match=">= 0"):
        lqr_gain(p, [1.0, -2.0, 1.0], 1.0)
    with pytest.raises(ConfigError, match="R must be"):
        lqr_gain(p, [1.0, 2.0, 1.0], 0.0)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("law", [Law.PD, Law.LQR, Law.P_LQR, Law.PD_LQR, Law.PD2_LQR])
def test_prefilter_removes_steady_state_error(axis: str, law: Law) -> None:
    plants = paper_plants()
    gains = load_gain_set("paper").gains(law, axis)
    # The LQR family on yaw is very slow (rise ≈ 160 s without the outer loop), so
    # that axis is run long, at a coarser period it tolerates.
    slow = axis == "yaw" and law.uses_lqr
    run = simulate_step(plants[axis], build_law(law, gains, plants[axis], prefilter=True),
                        dt=1e-2 if slow else 1e-3, horizon_s=2000.0 if slow else 30.0)
    # Given the prefilter, when the loop has settled, then y equals the reference.
    assert run.y[-1] == pytest.approx(1.0, abs=2e-3)


def test_roll_lqr_without_prefilter_settles_at_the_papers_dc_gain() -> None:
    # Guard for REPRODUCTION.md: plain u = r - Kx on roll settles at about 1.55 r.
    p = paper_plants()["roll"]
    law = build_law(Law.LQR, load_gain_set("paper").gains(Law.LQR, "roll"), p)
    assert simulate_step(p, law, dt=1e-3, horizon_s=10.0).y[-1] == pytest.approx(1.554, abs=2e-3)
    assert 1.0 / unit_dc_prefilter(p, law.dc_form() or (1.0, 0.0, ())) == pytest.approx(1.554, abs=2e-3)


def test_prefilter_impossible_without_a_steady_state() -> None:
    # A pure integrator with no feedback has no DC gain to correct.
    p = paper_plants()["yaw"]
    with pytest.raises(ConfigError, match="prefilter impossible"):
        unit_dc_prefilter(p, (1.0, 0.0, (0.0, 0.0)))
