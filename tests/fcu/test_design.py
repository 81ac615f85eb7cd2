"""LQR design reproduces Table 4; the prefilter gives unit DC gain."""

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
    # Guard for docs/reproduction.md: plain u = r - Kx on roll settles at about 1.55 r.
    p = paper_plants()["roll"]
    law = build_law(Law.LQR, load_gain_set("paper").gains(Law.LQR, "roll"), p)
    assert simulate_step(p, law, dt=1e-3, horizon_s=10.0).y[-1] == pytest.approx(1.554, abs=2e-3)
    assert 1.0 / unit_dc_prefilter(p, law.dc_form() or (1.0, 0.0, ())) == pytest.approx(1.554, abs=2e-3)


def test_prefilter_impossible_without_a_steady_state() -> None:
    # A pure integrator with no feedback has no DC gain to correct.
    p = paper_plants()["yaw"]
    with pytest.raises(ConfigError, match="prefilter impossible"):
        unit_dc_prefilter(p, (1.0, 0.0, (0.0, 0.0)))


def _designs() -> list[tuple[str, Any, tuple[float, ...], float]]:
    """Every LQR design of the shipped gain sets: (label, design model, Q diagonal, R)."""
    from fcu.profile import profile_for
    from plant.airframe import load_airframe

    out = []
    for name in ("paper", "tuned", "nonlinear"):
        gains = load_gain_set(name)
        models = profile_for(gains.plant).design_models(load_airframe())
        for (law, axis), entry in gains.entries.items():
            if law.uses_lqr:
                q, r = entry.lqr_weights()
                out.append((f"{name} {law.label} {axis}", models[axis], q, r))
    return out


def test_lqr_gain_equals_python_control_on_every_shipped_design() -> None:
    """The firmware solves the Riccati equation with SciPy directly (it starts without
    importing python-control); python-control's ``lqr`` is the field's reference and
    gives the same K on every shipped design and on random weights."""
    import control
    import numpy as np

    designs = _designs()
    rng = np.random.default_rng(7)
    for axis, model in paper_plants().items():
        for _ in range(10):
            q = tuple(10.0 ** rng.uniform(-3, 6, model.a.shape[0]))
            designs.append((f"random {axis}", model, q, float(10.0 ** rng.uniform(-2, 2))))
    assert len(designs) > 60
    for label, model, q, r in designs:
        ours = lqr_gain(model, q, r)
        ref, _, _ = control.lqr(model.a, model.b, np.diag(q), np.array([[r]]))
        np.testing.assert_allclose(ours, np.asarray(ref).ravel(), rtol=1e-9, atol=1e-12, err_msg=label)
