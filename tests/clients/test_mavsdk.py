"""MAVSDK 4.x (the native binding, asyncio API) flying the emulator over loopback UDP.

``pip install mavsdk`` 4.x ships the C++ library in the wheel (``mavsdk/lib/libcmavsdk.so``,
driven through ctypes): there is no ``mavsdk_server`` binary and no gRPC. The 3.x call
``System().connect(system_address=...)`` is gone; 4.x uses ``Mavsdk(Configuration)``,
``add_any_connection("udpin://127.0.0.1:PORT")`` and ``first_autopilot()``, with plugins
built on the returned system (``TelemetryAsync(system)`` ...).

Each test runs one asyncio scenario bounded by :data:`SCENARIO_TIMEOUT_S`, and each wait
in it by its own timeout, so a client that never sees what it waits for fails with the
name of what it waited for.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncGenerator, AsyncIterator, Callable, Coroutine
from contextlib import aclosing, asynccontextmanager
from dataclasses import dataclass
from typing import Any, TypeVar

import pytest

pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK 4.x (PyPI 'mavsdk>=4') is not installed")

from mavsdk.asyncio import Autopilot, ComponentType, Configuration, Mavsdk, System
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError, ParamResult
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

from plant.airframe import load_airframe
from tests.clients.conftest import StartEmulator

SCENARIO_TIMEOUT_S = 60.0
STEP_DEG = 10.0
#: |roll − setpoint| that counts as "following", deg.
TRACK_TOL_DEG = 0.5
T = TypeVar("T")


@dataclass
class Drone:
    """One autopilot seen by MAVSDK, with the plugins the tests use."""

    system: System
    telemetry: TelemetryAsync
    action: ActionAsync
    offboard: OffboardAsync
    param: ParamAsync


@asynccontextmanager
async def connect(port: int) -> AsyncIterator[Drone]:
    """MAVSDK as a ground station listening on ``udpin://127.0.0.1:port``, connected to the autopilot."""
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot within 15 s"
        drone = Drone(system, TelemetryAsync(system), ActionAsync(system), OffboardAsync(system),
                      ParamAsync(system))
        try:
            yield drone
        finally:  # plugins before the Mavsdk instance they live in
            for plugin in (drone.telemetry, drone.action, drone.offboard, drone.param):
                plugin.destroy()


async def first(updates: AsyncGenerator[T, None], ok: Callable[[T], bool], timeout_s: float, what: str) -> T:
    """The first update of a MAVSDK subscription for which ``ok`` holds, within ``timeout_s``."""
    last: list[T] = []

    async def scan() -> T:
        async with aclosing(updates) as gen:
            async for value in gen:
                last[:] = [value]
                if ok(value):
                    return value
        raise AssertionError(f"subscription ended while waiting for {what}")

    try:
        return await asyncio.wait_for(scan(), timeout_s)
    except TimeoutError:
        pytest.fail(f"MAVSDK: no {what} within {timeout_s} s (last update: {_show(last)})")


async def collect(updates: AsyncGenerator[T, None], seconds: float) -> list[T]:
    """Every update of a MAVSDK subscription for ``seconds``."""
    samples: list[T] = []

    async def scan() -> None:
        async with aclosing(updates) as gen:
            async for value in gen:
                samples.append(value)

    try:
        await asyncio.wait_for(scan(), seconds)
    except TimeoutError:
        pass
    return samples


def _show(values: list[Any]) -> str:
    if not values:
        return "none"
    v = values[0]
    return repr(v) if not hasattr(v, "__dict__") else repr(vars(v))


def run(scenario: Coroutine[Any, Any, None]) -> None:
    asyncio.run(asyncio.wait_for(scenario, SCENARIO_TIMEOUT_S))


async def roll_tracks(drone: Drone, roll_deg: float, timeout_s: float = 5.0) -> None:
    """Roll reaches ``roll_deg`` (within :data:`TRACK_TOL_DEG`) and stays there for 1 s."""
    def near(e: Any) -> bool:
        return abs(e.roll_deg - roll_deg) < TRACK_TOL_DEG and abs(e.pitch_deg) < TRACK_TOL_DEG

    await first(drone.telemetry.subscribe_attitude_euler(), near, timeout_s, f"roll {roll_deg}°")
    samples = await collect(drone.telemetry.subscribe_attitude_euler(), 1.0)
    assert len(samples) > 5  # attitude keeps streaming
    worst = max(abs(e.roll_deg - roll_deg) for e in samples)
    assert worst < TRACK_TOL_DEG, f"roll left {roll_deg}° by {worst:.2f}° while held"


async def check_connection_attitude_and_params(drone: Drone) -> None:
    assert await drone.system.autopilot_type() == Autopilot.PX4
    euler = await first(drone.telemetry.subscribe_attitude_euler(),
                        lambda e: math.isfinite(e.roll_deg), 5.0, "attitude_euler")
    assert abs(euler.roll_deg) < 1.0 and abs(euler.pitch_deg) < 1.0  # disarmed, level
    q = await first(drone.telemetry.subscribe_attitude_quaternion(),
                    lambda q: math.isfinite(q.w), 5.0, "attitude_quaternion")
    assert math.isclose(q.w ** 2 + q.x ** 2 + q.y ** 2 + q.z ** 2, 1.0, rel_tol=1e-4)

    every = await drone.param.get_all_params()
    ints = {p.name: p.value for p in every.int_params}
    floats = {p.name: p.value for p in every.float_params}
    assert len(ints) + len(floats) > 50 and not ints.keys() & floats.keys()
    assert ints["FCU_LAW"] == 5  # PD2-LQR, the default --law
    assert floats["MIS_TAKEOFF_ALT"] > 0.0

    assert await drone.param.get_param_int("FCU_LAW") == 5
    await drone.param.set_param_int("FCU_LAW", 2)  # LQR; MAVSDK checks the PARAM_VALUE echo
    assert await drone.param.get_param_int("FCU_LAW") == 2
    await drone.param.set_param_float("MIS_TAKEOFF_ALT", 3.5)
    assert await drone.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(3.5)
    with pytest.raises(ParamError) as wrong:
        await drone.param.get_param_float("FCU_LAW")
    assert wrong.value.result == ParamResult.WRONG_TYPE


async def attitude_step_in_offboard(drone: Drone, thrust: float = 0.5) -> None:
    """Setpoint first, offboard.start, a roll step and back, as MAVSDK's offboard examples do
    (``thrust``: the collective thrust command, flown on the nonlinear plant, ignored on the
    paper plants)."""
    await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, thrust))
    await drone.offboard.start()
    await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD, 5.0,
                "flight mode OFFBOARD")
    assert await drone.offboard.is_active()
    await drone.offboard.set_attitude(Attitude(STEP_DEG, 0.0, 0.0, thrust))
    await roll_tracks(drone, STEP_DEG)
    await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, thrust))
    await roll_tracks(drone, 0.0)


def test_paper_plant_params_offboard_attitude_step_hold_land(emulator: StartEmulator) -> None:
    emu = emulator("paper")

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone:
            await check_connection_attitude_and_params(drone)
            await drone.action.arm()
            await first(drone.telemetry.subscribe_armed(), bool, 5.0, "armed")
            await attitude_step_in_offboard(drone)
            await drone.offboard.set_attitude(Attitude(STEP_DEG, 0.0, 0.0, 0.5))
            await roll_tracks(drone, STEP_DEG)
            await drone.offboard.stop()  # → HOLD, which levels the vehicle
            await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 5.0,
                        "flight mode HOLD after offboard.stop")
            assert not await drone.offboard.is_active()
            await roll_tracks(drone, 0.0)
            await drone.action.land()
            await first(drone.telemetry.subscribe_armed(), lambda a: not a, 10.0, "disarmed after land")

    run(scenario())
    emu.assert_healthy()


def test_nonlinear_plant_takeoff_offboard_step_hold_land(emulator: StartEmulator) -> None:
    emu = emulator("nonlinear")

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone:
            await drone.action.set_takeoff_altitude(2.0)  # MIS_TAKEOFF_ALT
            assert await drone.action.get_takeoff_altitude() == pytest.approx(2.0)
            await first(drone.telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND,
                        5.0, "landed state ON_GROUND")
            await drone.action.arm()
            await first(drone.telemetry.subscribe_armed(), bool, 5.0, "armed")
            await drone.action.takeoff()  # all-NaN params: the altitude comes from MIS_TAKEOFF_ALT
            await first(drone.telemetry.subscribe_in_air(), bool, 10.0, "in air")
            await first(drone.telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 1.8, 15.0,
                        "relative altitude > 1.8 m")
            await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 10.0,
                        "HOLD after the takeoff")

            # The thrust is flown (PX4's attitude offboard): at the hover command the vehicle
            # neither climbs nor falls away while it rolls 10° and back.
            af = load_airframe()
            await attitude_step_in_offboard(drone, af.hover_omega_radps / af.omega_max_radps)
            position = await first(drone.telemetry.subscribe_position(),
                                   lambda p: math.isfinite(p.relative_altitude_m), 2.0, "position")
            assert position.relative_altitude_m == pytest.approx(2.0, abs=1.0)

            await drone.action.hold()
            await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 5.0,
                        "flight mode HOLD after action.hold")
            await drone.offboard.stop()
            await drone.action.land()
            await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.LAND, 5.0,
                        "flight mode LAND")
            await first(drone.telemetry.subscribe_armed(), lambda a: not a, 20.0, "disarmed after land")
            await first(drone.telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND,
                        5.0, "landed state ON_GROUND after landing")
            # The polled in_air() can lag the subscription by an update (seen in CI): wait on it.
            await first(drone.telemetry.subscribe_in_air(), lambda a: not a, 5.0, "not in air after landing")

    run(scenario())
    emu.assert_healthy()
