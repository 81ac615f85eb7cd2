"""Gain sets: the shipped paper set is Tables 2–7; bad YAML is refused clearly."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from fcu.gains import GainSet, build_law, load_gain_set
from fcu.laws import GainKind, Law
from plant.errors import ConfigError
from plant.linear import AXES, paper_plants


@pytest.mark.parametrize("law", list(Law))
@pytest.mark.parametrize("axis", AXES)
def test_paper_gain_set_is_the_papers_tables(paper: dict[str, Any], law: Law, axis: str) -> None:
    g = load_gain_set("paper").gains(law, axis)
    table = paper["gains"][law.label][axis]
    scalar = {gain.key for gain in law.gains if gain.kind is GainKind.GAIN}
    for key, value in table.items():
        if key in scalar:
            assert g[key] == value, f"{law.label} {axis} {key}"
    if law.uses_lqr:
        assert g.lqr_weights() == (tuple(paper["gains"]["LQR"][axis]["Q_diag"]), 1.0)
    assert g.prefilter is None
    assert load_gain_set("paper").prefilter is False


def test_round_trip_through_yaml(tmp_path: Path) -> None:
    gs = load_gain_set("paper")
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump(gs.to_mapping()))
    again = load_gain_set(str(path))
    assert again.entries == gs.entries


def _paper_mapping() -> dict[str, Any]:
    return load_gain_set("paper").to_mapping()


@pytest.mark.parametrize(("mutate", "match"), [
    (lambda d: d["laws"]["PD"]["roll"].update(Kq=1.0), r"unknown key\(s\) \['Kq'\]"),
    (lambda d: d["laws"]["PID"].pop("z"), "missing axis 'z'"),
    (lambda d: d["laws"]["PD"]["roll"].pop("Kd"), r"missing key\(s\) \['Kd'\]"),
    (lambda d: d["laws"]["PD"]["roll"].update(Kp="12"), "expected a number"),
    (lambda d: d["laws"]["PD"]["roll"].update(Kp=True), "expected a number"),
    (lambda d: d["laws"]["PD"]["roll"].update(Kp=float("nan")), "must be finite"),
    (lambda d: d["laws"]["LQR"]["roll"].update(R=0), "outside"),
    (lambda d: d["laws"]["LQR"]["roll"].update(Q_diag=[1, 2]), None),
    (lambda d: d.update(plant="mars"), "expected one of"),
    (lambda d: d["laws"].update(PDD={}), "unknown law"),
    (lambda d: d["laws"]["PD"]["roll"].update(deriv_filter_radps=-3), "outside"),
])
def test_bad_gain_sets_are_refused(mutate: Any, match: str | None) -> None:
    data = _paper_mapping()
    mutate(data)
    if match is None:
        # A Q of the wrong size is only detectable against the plant: at build time.
        gs = GainSet.from_mapping(data, "test.yaml")
        with pytest.raises(ConfigError, match="3 diagonal weights"):
            build_law(Law.LQR, gs.gains(Law.LQR, "roll"), paper_plants()["roll"])
        return
    with pytest.raises(ConfigError, match=match):
        GainSet.from_mapping(data, "test.yaml")


def test_unknown_shipped_set_and_missing_file(tmp_path: Path) -> None:
    shipped = r"no shipped gain set 'tunde'; shipped: \['nonlinear', 'paper', 'robust', 'tuned'\]"
    with pytest.raises(ConfigError, match=shipped):
        load_gain_set("tunde")
    with pytest.raises(ConfigError, match="cannot read"):
        load_gain_set(str(tmp_path / "nope.yaml"))
    with pytest.raises(ConfigError, match="'robust' ships one file per plant: give the plant"):
        load_gain_set("robust")
    bad = tmp_path / "bad.yaml"
    bad.write_text("laws: [1, 2")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_gain_set(str(bad))
