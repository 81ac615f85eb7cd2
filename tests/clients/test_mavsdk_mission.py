"""MAVSDK 4.x's ``mission`` and ``mission_raw`` examples against the nonlinear plant.

``examples/mission.py`` (MAVSDK-Python): a :class:`MissionPlan` of three fly-through
waypoints at 25 m and 10 m/s around home, ``set_return_to_launch_after_mission(True)``,
upload, arm, ``start_mission``, mission progress until the vehicle has landed. Here
the flow also downloads the mission (it must equal the upload, item for item, as MAVSDK
converts it back) and clears it, and asserts from the vehicle's LOCAL_POSITION_NED that
it passed each waypoint at its altitude and landed at home. ``examples/mission_raw.py``:
raw MISSION_ITEM_INTs uploaded and downloaded exactly. Fence and rally uploads (mission_raw
``upload_geofence`` / ``upload_rally_points``) are refused at once as UNSUPPORTED.

The emulator runs at :data:`~tests.clients.mavsdk_flight.SPEEDUP`; durations are simulated
seconds unless named wall.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator
from contextlib import aclosing, asynccontextmanager
from dataclasses import dataclass

import pytest

pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK 4.x (PyPI 'mavsdk>=4') is not installed")

from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode
from mavsdk.plugins.mission import MissionError, MissionItem, MissionPlan
from mavsdk.plugins.mission_raw import MissionItem as RawItem
from mavsdk.plugins.mission_raw import MissionRawError, MissionRawResult

from tests.clients.conftest import StartEmulator
from tests.clients.mavsdk_flight import Recorder, arm, run_flow, start_flight_emulator, wait_ready
from tests.clients.test_mavsdk import Drone, connect

HOME_LAT, HOME_LON = 47.397742, 8.545594
EARTH_RADIUS_M = 6378137.0
NAN = float("nan")
#: The example's waypoints (lat, lon deg), 25 m above home, 10 m/s, fly-through.
EXAMPLE_WAYPOINTS = ((47.398039859999997, 8.5455725400000002), (47.398036222362471, 8.5450146439425509),
                     (47.397825620791885, 8.5450092830163271))
EXAMPLE_ALT_M, EXAMPLE_SPEED_MPS = 25.0, 10.0
#: How close to each waypoint (horizontally; MAVSDK sends 3 m acceptance for fly-through)
#: and to its altitude the vehicle must pass, m.
PASS_TOL_M, ALT_TOL_M = 3.5, 1.0
#: Wall time a refused upload may take: "at once", not a client timeout.
AT_ONCE_S = 1.0


def _local(lat: float, lon: float) -> tuple[float, float]:
    """North, east of (lat, lon) about home, m (the emulator's flat-earth frame)."""
    north = math.radians(lat - HOME_LAT) * EARTH_RADIUS_M
    east = math.radians(lon - HOME_LON) * EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT))
    return north, east


def example_plan() -> MissionPlan:
    """``examples/mission.py``'s plan, as it builds it."""
    items = [MissionItem(lat, lon, EXAMPLE_ALT_M, EXAMPLE_SPEED_MPS, True, NAN, NAN,
                         MissionItem.CameraAction.NONE, NAN, NAN, NAN, NAN, NAN,
                         MissionItem.VehicleAction.NONE)
             for lat, lon in EXAMPLE_WAYPOINTS]
    return MissionPlan(items)


_FIELDS = ("latitude_deg", "longitude_deg", "relative_altitude_m", "speed_m_s", "is_fly_through",
           "gimbal_pitch_deg", "gimbal_yaw_deg", "camera_action", "loiter_time_s", "camera_photo_interval_s",
           "acceptance_radius_m", "yaw_deg", "camera_photo_distance_m", "vehicle_action")


def _same(a: object, b: object, field: str) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        tol = 1e-7 if field in ("latitude_deg", "longitude_deg") else 1e-5  # lat/lon travel as 1e-7 deg
        return abs(a - b) <= tol
    return a == b


def as_downloaded(item: MissionItem) -> MissionItem:
    """What MAVSDK gives back for an uploaded item: it sends a fly-through item's NaN
    acceptance radius as 3 m (1 m otherwise) and reads back what it sent; a photo interval
    without a camera action is not sent and comes back as MAVSDK's default, 1 s."""
    item = MissionItem(*(getattr(item, f) for f in _FIELDS))
    if math.isnan(item.acceptance_radius_m):
        item.acceptance_radius_m = 3.0 if item.is_fly_through else 1.0
    if item.camera_action == MissionItem.CameraAction.NONE:
        item.camera_photo_interval_s = 1.0
    return item


def assert_same_plan(got: MissionPlan, want: MissionPlan) -> None:
    assert len(got.mission_items) == len(want.mission_items), (len(got.mission_items),
                                                               len(want.mission_items))
    for k, (g, w) in enumerate(zip(got.mission_items, want.mission_items, strict=True)):
        w = as_downloaded(w)
        diff = {f: (getattr(g, f), getattr(w, f)) for f in _FIELDS
                if not _same(getattr(g, f), getattr(w, f), f)}
        assert not diff, f"item {k} downloaded differently: {diff}"


async def upload(m: Missions, plan: MissionPlan | list[RawItem]) -> None:
    """``upload_mission`` (of ``mission``, or of ``mission_raw`` for raw items), again if
    MAVSDK says BUSY: right after a transfer its client may not have retired the last one
    yet (MAVSDK's own state, not the vehicle's)."""
    for _ in range(20):
        try:
            if isinstance(plan, MissionPlan):
                await m.mission.upload_mission(plan)
            else:
                await m.raw.upload_mission(plan)
            return
        except (MissionError, MissionRawError) as err:
            if err.result.name != "BUSY":
                raise
            await asyncio.sleep(0.05)
    pytest.fail("MAVSDK stayed BUSY for 1 s")


@dataclass
class Missions:
    """MAVSDK's mission and mission_raw plugins on a connected system."""

    mission: MissionAsync
    raw: MissionRawAsync


@asynccontextmanager
async def plugins(drone: Drone) -> AsyncIterator[Missions]:
    m = Missions(MissionAsync(drone.system), MissionRawAsync(drone.system))
    try:
        yield m
    finally:  # before the Mavsdk instance they live in
        m.mission.destroy()
        m.raw.destroy()


def raw_example_items() -> list[RawItem]:
    """``examples/mission_raw.py``'s two waypoints (current on the first, 10 m acceptance, 30 m)."""
    lat = int(47.40271757 * 10**7)
    return [RawItem(0, 6, 16, 1, 1, 0.0, 10.0, 0.0, NAN, lat, int(8.54285027 * 10**7), 30.0, 0),
            RawItem(1, 6, 16, 0, 1, 0.0, 10.0, 0.0, NAN, lat, int(8.54361892 * 10**7), 30.0, 0)]


def _raw_fields(item: RawItem) -> tuple[object, ...]:
    values = (item.seq, item.frame, item.command, item.current, item.autocontinue, item.param1, item.param2,
              item.param3, item.param4, item.x, item.y, item.z, item.mission_type)
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in values)


# ---------------------------------------------------------------------- the protocol
def test_mission_example_plan_uploads_downloads_equal_and_clears(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, plugins(drone) as m:
            plan = example_plan()
            await m.mission.set_return_to_launch_after_mission(True)
            await upload(m, plan)
            got = await m.mission.download_mission()
            assert_same_plan(got, plan)
            assert await m.mission.get_return_to_launch_after_mission() is True  # the RTL item came back
            await m.mission.clear_mission()
            try:
                empty = await m.mission.download_mission()
                assert empty.mission_items == []
            except MissionError as err:  # MAVSDK may call an empty download "no mission"
                assert err.result.name == "NO_MISSION_AVAILABLE", err

    run_flow(scenario(), 10.0)
    emu.assert_healthy()
    assert "mission: 7 items" in emu.log() and "mission cleared" in emu.log()


def test_mission_raw_example_round_trip_is_exact_and_fence_rally_are_refused_at_once(
        emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, plugins(drone) as m:
            items = raw_example_items()
            await upload(m, items)
            got = await m.raw.download_mission()
            assert [_raw_fields(i) for i in got] == [_raw_fields(i) for i in items]
            for upload_plan, plan_type, command in ((m.raw.upload_geofence, 1, 5001),
                                                    (m.raw.upload_rally_points, 2, 5100)):
                t0 = time.monotonic()
                with pytest.raises(MissionRawError) as refused:
                    await upload_plan([RawItem(0, 6, command, 1, 1, 4.0, 0.0, 0.0, 0.0, int(HOME_LAT * 1e7),
                                          int(HOME_LON * 1e7), 0.0, plan_type)])
                assert refused.value.result == MissionRawResult.UNSUPPORTED, refused.value
                assert time.monotonic() - t0 < AT_ONCE_S, "the refusal waited for a client timeout"
            assert await m.raw.download_geofence() == []
            assert await m.raw.download_rallypoints() == []
            await m.raw.clear_mission()

    run_flow(scenario(), 10.0)
    emu.assert_healthy()


def test_transfers_complete_at_speedup_max(emulator: StartEmulator) -> None:
    """``--speedup max`` runs simulated time many times faster than wall time: the vehicle
    re-asks for a missing item by wall time, so MAVSDK (which counts a repeated request
    as a retry and gives up after a few) sees no flood of requests and finishes."""
    emu = emulator("nonlinear", 1, "--speedup", "max")

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, plugins(drone) as m:
            for _ in range(3):
                plan = example_plan()
                await upload(m, plan)
                assert_same_plan(await m.mission.download_mission(), plan)
                items = raw_example_items()
                await upload(m, items)
                assert [_raw_fields(i) for i in await m.raw.download_mission()] == [_raw_fields(i)
                                                                                    for i in items]

    asyncio.run(asyncio.wait_for(scenario(), 40.0))
    emu.assert_healthy()


def test_an_unsupported_item_is_refused_by_the_upload(emulator: StartEmulator) -> None:
    """MAVSDK turns a loiter time into MAV_CMD_NAV_DELAY, which the vehicle does not fly:
    the upload fails as UNSUPPORTED, with the vehicle's reason, and the old mission stays."""
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, plugins(drone) as m:
            await upload(m, example_plan())
            lat, lon = EXAMPLE_WAYPOINTS[0]
            delayed = MissionPlan([MissionItem(lat, lon, 10.0, NAN, False, NAN, NAN,
                                               MissionItem.CameraAction.NONE, 5.0, NAN, NAN, NAN, NAN,
                                               MissionItem.VehicleAction.NONE)])
            with pytest.raises(MissionError) as refused:
                await upload(m, delayed)
            assert refused.value.result.name == "UNSUPPORTED", refused.value
            assert_same_plan(await m.mission.download_mission(), example_plan())

    run_flow(scenario(), 10.0)
    emu.assert_healthy()
    assert "NAV_DELAY" in emu.log()


# ---------------------------------------------------------------------- the flight
def test_mission_example_flies_each_waypoint_returns_and_lands(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)
    points = [_local(lat, lon) for lat, lon in EXAMPLE_WAYPOINTS]

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, plugins(drone) as m, Recorder(drone) as rec:
            plan = example_plan()
            await m.mission.set_return_to_launch_after_mission(True)
            await upload(m, plan)
            await wait_ready(drone)
            progress: list[tuple[int, int]] = []

            async def watch() -> None:
                async with aclosing(m.mission.subscribe_mission_progress()) as gen:
                    async for p in gen:
                        progress.append((p.current, p.total))

            watcher = asyncio.create_task(watch())
            try:
                await arm(drone, rec)
                t0 = rec.now
                await m.mission.start_mission()
                await rec.wait_mode(FlightMode.MISSION, 5.0, "after start_mission")
                # The example ends when the vehicle, having flown, is no longer in the air.
                touchdown = await rec.wait_disarmed(180.0, "after the mission and its return")
                await asyncio.sleep(0.5)  # the last MISSION_CURRENT (1 Hz, wall / SPEEDUP)
            finally:
                watcher.cancel()
                await asyncio.gather(watcher, return_exceptions=True)
            flight = rec.since(t0)
            after = t0
            for k, (n, e) in enumerate(points):
                passing = [s for s in flight if s.t_s >= after and s.dist_xy(n, e) <= PASS_TOL_M]
                assert passing, (f"never within {PASS_TOL_M} m of waypoint {k} (N {n:.1f} E {e:.1f}) "
                                 f"{rec.context()}")
                assert any(abs(s.alt_m - EXAMPLE_ALT_M) <= ALT_TOL_M for s in passing), (
                    f"passed waypoint {k} at {[round(s.alt_m, 2) for s in passing][:5]} m, not "
                    f"{EXAMPLE_ALT_M:g} m {rec.context()}")
                after = passing[0].t_s  # in order
            assert FlightMode.RETURN_TO_LAUNCH in rec.modes_since(t0), (
                f"no RTL after the mission {rec.context()}")
            miss = touchdown.dist_xy(0.0, 0.0)
            assert miss <= 1.0, f"landed {miss:.2f} m from home {rec.context()}"
            assert progress and progress[-1] == (3, 3), f"mission_progress {progress}"
            assert await m.mission.is_mission_finished() is True
            assert_same_plan(await m.mission.download_mission(), plan)
            await m.mission.clear_mission()

    run_flow(scenario(), 200.0)
    emu.assert_healthy()


def test_mission_without_return_finishes_at_the_last_waypoint(emulator: StartEmulator) -> None:
    """``set_return_to_launch_after_mission(False)``: the plan ends with the last
    waypoint's DO_CHANGE_SPEED; mission_progress reaches 3/3 there and the vehicle stays."""
    emu = start_flight_emulator(emulator)
    last_n, last_e = _local(*EXAMPLE_WAYPOINTS[-1])

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, plugins(drone) as m, Recorder(drone) as rec:
            await m.mission.set_return_to_launch_after_mission(False)
            await upload(m, example_plan())
            await wait_ready(drone)
            progress: list[tuple[int, int]] = []

            async def watch() -> None:
                async with aclosing(m.mission.subscribe_mission_progress()) as gen:
                    async for p in gen:
                        progress.append((p.current, p.total))

            watcher = asyncio.create_task(watch())
            try:
                await arm(drone, rec)
                await m.mission.start_mission()
                done = await rec.wait(lambda _s: bool(progress) and progress[-1] == (3, 3), 120.0,
                                      f"mission_progress 3/3 (got {progress[-3:]})")
            finally:
                watcher.cancel()
                await asyncio.gather(watcher, return_exceptions=True)
            assert done.dist_xy(last_n, last_e) <= PASS_TOL_M, (
                f"finished away from the last waypoint {rec.context()}")
            assert abs(done.alt_m - EXAMPLE_ALT_M) <= ALT_TOL_M, rec.context()
            assert await m.mission.is_mission_finished() is True
            await rec.sleep(3.0)
            assert rec.last.dist_xy(last_n, last_e) <= PASS_TOL_M, f"left the last waypoint {rec.context()}"

    run_flow(scenario(), 130.0)
    emu.assert_healthy()
