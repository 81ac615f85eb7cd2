"""MAVProxy 1.8 injecting failures as the README shows: ``param set SYS_FAILURE_EN 1``, then
``long INJECT_FAILURE UNIT TYPE INSTANCE`` (see :mod:`tests.clients.test_mavproxy` for how
MAVProxy's console is driven)."""

from __future__ import annotations

from pathlib import Path

from tests.clients.conftest import StartEmulator
from tests.clients.test_mavproxy import MavProxy, connect, mav


def test_mavproxy_injects_a_gps_failure_in_hold_and_the_vehicle_lands(emulator: StartEmulator,
                                                                        tmp_path: Path) -> None:
    emu = emulator("nonlinear", 1)
    console = MavProxy(emu.ports[0], tmp_path)
    try:
        connect(console)
        console.command("long INJECT_FAILURE 4 1 0")  # refused: SYS_FAILURE_EN is 0, as on PX4
        assert console.ack("INJECT_FAILURE") == "DENIED"
        console.command("param set SYS_FAILURE_EN 1")
        console.wait_param("SYS_FAILURE_EN", 1.0)
        console.command("arm throttle")
        assert console.ack("COMPONENT_ARM_DISARM") == "ACCEPTED"
        console.command("takeoff 2")
        assert console.ack("NAV_TAKEOFF") == "ACCEPTED"
        console.wait_mode("LOITER", 15.0)
        console.command("long INJECT_FAILURE 4 1 0")  # GPS off
        assert console.ack("INJECT_FAILURE") == "ACCEPTED"
        console.expect(r"GPS lost: no position: LAND", 5.0, "the GPS failsafe's STATUSTEXT")
        console.wait_mode("LAND", 5.0)
        health = console.status("SYS_STATUS")["onboard_control_sensors_health"]
        assert not int(health) & mav.MAV_SYS_STATUS_SENSOR_GPS
        console.command("long INJECT_FAILURE 101 4 2")  # motor 2 wrong: SYS_FAIL_MOT_WRG of its thrust
        assert console.ack("INJECT_FAILURE") == "ACCEPTED"
        console.wait_armed(False, 30.0)
    finally:
        console.close()
    emu.assert_healthy()
