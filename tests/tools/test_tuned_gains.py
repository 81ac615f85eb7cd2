"""The shipped "tuned" gain set: every entry meets the paper's §4 spec.

Each of the 24 law × axis entries is flown on its paper plant at the firmware's 1 kHz
(the firmware's own law code, :func:`fcu.simulate.simulate_step`) and graded by
:func:`tools.grading.check_spec`; no metric is hard-coded.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from fcu.gains import build_law, load_gain_set
from fcu.laws import GainKind, Law
from fcu.simulate import simulate_step
from plant.linear import AXES, paper_plants
from tools import tune as tn
from tools.grading import StepSpec, check_spec, step_metrics

TUNED = load_gain_set("tuned")


def test_the_set_loads_by_name_for_the_paper_plant() -> None:
    assert TUNED.name == "tuned"
    assert TUNED.plant == "paper"
    assert TUNED.prefilter is True


@pytest.mark.parametrize("law", list(Law), ids=lambda law: law.label)
@pytest.mark.parametrize("axis", AXES)
def test_every_entry_meets_the_spec(law: Law, axis: str) -> None:
    plant = paper_plants()[axis]
    entry = TUNED.gains(law, axis)
    run = simulate_step(plant, build_law(law, entry, plant, prefilter=TUNED.prefilter), dt=1e-3)
    checks = check_spec(run.t_s, run.y, step_metrics(run.t_s, run.y), StepSpec.paper())
    failed = [f"{c.name}: {c.detail}" for c in checks if not c.passed]
    assert not failed, failed
    lo, hi = tn.gain_bounds()
    for gain in law.gains:
        if gain.kind is GainKind.GAIN:
            assert lo <= entry[gain.key] <= hi
    if law.uses_lqr:
        weights = entry.lqr_weights()
        assert weights is not None and weights[1] == 1.0
        assert all(10.0 ** tn.LOG_Q_BOUNDS[0] * 0.999 <= q <= 10.0 ** tn.LOG_Q_BOUNDS[1] * 1.001
                   for q in weights[0])


def test_untuned_fields_are_the_paper_sets() -> None:
    """The derivative filters come from the starting set (the paper's), as documented."""
    paper = load_gain_set("paper")
    for (law, axis), entry in TUNED.entries.items():
        assert entry.of_kind(GainKind.FILTER) == paper.gains(law, axis).of_kind(GainKind.FILTER)


def test_the_documented_command_is_the_one_that_wrote_the_set() -> None:
    """The YAML header's command is the one README and docs/comparison.md tell users to run."""
    root = Path(__file__).resolve().parents[2]
    header = (root / "fcu" / "data" / "gains_tuned.yaml").read_text(encoding="utf-8").splitlines()
    command = next(line for line in header if line.startswith("# Regenerate: "))[len("# Regenerate: "):]
    assert "--all --plant paper --tune-q --prefilter" in command
    assert command.endswith("--out fcu/data/gains_tuned.yaml")
    for doc in (root / "README.md", root / "docs" / "comparison.md"):
        assert command in doc.read_text(encoding="utf-8"), doc
