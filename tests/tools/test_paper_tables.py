"""``tools/paper_tables``: the reproducible rows stay reproduced; outputs parse."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.linear import AXES
from tools import paper_tables as pt
from tools.grading import METRIC_KEYS

ROOT = Path(__file__).resolve().parents[2]

#: The 11 rows reproducible with the paper's own gains (within 2 % at 5 kHz; docs/reproduction.md).
REPRODUCIBLE = [(law, axis) for law in (Law.PD, Law.PID) for axis in AXES] + [
    (Law.LQR, "pitch"), (Law.LQR, "roll"), (Law.P_LQR, "pitch")]


@pytest.fixture(scope="module")
def results_1k() -> dict[str, dict[Law, pt.Cell]]:
    return pt.run_all(load_gain_set("paper"), rate_hz=1000.0)


@pytest.fixture(scope="module")
def results_5k() -> dict[str, dict[Law, pt.Cell]]:
    return pt.run_all(load_gain_set("paper"), rate_hz=5000.0)


def _dev(results: dict[str, dict[Law, pt.Cell]], paper: dict[str, Any], law: Law, axis: str,
         key: str) -> float:
    i = METRIC_KEYS.index(key)
    return pt.deviation_pct(getattr(results[axis][law].metrics, key),
                            paper["results"][axis][law.label][i])


@pytest.mark.parametrize(("law", "axis"), REPRODUCIBLE, ids=lambda v: getattr(v, "label", v))
@pytest.mark.parametrize("key", ["rise_s", "settling_s"])
def test_reproducible_rows_within_2pct_at_5khz(results_5k: Any, paper: dict[str, Any], law: Law,
                                               axis: str, key: str) -> None:
    assert abs(_dev(results_5k, paper, law, axis, key)) <= 2.0


@pytest.mark.parametrize(("law", "axis"), REPRODUCIBLE, ids=lambda v: getattr(v, "label", v))
@pytest.mark.parametrize("key", ["rise_s", "settling_s"])
def test_reproducible_rows_at_the_firmware_rate(results_1k: Any, paper: dict[str, Any], law: Law,
                                                axis: str, key: str) -> None:
    # At the firmware's 1 kHz every row but z PD is within 2 %; z PD's rise time is
    # 2.2 % short there (1.9 % at 10 kHz, 1.9 % in continuous time): docs/reproduction.md.
    limit = 2.5 if (law, axis, key) == (Law.PD, "z", "rise_s") else 2.0
    assert abs(_dev(results_1k, paper, law, axis, key)) <= limit


def test_z_pd_steady_state_error_pins_the_horizon(results_5k: Any, paper: dict[str, Any]) -> None:
    # |r - y(3 s)| of z PD decays exponentially with the horizon, so matching the
    # paper's 6.47e-8 to a few % is strong evidence for the 3 s horizon definition.
    assert abs(_dev(results_5k, paper, Law.PD, "z", "steady_state_error")) <= 3.0


def test_table_12_formula_matches_the_papers_own_numbers(paper: dict[str, Any]) -> None:
    results, table12 = paper["results"], paper["improvement_pct"]
    matched = mismatched = 0
    for axis in AXES:
        for i, key in enumerate(pt.IMPROVEMENT_KEYS):
            for j, law in enumerate(pt.PAPER_ORDER[:5]):
                ours = pt.improvement_pct(results[axis][law.label][i], results[axis]["PD2-LQR"][i])
                if math.isfinite(ours) and abs(ours - table12[axis][key][j]) <= 0.15:
                    matched += 1
                else:
                    mismatched += 1
    # The 14 others are the cells the paper marks "not improved" while printing a
    # positive number, and z overshoot vs P-LQR (98.6 computed, 94.2 printed).
    assert (matched, mismatched) == (86, 14)


def test_json_output_schema(tmp_path: Path) -> None:
    out = tmp_path / "t.json"
    assert pt.main(["--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert list(data) == ["roll", "pitch", "yaw", "z"]
    for axis in data.values():
        assert sorted(axis) == sorted(law.label for law in Law)
        for metrics in axis.values():
            assert list(metrics) == list(METRIC_KEYS)
            assert all(v is None or isinstance(v, float) for v in metrics.values())


def test_plots_one_png_with_a_panel_per_axis(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from tools import plots

    drawn: list[list[plots.Panel]] = []
    real = plots.write_step_figure

    def spy(panels: list[plots.Panel], path: Path, **kwargs: Any) -> None:
        drawn.append(list(panels))
        real(panels, path, **kwargs)

    monkeypatch.setattr(plots, "write_step_figure", spy)
    assert pt.main(["--plot", str(tmp_path / "steps.png")]) == 0
    assert (tmp_path / "steps.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (panels,) = drawn
    assert [p.title.split(", ")[1].split()[0] for p in panels] == list(AXES)
    assert all(sorted(c.label for c in p.curves) == sorted(law.label for law in Law) for p in panels)
    # A folder is not a file: one line, before any flight.
    assert pt.main(["--plot", str(tmp_path)]) == 2


def test_prefilter_changes_only_the_steady_state(results_1k: Any) -> None:
    with_pf = pt.run_all(load_gain_set("paper"), prefilter=True)
    roll = with_pf["roll"][Law.LQR].metrics
    base = results_1k["roll"][Law.LQR].metrics
    assert roll.rise_s == pytest.approx(base.rise_s, rel=1e-9)
    assert roll.settling_s == pytest.approx(base.settling_s, rel=1e-9)
    assert base.steady_state_error > 0.5 > 0.01 > roll.steady_state_error


@pytest.mark.parametrize(("argv", "match"), [
    (["--gains", "nosuch"], "no shipped gain set"),
    (["--gains", "nonlinear"], "is for the nonlinear plant"),
    (["--rate", "0"], "--rate must be"),
    (["--rate", "nan"], "--rate must be"),
])
def test_bad_input_gives_one_line_and_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str],
                                             match: str) -> None:
    assert pt.main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def test_runs_from_a_checkout_as_a_script() -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "paper_tables"), "--rate", "200"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "Table 8 — pitch" in proc.stdout and "Table 12" in proc.stdout
