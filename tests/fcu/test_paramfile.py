"""The parameter file's path check, its read-only rule and its formatting (load/save round trips
are in test_params.py)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from fcu.gains import load_gain_set
from fcu.paramfile import _scalar, check_path, format_values, load_values, save_values, unwritable
from fcu.paramvalues import ParamValues
from plant.airframe import load_airframe
from plant.errors import ConfigError


def _values() -> ParamValues:
    return ParamValues.from_gains(load_gain_set("paper"), load_airframe())


def test_check_path_refuses_what_no_run_could_use(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="directory /nonexistent/dir does not exist"):
        check_path("/nonexistent/dir/x.yaml")
    with pytest.raises(ConfigError, match="is a directory"):
        check_path(tmp_path)
    plain = tmp_path / "plain"
    plain.write_text("")
    with pytest.raises(ConfigError, match="is not a directory"):
        check_path(plain / "x.yaml")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        check_path(fifo)  # would block a reader forever
    assert check_path(tmp_path / "new.yaml") is False
    assert check_path(plain) is True


def test_a_read_only_file_is_never_replaced(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    save_values(path, _values())
    path.chmod(0o444)
    before = path.stat()
    assert unwritable(path) == f"{path}: read-only file (mode 0444)"
    changed = _values().with_value("FCU_LAW", 1)
    with pytest.raises(ConfigError, match=r"read-only file \(mode 0444\): not replaced"):
        save_values(path, changed)  # even as root, whom the rename would not stop
    after = path.stat()
    assert (after.st_ino, after.st_mode, after.st_mtime_ns) == \
        (before.st_ino, before.st_mode, before.st_mtime_ns)
    assert load_values(path, _values()) == _values()  # and it still loads
    assert list(tmp_path.iterdir()) == [path]


def test_format_is_what_pyyaml_writes() -> None:
    values = _values().with_values({"PID_Z_I": 2.5e-15, "AF_G": 9.80665, "PD2_Y_D1": 1 / 3,
                                    "MIS_TAKEOFF_ALT": 2.0})
    lines = []
    for spec, value in zip(values.table, values.values, strict=True):
        entry = yaml.safe_dump({spec.name: value}, default_flow_style=False).rstrip("\n")
        assert format_values(values).count(f"\n{entry}  # ") == 1
        lines.append(entry)
    assert len(lines) == len(values.table)


@given(st.one_of(st.integers(-2**31, 2**31 - 1), st.floats(allow_nan=False, allow_infinity=False)))
def test_scalar_reads_back_as_the_same_number(value: float | int) -> None:
    text = _scalar(value)
    back = yaml.safe_load(f"x: {text}")["x"]
    assert type(back) is type(value) and (back == value or (math.isnan(back) and math.isnan(value)))
    assert text == yaml.safe_dump(value).split("\n", 1)[0]
