"""build_snapshot is the Snapshot constructor, only faster; what is derived from the fields covers all."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fcu.modes import FlightMode, VehicleState
from fcu.telemetry import (
    FIRMWARE_FIELDS,
    FLOAT_FIELDS,
    KINEMATIC_FIELDS,
    SNAPSHOT_FIELDS,
    VECTOR_FIELDS,
    Snapshot,
    build_snapshot,
    finite_snapshot,
    snapshot_floats,
)
from plant.axes import PlantKind
from plant.state import QuadState


def _values() -> tuple[object, ...]:
    return (1.5, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, (1.0, 2.0, 3.0, 4.0),
            (0.1, 0.2, 0.3, 0.4), (0.5, 0.6, 0.7, 0.8), 1.25, FlightMode.OFFBOARD, VehicleState.AIRBORNE,
            5, True, PlantKind.PAPER, (7.0, 8.0, 9.0), (0.7, 0.8, 0.9), True, 3, 2,
            (0.1, 0.0, 0.0, 0.4), (1.0, 2.0, 3.0, 4.0), (0.5, 0.0, 0.0, 0.0), (-1.0, -2.0, -3.0, -4.0),
            (-0.3, -0.2, 0.0, -0.1), True, (0.01, 0.02, 0.03), (0.1, -0.2, 9.8), 10.5, (1.1, 2.1, 10.4),
            (0.2, 0.3, -0.1), (0.01, -0.02, 0.3), (0.001, 0.002, 0.003), (0.01, 0.03, 0.2, 0.4),
            (0.2, 0.14))


def _fast(values: tuple[object, ...]) -> Snapshot:
    """build_snapshot of the same values: the kinematic ones through a QuadState."""
    named = dict(zip(SNAPSHOT_FIELDS, values, strict=True))
    kinematics = QuadState(**{k: named.pop(k) for k in KINEMATIC_FIELDS})  # type: ignore[arg-type]
    return build_snapshot(kinematics, **named)


def test_fields_are_the_dataclass_fields_in_order() -> None:
    assert SNAPSHOT_FIELDS == tuple(f.name for f in dataclasses.fields(Snapshot))


def test_vehicle_and_firmware_fields_split_the_snapshot() -> None:
    assert sorted(KINEMATIC_FIELDS + FIRMWARE_FIELDS) == sorted(SNAPSHOT_FIELDS)
    assert set(KINEMATIC_FIELDS) == {f.name for f in dataclasses.fields(QuadState)}
    assert FIRMWARE_FIELDS[0] == "time_s" and "plant" in FIRMWARE_FIELDS


def test_same_object_as_the_constructor_and_still_frozen() -> None:
    fast, slow = _fast(_values()), Snapshot(*_values())  # type: ignore[arg-type]
    assert fast == slow and hash(fast) == hash(slow) and repr(fast) == repr(slow)
    assert vars(fast) == vars(slow) and sorted(vars(fast)) == sorted(SNAPSHOT_FIELDS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.roll_rad = 1.0  # type: ignore[misc]


def test_wrong_fields_are_refused() -> None:
    named = dict(zip(FIRMWARE_FIELDS, range(len(FIRMWARE_FIELDS)), strict=True))
    del named["plant"]
    with pytest.raises(ValueError, match=r"missing \['plant'\], unknown \[\]"):
        build_snapshot(QuadState(), **named)
    with pytest.raises(ValueError, match=r"unknown \['z_m'\]"):
        build_snapshot(QuadState(), plant=PlantKind.PAPER, z_m=1.0, **named)


def test_every_float_is_checked() -> None:
    snap = Snapshot(*_values())  # type: ignore[arg-type]
    assert FLOAT_FIELDS[:2] == ("time_s", "roll_rad") and VECTOR_FIELDS == (
        "rotor_radps", "u", "setpoint", "target_position", "target_velocity", "ff", "p", "i", "d", "sf",
        "imu_gyro", "imu_accel", "estimate_position", "estimate_velocity", "estimate_attitude",
        "estimate_rates", "estimate_ratios", "estimate_accuracy")
    floats = snapshot_floats(snap)
    assert len(floats) == len(FLOAT_FIELDS) + 4 * 3 + 3 * 2 + 4 * 5 + 3 * 6 + 4 + 2 == 77
    assert finite_snapshot(snap)
    for name in FLOAT_FIELDS:
        assert not finite_snapshot(_replace(snap, name, math.nan)), name
    for name in VECTOR_FIELDS:
        size = len(getattr(snap, name))
        assert not finite_snapshot(_replace(snap, name, (0.0, math.inf) + (0.0,) * (size - 2))), name
    assert finite_snapshot(dataclasses.replace(snap, x_m=1e308, y_m=1e308))  # the sum overflows, no value


def _replace(snap: Snapshot, name: str, value: object) -> Snapshot:
    return dataclasses.replace(snap, **{name: value})  # type: ignore[arg-type]
