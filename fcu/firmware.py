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
plant ARMED means on the ground (its ground is z = 0; armed above it, a start in hover,
is AIRBORNE at once), rotors idling; the vehicle becomes AIRBORNE once it is more than
:data:`AIRBORNE_HEIGHT_M` up.

Each tick's control is :meth:`fcu.control.ControlCore.update` (the laws, the saturation
flag, the thrust feed-forward and mixer): the same core the offline rig
(:mod:`fcu.rig`) flies.

Setpoints per mode (r = roll, pitch, yaw in rad, z in m up). On the nonlinear plant
every mode but STABILIZED and OFFBOARD attitude flies through the outer loop
(:mod:`fcu.guidance`, every :data:`fcu.guidance.GUIDANCE_PERIOD_S`): the mode's
:class:`fcu.setpoints.Target` becomes the laws' setpoint within PX4's speed, acceleration
and tilt limits (``MPC_*``); the paper plants have no position, so their modes keep the
attitude and altitude scope (HOLD level with z kept, no POSCTL, RTL, missions or
reposition: refused).

* STABILIZED: keep the current setpoints.
* ALTCTL, POSCTL (MANUAL_CONTROL sticks, :class:`fcu.setpoints.Sticks`; entering needs
  sticks younger than ``COM_RC_LOSS_T``): ALTCTL tilts with the roll/pitch sticks (up to
  ``MPC_MAN_TILT_MAX``), POSCTL flies the horizontal velocity they ask (up to
  ``MPC_VEL_MANUAL``, along the heading); the throttle asks a climb rate, the yaw stick a
  yaw rate (``MPC_MAN_Y_MAX``); centred sticks (``MPC_HOLD_DZ``) hold. Sticks older than
  ``COM_RC_LOSS_T``: the ``NAV_RCL_ACT`` action (0 none: sticks centred, 1 HOLD, 2 RTL,
  3 LAND).
* OFFBOARD: with a fresh SET_ATTITUDE_TARGET, its attitude (or the attitude its Euler rates
  move) goes straight to the attitude laws, and either its thrust
  (:func:`fcu.control.thrust_from_command`) or the altitude law on the latest z target
  (the paper's attitude and altitude scope: what ``stepcmd`` steps); otherwise the outer
  loop flies the latest SET_POSITION_TARGET (position, velocity, yaw). Entering needs a
  setpoint younger than ``COM_OF_LOSS_T``; older than that in flight → HOLD.
* AUTO.TAKEOFF: z ramps at ``MPC_TKO_SPEED`` to ``MIS_TAKEOFF_ALT`` above the take-off
  point (the paper plants: a step), holding the take-off point; complete once within
  :data:`TAKEOFF_DONE_FRACTION` of the climb below that altitude; then HOLD at the
  take-off altitude.
* AUTO.LOITER (HOLD): brake at ``MPC_ACC_HOR`` and hold where the vehicle stops (a
  reposition: fly to its point at ``MPC_XY_CRUISE`` and hold there); yaw and z kept.
* AUTO.LAND: hold the horizontal position where LAND was commanded; z descends at
  ``MPC_LAND_SPEED``; disarm on touchdown.
* AUTO.RTL and AUTO.MISSION: the plans of :mod:`fcu.navigator` (return: climb to
  ``RTL_RETURN_ALT``, home at ``MPC_XY_CRUISE``, descend to ``RTL_DESCEND_ALT``, land;
  mission: its items in order, HOLD after the last).

Armed on the ground (the nonlinear plant), the rotors idle at :data:`IDLE_SPEED_FRACTION`
of ``AF_OMEGA_MAX`` until a setpoint asks to climb; the laws start bumplessly then.

GCS link loss: with no GCS heartbeat for ``COM_DL_LOSS_T`` (after one was seen), the
``NAV_DLL_ACT`` action: 0 none, 1 HOLD, 2 RTL (LAND on the paper plants and on the
ground, as a return commanded on the ground is), 3 LAND.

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

Failure injection (:mod:`fcu.faults`, :attr:`Firmware.faults`): ``MAV_CMD_INJECT_FAILURE``
(:meth:`Firmware.inject_failure`, refused while ``SYS_FAILURE_EN`` is 0, as PX4 does) and a
scenario's faults (:meth:`Firmware.advance_faults`) are WARNING events (``failure injected:
gps off``), and a sensor that is ``off`` is a failsafe, as PX4's when a sensor times out:
gyro or accelerometer lost in the air (no attitude estimate: no mode can fly) → flight
termination, on the ground → disarm; barometer lost in the air (no altitude) → AUTO.LAND
without the altitude (PX4's Descend): the horizontal position held as in LAND, the collective
thrust holding ``MPC_LAND_SPEED`` down on the measured climb rate, disarmed once it has
stopped on the ground (the paper plants, whose z
law is their altitude input: flight termination); GPS lost (nonlinear plant) → POSCTL
falls back to ALTCTL, the position modes (HOLD, RTL, missions, take-off, offboard position)
to AUTO.LAND flown level without the position (PX4's Descend); magnetometer lost → a
warning. Arming (unforced) is refused without the gyro, accelerometer or barometer, and
without the GPS in a mode that needs the position (PX4's pre-flight checks). A motor fault
has no failsafe of its own (PX4's needs ESC telemetry): the failure detector's attitude and
rate checks catch what it does. A link fault stops the GCS
heartbeats, so the data-link loss failsafe (``NAV_DLL_ACT``) follows. Each reaction is a
CRITICAL event naming the unit.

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
``SIM_``, ``SIH_``, ``MIS_``, ``MPC_``, ``COM_``, ``NAV_``, ``MAV_``, ``GCS_``, ``SDLOG_``, ``FD_``,
``RTL_``, ``SYS_``, the estimator's ``ATT_``, ``INAV_`` and ``IMU_``, the hover thrust estimator's
``HTE_`` parameters and of ``FCU_STAB_CHK`` keep the laws running.

The hover thrust estimate (:mod:`fcu.hover`, nonlinear plant) belongs to the flight, not
to a core: every core the firmware builds scales its feed-forward by the same one, so a
law or gain change keeps what was learnt; an airframe change starts a new one at the new
airframe's hover thrust, and disarming resets it (as PX4's).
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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from fcu.control import Actuation, ControlCore, build_core, thrust_from_command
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
from fcu.faults import FailureType, FailureUnit, Fault, FaultInjector, unsupported
from fcu.guidance import GUIDANCE_PERIOD_S, Guidance, GuidanceLimits
from fcu.hover import HoverThrust, HoverThrustSettings
from fcu.laws import ControlLaw, Law, Measurement
from fcu.mission import MissionItem
from fcu.modes import PREARM_MAX_TILT_RAD, CommandResult, FlightMode, VehicleState
from fcu.navigator import MissionRunner, NavAction, NavSettings, NavStep, ReturnPlan
from fcu.paramspec import format_value
from fcu.paramvalues import ParamValues
from fcu.profile import PlantProfile, profile_for
from fcu.sensors import SensorNoise
from fcu.setpoints import AttitudeTarget, Sticks, Target
from fcu.stability import check_core
from plant.airframe import Airframe
from plant.axes import AXES, PlantKind
from plant.errors import ConfigError
from plant.state import QuadState

logger = logging.getLogger(__name__)

#: Height above the take-off point (m) at which the nonlinear vehicle counts as airborne.
AIRBORNE_HEIGHT_M = 0.3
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
_POSCTL = FlightMode.POSCTL
_DISARMED, _ARMED = VehicleState.DISARMED, VehicleState.ARMED
_ROLL, _PITCH, _YAW, _Z = AXES  # the measurements' keys

#: Parameters no control law depends on: changing them does not rebuild (reset) the laws.
_NOT_LAW_PREFIXES = ("SIM_", "SIH_", "MIS_", "MPC_", "COM_", "NAV_", "MAV_", "GCS_", "SDLOG_", "FD_", "RTL_",
                     "ATT_", "INAV_", "IMU_", "SYS_", "HTE_", "FCU_STAB_CHK")
#: The loop period (s) the closed-loop check assumes before the first tick has told the
#: firmware its period: the loop's default rate, 1 kHz.
DEFAULT_LOOP_PERIOD_S = 1e-3
#: The failure detector checks the angles and rates this often (simulated s): trigger
#: times are met to within this; the law output is checked every tick.
FD_CHECK_PERIOD_S = 0.01
#: The longest vehicle error text a failure event quotes (characters).
VEHICLE_DETAIL_CHARS = 120
#: PX4's Descend (baro lost): the PI on the climb rate, 1/s and 1/s^2, and its integral's bound, m/s.
DESCEND_KP = 2.0
DESCEND_KI = 1.0
DESCEND_I_MAX = 3.0
#: At most one STATUSTEXT per this many simulated seconds about limited tilt targets.
TILT_WARN_PERIOD_S = 1.0
_AIRBORNE, _LANDING = VehicleState.AIRBORNE, VehicleState.LANDING
#: Armed on the ground, the rotors idle (at this fraction of ``AF_OMEGA_MAX``, as ArduPilot's
#: ``MOT_SPIN_ARM`` and PX4's minimum motor output) until a setpoint asks for more than
#: :data:`IDLE_CLIMB_M` of height above the ground or an OFFBOARD thrust is given.
IDLE_SPEED_FRACTION = 0.1
IDLE_CLIMB_M = 0.05
#: The modes that need the outer loop (position): refused on a plant without one.
POSITION_MODES = frozenset({FlightMode.POSCTL, FlightMode.AUTO_MISSION, FlightMode.AUTO_RTL})
#: The modes flown from MANUAL_CONTROL: entering needs fresh sticks (``COM_RC_LOSS_T``).
STICK_MODES = frozenset({FlightMode.POSCTL, FlightMode.ALTCTL})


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
        #: The latest OFFBOARD attitude target's time (s), thrust (0..1) and rates (rad/s).
        self._att_t_s = -math.inf
        self._att_thrust: float | None = None
        self._att_rates: tuple[float, float, float] | None = None
        #: The latest OFFBOARD position/velocity target and its time (s).
        self._offboard_target: Target | None = None
        self._target_t_s = -math.inf
        #: The collective thrust (N) flown instead of the z law's this tick, or None.
        self._thrust_n: float | None = None
        #: The latest MANUAL_CONTROL sticks and their time (s).
        self._sticks: Sticks | None = None
        self._sticks_t_s = -math.inf
        #: The vehicle's position source (the emulator's ``vehicle.kinematics``), given at tick.
        self._kinematics: Callable[[], QuadState] | None = None
        self._guidance: Guidance | None = None
        self._guided = False  # the last mode step went through the outer loop
        self._guide_reset = True
        self._guide_next_s = 0.0
        self._guide_last_s = -math.inf
        self._hold_target = Target()
        self._land_xy: tuple[float, float] | None = None
        self._takeoff_xy: tuple[float, float] | None = None
        self._rtl: ReturnPlan | None = None
        self._mission: tuple[MissionItem, ...] = ()
        self._runner: MissionRunner | None = None
        #: The mission item being flown (seq; 0 with no mission), the last reached (-1 none).
        self.mission_current = 0
        self.mission_reached = -1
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
        #: Called with every event as it is queued (the flight log's; see :meth:`drain_events`
        #: for the ground station's queue).
        self.event_listeners: list[Callable[[Event], object]] = []
        self._params = params
        self.law = params.law()
        self.airframe = params.airframe()
        #: The injected faults (:mod:`fcu.faults`): ``MAV_CMD_INJECT_FAILURE``
        #: (:meth:`inject_failure`) and a scenario's; the emulator gives it its seeded one.
        self.faults = FaultInjector(state_is_output_and_rate=self.profile.state_is_output_and_rate,
                                    omega_max_radps=self.airframe.omega_max_radps)
        #: GPS lost (``off``): the outer loop flies level, without its position.
        self._position_lost = False
        #: Descending without altitude (baro lost): since when (s), None when not.
        self._descend_since: float | None = None
        self._descend_moving = False
        self._descend_i = 0.0
        self._descend_stop_s: float | None = None  # stopped (on the ground?) since
        #: The measurement noise the simulation adds (``SIM_NOISE_*``; :mod:`fcu.sensors`).
        self.sensor_noise = SensorNoise.from_params(params.get)
        self._models = self.profile.design_models(self.airframe)
        #: The hover thrust estimate of the flight (nonlinear plant; :mod:`fcu.hover`).
        self.hover = self._new_hover(params, self.airframe)
        core = self._build(params, self.law, self._models, self.airframe, self.hover)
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
        self._takeoff_speed_mps = float(params.get("MPC_TKO_SPEED"))
        self._rc_loss_s = float(params.get("COM_RC_LOSS_T"))
        self._rc_loss_action = int(params.get("NAV_RCL_ACT"))
        self._vel_manual_mps = float(params.get("MPC_VEL_MANUAL"))
        self._man_tilt_rad = math.radians(float(params.get("MPC_MAN_TILT_MAX")))
        self._man_yaw_radps = math.radians(float(params.get("MPC_MAN_Y_MAX")))
        self._hold_dz = float(params.get("MPC_HOLD_DZ"))
        self._failure_en = bool(params.get("SYS_FAILURE_EN"))
        self._mot_wrong_thrust = float(params.get("SYS_FAIL_MOT_WRG"))
        self._z_vel_up_mps = float(params.get("MPC_Z_VEL_MAX_UP"))
        self._z_vel_dn_mps = float(params.get("MPC_Z_VEL_MAX_DN"))
        if self.hover is not None:
            self.hover.configure(HoverThrustSettings.from_params(params.get))
        self._nav = NavSettings.from_params(params.get)
        for plan in (self._rtl, self._runner):
            if plan is not None:
                plan.settings = self._nav
        if self.profile.outer_loop:
            limits = GuidanceLimits.from_params(params.get, float(params.get("AF_G")))
            if self._guidance is None:
                self._guidance = Guidance(limits)
            else:
                self._guidance.limits = limits

    def _build(self, params: ParamValues, law: Law, models: Mapping[str, AxisModel],
               airframe: Airframe, hover: HoverThrust | None) -> ControlCore:
        return build_core(law, params.gain_set(), models, prefilter=bool(params.get("FCU_PREFILT")),
                          airframe=airframe if self.profile.mixer else None, hover=hover)

    def _new_hover(self, params: ParamValues, airframe: Airframe) -> HoverThrust | None:
        """A hover thrust estimate at ``airframe``'s hover thrust (None without a mixer)."""
        if not self.profile.mixer:
            return None
        return HoverThrust(airframe, HoverThrustSettings.from_params(params.get))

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
        law, airframe, models, hover = self.law, self.airframe, self._models, self.hover
        if not all(n.startswith(_NOT_LAW_PREFIXES) for n in changed):
            try:
                if any(n.startswith("AF_") for n in changed):
                    airframe = params.airframe()
                    models = self.profile.design_models(airframe)
                    hover = self._new_hover(params, airframe)
                law = params.law()
                core = self._build(params, law, models, airframe, hover)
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
            self.law, self.airframe, self._models, self.hover = law, airframe, models, hover
            self.faults.omega_max_radps = airframe.omega_max_radps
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
        lost = self.faults.lost
        if not force and lost:  # PX4's pre-flight checks: no valid data from a sensor it needs
            need: list[FailureUnit] = [u for u in (FailureUnit.GYRO, FailureUnit.ACCEL, FailureUnit.BARO)
                                       if u in lost]
            if FailureUnit.GPS in lost and self.mode in POSITION_MODES | {FlightMode.AUTO_LOITER,
                                                                         FlightMode.AUTO_TAKEOFF}:
                need.append(FailureUnit.GPS)
            if need:
                return self._deny(f"pre-arm: no valid data from {', '.join(u.label for u in need)}")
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
        # The nonlinear plant's ground is z = 0: a vehicle armed above it (a start in hover) is flying.
        on_ground = self.profile.armed_on_ground and (meas is None or meas[_Z].y < AIRBORNE_HEIGHT_M)
        self.state = VehicleState.ARMED if on_ground else VehicleState.AIRBORNE
        self._guide_reset = True
        self._event(Severity.INFO, "armed")
        kin = self._read_kinematics()
        if self.mode is FlightMode.AUTO_MISSION and kin is not None:
            self._begin_mission(kin)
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
        self._takeoff_xy = None
        self._switch(FlightMode.AUTO_TAKEOFF, why=f"takeoff to {alt:g} m")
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
        if mode in POSITION_MODES and not self.profile.outer_loop:
            return self._deny(f"{mode.label} refused: the {self.plant} plant has no position control "
                              "(attitude and altitude only)", CommandResult.UNSUPPORTED)
        if mode is FlightMode.OFFBOARD and not self._offboard_fresh(self._next_t_s):
            return self._deny("offboard refused: no fresh setpoint", CommandResult.TEMPORARILY_REJECTED)
        if mode in STICK_MODES and self.profile.outer_loop and not self._sticks_fresh(self._next_t_s):
            return self._deny(f"{mode.label} refused: no manual control input",
                              CommandResult.TEMPORARILY_REJECTED)
        if mode is FlightMode.AUTO_TAKEOFF:
            return self.takeoff()
        if mode is FlightMode.AUTO_LAND and not self.state.armed:
            return self._deny("land refused: not armed")
        if mode is FlightMode.AUTO_RTL and not self.state.armed:
            return self._deny("return refused: not armed")
        if mode is FlightMode.AUTO_RTL and self.state is VehicleState.ARMED:
            # On the ground there is nothing to return from: land (disarm), not climb away.
            self._switch(FlightMode.AUTO_LAND, why="return on the ground: LAND")
            return CommandResult.ACCEPTED, ""
        if mode is FlightMode.AUTO_MISSION and not self._mission:
            return self._deny("mission refused: no mission uploaded")
        if mode is FlightMode.OFFBOARD:
            if self._offboard_z is None:
                self._offboard_z = self.setpoint[3]
        self._switch(mode)
        return CommandResult.ACCEPTED, ""

    def _switch(self, mode: FlightMode, hold: Target | None = None, why: str = "",
                severity: Severity = Severity.INFO) -> None:
        """Enter ``mode`` (no checks): set up what it flies from the vehicle's state now.

        ``hold`` is HOLD's target (default: brake and hold where the vehicle stops).
        """
        kin = self._read_kinematics()
        if mode is FlightMode.AUTO_LAND:
            if self.state is VehicleState.AIRBORNE:
                self.state = VehicleState.LANDING
            self._touchdown_since = None
            self._land_xy = None if kin is None else (kin.x_m, kin.y_m)
        if mode is FlightMode.AUTO_LOITER:
            self._hold_target = Target() if hold is None else hold
        if mode is FlightMode.AUTO_RTL and kin is not None:
            self._rtl = ReturnPlan(kin, self._nav, self._ground_z_m)
        if mode is FlightMode.AUTO_MISSION and kin is not None:
            self._begin_mission(kin)
        if self._guidance is not None:
            self._guidance.cruise_mps = None if mode is not FlightMode.AUTO_LOITER or hold is None \
                else self._nav.cruise_mps
        self._guide_reset = True
        self._guided = False
        self._end_thrust()
        self.mode = mode
        self._event(severity, why or f"mode {mode.label}")

    def _begin_mission(self, kin: QuadState) -> None:
        if self._runner is None:
            self._runner = MissionRunner(self._mission, self._nav, self.mission_current)
        self._runner.begin(kin, self.state is VehicleState.ARMED, self._ground_z_m)
        if self.state is VehicleState.ARMED:  # from the ground: the mission's take-off
            self._takeoff_xy = (kin.x_m, kin.y_m)

    def set_attitude_target(self, roll_rad: float | None, pitch_rad: float | None, yaw_rad: float | None, *,
                            thrust: float | None = None,
                            rates_radps: tuple[float, float, float] | None = None) -> bool:
        """Offboard attitude setpoint (rad, the paper's frame); False if refused.

        ``roll_rad``/``pitch_rad`` None with ``rates_radps`` given: the Euler rates (rad/s)
        move the attitude setpoint (the attitude laws fly it); ``yaw_rad`` None keeps the
        heading (or turns at the yaw rate). ``thrust`` in [0, 1] is flown as the collective
        thrust (:func:`fcu.control.thrust_from_command`, nonlinear plant only) instead of
        the altitude law; None keeps the altitude law on the z target. The paper plants
        have no thrust to fly: theirs is ignored (MAVSDK's ``set_attitude`` always sends one).

        The tilt vector ``(roll, pitch)`` longer than ``MPC_TILTMAX_AIR`` is scaled down
        to that length (its direction kept; the tilt angle ``acos(cos φ cos θ)`` is then
        at most the limit too), counted in :attr:`tilt_limited` and reported at most once
        per :data:`TILT_WARN_PERIOD_S` of simulated time. Refused: a non-finite value, a
        thrust outside [0, 1], nothing given.
        """
        attitude = None if roll_rad is None or pitch_rad is None else \
            (roll_rad, pitch_rad, self.setpoint[2] if yaw_rad is None else yaw_rad)
        target = AttitudeTarget(attitude, rates_radps, thrust)
        if not target.valid():
            return False
        if not self.profile.mixer:  # the paper plants' altitude is the z law's: no thrust to fly
            thrust = None
        if attitude is None:
            base = self._offboard_att or (self.setpoint[0], self.setpoint[1], self.setpoint[2])
            roll, pitch, yaw = base
        else:
            roll, pitch, yaw = (float(v) for v in attitude)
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
        self._att_rates = None if attitude is not None else rates_radps
        self._att_thrust = thrust
        self._offboard_t_s = self._att_t_s = self._next_t_s
        return True

    def set_z_target(self, z_m: float) -> bool:
        """Offboard altitude setpoint, m up; False if refused (non-finite)."""
        return self.set_position_target(Target(z_m=z_m))

    def set_position_target(self, target: Target) -> bool:
        """Offboard position / velocity / yaw target (paper frame); False if refused.

        With a fresh attitude target as well, only its ``z_m`` is used, as the altitude
        law's setpoint (attitude and altitude offboard, the paper's scope); otherwise the
        outer loop flies it (:mod:`fcu.guidance`). On a plant without the outer loop only
        a z position is accepted. Refused: invalid (:meth:`fcu.setpoints.Target.valid`),
        or nothing it could fly.
        """
        if not target.valid():
            return False
        if not self.profile.outer_loop and (target.x_m is not None or target.vx_mps is not None
                                            or target.vz_mps is not None or target.z_m is None):
            return False
        if target.z_m is not None:
            self._offboard_z = float(target.z_m)
        self._offboard_target = target
        self._offboard_t_s = self._target_t_s = self._next_t_s
        return True

    def reposition(self, target: Target) -> tuple[CommandResult, str]:
        """Fly to ``target`` (x, y, z; None keeps the current one) and hold there (HOLD), at
        ``MPC_XY_CRUISE`` (MAV_CMD_DO_REPOSITION, QGC's go to, MAVSDK ``goto_location``)."""
        if not self.profile.outer_loop:
            return self._deny(f"reposition refused: the {self.plant} plant has no position control",
                              CommandResult.UNSUPPORTED)
        if not self.state.armed or not target.valid():
            return self._deny("reposition refused: "
                              + ("not armed" if not self.state.armed else "invalid target"))
        kin = self._read_kinematics()
        if kin is None:
            return self._deny("reposition refused: no position yet", CommandResult.TEMPORARILY_REJECTED)
        if self.state is VehicleState.ARMED:
            return self._deny("reposition refused: on the ground (take off first)")
        goal = Target(x_m=kin.x_m if target.x_m is None else target.x_m,
                      y_m=kin.y_m if target.y_m is None else target.y_m,
                      z_m=kin.z_m if target.z_m is None else target.z_m, yaw_rad=target.yaw_rad)
        self._switch(FlightMode.AUTO_LOITER, hold=goal,
                     why=f"reposition to x {goal.x_m:.1f} y {goal.y_m:.1f} z {goal.z_m:.1f} m: HOLD")
        return CommandResult.ACCEPTED, ""

    def return_to_launch(self) -> tuple[CommandResult, str]:
        """AUTO.RTL (MAV_CMD_NAV_RETURN_TO_LAUNCH)."""
        if self.mode is FlightMode.AUTO_RTL:
            return CommandResult.ACCEPTED, "return in progress"
        return self.set_mode(FlightMode.AUTO_RTL)

    def manual_control(self, sticks: Sticks) -> bool:
        """One MANUAL_CONTROL sample (resets the manual-control loss timer); False if invalid."""
        if not sticks.valid():
            return False
        self._sticks = sticks
        self._sticks_t_s = self._next_t_s
        return True

    def set_mission(self, items: Sequence[MissionItem], current: int = 0) -> tuple[CommandResult, str]:
        """Replace the mission (empty: clear it); its items in seq order from 0, flown from
        item ``current``.

        While AUTO.MISSION flies, as on PX4: the new mission is flown on from ``current``
        at once, and a cleared one leaves the vehicle in HOLD where it brakes. Refused: an
        invalid item or sequence, a mission on a plant without position control.
        """
        items = tuple(items)
        if any(not i.valid() or i.seq != k for k, i in enumerate(items)):
            return self._deny("mission refused: invalid item or sequence")
        if items and not self.profile.outer_loop:
            return self._deny(f"mission refused: the {self.plant} plant has no position control",
                              CommandResult.UNSUPPORTED)
        self._mission = items
        self._runner = None
        self.mission_current = min(max(current, 0), max(len(items) - 1, 0))
        self.mission_reached = -1
        self._event(Severity.INFO, f"mission: {len(items)} items" if items else "mission cleared")
        if self.mode is FlightMode.AUTO_MISSION:
            if items:
                kin = self._read_kinematics()
                if kin is not None:
                    self._begin_mission(kin)
                self._guide_reset = True
            else:
                self._switch(FlightMode.AUTO_LOITER, why="mission cleared: HOLD")
        return CommandResult.ACCEPTED, ""

    @property
    def mission_count(self) -> int:
        """Number of items of the mission in force."""
        return len(self._mission)

    def set_mission_current(self, seq: int) -> tuple[CommandResult, str]:
        """Fly mission item ``seq`` next (MISSION_SET_CURRENT)."""
        if not 0 <= seq < len(self._mission):
            return self._deny(f"mission item {seq} refused: the mission has {len(self._mission)} items")
        self.mission_current = seq
        if self._runner is not None:
            self._runner.set_current(seq)
        return CommandResult.ACCEPTED, ""

    def start_mission(self) -> tuple[CommandResult, str]:
        """AUTO.MISSION from the current item (MAV_CMD_MISSION_START)."""
        return self.set_mode(FlightMode.AUTO_MISSION)

    def inject_failure(self, unit: int, failure_type: int, instance: int = 0) -> tuple[CommandResult, str]:
        """MAV_CMD_INJECT_FAILURE: put a fault in force from the next tick (:mod:`fcu.faults`).

        Parameters
        ----------
        unit, failure_type : int
            MAVLink's ``FAILURE_UNIT`` and ``FAILURE_TYPE`` (param1, param2).
        instance : int
            param3: 0 all, else 1-based (a motor 1..4).

        Refused (DENIED) while ``SYS_FAILURE_EN`` is 0, as PX4 does; UNSUPPORTED for a unit,
        type or instance not simulated on this plant (:func:`fcu.faults.unsupported`). A
        motor's ``wrong`` keeps ``SYS_FAIL_MOT_WRG`` of its thrust.
        """
        if not self._failure_en:
            return self._deny("failure injection refused: SYS_FAILURE_EN is 0")
        try:
            fault = Fault(FailureUnit(unit), FailureType(failure_type), int(instance))
        except ValueError:
            return self._deny(f"failure injection refused: unknown unit {unit} or type {failure_type}",
                              CommandResult.UNSUPPORTED)
        if fault.unit is FailureUnit.MOTOR and fault.type is FailureType.WRONG:
            fault = Fault(fault.unit, fault.type, fault.instance, self._mot_wrong_thrust)
        why = unsupported(fault, motors=self.profile.mixer, position=self.profile.outer_loop)
        if why:
            return self._deny(f"failure injection refused: {fault.text}: {why}", CommandResult.UNSUPPORTED)
        self.faults.inject(fault, self._next_t_s)
        self._fault_injected(fault)
        return CommandResult.ACCEPTED, ""

    def advance_faults(self, t_s: float) -> None:
        """Inject the faults of the injector's scenario due at ``t_s`` (the emulator calls it
        before the tick of ``t_s``, when ``faults.next_s`` is reached); each is an event and
        may be a failsafe, as one over MAVLink."""
        for fault in self.faults.advance(t_s):
            self._fault_injected(fault)

    def _fault_injected(self, fault: Fault) -> None:
        """Report a fault now in force (or cleared) and start its failsafe (module docstring)."""
        cleared = fault.type is FailureType.OK
        self._event(Severity.INFO if cleared else Severity.WARNING,
                    f"failure {'cleared' if cleared else 'injected'}: {fault.text}")
        unit = fault.unit
        if unit is FailureUnit.GPS:
            self._position_lost = fault.type is FailureType.OFF
        if fault.type is not FailureType.OFF:
            return
        flying = self.state is _AIRBORNE or self.state is _LANDING
        if unit is FailureUnit.GYRO or unit is FailureUnit.ACCEL:
            if self.state is _ARMED:
                self._disarm(f"{unit.label} lost: disarmed")
            elif flying:
                self._lost_sensor_termination(f"{unit.label} lost: no attitude estimate")
        elif unit is FailureUnit.BARO and flying:
            if not self.profile.mixer:
                self._lost_sensor_termination("baro lost: no altitude")
            else:
                self._switch(FlightMode.AUTO_LAND, severity=Severity.CRITICAL,
                             why="baro lost: no altitude: LAND (descend on the climb rate)")
                self._descend_since, self._descend_moving, self._descend_i = self._next_t_s, False, 0.0
                self._descend_stop_s = None
        elif unit is FailureUnit.GPS and self.state.armed:
            if self.mode is _POSCTL:
                self._switch(FlightMode.ALTCTL, why="GPS lost: no position: ALTCTL",
                             severity=Severity.CRITICAL)
            elif self.mode is not _ALTCTL and self.mode is not _STABILIZED and not (
                    self.mode is _OFFBOARD and self._offboard_att is not None
                    and self._offboard_fresh(self._next_t_s)):
                if self.state is _ARMED:
                    self._disarm("GPS lost: disarmed on the ground")
                elif self.mode is not FlightMode.AUTO_LAND:
                    self._switch(FlightMode.AUTO_LAND, why="GPS lost: no position: LAND (descend level)",
                                 severity=Severity.CRITICAL)
        elif unit is FailureUnit.MAG:
            self._event(Severity.WARNING, "mag lost: heading held at its last value")

    def _lost_sensor_termination(self, why: str) -> None:
        """A lost sensor's flight termination: the CRITICAL event ``why``, disarmed, motors off."""
        self._event(Severity.CRITICAL, f"{why}: flight termination")
        self._terminate("failsafe: disarmed")
        self._last = self._motors_off()

    def _descend_thrust(self, meas: Mapping[str, Measurement], dt: float) -> float:
        """PX4's Descend without altitude: the collective thrust (N) that holds ``MPC_LAND_SPEED``
        down on the measured climb rate (a PI on it); disarms once stopped on the ground."""
        af = self.airframe
        vz = meas[_Z].rate
        err = -self._land_speed_mps - vz
        self._descend_i = min(max(self._descend_i + err * dt, -DESCEND_I_MAX), DESCEND_I_MAX)
        if vz < -0.5 * self._land_speed_mps:
            self._descend_moving = True
        if self._descend_moving and abs(vz) < TOUCHDOWN_SPEED_MPS:
            if self._descend_stop_s is None:
                self._descend_stop_s = self.t_s
            elif self.t_s - self._descend_stop_s >= TOUCHDOWN_TIME_S:
                self._descend_since = None
                self._disarm("landed: disarmed")
        else:
            self._descend_stop_s = None
        accel = af.g_mps2 + DESCEND_KP * err + DESCEND_KI * self._descend_i
        scale = 1.0 if self.hover is None else self.hover.scale  # the vehicle's own weight
        return scale * af.mass_kg * min(max(accel, 0.3 * af.g_mps2), 1.5 * af.g_mps2)

    def gcs_heartbeat(self) -> None:
        """A ground station's HEARTBEAT arrived (resets the link-loss timer)."""
        self._gcs_t_s = self._next_t_s

    # ------------------------------------------------------------------------ loop
    def tick(self, meas: Mapping[str, Measurement], dt: float,
             kinematics: Callable[[], QuadState] | None = None) -> Actuation:
        """Run one loop period ``dt`` s: mode logic, the four laws, allocation.

        ``meas`` maps each axis to its measurement (y, and the design-model state x);
        ``kinematics`` (the vehicle's ``kinematics`` method: position and velocity, paper
        frame) is what the outer loop reads, when the plant has one. Returns the actuator
        command to hold over the next period.
        """
        self._meas = meas  # this tick's (on the paper plant the same live axis objects every tick)
        if kinematics is not None:
            self._kinematics = kinematics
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
        thrust_n = self._thrust_n
        if self._descend_since is not None:
            if self.mode is not FlightMode.AUTO_LAND or not self.state.armed:
                self._descend_since = None  # another mode was commanded: it flies its own way
                self._reset_due = True
            else:
                thrust_n = self._descend_thrust(meas, dt)
                if self.state is _DISARMED:
                    self._last = self._motors_off()
                    return self._last
        if self.state is _ARMED and thrust_n is None and self.profile.outer_loop \
                and self.setpoint[3] <= self._ground_z_m + IDLE_CLIMB_M:
            # On the ground and not asked to climb: the rotors idle, the laws restart on take-off.
            self._reset_due = True
            act = self._idle()
        else:
            try:
                if self._reset_due:
                    self._start_core(meas, dt)
                act = self._update(self.setpoint, meas, dt, thrust_n)
            except (ArithmeticError, ValueError) as exc:  # SimulationError: a non-finite input
                return self._fail(Failure(FailureKind.NUMERIC, f"control failure ({exc})"))
            # The failure detector: a few float comparisons when all is well. A sum of squares
            # below its bound is False for NaN, infinity and divergence alike.
            u0, u1, u2, u3 = act.u
            if not u0 * u0 + u1 * u1 + u2 * u2 + u3 * u3 < U_MAX_SQ:
                shown = ", ".join(f"{v:.3g}" for v in act.u)
                why = f"law output ({shown}) non-finite or divergent"
                return self._fail(Failure(FailureKind.NUMERIC, why))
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

    def _idle(self) -> Actuation:
        w = IDLE_SPEED_FRACTION * self.airframe.omega_max_radps
        return Actuation((0.0, 0.0, 0.0, 0.0), (w, w, w, w), False)

    def _read_kinematics(self) -> QuadState | None:
        """The vehicle's state now, paper frame (None before the first tick or on a plant
        without the outer loop)."""
        source = self._kinematics
        if source is None or not self.profile.outer_loop:
            return None
        if self.faults.gps:
            return self.faults.position(source(), self.t_s)
        return source()

    @property
    def reference(self) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
        """The outer loop's position (m) and velocity (m/s) references, paper frame, while it
        flies the vehicle; else None."""
        g = self._guidance
        if g is None or not self._guided:
            return None
        (x, y, z), (vx, vy, vz) = g.p_ref, g.v_ref
        return (x, y, z), (vx, vy, vz)

    def _set(self, sp: Sequence[float]) -> None:
        """Stage a setpoint change; it takes effect at the next tick (and is stamped then)."""
        new = [float(v) for v in sp]
        if new != (self._pending or self.setpoint):
            self._pending = new

    def _mode_logic(self, dt: float) -> None:
        z = self._meas[_Z].y if self._meas is not None else 0.0
        mode = self.mode
        if mode is _STABILIZED or (mode is _ALTCTL and not self.profile.outer_loop):
            pass  # hold the setpoints: nothing to stage (the common case, kept cheap)
        elif mode is _OFFBOARD and (not self.profile.outer_loop
                                    or self.t_s - self._att_t_s <= self._offboard_loss_s):
            self._guided = False
            self._offboard_setpoint(dt)
        elif self.profile.outer_loop:
            if self.t_s >= self._guide_next_s:
                self._guide()
        else:
            self._auto_setpoint(z, dt)
        if self.state is _ARMED and z - self._ground_z_m > AIRBORNE_HEIGHT_M:
            self.state = VehicleState.AIRBORNE
        self._prev_z = z

    def _offboard_setpoint(self, dt: float) -> None:
        """OFFBOARD attitude: stage the streamed attitude / z targets if they differ (no list
        per tick); Euler rates move the attitude setpoint; a thrust replaces the z law."""
        base = self._pending or self.setpoint
        att, zt = self._offboard_att, self._offboard_z
        rates = self._att_rates
        if rates is not None and att is not None:
            att = (att[0] + rates[0] * dt, att[1] + rates[1] * dt, att[2] + rates[2] * dt)
            self._offboard_att = att
        r, p, y = att if att is not None else (base[0], base[1], base[2])
        z = base[3] if zt is None else zt
        thrust = self._att_thrust
        if thrust is None:
            self._end_thrust()
        else:
            self._thrust_n = thrust_from_command(thrust, self.airframe)
        if r != base[0] or p != base[1] or y != base[2] or z != base[3]:
            self._pending = [r, p, y, z]

    def _end_thrust(self) -> None:
        """The altitude law takes over from an OFFBOARD thrust: restart it from here (bumpless)."""
        if self._thrust_n is not None:
            self._thrust_n = None
            self._reset_due = True

    def _guide(self) -> None:
        """One outer-loop step (every :data:`fcu.guidance.GUIDANCE_PERIOD_S`): the mode's
        target through :class:`fcu.guidance.Guidance` to the laws' setpoint."""
        g = self._guidance
        kin = self._read_kinematics()
        if g is None or kin is None:
            return
        now = self.t_s
        dtg = min(now - self._guide_last_s, 2.0 * GUIDANCE_PERIOD_S)
        if dtg <= 0.0:
            dtg = GUIDANCE_PERIOD_S
        self._guide_last_s, self._guide_next_s = now, now + GUIDANCE_PERIOD_S
        self._end_thrust()
        sp = list(self._pending or self.setpoint)
        if self._guide_reset or not self._guided:
            g.reset(kin, sp[2])
            self._guide_reset = False
        self._guided = True
        on_ground = self.state is _ARMED
        mode = self.mode
        land_at: tuple[float, float] | None = None
        z_sp: float | None = None  # a z setpoint of the mode's own (take-off, landing), else the outer loop's
        if mode is FlightMode.AUTO_TAKEOFF and self.state.armed:
            target, z_sp = self._takeoff_step(kin, sp, dtg)
        elif mode is FlightMode.AUTO_LAND and self.state.armed:
            land_at = self._land_xy or (kin.x_m, kin.y_m)
            target = Target(x_m=land_at[0], y_m=land_at[1])
        elif mode is FlightMode.AUTO_RTL and self._rtl is not None and self.state.armed:
            step = self._rtl.step(kin)
            target, land_at = self._plan_step(step)
        elif mode is FlightMode.AUTO_MISSION and self._runner is not None and self.state.armed:
            target, land_at = self._mission_step(kin)
        elif mode is _POSCTL or mode is _ALTCTL:
            target = self._stick_target(kin)
        elif mode is _OFFBOARD:
            target = self._offboard_target or Target()
        else:  # HOLD, and any mode while not armed
            target = self._hold_target
        if self.mode is not mode:  # the step switched modes (take-off complete, a mission's return)
            return
        roll, pitch, yaw, z_ref = g.update(target, kin, dtg, horizontal=mode is not _ALTCTL)
        if mode is _ALTCTL:
            roll, pitch = self._stick_tilt()
        if on_ground or self._position_lost:  # no tilting against the ground, nor on no position
            roll = pitch = 0.0
            g.hold_on_ground(kin, self._ground_z_m)
            z_ref = max(z_ref, self._ground_z_m)
        if land_at is not None:
            z_sp = self._land_descent(sp[3], dtg)
        sp[0], sp[1], sp[2], sp[3] = roll, pitch, yaw, z_ref if z_sp is None else z_sp
        self._set(sp)

    def _takeoff_step(self, kin: QuadState, sp: Sequence[float], dtg: float) -> tuple[Target, float]:
        """AUTO.TAKEOFF: hold the take-off point, ramp z at ``MPC_TKO_SPEED``; then HOLD at the
        take-off altitude once within :data:`TAKEOFF_DONE_FRACTION` of the climb."""
        if self._takeoff_xy is None:
            self._takeoff_xy = (kin.x_m, kin.y_m)
        x, y = self._takeoff_xy
        z_sp = min(self._takeoff_target_m, max(sp[3], kin.z_m) + self._takeoff_speed_mps * dtg)
        climb = max(self._takeoff_target_m - self._ground_z_m, 0.1)
        if kin.z_m >= self._takeoff_target_m - TAKEOFF_DONE_FRACTION * climb:
            self._takeoff_xy = None
            self._switch(FlightMode.AUTO_LOITER, hold=Target(x_m=x, y_m=y, z_m=self._takeoff_target_m),
                         why="takeoff complete: HOLD")
        return Target(x_m=x, y_m=y), z_sp

    def _plan_step(self, step: NavStep) -> tuple[Target, tuple[float, float] | None]:
        """A plan's step as the target to fly and, when landing, where."""
        g = self._guidance
        if g is not None:
            g.cruise_mps = step.cruise_mps
        target = step.target
        if step.action is NavAction.LAND:
            if self.state is VehicleState.AIRBORNE:
                self.state = VehicleState.LANDING
            x = 0.0 if target.x_m is None else target.x_m
            y = 0.0 if target.y_m is None else target.y_m
            return Target(x_m=x, y_m=y), (x, y)
        return target, None

    def _mission_step(self, kin: QuadState) -> tuple[Target, tuple[float, float] | None]:
        """AUTO.MISSION's step: the target to fly and, when landing, where; a mission's return
        switches to AUTO.RTL; each item reached is an event."""
        runner = self._runner
        assert runner is not None
        step = runner.step(kin, self.t_s)
        self.mission_current = min(runner.current, max(len(self._mission) - 1, 0))
        if runner.reached != self.mission_reached:
            self.mission_reached = runner.reached
            self._event(Severity.INFO, f"mission item {runner.reached} reached")
        if step.action is NavAction.RETURN:
            self._switch(FlightMode.AUTO_RTL, why="mission: return to launch")
            return step.target, None
        return self._plan_step(step)

    def _land_descent(self, z_sp: float, dtg: float) -> float:
        """AUTO.LAND's z setpoint after ``dtg`` s of descent at ``MPC_LAND_SPEED`` (down to the
        plant's land floor); disarms after :data:`TOUCHDOWN_TIME_S` on the ground."""
        z_sp = max(z_sp - self._land_speed_mps * dtg, self._ground_z_m - self.profile.land_floor_m)
        if self._descend_since is not None:  # no altitude: the descent's own touchdown (_descend_thrust)
            return z_sp
        if self._landed():
            if self._touchdown_since is None:
                self._touchdown_since = self.t_s
            elif self.t_s - self._touchdown_since >= TOUCHDOWN_TIME_S:
                self._disarm("landed: disarmed")
        else:
            self._touchdown_since = None
        return z_sp

    def _dead(self, v: float) -> float:
        """A stick value with the ``MPC_HOLD_DZ`` deadzone taken out, rescaled to [-1, 1]."""
        dz = self._hold_dz
        if abs(v) <= dz:
            return 0.0
        return (v - math.copysign(dz, v)) / (1.0 - dz)

    def _stick_target(self, kin: QuadState) -> Target:
        """POSCTL/ALTCTL sticks → velocity target (forward/right at ``MPC_VEL_MANUAL``), climb
        rate (``MPC_Z_VEL_MAX_UP``/``_DN``) and yaw rate (``MPC_MAN_Y_MAX``); centred: hold."""
        s = self._sticks if self._sticks_fresh(self.t_s) else None
        if s is None:
            return Target()
        fwd = self._dead(s.pitch) * self._vel_manual_mps
        right = self._dead(s.roll) * self._vel_manual_mps
        climb = self._dead(2.0 * s.throttle - 1.0)
        turn = self._dead(s.yaw)
        c, sn = math.cos(kin.yaw_rad), math.sin(kin.yaw_rad)
        moving = fwd != 0.0 or right != 0.0
        return Target(vx_mps=c * fwd + sn * right if moving else None,
                      vy_mps=sn * fwd - c * right if moving else None,
                      vz_mps=(climb * (self._z_vel_up_mps if climb > 0.0 else self._z_vel_dn_mps))
                      if climb != 0.0 else None,
                      yaw_rate_radps=-turn * self._man_yaw_radps if turn != 0.0 else None)

    def _stick_tilt(self) -> tuple[float, float]:
        """ALTCTL: roll and pitch sticks → roll and pitch (rad, up to ``MPC_MAN_TILT_MAX``)."""
        s = self._sticks if self._sticks_fresh(self.t_s) else None
        if s is None:
            return 0.0, 0.0
        return self._dead(s.roll) * self._man_tilt_rad, self._dead(s.pitch) * self._man_tilt_rad

    def _sticks_fresh(self, now_s: float) -> bool:
        return now_s - self._sticks_t_s <= self._rc_loss_s

    def _auto_setpoint(self, z: float, dt: float) -> None:
        """The AUTO modes' setpoints on the paper plants (take-off step, level HOLD, land descent,
        touchdown): attitude and altitude only, no outer loop."""
        sp = list(self._pending or self.setpoint)
        if self.mode is FlightMode.AUTO_TAKEOFF and self.state.armed:
            sp[0] = sp[1] = 0.0
            sp[3] = min(self._takeoff_target_m, max(sp[3], z) + self._takeoff_speed_mps * dt) \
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
            sp[3] = self._land_descent(sp[3], dt)
        self._set(sp)

    def _landed(self) -> bool:
        if self._meas is None:
            return True
        z = self._meas[_Z].y
        vz = 0.0 if self._prev_z is None or self._dt <= 0.0 else (z - self._prev_z) / self._dt
        return z - self._ground_z_m < TOUCHDOWN_HEIGHT_M and abs(vz) < TOUCHDOWN_SPEED_MPS

    def _failsafes(self) -> None:
        if self.mode is _OFFBOARD and not self._offboard_fresh(self.t_s):
            self._switch(FlightMode.AUTO_LOITER, why="offboard setpoints lost: HOLD",
                         severity=Severity.WARNING)
        if self._gcs_t_s is not None and self.t_s - self._gcs_t_s > self._gcs_loss_s \
                and self.state is not _DISARMED:
            self._gcs_t_s = None  # act once per loss
            self._loss_action(self._gcs_loss_action, "GCS link lost")
        if (self.mode is _POSCTL or self.mode is _ALTCTL) and self.profile.outer_loop \
                and not self._sticks_fresh(self.t_s):
            if self.state is _DISARMED:
                self._switch(FlightMode.AUTO_LOITER, why="manual control lost: HOLD")
            elif not self._loss_action(self._rc_loss_action, "manual control lost"):
                self._sticks_t_s = self.t_s  # action 0: keep flying with the sticks centred
                self._sticks = None

    def _loss_action(self, action: int, what: str) -> bool:
        """Act on a link loss with PX4's action encoding (0 none, 1 HOLD, 2 RTL, 3 LAND);
        False if nothing was done. RTL on a plant without position control lands."""
        if action == 2 and (not self.profile.outer_loop or self.state is VehicleState.ARMED):
            action = 3  # no position to return with, or on the ground: land
        mode = {1: FlightMode.AUTO_LOITER, 2: FlightMode.AUTO_RTL, 3: FlightMode.AUTO_LAND}.get(action)
        if mode is None or self.mode is mode:
            return False
        if mode is FlightMode.AUTO_LAND or mode is FlightMode.AUTO_RTL:
            if not self.state.armed:
                return False
        self._switch(mode, why=f"{what}: {mode.label.removeprefix('AUTO.').replace('LOITER', 'HOLD')}",
                     severity=Severity.CRITICAL)
        return True

    def _offboard_fresh(self, now_s: float) -> bool:
        return now_s - self._offboard_t_s <= self._offboard_loss_s

    def _disarm(self, why: str) -> None:
        self.state = VehicleState.DISARMED
        if self.hover is not None:
            self.hover.reset()
        if self.mode in (FlightMode.AUTO_LAND, FlightMode.AUTO_TAKEOFF, FlightMode.OFFBOARD,
                         FlightMode.AUTO_RTL, FlightMode.AUTO_MISSION):
            self.mode = FlightMode.AUTO_LOITER
            self._hold_target = Target()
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
        event = Event(severity, text)
        self._events.append(event)  # the oldest goes when 64 are unread
        self.has_events = True
        for listener in self.event_listeners:
            listener(event)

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
