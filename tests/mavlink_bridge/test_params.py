"""The parameter protocol: read, set, refusals; the wire encoding (INT32 bytewise, REAL32 float32)."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
import pytest

from fcu.firmware import ParamResult
from fcu.gains import load_gain_set
from fcu.laws import Law
from fcu.paramspec import ParamSpec
from fcu.paramtable import ParamTable
from fcu.paramvalues import ParamValues
from mavlink_bridge.codec import mav
from mavlink_bridge.params import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    ParamServer,
    decode_value,
    encode_value,
    mav_type,
)
from plant.airframe import load_airframe
from plant.errors import ConfigError
from tests.mavlink_bridge.helpers import Peer, Rig

INT32, REAL32 = mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32


def bytewise(v: int) -> float:
    return float(struct.unpack("<f", struct.pack("<i", v))[0])


def unbytewise(f: float) -> int:
    return int(struct.unpack("<i", struct.pack("<f", f))[0])


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.step(3)
    return r


def _set(gcs: Peer, rig: Rig, name: str, value: float, kind: int) -> mav.MAVLink_message:
    gcs.send(mav.MAVLink_param_set_message(1, 1, name.encode(), value, kind))
    rig.poll()
    (echo,) = gcs.take("PARAM_VALUE")
    return echo


def test_read_by_name_and_by_index(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    rig.poll()
    (v,) = gcs.take("PARAM_VALUE")
    assert (v.param_id, v.param_value, v.param_type) == ("MIS_TAKEOFF_ALT", 2.5, REAL32)
    assert (v.param_index, v.param_count) == (rig.table.index("MIS_TAKEOFF_ALT"), len(rig.table.names()))
    gcs.send(mav.MAVLink_param_request_read_message(1, 1, b"", 0))
    rig.poll()
    (v,) = gcs.take("PARAM_VALUE")
    assert (v.param_id, v.param_index) == (rig.table.names()[0], 0)
    for bad in (mav.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1),
                mav.MAVLink_param_request_read_message(1, 1, b"", 30000),
                mav.MAVLink_param_request_read_message(1, 1, b"", -7)):
        gcs.send(bad)
    rig.poll()
    assert gcs.take("PARAM_VALUE") == []
    assert rig.bridge.stats().refused == {"unknown_param": 3}


def test_int32_travels_bytewise(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_param_request_read_message(1, 1, b"FCU_LAW", -1))
    rig.poll()
    (v,) = gcs.take("PARAM_VALUE")
    assert v.param_type == INT32
    assert unbytewise(v.param_value) == int(Law.PD2_LQR)
    assert v.param_value != float(Law.PD2_LQR)  # not a plain float cast
    echo = _set(gcs, rig, "FCU_LAW", bytewise(int(Law.PD)), INT32)
    assert (echo.param_type, unbytewise(echo.param_value)) == (INT32, int(Law.PD))
    assert rig.fw.params.get("FCU_LAW") == int(Law.PD)
    rig.step()
    assert any("PD2-LQR -> PD" in t for t in gcs.texts())


def test_set_real32_echoes_the_value_in_force(rig: Rig) -> None:
    gcs = rig.peer()
    echo = _set(gcs, rig, "MIS_TAKEOFF_ALT", 4.25, REAL32)
    assert (echo.param_id, echo.param_value, echo.param_type) == ("MIS_TAKEOFF_ALT", 4.25, REAL32)
    assert rig.fw.params.get("MIS_TAKEOFF_ALT") == 4.25
    assert gcs.texts() == []


def test_documented_bounds_are_settable_over_the_float32_wire(rig: Rig) -> None:
    """1e-9 (the minimum of every LQR R) arrives as the float32 9.9999997e-10, below the
    float64 minimum; it is the bound, accepted, and echoed as the float32 sent."""
    gcs = rig.peer()
    # The wire's bounds, not the loops they make: R = 1e-9 on the active law is refused as
    # unstable at 1 kHz (fcu.stability) unless the closed-loop check is off.
    assert rig.fw.set_param("FCU_STAB_CHK", 0).accepted
    real = [spec for spec in rig.table if spec.kind == "REAL32"]
    for name in ("PD2_R_R", "PID_Z_P", "MIS_TAKEOFF_ALT"):
        spec = rig.table.spec(name)
        for bound in (spec.min, spec.max):
            wire = struct.unpack("<f", struct.pack("<f", bound))[0]
            echo = _set(gcs, rig, name, wire, REAL32)
            assert rig.fw.params.get(name) == bound, (name, bound)
            assert echo.param_value == wire
            rig.fw.set_param(name, spec.default)
    assert all(decode_value(spec, struct.unpack("<f", struct.pack("<f", b))[0]) == b
               for spec in real for b in (spec.min, spec.max))
    assert not any("outside" in t for t in gcs.texts())


def test_refused_set_echoes_the_old_value_and_says_why(rig: Rig) -> None:
    gcs = rig.peer()
    echo = _set(gcs, rig, "FCU_LAW", bytewise(7), INT32)
    assert (echo.param_type, unbytewise(echo.param_value)) == (INT32, 5)
    assert any("FCU_LAW: 7 is outside [0, 5]" in t for t in gcs.texts())
    echo = _set(gcs, rig, "MIS_TAKEOFF_ALT", 1e6, REAL32)
    assert echo.param_value == 2.5
    assert any("MIS_TAKEOFF_ALT" in t and "outside" in t for t in gcs.texts())
    echo = _set(gcs, rig, "MIS_TAKEOFF_ALT", math.nan, REAL32)
    assert echo.param_value == 2.5
    assert any("must be finite" in t for t in gcs.texts())
    assert rig.bridge.stats().refused == {"param_refused": 2, "nan_param": 1}


def test_wrong_type_is_decoded_by_the_senders_type(rig: Rig) -> None:
    gcs = rig.peer()
    echo = _set(gcs, rig, "FCU_LAW", 2.0, REAL32)  # a client that did not fetch the type first
    assert (echo.param_type, unbytewise(echo.param_value)) == (INT32, 2)  # answered in the param's own type
    echo = _set(gcs, rig, "MIS_TAKEOFF_ALT", bytewise(3), INT32)
    assert (echo.param_type, echo.param_value) == (REAL32, 3.0)
    echo = _set(gcs, rig, "MIS_TAKEOFF_ALT", 1.0, mav.MAV_PARAM_TYPE_REAL64)
    assert echo.param_value == 3.0
    assert any("param_type 10 not supported" in t for t in gcs.texts())


def test_unknown_name_gets_a_text_but_no_echo(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_param_set_message(1, 1, b"NOPE", 1.0, REAL32))
    rig.poll()
    assert gcs.take("PARAM_VALUE") == []
    assert any("unknown parameter 'NOPE'" in t for t in gcs.texts())


def test_params_for_another_system_are_ignored(rig: Rig) -> None:
    gcs = rig.peer()
    gcs.send(mav.MAVLink_param_set_message(2, 1, b"MIS_TAKEOFF_ALT", 4.0, REAL32),
             mav.MAVLink_param_request_list_message(2, 0),
             mav.MAVLink_param_request_read_message(1, 50, b"", 0))
    rig.step(200)
    assert gcs.take("PARAM_VALUE") == [] and rig.fw.params.get("MIS_TAKEOFF_ALT") == 2.5
    assert rig.bridge.stats().not_for_us == 3


@dataclass(frozen=True)
class _OneValue:
    """Immutable values of a one-parameter table."""

    table: ParamTable
    x: float

    def get(self, name: str) -> float:
        return self.x


class _Owner:
    """Holds the values in force and replaces them on a set, as the firmware does."""

    def __init__(self) -> None:
        self.params = _OneValue(ParamTable((ParamSpec("X_ALT", "REAL32", 1.0, 0.0, 10.0, "m", "", ""),)), 1.0)

    def set_param(self, name: str, value: float) -> ParamResult:
        self.params = _OneValue(self.params.table, value)
        return ParamResult(True, name, value, "")


def test_the_server_reads_the_values_in_force_from_their_owner() -> None:
    """Given an owner whose values are replaced, each PARAM_VALUE carries the values then in force."""
    owner = _Owner()
    server: ParamServer[str] = ParamServer(owner)
    first = server.read(0, "")
    assert first is not None and (first.param_id, first.param_value, first.param_count) == ("X_ALT", 1.0, 1)
    echo = server.set("X_ALT", 2.5, REAL32).echo
    assert echo is not None and echo.param_value == 2.5
    owner.params = _OneValue(owner.params.table, 3.0)
    server.request_list("gcs")
    ((dest, msg),) = server.pump()
    assert (dest, msg.param_value) == ("gcs", 3.0) and not server.busy


def _values() -> ParamValues:
    return ParamValues.from_gains(load_gain_set("paper"), load_airframe())


# --- the wire encoding -----------------------------------------------------------------
@pytest.mark.parametrize("value", [0, 1, 5, -1, -7, -(2**31), 2**31 - 1, 123456])
def test_int32_goes_bytewise_in_the_float(value: int) -> None:
    spec = ParamSpec("X", "INT32", 0, -(2**31), 2**31 - 1, "", "", "")
    wire = encode_value(spec, value)
    assert struct.pack("<f", wire) == struct.pack("<i", value)
    assert decode_value(spec, wire) == value and type(decode_value(spec, wire)) is int


def test_int32_encoding_refuses_a_non_int32() -> None:
    spec = ParamSpec("X", "INT32", 0, 0, 1, "", "", "")
    for bad in (2.5, 2**31, math.nan):
        with pytest.raises(ConfigError, match="is not an int32"):
            encode_value(spec, bad)


def test_real32_rounds_to_float32_and_the_echo_equals_the_set() -> None:
    values = _values()
    spec = values.table.spec("PID_R_P")
    assert encode_value(spec, 0.1) == float(np.float32(0.1)) != 0.1
    wire = float(np.float32(4.2))           # what a GCS sends for 4.2
    result = values.with_value("PID_R_P", decode_value(spec, wire))
    assert result.get("PID_R_P") == wire
    assert encode_value(spec, result.get("PID_R_P")) == wire
    assert decode_value(spec, 1e300) == math.inf   # beyond float32: refused by with_value() later
    with pytest.raises(ConfigError, match="must be finite"):
        values.with_value("PID_R_P", decode_value(spec, 1e300))


def test_mavlink_echo_for_an_int_parameter() -> None:
    values = _values()
    spec = values.table.spec("FCU_LAW")
    result = values.with_value("FCU_LAW", decode_value(spec, encode_value(spec, 4)))
    assert result.law() is Law.PD_LQR
    assert decode_value(spec, encode_value(spec, result.get("FCU_LAW"))) == 4


def test_param_types_are_mavlinks() -> None:
    table = _values().table
    spec = table.spec("NAV_DLL_ACT")
    assert (spec.kind, mav_type(spec)) == ("INT32", MAV_PARAM_TYPE_INT32)
    assert mav_type(table.spec("MIS_TAKEOFF_ALT")) == MAV_PARAM_TYPE_REAL32
    assert (MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32) == (mav.MAV_PARAM_TYPE_INT32,
                                                             mav.MAV_PARAM_TYPE_REAL32)

