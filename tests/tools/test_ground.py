"""The ground link returns to its caller even when messages never stop arriving."""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mav

from tools.ground import PUMP_SLICE_S, GroundLink


class _Flood:
    """A connection whose socket always has another ATTITUDE waiting (a lockstep flood)."""

    def __init__(self) -> None:
        self.until = time.monotonic() + 3.0  # then dry up, so an unbounded pump fails instead of hanging
        self.mav = mav.MAVLink(None, 255, 190)
        self.mav.heartbeat_send = lambda *a, **k: None  # type: ignore[method-assign]
        self.n = 0

    def recv_match(self, blocking: bool = False) -> mav.MAVLink_message | None:
        if time.monotonic() > self.until:
            return None
        self.n += 1
        msg = mav.MAVLink_attitude_message(self.n, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        msg._header.srcSystem = 1
        return msg

    def close(self) -> None:
        pass


def test_pump_is_bounded_in_wall_time_under_a_flood() -> None:
    link = GroundLink("udpin:127.0.0.1:0")
    real = link.conn
    link.conn = _Flood()  # type: ignore[assignment]
    try:
        t0 = time.monotonic()
        n = link.pump(0.0)
        took = time.monotonic() - t0
        assert n > 0 and took < PUMP_SLICE_S + 0.5
        assert link.t.sim_s > 0.0  # the messages were handled
    finally:
        link.conn = real
        link.close()
