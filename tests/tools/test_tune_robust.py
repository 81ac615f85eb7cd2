"""``fcu-tune``: the starts as tasks (same results on workers as serially) and robust multi-model tuning."""

from __future__ import annotations

import math
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from fcu.gains import GainSet, load_gain_set
from fcu.laws import Law
from plant.errors import ConfigError
from tools import robustness as rb
from tools import tune as tn
from tools.dispatch import DispatchSettings, dask_available
from tools.grading import StepSpec, check_spec, passed, step_metrics

#: Small perturbations with a known outcome for the paper PD on roll: inertia and motor lag.
CASES = (rb.Case("inertia +20%", inertia_scale=1.2), rb.Case("motor τ ×2", motor_tau_scale=2.0))


def _paper(source: str = "paper") -> GainSet:
    """A paper-plant set with the unit-DC prefilter on (the firmware's default)."""
    return replace(load_gain_set(source), prefilter=True)


def _problem(law: Law = Law.PD, axis: str = "roll", cases: tuple[rb.Case, ...] = (),
             source: str = "paper") -> tn.Problem:
    return tn.build_problem(plant="paper", axis=axis, law=law, gains=_paper(source),
                            spec=StepSpec.paper(), bounds=tn.gain_bounds(), cases=cases)


def test_a_problem_and_its_starts_pickle_for_workers() -> None:
    """Given a robust problem of the nonlinear plant, its start tasks survive pickling unchanged."""
    gains = load_gain_set("nonlinear")
    problem = tn.build_problem(plant="nonlinear", axis="z", law=Law.PID, gains=gains, spec=StepSpec.paper(),
                               bounds=tn.gain_bounds(), cases=CASES[:1])
    task = tn.start_tasks(problem, starts=2, seed=3)[1]
    back = pickle.loads(pickle.dumps(task))
    assert back.problem.start == problem.start and back.problem.model_names == ("inertia +20%",)
    assert np.array_equal(back.x_start, task.x_start) and np.array_equal(back.scale, task.scale)
    entry = problem.start
    assert np.array_equal(back.problem.models[0](entry).y, problem.models[0](entry).y)


@pytest.mark.skipif(not dask_available(), reason="needs dask.distributed")
def test_starts_on_two_workers_give_the_serial_results() -> None:
    """Given two entries × two starts, when tuned on 2 local workers and serially, the results are equal."""
    problems = [_problem(Law.PD, "roll"), _problem(Law.PD, "yaw")]
    serial = tn.tune_all(problems, starts=2, seed=5, maxiter=3, dispatch=DispatchSettings(workers=0))
    lines: list[str] = []
    spread = tn.tune_all(problems, starts=2, seed=5, maxiter=3, dispatch=DispatchSettings(workers=2),
                         report=lines.append)
    for a, b in zip(serial, spread, strict=True):
        assert a.feasible == b.feasible and a.evaluations == b.evaluations
        for sa, sb in zip(a.starts, b.starts, strict=True):
            assert np.array_equal(sa.x, sb.x) and sa.j == sb.j
    assert any(line.startswith("start 4 of 4 (2 entries × 2 start(s)): done") for line in lines)
    assert sum(" done: PD " in line for line in lines) == 4


def test_robust_objective_is_the_mean_and_constraints_cover_every_plant() -> None:
    """Given the nominal plant and two perturbed ones, J is the mean of their objectives and g stacks
    the three envelopes."""
    nominal, robust = _problem(), _problem(cases=CASES)
    assert robust.model_names == ("inertia +20%", "motor τ ×2") and len(robust.flights()) == 3
    entry = robust.start
    runs = [rb.fly(_paper(), Law.PD, "roll", case) for case in (rb.NOMINAL_CASE, *CASES)]
    expected = np.mean([tn.objective(r, robust.ise_ref, robust.effort_ref, robust.effort_weight)
                        for r in runs])
    scale = np.ones(len(robust.names))
    oracle = tn._Oracle(robust, scale, lambda line: None, 1)
    j, g = oracle.values(tn._to_vector(entry, robust.names))
    assert math.isclose(j, expected, rel_tol=1e-12)
    x = tn._to_vector(entry, nominal.names)
    g_nominal = tn._Oracle(nominal, scale, lambda line: None, 1).values(x)[1]
    assert g.size == 3 * g_nominal.size and np.array_equal(g[:g_nominal.size], g_nominal)
    assert oracle.evaluations == 3


def test_a_candidate_is_feasible_only_if_every_plant_meets_the_envelope() -> None:
    """Given the tuned PD roll (fast: it meets the envelope nominally, diverges with the motor lag
    doubled), when graded robustly, then it is infeasible and the violation names the case."""
    robust = _problem(cases=CASES, source="tuned")
    x = tn._to_vector(robust.start, robust.names)
    graded = tn._grade(robust, x, 0.0)
    run = graded.run
    assert run is not None and passed(check_spec(run.t_s, run.y, step_metrics(run.t_s, run.y),
                                                 StepSpec.paper()))
    assert graded.models_passed == (False, False) and not graded.feasible
    assert graded.violation is not None and graded.violation.constraint.startswith("motor τ ×2: ")


def test_robust_tuning_finds_gains_for_every_plant(capsys: pytest.CaptureFixture[str]) -> None:
    """Given the printed PD roll (slow), when tuned robustly against both cases, then the result
    meets the envelope on each, graded independently by tools.robustness."""
    robust = _problem(cases=CASES)
    result = tn.tune(robust, maxiter=6)
    assert result.feasible and result.best.models_passed == (True, True)
    gains = _paper()
    tuned = replace(gains, entries=dict(gains.entries) | {(Law.PD, "roll"): result.best.entry})
    for case in (rb.NOMINAL_CASE, *CASES):
        run = rb.fly(tuned, Law.PD, "roll", case)
        assert passed(check_spec(run.t_s, run.y, step_metrics(run.t_s, run.y), StepSpec.paper())), case.name
    assert "perturbed plants: PASS  2 of 2 meet the spec" in tn.format_report(result, robust)


def test_robust_command_writes_the_model_set_into_the_header(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    """Given --robust with one drawn model, the report grades the perturbed plant and the written
    file's header names the draw; the drawn model is the campaign's first draw of that seed."""
    out = tmp_path / "robust.yaml"
    code = tn.main(["--axis", "roll", "--law", "pd", "--from", "paper", "--prefilter", "--robust",
                    "--models", "1", "--model-seed", "7", "--maxiter", "4", "--workers", "0", "--quiet",
                    "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "perturbed plants: PASS  1 of 1 meet the spec" in text
    header = out.read_text().splitlines()[0]
    assert ("robust: the nominal plant and 1 perturbed plant(s) drawn by tools.campaign.draw_cases "
            "with seed 7") in header
    from tools import campaign

    assert tn.robust_cases(1, 7, "paper") == campaign.draw_cases(campaign.DEFAULT_DISTRIBUTIONS, 1, 7,
                                                                 plant="paper")


def test_write_infeasible_keeps_the_least_infeasible_result(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    """Given an impossible envelope, --write-infeasible writes the set anyway, names the entry in the
    header and still exits 1."""
    spec = tmp_path / "impossible.yaml"
    spec.write_text(yaml.safe_dump({"spec": {
        "overshoot_max_pct": 10, "precision_pct": 1,
        "tuning": {"upper_envelope": {"amplitude": 1.0, "overshoot_pct": 1},
                   "lower_envelope": [{"t0": 0.0, "t1": 3.0, "y": 0.99}]}}}))
    out = tmp_path / "kept.yaml"
    code = tn.main(["--axis", "roll", "--law", "pd", "--spec", str(spec), "--maxiter", "2", "--quiet",
                    "--write-infeasible", "--out", str(out)])
    assert code == 1
    assert "wrote" in capsys.readouterr().out
    assert "# INFEASIBLE (least infeasible result kept): PD roll" in out.read_text()
    load_gain_set(str(out))


@pytest.mark.parametrize("argv", [["--axis", "roll", "--law", "pd", "--robust", "--models", "0"],
                                  ["--axis", "roll", "--law", "pd", "--workers", "-1"]])
def test_bad_robust_or_dispatch_input_is_one_line_exit_2(argv: list[str],
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert tn.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fcu-tune: ")


def test_also_from_adds_a_start_after_the_first_and_keeps_the_random_ones() -> None:
    """Given --also-from tuned, start 2 is the tuned entry and the seeded draws are those without it."""
    problem = _problem(Law.LQR, "roll")
    plain = tn.start_tasks(problem, starts=3, seed=4)
    tuned = load_gain_set("tuned")
    more = tn.start_tasks(problem, starts=3, seed=4, also=[tuned])
    assert [t.index for t in more] == [1, 2, 3, 4] and all(t.starts == 4 for t in more)
    expected = np.clip(tn._to_vector(tuned.gains(Law.LQR, "roll"), problem.names), problem.lower,
                       problem.upper)
    assert np.array_equal(more[1].x_start, expected)
    for a, b in zip([plain[0], *plain[1:]], [more[0], *more[2:]], strict=True):
        assert np.array_equal(a.x_start, b.x_start) and np.array_equal(a.scale, b.scale)


def test_corners_bound_the_input_gain_and_the_motor_lag_within_the_quantile_box() -> None:
    """Given q = 0.05, the four corners take every factor at its q or 1 - q quantile: the input gain
    low (mass, inertias high; rotor factors low) or high, each with the motor lag short or long."""
    from tools import campaign

    corners = {c.name: c for c in tn.corner_cases(0.05, "nonlinear")}
    assert sorted(corners) == sorted(f"corner gain{g} tau{t}" for g in "-+" for t in "-+")
    mass = dict(campaign.DEFAULT_DISTRIBUTIONS.factors)["mass_scale"]
    lo, hi = mass.params
    low, high = corners["corner gain- tau+"], corners["corner gain+ tau-"]
    assert math.isclose(low.mass_scale, lo + 0.95 * (hi - lo))
    assert math.isclose(high.mass_scale, lo + 0.05 * (hi - lo))
    assert low.ixx_scale > 1 and low.thrust_scale < 1 and low.drag_scale < 1
    assert high.izz_scale < 1 and high.thrust_scale > 1 and high.drag_scale > 1
    assert low.motor_tau_scale > 1 > high.motor_tau_scale
    assert corners["corner gain- tau-"].motor_tau_scale == high.motor_tau_scale
    with pytest.raises(ConfigError):
        tn.corner_cases(0.5, "paper")


def test_an_infeasible_result_failing_the_nominal_plant_gives_way_to_a_start_that_meets_it() -> None:
    """Given a result whose best gains fail even the nominal plant, the entry written is the first
    start meeting the envelope there (the --from one, then the --also-from ones); a result that meets
    the nominal plant is written as it is."""
    problem = _problem(cases=CASES)
    bad = tn._grade(problem, np.array([0.1, 0.01]), math.inf)
    assert bad.run is not None and not passed(bad.checks)
    result = tn.TuneResult(bad, False, [bad], 1, 0.0)
    nominal = replace(problem, models=(), model_names=())
    start = tn._grade(nominal, tn._to_vector(problem.start, problem.names), 0.0)
    x_tuned = tn._to_vector(load_gain_set("tuned").gains(Law.PD, "roll"), problem.names)
    written = tn.entry_to_write(problem, result, [load_gain_set("tuned")])
    assert written == (start.entry if start.feasible else tn._to_entry(problem.start, problem.names, x_tuned))
    good = tn._grade(problem, x_tuned, 0.0)
    assert passed(good.checks) and not good.feasible
    assert tn.entry_to_write(problem, tn.TuneResult(good, False, [good], 1, 0.0)) is good.entry


def test_a_rerun_header_keeps_the_commands_and_moves_the_entry_between_the_lists() -> None:
    """Given a header naming two infeasible entries, a feasible rerun of one drops it from the list,
    an infeasible one keeps it once, and the earlier commands stay first, in order."""
    previous = [tn.WRITTEN_LINE + "all 24 entries tuned (...)", "# Regenerate: fcu-tune --all --out a.yaml",
                tn.INFEASIBLE_LINE + "PD roll, LQR pitch", "# Kept the starting gains (...): LQR pitch"]
    note = "LQR pitch tuned (...)\n# Regenerate: fcu-tune --law lqr --axis pitch --out a.yaml"
    fixed = tn.rerun_header(previous, note, "LQR pitch", infeasible=False, kept=False).splitlines()
    assert fixed == ["all 24 entries tuned (...)", "# Regenerate: fcu-tune --all --out a.yaml",
                     tn.RERUN_LINE + "LQR pitch tuned (...)",
                     "# Regenerate: fcu-tune --law lqr --axis pitch --out a.yaml",
                     tn.INFEASIBLE_LINE + "PD roll"]
    still = tn.rerun_header(previous, note, "LQR pitch", infeasible=True, kept=True).splitlines()
    assert still[-2:] == [tn.INFEASIBLE_LINE + "PD roll, LQR pitch", tn.KEPT_LINE + "LQR pitch"]


def test_a_one_entry_rerun_of_a_written_set_appends_its_command_to_the_header(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Given a set written by fcu-tune, a one-entry run from it into it keeps the first command and
    adds its own after it; a run from a shipped name writes its own header alone."""
    out = tmp_path / "set.yaml"
    first = ["--axis", "roll", "--law", "pd", "--from", "paper", "--prefilter", "--maxiter", "2",
             "--workers", "0", "--quiet", "--out", str(out)]
    assert tn.main(first) == 0
    rerun = ["--axis", "yaw", "--law", "pd", "--from", str(out), "--maxiter", "2", "--workers", "0",
             "--quiet", "--out", str(out)]
    assert tn.main(rerun) == 0, capsys.readouterr().out
    header = [line for line in out.read_text().splitlines() if line.startswith("#")]
    assert [line for line in header if line.startswith("# Regenerate: ")] == [
        "# Regenerate: fcu-tune " + " ".join(first), "# Regenerate: fcu-tune " + " ".join(rerun)]
    assert header[0].startswith(tn.WRITTEN_LINE + "PD roll tuned") and header[2].startswith(
        tn.RERUN_LINE + "PD yaw tuned")
    written = load_gain_set(str(out))
    assert written.gains(Law.PD, "yaw") != _paper().gains(Law.PD, "yaw")
