"""build_snapshot is the Snapshot constructor, only faster."""

from __future__ import annotations

import dataclasses

import pytest

from fcu.modes import FlightMode, VehicleState
from fcu.telemetry import SNAPSHOT_FIELDS, Snapshot, build_snapshot


def _values() -> tuple[object, ...]:
    return (1.5, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, (1.0, 2.0, 3.0, 4.0),
            (0.1, 0.2, 0.3, 0.4), (0.5, 0.6, 0.7, 0.8), 1.25, FlightMode.OFFBOARD, VehicleState.AIRBORNE,
            5, True, "paper")


def test_fields_are_the_dataclass_fields_in_order() -> None:
    assert SNAPSHOT_FIELDS == tuple(f.name for f in dataclasses.fields(Snapshot))


def test_same_object_as_the_constructor_and_still_frozen() -> None:
    fast, slow = build_snapshot(_values()), Snapshot(*_values())  # type: ignore[arg-type]
    assert fast == slow and hash(fast) == hash(slow) and repr(fast) == repr(slow)
    assert list(vars(fast)) == list(SNAPSHOT_FIELDS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.roll_rad = 1.0  # type: ignore[misc]


def test_wrong_number_of_values_is_refused() -> None:
    with pytest.raises(ValueError, match="22 fields, got 21"):
        build_snapshot(_values()[:-1])
