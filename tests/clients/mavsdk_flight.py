"""What the MAVSDK flight tests share: a faster-than-real-time emulator, a flight recorder, PX4's limits.

The emulator runs at :data:`SPEEDUP` simulated seconds per wall second. MAVSDK's own
clocks are wall clocks: it resends the last offboard setpoint at 20 Hz and its GCS
HEARTBEAT at 1 Hz, so at ``--speedup 5`` the vehicle sees a setpoint every 0.25 s and a
heartbeat every 5 s of its time, inside ``COM_OF_LOSS_T`` (1 s) and ``COM_DL_LOSS_T``
(10 s); at 10 the heartbeats would come exactly ``COM_DL_LOSS_T`` apart and trip the
link-loss failsafe. Manual-control input is not resent by MAVSDK: the tests send it
themselves every :data:`STICK_PERIOD_S` (0.1 s of the vehicle's time, inside
``COM_RC_LOSS_T`` 0.5 s). MAVSDK's command timeouts are wall time too, and ample: the
emulator answers a command within a tick.

:class:`Recorder` records the raw LOCAL_POSITION_NED (through MAVSDK's ``mavlink_direct``,
with its ``time_boot_ms``), the flight mode, the armed state and STATUSTEXT for a whole
flow, so that assertions read the path the vehicle flew, not one sample of it, and a
failure message can quote what the vehicle said. The vehicle's time is the flows' clock:
every sleep and timeout is simulated seconds, so a loaded machine that slows the
emulator does not shorten the examples' legs.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections.abc import AsyncGenerator, Callable, Coroutine, Sequence
from contextlib import aclosing
from dataclasses import dataclass
from typing import Any, TypeVar

import pytest

pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK 4.x (PyPI 'mavsdk>=4') is not installed")

from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState

from tests.clients.conftest import EmulatorProcess, StartEmulator
from tests.clients.test_mavsdk import Drone

#: Simulated seconds per wall second of the flight tests' emulator.
SPEEDUP = 5.0
#: Wall period of the manual-control input the tests send (10 Hz of simulated time).
STICK_PERIOD_S = 0.02
T = TypeVar("T")


def wall(sim_s: float) -> float:
    """Wall seconds for ``sim_s`` simulated seconds at :data:`SPEEDUP`."""
    return sim_s / SPEEDUP


def start_flight_emulator(emulator: StartEmulator, *extra: str) -> EmulatorProcess:
    """The nonlinear plant at :data:`SPEEDUP` with one link."""
    return emulator("nonlinear", 1, "--speedup", f"{SPEEDUP:g}", *extra)


def run_flow(scenario: Coroutine[Any, Any, None], sim_s: float, overhead_s: float = 25.0) -> None:
    """Run one flow bounded by ``sim_s`` simulated seconds (in wall time, :func:`_wall_cap`)
    plus ``overhead_s`` wall (connection, parameter download)."""
    asyncio.run(asyncio.wait_for(scenario, _wall_cap(sim_s) + overhead_s))


@dataclass(frozen=True)
class Sample:
    """One LOCAL_POSITION_NED: the vehicle's time, position and velocity.

    ``t_s``: its ``time_boot_ms`` (simulated s); ``n_m, e_m, d_m``: position about home
    (m, NED); ``vn, ve, vd``: velocity (m/s, NED).
    """

    t_s: float
    n_m: float
    e_m: float
    d_m: float
    vn: float
    ve: float
    vd: float

    @property
    def alt_m(self) -> float:
        """Height above home, m up."""
        return -self.d_m

    @property
    def speed_xy(self) -> float:
        """Horizontal speed, m/s."""
        return math.hypot(self.vn, self.ve)

    def dist_xy(self, n_m: float, e_m: float) -> float:
        """Horizontal distance to (``n_m``, ``e_m``), m."""
        return math.hypot(self.n_m - n_m, self.e_m - e_m)

    def show(self) -> str:
        return (f"t {self.t_s:.2f} s: N {self.n_m:.2f} E {self.e_m:.2f} alt {self.alt_m:.2f} m, "
                f"v ({self.vn:.2f}, {self.ve:.2f}, {self.vd:.2f}) m/s")


def _sample(message: Any) -> Sample:
    f = json.loads(message.fields_json)
    return Sample(f["time_boot_ms"] / 1000.0, f["x"], f["y"], f["z"], f["vx"], f["vy"], f["vz"])


class Recorder:
    """Every LOCAL_POSITION_NED, flight mode, armed state and STATUSTEXT of a flow, on the vehicle's clock.

    The samples come raw (MAVSDK's ``mavlink_direct``), with their ``time_boot_ms``: the
    vehicle's simulated time is the flow's clock (:attr:`now`), so the examples' sleeps
    (:meth:`sleep`) and every timeout are simulated seconds even when the emulator runs
    slower than :data:`SPEEDUP` on a loaded machine; each wait is also capped in wall time
    (:func:`_wall_cap`). Modes, armed state and texts are stamped with :attr:`now` when
    MAVSDK reports them.
    """

    def __init__(self, drone: Drone) -> None:
        self.drone = drone
        self.samples: list[Sample] = []
        self.modes: list[tuple[float, FlightMode]] = []
        self.armed: list[tuple[float, bool]] = []
        self.texts: list[str] = []
        self._direct = MavlinkDirectAsync(drone.system)
        self._tasks: list[asyncio.Task[None]] = []
        self._wall0 = time.monotonic()

    async def __aenter__(self) -> Recorder:
        t = self.drone.telemetry
        self._tasks = [
            asyncio.create_task(self._record(self._direct.subscribe_message("LOCAL_POSITION_NED"),
                                             self.samples, _sample)),
            asyncio.create_task(self._record(t.subscribe_flight_mode(), self.modes,
                                             lambda m: (self.now, m), changes_only=True)),
            asyncio.create_task(self._record(t.subscribe_armed(), self.armed,
                                             lambda a: (self.now, bool(a)), changes_only=True)),
            asyncio.create_task(self._record(t.subscribe_status_text(), self.texts,
                                             lambda s: f"{s.type.name}: {s.text}")),
        ]
        deadline = time.monotonic() + 5.0
        while not self.samples:
            if time.monotonic() > deadline:
                pytest.fail("MAVSDK: no LOCAL_POSITION_NED within 5 s")
            await asyncio.sleep(0.01)
        self._wall0 = time.monotonic()
        return self

    async def __aexit__(self, *exc: object) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._direct.destroy()

    @staticmethod
    async def _record(updates: AsyncGenerator[Any, None], into: list[Any], convert: Callable[[Any], Any],
                      changes_only: bool = False) -> None:
        async with aclosing(updates) as gen:
            async for value in gen:
                item = convert(value)
                if not changes_only or not into or into[-1][1] != item[1]:
                    into.append(item)

    # ------------------------------------------------------------------ reading
    @property
    def last(self) -> Sample:
        return self.samples[-1]

    @property
    def now(self) -> float:
        """The vehicle's time of the newest sample, simulated s."""
        return self.samples[-1].t_s if self.samples else 0.0

    @property
    def mode(self) -> FlightMode | None:
        return self.modes[-1][1] if self.modes else None

    def since(self, t_s: float) -> list[Sample]:
        """The samples stamped at or after ``t_s`` (simulated s)."""
        return [s for s in self.samples if s.t_s >= t_s]

    def at(self, t_s: float) -> Sample:
        """The last sample stamped at or before ``t_s`` (the first one if none)."""
        before = [s for s in self.samples if s.t_s <= t_s]
        return before[-1] if before else self.samples[0]

    def modes_since(self, t_s: float) -> list[FlightMode]:
        """The mode in force at ``t_s`` and every one reported after it."""
        then = [m for t, m in self.modes if t <= t_s][-1:]
        return then + [m for t, m in self.modes if t > t_s]

    def context(self) -> str:
        """The last sample, the modes flown and the vehicle's last messages, for failure messages."""
        modes = " > ".join(m.name for _, m in self.modes[-8:])
        texts = " | ".join(self.texts[-8:])
        last = self.last.show() if self.samples else "no sample"
        return f"[last {last}; modes {modes}; STATUSTEXT {texts or 'none'}; {self.pace()}]"

    def pace(self) -> str:
        """How fast the vehicle's clock ran against the wall clock since the recording began."""
        wall_s = time.monotonic() - self._wall0
        sim_s = self.now - self.samples[0].t_s if self.samples else 0.0
        return f"{sim_s:.1f} s simulated in {wall_s:.1f} s wall (x{sim_s / max(wall_s, 1e-9):.1f})"

    # ------------------------------------------------------------------ waiting
    async def _until(self, done: Callable[[], bool], timeout_sim_s: float) -> bool:
        """Poll ``done`` until it holds or ``timeout_sim_s`` of the vehicle's time (wall-capped) pass."""
        t_end = self.now + timeout_sim_s
        wall_end = time.monotonic() + _wall_cap(timeout_sim_s)
        while self.now < t_end and time.monotonic() < wall_end:
            if done():
                return True
            await asyncio.sleep(0.005)
        return done()

    async def sleep(self, sim_s: float) -> None:
        """Let ``sim_s`` of the vehicle's time pass (the examples' ``asyncio.sleep``)."""
        t_end = self.now + sim_s
        if not await self._until(lambda: self.now >= t_end, sim_s + 1.0):
            pytest.fail(f"vehicle: its clock did not advance {sim_s:g} s {self.context()}")

    async def wait(self, ok: Callable[[Sample], bool], timeout_sim_s: float, what: str) -> Sample:
        """The first new sample (from now on) for which ``ok`` holds, within ``timeout_sim_s``."""
        seen = [len(self.samples)]
        found: list[Sample] = []

        def check() -> bool:
            new, seen[0] = self.samples[seen[0]:], len(self.samples)
            found.extend(s for s in new if ok(s))
            return bool(found)

        if not await self._until(check, timeout_sim_s):
            pytest.fail(f"vehicle: no {what} within {timeout_sim_s:g} s {self.context()}")
        return found[0]

    async def wait_mode(self, mode: FlightMode, timeout_sim_s: float, what: str = "") -> float:
        """The vehicle's time at which MAVSDK reported ``mode`` (at once if it is in force)."""
        if not await self._until(lambda: self.mode == mode, timeout_sim_s):
            pytest.fail(f"vehicle: not in {mode.name} {what} within {timeout_sim_s:g} s {self.context()}")
        return self.modes[-1][0]

    async def wait_disarmed(self, timeout_sim_s: float, what: str) -> Sample:
        """The sample when the vehicle reported itself disarmed (after having been armed)."""
        def disarmed() -> bool:
            return bool(self.armed) and not self.armed[-1][1] and any(a for _, a in self.armed)

        if not await self._until(disarmed, timeout_sim_s):
            pytest.fail(f"vehicle: not disarmed {what} within {timeout_sim_s:g} s {self.context()}")
        return self.at(self.armed[-1][0])

    async def settle(self, n_m: float, e_m: float, alt_m: float, tol_m: float, timeout_sim_s: float,
                     what: str) -> Sample:
        """The first sample within ``tol_m`` (3-D) of a point and slower than 0.2 m/s."""
        def there(s: Sample) -> bool:
            return (math.dist((s.n_m, s.e_m, s.alt_m), (n_m, e_m, alt_m)) <= tol_m
                    and math.hypot(s.speed_xy, s.vd) < 0.2)

        return await self.wait(there, timeout_sim_s, f"{what}: within {tol_m} m of N {n_m:.1f} E {e_m:.1f} "
                                                     f"alt {alt_m:g} and still")

    async def during(self, updates: AsyncGenerator[T, None], sim_s: float) -> list[T]:
        """Every update of a MAVSDK subscription while ``sim_s`` of the vehicle's time pass."""
        got: list[T] = []

        async def scan() -> None:
            async with aclosing(updates) as gen:
                async for value in gen:
                    got.append(value)

        task = asyncio.create_task(scan())
        try:
            await self.sleep(sim_s)
        finally:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
        return got


def _wall_cap(sim_s: float) -> float:
    """The wall time a wait of ``sim_s`` simulated seconds may take at most: the emulator
    may run at a third of :data:`SPEEDUP` on a loaded machine, plus MAVSDK's latency."""
    return 3.0 * wall(sim_s) + 2.0


# ---------------------------------------------------------------------- parameters
async def all_params(drone: Drone) -> dict[str, float]:
    """Every parameter of the vehicle (one download), ints and floats as floats."""
    every = await drone.param.get_all_params()
    return {p.name: float(p.value) for p in (*every.int_params, *every.float_params)}


async def read_params(drone: Drone, names: Sequence[str]) -> dict[str, float]:
    """The vehicle's values of ``names`` (from one parameter download); a missing one fails
    the test by name (a single get would wait out MAVSDK's retries first)."""
    known = await all_params(drone)
    missing = [n for n in names if n not in known]
    if missing:
        pytest.fail(f"vehicle has no parameter {', '.join(missing)}")
    return {n: known[n] for n in names}


# ---------------------------------------------------------------------- common steps
async def wait_ready(drone: Drone) -> None:
    """What every example waits for before arming: a global position and a home position."""
    async def healthy() -> None:
        async with aclosing(drone.telemetry.subscribe_health()) as gen:
            async for h in gen:
                if h.is_global_position_ok and h.is_home_position_ok:
                    return

    async def on_ground() -> None:
        async with aclosing(drone.telemetry.subscribe_landed_state()) as gen:
            async for state in gen:
                if state == LandedState.ON_GROUND:
                    return

    for wait, what in ((healthy, "health with global and home position ok"), (on_ground, "ON_GROUND")):
        try:
            await asyncio.wait_for(wait(), 10.0)
        except TimeoutError:
            pytest.fail(f"MAVSDK: no {what} within 10 s")


async def arm(drone: Drone, rec: Recorder) -> None:
    await drone.action.arm()
    deadline = time.monotonic() + 5.0
    while not (rec.armed and rec.armed[-1][1]):
        assert time.monotonic() < deadline, f"not armed 5 s after action.arm {rec.context()}"
        await asyncio.sleep(0.01)


async def take_off(drone: Drone, rec: Recorder, alt_m: float, speed_mps: float = 1.0) -> Sample:
    """``MIS_TAKEOFF_ALT`` = ``alt_m``, arm, ``action.takeoff`` and wait for HOLD; the sample there."""
    await drone.action.set_takeoff_altitude(alt_m)
    await arm(drone, rec)
    await drone.action.takeoff()
    await rec.wait_mode(FlightMode.TAKEOFF, 5.0, "after action.takeoff")
    await rec.wait_mode(FlightMode.HOLD, alt_m / speed_mps * 2.0 + 10.0, "after the takeoff")
    return rec.last


def max_speeds(samples: Sequence[Sample]) -> tuple[float, float, float]:
    """Fastest horizontal, upward and downward speed of ``samples``, m/s."""
    return (max(s.speed_xy for s in samples), max(-s.vd for s in samples), max(s.vd for s in samples))


def assert_within_limits(samples: Sequence[Sample], limits: dict[str, float], rec: Recorder,
                         margin: float = 0.1) -> str:
    """No sample faster than ``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_UP``, ``MPC_Z_VEL_MAX_DN`` (+ ``margin``);
    the fastest speeds, as a line for the test's report."""
    xy, up, down = max_speeds(samples)
    for name, speed in (("MPC_XY_VEL_MAX", xy), ("MPC_Z_VEL_MAX_UP", up), ("MPC_Z_VEL_MAX_DN", down)):
        limit = limits[name]
        assert speed <= limit * (1.0 + margin), (
            f"flew at {speed:.2f} m/s, above {name} {limit:g} m/s (+{margin:.0%}) {rec.context()}")
    return f"fastest {xy:.2f} m/s horizontal, {up:.2f} up, {down:.2f} down"


__all__ = [
    "SPEEDUP",
    "STICK_PERIOD_S",
    "Recorder",
    "Sample",
    "all_params",
    "arm",
    "assert_within_limits",
    "max_speeds",
    "read_params",
    "run_flow",
    "start_flight_emulator",
    "take_off",
    "wait_ready",
    "wall",
]
