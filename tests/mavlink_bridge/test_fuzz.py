"""Fuzzing the receive path: 100 000 random and mutated frames never raise, never stop the
loop, and every valid command addressed to the vehicle is answered (ACK) exactly once.

The frames (seeded, :class:`FrameFuzzer`): random bytes; valid frames of every accepted
message type (:data:`mavlink_bridge.bridge.ACCEPTED`, so a new accepted message is fuzzed
without a change here) with random field values — NaN, ±inf, float32 extremes and
subnormals, integer extremes, random names, our own and random system ids, targets 0,
ours and others; MAVLink 1 frames; frames with bits flipped, truncated, with a wrong
checksum, with random signatures; several frames in one datagram. They go through a
:class:`~mavlink_bridge.transport.MemoryLink` into a lockstep emulator, a batch per tick,
and (fewer) through a UDP socket into an emulator running as ``fcu --speedup max`` does.
"""

from __future__ import annotations

import math
import random
import socket
import struct
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav

from fcu.emulator import Emulator
from fcu.loop import LOCKSTEP_IO_EVERY, LoopConfig
from mavlink_bridge import MavlinkBridge, UdpLink
from mavlink_bridge.bridge import ACCEPTED
from mavlink_bridge.commands import COMMANDS
from tests.mavlink_bridge.helpers import (
    GCS_ADDR,
    RATE_HZ,
    Rig,
    assert_every_datagram_accounted,
    backlog_drops,
    decode,
)

#: Frames per run, and the wall-time bound the suite allows for them.
N_FRAMES = 100_000
LIMIT_S = 60.0
#: Datagrams delivered per tick (below the bridge's per-poll batch: each is read at once).
PER_TICK = 48

_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 3.4028234e38, -3.4028234e38,
           1.4e-45, 1.1754944e-38, 21196.0, 2989.0, 1e6, -1e6, 1e9, 100.0)
_INT_RANGES = {"int8_t": (-(2**7), 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-(2**15), 2**15 - 1),
               "uint16_t": (0, 2**16 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-(2**63), 2**63 - 1), "uint64_t": (0, 2**64 - 1),
               "uint8_t_mavlink_version": (0, 2**8 - 1)}
_F32 = struct.Struct("<f")


class FrameFuzzer:
    """Seeded hostile datagrams (see the module docstring)."""

    def __init__(self, seed: int, param_names: list[str]) -> None:
        self.rng = random.Random(seed)
        self.classes = [mav.mavlink_map[a.msg_id] for a in ACCEPTED]
        self.param_names = param_names
        self.links = {sysid: mav.MAVLink(None, sysid, 190) for sysid in (255, 1, 42, 200)}

    # ---------------------------------------------------------------- field values
    def _float(self, kind: str) -> float:
        r = self.rng.random()
        if r < 0.4:
            return self.rng.choice(_FLOATS)
        if r < 0.7:  # any float32 bit pattern (NaNs with payloads, subnormals)
            return float(_F32.unpack(self.rng.getrandbits(32).to_bytes(4, "little"))[0])
        if kind == "double":
            return self.rng.uniform(-1e300, 1e300)
        return self.rng.uniform(-1e3, 1e3)

    def _int(self, kind: str, name: str) -> int:
        lo, hi = _INT_RANGES[kind]
        r = self.rng.random()
        if name == "target_system" and r < 0.8:
            return self.rng.choice((0, 1, 1, 1, 2, 255))
        if name == "target_component" and r < 0.8:
            return self.rng.choice((0, 1, 1, 190))
        if name == "command" and r < 0.8:
            return self.rng.choice(sorted(COMMANDS))
        if r < 0.3:
            return self.rng.choice((lo, hi, 0, 1))
        return self.rng.randint(lo, hi)

    def _chars(self, name: str, n: int) -> bytes:
        if name == "param_id" and self.rng.random() < 0.5:
            return self.rng.choice(self.param_names).encode()
        return bytes(self.rng.randrange(256) for _ in range(self.rng.randint(0, n)))

    def message(self) -> mav.MAVLink_message:
        """An accepted message with random field values."""
        cls = self.rng.choice(self.classes)
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        args: list[Any] = []
        for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            n = lengths[name]
            if kind == "char":
                args.append(self._chars(name, n))
            elif kind in ("float", "double"):
                args.append([self._float(kind) for _ in range(n)] if n else self._float(kind))
            elif n:
                args.append([self._int(kind, name) for _ in range(n)])
            else:
                args.append(self._int(kind, name))
        return cls(*args)

    # ---------------------------------------------------------------- frames
    def frame(self, msg: mav.MAVLink_message, *, v1: bool = False) -> bytes:
        link = self.links[self.rng.choice((255, 255, 255, 1, 42, 200))]
        data = bytes(msg.pack(link, force_mavlink1=v1))
        link.seq = (link.seq + 1) % 256
        return data

    def datagram(self) -> bytes:
        """One hostile datagram."""
        r = self.rng.random()
        if r < 0.15:
            return bytes(self.rng.randrange(256) for _ in range(self.rng.randint(0, 300)))
        if r < 0.25:  # a MAVLink 2 or 1 start byte, then noise
            head = self.rng.choice((b"\xfd", b"\xfe"))
            return head + bytes(self.rng.randrange(256) for _ in range(self.rng.randint(0, 60)))
        if r < 0.60:
            return self.frame(self.message())
        if r < 0.65:
            msg = self.message()
            return self.frame(msg, v1=msg.get_msgId() < 256)  # MAVLink 1 ids are 8 bit
        if r < 0.70:
            return b"".join(self.frame(self.message()) for _ in range(self.rng.randint(2, 4)))
        good = self.frame(self.message())
        r = self.rng.random()
        if r < 0.3:  # bit flips
            data = bytearray(good)
            for _ in range(self.rng.randint(1, 3)):
                data[self.rng.randrange(len(data))] ^= 1 << self.rng.randrange(8)
            return bytes(data)
        if r < 0.5:
            return good[:self.rng.randrange(len(good))]
        if r < 0.7:  # wrong checksum
            return good[:-2] + bytes((good[-2] ^ (1 + self.rng.randrange(255)), good[-1]))
        if r < 0.85:  # the signed flag and 13 random signature bytes
            data = bytearray(good)
            data[2] |= mav.MAVLINK_IFLAG_SIGNED
            return bytes(data) + bytes(self.rng.randrange(256) for _ in range(13))
        return good + bytes(self.rng.randrange(256) for _ in range(self.rng.randint(1, 20)))


def _commands_for_us(data: bytes) -> int:
    """The oracle: COMMAND_LONG/INT frames in ``data`` the vehicle must answer: for us, not
    from us, and unsigned (there is no key, so a signed frame is refused)."""
    n = 0
    for m in decode(data):
        if m.get_type() in ("COMMAND_LONG", "COMMAND_INT") and m.get_srcSystem() != 1 \
                and m.target_system in (0, 1) and m.target_component in (0, 1) \
                and not m.get_header().incompat_flags & mav.MAVLINK_IFLAG_SIGNED:
            n += 1
    return n


def fuzz(n_frames: int, seed: int = 1, on_batch: Callable[[Rig], None] | None = None) -> tuple[Rig, int, int]:
    """Run ``n_frames`` datagrams through a rig; (rig, valid commands for us, ACKs seen)."""
    rig = Rig()
    gcs = rig.peer()
    fuzzer = FrameFuzzer(seed, rig.table.names())
    expected = acks = 0
    sent = 0
    while sent < n_frames:
        for _ in range(min(PER_TICK, n_frames - sent)):
            data = fuzzer.datagram()
            expected += _commands_for_us(data)
            rig.link.deliver(data, fuzzer.rng.choice((GCS_ADDR, ("127.0.0.1", 40001), ("127.0.0.1", 40002))))
            sent += 1
        rig.step()
        for data, _dest in rig.link.take():
            acks += sum(1 for m in decode(data) if m.get_type() == "COMMAND_ACK")
        if on_batch is not None:
            on_batch(rig)
    gcs.inbox.clear()
    return rig, expected, acks


def test_a_hundred_thousand_hostile_frames_never_stop_the_loop() -> None:
    t0 = time.perf_counter()
    rig, expected, acks = fuzz(N_FRAMES)
    elapsed = time.perf_counter() - t0
    s = rig.bridge.stats()
    assert (s.handler_errors, s.encode_errors) == (0, 0)
    assert s.datagrams_in == N_FRAMES
    assert s.parsed > N_FRAMES // 3 and s.garbage and s.bad_crc and s.truncated
    assert acks == expected  # every valid command for us answered once; none from our own id
    assert s.refused.get("own_sysid", 0) > 0
    # The loop goes on: telemetry flows and a ground station is obeyed.
    gcs = rig.peer()
    gcs.take()
    gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    rig.run(0.1)
    assert gcs.take("ATTITUDE") and len(gcs.acks()) == 1
    assert elapsed < LIMIT_S, f"{N_FRAMES} frames took {elapsed:.1f} s"
    print(f"{N_FRAMES} fuzzed datagrams in {elapsed:.1f} s; parsed {s.parsed}, dropped {s.dropped}, "
          f"{acks} commands answered, refusals {sum(s.refused.values())}")


def test_hostile_datagrams_over_udp_into_a_running_emulator() -> None:
    # The same fuzzer through a real socket, the default input budget and a lockstep loop
    # serviced every LOCKSTEP_IO_EVERY ticks, as `fcu --speedup max` runs.
    with UdpLink("udpin:127.0.0.1:0") as link:
        rig = Rig()
        bridge = MavlinkBridge(rig.fw, [link], loop_rate_hz=RATE_HZ)
        emu = Emulator(rig.fw, LoopConfig(rate_hz=RATE_HZ, speedup=None, io_every=LOCKSTEP_IO_EVERY),
                       io=bridge)
        fuzzer = FrameFuzzer(2, rig.table.names())
        senders = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3)]
        n = 5_000
        backlog_before = backlog_drops()
        try:
            for k in range(n):
                senders[k % 3].sendto(fuzzer.datagram(), link.local_addr)
                if k % 50 == 49:
                    for _ in range(LOCKSTEP_IO_EVERY):
                        emu.tick()
            # Service until the socket is empty (the input budget may leave a backlog, and the
            # kernel drop what overflowed its buffer).
            quiet_since, seen = time.monotonic(), -1
            while time.monotonic() - quiet_since < 0.2:
                emu.tick()
                if link.stats().datagrams_in != seen:
                    seen, quiet_since = link.stats().datagrams_in, time.monotonic()
            s = bridge.stats()
            assert (s.handler_errors, s.encode_errors) == (0, 0) and s.parsed > 0
            # The loop runs on and answers: a PING from a ground station gets its reply.
            gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # not a peer: only its reply comes
            senders.append(gcs)
            gcs.settimeout(0.001)
            gcs.sendto(mav.MAVLink_ping_message(42, 7, 0, 0).pack(mav.MAVLink(None, 255, 190)),
                       link.local_addr)
            deadline = time.monotonic() + 10.0
            pong = None
            while pong is None and time.monotonic() < deadline:
                for _ in range(LOCKSTEP_IO_EVERY):
                    emu.tick()
                try:
                    while pong is None:
                        data = gcs.recv(65535)
                        pong = next((m for m in decode(data) if m.get_type() == "PING"
                                     and m.time_usec == 42), None)
                except TimeoutError:
                    pass
            assert pong is not None
            # Every datagram read or dropped by the kernel. The drop count rides on a datagram
            # read first after the socket was found empty: a last one, sent once the rest are
            # read, brings the final count (a busy machine may also drop some in its input
            # backlog, before the socket).
            for _ in range(2 * LOCKSTEP_IO_EVERY):
                emu.tick()
            read = bridge.stats().datagrams_in
            gcs.sendto(b"\x00", link.local_addr)
            deadline = time.monotonic() + 10.0
            while bridge.stats().datagrams_in == read and time.monotonic() < deadline:
                emu.tick()
            s = bridge.stats()
            assert_every_datagram_accounted(s.datagrams_in, s.kernel_drops, n + 2, backlog_before)
        finally:
            for sock in senders:
                sock.close()
            bridge.close()
