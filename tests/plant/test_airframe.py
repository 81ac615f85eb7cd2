"""The airframe: Table 1 defaults, documented assumptions, eq 28 allocation, strict loading."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from plant.airframe import Airframe, load_airframe
from plant.errors import ConfigError


@pytest.fixture
def good() -> dict[str, Any]:
    """The fields of the shipped airframe as a plain mapping."""
    return dataclasses.asdict(load_airframe())


def write(tmp_path: Path, data: Any) -> Path:
    path = tmp_path / "airframe.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_default_airframe_is_table_1(paper: dict[str, Any]) -> None:
    table1 = paper["airframe"]
    af = load_airframe()
    assert af.mass_kg == table1["mass_kg"]
    assert af.arm_length_m == table1["arm_length_m"]
    assert af.thrust_factor_b == table1["thrust_factor_b"]
    assert af.drag_factor_d == table1["drag_factor_d"]
    assert af.ixx_kgm2 == table1["Ix_kgm2"]
    assert af.iyy_kgm2 == table1["Iy_kgm2"]
    assert af.izz_kgm2 == table1["Iz_kgm2"]
    assert af.g_mps2 == table1["g_mps2"]


def test_assumed_rotor_range_gives_hover_at_half_speed_and_thrust_to_weight_3_to_4() -> None:
    af = load_airframe()
    assert af.hover_omega_radps == pytest.approx(306.6, abs=0.05)
    assert 0.5 <= af.hover_omega_radps / af.omega_max_radps <= 0.6
    thrust_to_weight = 4 * af.thrust_factor_b * af.omega_sq_max / af.hover_thrust_n
    assert 3.0 <= thrust_to_weight <= 4.0
    assert af.omega_min_radps == 0.0
    assert af.rotor_inertia_kgm2 > 0.0
    assert af.motor_tau_s > 0.0


def test_hover_speed_balances_weight() -> None:
    af = load_airframe()
    assert 4 * af.thrust_factor_b * af.hover_omega_radps**2 == pytest.approx(
        af.mass_kg * af.g_mps2, rel=1e-14
    )
    assert af.hover_thrust_n == pytest.approx(1.2 * 9.81)


def test_allocation_matrix_is_eq_28() -> None:
    af = load_airframe()
    b, d, lb = af.thrust_factor_b, af.drag_factor_d, af.arm_length_m * af.thrust_factor_b
    w2 = np.array([1.0e4, 2.0e4, 3.0e4, 5.0e4])
    u = af.allocation_matrix() @ w2
    # eq 27, written out term by term
    assert u[0] == pytest.approx(b * w2.sum())
    assert u[1] == pytest.approx(lb * (-w2[1] + w2[3]))
    assert u[2] == pytest.approx(lb * (-w2[0] + w2[2]))
    assert u[3] == pytest.approx(d * (w2[0] - w2[1] + w2[2] - w2[3]))


def test_allocation_matrix_is_read_only() -> None:
    m = load_airframe().allocation_matrix()
    with pytest.raises(ValueError, match="read-only"):
        m[0, 0] = 1.0


def test_airframe_is_frozen() -> None:
    af = load_airframe()
    with pytest.raises(dataclasses.FrozenInstanceError):
        af.mass_kg = 2.0  # type: ignore[misc]


def test_round_trip_through_yaml_file(tmp_path: Path, good: dict[str, Any]) -> None:
    assert load_airframe(write(tmp_path, good)) == load_airframe()


def test_integers_are_accepted_and_stored_as_float(good: dict[str, Any]) -> None:
    good["mass_kg"] = 2
    af = Airframe.from_mapping(good, "test")
    assert isinstance(af.mass_kg, float)
    assert af.mass_kg == 2.0


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("mass_kg", -1.2, r"mass_kg: -1.2 is outside \(0"),
        ("mass_kg", 0.0, r"mass_kg: 0.0 is outside \(0"),
        ("izz_kgm2", math.nan, r"izz_kgm2: must be finite"),
        ("thrust_factor_b", "3e-5", r"thrust_factor_b: expected a number, got '3e-5'"),
        ("motor_tau_s", True, r"motor_tau_s: expected a number, got True"),
        ("rotor_inertia_kgm2", -1e-5, r"rotor_inertia_kgm2: -1e-05 is outside \[0"),
        ("omega_min_radps", 600.0, r"omega_min_radps \(600\) must be below omega_max_radps"),
        ("omega_max_radps", 200.0, r"below the hover speed 306.6 rad/s"),
    ],
)
def test_bad_value_gives_config_error_naming_file_and_key(
    tmp_path: Path, good: dict[str, Any], key: str, value: Any, match: str
) -> None:
    good[key] = value
    path = write(tmp_path, good)
    with pytest.raises(ConfigError, match=match) as info:
        load_airframe(path)
    assert str(path) in str(info.value)


def test_missing_key_gives_config_error(tmp_path: Path, good: dict[str, Any]) -> None:
    del good["drag_factor_d"]
    with pytest.raises(ConfigError, match="missing key 'drag_factor_d'"):
        load_airframe(write(tmp_path, good))


def test_unknown_key_gives_config_error(tmp_path: Path, good: dict[str, Any]) -> None:
    good["mass_kgs"] = 1.0  # a typo must not be silently ignored
    with pytest.raises(ConfigError, match=r"unknown key.*'mass_kgs'"):
        load_airframe(write(tmp_path, good))


def test_non_mapping_and_invalid_yaml_give_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_airframe(write(tmp_path, [1, 2, 3]))
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass_kg: [1.2\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_airframe(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_airframe(tmp_path / "missing.yaml")


def test_direct_construction_is_validated(good: dict[str, Any]) -> None:
    good["arm_length_m"] = math.inf
    with pytest.raises(ConfigError, match=r"Airframe\.arm_length_m: must be finite"):
        Airframe(**good)
