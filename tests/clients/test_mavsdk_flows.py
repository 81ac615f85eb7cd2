"""The official MAVSDK-Python examples' flows, flown by MAVSDK 4.x against the nonlinear plant.

One test per example (``examples/telemetry.py``, ``offboard_attitude.py``,
``offboard_position_ned.py``, ``offboard_velocity_ned.py``, ``takeoff_and_land.py``,
``goto.py``, ``manual_control.py`` in POSCTL and in ALTCTL) and per PX4 behaviour a user
of them relies on (``action.return_to_launch``, HOLD braking after offboard, LAND where
commanded). Each
runs the example's calls in its order, with its setpoints and (simulated) durations,
and then asserts from the vehicle's telemetry what the vehicle did: where it went, how
fast, in which mode, and that it landed and disarmed. PX4's limits are read from the
vehicle's own parameters (``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_UP``/``DN``,
``MPC_ACC_HOR``, ``MPC_JERK_AUTO``, ``MIS_TAKEOFF_ALT``, ``COM_RC_LOSS_T``, ``NAV_RCL_ACT``,
``RTL_RETURN_ALT``, ``MPC_MAN_TILT_MAX``, ``MPC_HOLD_DZ``), so a changed default moves the
bound with it.

The emulator runs at :data:`~tests.clients.mavsdk_flight.SPEEDUP` (see
:mod:`tests.clients.mavsdk_flight` for why MAVSDK tolerates it); every duration below is
simulated seconds.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from contextlib import suppress
from typing import Any

import pytest

pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK 4.x (PyPI 'mavsdk>=4') is not installed")

from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
from mavsdk.asyncio.plugins.offboard import Attitude, PositionNedYaw, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import FixType, FlightMode, LandedState

from tests.clients.conftest import StartEmulator
from tests.clients.mavsdk_flight import (
    STICK_PERIOD_S,
    Recorder,
    Sample,
    all_params,
    arm,
    assert_within_limits,
    max_speeds,
    read_params,
    run_flow,
    start_flight_emulator,
    take_off,
    wait_ready,
)
from tests.clients.test_mavsdk import Drone, connect, first

#: The emulator's default home (``fcu --home``), deg and m AMSL, and the radius its
#: flat-earth conversion uses (WGS-84 equatorial), m.
HOME_LAT, HOME_LON, HOME_ALT = 47.397742, 8.545594, 488.0
EARTH_RADIUS_M = 6378137.0
#: The attitude target's thrust that hovers the nonlinear plant (its normalised rotor
#: speed), unless the vehicle states it as PX4 does (``MPC_THR_HOVER``).
HOVER_THRUST = 0.53
SPEED_LIMITS = ("MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN")


def local_from_global(lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """North and east of home (m) of a latitude/longitude, flat earth about home."""
    north = math.radians(lat_deg - HOME_LAT) * EARTH_RADIUS_M
    east = math.radians(lon_deg - HOME_LON) * EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT))
    return north, east


async def heading_deg(drone: Drone) -> float:
    euler = await first(drone.telemetry.subscribe_attitude_euler(), lambda e: math.isfinite(e.yaw_deg),
                        2.0, "attitude_euler")
    return float(euler.yaw_deg)


def angle_diff_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def mean_velocity(samples: list[Sample]) -> tuple[float, float, float]:
    n = max(len(samples), 1)
    return (sum(s.vn for s in samples) / n, sum(s.ve for s in samples) / n, sum(s.vd for s in samples) / n)


# ============================================================== examples/telemetry.py
def test_telemetry_example_battery_gps_in_air_position_home_health(emulator: StartEmulator) -> None:
    """What ``telemetry.py`` prints (battery, gps_info, in_air, position) and what the other
    examples wait for before arming (health with global and home position ok, home)."""
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone:
            await wait_ready(drone)
            battery = await first(drone.telemetry.subscribe_battery(),
                                  lambda b: math.isfinite(b.remaining_percent), 5.0, "battery")
            assert 0.0 < battery.remaining_percent <= 100.0 and battery.voltage_v > 10.0
            gps = await first(drone.telemetry.subscribe_gps_info(), lambda g: g.fix_type == FixType.FIX_3D,
                              5.0, "gps_info with a 3-D fix")
            assert gps.num_satellites > 5
            assert await first(drone.telemetry.subscribe_in_air(), lambda a: True, 5.0, "in_air") is False
            pos = await first(drone.telemetry.subscribe_position(), lambda p: math.isfinite(p.latitude_deg),
                              5.0, "position")
            assert (pos.latitude_deg, pos.longitude_deg) == pytest.approx((HOME_LAT, HOME_LON), abs=1e-6)
            assert pos.relative_altitude_m == pytest.approx(0.0, abs=0.05)
            assert pos.absolute_altitude_m == pytest.approx(HOME_ALT, abs=0.05)
            home = await first(drone.telemetry.subscribe_home(), lambda h: math.isfinite(h.latitude_deg),
                               5.0, "home")
            assert (home.latitude_deg, home.longitude_deg) == pytest.approx((HOME_LAT, HOME_LON), abs=1e-6)
            assert home.absolute_altitude_m == pytest.approx(HOME_ALT, abs=0.01)

    run_flow(scenario(), 0.0)
    emu.assert_healthy()


# ====================================================== examples/offboard_attitude.py
#: offboard_attitude.py's thrust: the attitude target's normalised rotor speed.
THRUST = 0.6


def test_offboard_attitude_example_climbs_and_tilts(emulator: StartEmulator) -> None:
    """Roll ±30° and 0° at 60 % thrust for 2 s each from the ground: the thrust lifts the
    vehicle (60 % rotor speed is above hover, about 53 %) and the roll follows the target."""
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            await wait_ready(drone)
            await arm(drone, rec)
            await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.0))
            await drone.offboard.start()
            await rec.wait_mode(FlightMode.OFFBOARD, 2.0)
            ground = rec.last
            rolls: dict[float, list[float]] = {}
            for roll in (30.0, -30.0, 0.0):
                await drone.offboard.set_attitude(Attitude(roll, 0.0, 0.0, THRUST))
                huds = asyncio.create_task(rec.during(drone.telemetry.subscribe_fixedwing_metrics(), 2.0))
                euler = await rec.during(drone.telemetry.subscribe_attitude_euler(), 2.0)
                rolls[roll] = [e.roll_deg for e in euler]
                hud = await huds  # the last phase's: level
            top = rec.last
            await drone.offboard.stop()
            await rec.wait_mode(FlightMode.HOLD, 2.0, "after offboard.stop")

            for roll, seen in rolls.items():
                assert seen, f"no attitude during the {roll:g}° phase"
                closest = min(abs(r - roll) for r in seen)
                assert closest < 3.0, (f"roll never came within 3° of {roll:g}° in 2 s (seen "
                                       f"{min(seen):.1f}..{max(seen):.1f}°) {rec.context()}")
            assert top.alt_m > ground.alt_m + 2.0 and top.vd < -1.0, (
                f"60 % thrust did not climb: {ground.alt_m:.2f} m → {top.alt_m:.2f} m, "
                f"climb {-top.vd:.2f} m/s after 6 s {rec.context()}")
            # VFR_HUD's throttle is the collective thrust as a share of full thrust, mean Ω²/Ω_max²
            # (MAVSDK's "percentage" is that share, 0..1).
            throttle = sorted({round(m.throttle_percentage, 2) for m in hud})
            assert throttle and all(abs(t - THRUST ** 2) <= 0.04 for t in throttle), (
                f"level at thrust {THRUST:g}: VFR_HUD throttle {throttle}, expected {THRUST ** 2:.2f} "
                f"{rec.context()}")
            print(f"offboard_attitude: climbed {top.alt_m - ground.alt_m:.1f} m in 6 s, climbing at "
                  f"{-top.vd:.1f} m/s; VFR_HUD throttle {throttle} at thrust {THRUST:g}")

    run_flow(scenario(), 15.0)
    emu.assert_healthy()


# ==================================================== examples/offboard_position_ned.py
#: The example's legs: (north, east, down, yaw_deg) held for so many seconds.
POSITION_LEGS: tuple[tuple[tuple[float, float, float, float], float], ...] = (
    ((0.0, 0.0, -5.0, 0.0), 10.0),
    ((5.0, 0.0, -5.0, 90.0), 10.0),
    ((5.0, 10.0, -5.0, 90.0), 15.0),
    ((0.0, 10.0, 0.0, 180.0), 10.0),
)
#: How far the vehicle may rise above the 5 m altitude step, m.
ALT_OVERSHOOT_M = 0.25


def test_offboard_position_ned_example_reaches_each_point_within_limits(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            limits = await read_params(drone, SPEED_LIMITS)
            await wait_ready(drone)
            await arm(drone, rec)
            await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
            await drone.offboard.start()
            await rec.wait_mode(FlightMode.OFFBOARD, 2.0)
            t_start, misses, peak = rec.now, [], math.nan
            for i, ((n, e, d, yaw), hold_s) in enumerate(POSITION_LEGS):
                t_leg = rec.now
                await drone.offboard.set_position_ned(PositionNedYaw(n, e, d, yaw))
                await rec.sleep(hold_s)
                s = rec.last
                miss = math.dist((s.n_m, s.e_m, s.d_m), (n, e, d))
                misses.append(f"{miss:.2f}")
                assert miss <= 0.5, (f"leg {i}: {miss:.2f} m from N {n:g} E {e:g} D {d:g} after {hold_s:g} s "
                                     f"{rec.context()}")
                heading = await heading_deg(drone)
                assert angle_diff_deg(heading, yaw) < 5.0, f"leg {i}: heading {heading:.1f}°, target {yaw:g}°"
                if i == 0:
                    peak = max(x.alt_m for x in rec.since(t_leg))
                    assert peak <= 5.0 + ALT_OVERSHOOT_M, (
                        f"the 5 m altitude step overshot to {peak:.2f} m (> {ALT_OVERSHOOT_M} m over) "
                        f"{rec.context()}")
            print(f"position_ned: leg misses {', '.join(misses)} m, 5 m step peak {peak:.2f} m, "
                  f"{assert_within_limits(rec.since(t_start), limits, rec)}")
            await drone.offboard.stop()

    run_flow(scenario(), sum(h for _, h in POSITION_LEGS) + 5.0)
    emu.assert_healthy()


# ==================================================== examples/offboard_velocity_ned.py
#: The example's legs: (v north, v east, v down, yaw_deg) held for so many seconds.
VELOCITY_LEGS: tuple[tuple[tuple[float, float, float, float], float], ...] = (
    ((0.0, 0.0, -2.0, 0.0), 4.0),
    ((2.0, 0.0, 0.0, 90.0), 4.0),
    ((-2.0, 0.0, 0.0, 270.0), 4.0),
    ((0.0, -2.0, 0.0, 90.0), 4.0),
    ((0.0, 2.0, 0.0, 90.0), 4.0),
    ((0.0, 0.0, 0.0, 180.0), 2.0),
    ((0.0, 0.0, 1.0, 0.0), 4.0),
)
#: |velocity − setpoint| allowed over the last half second of a leg, m/s.
VELOCITY_TOL_MPS = 0.3
#: The slowest yaw rate a PX4 user may meet (MPC_YAWRAUTO_MAX's default), deg/s: a leg's
#: heading is checked only if its turn had the time at this rate, plus a second.
YAW_RATE_DEGPS = 45.0


def test_offboard_velocity_ned_example_tracks_each_velocity_within_limits(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            limits = await read_params(drone, SPEED_LIMITS)
            await wait_ready(drone)
            await arm(drone, rec)
            await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            await drone.offboard.start()
            await rec.wait_mode(FlightMode.OFFBOARD, 2.0)
            t_start = rec.now
            previous_yaw, errors = 0.0, []
            for i, ((vn, ve, vd, yaw), hold_s) in enumerate(VELOCITY_LEGS):
                turn, previous_yaw = (yaw - previous_yaw + 180.0) % 360.0 - 180.0, yaw
                await drone.offboard.set_velocity_ned(VelocityNedYaw(vn, ve, vd, yaw))
                await rec.sleep(hold_s - 0.5)
                t_tail = rec.now
                await rec.sleep(0.5)
                got = mean_velocity(rec.since(t_tail))
                err = math.dist(got, (vn, ve, vd))
                errors.append(f"{err:.2f}")
                assert err <= VELOCITY_TOL_MPS, (
                    f"leg {i}: velocity ({got[0]:.2f}, {got[1]:.2f}, {got[2]:.2f}) m/s NED after "
                    f"{hold_s:g} s, setpoint ({vn:g}, {ve:g}, {vd:g}) {rec.context()}")
                if abs(turn) / YAW_RATE_DEGPS + 1.0 <= hold_s:  # the turn had time to finish
                    heading = await heading_deg(drone)
                    assert angle_diff_deg(heading, yaw) < 5.0, f"leg {i}: heading {heading:.1f}° for {yaw:g}°"
                assert rec.mode == FlightMode.OFFBOARD, f"leg {i}: left OFFBOARD {rec.context()}"
            print(f"velocity_ned: leg errors {', '.join(errors)} m/s, "
                  f"{assert_within_limits(rec.since(t_start), limits, rec)}")
            await drone.offboard.stop()

    run_flow(scenario(), sum(h for _, h in VELOCITY_LEGS) + 5.0)
    emu.assert_healthy()


# ======================================================== examples/takeoff_and_land.py
TAKEOFF_ALT_M = 10.0


def test_takeoff_and_land_example_reaches_takeoff_altitude_then_lands_and_disarms(
        emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            await drone.action.set_takeoff_altitude(TAKEOFF_ALT_M)
            params = await read_params(drone, ("MIS_TAKEOFF_ALT", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN"))
            alt = params["MIS_TAKEOFF_ALT"]
            assert alt == pytest.approx(TAKEOFF_ALT_M)
            await wait_ready(drone)
            await arm(drone, rec)
            t_start = rec.now
            await drone.action.takeoff()
            await rec.wait_mode(FlightMode.TAKEOFF, 2.0, "after action.takeoff")
            t_done = await rec.wait_mode(FlightMode.HOLD, alt / 0.5 + 5.0, "after the takeoff")
            done = rec.at(t_done)
            assert abs(done.alt_m - alt) <= 0.02 * alt, (
                f"takeoff reported complete at {done.alt_m:.2f} m, MIS_TAKEOFF_ALT {alt:g} m (2 % is "
                f"{0.02 * alt:.2f} m) {rec.context()}")
            t_hold = rec.now
            await rec.sleep(5.0)  # the example sleeps 10 s after takeoff(): the rest is the climb
            held = rec.since(t_hold)
            worst = max(abs(s.alt_m - alt) for s in held)
            assert worst <= 0.02 * alt, f"HOLD after takeoff left {alt:g} m by {worst:.2f} m {rec.context()}"
            await drone.action.land()
            await rec.wait_mode(FlightMode.LAND, 2.0, "after action.land")
            touchdown = await rec.wait_disarmed(alt / 0.5 + 10.0, "after action.land")
            landed = await first(drone.telemetry.subscribe_landed_state(),
                                 lambda s: s == LandedState.ON_GROUND, 2.0, "landed state ON_GROUND")
            assert landed == LandedState.ON_GROUND
            assert touchdown.alt_m == pytest.approx(0.0, abs=0.1)
            miss = touchdown.dist_xy(0.0, 0.0)
            assert miss <= 1.0, f"landed {miss:.2f} m from the takeoff point {rec.context()}"
            flight = rec.since(t_start)
            _, up, down = max_speeds(flight)
            assert up <= params["MPC_Z_VEL_MAX_UP"] * 1.1 and down <= params["MPC_Z_VEL_MAX_DN"] * 1.1, (
                f"climbed at {up:.2f}, descended at {down:.2f} m/s {rec.context()}")
            print(f"takeoff_and_land: complete at {done.alt_m:.3f} m of {alt:g}, held within {worst:.3f} m, "
                  f"landed {miss:.2f} m from the takeoff point, climb {up:.2f} m/s, descent {down:.2f} m/s")

    run_flow(scenario(), TAKEOFF_ALT_M / 0.5 * 2 + 30.0)
    emu.assert_healthy()


# =================================================================== examples/goto.py
#: goto.py's target and height above home.
GOTO_LAT, GOTO_LON, GOTO_HEIGHT_M = 47.397606, 8.543060, 20.0
#: "Arrived": this close (m, horizontal and vertical) and slower than 0.2 m/s.
GOTO_TOL_M = 2.0


def test_goto_example_arrives_and_holds(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)
    n_goal, e_goal = local_from_global(GOTO_LAT, GOTO_LON)
    distance = math.hypot(n_goal, e_goal)  # about 191 m west-south-west

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            limits = await read_params(drone, SPEED_LIMITS)
            await wait_ready(drone)
            home = await first(drone.telemetry.subscribe_home(),
                               lambda h: math.isfinite(h.absolute_altitude_m), 5.0, "home")
            await arm(drone, rec)
            await drone.action.takeoff()
            await rec.sleep(1.0)
            t_go = rec.now
            goal_amsl = home.absolute_altitude_m + GOTO_HEIGHT_M  # goto_location takes AMSL
            await drone.action.goto_location(GOTO_LAT, GOTO_LON, goal_amsl, 0.0)
            # At 2 m/s (slower than any PX4 cruise speed) plus the climb: a generous but finite bound.
            there = await rec.settle(n_goal, e_goal, GOTO_HEIGHT_M, GOTO_TOL_M, distance / 2.0 + 20.0,
                                     "goto_location")
            assert rec.mode == FlightMode.HOLD, f"goto did not fly in HOLD {rec.context()}"
            t_there = rec.now
            await rec.sleep(5.0)
            drift = max(s.dist_xy(there.n_m, there.e_m) for s in rec.since(t_there))
            assert drift <= 0.5 and abs(rec.last.alt_m - GOTO_HEIGHT_M) <= GOTO_TOL_M, (
                f"did not hold at the goto point: drifted {drift:.2f} m in 5 s {rec.context()}")
            # What a ground station shows there: GLOBAL_POSITION_INT and GPS_RAW_INT at the target.
            pos = await first(drone.telemetry.subscribe_position(), lambda p: True, 2.0, "position")
            raw = await first(drone.telemetry.subscribe_raw_gps(), lambda r: True, 2.0, "raw_gps")
            for name, fix in (("position", pos), ("raw_gps", raw)):
                n, e = local_from_global(fix.latitude_deg, fix.longitude_deg)
                amsl = fix.absolute_altitude_m
                off = math.hypot(n - n_goal, e - e_goal)
                assert off <= GOTO_TOL_M and abs(amsl - goal_amsl) <= GOTO_TOL_M, (
                    f"{name} at the goto point: {off:.2f} m from the target, {amsl:.2f} m AMSL for "
                    f"{goal_amsl:.2f}")
            assert pos.relative_altitude_m == pytest.approx(GOTO_HEIGHT_M, abs=GOTO_TOL_M)
            speeds = assert_within_limits(rec.since(t_go), limits, rec)
            miss = math.dist((there.n_m, there.e_m, there.alt_m), (n_goal, e_goal, GOTO_HEIGHT_M))
            print(f"goto: {distance:.0f} m away, arrived {there.t_s - t_go:.1f} s after the command, "
                  f"{miss:.2f} m from the target, held within {drift:.2f} m, {speeds}")

    run_flow(scenario(), distance / 2.0 + 40.0)
    emu.assert_healthy()


# ========================================================= examples/manual_control.py
class Sticks:
    """Streams MANUAL_CONTROL through MAVSDK's plugin every :data:`STICK_PERIOD_S` until stopped.

    ``(x, y, z, r)`` as MAVSDK takes them: x pitch (forward +), y roll (right +), z throttle
    0..1 (0.5 centre), r yaw.
    """

    def __init__(self, plugin: ManualControlAsync, rec: Recorder) -> None:
        self.plugin = plugin
        self.rec = rec
        self.value = (0.0, 0.0, 0.5, 0.0)
        self.last_sent = 0.0
        self._task: asyncio.Task[None] | None = None

    async def _send(self) -> None:
        while True:
            await self.plugin.set_manual_control_input(*self.value)
            self.last_sent = self.rec.now
            await asyncio.sleep(STICK_PERIOD_S)

    def start(self) -> None:
        self._task = asyncio.create_task(self._send())

    async def stop(self) -> float:
        """Stop sending; the vehicle's time (the recorder's clock) when the last input was sent."""
        if self._task is not None:
            self._task.cancel()
            with suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        return self.last_sent


#: The roll stick of the ALTCTL flow (a share of full deflection).
STICK_ROLL = 0.3
#: NAV_RCL_ACT → the mode PX4's RC-loss failsafe switches to.
RC_LOSS_MODES = {1: FlightMode.HOLD, 2: FlightMode.RETURN_TO_LAUNCH, 3: FlightMode.LAND}


def test_manual_control_example_posctl_sticks_move_centred_hold_then_rc_loss(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            manual = ManualControlAsync(drone.system)
            sticks = Sticks(manual, rec)
            try:
                await fly_posctl(drone, rec, sticks, manual)
            finally:
                await sticks.stop()
                manual.destroy()

    run_flow(scenario(), 60.0)
    emu.assert_healthy()


async def fly_posctl(drone: Drone, rec: Recorder, sticks: Sticks, manual: ManualControlAsync) -> None:
    params = await read_params(drone, (*SPEED_LIMITS, "COM_RC_LOSS_T", "NAV_RCL_ACT"))
    await wait_ready(drone)
    sticks.start()  # centred sticks before arming, as the example
    await take_off(drone, rec, 5.0)
    await manual.start_position_control()
    t_posctl = await rec.wait_mode(FlightMode.POSCTL, 2.0, "after start_position_control")
    heading = math.radians(await heading_deg(drone))
    fwd, right = (math.cos(heading), math.sin(heading)), (-math.sin(heading), math.cos(heading))

    async def hold_still(what: str, seconds: float) -> Sample:
        start = rec.last
        t0 = rec.now
        await rec.sleep(seconds)
        drift = max(s.dist_xy(start.n_m, start.e_m) for s in rec.since(t0))
        climb = max(abs(s.alt_m - start.alt_m) for s in rec.since(t0))
        assert drift <= 0.5 and climb <= 0.5, (f"{what}: centred sticks drifted {drift:.2f} m, "
                                               f"{climb:.2f} m in height in {seconds:g} s {rec.context()}")
        return rec.last

    async def deflect(value: tuple[float, float, float, float], seconds: float) -> tuple[Sample, Sample]:
        start = rec.last
        sticks.value = value
        await rec.sleep(seconds)
        sticks.value = (0.0, 0.0, 0.5, 0.0)
        return start, rec.last

    def along(a: Sample, b: Sample, axis: tuple[float, float]) -> float:
        return (b.n_m - a.n_m) * axis[0] + (b.e_m - a.e_m) * axis[1]

    await hold_still("after entering POSCTL", 3.0)
    for name, value, axis in (("forward", (0.5, 0.0, 0.5, 0.0), fwd), ("right", (0.0, 0.5, 0.5, 0.0), right)):
        a, b = await deflect(value, 4.0)
        moved = along(a, b, axis)
        assert moved > 2.0, f"stick {name} 50 % for 4 s moved {moved:.2f} m {name} {rec.context()}"
        print(f"manual_control: stick {name} 50 % for 4 s moved {moved:.2f} m")
        await rec.wait(lambda s: s.speed_xy < 0.2, 5.0, f"stop after the {name} stick was centred")
        await hold_still(f"after the {name} stick", 2.0)
    a, b = await deflect((0.0, 0.0, 0.8, 0.0), 2.0)
    assert b.alt_m - a.alt_m > 0.5, f"throttle 80 % for 2 s climbed {b.alt_m - a.alt_m:.2f} m {rec.context()}"
    await rec.wait(lambda s: abs(s.vd) < 0.2, 3.0, "climb stopped after the throttle was centred")
    await hold_still("after the throttle", 2.0)
    modes_while_sending = rec.modes_since(t_posctl)
    assert modes_while_sending == [FlightMode.POSCTL], f"left POSCTL while sticks were sent {rec.context()}"
    assert_within_limits(rec.since(t_posctl), params, rec)

    t_last = await sticks.stop()
    loss_s, action = params["COM_RC_LOSS_T"], int(params["NAV_RCL_ACT"])
    expected = RC_LOSS_MODES.get(action)
    assert expected is not None, f"NAV_RCL_ACT {action}: no RC-loss failsafe mode to expect"
    t_failsafe = await rec.wait_mode(expected, loss_s + 2.0,
                                     f"(NAV_RCL_ACT {action}) after the sticks stopped")
    # Not before COM_RC_LOSS_T (less a sample period), and reported by the next HEARTBEAT (1 Hz).
    after_s = t_failsafe - t_last
    assert loss_s - 0.1 <= after_s <= loss_s + 1.5, (
        f"RC-loss failsafe {after_s:.2f} s after the last input, COM_RC_LOSS_T {loss_s:g} s {rec.context()}")
    print(f"manual_control: {expected.name} {after_s:.2f} s after the last input, COM_RC_LOSS_T {loss_s:g} s")


def test_manual_control_altitude_control_sticks_tilt_and_turn_centred_throttle_holds_height(
        emulator: StartEmulator) -> None:
    """``start_altitude_control`` (ALTCTL), the example's other mode: the roll stick tilts the
    vehicle by its share of ``MPC_MAN_TILT_MAX``, the yaw stick turns it clockwise, and the
    centred throttle holds the height throughout (there is no position hold in ALTCTL)."""
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            manual = ManualControlAsync(drone.system)
            sticks = Sticks(manual, rec)
            try:
                await fly_altctl(drone, rec, sticks, manual)
            finally:
                await sticks.stop()
                manual.destroy()

    run_flow(scenario(), 40.0)
    emu.assert_healthy()


async def fly_altctl(drone: Drone, rec: Recorder, sticks: Sticks, manual: ManualControlAsync) -> None:
    params = await read_params(drone, ("MPC_MAN_TILT_MAX", "MPC_HOLD_DZ"))
    tilt_max, dz = params["MPC_MAN_TILT_MAX"], params["MPC_HOLD_DZ"]
    await wait_ready(drone)
    sticks.start()
    start = await take_off(drone, rec, 5.0)
    await manual.start_altitude_control()
    t_altctl = await rec.wait_mode(FlightMode.ALTCTL, 2.0, "after start_altitude_control")
    sticks.value = (0.0, STICK_ROLL, 0.5, 0.0)
    await rec.sleep(1.0)
    euler = await rec.during(drone.telemetry.subscribe_attitude_euler(), 0.5)
    # The stick's share of MPC_MAN_TILT_MAX, measured from the deadzone's edge or not.
    low, high = tilt_max * (STICK_ROLL - dz) / (1.0 - dz), tilt_max * STICK_ROLL
    roll = sum(e.roll_deg for e in euler) / max(len(euler), 1)
    assert low - 1.0 <= roll <= high + 1.0, (
        f"roll stick {STICK_ROLL:g}: roll {roll:.1f}°, not {low:.1f}..{high:.1f}° (MPC_MAN_TILT_MAX "
        f"{tilt_max:g}°, MPC_HOLD_DZ {dz:g}) {rec.context()}")
    sticks.value = (0.0, 0.0, 0.5, 0.0)
    heading0 = await heading_deg(drone)
    sticks.value = (0.0, 0.0, 0.5, 0.3)
    await rec.sleep(1.0)
    sticks.value = (0.0, 0.0, 0.5, 0.0)
    turned = (await heading_deg(drone) - heading0 + 180.0) % 360.0 - 180.0
    assert turned > 10.0, f"yaw stick 0.3 for 1 s turned {turned:.1f}° {rec.context()}"
    await rec.sleep(2.0)
    height = max(abs(s.alt_m - start.alt_m) for s in rec.since(t_altctl))
    assert height <= 0.5, f"centred throttle in ALTCTL: height changed {height:.2f} m {rec.context()}"
    assert rec.modes_since(t_altctl) == [FlightMode.ALTCTL], f"left ALTCTL {rec.context()}"
    print(f"altctl: roll {roll:.1f}° (for {low:.1f}..{high:.1f}°), turned {turned:.1f}°, "
          f"height within {height:.2f} m")


# ======================================================== action.return_to_launch
RTL_ALT_M = 10.0


def test_return_to_launch_flies_home_lands_within_1_m_and_disarms(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)
    away_n, away_e = 30.0, 20.0

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            await drone.action.set_return_to_launch_altitude(RTL_ALT_M)
            params = await read_params(drone, (*SPEED_LIMITS, "RTL_RETURN_ALT"))
            assert params["RTL_RETURN_ALT"] == pytest.approx(RTL_ALT_M)
            await wait_ready(drone)
            await take_off(drone, rec, 5.0)
            lat, lon = _global(away_n, away_e)
            await drone.action.goto_location(lat, lon, HOME_ALT + 5.0, 0.0)
            await rec.settle(away_n, away_e, 5.0, GOTO_TOL_M, 40.0, "goto_location away from home")
            t_rtl = rec.now
            await drone.action.return_to_launch()
            await rec.wait_mode(FlightMode.RETURN_TO_LAUNCH, 2.0, "after action.return_to_launch")
            touchdown = await rec.wait_disarmed(80.0, "after return_to_launch")
            flight = rec.since(t_rtl)
            peak = max(s.alt_m for s in flight)
            assert peak >= RTL_ALT_M * 0.95, f"RTL flew home at {peak:.2f} m, RTL_RETURN_ALT {RTL_ALT_M:g}"
            miss = touchdown.dist_xy(0.0, 0.0)
            assert miss <= 1.0, f"RTL landed {miss:.2f} m from home {rec.context()}"
            assert touchdown.alt_m == pytest.approx(0.0, abs=0.1)
            print(f"return_to_launch: flew home at up to {peak:.2f} m, landed {miss:.2f} m from home, "
                  f"{assert_within_limits(flight, params, rec)}")

    run_flow(scenario(), 140.0)
    emu.assert_healthy()


def _global(north_m: float, east_m: float) -> tuple[float, float]:
    lat = HOME_LAT + math.degrees(north_m / EARTH_RADIUS_M)
    lon = HOME_LON + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT))))
    return lat, lon


# ============================================== HOLD after offboard (offboard.stop())
ROLL_DEG, ROLL_HOLD_S = 10.0, 3.0
#: Beyond PX4's jerk-limited braking distance: this long at the entry speed (the command's
#: way from MAVSDK to the vehicle, which at SPEEDUP 5 is 5 times longer in the vehicle's
#: time, and the attitude loop's lag), plus a fixed allowance, s and m.
BRAKE_REACTION_S, BRAKE_EXTRA_M = 0.2, 0.3


async def roll_away(drone: Drone, rec: Recorder) -> Sample:
    """Take off to 5 m, then roll :data:`ROLL_DEG` in OFFBOARD attitude for :data:`ROLL_HOLD_S`
    at the thrust that keeps the height; the last sample before the caller's next command.

    The entry is that sample, not the one at which MAVSDK reports the next mode: HEARTBEAT
    reports a mode up to 1 s late.
    """
    hover = (await all_params(drone)).get("MPC_THR_HOVER", HOVER_THRUST)
    await wait_ready(drone)
    await take_off(drone, rec, 5.0)
    thrust = hover / math.sqrt(math.cos(math.radians(ROLL_DEG)))  # level flight at the tilt (T ∝ Ω²)
    await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, hover))
    await drone.offboard.start()
    await rec.wait_mode(FlightMode.OFFBOARD, 2.0)
    await drone.offboard.set_attitude(Attitude(ROLL_DEG, 0.0, 0.0, thrust))
    await rec.sleep(ROLL_HOLD_S)
    entry = rec.last
    assert entry.speed_xy > 3.0, f"a 10° roll for 3 s built up {entry.speed_xy:.2f} m/s only {rec.context()}"
    return entry


def braking(v0: float, acc: float, jerk: float) -> tuple[float, float]:
    """PX4's braking distance from ``v0`` (m/s) at ``MPC_ACC_HOR`` (m/s²) and ``MPC_JERK_AUTO``
    (m/s³), v²/(2a) + v·a/(2j) (the acceleration ramps up and down at the jerk limit), and
    the bound the tests allow, m."""
    ideal = v0 * v0 / (2.0 * acc) + v0 * acc / (2.0 * jerk)
    return ideal, ideal + v0 * BRAKE_REACTION_S + BRAKE_EXTRA_M


def test_hold_after_a_10_deg_roll_brakes_within_px4_braking_distance(
        emulator: StartEmulator, record_property: Callable[[str, Any], None]) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            params = await read_params(drone, ("MPC_ACC_HOR", "MPC_JERK_AUTO"))
            acc, jerk = params["MPC_ACC_HOR"], params["MPC_JERK_AUTO"]
            entry = await roll_away(drone, rec)
            await drone.offboard.stop()
            await rec.wait_mode(FlightMode.HOLD, 2.0, "after offboard.stop")
            v0 = entry.speed_xy
            await rec.wait(lambda s: s.speed_xy < 0.1, 15.0, "stop in HOLD")
            t_still = rec.now
            await rec.sleep(3.0)
            path = rec.since(entry.t_s)
            stop_m = max(s.dist_xy(entry.n_m, entry.e_m) for s in path)
            ideal, bound = braking(v0, acc, jerk)
            figure = (f"HOLD at {v0:.2f} m/s stopped in {stop_m:.2f} m; v²/(2a) + v·a/(2j) = {ideal:.2f} m "
                      f"(MPC_ACC_HOR {acc:g}, MPC_JERK_AUTO {jerk:g}), bound {bound:.2f} m "
                      f"(+{BRAKE_REACTION_S:g} s·v + {BRAKE_EXTRA_M:g} m)")
            record_property("hold_braking", figure)
            print(figure)
            assert stop_m <= bound, f"{figure} {rec.context()}"
            held = rec.since(t_still)
            drift = max(s.dist_xy(held[0].n_m, held[0].e_m) for s in held)
            sag = max(abs(s.alt_m - entry.alt_m) for s in path)
            assert drift <= 0.3, f"{figure}; then drifted {drift:.2f} m in 3 s {rec.context()}"
            assert sag <= 1.0, f"{figure}; height changed by {sag:.2f} m while braking {rec.context()}"

    run_flow(scenario(), 45.0)
    emu.assert_healthy()


# ============================================================ LAND where commanded
LAND_SPEED_MPS = 1.0


def test_land_while_moving_lands_within_1_m_of_where_commanded(emulator: StartEmulator) -> None:
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            await wait_ready(drone)
            await take_off(drone, rec, 5.0)
            await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            await drone.offboard.start()
            await rec.wait_mode(FlightMode.OFFBOARD, 2.0)
            await drone.offboard.set_velocity_ned(VelocityNedYaw(LAND_SPEED_MPS, 0.0, 0.0, 0.0))
            await rec.sleep(4.0)
            at_cmd = rec.last  # the mode shows in the next HEARTBEAT, up to 1 s later
            await drone.action.land()
            await rec.wait_mode(FlightMode.LAND, 2.0, "after action.land")
            assert at_cmd.speed_xy > 0.5 * LAND_SPEED_MPS, f"not moving when LAND came {rec.context()}"
            touchdown = await rec.wait_disarmed(40.0, "after action.land")
            miss = touchdown.dist_xy(at_cmd.n_m, at_cmd.e_m)
            assert miss <= 1.0, (f"LAND commanded at {at_cmd.show()} touched down {miss:.2f} m away "
                                 f"{rec.context()}")
            assert touchdown.alt_m == pytest.approx(0.0, abs=0.1)
            print(f"land: commanded at {at_cmd.speed_xy:.2f} m/s, touched down {miss:.2f} m away")

    run_flow(scenario(), 70.0)
    emu.assert_healthy()


def test_land_after_a_10_deg_roll_lands_within_1_m_of_where_commanded(
        emulator: StartEmulator, record_property: Callable[[str, Any], None]) -> None:
    """LAND straight from the roll that once left the vehicle sliding on (landing 116 m away):
    it brakes, comes back and touches down within 1 m of where LAND was commanded, although
    braking alone takes it v²/(2·MPC_ACC_HOR) past that point."""
    emu = start_flight_emulator(emulator)

    async def scenario() -> None:
        async with connect(emu.ports[0]) as drone, Recorder(drone) as rec:
            params = await read_params(drone, ("MPC_ACC_HOR", "MPC_JERK_AUTO"))
            entry = await roll_away(drone, rec)
            await drone.action.land()
            await rec.wait_mode(FlightMode.LAND, 2.0, "after action.land")
            touchdown = await rec.wait_disarmed(40.0, "after action.land")
            miss = touchdown.dist_xy(entry.n_m, entry.e_m)
            ideal, _ = braking(entry.speed_xy, params["MPC_ACC_HOR"], params["MPC_JERK_AUTO"])
            figure = (f"LAND at {entry.speed_xy:.2f} m/s touched down {miss:.2f} m from where it was "
                      f"commanded (braking alone takes {ideal:.2f} m)")
            record_property("land_braking", figure)
            print(figure)
            assert miss <= 1.0, f"{figure} {rec.context()}"
            assert touchdown.alt_m == pytest.approx(0.0, abs=0.1)

    run_flow(scenario(), 50.0)
    emu.assert_healthy()
