"""MAVSDK-Python's ``examples/failure_injection.py`` flow, flown by MAVSDK 4.x against the nonlinear plant.

The example: wait for a global and home position, set ``SYS_FAILURE_EN`` 1 (param plugin),
arm, take off, wait 5 s, ``goto_location`` 20 m above home, wait 5 s, inject a GPS
failure (``failure.inject(SENSOR_GPS, OFF, 0)``), wait 20 s, set ``SYS_FAILURE_EN`` 0.
What PX4 does with it and so must the emulator: the GPS lost in HOLD is its position
failsafe, a landing without the position (LAND here, said in a STATUSTEXT), level, going
down. Before ``SYS_FAILURE_EN`` is set, an injection is refused (MAVSDK reports it
disabled or denied), as on PX4. Durations are simulated seconds
(:mod:`tests.clients.mavsdk_flight`).
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK 4.x (PyPI 'mavsdk>=4') is not installed")

from mavsdk.asyncio.plugins.failure import FailureAsync, FailureError, FailureResult, FailureType, FailureUnit
from mavsdk.asyncio.plugins.telemetry import FlightMode

from tests.clients.conftest import StartEmulator
from tests.clients.mavsdk_flight import Recorder, arm, run_flow, start_flight_emulator, wait_ready
from tests.clients.test_mavsdk import connect, first

#: The example's goto: 20 m above home.
FLYING_ALT_M = 20.0


def test_failure_injection_example_gps_off_in_hold_lands_level(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            await wait_ready(drone)
            before = FailureAsync(drone.system)
            try:
                with pytest.raises(FailureError) as refused:  # SYS_FAILURE_EN 0: PX4 refuses
                    await before.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
                assert refused.value.result in (FailureResult.DISABLED, FailureResult.DENIED), refused.value
            finally:
                before.destroy()
            await drone.param.set_param_int("SYS_FAILURE_EN", 1)
            # mavsdk_server makes its failure plugin at the first call, after this set: it reads
            # SYS_FAILURE_EN then, as this one does
            failure = FailureAsync(drone.system)
            try:
                home = await first(drone.telemetry.subscribe_home(),
                                   lambda h: math.isfinite(h.absolute_altitude_m), 5.0, "home")
                await arm(drone, rec)
                await drone.action.takeoff()
                await rec.sleep(5.0)
                await drone.action.goto_location(home.latitude_deg, home.longitude_deg,
                                                 home.absolute_altitude_m + FLYING_ALT_M, 0.0)
                await rec.sleep(5.0)
                high = rec.last
                assert high.alt_m > 5.0, f"did not climb toward {FLYING_ALT_M} m {rec.context()}"
                t_fail = rec.now
                await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
                t_land = await rec.wait_mode(FlightMode.LAND, 2.0, "after the GPS failure")
                assert t_land - t_fail <= 1.0
                await rec.sleep(20.0)
                assert any("GPS lost" in t and "LAND" in t for t in rec.texts), rec.context()
                assert any("failure injected: gps off" in t for t in rec.texts), rec.context()
                after = rec.since(t_land + 2.0)
                assert after and after[-1].alt_m < high.alt_m - 5.0, f"not descending {rec.context()}"
                speed = max(abs(s.vd) for s in after)
                assert speed < 2.0, f"descent at {speed:.2f} m/s {rec.context()}"
                await drone.param.set_param_int("SYS_FAILURE_EN", 0)
            finally:
                failure.destroy()

    run_flow(scenario(), 45.0)
    emu.assert_healthy()
