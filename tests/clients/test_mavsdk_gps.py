"""MAVSDK 4.x's ``gps_info``, ``raw_gps`` and ``fixedwing_metrics`` (VFR_HUD) against the emulator.

MAVSDK's ``gps_info()`` and ``raw_gps()`` come from GPS_RAW_INT and its
``fixedwing_metrics()`` from VFR_HUD: a client waiting for a 3-D fix or for the HUD
values waits forever if they are not streamed.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK 4.x (PyPI 'mavsdk>=4') is not installed")

from mavsdk.asyncio.plugins.telemetry import FixType

from tests.clients.conftest import StartEmulator
from tests.clients.test_mavsdk import Drone, connect, first, run

#: The emulator's default home (``fcu --home``), deg and m AMSL.
HOME_LAT, HOME_LON, HOME_ALT = 47.397742, 8.545594, 488.0


async def gps_and_hud(drone: Drone) -> None:
    info = await first(drone.telemetry.subscribe_gps_info(), lambda g: g.fix_type == FixType.FIX_3D, 5.0,
                       "gps_info with a 3-D fix")
    assert info.num_satellites == 10
    raw = await first(drone.telemetry.subscribe_raw_gps(), lambda r: math.isfinite(r.latitude_deg), 5.0,
                      "raw_gps")
    assert (raw.latitude_deg, raw.longitude_deg) == pytest.approx((HOME_LAT, HOME_LON), abs=1e-6)
    assert raw.absolute_altitude_m == pytest.approx(HOME_ALT, abs=0.01)  # disarmed at the take-off point
    assert raw.velocity_m_s == pytest.approx(0.0, abs=0.01)
    hud = await first(drone.telemetry.subscribe_fixedwing_metrics(),
                      lambda m: math.isfinite(m.groundspeed_m_s), 5.0, "fixedwing_metrics (VFR_HUD)")
    assert hud.groundspeed_m_s == pytest.approx(0.0, abs=0.01)
    assert hud.climb_rate_m_s == pytest.approx(0.0, abs=0.01)
    assert hud.absolute_altitude_m == pytest.approx(HOME_ALT, abs=0.01)
    assert hud.throttle_percentage == pytest.approx(0.0)  # disarmed: rotors stopped


def test_gps_fix_and_hud_reach_mavsdk(emulator: StartEmulator) -> None:
    emu = emulator("nonlinear", 1)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone:
            await gps_and_hud(drone)

    run(scenario())
    emu.assert_healthy()
