"""``fcu-tune``: the SLSQP tuner meets the §4 envelope, reports infeasibility, is deterministic."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from fcu.gains import build_law, load_gain_set
from fcu.laws import Law
from fcu.simulate import simulate_step
from plant.linear import AXES, paper_plants
from tools import tune as tn
from tools.grading import StepSpec, check_spec, passed, step_metrics

ROOT = Path(__file__).resolve().parents[2]


def _gains_of(path: Path, law: Law, axis: str) -> dict[str, float]:
    entry = yaml.safe_load(path.read_text())["laws"][law.label][axis]
    return {k: v for k, v in entry.items() if k != "deriv_filter_radps"}


@pytest.mark.parametrize("axis", AXES)
def test_pd_meets_the_envelope_on_every_paper_axis(axis: str, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """Given the paper's PD gains, when tuned, then the written set passes the §4 spec."""
    out = tmp_path / "g.yaml"
    code = tn.main(["--plant", "paper", "--axis", axis, "--law", "pd", "--maxiter", "8",
                    "--out", str(out), "--progress"])
    captured = capsys.readouterr()
    text = captured.out
    assert code == 0, text
    assert "feasible" in text and "INFEASIBLE" not in text
    # progress on stderr, results on stdout
    assert "start 1/1" in captured.err and "batch 1" in captured.err and "start 1/1" not in text
    assert f"entry 1 of 1 (PD {axis}): feasible; elapsed" in captured.err
    for name in ("upper envelope", "lower envelope", "precision", "overshoot"):
        assert f"PASS  {name}" in text
    # --out loads back with fcu's loader and flies as graded.
    gs = load_gain_set(out)
    paper = load_gain_set("paper")
    entry = gs.gains(Law.PD, axis)
    assert entry["deriv_filter_radps"] == paper.gains(Law.PD, axis)["deriv_filter_radps"]
    assert gs.gains(Law.PID, axis) == paper.gains(Law.PID, axis)
    lo, hi = tn.gain_bounds()
    assert lo <= entry["Kp"] <= hi and lo <= entry["Kd"] <= hi
    plant = paper_plants()[axis]
    run = simulate_step(plant, build_law(Law.PD, entry, plant), dt=1e-3)
    assert passed(check_spec(run.t_s, run.y, step_metrics(run.t_s, run.y), StepSpec.paper()))


def test_bounds_come_from_paper_data() -> None:
    assert tn.gain_bounds() == (-150.0, 150.0)


def test_impossible_envelope_is_infeasible_with_exit_1(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """A lower bound of 0.99 from t = 0 cannot be met: exit 1, the worst violation named."""
    spec = tmp_path / "impossible.yaml"
    spec.write_text(yaml.safe_dump({"spec": {
        "overshoot_max_pct": 10, "precision_pct": 1,
        "tuning": {"upper_envelope": {"amplitude": 1.0, "overshoot_pct": 1},
                   "lower_envelope": [{"t0": 0.0, "t1": 3.0, "y": 0.99}]}}}))
    out = tmp_path / "never.yaml"
    code = tn.main(["--axis", "roll", "--law", "pd", "--spec", str(spec), "--maxiter", "4",
                    "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 1
    assert "INFEASIBLE" in text
    assert "infeasible: worst violation: lower envelope [0, 3] violated by" in text
    assert "at t = 0.001 s" in text  # the first sample inside the open interval
    assert not out.exists()


def test_same_seed_same_gains(tmp_path: Path) -> None:
    """Two runs with the same seed and random starts write identical gains."""
    outs = []
    for i in range(2):
        out = tmp_path / f"g{i}.yaml"
        assert tn.main(["--axis", "yaw", "--law", "pd", "--starts", "2", "--seed", "7",
                        "--maxiter", "4", "--out", str(out)]) == 0
        outs.append(_gains_of(out, Law.PD, "yaw"))
    assert outs[0] == outs[1]


def test_random_starts_are_seeded() -> None:
    problem = tn.build_problem(plant="paper", axis="pitch", law=Law.PID, gains=load_gain_set("paper"),
                               spec=StepSpec.paper(), bounds=tn.gain_bounds())
    a = tn._starts(problem, 3, np.random.default_rng(1))
    b = tn._starts(problem, 3, np.random.default_rng(1))
    c = tn._starts(problem, 3, np.random.default_rng(2))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[1], c[1])
    assert np.array_equal(a[0], [13.9934, 7.3931, 1.7023])


def test_decision_variables() -> None:
    paper = load_gain_set("paper")
    assert tn.decision_variables(Law.PD2_LQR, paper.gains(Law.PD2_LQR, "roll")) == ["kp", "kd1", "kd2"]
    assert tn.decision_variables(Law.LQR, paper.gains(Law.LQR, "roll")) == [
        "log10_q0", "log10_q1", "log10_q2"]
    assert tn.decision_variables(Law.P_LQR, paper.gains(Law.P_LQR, "z"), tune_q=True) == [
        "kp", "log10_q0", "log10_q1"]


def test_constraints_match_check_spec() -> None:
    """The constraint vector (grading.spec_margins, strided) is >= 0 exactly when check_spec passes."""
    t = np.linspace(0.0, 3.0, 3001)
    spec = StepSpec.paper()
    for tau in (0.1, 0.25):
        y = 1.0 - np.exp(-t / tau)
        g, labels = tn.constraints(t, y, spec), tn.constraint_labels(t, y, spec)
        assert len(labels) == g.size
        ok = passed(check_spec(t, y, step_metrics(t, y), spec))
        assert bool(g.min() >= 0.0) == ok
    v = tn.worst_violation(t, 1.0 - np.exp(-t / 0.25), spec)
    assert v is not None and v.constraint == "lower envelope [0.5, 1]"
    assert v.t_s == pytest.approx(0.501)


@pytest.mark.parametrize("argv", [
    ["--axis", "roll", "--law", "nope"],
    ["--axis", "sideways", "--law", "pd"],
    ["--axis", "roll", "--law", "pd", "--from", "/nonexistent/g.yaml"],
    ["--axis", "roll", "--law", "pd", "--rate", "0"],
    ["--axis", "roll", "--law", "pd", "--plant", "nonlinear", "--from", "paper"],
    ["--all", "--axis", "roll"],
    ["--law", "pd"],
])
def test_bad_input_is_one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert tn.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("fcu-tune: error: ") and err.count("\n") == 1


def test_launcher_runs_from_a_checkout() -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "tune"), "--axis", "roll", "--law",
                           "bogus"], capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert "unknown control law" in proc.stderr


def test_nonlinear_plant_pd_roll(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--plant nonlinear flies tools.flights.fly_nonlinear and writes a nonlinear gain set."""
    out = tmp_path / "nl.yaml"
    code = tn.main(["--plant", "nonlinear", "--axis", "roll", "--law", "pd", "--maxiter", "3",
                    "--out", str(out)])
    assert code == 0, capsys.readouterr().out
    gs = load_gain_set(out)
    assert gs.plant == "nonlinear"
    assert gs.gains(Law.PD, "roll") != load_gain_set("nonlinear").gains(Law.PD, "roll")


def test_objective_is_normalised_by_a_fixed_reference_design() -> None:
    """J divides by the paper PD's ISE and effort on the axis, whatever the law and start.

    Regression: normalising by the start's own effort made J ≈ 7e4 from the
    paper's near-zero-effort LQR gains, the effort term swamping the ISE.
    """
    gains = replace(load_gain_set("paper"), prefilter=True)
    spec, bounds = StepSpec.paper(), tn.gain_bounds()
    pd = tn.build_problem(plant="paper", axis="roll", law=Law.PD, gains=gains, spec=spec, bounds=bounds)
    lqr = tn.build_problem(plant="paper", axis="roll", law=Law.LQR, gains=gains, spec=spec, bounds=bounds)
    assert (pd.ise_ref, pd.effort_ref) == (lqr.ise_ref, lqr.effort_ref)
    j_pd = tn.objective(pd.fly(pd.start), pd.ise_ref, pd.effort_ref, pd.effort_weight)
    assert j_pd == pytest.approx(1.0 + tn.DEFAULT_EFFORT_WEIGHT)
    j_lqr = tn.objective(lqr.fly(lqr.start), lqr.ise_ref, lqr.effort_ref, lqr.effort_weight)
    assert 1.0 < j_lqr < 10.0  # the slow paper LQR: more error, hardly any effort


def test_prefilter_option_is_written_with_the_command(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "g.yaml"
    assert tn.main(["--axis", "yaw", "--law", "pd", "--prefilter", "--maxiter", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    assert load_gain_set(out).prefilter is True
    text = out.read_text()
    assert "prefilter on" in text
    assert "# Regenerate: fcu-tune --axis yaw --law pd --prefilter --maxiter 2 --out" in text


def test_nonlinear_problem_flies_the_law_on_every_axis_as_the_firmware_does() -> None:
    """fcu-tune --plant nonlinear evaluates a candidate the way fly_set (the firmware) flies the set."""
    from plant.airframe import load_airframe
    from tools import flights

    gs = load_gain_set("nonlinear")
    problem = tn.build_problem(plant="nonlinear", axis="roll", law=Law.PID, gains=gs, spec=StepSpec.paper(),
                               bounds=tn.gain_bounds("paper"))
    run = problem.fly(gs.gains(Law.PID, "roll"))
    ref = flights.fly_set(gs, Law.PID, "roll", load_airframe(), dt=problem.dt_s)
    assert np.array_equal(run.y, ref.y)



def test_quiet_keeps_the_results_and_drops_the_progress(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    code = tn.main(["--plant", "paper", "--axis", "roll", "--law", "pd", "--maxiter", "2", "--quiet"])
    captured = capsys.readouterr()
    assert code in (0, 1) and captured.err == ""
    assert "PASS  overshoot" in captured.out or "FAIL  overshoot" in captured.out
