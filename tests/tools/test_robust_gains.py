"""The shipped "robust" gain sets: one file per plant, every entry meets the §4 spec on the plants
it was tuned against (the nominal one and the perturbed ones of the header's command that last
tuned the entry: an ``--all`` run, then one-entry reruns of the file).

Each entry is flown by :func:`tools.robustness.fly` (the firmware's laws, designed on the
nominal plant) and graded by :func:`tools.grading.check_spec`; no metric is hard-coded.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.axes import AXES
from tools import robustness as rb
from tools import tune as tn
from tools.grading import StepSpec, check_spec, passed, step_metrics

ROOT = Path(__file__).resolve().parents[2]
PLANTS = ("paper", "nonlinear")


def _header(plant: str) -> list[str]:
    path = ROOT / "fcu" / "data" / f"gains_robust_{plant}.yaml"
    return [line for line in path.read_text(encoding="utf-8").splitlines() if line.startswith("#")]


def _commands(plant: str) -> list[str]:
    """The header's ``# Regenerate:`` commands, in the order they are run."""
    prefix = "# Regenerate: "
    return [line[len(prefix):] for line in _header(plant) if line.startswith(prefix)]


def _entries(command: str) -> set[tuple[str, str]]:
    """The entries (law label, axis) a command tunes: all with --all, else its --law and --axis."""
    if "--all" in command.split():
        return {(law.label, axis) for law in Law for axis in AXES}
    law, axis = re.search(r"--law (\S+)", command), re.search(r"--axis (\S+)", command)
    assert law and axis, command
    return {(Law.parse(law.group(1)).label, axis.group(1))}


def _cases(command: str, plant: str) -> list[rb.Case]:
    """The perturbed plants ``command`` tuned against: its --models draws and --corners."""
    n = re.search(r"--models (\d+)", command)
    seed = re.search(r"--model-seed (\d+)", command)
    corners = re.search(r"--corners ([0-9.e-]+)", command)
    drawn = tn.robust_cases(int(n.group(1)) if n else tn.DEFAULT_MODELS,
                            int(seed.group(1)) if seed else tn.DEFAULT_MODEL_SEED, plant)
    return drawn + (tn.corner_cases(float(corners.group(1)), plant) if corners else [])


def _models(plant: str, law: Law, axis: str) -> list[rb.Case]:
    """The perturbed plants the entry was tuned against: those of the last command that tuned it."""
    command = [c for c in _commands(plant) if (law.label, axis) in _entries(c)][-1]
    return _cases(command, plant)


def _infeasible(plant: str) -> set[tuple[str, str]]:
    """The entries the header lists as infeasible (law label, axis)."""
    line = next((x for x in _header(plant) if x.startswith("# INFEASIBLE")), "")
    pairs = [item.strip().rsplit(" ", 1) for item in line.split(": ", 1)[-1].split(",")] if line else []
    return {(law, axis) for law, axis in pairs}


@pytest.mark.parametrize("plant", PLANTS)
def test_robust_resolves_by_plant(plant: str) -> None:
    gains = load_gain_set("robust", plant)
    assert gains.name == "robust" and gains.plant == plant
    assert load_gain_set(f"robust_{plant}").entries == gains.entries


@pytest.mark.parametrize("plant", PLANTS)
def test_the_header_commands_are_an_all_run_then_entry_reruns_of_the_file_and_documented(plant: str) -> None:
    """The first command tunes every entry robustly into the file; each later one reruns one entry
    of the file in place (from it, into it); every one is in docs/comparison.md."""
    first, *reruns = _commands(plant)
    out = f"--out fcu/data/gains_robust_{plant}.yaml"
    assert "--all" in first and "--robust" in first and f"--plant {plant}" in first and first.endswith(out)
    for command in reruns:
        assert "--robust" in command and f"--plant {plant}" in command and command.endswith(out)
        assert f"--from fcu/data/gains_robust_{plant}.yaml" in command and len(_entries(command)) == 1
    docs = (ROOT / "docs" / "comparison.md").read_text(encoding="utf-8")
    for command in (first, *reruns):
        assert command in docs, command


@pytest.mark.parametrize("law", list(Law), ids=lambda law: law.label)
def test_every_feasible_paper_entry_meets_the_spec_on_the_plants_it_was_tuned_against(law: Law) -> None:
    """The entries the header does not list as infeasible meet the spec on the nominal plant and on
    every perturbed plant of the command; the infeasible ones at least on the nominal plant."""
    gains = load_gain_set("robust", "paper")
    spec = StepSpec.paper()
    infeasible = _infeasible("paper")
    for axis in AXES:
        models = _models("paper", law, axis)
        assert models
        for case in (rb.NOMINAL_CASE, *([] if (law.label, axis) in infeasible else models)):
            run = rb.fly(gains, law, axis, case)
            checks = check_spec(run.t_s, run.y, step_metrics(run.t_s, run.y, reference=run.reference), spec)
            assert passed(checks), (case.name, axis, [c.detail for c in checks if not c.passed])


def test_the_header_lists_the_infeasible_entries() -> None:
    assert ("PD2-LQR", "roll") not in _infeasible("paper") and all(
        law in {x.label for x in Law} and axis in AXES for law, axis in _infeasible("nonlinear"))


@pytest.mark.parametrize("law", list(Law), ids=lambda law: law.label)
def test_every_nonlinear_entry_meets_the_spec_on_the_nominal_plant(law: Law) -> None:
    gains = load_gain_set("robust", "nonlinear")
    spec = StepSpec.paper()
    for axis in AXES:
        run = rb.fly(gains, law, axis, rb.NOMINAL_CASE)
        checks = check_spec(run.t_s, run.y, step_metrics(run.t_s, run.y, reference=run.reference), spec)
        assert passed(checks), (axis, [c.detail for c in checks if not c.passed])
