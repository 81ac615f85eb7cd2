"""The emulated autopilot: arming/flight state machine, flight modes, setpoints, failsafes.

:class:`Firmware` is pure logic driven by an explicit clock: the loop calls
:meth:`Firmware.tick` once per period with the measurements and gets the actuator
command back; ground-station requests (from the MAVLink bridge, between ticks) call
the command methods, whose effect shows at the next tick. Simulated time is the only
time it knows (``t_s``, advanced by ``dt`` each tick), so failsafe timeouts and
telemetry stamps do not depend on pacing.

State machine (:class:`fcu.modes.VehicleState`)::

    DISARMED --arm--> ARMED --climb / takeoff--> AIRBORNE --land mode--> LANDING --touchdown--> DISARMED

What differs between the plants comes from the injected :class:`fcu.profile.PlantProfile`.
On the paper plants there is no ground: arming goes straight to AIRBORNE, the four axes
are independent and the setpoint of each axis is its reference r. On the nonlinear
plant ARMED means on the ground with the laws running; the vehicle becomes AIRBORNE
once it is more than :data:`AIRBORNE_HEIGHT_M` up.

Each tick's control is :meth:`fcu.control.ControlCore.update` (the laws, the saturation
flag, the thrust feed-forward and mixer): the same core the offline rig
(:mod:`fcu.rig`) flies.

Setpoints per mode (r = roll, pitch, yaw in rad, z in m up):

* STABILIZED, ALTCTL: keep the current setpoints.
* OFFBOARD: attitude from SET_ATTITUDE_TARGET, z from SET_POSITION_TARGET_LOCAL_NED;
  the attitude target's thrust is ignored (altitude always comes from the z setpoint,
  or the altitude at OFFBOARD entry). Entering needs a setpoint younger than
  ``COM_OF_LOSS_T``; older than that in flight → HOLD.
* AUTO.TAKEOFF: z ramps at :data:`TAKEOFF_SPEED_MPS` to ``MIS_TAKEOFF_ALT`` above the
  take-off point, level attitude; complete once within :data:`TAKEOFF_DONE_FRACTION` of
  the climb below that altitude; then HOLD at the take-off altitude.
* AUTO.LOITER (HOLD): level attitude; yaw and z setpoints kept.
* AUTO.LAND: level; z descends at ``MPC_LAND_SPEED``; disarm on touchdown.

GCS link loss: with no GCS heartbeat for ``COM_DL_LOSS_T`` (after one was seen), the
``NAV_DLL_ACT`` action: 0 none, 1 HOLD, 3 LAND.

Failures (:mod:`fcu.failure`). While armed, every tick's law output must be finite and
below :data:`fcu.failure.U_MAX` before it is handed out; every
:data:`FD_CHECK_PERIOD_S` the failure detector checks roll, pitch and the body rates
against ``FD_FAIL_*`` and the measured yaw and altitude against divergence. A failure is
a CRITICAL event (``failure: …``) and a count (:attr:`Firmware.failures`); on the ground
it disarms; in the air ``FD_FAIL_ACT`` terminates (motors off, disarmed), lands, or only
reports, and a numeric failure always terminates. The vehicle's own failure (its physics
raised) reaches the firmware through :meth:`Firmware.vehicle_failed`. On a plant without
ground (the paper plants) a termination also asks for the vehicle to be put at rest
(:attr:`Firmware.vehicle_rest_due`, the emulator's job), and an unforced disarm counts
as landed only once AUTO.LAND has touched down: armed is flying there.

Offboard attitude targets are tilt-limited: a ``(roll, pitch)`` vector longer than
``MPC_TILTMAX_AIR`` is scaled down to it (:meth:`Firmware.set_attitude_target`).

Parameters. The values in force are one immutable :class:`fcu.paramvalues.ParamValues`
(:attr:`Firmware.params`); :meth:`Firmware.reconfigure` puts new values in force, all or
nothing: it first builds what the change needs (a new control core when ``FCU_LAW``, the
prefilter, a gain, a Q or R or an airframe value changed — re-solving the LQR — the
airframe and design models for ``AF_*``, the sensor noise for ``SIM_*``) and swaps it in
only once everything was built, so a value the firmware cannot use (an LQR without a
stabilising solution, or — with ``FCU_STAB_CHK`` 1 — a closed loop unstable on an
axis's design model at the loop period, :mod:`fcu.stability`) leaves the old values and
the old core in force; the same check refuses such values at construction.
:meth:`Firmware.set_param` validates one value and reconfigures. Changes of the
``SIM_``, ``MIS_``, ``MPC_``, ``COM_``, ``NAV_``, ``MAV_``, ``SDLOG_`` and ``FD_``
parameters and of ``FCU_STAB_CHK`` keep the laws running.
A law change is **bumpless**: the new core is swapped in at once and started at the next
tick (:meth:`fcu.control.ControlCore.start`) with that tick's measurement — its derivative
filters are seeded as if they had been running (previous sample ``y − ẏ·dt`` with
``ẏ`` the measured rate, filter state ``ẏ``), so the first derivative is the measured
rate, not a kick — and a PID's integral is preset so that its first output equals the
previous command; other laws' first output is simply what the new law computes for the
current error and state. Arming starts the core the same way.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from fcu.control import Actuation, ControlCore, build_core
from fcu.design import AxisModel
from fcu.events import Event, Severity
from fcu.failure import (
    U_MAX_SQ,
    Y_MAX_SQ,
    DetectorSettings,
    Failure,
    FailureAction,
    FailureCounts,
    FailureDetector,
    FailureKind,
)
from fcu.laws import ControlLaw, Law, Measurement
from fcu.modes import PREARM_MAX_TILT_RAD, CommandResult, FlightMode, VehicleState
from fcu.paramspec import format_value
from fcu.paramvalues import ParamValues
from fcu.profile import PlantProfile, profile_for
from fcu.sensors import SensorNoise
from fcu.stability import check_core
from plant.airframe import Airframe
from plant.axes import AXES, PlantKind
from plant.errors import ConfigError

logger = logging.getLogger(__name__)

#: Height above the take-off point (m) at which the nonlinear vehicle counts as airborne.
AIRBORNE_HEIGHT_M = 0.3
#: Climb rate of AUTO.TAKEOFF's z setpoint ramp, m/s (PX4's MPC_TKO_SPEED default is 1.5).
TAKEOFF_SPEED_MPS = 1.0
#: AUTO.TAKEOFF is complete within this fraction of the climb below the take-off altitude.
TAKEOFF_DONE_FRACTION = 0.02
#: Touchdown: within this height of the ground (m) and slower than this (m/s) ...
TOUCHDOWN_HEIGHT_M = 0.05
TOUCHDOWN_SPEED_MPS = 0.2
#: ... for this long (s) before disarming.
TOUCHDOWN_TIME_S = 0.5
# The members the 1 kHz tick tests, as module constants: an Enum class attribute lookup
# goes through the metaclass (~75 ns each), and the tick makes a dozen of them.
_STABILIZED, _ALTCTL, _OFFBOARD = FlightMode.STABILIZED, FlightMode.ALTCTL, FlightMode.OFFBOARD
_DISARMED, _ARMED = VehicleState.DISARMED, VehicleState.ARMED
_ROLL, _PITCH, _YAW, _Z = AXES  # the measurements' keys

#: Parameters no control law depends on: changing them does not rebuild (reset) the laws.
_NOT_LAW_PREFIXES = ("SIM_", "MIS_", "MPC_", "COM_", "NAV_", "MAV_", "SDLOG_", "FD_", "FCU_STAB_CHK")
#: The loop period (s) the closed-loop check assumes before the first tick has told the
#: firmware its period: the loop's default rate, 1 kHz.
DEFAULT_LOOP_PERIOD_S = 1e-3
#: The failure detector checks the angles and rates this often (simulated s): trigger
#: times are met to within this; the law output is checked every tick.
FD_CHECK_PERIOD_S = 0.01
#: The longest vehicle error text a failure event quotes (characters).
VEHICLE_DETAIL_CHARS = 120
#: At most one STATUSTEXT per this many simulated seconds about limited tilt targets.
TILT_WARN_PERIOD_S = 1.0
_AIRBORNE, _LANDING = VehicleState.AIRBORNE, VehicleState.LANDING


@dataclass(frozen=True)
class ParamResult:
    """Outcome of :meth:`Firmware.set_param`, ready for the MAVLink PARAM_VALUE echo.

    Attributes
    ----------
    accepted : bool
        Whether the new value is now in force.
    name : str
        The parameter name as given.
    value : float or int or None
        The value now in force: the new one if accepted, the old one if refused
        (``None`` only for an unknown name).
    reason : str
        Why it was refused (``"FCU_LAW: 7 is outside [0, 5]"``); ``""`` if accepted.
    """

    accepted: bool
    name: str
    value: float | int | None
    reason: str


class Firmware:
    """The autopilot logic (see the module docstring).

    Parameters
    ----------
    params : ParamValues
        The parameter values to start with; their gain set says which plant the laws
        are designed for.
    plant : PlantProfile, PlantKind or str
        The plant the firmware flies: its profile, or the kind (``paper`` or
        ``nonlinear``) of one of the two shipped profiles (:func:`fcu.profile.profile_for`).
    loop_period_s : float, optional
        The loop period (s) the closed-loop check (``FCU_STAB_CHK``) assumes until the
        first tick gives the real one; default :data:`DEFAULT_LOOP_PERIOD_S`.

    Raises
    ------
    ConfigError
        The values cannot be flown: a law cannot be designed, or (``FCU_STAB_CHK`` 1) a
        closed loop is unstable on its design model (the reason names the poles).

    Attributes
    ----------
    failures : FailureCounts
        How many failures of each kind fired (:mod:`fcu.failure`; replaced on each).
    tilt_limited : int
        How many offboard attitude targets were limited to ``MPC_TILTMAX_AIR``.
    vehicle_rest_due : bool
        A flight termination on a plant without ground: the vehicle must be put at rest
        (the emulator does, then clears it; read every tick, hence a plain attribute).
    """

    def __init__(self, params: ParamValues, plant: PlantProfile | PlantKind | str, *,
                 loop_period_s: float = DEFAULT_LOOP_PERIOD_S) -> None:
        #: What the firmware does differently on this plant.
        self.profile = plant if isinstance(plant, PlantProfile) else profile_for(plant)
        self.plant: PlantKind = self.profile.kind
        #: Simulated time of the tick being run (its measurement instant), s.
        self.t_s = 0.0
        #: Simulated time of the next tick: commands between ticks act, and are stamped, then.
        self._next_t_s = 0.0
        self.state = VehicleState.DISARMED
        self.mode = FlightMode.STABILIZED
        self.setpoint: list[float] = [0.0, 0.0, 0.0, 0.0]
        #: Simulated time (s) at which the current setpoint took effect (a tick time).
        self.setpoint_t_s = 0.0
        self._pending: list[float] | None = None
        self._offboard_att: tuple[float, float, float] | None = None
        self._offboard_z: float | None = None
        self._offboard_t_s = -math.inf
        self._gcs_t_s: float | None = None
        self._takeoff_target_m = 0.0
        self._ground_z_m = 0.0
        self._touchdown_since: float | None = None
        self._prev_z: float | None = None
        self._dt = 0.0
        self._period_s = float(loop_period_s)
        self.failures = FailureCounts()
        self.tilt_limited = 0
        self._tilt_warned_t_s = -math.inf
        self.vehicle_rest_due = False
        self._failsafe_landing = False
        self._detector = FailureDetector(DetectorSettings.from_params(params.get))
        self._detect = self._detector.update  # bound once
        #: Simulated times (s) of the detector's last and next check.
        self._fd_last_s = self._fd_next_s = 0.0
        #: The last tick's measurements (live objects on the paper plant: current state).
        self._meas: Mapping[str, Measurement] | None = None
        #: The laws were (re)built or the vehicle armed: reset them at the next tick.
        self._reset_due = True
        self._events: deque[Event] = deque(maxlen=64)
        #: True while :meth:`drain_events` has something to return (read-only; a plain
        #: attribute because the loop reads it every tick, see :class:`fcu.events.EventSource`).
        self.has_events = False
        self._params = params
        self.law = params.law()
        self.airframe = params.airframe()
        #: The measurement noise the simulation adds (``SIM_NOISE_*``; :mod:`fcu.sensors`).
        self.sensor_noise = SensorNoise.from_params(params.get)
        self._models = self.profile.design_models(self.airframe)
        core = self._build(params, self.law, self._models, self.airframe)
        if params.get("FCU_STAB_CHK"):
            try:
                check_core(core.laws, self._models, self._period_s)
            except ConfigError as exc:
                raise ConfigError(f"{self.law.label} gains refused: {exc}; FCU_STAB_CHK 0 skips "
                                  "this check") from exc
        self._install(core)
        self._last = self.core.off()
        self._read_settings(params)

    # ------------------------------------------------------------------ parameters
    @property
    def params(self) -> ParamValues:
        """The parameter values in force (immutable: :meth:`reconfigure` replaces them)."""
        return self._params

    def _read_settings(self, params: ParamValues) -> None:
        """The values the tick and the commands read, as plain attributes (no lookup per tick)."""
        self._takeoff_alt_m = float(params.get("MIS_TAKEOFF_ALT"))
        self._land_speed_mps = float(params.get("MPC_LAND_SPEED"))
        self._offboard_loss_s = float(params.get("COM_OF_LOSS_T"))
        self._gcs_loss_s = float(params.get("COM_DL_LOSS_T"))
        self._gcs_loss_action = int(params.get("NAV_DLL_ACT"))
        self._tilt_max_rad = math.radians(float(params.get("MPC_TILTMAX_AIR")))
        self._detector.configure(DetectorSettings.from_params(params.get))

    def _build(self, params: ParamValues, law: Law, models: Mapping[str, AxisModel],
               airframe: Airframe) -> ControlCore:
        return build_core(law, params.gain_set(), models, prefilter=bool(params.get("FCU_PREFILT")),
                          airframe=airframe if self.profile.mixer else None)

    def reconfigure(self, params: ParamValues) -> None:
        """Put ``params`` in force, all or nothing (see the module docstring).

        What the change needs is built first: a new control core if a value a law
        depends on changed (``FCU_LAW``, ``FCU_PREFILT``, gains, LQR weights,
        ``AF_*``), the airframe and design models for ``AF_*``, the sensor noise for
        ``SIM_*``. Only when all of it was built are the values, the core and the rest
        swapped in; a new core starts bumplessly at the next tick. Values equal to
        those in force change nothing (:attr:`params` stays the same object).

        Parameters
        ----------
        params : ParamValues
            The new values, of the table in force (usually from
            :meth:`fcu.paramvalues.ParamValues.with_value` on :attr:`params`).

        With ``FCU_STAB_CHK`` 1, a new core (or the one in force, when the check is
        switched on) must also give a stable closed loop on every axis's design model at
        the loop period (:func:`fcu.stability.check_core`).

        Raises
        ------
        ConfigError
            The values belong to another table, or the firmware cannot use them (for
            example an LQR without a stabilising solution, or a closed loop unstable on
            an axis: ``"closed loop unstable on roll: poles -28.9, -1.13 (|z| > 1)"``);
            nothing changed.
        """
        old = self._params
        changed = params.changed_since(old)
        if not changed:
            return
        noise = SensorNoise.from_params(params.get) if any(n.startswith("SIM_") for n in changed) \
            else self.sensor_noise
        core: ControlCore | None = None
        law, airframe, models = self.law, self.airframe, self._models
        if not all(n.startswith(_NOT_LAW_PREFIXES) for n in changed):
            try:
                if any(n.startswith("AF_") for n in changed):
                    airframe = params.airframe()
                    models = self.profile.design_models(airframe)
                law = params.law()
                core = self._build(params, law, models, airframe)
            except ConfigError:
                raise
            except (ArithmeticError, ValueError) as exc:
                raise ConfigError(str(exc)) from exc
        if params.get("FCU_STAB_CHK") and (core is not None or not old.get("FCU_STAB_CHK")):
            # The loop period: the ticks' own once running, else the one given at construction.
            check_core((core or self.core).laws, models, self._dt if self._dt > 0.0 else self._period_s)
        # Everything is built: swap (nothing below raises).
        for name in changed:
            logger.info("parameter %s: %s -> %s", name, format_value(old.get(name)),
                        format_value(params.get(name)))
        self._params = params
        self.sensor_noise = noise
        self._read_settings(params)
        if core is not None:
            if law is not self.law:
                self._event(Severity.INFO, f"control law {self.law.label} -> {law.label}")
            self.law, self.airframe, self._models = law, airframe, models
            self._install(core)

    def _install(self, core: ControlCore) -> None:
        """Swap in a new core; it is started bumplessly at the next tick (:meth:`_start_core`)."""
        self.core = core
        self._update = core.update  # bound once: the tick calls it 1000 times a second
        self._reset_due = True

    @property
    def laws(self) -> Mapping[str, ControlLaw]:
        """The active law of each axis."""
        return self.core.laws

    def _start_core(self, meas: Mapping[str, Measurement], dt: float) -> None:
        """Bumpless start of the laws at this tick (see the module docstring): they
        continue the setpoint and the command held until now, and its saturation."""
        last = self._last
        self.core.start(self.setpoint, meas, last.u, dt, limit=last.saturated)
        self._reset_due = False

    def set_param(self, name: str, value: object) -> ParamResult:
        """Set one parameter live: validate, then :meth:`reconfigure`; never raises on a bad value.

        Parameters
        ----------
        name : str
            Parameter name, case-sensitive (as MAVLink ``param_id``).
        value : object
            New value (:meth:`fcu.paramvalues.ParamValues.with_value`).

        Returns
        -------
        ParamResult
            Accepted with the value now in force, or refused with the old value and
            the reason: an invalid value (``"FCU_LAW: 7 is outside [0, 5]"``), or one
            the firmware cannot use (``"LQR_Y_Q2: refused, ..."``).
        """
        old = self._params
        try:
            new = old.with_value(name, value)
        except ConfigError as exc:
            logger.info("parameter set refused: %s", exc)
            known = isinstance(name, str) and name in old.table
            return ParamResult(False, str(name), old.get(name) if known else None, str(exc))
        try:
            self.reconfigure(new)
        except ConfigError as exc:
            logger.info("parameter set refused: %s: %s", name, exc)
            return ParamResult(False, name, old.get(name), f"{name}: refused, {exc}")
        return ParamResult(True, name, new.get(name), "")

    # -------------------------------------------------------------------- commands
    def arm(self, force: bool = False) -> tuple[CommandResult, str]:
        """Arm (pre-arm checks unless ``force``)."""
        if self.state.armed:
            return CommandResult.ACCEPTED, "already armed"
        if not force and self._meas is not None and self.profile.prearm_tilt_check:
            tilt = max(abs(self._meas[_ROLL].y), abs(self._meas[_PITCH].y))
            if tilt > PREARM_MAX_TILT_RAD:
                return self._deny(f"pre-arm: tilt {math.degrees(tilt):.0f} deg > "
                                  f"{math.degrees(PREARM_MAX_TILT_RAD):.0f} deg")
        meas = self._meas
        if meas is not None:
            # Hold where we are: level attitude, current heading and altitude.
            self._set([0.0, 0.0, meas[_YAW].y, meas[_Z].y] if self.profile.level_on_arm
                      else [meas[a].y for a in AXES])
            self._ground_z_m = meas[_Z].y
        self._reset_due = True
        self._detector.reset()
        self._fd_last_s = self._fd_next_s = self._next_t_s
        self._failsafe_landing = False
        self.state = VehicleState.ARMED if self.profile.armed_on_ground else VehicleState.AIRBORNE
        self._event(Severity.INFO, "armed")
        return CommandResult.ACCEPTED, ""

    def disarm(self, force: bool = False) -> tuple[CommandResult, str]:
        """Disarm; in flight only with ``force`` (the emergency stop).

        A plant without ground (the paper plants: armed means flying) counts as landed
        only once AUTO.LAND has touched down (its ``z`` back at the take-off height and
        still); with ground, when it is within the touchdown height and still.
        """
        if not self.state.armed:
            return CommandResult.ACCEPTED, "already disarmed"
        if not force and self.state in (_AIRBORNE, _LANDING) and not self._may_disarm():
            return self._deny("disarm refused: vehicle is flying (land first or force)")
        self._disarm("disarmed" + (" (forced)" if force else ""))
        return CommandResult.ACCEPTED, ""

    def _may_disarm(self) -> bool:
        """Landed enough for an unforced disarm (see :meth:`disarm`)."""
        if not self.profile.armed_on_ground:
            return self.state is _LANDING and self._touchdown_since is not None
        return self._landed()

    def takeoff(self, altitude_m: float | None = None) -> tuple[CommandResult, str]:
        """AUTO.TAKEOFF to ``altitude_m`` above the take-off point (default ``MIS_TAKEOFF_ALT``).

        A repeat while the take-off runs is accepted and changes nothing: a ground
        station that resends the command after a lost COMMAND_ACK must not restart the
        climb from the height reached.
        """
        if not self.state.armed:
            return self._deny("takeoff refused: not armed")
        if self.mode is FlightMode.AUTO_TAKEOFF:
            return CommandResult.ACCEPTED, "takeoff in progress"
        alt = self._takeoff_alt_m if altitude_m is None or not math.isfinite(altitude_m) \
            else float(altitude_m)
        if not 0.0 < alt <= 1000.0:
            return self._deny(f"takeoff refused: altitude {alt:g} m out of range")
        z0 = self._meas[_Z].y if self._meas is not None else 0.0
        self._takeoff_target_m = z0 + alt
        self.mode = FlightMode.AUTO_TAKEOFF
        self._event(Severity.INFO, f"takeoff to {alt:g} m")
        return CommandResult.ACCEPTED, ""

    def land(self) -> tuple[CommandResult, str]:
        """AUTO.LAND; a disarmed vehicle has already landed (accepted, nothing changes), so a
        land resent after a lost COMMAND_ACK of the landing that disarmed it is not refused."""
        if not self.state.armed:
            return CommandResult.ACCEPTED, "already landed"
        return self.set_mode(FlightMode.AUTO_LAND)

    def set_mode(self, mode: FlightMode) -> tuple[CommandResult, str]:
        """Switch flight mode (checks per mode, see the module docstring)."""
        if mode is self.mode:
            return CommandResult.ACCEPTED, ""
        if mode is FlightMode.OFFBOARD and not self._offboard_fresh(self._next_t_s):
            return self._deny("offboard refused: no fresh setpoint", CommandResult.TEMPORARILY_REJECTED)
        if mode is FlightMode.AUTO_TAKEOFF:
            return self.takeoff()
        if mode is FlightMode.AUTO_LAND and not self.state.armed:
            return self._deny("land refused: not armed")
        if mode is FlightMode.OFFBOARD:
            if self._offboard_z is None:
                self._offboard_z = self.setpoint[3]
        if mode is FlightMode.AUTO_LAND:
            if self.state is VehicleState.AIRBORNE:
                self.state = VehicleState.LANDING
            self._touchdown_since = None
        self.mode = mode
        self._event(Severity.INFO, f"mode {mode.label}")
        return CommandResult.ACCEPTED, ""

    def set_attitude_target(self, roll_rad: float, pitch_rad: float, yaw_rad: float | None) -> bool:
        """Offboard attitude setpoint (rad, the paper's frame); False if refused (non-finite).

        The tilt vector ``(roll, pitch)`` longer than ``MPC_TILTMAX_AIR`` is scaled down
        to that length (its direction kept; the tilt angle ``acos(cos φ cos θ)`` is then
        at most the limit too), counted in :attr:`tilt_limited` and reported at most once
        per :data:`TILT_WARN_PERIOD_S` of simulated time.
        """
        vals = (roll_rad, pitch_rad, 0.0 if yaw_rad is None else yaw_rad)
        if not all(math.isfinite(v) for v in vals):
            return False
        yaw = self.setpoint[2] if yaw_rad is None else float(yaw_rad)
        roll, pitch = float(roll_rad), float(pitch_rad)
        tilt = math.hypot(roll, pitch)
        if tilt > self._tilt_max_rad:
            scale = self._tilt_max_rad / tilt
            roll, pitch = roll * scale, pitch * scale
            self.tilt_limited += 1
            if self._next_t_s - self._tilt_warned_t_s >= TILT_WARN_PERIOD_S:
                self._tilt_warned_t_s = self._next_t_s
                self._event(Severity.WARNING, f"attitude target tilt {math.degrees(tilt):.0f} deg limited to "
                                              f"MPC_TILTMAX_AIR {math.degrees(self._tilt_max_rad):.0f} deg")
        self._offboard_att = (roll, pitch, yaw)
        self._offboard_t_s = self._next_t_s
        return True

    def set_z_target(self, z_m: float) -> bool:
        """Offboard altitude setpoint, m up; False if refused (non-finite)."""
        if not math.isfinite(z_m):
            return False
        self._offboard_z = float(z_m)
        self._offboard_t_s = self._next_t_s
        return True

    def gcs_heartbeat(self) -> None:
        """A ground station's HEARTBEAT arrived (resets the link-loss timer)."""
        self._gcs_t_s = self._next_t_s

    # ------------------------------------------------------------------------ loop
    def tick(self, meas: Mapping[str, Measurement], dt: float) -> Actuation:
        """Run one loop period ``dt`` s: mode logic, the four laws, allocation.

        ``meas`` maps each axis to its measurement (y, and the design-model state x).
        Returns the actuator command to hold over the next period.
        """
        self._meas = meas  # this tick's (on the paper plant the same live axis objects every tick)
        self._dt = dt
        self.t_s = self._next_t_s
        self._next_t_s += dt
        self._failsafes()
        self._mode_logic(dt)
        if self._pending is not None:
            self.setpoint, self._pending = self._pending, None
            self.setpoint_t_s = self.t_s
        if self.state is _DISARMED:
            self._last = self._motors_off()
            return self._last
        try:
            if self._reset_due:
                self._start_core(meas, dt)
            act = self._update(self.setpoint, meas, dt)
        except (ArithmeticError, ValueError) as exc:  # SimulationError: a non-finite input
            return self._fail(Failure(FailureKind.NUMERIC, f"control failure ({exc})"))
        # The failure detector: a few float comparisons when all is well. A sum of squares
        # below its bound is False for NaN, infinity and divergence alike.
        u0, u1, u2, u3 = act.u
        if not u0 * u0 + u1 * u1 + u2 * u2 + u3 * u3 < U_MAX_SQ:
            shown = ", ".join(f"{v:.3g}" for v in act.u)
            return self._fail(Failure(FailureKind.NUMERIC, f"law output ({shown}) non-finite or divergent"))
        if self.t_s >= self._fd_next_s:
            failure = self._check_limits(meas)
            if failure is not None:
                return self._fail(failure, act)
        self._last = act
        return act

    def _check_limits(self, meas: Mapping[str, Measurement]) -> Failure | None:
        """The failure detector's check of the measured angles and rates, every
        :data:`FD_CHECK_PERIOD_S` of simulated time (reading the paper plants' rates costs
        ~0.2 us each, too much for every tick); and of a diverged yaw or altitude."""
        now = self.t_s
        elapsed, self._fd_last_s, self._fd_next_s = now - self._fd_last_s, now, now + FD_CHECK_PERIOD_S
        roll, pitch, yaw, z = meas[_ROLL], meas[_PITCH], meas[_YAW], meas[_Z]
        yaw_y, z_y = yaw.y, z.y
        if not yaw_y * yaw_y + z_y * z_y < Y_MAX_SQ:
            return Failure(FailureKind.NUMERIC, f"yaw {yaw_y:.3g} rad, z {z_y:.3g} m: diverged")
        return self._detect(roll.y, pitch.y, roll.rate, pitch.rate, yaw.rate, elapsed)

    def _fail(self, failure: Failure, act: Actuation | None = None) -> Actuation:
        """Act on a failure this tick (see :mod:`fcu.failure`); returns the command to hold.

        ``act`` is the tick's command, flown on if ``FD_FAIL_ACT`` allows (a limit failure
        in the air); a numeric failure is never flown on.
        """
        if failure.kind is FailureKind.NUMERIC:
            act = None
        self.failures = self.failures.add(failure.kind)
        action = self._detector.settings.action
        if self.state is _ARMED:  # on the ground: disarm (PX4's lockdown)
            land = False
            outcome = "disarmed on the ground"
        elif act is None or action is FailureAction.TERMINATE \
                or (action is FailureAction.LAND and self._failsafe_landing):
            land = False
            outcome = "flight termination, motors off"
        else:
            land = action is FailureAction.LAND
            outcome = "LAND" if land else "warning only (FD_FAIL_ACT 0)"
        self._event(Severity.CRITICAL, f"failure: {failure.text}: {outcome}")
        if land:
            self.set_mode(FlightMode.AUTO_LAND)
            self._failsafe_landing = True
        elif act is None or action is not FailureAction.WARN or self.state is _ARMED:
            self._terminate("failsafe: disarmed")
            act = None
        self._last = self._motors_off() if act is None else act
        return self._last

    def _terminate(self, why: str) -> None:
        """Motors off and disarmed; without ground, the vehicle is also to be put at rest."""
        self._disarm(why)
        if not self.profile.armed_on_ground:
            self.vehicle_rest_due = True

    def vehicle_failed(self, detail: str) -> None:
        """The vehicle's physics failed (the emulator caught its error): count it, report it
        (CRITICAL) and disarm; the emulator puts the vehicle at rest.

        Parameters
        ----------
        detail : str
            What the vehicle reported (one line).
        """
        self.failures = self.failures.add(FailureKind.VEHICLE)
        # A diverged quadcopter's message lists its whole state: keep the STATUSTEXT short.
        shown = detail if len(detail) <= VEHICLE_DETAIL_CHARS else detail[:VEHICLE_DETAIL_CHARS - 3] + "..."
        self._event(Severity.CRITICAL, f"failure: vehicle ({shown}): flight termination, vehicle reset")
        if self.state.armed:
            self._disarm("failsafe: disarmed")
        self._last = self._motors_off()

    def _motors_off(self) -> Actuation:
        return self.core.off()

    def _set(self, sp: Sequence[float]) -> None:
        """Stage a setpoint change; it takes effect at the next tick (and is stamped then)."""
        new = [float(v) for v in sp]
        if new != (self._pending or self.setpoint):
            self._pending = new

    def _mode_logic(self, dt: float) -> None:
        z = self._meas[_Z].y if self._meas is not None else 0.0
        mode = self.mode
        if mode is _STABILIZED or mode is _ALTCTL:
            pass  # hold the setpoints: nothing to stage (the common case, kept cheap)
        elif mode is _OFFBOARD:
            self._offboard_setpoint()
        else:
            self._auto_setpoint(z, dt)
        if self.state is _ARMED and z - self._ground_z_m > AIRBORNE_HEIGHT_M:
            self.state = VehicleState.AIRBORNE
        self._prev_z = z

    def _offboard_setpoint(self) -> None:
        """OFFBOARD: stage the streamed attitude / z targets if they differ (no list per tick)."""
        base = self._pending or self.setpoint
        att, zt = self._offboard_att, self._offboard_z
        r, p, y = att if att is not None else (base[0], base[1], base[2])
        z = base[3] if zt is None else zt
        if r != base[0] or p != base[1] or y != base[2] or z != base[3]:
            self._pending = [r, p, y, z]

    def _auto_setpoint(self, z: float, dt: float) -> None:
        """The AUTO modes' setpoints (takeoff ramp, hold, land descent, touchdown)."""
        sp = list(self._pending or self.setpoint)
        if self.mode is FlightMode.AUTO_TAKEOFF and self.state.armed:
            sp[0] = sp[1] = 0.0
            sp[3] = min(self._takeoff_target_m, max(sp[3], z) + TAKEOFF_SPEED_MPS * dt) \
                if self.profile.takeoff_ramp else self._takeoff_target_m
            climb = max(self._takeoff_target_m - self._ground_z_m, 0.1)
            if z >= self._takeoff_target_m - TAKEOFF_DONE_FRACTION * climb:
                sp[3] = self._takeoff_target_m  # HOLD keeps the take-off altitude, not the height reached
                self.mode = FlightMode.AUTO_LOITER
                self._event(Severity.INFO, "takeoff complete: HOLD")
        if self.mode is FlightMode.AUTO_LOITER:
            sp[0] = sp[1] = 0.0
        if self.mode is FlightMode.AUTO_LAND and self.state.armed:
            sp[0] = sp[1] = 0.0
            sp[3] = sp[3] - self._land_speed_mps * dt
            sp[3] = max(sp[3], self._ground_z_m - self.profile.land_floor_m)
            if self._landed():
                if self._touchdown_since is None:
                    self._touchdown_since = self.t_s
                elif self.t_s - self._touchdown_since >= TOUCHDOWN_TIME_S:
                    self._disarm("landed: disarmed")
            else:
                self._touchdown_since = None
        self._set(sp)

    def _landed(self) -> bool:
        if self._meas is None:
            return True
        z = self._meas[_Z].y
        vz = 0.0 if self._prev_z is None or self._dt <= 0.0 else (z - self._prev_z) / self._dt
        return z - self._ground_z_m < TOUCHDOWN_HEIGHT_M and abs(vz) < TOUCHDOWN_SPEED_MPS

    def _failsafes(self) -> None:
        if self.mode is _OFFBOARD and not self._offboard_fresh(self.t_s):
            self._event(Severity.WARNING, "offboard setpoints lost: HOLD")
            self.mode = FlightMode.AUTO_LOITER
        if self._gcs_t_s is not None and self.t_s - self._gcs_t_s > self._gcs_loss_s \
                and self.state is not _DISARMED:
            action = self._gcs_loss_action
            self._gcs_t_s = None  # act once per loss
            if action == 1 and self.mode is not FlightMode.AUTO_LOITER:
                self._event(Severity.CRITICAL, "GCS link lost: HOLD")
                self.mode = FlightMode.AUTO_LOITER
            elif action == 3 and self.mode is not FlightMode.AUTO_LAND:
                self._event(Severity.CRITICAL, "GCS link lost: LAND")
                self.set_mode(FlightMode.AUTO_LAND)

    def _offboard_fresh(self, now_s: float) -> bool:
        return now_s - self._offboard_t_s <= self._offboard_loss_s

    def _disarm(self, why: str) -> None:
        self.state = VehicleState.DISARMED
        if self.mode in (FlightMode.AUTO_LAND, FlightMode.AUTO_TAKEOFF, FlightMode.OFFBOARD):
            self.mode = FlightMode.AUTO_LOITER
        self._touchdown_since = None
        self._event(Severity.INFO, why)

    def _deny(self, why: str, result: CommandResult = CommandResult.DENIED) -> tuple[CommandResult, str]:
        self._event(Severity.WARNING, why)
        return result, why

    def report(self, severity: Severity, text: str) -> None:
        """Queue an event from another part of the vehicle (the parameter saver's warnings)
        for the ground station (STATUSTEXT); call it from the loop's thread, as the tick."""
        self._event(severity, text)

    def _event(self, severity: Severity, text: str) -> None:
        logger.info("%s", text)
        self._events.append(Event(severity, text))  # the oldest goes when 64 are unread
        self.has_events = True

    def drain_events(self) -> tuple[Event, ...]:
        """Every event since the last drain, oldest first (at most the last 64); then none.

        The firmware's half of :class:`fcu.events.EventSource`: the MAVLink bridge sends
        each as STATUSTEXT.
        """
        events = tuple(self._events)
        self._events.clear()
        self.has_events = False
        return events

    @property
    def last(self) -> Actuation:
        """The actuator command of the last tick."""
        return self._last
