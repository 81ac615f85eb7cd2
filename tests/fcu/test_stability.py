"""The closed-loop pole check: exact against the loop it models, refuses unstable gains."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fcu.firmware import Firmware
from fcu.gains import build_law, load_gain_set
from fcu.laws import AxisMeasurement, Law
from fcu.paramfile import save_values
from fcu.paramvalues import ParamValues
from fcu.profile import hover_axis_models
from fcu.stability import axis_stability, check_core, closed_loop_matrix, format_poles
from fcu.vehicle import PaperVehicle
from plant.airframe import load_airframe
from plant.errors import ConfigError
from plant.linear import paper_plants, zoh_discretize

DT = 1e-3
SHIPPED = [("paper", "paper"), ("tuned", "paper"), ("nonlinear", "nonlinear")]


def _values(gains: str, **params: float) -> ParamValues:
    return ParamValues.from_gains(load_gain_set(gains), load_airframe()).with_values(params)


def paper_vehicle_measurements():  # type: ignore[no-untyped-def]
    return PaperVehicle(DT).measurements()


def _models(plant: str):  # type: ignore[no-untyped-def]
    return paper_plants() if plant == "paper" else hover_axis_models(load_airframe())


@pytest.mark.parametrize(("gains", "plant"), SHIPPED)
@pytest.mark.parametrize("law", list(Law))
def test_every_shipped_gain_set_is_stable(gains: str, plant: str, law: Law) -> None:
    """Given each shipped gain set, every law on every axis has its poles inside the unit
    circle at 1 kHz, so the firmware starts with the check on."""
    fw = Firmware(_values(gains, FCU_LAW=int(law)), plant)
    models = _models(plant)
    for axis, axis_law in fw.laws.items():
        s = axis_stability(axis, axis_law, models[axis], DT)
        assert s.stable, s.reason()


@pytest.mark.parametrize(("gains", "plant"), SHIPPED)
@pytest.mark.parametrize("law", list(Law))
@pytest.mark.parametrize("axis", ["roll", "z"])
def test_the_matrix_is_the_loop_the_firmware_runs(gains: str, plant: str, law: Law, axis: str) -> None:
    """Given a law and its design model stepped by ZOH, 200 ticks of ``law.update`` from a
    state equal 200 powers of the closed-loop matrix (the check is exact, not a model)."""
    model = _models(plant)[axis]
    ctl = build_law(law, load_gain_set(gains).gains(law, axis), model, prefilter=True)
    ad, bd = zoh_discretize(model.a, model.b, DT)
    rng = np.random.default_rng(3)
    x = rng.normal(size=model.a.shape[0]) * 0.1
    c = model.c[0]
    y0 = float(c @ x)
    # A reset law: the derivative filters' previous sample is y0 and their outputs 0.
    ctl.reset(AxisMeasurement(y0, tuple(x), 0.0), 0.0)
    m = closed_loop_matrix(ctl, model, DT)
    terms = ctl.linear_terms()
    z = np.zeros(m.shape[0])
    z[:x.size] = x
    if terms.kd1 or terms.kd2:
        z[x.size] = y0
    xs = x.copy()
    for _ in range(200):
        y = float(c @ xs)
        u = ctl.update(0.0, AxisMeasurement(y, tuple(xs), 0.0), DT)
        xs = ad @ xs + bd[:, 0] * u
        z = m @ z
    np.testing.assert_allclose(z[:x.size], xs, rtol=1e-7, atol=1e-12)


def test_an_unstable_gain_is_refused_naming_its_poles_and_the_check_can_be_switched_off() -> None:
    fw = Firmware(_values("tuned"), "paper")
    before, core = fw.params, fw.core
    res = fw.set_param("PD2_R_P", 1e6)
    assert (res.accepted, res.value) == (False, before.get("PD2_R_P"))
    assert res.reason == "PD2_R_P: refused, closed loop unstable on roll: poles -28.9, -1.13 (|z| > 1)"
    assert fw.params is before and fw.core is core
    res = fw.set_param("PD2_R_P", 1000.0)
    assert res.reason == "PD2_R_P: refused, closed loop unstable on roll: poles 1.01±0.314j (|z| > 1)"
    # Switched off, the same gain is flown (the failure detector then guards the flight) ...
    assert fw.set_param("FCU_STAB_CHK", 0).accepted and fw.core is core  # no rebuild for the switch
    assert fw.set_param("PD2_R_P", 1000.0).accepted
    # ... and switching it back on is refused while an unstable gain is in force.
    res = fw.set_param("FCU_STAB_CHK", 1)
    assert not res.accepted and res.reason.startswith("FCU_STAB_CHK: refused, closed loop unstable on roll")
    assert fw.set_param("PD2_R_P", before.get("PD2_R_P")).accepted
    assert fw.set_param("FCU_STAB_CHK", 1).accepted


def test_the_check_uses_the_loop_period() -> None:
    """A gain stable at 1 kHz can be unstable at 125 Hz: the check uses the loop period,
    the one given until the first tick, then the ticks' own."""
    assert not Firmware(_values("tuned"), "paper", loop_period_s=0.008).set_param("PD2_R_P", 100.0).accepted
    fw = Firmware(_values("tuned"), "paper")
    assert fw.set_param("PD2_R_P", 100.0).accepted and fw.set_param("PD2_R_P", 43.0).accepted
    fw.tick({a: AxisMeasurement(m.y, m.x, m.rate) for a, m in paper_vehicle_measurements().items()}, 0.008)
    assert not fw.set_param("PD2_R_P", 100.0).accepted


def test_a_gain_change_costs_milliseconds() -> None:
    """The check costs about a millisecond for four axes, a gain change ~15 ms (the limits
    leave room for a loaded host)."""
    fw = Firmware(_values("tuned"), "paper")
    checks, changes = [], []
    for k in range(21):
        t = time.perf_counter()
        check_core(fw.core.laws, _models("paper"), DT)
        checks.append(time.perf_counter() - t)
        t = time.perf_counter()
        fw.set_param("PD2_R_P", 10.0 + k)
        changes.append(time.perf_counter() - t)
    assert sorted(checks)[10] < 0.05 and sorted(changes)[10] < 1.0


def test_pole_formatting() -> None:
    assert format_poles([2.0 + 0j, 0.3 + 0.96j, 0.3 - 0.96j, -1.5 + 0j]) == "2, 0.3±0.96j, -1.5"


def test_unstable_values_at_start_are_refused_unless_the_check_is_off() -> None:
    with pytest.raises(ConfigError, match=r"^PD2-LQR gains refused: closed loop unstable on roll: poles .*"
                                          r"FCU_STAB_CHK 0 skips this check$"):
        Firmware(_values("tuned", PD2_R_P=1e6), "paper")
    assert Firmware(_values("tuned", PD2_R_P=1e6, FCU_STAB_CHK=0), "paper").law is Law.PD2_LQR


@pytest.mark.parametrize("check", [1, 0])
def test_fcu_refuses_an_unstable_params_file_in_one_line(tmp_path: Path, check: int) -> None:
    """Given ``--params`` with an unstable gain, ``fcu`` exits 2 with one line; with the
    check off in the file it flies (and the failure detector guards it)."""
    path = tmp_path / "params.yaml"
    save_values(path, _values("tuned", PD2_R_P=1e6, FCU_STAB_CHK=check))
    proc = subprocess.run([sys.executable, "-m", "fcu", "--params", str(path), "--duration", "0.2",
                           "--speedup", "max", "--mavlink", "none"],
                          capture_output=True, text=True, timeout=60, check=False)
    assert "Traceback" not in proc.stderr
    if check:
        assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0
        assert "gains refused: closed loop unstable on roll" in proc.stderr
    else:
        assert proc.returncode == 0, proc.stderr
