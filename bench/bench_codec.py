"""Benchmark: framing the bridge's telemetry with the codec against pymavlink's own packing.

Usage: ``python bench/bench_codec.py [--repeat N] [--rounds N]``. The mix is two seconds of
the default telemetry (:data:`mavlink_bridge.telemetry.STREAMS` at their default rates:
ATTITUDE, ATTITUDE_QUATERNION, the setpoint echoes and LOCAL_POSITION_NED most, then
GLOBAL_POSITION_INT, SERVO_OUTPUT_RAW, ..., HEARTBEAT), built from one airborne snapshot.
Every frame of the codec is first checked byte for byte against pymavlink's. Printed, in
µs per message (median of ``--repeat`` short rounds, the minimum beside it; the
implementations interleaved so machine load hits them alike) and as ratios:

1. **stream path**, what the bridge does per telemetry message: the codec packs the field
   values (:meth:`~mavlink_bridge.codec.FrameEncoder.prepare_fields`, sanitising
   included) and frames the payload, against building the pymavlink message object and
   packing it with pymavlink (no sanitising: a lower bound of that route);
2. **from a message object**: :meth:`~mavlink_bridge.codec.FrameEncoder.encode` against
   pymavlink's ``pack``;
3. **framing a packed payload** (what each link and the send process do):
   :func:`~mavlink_bridge.codec.frame_payload` against the same framing with the
   checksum the codec used before, ``binascii.crc_hqx`` on bit-reflected bytes;
4. **checksum alone** over the mix's frames: ``fastcrc`` (:func:`~mavlink_bridge.codec.x25_crc`)
   against that reflected ``binascii.crc_hqx``.

pymavlink computes its checksum with ``fastcrc`` when that is installed (a dependency of
pymavlink since 2.4.48); the line ``pymavlink CRC`` says which one it uses here.
"""

from __future__ import annotations

import argparse
import binascii
import dataclasses
import enum
import statistics
import struct
import sys
import typing
from collections.abc import Callable, Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.timing import per_item_us
from fcu.modes import FlightMode, VehicleState
from fcu.telemetry import Snapshot
from mavlink_bridge.codec import HEADER_LEN, FrameEncoder, frame_payload, mav, x25_crc
from mavlink_bridge.telemetry import STREAMS, TelemetryInput

#: Seconds of telemetry in the mix (HOME_POSITION goes out every 2 s).
MIX_S = 2.0

_REVERSED = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_BYTE = tuple(bytes((b,)) for b in range(256))


def crc_binascii(data: bytes, crc: int = 0xFFFF) -> int:
    """The baseline checksum: CRC-16/MCRF4XX as the reflected form of :func:`binascii.crc_hqx`
    (reflect the input bytes and the initial value, run the CCITT CRC, reflect the result)."""
    r = binascii.crc_hqx(data.translate(_REVERSED), (_REVERSED[crc & 0xFF] << 8) | _REVERSED[crc >> 8])
    return (_REVERSED[r & 0xFF] << 8) | _REVERSED[r >> 8]


def frame_binascii(msg_id: int, crc_extra: int, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
    """:func:`~mavlink_bridge.codec.frame_payload` with the baseline checksum."""
    body = _HEADER.pack(0xFD, len(payload), 0, 0, seq, sysid, compid, msg_id & 0xFFFF, msg_id >> 16) + payload
    return body + _CRC.pack(crc_binascii(body[1:] + _BYTE[crc_extra]))


def airborne_input() -> TelemetryInput:
    """A telemetry input in flight on the nonlinear plant: every field non-zero where it can be."""
    values: dict[str, object] = {}
    hints = typing.get_type_hints(Snapshot)
    for i, f in enumerate(dataclasses.fields(Snapshot)):
        kind = hints[f.name]
        if kind is float:
            values[f.name] = 0.01 * (i + 1) + 12.345
        elif typing.get_origin(kind) is tuple:
            values[f.name] = tuple(600.0 + j for j in range(len(typing.get_args(kind))))
        elif kind is bool:
            values[f.name] = False
        elif kind is int:
            values[f.name] = 5
        elif isinstance(kind, type) and issubclass(kind, enum.Enum):
            members = {str(m.value): m for m in kind}
            values[f.name] = members.get("nonlinear", next(iter(kind)))
        else:
            values[f.name] = "nonlinear"
    snap = Snapshot(**values)  # type: ignore[arg-type]
    snap = dataclasses.replace(snap, mode=FlightMode.OFFBOARD, state=VehicleState.AIRBORNE)
    return TelemetryInput(snap, FlightMode.OFFBOARD, VehicleState.AIRBORNE, (47.397742, 8.545594, 488.0),
                          1100.0)


def telemetry_mix() -> list[tuple[type[mav.MAVLink_message], tuple[object, ...]]]:
    """``MIX_S`` seconds of the default streams as (message class, field values), in send order."""
    inp = airborne_input()
    due = [(k / s.default_rate_hz, i) for i, s in enumerate(STREAMS)
           for k in range(max(1, round(s.default_rate_hz * MIX_S)))]
    return [(STREAMS[i].cls, row) for _, i in sorted(due) for row in STREAMS[i].rows(inp)]




def check_identical(mix: Sequence[tuple[type[mav.MAVLink_message], tuple[object, ...]]]) -> list[bytes]:
    """The codec's frames of ``mix``, each checked equal to pymavlink's (same sequence and ids)."""
    enc = FrameEncoder(1, 1)
    ref = mav.MAVLink(None, 1, 1)
    frames = []
    for cls, fields in mix:
        ref.seq = enc.seq
        ours = enc.frame(enc.prepare_fields(cls, fields))
        if ours != bytes(cls(*fields).pack(ref)):
            raise SystemExit(f"{cls.__name__}: the codec's frame differs from pymavlink's")
        frames.append(ours)
    return frames


def rounds(mix: Sequence[tuple[type[mav.MAVLink_message], tuple[object, ...]]], repeat: int,
           per_round: int) -> dict[str, list[float]]:
    """Per implementation, µs per message of each round."""
    enc = FrameEncoder(1, 1)
    ref = mav.MAVLink(None, 1, 1)
    msgs = [cls(*fields) for cls, fields in mix]
    prepared = [enc.prepare_fields(cls, fields) for cls, fields in mix]
    frames = [frame_payload(p.msg_id, p.crc_extra, p.payload, 0, 1, 1) for p in prepared]
    bodies = [f[1:-2] + _BYTE[p.crc_extra] for f, p in zip(frames, prepared, strict=True)]
    loops = max(1, per_round // len(mix))

    def stream_codec() -> int:
        for _ in range(loops):
            for cls, fields in mix:
                enc.frame(enc.prepare_fields(cls, fields))
        return loops * len(mix)

    def stream_pymavlink() -> int:
        for _ in range(loops):
            for cls, fields in mix:
                cls(*fields).pack(ref)
                ref.seq = (ref.seq + 1) & 0xFF
        return loops * len(mix)

    def object_codec() -> int:
        for _ in range(loops):
            for m in msgs:
                enc.encode(m)
        return loops * len(msgs)

    def object_pymavlink() -> int:
        for _ in range(loops):
            for m in msgs:
                m.pack(ref)
                ref.seq = (ref.seq + 1) & 0xFF
        return loops * len(msgs)

    def framing(frame: Callable[[int, int, bytes, int, int, int], bytes]) -> Callable[[], int]:
        def run() -> int:
            for _ in range(loops):
                for seq, p in enumerate(prepared):
                    frame(p.msg_id, p.crc_extra, p.payload, seq & 0xFF, 1, 1)
            return loops * len(prepared)
        return run

    def checksum(crc: Callable[[bytes], int]) -> Callable[[], int]:
        def run() -> int:
            for _ in range(loops):
                for body in bodies:
                    crc(body)
            return loops * len(bodies)
        return run

    runs: dict[str, Callable[[], int]] = {
        "stream codec": stream_codec, "stream pymavlink": stream_pymavlink,
        "object codec": object_codec, "object pymavlink": object_pymavlink,
        "frame fastcrc": framing(frame_payload), "frame binascii": framing(frame_binascii),
        "crc fastcrc": checksum(x25_crc), "crc binascii": checksum(crc_binascii),
    }
    out: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(repeat):
        for name, run in runs.items():
            out[name].append(per_item_us(run))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=41, help="rounds per implementation")
    ap.add_argument("--rounds", type=int, default=2000, help="messages per round")
    args = ap.parse_args(argv)
    mix = telemetry_mix()
    frames = check_identical(mix)
    counts: dict[str, int] = {}
    for cls, _ in mix:
        counts[cls.msgname] = counts.get(cls.msgname, 0) + 1
    print(f"mix: {len(mix)} messages ({MIX_S:g} s of default telemetry): "
          + ", ".join(f"{n} {k}" for k, n in sorted(counts.items(), key=lambda kv: -kv[1])))
    print(f"frames byte-identical to pymavlink's; mean frame {sum(map(len, frames)) / len(frames):.0f} B "
          f"(header {HEADER_LEN} B); pymavlink CRC: {mav.x25crc.__name__}")
    res = rounds(mix, args.repeat, args.rounds)
    med = {k: statistics.median(v) for k, v in res.items()}
    for name, values in res.items():
        print(f"  {name:18s} {med[name]:7.3f} µs/msg  (min {min(values):.3f})")
    for ours, theirs, what in (("stream codec", "stream pymavlink", "stream path: pymavlink / codec"),
                               ("object codec", "object pymavlink", "from an object: pymavlink / codec"),
                               ("frame fastcrc", "frame binascii", "framing: binascii CRC / fastcrc"),
                               ("crc fastcrc", "crc binascii", "checksum: binascii / fastcrc")):
        print(f"{what:36s} {med[theirs] / med[ours]:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
