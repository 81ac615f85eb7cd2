"""One emulated autopilot and its vehicle, ticked by the fixed-rate loop.

Each tick (simulated time ``t = k·dt``):

1. ``io.poll(t)``: ground-station input (the MAVLink bridge), bounded work; commands
   change the firmware's state now and act from this tick's control on;
2. scripted commands due at ``t`` (:class:`ScriptedCommand`, for deterministic tests
   and benchmarks), then the fault scenario's faults due (``faults=``, through
   :meth:`~fcu.firmware.Firmware.advance_faults`: events and failsafes as over MAVLink);
3. ``firmware.tick(measurements, dt)``: modes, laws, mixer; with ``SIM_ESTIMATOR`` 1 on the
   nonlinear plant the measurements and the outer loop's position are the estimate of
   :class:`fcu.estimator.Navigation` (instruments sampled at the true state, then the
   filters), otherwise the vehicle's exact state; ``SIM_NOISE_*`` adds its noise after either, and
   the injected sensor faults (:mod:`fcu.faults`) act after it (on the instruments' samples with
   the estimator); the optional
   :class:`~fcu.recorder.LoopRecorder` records the tick; if a parameter changed, the
   vehicle gets the wind parameters' air (:func:`fcu.vehicle.wind_settings`) and the
   instruments and estimator their settings (:func:`fcu.estimator.navigation_settings`);
4. ``vehicle.apply(actuation)``: one period of physics (the motor faults on its rotor commands).
   If the physics fails (a :class:`~plant.errors.SimulationError`: the plant diverged), the
   firmware reports the failure and disarms (:meth:`~fcu.firmware.Firmware.vehicle_failed`) and the vehicle is
   put at rest (:meth:`~fcu.vehicle.Vehicle.rest`: a paper plant at the origin, the
   quadcopter on the ground); so is a paper vehicle after a flight termination
   (:attr:`~fcu.firmware.Firmware.vehicle_rest_due`). The loop carries on either way;
5. ``io.publish(snapshot, t)``: telemetry that is due (``snapshot`` is a callable that
   builds the :class:`~fcu.telemetry.Snapshot` only if something is due).

``io`` is anything with ``poll(now_s)`` and ``publish(snapshot_fn, now_s)``; the
composition root of ``fcu`` (``tools/fcu_main.py``) passes the MAVLink bridge, tests may pass
nothing. Nothing here reads a wall clock: pacing is :func:`fcu.loop.run_loop`'s job.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

from fcu.estimator import Navigation, NavigationSettings, innovation_ratios, navigation_settings
from fcu.events import Severity
from fcu.faults import FaultInjector, ScheduledFault, unsupported
from fcu.firmware import Firmware
from fcu.loop import LoopConfig, LoopStats, run_loop
from fcu.recorder import LoopRecorder
from fcu.sensors import NoisySensors
from fcu.telemetry import Snapshot, build_snapshot
from fcu.vehicle import Vehicle, wind_settings
from plant.axes import PlantKind
from plant.errors import ConfigError, SimulationError
from plant.imu import RawSample
from plant.state import QuadState
from plant.wind import WindSettings

#: The snapshot's law terms while disarmed (the laws do not run).
_ZEROS = (0.0, 0.0, 0.0, 0.0)
_ZERO3 = (0.0, 0.0, 0.0)
#: The snapshot's instrument and estimate fields without instruments.
_NO_NAVIGATION: dict[str, object] = {
    "imu_valid": False, "imu_gyro": _ZERO3, "imu_accel": _ZERO3, "imu_baro_m": 0.0,
    "estimate_position": _ZERO3, "estimate_velocity": _ZERO3, "estimate_attitude": _ZERO3,
    "estimate_rates": _ZERO3, "estimate_ratios": _ZEROS, "estimate_accuracy": (0.0, 0.0)}


class GroundIO(Protocol):
    """The ground-station side of the loop (the MAVLink bridge)."""

    def poll(self, now_s: float) -> None:
        """Handle pending input; bounded work."""
        ...

    #: Before this simulated time (s) a :meth:`publish` without ``flush`` would do nothing
    #: unless the firmware has new events; the loop then skips the call.
    next_publish_s: float

    def publish(self, snapshot: Callable[[], Snapshot], now_s: float, *, flush: bool = True) -> None:
        """Send the telemetry due at ``now_s``; ``snapshot()`` gives the state (built lazily).
        With ``flush`` False broadcasts may stay queued until a later publish or poll."""
        ...


@dataclass(frozen=True)
class ScriptedCommand:
    """A command applied at the first tick at or after ``t_s`` (simulated s).

    ``action`` receives the firmware (for example ``lambda fw: fw.arm()``).
    """

    t_s: float
    action: Callable[[Firmware], object]


class Emulator:
    """Firmware + vehicle + optional ground I/O (see the module docstring).

    Parameters
    ----------
    firmware : Firmware
        The autopilot; its profile makes the default vehicle.
    config : LoopConfig
        Rate, pacing and duration.
    io : GroundIO, optional
        The MAVLink bridge, or None.
    script : iterable of ScriptedCommand
        Commands at fixed simulated times.
    seed : int
        Seed of the measurement noise (:mod:`fcu.sensors`; used only while a
        ``SIM_NOISE_*`` parameter is non-zero), of the default vehicle's turbulence
        (:mod:`plant.wind`, its own stream) and of the instruments (:mod:`plant.imu`,
        their own streams; used only with ``SIM_ESTIMATOR`` 1).
    vehicle : Vehicle, optional
        The vehicle flown, of the firmware's plant (for example a nonlinear vehicle
        starting in hover in the air); default the profile's, at rest, with the
        firmware's airframe, the loop period and ``seed``. The wind parameters
        (``SIH_WIND_*``, ``SIM_WIND_*``) are handed to a vehicle with a ``set_wind``
        (the nonlinear one) at the start if the air moves, and whenever they change.
    faults : sequence of ScheduledFault
        A fault scenario (:func:`fcu.faults.load_scenario`): faults injected at simulated
        times, as ``MAV_CMD_INJECT_FAILURE`` would (events, failsafes) but without needing
        ``SYS_FAILURE_EN``; the firmware gets a :class:`~fcu.faults.FaultInjector` seeded by
        ``seed`` (its own streams). Sensor faults act on the measurements after the noise,
        motor faults on the rotor commands the vehicle gets (the recorder keeps the
        commanded ones). A fault this plant cannot have is a ConfigError.
    recorder : LoopRecorder, optional
        Records every tick (setpoint, the vehicle's true outputs, u, saturation, mode,
        state) after the firmware's tick and before the physics step; ``fcu`` passes one
        unless ``SDLOG_RING_S`` is 0.
    """

    def __init__(self, firmware: Firmware, config: LoopConfig, io: GroundIO | None = None,
                 script: Iterable[ScriptedCommand] = (), seed: int = 0, *,
                 vehicle: Vehicle | None = None, recorder: LoopRecorder | None = None,
                 faults: Sequence[ScheduledFault] = ()) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
        if vehicle is not None and vehicle.plant != firmware.plant:
            raise ConfigError(f"a {vehicle.plant} vehicle cannot be flown by {firmware.plant} firmware")
        self.firmware = firmware
        self.config = config  # the property below also caches dt and io_every for the tick
        self.io = io
        self.vehicle: Vehicle = (firmware.profile.vehicle(firmware.airframe, config.dt, seed)
                                 if vehicle is None else vehicle)
        #: The parameters whose wind the vehicle flies in (checked by identity every tick).
        self._wind_params = firmware.params
        self._wind = wind_settings(firmware.params.get)
        if self._wind.enabled:
            self._set_wind(self._wind)
        self._seed = seed
        #: The instruments and estimator the laws read (``SIM_ESTIMATOR`` 1, nonlinear plant), or None.
        self.navigation: Navigation | None = None
        self._nav_settings: NavigationSettings | None = None
        self._kinematics: Callable[[], QuadState] | None = None
        self._set_navigation(navigation_settings(firmware.params.get))
        self._script = sorted(script, key=lambda c: c.t_s)
        profile = firmware.profile
        for f in faults:
            why = unsupported(f.fault, motors=profile.mixer, position=profile.outer_loop)
            if why:
                raise ConfigError(f"fault at {f.t_s:g} s: {f.fault.text}: {why}")
        # The firmware's injector (MAV_CMD_INJECT_FAILURE's too), seeded by this run's seed.
        firmware.faults = FaultInjector(seed, faults,
                                        state_is_output_and_rate=profile.state_is_output_and_rate,
                                        omega_max_radps=firmware.airframe.omega_max_radps)
        firmware.faults.raw_mode = self.navigation is not None  # on the instruments' samples then
        self._sensors = NoisySensors(seed, state_is_output_and_rate=firmware.profile.state_is_output_and_rate)
        self._k = 0
        self._snap: Snapshot | None = None
        self._snapshot_fn: Callable[[], Snapshot] = self._snapshot_source
        #: The loop-rate record (:class:`fcu.recorder.LoopRecorder`) fed every tick, or None.
        self.recorder = recorder

    @property
    def config(self) -> LoopConfig:
        """Rate, pacing and duration (settable: a new config applies from the next tick)."""
        return self._config

    @config.setter
    def config(self, config: LoopConfig) -> None:
        self._config = config
        self._dt = config.dt  # LoopConfig.dt divides on every access: once here, not per tick
        self._io_every = config.io_every

    @property
    def snapshot(self) -> Snapshot:
        """The state after the last tick (built on first access per tick: telemetry is
        usually slower than the loop, so most ticks never need one)."""
        if self._snap is None:
            self._snap = self._snapshot()
        return self._snap

    @property
    def t_s(self) -> float:
        """Simulated time of the next tick, s (exactly ``k·dt``)."""
        return self._k * self._dt

    def step(self) -> Snapshot:
        """Run one tick (see the module docstring) and return the new snapshot."""
        self.tick()
        return self.snapshot

    def tick(self) -> None:
        """Run one tick (see the module docstring)."""
        dt = self._dt
        io = self.io
        every = self._io_every
        if io is not None and self._k % every == 0:
            io.poll(self._k * dt)
        if self._script:
            now = self._k * dt
            while self._script and self._script[0].t_s <= now + 1e-12:
                self._script.pop(0).action(self.firmware)
        fw = self.firmware
        vehicle = self.vehicle
        faults = fw.faults
        t = self._k * dt
        if t >= faults.next_s:  # a fault in force or one of the scenario's due (else one comparison)
            fw.advance_faults(t)
        truth = meas = vehicle.measurements()
        nav = self.navigation
        if nav is not None:  # the sensor faults act on its instruments' samples (_raw_faults)
            meas = nav.read(vehicle.kinematics())
        if fw.sensor_noise.enabled:
            meas = self._sensors.read(meas, fw.sensor_noise)
        if t >= faults.next_s:
            meas = faults.sensors(meas, t)
        act = fw.tick(meas, dt, self._kinematics)
        if fw.params is not self._wind_params:  # a parameter changed: the wind's or the sensors' too?
            self._params_changed()
        if self.recorder is not None:  # before the vehicle moves: the paper axes are live objects
            self.recorder.record(self._k * dt, truth, act)
        try:
            vehicle.apply(faults.motors(act, t) if faults.motor_faults else act)
        except SimulationError as exc:  # the physics diverged: a failure, not the end of the run
            fw.vehicle_failed(str(exc))
            vehicle.rest()
            if nav is not None:  # the estimate starts again where the vehicle rests
                nav.realign()
        if fw.vehicle_rest_due:  # a flight termination without ground (the paper plants)
            fw.vehicle_rest_due = False
            vehicle.rest()
        self._k += 1
        self._snap = None
        if io is not None:
            # Queued broadcasts go out before the next read of the links (every tick when paced);
            # between those, publish only when something is due or the firmware has news.
            t = self._k * dt
            flush = self._k % every == 0
            if flush or t >= io.next_publish_s or fw.has_events:
                io.publish(self._snapshot_fn, t, flush=flush)

    def _set_wind(self, wind: WindSettings) -> None:
        set_wind = getattr(self.vehicle, "set_wind", None)  # the paper plants have no air
        if set_wind is not None:
            set_wind(wind)
            if wind.enabled and not getattr(self.vehicle, "air_acts", True):
                self.firmware.report(Severity.WARNING, "wind set, but the vehicle has no drag (AF_KDV was 0 "
                                     "when it was made): the air cannot push it")

    def _params_changed(self) -> None:
        params = self._wind_params = self.firmware.params
        wind = wind_settings(params.get)
        if wind != self._wind:
            self._wind = wind
            self._set_wind(wind)
        nav = navigation_settings(params.get)
        if nav != self._nav_settings:
            self._set_navigation(nav)

    def _set_navigation(self, settings: NavigationSettings | None) -> None:
        """Fly on the estimate of ``settings`` (the nonlinear plant only; a new one is aligned
        on the vehicle's state at its first tick; new settings keep its state), or on the truth
        (None)."""
        if self.firmware.plant is not PlantKind.NONLINEAR:
            settings = None
        self._nav_settings = settings
        if settings is None:
            self.navigation = None
        elif self.navigation is None:
            self.navigation = Navigation(settings, self._dt, self._seed)
        else:
            self.navigation.configure(settings)
        if self.navigation is not None:
            self.navigation.on_raw = self._raw_faults
        faults = getattr(self.firmware, "faults", None)
        if faults is not None:
            faults.raw_mode = self.navigation is not None
        source = self.vehicle.kinematics if self.navigation is None else self.navigation.kinematics
        self._kinematics = source if self.firmware.profile.outer_loop else None

    def _raw_faults(self, raw: RawSample, k: int) -> None:
        """The sensor faults on this tick's instrument samples (:meth:`fcu.faults.FaultInjector.raw`)."""
        faults = self.firmware.faults
        if faults.sensing or faults.gps:
            faults.raw(raw, self._k * self._dt)

    def _snapshot_source(self) -> Snapshot:
        # A bound method handed to the bridge: no closure is built per tick.
        return self.snapshot

    def run(self, stop: threading.Event | None = None,
            after_tick: Callable[[Snapshot], object] | None = None,
            on_tick: Callable[[], object] | None = None) -> LoopStats:
        """Run the loop with this emulator's :class:`LoopConfig` until done or ``stop`` is set.

        ``after_tick`` (optional) receives each tick's snapshot (recording a trajectory);
        ``on_tick`` (optional) is called after each tick without one (persisting
        parameters, feeding setpoints): building a snapshot every tick would cost a
        third of a lockstep tick. At most one of the two may be given.
        """
        if after_tick is not None and on_tick is not None:
            raise ConfigError("give after_tick or on_tick, not both")
        if after_tick is not None:
            hook = after_tick
            return run_loop(lambda: hook(self.step()), self.config, stop)
        if on_tick is not None:
            plain = on_tick
            tick = self.tick

            def step() -> None:
                tick()
                plain()
            return run_loop(step, self.config, stop)
        return run_loop(self.tick, self.config, stop)

    def _snapshot(self) -> Snapshot:
        fw = self.firmware
        last = fw.last
        kin = self.vehicle.kinematics()
        reference = fw.reference
        if fw.state.armed:  # the laws' terms (one LawTerms per axis, AXES order), spelled out: per snapshot
            r, q, y, z = fw.core.terms
            ff, p, i = (r.ff, q.ff, y.ff, z.ff), (r.p, q.p, y.p, z.p), (r.i, q.i, y.i, z.i)
            d, sf = (r.d, q.d, y.d, z.d), (r.sf, q.sf, y.sf, z.sf)
        else:  # disarmed: the laws do not run
            ff = p = i = d = sf = _ZEROS
        return build_snapshot(
            kin, time_s=self._k * self._dt, u=last.u, setpoint=tuple(fw.setpoint),
            setpoint_time_s=fw.setpoint_t_s, mode=fw.mode, state=fw.state, law_value=int(fw.law),
            saturated=last.saturated, plant=fw.plant,
            target_position=(kin.x_m, kin.y_m, kin.z_m) if reference is None else reference[0],
            target_velocity=(0.0, 0.0, 0.0) if reference is None else reference[1],
            target_active=reference is not None,
            mission_current=fw.mission_current, mission_reached=fw.mission_reached,
            ff=ff, p=p, i=i, d=d, sf=sf, **self._navigation_fields())

    def _navigation_fields(self) -> dict[str, object]:
        """The snapshot's ``imu_*`` and ``estimate_*`` fields (zeros without instruments)."""
        nav = self.navigation
        if nav is None or nav.raw is None or nav.state is None:
            return _NO_NAVIGATION
        raw, e, sensors = nav.raw, nav.state, nav.settings.sensors
        g, a = raw.gyro, raw.accel
        return {"imu_valid": True, "imu_gyro": (g[0], g[1], g[2]), "imu_accel": (a[0], a[1], a[2]),
                "imu_baro_m": raw.baro_m, "estimate_position": (e.x_m, e.y_m, e.z_m),
                "estimate_velocity": (e.vx_mps, e.vy_mps, e.vz_mps),
                "estimate_attitude": (e.roll_rad, e.pitch_rad, e.yaw_rad),
                "estimate_rates": (e.roll_rate_radps, e.pitch_rate_radps, e.yaw_rate_radps),
                "estimate_ratios": innovation_ratios(e, sensors),
                "estimate_accuracy": (sensors.gps_noise_m, sensors.baro_noise_m)}
