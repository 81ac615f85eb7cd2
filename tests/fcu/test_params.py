"""The parameters: the table's declarations, immutable validated values, the parameter file."""

from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from fcu.firmware import Firmware, ParamResult
from fcu.gains import GainSet, build_law, load_gain_set
from fcu.laws import Law
from fcu.paramfile import load_values, save_values
from fcu.paramspec import ParamSpec
from fcu.paramtable import GAIN_LIMIT, ParamTable, build_param_table, markdown_table
from fcu.paramvalues import ParamValues
from plant.airframe import Airframe, load_airframe
from plant.errors import ConfigError
from plant.linear import AXES, paper_plants

AF = load_airframe()
PAPER = load_gain_set("paper")


def _gain_sets() -> list[GainSet]:
    sets = [PAPER]
    if resources.files("fcu").joinpath("data", "gains_nonlinear.yaml").is_file():
        sets.append(load_gain_set("nonlinear"))
    return sets


def _values() -> ParamValues:
    return ParamValues.from_gains(PAPER, AF)


@pytest.fixture(scope="module")
def firmware() -> Firmware:
    """A paper-plant firmware; tests that only see refusals share it (a refusal changes nothing)."""
    return Firmware(_values(), "paper")


# --- the table ------------------------------------------------------------------------
@pytest.mark.parametrize("gs", _gain_sets(), ids=lambda g: g.name)
def test_names_fit_mavlink_and_are_unique(gs: GainSet) -> None:
    names = [s.name for s in build_param_table(gs, AF)]
    assert len(names) == len(set(names))
    assert all(len(n) <= 16 and re.fullmatch(r"[A-Z0-9_]+", n) for n in names)


@pytest.mark.parametrize("gs", _gain_sets(), ids=lambda g: g.name)
def test_order_is_stable_and_q_count_follows_the_gain_set(gs: GainSet) -> None:
    names = [s.name for s in build_param_table(gs, AF)]
    assert names == [s.name for s in build_param_table(gs, AF)]
    assert names[:7] == ["FCU_LAW", "FCU_PREFILT", "MIS_TAKEOFF_ALT", "MPC_LAND_SPEED",
                         "COM_OF_LOSS_T", "COM_DL_LOSS_T", "NAV_DLL_ACT"]
    for axis, letter in zip(AXES, "RPYZ", strict=True):
        n = len(gs.gains(Law.LQR, axis)["Q_diag"] or ())
        for prefix in ("LQR", "PLQR", "PDLQR", "PD2"):
            qs = [x for x in names if re.fullmatch(rf"{prefix}_{letter}_Q\d", x)]
            assert qs == [f"{prefix}_{letter}_Q{k}" for k in range(1, n + 1)]
    if gs.plant == "paper":
        assert "LQR_R_Q3" in names and "LQR_Y_Q3" not in names


def test_the_named_parameters_are_all_there() -> None:
    names = set(_values().table.names())
    expected = {"PID_R_P", "PID_R_I", "PID_R_D", "PID_R_DFLT", "PID_R_ULIM", "PD_P_P", "PD_P_D",
                "PD_P_DFLT", "LQR_Y_Q1", "LQR_Y_Q2", "LQR_Y_R", "PLQR_Z_P", "PLQR_Z_R", "PDLQR_R_P",
                "PDLQR_R_D", "PDLQR_R_DFLT", "PDLQR_R_Q3", "PD2_P_P", "PD2_P_D1", "PD2_P_D2",
                "PD2_P_DFLT", "PD2_P_Q1", "PD2_P_R", "MIS_TAKEOFF_ALT", "AF_MASS", "AF_G"}
    assert expected <= names
    assert "SIM_RATE_HZ" not in names


def test_every_airframe_field_has_a_parameter() -> None:
    values = _values()
    af_names = [n for n in values.table.names() if n.startswith("AF_")]
    assert len(af_names) == len(fields(Airframe))
    assert values.airframe() == AF


def test_defaults_of_the_firmware_parameters() -> None:
    values = _values()
    spec = values.table.spec
    assert values.law() is Law.PD2_LQR and values.get("FCU_LAW") == 5
    assert values.get("FCU_PREFILT") == 0
    assert (values.get("MIS_TAKEOFF_ALT"), values.get("COM_OF_LOSS_T"), values.get("COM_DL_LOSS_T"),
            values.get("NAV_DLL_ACT"), values.get("MPC_LAND_SPEED")) == (2.5, 1.0, 10.0, 3, 0.7)
    assert spec("NAV_DLL_ACT").kind == "INT32" and spec("MIS_TAKEOFF_ALT").kind == "REAL32"
    assert spec("MIS_TAKEOFF_ALT").unit == "m" and spec("PID_R_DFLT").unit == "rad/s"
    assert all(isinstance(values.get(n), int if spec(n).kind == "INT32" else float)
               for n in values.table.names())


@pytest.mark.parametrize("gs", _gain_sets(), ids=lambda g: g.name)
def test_defaults_round_trip_to_the_gain_set(gs: GainSet) -> None:
    # A table of bare specs names its gain set "params" and infers the plant from the Q count.
    values = ParamValues.defaults(ParamTable(build_param_table(gs, AF).specs))
    again = values.gain_set()
    # prefilter equivalence: the set's default lives in FCU_PREFILT, no entry overrides it.
    assert again.prefilter == gs.prefilter
    assert all(g.prefilter in (None, gs.prefilter) for g in gs.entries.values())
    assert again.entries == {k: replace(g, prefilter=None) for k, g in gs.entries.items()}
    assert (again.name, again.plant) == ("params", gs.plant)
    named = ParamValues.from_gains(gs, AF).gain_set()
    assert (named.name, named.plant, named.entries) == (gs.name, gs.plant, again.entries)


def test_gain_set_follows_the_values_and_rebuilds_a_law() -> None:
    values = _values().with_values({"PID_R_DFLT": 0, "PID_R_ULIM": 2.5, "PD2_R_Q1": 10.0, "FCU_PREFILT": 1})
    gs = values.gain_set()
    assert gs.gains(Law.PID, "roll")["deriv_filter_radps"] is None
    assert gs.gains(Law.PID, "roll")["u_limit"] == 2.5
    assert gs.gains(Law.PD2_LQR, "roll")["Q_diag"] == (10.0, 32.14, 0.922)
    assert gs.gains(Law.LQR, "roll")["Q_diag"] == (3.8, 32.14, 0.922)   # the hybrids own their Q
    assert gs.prefilter is True
    law = build_law(Law.PD2_LQR, gs.gains(Law.PD2_LQR, "roll"), paper_plants()["roll"],
                    prefilter=gs.prefilter)
    assert law.prefilter != 1.0


def test_build_refuses_values_the_table_cannot_hold() -> None:
    big = replace(PAPER, entries={**PAPER.entries,
                                  (Law.PD, "roll"): PAPER.gains(Law.PD, "roll").replace(Kp=2 * GAIN_LIMIT)})
    with pytest.raises(ConfigError, match=r"PD_R_P: 2000000 is outside"):
        build_param_table(big, AF)
    override = replace(PAPER, entries={**PAPER.entries,
                                       (Law.PD, "z"): replace(PAPER.gains(Law.PD, "z"), prefilter=True)})
    with pytest.raises(ConfigError, match=r"per-entry prefilter overrides \['PD z'\]"):
        build_param_table(override, AF)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"name": "A_NAME_LONGER_THAN_16"}, "expected 1-16 characters"),
    ({"name": "fcu_law"}, "expected 1-16 characters"),
    ({"kind": "FLOAT"}, "kind must be INT32 or REAL32"),
    ({"default": 11}, r"default refused: X: 11 is outside \[0, 10\]"),
    ({"min": 5, "max": 1, "default": 3}, "min 5 is above max 1"),
    ({"min": 0.5}, "integer bounds"),
])
def test_spec_refuses_a_bad_declaration(kwargs: dict[str, object], match: str) -> None:
    base: dict[str, object] = {"name": "X", "kind": "INT32", "default": 0, "min": 0, "max": 10,
                               "unit": "", "description": "", "group": ""}
    with pytest.raises(ConfigError, match=match):
        ParamSpec(**{**base, **kwargs})  # type: ignore[arg-type]


def test_table_refuses_duplicate_names() -> None:
    spec = ParamSpec("X", "INT32", 0, 0, 1, "", "", "")
    with pytest.raises(ConfigError, match=r"duplicate name\(s\) \['X'\]"):
        ParamTable((spec, spec))


def test_index_spec_and_names_agree() -> None:
    table = _values().table
    names = table.names()
    assert len(table) == len(names) and "FCU_LAW" in table and "nope" not in table
    assert all(table.index(n) == i and table.spec(n).name == n for i, n in enumerate(names))
    assert [s.name for s in table] == names
    with pytest.raises(ConfigError, match="did you mean FCU_LAW"):
        table.index("fcu_law")


# --- changing values and refusing -----------------------------------------------------
REFUSALS = [
    ("FCU_LAW", 7, "FCU_LAW: 7 is outside [0, 5]"),
    ("FCU_LAW", -1, "FCU_LAW: -1 is outside [0, 5]"),
    ("FCU_LAW", 2.5, "FCU_LAW: 2.5 is not an integer (INT32)"),
    ("FCU_PREFILT", 2, "FCU_PREFILT: 2 is outside [0, 1]"),
    ("FD_FAIL_ACT", 2, "FD_FAIL_ACT: 2 is not one of 0 (warning only), 3 (land), 5 (terminate)"),
    ("PID_R_P", math.nan, "PID_R_P: must be finite, got nan"),
    ("PID_R_P", math.inf, "PID_R_P: must be finite, got inf"),
    ("PID_R_P", -math.inf, "PID_R_P: must be finite, got -inf"),
    ("FCU_LAW", math.nan, "FCU_LAW: must be finite, got nan"),
    ("PID_R_P", 1e7, "PID_R_P: 10000000 is outside [-1000000, 1000000]"),
    ("PID_R_P", 10**400, "PID_R_P: inf is outside [-1000000, 1000000]"),
    ("LQR_R_R", 0.0, "LQR_R_R: 0 is outside [1e-09, 1e+12]"),
    ("LQR_R_Q1", -1.0, "LQR_R_Q1: -1 is outside [0, 1e+12]"),
    ("PD_R_DFLT", -5.0, "PD_R_DFLT: -5 is outside [0, 100000]"),
    ("MIS_TAKEOFF_ALT", 0.1, "MIS_TAKEOFF_ALT: 0.1 is outside [0.5, 100]"),
    ("COM_OF_LOSS_T", 0.0, "COM_OF_LOSS_T: 0 is outside [0.1, 60]"),
    ("AF_MASS", 0.0, "AF_MASS: 0 is outside [0.001, 1000]"),
    ("PID_R_P", True, "PID_R_P: expected a number, got True"),
    ("PID_R_P", "1.0", "PID_R_P: expected a number, got '1.0'"),
    ("PID_R_P", None, "PID_R_P: expected a number, got None"),
]


@pytest.mark.parametrize(("name", "value", "reason"), REFUSALS)
def test_with_value_refuses_with_the_reason(name: str, value: object, reason: str) -> None:
    values = _values()
    before = values.as_dict()
    with pytest.raises(ConfigError) as info:
        values.with_value(name, value)
    assert str(info.value) == reason
    assert values.as_dict() == before


@pytest.mark.parametrize(("name", "value", "reason"), REFUSALS)
def test_set_param_refuses_and_keeps_the_old_value(firmware: Firmware, name: str, value: object,
                                                   reason: str) -> None:
    before = firmware.params
    old = before.get(name)
    assert firmware.set_param(name, value) == ParamResult(False, name, old, reason)
    assert firmware.params is before and firmware.params.get(name) == old


@pytest.mark.parametrize(("name", "value", "match"), [
    ("fcu_law", 1, r"^fcu_law: unknown parameter; did you mean FCU_LAW\? \(names are case-sensitive\)$"),
    ("PID_R_PP", 1, r"^PID_R_PP: unknown parameter; did you mean PID_R_P"),
    ("QQQQ", 1, r"^QQQQ: unknown parameter$"),
])
def test_set_refuses_an_unknown_name_helpfully(firmware: Firmware, name: str, value: float,
                                               match: str) -> None:
    result = firmware.set_param(name, value)
    assert not result.accepted and result.value is None
    assert re.search(match, result.reason)
    with pytest.raises(ConfigError, match=match):
        _values().with_value(name, value)
    with pytest.raises(ConfigError, match=match):
        _values().get(name)


def test_set_accepts_and_normalises() -> None:
    fw = Firmware(_values(), "paper")
    assert fw.set_param("FCU_LAW", 2.0) == ParamResult(True, "FCU_LAW", 2, "")
    assert type(fw.params.get("FCU_LAW")) is int and fw.params.law() is Law.LQR
    assert fw.set_param("PID_Z_P", np.float64(90.5)).value == 90.5
    assert type(fw.params.get("PID_Z_P")) is float
    assert fw.set_param("MIS_TAKEOFF_ALT", 10) == ParamResult(True, "MIS_TAKEOFF_ALT", 10.0, "")
    assert type(fw.params.get("MIS_TAKEOFF_ALT")) is float
    assert fw.set_param("NAV_DLL_ACT", np.int64(1)).value == 1 and type(fw.params.get("NAV_DLL_ACT")) is int
    assert fw.set_param("PID_R_P", -GAIN_LIMIT).accepted and fw.set_param("PID_R_P", GAIN_LIMIT).accepted


def test_airframe_values_are_cross_checked(firmware: Firmware) -> None:
    values = _values()
    result = firmware.set_param("AF_OMEGA_MIN", 600.0)   # above AF_OMEGA_MAX = 575
    assert not result.accepted and result.value == 0.0
    assert result.reason.startswith(
        "AF_OMEGA_MIN: 600 refused: Airframe: omega_min_radps (600) must be below omega_max_radps (575)")
    with pytest.raises(ConfigError, match="cannot lift its weight"):
        values.with_value("AF_MASS", 100.0)          # hover speed beyond AF_OMEGA_MAX
    assert values.airframe() == AF
    assert values.with_value("AF_MASS", 1.0).airframe() == replace(AF, mass_kg=1.0)


def test_values_are_immutable_and_changes_are_what_differs() -> None:
    values = _values()
    assert values.changed_since(values) == []
    with pytest.raises(dataclasses.FrozenInstanceError):
        values.values = ()  # type: ignore[misc]
    changed = values.with_value("PID_R_P", 5.0).with_value("FCU_LAW", 1)
    with pytest.raises(ConfigError):
        changed.with_value("FCU_LAW", 9)                      # refused: not a change
    assert changed.with_value("MIS_TAKEOFF_ALT", 2.5) is changed  # accepted but unchanged: the same values
    assert changed.changed_since(values) == ["FCU_LAW", "PID_R_P"]  # table order
    assert values.get("PID_R_P") == PAPER.gains(Law.PID, "roll")["Kp"] and values.get("FCU_LAW") == 5
    again = changed.with_value("PID_R_P", 6.0)
    assert again.changed_since(changed) == ["PID_R_P"]
    other = ParamValues.from_gains(load_gain_set("nonlinear"), AF)
    with pytest.raises(ConfigError, match="different tables"):
        other.changed_since(values)


def test_values_are_valid_by_construction() -> None:
    table = _values().table
    defaults = tuple(s.default for s in table)
    with pytest.raises(ConfigError, match="values for"):
        ParamValues(table, defaults[:-1])
    law = table.index("FCU_LAW")
    with pytest.raises(ConfigError, match="FCU_LAW: 9 is outside"):
        ParamValues(table, (*defaults[:law], 9, *defaults[law + 1:]))
    with pytest.raises(ConfigError, match="not a normalised INT32"):
        ParamValues(table, (*defaults[:law], 5.0, *defaults[law + 1:]))
    omega_min = table.index("AF_OMEGA_MIN")
    with pytest.raises(ConfigError, match="must be below"):
        ParamValues(table, (*defaults[:omega_min], 600.0, *defaults[omega_min + 1:]))


_NAMES = _values().table.names()


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(_NAMES),
       value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**40, 10**40),
                       st.sampled_from([1e308, -1e308, 5e-324, 0.0, -0.0, 3.0, 2.5])))
def test_with_value_stays_in_range_or_says_why(name: str, value: float) -> None:
    values = _values()
    old = values.get(name)
    spec = values.table.spec(name)
    try:
        now = values.with_value(name, value).get(name)
    except ConfigError as exc:
        assert str(exc).startswith(f"{name}: ")
        assert values.get(name) == old
    else:
        assert math.isfinite(now) and spec.min <= now <= spec.max and now == value
        assert (spec.kind == "INT32") == (type(now) is int)


# --- load and save --------------------------------------------------------------------
def test_save_load_round_trip(tmp_path: Path) -> None:
    values = _values().with_values({"FCU_LAW": 3, "PID_Z_I": 2.5e-15, "AF_G": 9.80665, "PD2_Y_D1": 1 / 3})
    path = tmp_path / "params.yaml"
    save_values(path, values)
    data = yaml.safe_load(path.read_text())
    assert list(data) == values.table.names()
    assert all(type(v) in (int, float) for v in data.values())
    fresh = _values()
    loaded = load_values(path, fresh)
    assert loaded.changed_since(fresh) == ["FCU_LAW", "PID_Z_I", "PD2_Y_D1", "AF_G"]
    assert loaded.as_dict() == values.as_dict() and loaded == values
    assert list(tmp_path.iterdir()) == [path]     # no temporary file left behind


def test_load_keeps_missing_names_and_checks_airframe_values_together(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    # AF_OMEGA_MAX = 300 alone is below the hover speed (306.6 rad/s); with AF_MASS = 1 it is not.
    path.write_text("AF_OMEGA_MAX: 300\nAF_MASS: 1\n")
    values = _values()
    with pytest.raises(ConfigError, match="AF_OMEGA_MAX: 300 refused"):
        values.with_value("AF_OMEGA_MAX", 300)
    loaded = load_values(path, values)
    assert loaded.changed_since(values) == ["AF_MASS", "AF_OMEGA_MAX"]
    assert loaded.airframe() == replace(AF, mass_kg=1.0, omega_max_radps=300.0)
    assert loaded.get("FCU_LAW") == 5
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert load_values(empty, loaded) is loaded


def test_load_lists_every_problem_and_applies_nothing(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("FCU_LAW: 7\nPID_R_P: 5.0\nfcu_prefilt: 1\nFD_FAIL_ACT: 2\nPD_R_D: .nan\n"
                    "MIS_TAKEOFF_ALT: yes\nAF_OMEGA_MIN: 700\n")
    values = _values()
    before = values.as_dict()
    with pytest.raises(ConfigError) as info:
        load_values(path, values)
    text = str(info.value)
    for line in [f"{path}:FCU_LAW: 7 is outside [0, 5]",
                 f"{path}:fcu_prefilt: unknown parameter; did you mean FCU_PREFILT?",
                 f"{path}:FD_FAIL_ACT: 2 is not one of",
                 f"{path}:PD_R_D: must be finite, got nan",
                 f"{path}:MIS_TAKEOFF_ALT: expected a number, got True"]:
        assert line in text
    assert "PID_R_P" not in text and "nothing applied" in text
    assert values.as_dict() == before


def test_load_refuses_a_cross_field_violation(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("AF_OMEGA_MIN: 500\nAF_OMEGA_MAX: 400\nPID_R_P: 5.0\n")
    values = _values()
    with pytest.raises(ConfigError, match=r"p\.yaml:AF_OMEGA_MIN,AF_OMEGA_MAX: .* refused together"):
        load_values(path, values)
    assert values.get("PID_R_P") == PAPER.gains(Law.PID, "roll")["Kp"]


@pytest.mark.parametrize(("text", "match"), [
    ("FCU_LAW: [1\n", "not valid YAML"),
    ("- FCU_LAW\n", "expected a mapping of parameter names to values, got list"),
    ("1: 2\n", r":1: parameter names are strings"),
])
def test_load_refuses_a_malformed_file(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_values(path, _values())


def test_load_of_a_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_values(tmp_path / "absent.yaml", _values())


def test_a_failed_save_leaves_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "params.yaml"
    values = _values()
    save_values(path, values)
    old = path.read_bytes()
    values = values.with_value("FCU_LAW", 0)

    def fail(src: object, dst: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(ConfigError, match="cannot write: No space left on device"):
        save_values(path, values)
    assert path.read_bytes() == old
    assert list(tmp_path.iterdir()) == [path]
    monkeypatch.undo()
    save_values(path, values)
    assert yaml.safe_load(path.read_text())["FCU_LAW"] == 0


def test_save_keeps_the_file_mode(tmp_path: Path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text("")
    path.chmod(0o600)
    save_values(path, _values())
    assert path.stat().st_mode & 0o777 == 0o600


# --- documentation --------------------------------------------------------------------
def test_markdown_table_has_one_row_per_parameter() -> None:
    specs = build_param_table(PAPER, AF)
    text = markdown_table(specs)
    lines = text.splitlines()
    assert lines[0] == "| name | type | default | min | max | unit | description |"
    assert len(lines) == 2 + len(specs) and text.endswith("\n")
    assert all(line.count("|") - line.count("\\|") == 8 for line in lines)
    law_row = next(line for line in lines if line.startswith("| `FCU_LAW` |"))
    assert "| INT32 | 5 | 0 | 5 |" in law_row and "5 (PD2-LQR)" in law_row
    assert any(line.startswith("| `PID_Z_I` | REAL32 | 1.7538e-15 |") for line in lines)
