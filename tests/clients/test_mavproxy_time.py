"""MAVProxy left idle after a setpoint change: no "Time has wrapped", the setpoint echoes in step.

MAVProxy (``MAVProxy/modules/mavproxy_link.py``, ``handle_msec_timestamp``) takes every
message's ``time_boot_ms`` as the time it was sent and prints "Time has wrapped" when one
is more than 30 s behind the newest it has seen from that component. The emulator runs
at ``--speedup 5`` so that 60 simulated seconds pass in 12 wall seconds; MAVProxy's check
reads simulated time only.
"""

from __future__ import annotations

import time
from pathlib import Path

from tests.clients.conftest import StartEmulator
from tests.clients.test_mavproxy import MavProxy, SetpointStreamer, connect, offboard_roll_step

SPEEDUP = 5.0
IDLE_SIM_S = 60.0


def test_an_old_setpoint_is_sent_with_the_current_time(emulator: StartEmulator, tmp_path: Path) -> None:
    emu = emulator("paper", 2, "--speedup", f"{SPEEDUP:g}")
    console = MavProxy(emu.ports[0], tmp_path)
    streamer = SetpointStreamer(emu.ports[1])
    try:
        connect(console)
        console.command("arm throttle")
        assert console.ack("COMPONENT_ARM_DISARM") == "ACCEPTED"
        console.wait_armed(True, 5.0)
        offboard_roll_step(console, streamer)
        assert console.mode("LOITER") == "ACCEPTED"  # a new (level) setpoint, then held unchanged
        console.wait_mode("LOITER")
        streamer.stop()
        idle_from_ms = console.status("ATTITUDE")["time_boot_ms"]
        time.sleep(IDLE_SIM_S / SPEEDUP)
        # Idle for IDLE_SIM_S of the vehicle's time, even if it ran slower than SPEEDUP.
        idle_to_ms = idle_from_ms + IDLE_SIM_S * 1000
        attitude = console.wait_status("ATTITUDE", lambda a: a["time_boot_ms"] >= idle_to_ms,
                                       IDLE_SIM_S / SPEEDUP, f"{IDLE_SIM_S:g} s of idle simulated time")
        target = console.status("ATTITUDE_TARGET")
        assert abs(target["time_boot_ms"] - attitude["time_boot_ms"]) < 1000  # both the current time
        assert attitude["time_boot_ms"] > IDLE_SIM_S * 1000
        assert "Time has wrapped" not in console.transcript.getvalue()
        emu.assert_healthy()
    finally:
        streamer.stop()
        console.close()
