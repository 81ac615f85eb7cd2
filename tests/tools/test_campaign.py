"""tools.campaign: deterministic draws, Wilson intervals, a small campaign serially and on 2 workers."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.errors import ConfigError
from tools import campaign as mc
from tools import robustness as rb
from tools.dispatch import DispatchSettings
from tools.grading import StepSpec

D = mc.DEFAULT_DISTRIBUTIONS


def test_draws_are_deterministic_and_a_prefix_of_a_bigger_campaign() -> None:
    five = mc.draw_cases(D, 5, seed=7)
    assert five == mc.draw_cases(D, 5, seed=7)
    assert mc.draw_cases(D, 3, seed=7) == five[:3]
    assert mc.draw_cases(D, 5, seed=8) != five
    assert [c.name for c in five] == [f"draw {k}" for k in range(5)]
    assert len({c.seed for c in five}) == 5
    for c in five:
        for name, d in D.factors:
            lo, hi = d.support
            assert lo <= getattr(c, name) <= hi
        assert (c.inertia_scale, c.noise_scale, c.motor_thrust) == (1.0, 0.0, 1.0)  # not drawn: nominal


def test_one_factor_changed_leaves_the_others_draws() -> None:
    other = mc.Distributions.of({**dict(D.factors), "mass_scale": mc.Distribution(mc.Kind.FIXED, (1.1,))})
    a, b = mc.draw_cases(D, 4, seed=3), mc.draw_cases(other, 4, seed=3)
    assert all(y.mass_scale == 1.1 for y in b)
    assert [replace(x, mass_scale=1.1) for x in a] == b


def test_the_paper_plants_refuse_the_nonlinear_only_factors(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    noisy = mc.Distributions.from_mapping({"noise_scale": {"uniform": [0.5, 1.0]}, "mass_scale": 1.1,
                                           "faulty_motor": {"choice": [1, 3]}, "motor_thrust": 0.9}, "t")
    nl = mc.draw_cases(noisy, 3, seed=1)
    assert all(0.5 <= c.noise_scale <= 1.0 and c.faulty_motor in (1, 3) and c.motor_thrust == 0.9 for c in nl)
    with pytest.raises(ConfigError, match="noise_scale, motor_thrust, faulty_motor: the paper plants"):
        mc.draw_cases(noisy, 3, seed=1, plant="paper")
    paper = mc.draw_cases(mc.Distributions.from_mapping({"mass_scale": 1.1}, "t"), 3, seed=1, plant="paper")
    assert all(c.mass_scale == 1.1 and not c.nonlinear_only for c in paper)
    windy = tmp_path / "w.yaml"
    windy.write_text("wind_east_mps: {normal: [0, 3]}\nair_drag_nspm: 1.0\n", encoding="utf-8")
    assert mc.main(["-n", "1", "--workers", "0", "--plant", "paper", "--distributions", str(windy)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the paper plants have no" in err


def test_distribution_shapes() -> None:
    import numpy as np

    rng = np.random.default_rng(0)
    logu = [mc.Distribution(mc.Kind.LOGUNIFORM, (0.5, 2.0)).draw(rng) for _ in range(4000)]
    assert 0.5 <= min(logu) and max(logu) <= 2.0
    assert abs(float(np.median(logu)) - 1.0) < 0.05  # log-uniform: the median is the geometric mean
    normal = [mc.Distribution(mc.Kind.NORMAL, (1.0, 0.1)).draw(rng) for _ in range(4000)]
    assert abs(float(np.std(normal)) - 0.1) < 0.01 and max(abs(v - 1.0) for v in normal) <= 0.3


@pytest.mark.parametrize(("data", "match"), [
    ({"mass": 1.0}, "unknown factor"),
    ({"mass_scale": {"gauss": [1, 0.1]}}, "unknown distribution"),
    ({"mass_scale": {"uniform": [0.0, 1.2]}}, "must be > 0"),
    ({"mass_scale": {"normal": [1.0, 0.5]}}, "must be > 0"),  # its -3 sd is below 0
    ({"mass_scale": {"uniform": [1.2, 0.8]}}, "lo <= hi"),
    ({"mass_scale": {"uniform": [1.0]}}, "takes 2"),
    ({"motor_thrust": {"uniform": [0.5, 1.5]}}, r"\(0, 1\]"),
    ({"faulty_motor": {"choice": [0, 1]}}, "motors 1..4"),
    ({"mass_scale": "heavy"}, "give a number"),
])
def test_bad_distributions_are_config_errors(data: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        mc.Distributions.from_mapping(data, "file.yaml")


def test_wilson_interval() -> None:
    assert mc.wilson_interval(0, 10) == (0.0, pytest.approx(0.27753, abs=1e-5))
    lo, hi = mc.wilson_interval(5, 10)
    assert (lo, hi) == (pytest.approx(0.23659, abs=1e-5), pytest.approx(0.76341, abs=1e-5))
    lo, hi = mc.wilson_interval(10, 10)
    assert (lo, hi) == (pytest.approx(1.0 - 0.27753, abs=1e-5), pytest.approx(1.0))
    assert all(math.isnan(v) for v in mc.wilson_interval(0, 0))
    with pytest.raises(ValueError):
        mc.wilson_interval(3, 2)


def _small(settings: DispatchSettings) -> mc.Campaign:
    return mc.run_campaign(load_gain_set("nonlinear"), n=3, seed=11, laws=(Law.PD, Law.PD2_LQR),
                           axes=("roll", "yaw", "z"), settings=settings)


def test_a_small_campaign_is_the_same_serially_and_on_two_workers() -> None:
    pytest.importorskip("distributed")
    seen: list[tuple[int, int]] = []
    serial = _small(DispatchSettings(workers=0))
    parallel = mc.run_campaign(load_gain_set("nonlinear"), n=3, seed=11, laws=(Law.PD, Law.PD2_LQR),
                               axes=("roll", "yaw", "z"), settings=DispatchSettings(workers=2),
                               progress=lambda d, n: seen.append((d, n)))
    assert len(serial.outcomes) == 18 and seen[-1] == (18, 18)
    assert parallel.outcomes == serial.outcomes  # every metric, bit for bit
    assert json.dumps(mc.to_json(parallel)) == json.dumps(mc.to_json(serial))
    assert mc.format_markdown(parallel) == mc.format_markdown(serial)


def test_the_summary_counts_the_outcomes() -> None:
    c = mc.run_campaign(load_gain_set("tuned"), n=4, seed=2, laws=(Law.PD, Law.LQR), axes=("pitch", "z"),
                        rate_hz=200.0, settings=DispatchSettings(workers=0))
    summary = {s.law: s for s in mc.summarize(c.tasks, c.outcomes)}
    for law in (Law.PD, Law.LQR):
        mine = [o for t, o in zip(c.tasks, c.outcomes, strict=True) if t.law is law]
        s = summary[law]
        assert s.overall.n == 8 and s.overall.passed == sum(o.passed for o in mine)
        assert sum(r.passed for r in s.by_axis.values()) == s.overall.passed
        assert s.failed_checks == {k: sum(k in o.failed for o in mine) for k in s.failed_checks}
        graded = [o.metrics.settling_s for o in mine if o.metrics is not None]
        assert sorted(v for vs in s.metrics["settling_s"].values() for v in vs) == sorted(
            v for v in graded if math.isfinite(v))
    data = mc.to_json(c)
    assert data["summary"]["PD"]["pass"]["passed"] == summary[Law.PD].overall.passed
    assert [f["draw"] for f in data["flights"]] == [k for k in range(4) for _ in range(4)]
    assert "run" not in data


def test_fixed_cases_fly_through_the_same_runner() -> None:
    """The robustness table's outcomes are run_flights' of the same tasks (one runner)."""
    gains = load_gain_set("tuned")
    cases = rb.CASES[:2]
    table = rb.robustness(gains, cases=cases, rate_hz=200.0)
    from plant.airframe import load_airframe

    tasks = mc.campaign_tasks(gains, cases, [Law.PID], ["roll"], dt=1 / 200.0, spec=StepSpec.paper(),
                              airframe=load_airframe())
    assert rb.run_flights(tasks) == [table["roll"][Law.PID][c.name] for c in cases]


def test_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    dist = tmp_path / "d.yaml"
    dist.write_text("mass_scale: {uniform: [0.9, 1.1]}\nmotor_tau_scale: 1.5\n", encoding="utf-8")
    out = tmp_path / "c.json"
    png = tmp_path / "c.png"
    argv = ["-n", "2", "--laws", "PD", "--axes", "roll,z", "--distributions", str(dist), "--workers", "0",
            "--json", str(out), "--plot", str(png), "--quiet"]
    assert mc.main(argv) == 0
    text, err = capsys.readouterr()
    assert err == "" and "| PD |" in text and "`motor_tau_scale` fixed 1.5" in text
    data = json.loads(out.read_text())
    assert data["campaign"]["flights"] == 4 and data["run"]["where"] == "serially"
    assert data["campaign"]["distributions"] == {"mass_scale": {"uniform": [0.9, 1.1]},
                                                 "motor_tau_scale": {"fixed": [1.5]}}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("argv", "match"), [
    (["--laws", "PX"], "--laws: unknown PX"),
    (["--axes", "roll,up"], "--axes: unknown up"),
    (["--gains", "paper"], "for the paper plant"),
    (["--draws", "-1"], "--draws"),
    (["--workers", "-2"], "--workers"),
    (["--distributions", "/nonexistent/d.yaml"], "d.yaml"),
    (["--json", "/nonexistent/x.json"], "--json"),
])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], match: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert mc.main(["-n", "1", "--workers", "0", *argv]) == 2  # the later option wins
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fcu-mc: error: ") and match in err, err


def test_a_windy_campaign_flies_in_the_air_it_draws(tmp_path: Path) -> None:
    windy = tmp_path / "w.yaml"
    windy.write_text("wind_east_mps: {normal: [0, 3]}\nair_drag_nspm: 1.0\n", encoding="utf-8")
    d = mc.load_distributions(windy)
    (case,) = mc.draw_cases(d, 1, seed=4)
    assert case.air_drag_nspm == 1.0 and case.wind_east_mps != 0.0 and rb.wind(case) is not None
    c = mc.run_campaign(load_gain_set("nonlinear"), n=1, seed=4, distributions=d, laws=(Law.PD,),
                        axes=("roll",), settings=DispatchSettings(workers=0))
    still = mc.run_campaign(load_gain_set("nonlinear"), n=1, seed=4, distributions=mc.Distributions(()),
                            laws=(Law.PD,), axes=("roll",), settings=DispatchSettings(workers=0))
    assert c.outcomes[0].metrics != still.outcomes[0].metrics


def test_the_documented_distributions_file_is_valid() -> None:
    import re

    from plant.config import parse_yaml

    doc = (Path(__file__).resolve().parents[2] / "docs" / "campaigns.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```yaml\n(.*?)```", doc, re.S)
    d = mc.Distributions.from_mapping(parse_yaml(block, "docs/campaigns.md"), "docs/campaigns.md")
    assert {"noise_scale", "motor_thrust", "air_drag_nspm"} <= {n for n, _ in d.factors}
    assert all(not rb.unflyable(c, "nonlinear") for c in mc.draw_cases(d, 5, seed=0))
