"""A dataclass's binary record follows its fields: a field added to the snapshot is sent, no other edit."""

from __future__ import annotations

import dataclasses
import struct
import typing
from enum import Enum
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fcu.modes import FlightMode, VehicleState
from fcu.telemetry import SNAPSHOT_FIELDS, Snapshot
from mavlink_bridge.dataclass_struct import DataclassStruct
from mavlink_bridge.telemetry import TelemetryInput
from plant.axes import PlantKind
from tests.mavlink_bridge.helpers import values_of

_F = st.floats(allow_nan=False)  # NaN breaks ==, not the record: it is checked by bits below


def strategy(hint: Any) -> st.SearchStrategy[Any]:
    return values_of(hint, _F)


def _with_extra_fields(base: type, name: str, extra: list[tuple[str, Any]], swap: dict[type, type]) -> type:
    """``base``'s fields (nested dataclasses swapped per ``swap``) plus ``extra``: a new frozen dataclass."""
    hints = typing.get_type_hints(base)
    fields = [(f.name, swap.get(hints[f.name], hints[f.name])) for f in dataclasses.fields(base)]
    return dataclasses.make_dataclass(name, fields + extra, frozen=True)


class Battery(Enum):
    OK = "ok"
    LOW = "low"


#: The snapshot with two telemetry fields more, and a telemetry input carrying it.
WiderSnapshot = _with_extra_fields(Snapshot, "WiderSnapshot",
                                   [("battery_v", float), ("battery", Battery)], {})
WiderInput = _with_extra_fields(TelemetryInput, "WiderInput", [], {Snapshot: WiderSnapshot})


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_a_snapshot_with_an_added_field_round_trips(data: st.DataObject) -> None:
    codec = DataclassStruct(WiderInput)
    inp = data.draw(strategy(WiderInput))
    record = codec.pack(inp)
    assert len(record) == codec.size
    back = codec.unpack_from(b"junk" + record, 4)
    assert back == inp and type(back.snap) is WiderSnapshot
    assert back.snap.battery_v == inp.snap.battery_v and back.snap.battery is inp.snap.battery


def test_the_format_is_the_fields_in_order() -> None:
    """Each added float is 8 more bytes of the snapshot's record: nothing else to edit."""
    plain, wider = DataclassStruct(Snapshot), DataclassStruct(WiderSnapshot)
    # 26 floats (time, kinematics, rotors, u, setpoint, its time), mode, state, law, saturated, plant,
    # the outer loop's target position and velocity and whether it flies, the mission's current
    # and reached items, the laws' terms (5 x 4), whether the instruments are on, their readings
    # and the estimate (3 + 3 + 1 + 4 x 3 + 4 + 2 floats)
    assert plain.format == "<26d2Bq?B6d?2q20d?25d"
    assert wider.format == plain.format.removesuffix("25d") + "26dB" and wider.size == plain.size + 9
    # ... then the input's mode and state, home, the top rotor speed, the mission's size, its
    # last item with a position and the PID_TUNING axes
    assert DataclassStruct(TelemetryInput).format == "<26d2Bq?B6d?2q20d?25d2B4d4q"


def test_values_come_back_bit_for_bit() -> None:
    """Floats travel as float64: NaN, inf, -0.0 and subnormals are what was sent."""

    @dataclasses.dataclass(frozen=True)
    class Floats:
        a: float
        v: tuple[float, float, float, float]

    codec = DataclassStruct(Floats)
    values = Floats(-0.0, (float("nan"), float("-inf"), 5e-324, 1.7976931348623157e308))
    back = codec.unpack_from(codec.pack(values))
    as_bits = struct.Struct("<5d").pack
    assert as_bits(back.a, *back.v) == as_bits(values.a, *values.v)


def test_enums_and_str_enums_are_sent_by_position() -> None:
    @dataclasses.dataclass(frozen=True)
    class Modes:
        mode: FlightMode
        state: VehicleState
        plant: PlantKind

    codec = DataclassStruct(Modes)
    assert codec.format == "<3B"
    assert codec.pack(Modes(FlightMode.ALTCTL, VehicleState.ARMED, PlantKind.NONLINEAR)) == bytes(
        [list(FlightMode).index(FlightMode.ALTCTL), list(VehicleState).index(VehicleState.ARMED), 1])
    back = codec.unpack_from(codec.pack(Modes(FlightMode.OFFBOARD, VehicleState.LANDING, "paper")))  # type: ignore[arg-type]
    assert back.plant is PlantKind.PAPER and back.mode is FlightMode.OFFBOARD


def test_unpacking_needs_no_constructor_but_honours_one() -> None:
    """Plain frozen dataclasses are filled directly (the same frozen object); one with
    ``__post_init__`` is built through its constructor."""
    seen: list[float] = []

    @dataclasses.dataclass(frozen=True)
    class Checked:
        x: float

        def __post_init__(self) -> None:
            seen.append(self.x)

    codec = DataclassStruct(Checked)
    assert codec.unpack_from(codec.pack(Checked(2.0))) == Checked(2.0) and seen == [2.0, 2.0, 2.0]
    snap = DataclassStruct(Snapshot)
    sent = Snapshot(*[0.5] * 13, (1.0,) * 4, (2.0,) * 4, (3.0,) * 4, 0.25,  # type: ignore[arg-type]
                    FlightMode.OFFBOARD, VehicleState.AIRBORNE, 5, True, PlantKind.NONLINEAR)
    back = snap.unpack_from(snap.pack(sent))
    assert back == sent and hash(back) == hash(sent) and sorted(vars(back)) == sorted(SNAPSHOT_FIELDS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        back.x_m = 1.0  # type: ignore[misc]


def test_a_field_the_record_cannot_hold_is_refused_when_the_codec_is_built() -> None:
    @dataclasses.dataclass(frozen=True)
    class Named:
        label: str

    @dataclasses.dataclass(frozen=True)
    class Open:
        values: tuple[float, ...]

    with pytest.raises(TypeError, match=r"Named\.label: cannot encode"):
        DataclassStruct(Named)
    with pytest.raises(TypeError, match=r"Open\.values: cannot encode"):
        DataclassStruct(Open)
    with pytest.raises(TypeError, match="not a dataclass"):
        DataclassStruct(int)


def test_a_tuple_of_the_wrong_length_is_an_error_not_a_shift() -> None:
    @dataclasses.dataclass(frozen=True)
    class Pair:
        a: tuple[float, float]
        b: tuple[float, float]

    with pytest.raises(ValueError):
        DataclassStruct(Pair).pack(Pair((1.0,), (2.0, 3.0, 4.0)))  # type: ignore[arg-type]
