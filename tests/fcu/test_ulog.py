"""The ULog writer: files pyulog (the field's reader) parses back to the values written."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from pyulog import ULog

from fcu.ulog import FCU_LOOP, MAGIC, Topic, data_section_offset, file_header, parameter_message, ulog_bytes
from plant.errors import ConfigError


def _parse(data: bytes) -> ULog:
    return ULog(io.BytesIO(data))


def _rows(n: int) -> list[tuple[object, ...]]:
    return [(1000 * k, 0.1 * k, -0.2, 0.3, 1.5 + k, 0.01 * k, -0.02, 0.03, 1.4, 10.0 * k, -1.0, 2.0, 3.5,
             *(0.5 * j - k for j in range(20)), k % 2, 14, 2, 32 * (k % 2)) for k in range(n)]


def _log(rows: list[tuple[object, ...]]) -> bytes:
    data = [FCU_LOOP.data_message(0, *r) for r in rows]
    return ulog_bytes(timestamp_us=0, info={"sys_name": "fcu-emulator", "ver_sw": "1.2.3", "n": 7},
                      params=[("FCU_LAW", 5, "INT32"), ("MPC_LAND_SPEED", 0.7, "REAL32")],
                      topics={0: FCU_LOOP}, data=data)


def test_the_loop_topic_is_declared_once_and_packed_without_padding() -> None:
    assert FCU_LOOP.format_text == ("fcu_loop:uint64_t timestamp;float[4] setpoint;float[4] y;float[4] u;"
                                    "float[4] ff;float[4] p;float[4] i;float[4] d;float[4] sf;"
                                    "uint8_t saturated;uint8_t mode;uint8_t state;uint8_t failures;")
    assert FCU_LOOP.record.size == 8 + 8 * 16 + 4
    assert len(FCU_LOOP.data_prefix(0)) == 5


def test_pyulog_reads_back_header_info_parameters_and_every_record() -> None:
    rows = _rows(50)
    log = _log(rows)
    assert log.startswith(MAGIC)
    ulog = _parse(log)
    assert ulog.msg_info_dict["sys_name"] == "fcu-emulator" and ulog.msg_info_dict["ver_sw"] == "1.2.3"
    assert ulog.msg_info_dict["n"] == 7
    assert ulog.initial_parameters["FCU_LAW"] == 5
    assert ulog.initial_parameters["MPC_LAND_SPEED"] == pytest.approx(0.7, rel=1e-7)
    d = ulog.get_dataset("fcu_loop").data
    expect = np.array(rows, dtype=float)
    assert list(d["timestamp"]) == [r[0] for r in rows]
    fields = ("setpoint", "y", "u", "ff", "p", "i", "d", "sf")
    for j, name in enumerate([f"{f}[{i}]" for f in fields for i in range(4)]):
        np.testing.assert_allclose(d[name], expect[:, 1 + j], rtol=1e-6, atol=1e-7)
    assert list(d["saturated"]) == [r[33] for r in rows]
    assert set(d["mode"]) == {14} and set(d["state"]) == {2}
    assert list(d["failures"]) == [r[36] for r in rows]
    assert not ulog.file_corruption


def test_the_definitions_and_any_run_of_whole_records_make_a_valid_log() -> None:
    # A ground tool may fetch the definitions and a byte range of records only.
    rows = _rows(40)
    log = _log(rows)
    start = data_section_offset(log)
    assert start is not None
    size = len(FCU_LOOP.data_message(0, *rows[0]))
    assert (len(log) - start) % size == 0 and (len(log) - start) // size == 40
    part = log[:start] + log[start + 10 * size:start + 20 * size]
    d = _parse(part).get_dataset("fcu_loop").data
    assert list(d["timestamp"]) == [r[0] for r in rows[10:20]]
    assert data_section_offset(log[:start - 1]) is None  # the definitions are not complete yet


def test_bad_topics_and_out_of_range_parameters() -> None:
    with pytest.raises(ConfigError, match="timestamp"):
        Topic("x", (("float", "a"),))
    with pytest.raises(ConfigError, match="unknown ULog type"):
        Topic("x", (("uint64_t", "timestamp"), ("quaternion", "q")))
    ulog = _parse(file_header(5) + parameter_message("BIG", 1e39, "REAL32"))
    assert math.isinf(ulog.initial_parameters["BIG"])
    assert ulog.start_timestamp == 5
