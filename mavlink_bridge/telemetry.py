"""Telemetry messages built from a firmware :class:`~fcu.telemetry.Snapshot`, and their table.

:data:`STREAMS` is the one list of what the bridge streams unprompted (name, id,
default rate, builder); the bridge's scheduler, REQUEST_MESSAGE and
:mod:`mavlink_bridge.describe` all read it. Builders are pure functions of a
:class:`TelemetryInput` (a sanitised snapshot plus the live firmware state they need)
returning the message's field values in the order of its pymavlink constructor (a
stream of several messages per instant, :attr:`Stream.each`, returns each one's: PID_TUNING,
one per selected axis); :meth:`Stream.messages` makes the message objects (REQUEST_MESSAGE,
tests), while the bridge's stream path packs the values directly
(:meth:`mavlink_bridge.codec.FrameEncoder.prepare_fields`), skipping the object — the same
bytes, about a third of the work per message.

Conventions, for every message:

* Frames via :mod:`mavlink_bridge.frames` only: NED positions/velocities, FRD attitude,
  quaternions (w, x, y, z).
* ``time_boot_ms`` / ``time_usec`` are **simulated** time since boot, the snapshot's
  ``time_s``, in every message (the setpoint echoes ATTITUDE_TARGET and
  POSITION_TARGET_LOCAL_NED included: a client that reads them as the time of sending,
  as MAVProxy does, sees a clock that never runs back). The simulated time at which the
  active setpoint took effect (``snapshot.setpoint_time_s``, the step instant) travels
  in a message of its own: NAMED_VALUE_INT named :data:`SETPOINT_TIME_NAME`, whose
  ``value`` is that time as a ``time_boot_ms`` (its 32 bits read as int32; take it
  modulo 2**32). ``time_boot_ms`` wraps at 2**32 ms (49.7 days); SERVO_OUTPUT_RAW's
  32-bit ``time_usec`` wraps at 2**32 µs (71.6 min), as the spec says.
* No NaN or inf is ever sent: :func:`sanitize_snapshot` replaces every non-finite
  float of the snapshot by 0.0 (and counts it) before any builder runs, and integer
  fields are clamped to their wire range.
* Angular rates are the snapshot's Euler rates: the paper's model (eq 6) uses them as
  the body rates.

SYS_STATUS sensor bits (``present`` / ``enabled`` / ``health``), what each stands for
here — the emulated sensors read the plant's state (plus the ``SIM_NOISE_*`` noise
when it is set) and are healthy unless an injected fault has them ``off``
(:mod:`fcu.faults`: then that sensor's health bit and the pre-arm bit are cleared, as
PX4 clears them for a sensor that times out; :attr:`TelemetryInput.sensors_lost`):

* ``3D_GYRO`` (0x1), ``3D_ACCEL`` (0x2): the attitude and rate measurement the laws
  read (the plant state). Present, enabled, healthy.
* ``3D_MAG`` (0x4): the heading (yaw) measurement. Present, enabled, healthy.
* ``ABSOLUTE_PRESSURE`` (0x8): the altitude measurement. Present, enabled, healthy.
* ``GPS`` (0x20): the emulated GPS receiver whose fix GPS_RAW_INT streams (the local
  position about the configured home, see :func:`gps_raw_int`). Present, enabled,
  healthy.
* ``ATTITUDE_STABILIZATION`` (0x800), ``YAW_POSITION`` (0x1000),
  ``Z_ALTITUDE_CONTROL`` (0x2000): the roll/pitch, yaw and z laws. Present; enabled
  while armed; healthy.
* ``XY_POSITION_CONTROL`` (0x4000): the outer loop (:mod:`fcu.guidance`), on the
  nonlinear plant only. Present there; enabled while armed; healthy.
* ``MOTOR_OUTPUTS`` (0x8000): the mixer's rotor commands (the axis inputs on the
  paper plants). Present; enabled while armed; healthy (saturation is normal
  operation, not a fault: it is visible in the rotor speeds).
* ``SENSOR_BATTERY`` (0x2000000): the constant emulated battery (see below). Present,
  enabled, healthy.
* ``PREARM_CHECK`` (0x10000000): present and enabled; healthy when
  :meth:`fcu.firmware.Firmware.arm` would pass its checks (on the nonlinear plant,
  tilt within :data:`fcu.modes.PREARM_MAX_TILT_RAD`; always on the paper plants).
* Not present: rate control (the laws are attitude laws with no inner rate loop),
  XY position control on the paper plants, RC receiver (MANUAL_CONTROL is not one),
  geofence (none is kept: no GEOFENCE bit, health included), and everything else.

The emulated GPS (GPS_RAW_INT) reports what PX4 SITL's simulated receiver does: a
3-D fix at all times with :data:`GPS_SATELLITES` satellites, HDOP/VDOP
:data:`GPS_HDOP` / :data:`GPS_VDOP` and horizontal/vertical accuracies
:data:`GPS_H_ACC_MM` / :data:`GPS_V_ACC_MM`; position and velocity are the vehicle's
(the same as GLOBAL_POSITION_INT: the emulator keeps no separate GPS error), and
``alt_ellipsoid`` equals ``alt`` (no geoid model).

VFR_HUD: with no wind, airspeed equals the horizontal ground speed; throttle is the
collective thrust as a percentage of the rotors' full thrust (mean Ω² over Ω_max²; 0 on
the paper plants, which have no rotors).

Battery: a constant, never-depleting emulated 4S LiPo at :data:`BATTERY_CELL_MV` per
cell (16.8 V) with :data:`BATTERY_REMAINING_PCT` remaining and unknown current; it is
reported only so that ground stations that insist on a battery are satisfied.

PID_TUNING (ArduPilot's tuning message; ``docs/mavlink.md`` has the table): one message
per axis selected by the ``GCS_PID_MASK`` parameter (:data:`PID_MASK_PARAM`; bit 0 roll,
1 pitch, 2 yaw, 3 z; 0, the default, sends none, as ArduPilot), every stream interval
(default :data:`PID_TUNING_RATE_HZ`; SET_MESSAGE_INTERVAL sets it as for every stream).
``axis`` is ArduPilot's PID_TUNING_AXIS: ROLL 1, PITCH 2, YAW 3 and, for the z law, ACCZ
4 — here the altitude *position* law, not an acceleration loop. ``desired`` is the axis
setpoint the law used (the snapshot's ``setpoint``), ``achieved`` the vehicle's output at
the snapshot, one loop period after the measurement the law used (the true output: no
``SIM_NOISE_*``): rad, FRD as ATTITUDE, for roll, pitch and yaw; m, up, for z. ``FF``,
``P``, ``I``, ``D`` are the law's reference feed-forward F·r, Kp·e, integral and derivative
terms, and the extension field ``SRate`` carries its state feedback −K·x (the LQR family;
ArduPilot's slew rate, which no law here has), all in the axis input unit and in the same
frame (pitch and yaw negated, as their angles are), so that FF + P + I + D + SRate is the
axis input (before a PID's output clamp). ``PDmod`` is 1 (ArduPilot: P and D not scaled
down). The terms are 0 while disarmed. ``common`` lacks the message (ArduPilot's dialect
defines it, :func:`mavlink_bridge.codec.message_class`).

HIGHRES_IMU, ODOMETRY and ESTIMATOR_STATUS go out only with ``SIM_ESTIMATOR`` 1 on the
nonlinear plant (the instruments and estimator of :mod:`fcu.estimator`; with the exact
state there is no IMU to report): HIGHRES_IMU carries the raw readings (the accelerometer's specific force in
FRD, ``(0, 0, −g)`` level, as PX4's; the gyroscope's rates; the barometric altitude AMSL as
``pressure_alt`` and its ISA pressure and temperature; no magnetometer vector, as the
heading source reads the yaw), ODOMETRY the estimate (``frame_id`` LOCAL_NED,
``child_frame_id`` BODY_FRD: the velocity in the body frame, as PX4 sends it;
``estimator_type`` GPS_INS; the covariances 0: the complementary filters have none, and
MAVLink's NaN "unknown" marker would break the rule that no NaN is sent), ESTIMATOR_STATUS
its state as EKF2 reports it (:data:`ESTIMATOR_FLAGS`: attitude, velocities and positions
valid; the innovation test ratios of :func:`fcu.estimator.innovation_ratios`, 0 for
height above ground and airspeed, which it has not; the accuracies are the GPS's and the
barometer's noise, not a covariance). The attitude,
position and GPS messages above stay the vehicle's true state, the response graded.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Hashable, Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from fcu.modes import PREARM_MAX_TILT_RAD, FlightMode, VehicleState
from fcu.telemetry import FLOAT_FIELDS, VECTOR_FIELDS, Snapshot, finite_snapshot
from mavlink_bridge.codec import FrameEncoder, Prepared, mav, message_class
from mavlink_bridge.frames import (
    frd_euler_from_paper,
    frd_quaternion_from_paper,
    global_from_local,
    heading_cdeg,
    ned_from_paper,
)
from mavlink_bridge.mission import mission_current_values
from plant.axes import PlantKind
from plant.rotation import to_body

logger = logging.getLogger(__name__)

#: The emulated battery: cells, mV per cell, and % remaining (constant; see the module docstring).
BATTERY_CELLS = 4
BATTERY_CELL_MV = 4200
BATTERY_REMAINING_PCT = 100

_UINT16_MAX = 0xFFFF
_INT16_MAX = 0x7FFF
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1

_ALWAYS_OK = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
              | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
              | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_SENSOR_BATTERY)
_CONTROL = (mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
_PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
_XY_CONTROL = mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL

#: The emulated GPS fix quality (PX4 SITL's simulated receiver; see the module docstring).
GPS_SATELLITES = 10
GPS_HDOP, GPS_VDOP = 0.7, 1.1
GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MMPS = 900, 1780, 400

#: NAMED_VALUE_INT.name of the step instant (see the module docstring).
SETPOINT_TIME_NAME = "SP_TIME_MS"
_SETPOINT_TIME_NAME_BYTES = SETPOINT_TIME_NAME.encode("ascii")  # pymavlink's char[] constructor argument

#: ATTITUDE_TARGET.type_mask we send: body rates and thrust not reported.
ATTITUDE_TARGET_MASK = (mav.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                        | mav.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                        | mav.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
                        | mav.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
#: POSITION_TARGET_LOCAL_NED.type_mask we send on the paper plants: z and yaw only (no
#: horizontal position control there).
POSITION_TARGET_Z_ONLY_MASK = 0xFFF & ~(mav.POSITION_TARGET_TYPEMASK_Z_IGNORE
                                        | mav.POSITION_TARGET_TYPEMASK_FORCE_SET
                                        | mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE)
#: ... and with the outer loop (nonlinear plant): position, velocity and yaw.
POSITION_TARGET_MASK = (mav.POSITION_TARGET_TYPEMASK_AX_IGNORE | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
                        | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
                        | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


def clamp_int(value: float, lo: int, hi: int) -> int:
    """``round(value)`` clamped to ``[lo, hi]`` (±inf to the bounds); 0 for NaN."""
    if math.isnan(value):
        return 0
    if math.isinf(value):
        return hi if value > 0 else lo
    return max(lo, min(hi, round(value)))


def time_boot_ms(t_s: float) -> int:
    """Simulated seconds → MAVLink ``time_boot_ms`` (uint32, wraps)."""
    return clamp_int(t_s * 1e3, 0, 2**62) % 2**32


def int32_bits(u32: int) -> int:
    """A uint32 as the int32 of the same bits (NAMED_VALUE_INT carries an int32)."""
    return u32 - 2**32 if u32 >= 2**31 else u32


def time_usec(t_s: float) -> int:
    """Simulated seconds → a 64-bit ``time_usec``."""
    return clamp_int(t_s * 1e6, 0, 2**63 - 1)


def sanitize_snapshot(snap: Snapshot) -> tuple[Snapshot, int]:
    """``snap`` with every non-finite float replaced by 0.0, and how many were replaced.

    Examples
    --------
    >>> from fcu.modes import FlightMode, VehicleState
    >>> from plant.axes import PlantKind
    >>> s = Snapshot(0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ...              (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, 0.0, FlightMode.STABILIZED,
    ...              VehicleState.DISARMED, 5, False, PlantKind.PAPER)
    >>> clean, n = sanitize_snapshot(s)
    >>> clean.roll_rad, n
    (0.0, 1)
    """
    if finite_snapshot(snap):
        return snap, 0  # the usual case
    changes: dict[str, object] = {}
    count = 0
    for name in FLOAT_FIELDS:
        if not math.isfinite(getattr(snap, name)):
            changes[name] = 0.0
            count += 1
    for name in VECTOR_FIELDS:
        value = getattr(snap, name)
        bad = sum(not math.isfinite(v) for v in value)
        if bad:
            changes[name] = tuple(v if math.isfinite(v) else 0.0 for v in value)
            count += bad
    return (dataclasses.replace(snap, **changes) if changes else snap), count  # type: ignore[arg-type]


@dataclass(frozen=True)
class TelemetryInput:
    """What the builders read.

    Attributes
    ----------
    snap : Snapshot
        The last tick's state, sanitised (every float finite), paper frame.
    mode : FlightMode
        The firmware's mode now (commands between ticks show at once).
    state : VehicleState
        The firmware's arming/flight state now.
    home : tuple of float
        ``(lat_deg, lon_deg, alt_m)`` AMSL of the local origin (the take-off point).
    omega_max_radps : float
        Rotor speed that maps to 2000 µs in SERVO_OUTPUT_RAW, rad/s.
    mission_total : int
        Items of the mission in force (the bridge's mission protocol keeps them).
    mission_final : int
        Seq of its last item with a position, -1 if none (MISSION_CURRENT's state: complete
        once it is reached and the mission mode left).
    pid_mask : int
        The axes PID_TUNING reports (``GCS_PID_MASK``: bit 0 roll, 1 pitch, 2 yaw, 3 z).
    sensors_lost : int
        The SYS_STATUS sensor bits of the sensors an injected fault has ``off``
        (:data:`SENSOR_BITS`); 0 when none.
    """

    snap: Snapshot
    mode: FlightMode
    state: VehicleState
    home: tuple[float, float, float]
    omega_max_radps: float
    mission_total: int = 0
    mission_final: int = -1
    pid_mask: int = 0
    sensors_lost: int = 0


#: MAVLink's FAILURE_UNIT value of each emulated sensor → its SYS_STATUS sensor bit.
SENSOR_BITS = {0: mav.MAV_SYS_STATUS_SENSOR_3D_GYRO, 1: mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
               2: mav.MAV_SYS_STATUS_SENSOR_3D_MAG, 3: mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
               4: mav.MAV_SYS_STATUS_SENSOR_GPS}


def heartbeat(t: TelemetryInput) -> tuple[object, ...]:
    """HEARTBEAT: PX4 quadrotor, mode in PX4 ``custom_mode``, STANDBY / ACTIVE."""
    armed = t.state.armed
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    status = mav.MAV_STATE_ACTIVE if armed else mav.MAV_STATE_STANDBY
    return (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, t.mode.custom_mode, status, 3)


def attitude(t: TelemetryInput) -> tuple[object, ...]:
    """ATTITUDE: FRD Euler angles (rad) and rates (rad/s)."""
    s = t.snap
    roll, pitch, yaw = frd_euler_from_paper(s.roll_rad, s.pitch_rad, s.yaw_rad)
    p, q, r = frd_euler_from_paper(s.roll_rate_radps, s.pitch_rate_radps, s.yaw_rate_radps)
    return (time_boot_ms(s.time_s), roll, pitch, yaw, p, q, r)


def attitude_quaternion(t: TelemetryInput) -> tuple[object, ...]:
    """ATTITUDE_QUATERNION: FRD/NED quaternion (w, x, y, z) and rates (rad/s)."""
    s = t.snap
    w, x, y, z = frd_quaternion_from_paper(s.roll_rad, s.pitch_rad, s.yaw_rad)
    p, q, r = frd_euler_from_paper(s.roll_rate_radps, s.pitch_rate_radps, s.yaw_rate_radps)
    return (time_boot_ms(s.time_s), w, x, y, z, p, q, r, [1.0, 0.0, 0.0, 0.0])


def local_position_ned(t: TelemetryInput) -> tuple[object, ...]:
    """LOCAL_POSITION_NED: position (m) and velocity (m/s) about the take-off point."""
    s = t.snap
    n, e, d = ned_from_paper(s.x_m, s.y_m, s.z_m)
    vn, ve, vd = ned_from_paper(s.vx_mps, s.vy_mps, s.vz_mps)
    return (time_boot_ms(s.time_s), n, e, d, vn, ve, vd)


def global_position_int(t: TelemetryInput) -> tuple[object, ...]:
    """GLOBAL_POSITION_INT: flat-earth lat/lon (1e-7 deg) about home, alt and relative alt (mm)."""
    s = t.snap
    n, e, _ = ned_from_paper(s.x_m, s.y_m, s.z_m)
    lat, lon, alt = global_from_local(n, e, s.z_m, t.home)
    vn, ve, vd = ned_from_paper(s.vx_mps, s.vy_mps, s.vz_mps)
    _, _, yaw = frd_euler_from_paper(s.roll_rad, s.pitch_rad, s.yaw_rad)
    return (
        time_boot_ms(s.time_s), clamp_int(lat * 1e7, -900_000_000, 900_000_000),
        clamp_int(lon * 1e7, -1_800_000_000, 1_800_000_000), clamp_int(alt * 1e3, _INT32_MIN, _INT32_MAX),
        clamp_int(s.z_m * 1e3, _INT32_MIN, _INT32_MAX), clamp_int(vn * 100, -_INT16_MAX, _INT16_MAX),
        clamp_int(ve * 100, -_INT16_MAX, _INT16_MAX), clamp_int(vd * 100, -_INT16_MAX, _INT16_MAX),
        heading_cdeg(yaw))


def gps_raw_int(t: TelemetryInput) -> tuple[object, ...]:
    """GPS_RAW_INT: a 3-D fix at the vehicle's position and velocity (lat/lon 1e-7 deg, alt mm AMSL)."""
    s = t.snap
    n, e, _ = ned_from_paper(s.x_m, s.y_m, s.z_m)
    lat, lon, alt = global_from_local(n, e, s.z_m, t.home)
    vn, ve, _ = ned_from_paper(s.vx_mps, s.vy_mps, s.vz_mps)
    alt_mm = clamp_int(alt * 1e3, _INT32_MIN, _INT32_MAX)
    return (
        time_usec(s.time_s), mav.GPS_FIX_TYPE_3D_FIX, clamp_int(lat * 1e7, -900_000_000, 900_000_000),
        clamp_int(lon * 1e7, -1_800_000_000, 1_800_000_000), alt_mm, round(GPS_HDOP * 100),
        round(GPS_VDOP * 100), clamp_int(math.hypot(vn, ve) * 100, 0, _UINT16_MAX - 1),
        heading_cdeg(math.atan2(ve, vn)), GPS_SATELLITES, alt_mm, GPS_H_ACC_MM, GPS_V_ACC_MM,
        GPS_VEL_ACC_MMPS, 0, 0)


def _throttle_pct(t: TelemetryInput) -> int:
    """Collective thrust as % of full thrust: mean Ω² / Ω_max² (0 on the paper plants)."""
    rotors = _rotors(t)
    top = t.omega_max_radps
    if rotors is None or not top > 0:
        return 0
    return clamp_int(100.0 * sum(w * w for w in rotors) / (4.0 * top * top), 0, 100)


def vfr_hud(t: TelemetryInput) -> tuple[object, ...]:
    """VFR_HUD: ground speed = airspeed (m/s, no wind), heading (deg), throttle %, alt AMSL, climb (m/s)."""
    s = t.snap
    vn, ve, _ = ned_from_paper(s.vx_mps, s.vy_mps, s.vz_mps)
    _, _, yaw = frd_euler_from_paper(s.roll_rad, s.pitch_rad, s.yaw_rad)
    speed = math.hypot(vn, ve)
    return (speed, speed, round(heading_cdeg(yaw) / 100.0) % 360, _throttle_pct(t), t.home[2] + s.z_m,
            s.vz_mps)


def _prearm_ok(t: TelemetryInput) -> bool:
    s = t.snap
    return s.plant == PlantKind.PAPER or max(abs(s.roll_rad), abs(s.pitch_rad)) <= PREARM_MAX_TILT_RAD


def sys_status(t: TelemetryInput) -> tuple[object, ...]:
    """SYS_STATUS: emulated sensors and control loops present/enabled/healthy, pre-arm; the emulated battery.

    The meaning of each bit here is in the module docstring.
    """
    control = _CONTROL | (0 if t.snap.plant == PlantKind.PAPER else _XY_CONTROL)
    present = _ALWAYS_OK | control | _PREARM
    enabled = _ALWAYS_OK | _PREARM | (control if t.state.armed else 0)
    health = _ALWAYS_OK | control | (_PREARM if _prearm_ok(t) and not t.sensors_lost else 0)
    health &= ~t.sensors_lost
    return (present, enabled, health, 0, BATTERY_CELLS * BATTERY_CELL_MV, -1, BATTERY_REMAINING_PCT,
            0, 0, 0, 0, 0, 0)


def battery_status(t: TelemetryInput) -> tuple[object, ...]:
    """BATTERY_STATUS: the constant emulated battery (per-cell voltages, % remaining)."""
    cells = [BATTERY_CELL_MV] * BATTERY_CELLS + [_UINT16_MAX] * (10 - BATTERY_CELLS)
    return (
        0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, _INT16_MAX, cells, -1, -1, -1,
        BATTERY_REMAINING_PCT, 0, mav.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)


def landed_state(state: VehicleState, mode: FlightMode, plant: PlantKind = PlantKind.NONLINEAR
                 ) -> int:
    """MAV_LANDED_STATE for the firmware state: ON_GROUND (disarmed or armed on the ground),
    TAKEOFF (airborne in AUTO.TAKEOFF), IN_AIR (airborne), LANDING; UNDEFINED on the paper
    plants, which have no ground to be on or above (armed, they are flying; disarmed, at rest)."""
    if plant == PlantKind.PAPER:
        return int(mav.MAV_LANDED_STATE_UNDEFINED)
    if state is VehicleState.LANDING:
        return int(mav.MAV_LANDED_STATE_LANDING)
    if state is VehicleState.AIRBORNE:
        return int(mav.MAV_LANDED_STATE_TAKEOFF if mode is FlightMode.AUTO_TAKEOFF
                   else mav.MAV_LANDED_STATE_IN_AIR)
    return int(mav.MAV_LANDED_STATE_ON_GROUND)


def extended_sys_state(t: TelemetryInput) -> tuple[object, ...]:
    """EXTENDED_SYS_STATE: landed state ON_GROUND / TAKEOFF / IN_AIR / LANDING, UNDEFINED on the
    paper plants (:func:`landed_state`)."""
    return (mav.MAV_VTOL_STATE_UNDEFINED, landed_state(t.state, t.mode, t.snap.plant))


def home_position(t: TelemetryInput) -> tuple[object, ...]:
    """HOME_POSITION: the configured home at the local origin (0, 0, 0), level."""
    lat, lon, alt = t.home
    return (
        clamp_int(lat * 1e7, -900_000_000, 900_000_000), clamp_int(lon * 1e7, -1_800_000_000, 1_800_000_000),
        clamp_int(alt * 1e3, _INT32_MIN, _INT32_MAX), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        time_usec(t.snap.time_s))


def attitude_target(t: TelemetryInput) -> tuple[object, ...]:
    """ATTITUDE_TARGET: the active attitude setpoint (FRD quaternion)."""
    s = t.snap
    q = frd_quaternion_from_paper(s.setpoint[0], s.setpoint[1], s.setpoint[2])
    return (time_boot_ms(s.time_s), ATTITUDE_TARGET_MASK, list(q), 0.0, 0.0, 0.0, 0.0)


_Vector = tuple[float, float, float]


def _position_target(t: TelemetryInput) -> tuple[int, _Vector, _Vector, float]:
    """(type_mask, NED position m, NED velocity m/s, FRD yaw rad) of the active position target.

    The horizontal position and velocity are the outer loop's references (the snapshot's
    ``target_position`` / ``target_velocity``); z is the z law's setpoint (``setpoint[3]``,
    the outer loop's altitude reference while it flies), so an altitude step shows here as
    sent. When the outer loop does not fly the vehicle (OFFBOARD attitude, STABILIZED) and on
    the paper plants, which have no horizontal control: z and yaw only (the type mask says so).
    """
    s = t.snap
    x, y, _ = s.target_position
    _, _, yaw = frd_euler_from_paper(0.0, 0.0, s.setpoint[2])
    horizontal = s.target_active and s.plant != PlantKind.PAPER
    mask = POSITION_TARGET_MASK if horizontal else POSITION_TARGET_Z_ONLY_MASK
    return mask, ned_from_paper(x, y, s.setpoint[3]), ned_from_paper(*s.target_velocity), yaw


def position_target_local_ned(t: TelemetryInput) -> tuple[object, ...]:
    """POSITION_TARGET_LOCAL_NED: the active position target (NED m, m/s; z the altitude setpoint) and yaw."""
    mask, (n, e, d), (vn, ve, vd), yaw = _position_target(t)
    return (time_boot_ms(t.snap.time_s), mav.MAV_FRAME_LOCAL_NED, mask, n, e, d, vn, ve, vd, 0.0, 0.0, 0.0,
            yaw, 0.0)


def position_target_global_int(t: TelemetryInput) -> tuple[object, ...]:
    """POSITION_TARGET_GLOBAL_INT: the same target as lat/lon (1e-7 deg) about home, alt m AMSL."""
    mask, (n, e, d), (vn, ve, vd), yaw = _position_target(t)
    lat, lon, alt = global_from_local(n, e, -d, t.home)
    return (time_boot_ms(t.snap.time_s), mav.MAV_FRAME_GLOBAL_INT, mask,
            clamp_int(lat * 1e7, -900_000_000, 900_000_000),
            clamp_int(lon * 1e7, -1_800_000_000, 1_800_000_000), alt, vn, ve, vd, 0.0, 0.0, 0.0, yaw, 0.0)


def setpoint_time(t: TelemetryInput) -> tuple[object, ...]:
    """NAMED_VALUE_INT: ``SP_TIME_MS``, the time the active setpoint took effect (ms since boot)."""
    s = t.snap
    return (time_boot_ms(s.time_s), _SETPOINT_TIME_NAME_BYTES, int32_bits(time_boot_ms(s.setpoint_time_s)))


#: The parameter whose bits select the axes PID_TUNING reports (ArduPilot's name).
PID_MASK_PARAM = "GCS_PID_MASK"
#: Every axis: the largest ``GCS_PID_MASK``.
PID_MASK_ALL = 0b1111
#: PID_TUNING's message id (ArduPilot's dialect).
MSG_ID_PID_TUNING = 194
#: PID_TUNING's default rate, Hz (while ``GCS_PID_MASK`` selects an axis).
PID_TUNING_RATE_HZ = 10.0
#: PID_TUNING.axis of each axis in :data:`plant.axes.AXES` order: ArduPilot's
#: PID_TUNING_AXIS ROLL, PITCH, YAW, and ACCZ for the z (altitude position) law.
PID_TUNING_AXES = (1, 2, 3, 4)
#: PID_TUNING.PDmod: no law here scales its P and D down (ArduPilot's 1).
PID_TUNING_PDMOD = 1.0
#: Each axis's sign in PID_TUNING: FRD for roll, pitch, yaw (as ATTITUDE); z up (ArduPilot's ACCZ).
_PID_SIGNS = (*frd_euler_from_paper(1.0, 1.0, 1.0), 1.0)


def pid_tuning_axis(t: TelemetryInput, k: int) -> tuple[object, ...]:
    """PID_TUNING's field values for axis ``k`` (:data:`plant.axes.AXES` index; see the module docstring)."""
    s = t.snap
    sign = _PID_SIGNS[k]
    achieved = (s.roll_rad, s.pitch_rad, s.yaw_rad, s.z_m)[k]
    return (PID_TUNING_AXES[k], sign * s.setpoint[k], sign * achieved, sign * s.ff[k], sign * s.p[k],
            sign * s.i[k], sign * s.d[k], sign * s.sf[k], PID_TUNING_PDMOD)


def pid_tuning(t: TelemetryInput) -> tuple[object, ...]:
    """PID_TUNING: per axis in GCS_PID_MASK (none by default): desired, achieved, FF, P, I, D; −K·x in SRate.

    Roll first; the fields are the module docstring's.
    """
    mask = t.pid_mask
    if not mask:
        return ()
    return tuple(pid_tuning_axis(t, k) for k in range(len(PID_TUNING_AXES)) if mask >> k & 1)


#: HIGHRES_IMU.fields_updated: accelerometer and gyroscope (bits 0-5), abs_pressure (9),
#: pressure_alt (11) and temperature (12); no magnetometer vector (the heading source reads yaw).
HIGHRES_IMU_FIELDS = 0x3F | 0x200 | 0x800 | 0x1000
#: ODOMETRY's estimator_type: MAV_ESTIMATOR_TYPE_GPS_INS (the GPS-aided inertial filters).
ODOMETRY_ESTIMATOR_TYPE = 5
_ZERO_COVARIANCE = [0.0] * 21


def isa_pressure_hpa(alt_amsl_m: float) -> tuple[float, float]:
    """The ISA troposphere's static pressure (hPa) and temperature (°C) at ``alt_amsl_m`` (m)."""
    t_k = 288.15 - 0.0065 * alt_amsl_m
    return 1013.25 * (t_k / 288.15) ** 5.25588, t_k - 273.15


def highres_imu(t: TelemetryInput) -> tuple[object, ...]:
    """HIGHRES_IMU: the instruments' raw readings (FRD; m/s², rad/s, hPa), with SIM_ESTIMATOR 1 only."""
    s = t.snap
    if not s.imu_valid:
        return ()
    ax, ay, az = frd_euler_from_paper(*s.imu_accel)  # a body vector: (x, -y, -z), as the rates
    p, q, r = frd_euler_from_paper(*s.imu_gyro)
    alt = t.home[2] + s.imu_baro_m
    pressure, temperature = isa_pressure_hpa(alt)
    return ((time_usec(s.time_s), ax, ay, az, p, q, r, 0.0, 0.0, 0.0, pressure, 0.0, alt, temperature,
             HIGHRES_IMU_FIELDS, 0),)


def odometry(t: TelemetryInput) -> tuple[object, ...]:
    """ODOMETRY: the estimate (NED position, FRD/NED quaternion, FRD velocity and rates); SIM_ESTIMATOR 1."""
    s = t.snap
    if not s.imu_valid:
        return ()
    roll, pitch, yaw = s.estimate_attitude
    n, e, d = ned_from_paper(*s.estimate_position)
    bx, by, bz = frd_euler_from_paper(*to_body(roll, pitch, yaw, *s.estimate_velocity))
    p, q, r = frd_euler_from_paper(*s.estimate_rates)
    return ((time_usec(s.time_s), mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD, n, e, d,
             list(frd_quaternion_from_paper(roll, pitch, yaw)), bx, by, bz, p, q, r, _ZERO_COVARIANCE,
             _ZERO_COVARIANCE, 0, ODOMETRY_ESTIMATOR_TYPE, 100),)


#: ESTIMATOR_STATUS.flags while the estimator runs: attitude, horizontal and vertical velocity,
#: relative and absolute horizontal position, absolute vertical position, and the same predicted.
ESTIMATOR_FLAGS = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512


def estimator_status(t: TelemetryInput) -> tuple[object, ...]:
    """ESTIMATOR_STATUS: the solution's flags, innovation test ratios and accuracies; SIM_ESTIMATOR 1."""
    s = t.snap
    if not s.imu_valid:
        return ()
    vel, pos, vert, mag = s.estimate_ratios
    horiz_acc, vert_acc = s.estimate_accuracy
    return ((time_usec(s.time_s), ESTIMATOR_FLAGS, vel, pos, vert, mag, 0.0, 0.0, horiz_acc, vert_acc),)


def mission_current(t: TelemetryInput) -> tuple[object, ...]:
    """MISSION_CURRENT: the item flown (seq), mission size (total; 65535: none), state and mode."""
    s = t.snap
    return mission_current_values(s.mission_current, t.mission_total, s.mission_reached,
                                  t.mode is FlightMode.AUTO_MISSION, t.mission_final)


def _rotors(t: TelemetryInput) -> tuple[float, ...] | None:
    """Rotor speeds (rad/s), or None on the paper plants (they have no rotors)."""
    return None if t.snap.plant == PlantKind.PAPER else t.snap.rotor_radps


def servo_output_raw(t: TelemetryInput) -> tuple[object, ...]:
    """SERVO_OUTPUT_RAW: rotor speeds as 1000–2000 µs (linear in Ω / ``omega_max_radps``).

    All 0 (unused) on the paper plants.
    """
    rotors = _rotors(t)
    if rotors is None:
        pwm = [0, 0, 0, 0]
    else:
        top = t.omega_max_radps if t.omega_max_radps > 0 else 1.0
        pwm = [clamp_int(1000.0 + 1000.0 * max(0.0, min(1.0, w / top)), 1000, 2000) for w in rotors]
    return (time_usec(t.snap.time_s) % 2**32, 0, *pwm, 0, 0, 0, 0)


def actuator_output_status(t: TelemetryInput) -> tuple[object, ...]:
    """ACTUATOR_OUTPUT_STATUS: rotor speeds Ω1..Ω4 in rad/s, ``active`` = 0b1111 (0 on paper plants)."""
    rotors = _rotors(t)
    values = [0.0] * 32
    if rotors is not None:
        values[:4] = [float(w) for w in rotors]
    return (time_usec(t.snap.time_s), 0 if rotors is None else 0xF, values)


@dataclass(frozen=True)
class Stream:
    """One telemetry stream.

    Attributes
    ----------
    name : str
        MAVLink message name.
    msg_id : int
        Message id.
    default_rate_hz : float
        Rate before any SET_MESSAGE_INTERVAL, Hz (clamped to the loop rate).
    values : callable
        :class:`TelemetryInput` → the message's field values, in its constructor's order;
        with ``each``, the field values of each message it sends now (a tuple of them,
        possibly empty).
    key : callable or None
        :class:`TelemetryInput` → everything ``values`` reads, or None. While the key is
        unchanged the message would be identical, so the bridge re-sends its packed
        payload instead of building and packing it again (HEARTBEAT, SYS_STATUS ... change
        rarely). ``tests/mavlink_bridge/test_telemetry.py``
        checks that inputs with equal keys build equal messages.
    each : bool
        The stream sends several messages per instant, or none (PID_TUNING: one per
        selected axis); ``values`` gives them all.
    """

    name: str
    msg_id: int
    default_rate_hz: float
    values: Callable[[TelemetryInput], tuple[object, ...]]
    key: Callable[[TelemetryInput], Hashable] | None = None
    each: bool = False

    @property
    def cls(self) -> type[mav.MAVLink_message]:
        """The pymavlink message class (:func:`mavlink_bridge.codec.message_class`)."""
        return message_class(self.msg_id)

    def rows(self, t: TelemetryInput) -> tuple[tuple[object, ...], ...]:
        """The field values of every message the stream sends for ``t``, in sending order."""
        return self.values(t) if self.each else (self.values(t),)  # type: ignore[return-value]

    def messages(self, t: TelemetryInput) -> list[mav.MAVLink_message]:
        """The message objects for ``t`` (:meth:`rows`)."""
        rows = self.rows(t)
        if not rows:
            return []
        cls = self.cls
        return [cls(*row) for row in rows]

    def build(self, t: TelemetryInput) -> mav.MAVLink_message:
        """The message object for ``t`` (a stream of one message per instant only; else :meth:`messages`)."""
        if self.each:
            raise TypeError(f"{self.name} sends several messages per instant: use messages()")
        return self.cls(*self.values(t))

    @property
    def description(self) -> str:
        """The builder's one-line summary, without the leading ``NAME:``."""
        line = (self.values.__doc__ or "").strip().splitlines()[0]
        return line.removeprefix(f"{self.name}: ")


#: Every stream, in the order they go out when due together (HEARTBEAT first).
STREAMS: tuple[Stream, ...] = (
    Stream("HEARTBEAT", mav.MAVLINK_MSG_ID_HEARTBEAT, 1.0, heartbeat, lambda t: (t.mode, t.state)),
    Stream("SYS_STATUS", mav.MAVLINK_MSG_ID_SYS_STATUS, 1.0, sys_status,
           lambda t: (t.state, _prearm_ok(t), t.snap.plant, t.sensors_lost)),
    Stream("BATTERY_STATUS", mav.MAVLINK_MSG_ID_BATTERY_STATUS, 1.0, battery_status, lambda t: ()),
    Stream("EXTENDED_SYS_STATE", mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2.0, extended_sys_state,
           lambda t: (t.state, t.mode, t.snap.plant)),
    Stream("HOME_POSITION", mav.MAVLINK_MSG_ID_HOME_POSITION, 0.5, home_position),
    Stream("ATTITUDE", mav.MAVLINK_MSG_ID_ATTITUDE, 50.0, attitude),
    Stream("ATTITUDE_QUATERNION", mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 50.0, attitude_quaternion),
    Stream("ATTITUDE_TARGET", mav.MAVLINK_MSG_ID_ATTITUDE_TARGET, 50.0, attitude_target),
    Stream("POSITION_TARGET_LOCAL_NED", mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 50.0,
           position_target_local_ned),
    Stream("POSITION_TARGET_GLOBAL_INT", mav.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, 1.0,
           position_target_global_int),
    Stream("NAMED_VALUE_INT", mav.MAVLINK_MSG_ID_NAMED_VALUE_INT, 10.0, setpoint_time),
    Stream("LOCAL_POSITION_NED", mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 30.0, local_position_ned),
    Stream("GLOBAL_POSITION_INT", mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 20.0, global_position_int),
    Stream("GPS_RAW_INT", mav.MAVLINK_MSG_ID_GPS_RAW_INT, 1.0, gps_raw_int),
    Stream("VFR_HUD", mav.MAVLINK_MSG_ID_VFR_HUD, 4.0, vfr_hud),
    Stream("SERVO_OUTPUT_RAW", mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 10.0, servo_output_raw),
    Stream("ACTUATOR_OUTPUT_STATUS", mav.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, 10.0, actuator_output_status),
    Stream("MISSION_CURRENT", mav.MAVLINK_MSG_ID_MISSION_CURRENT, 1.0, mission_current,
           lambda t: (t.snap.mission_current, t.snap.mission_reached, t.mission_total, t.mission_final,
                      t.mode)),
    Stream("PID_TUNING", MSG_ID_PID_TUNING, PID_TUNING_RATE_HZ, pid_tuning, each=True),
    Stream("HIGHRES_IMU", mav.MAVLINK_MSG_ID_HIGHRES_IMU, 50.0, highres_imu, each=True),
    Stream("ODOMETRY", mav.MAVLINK_MSG_ID_ODOMETRY, 30.0, odometry, each=True),
    Stream("ESTIMATOR_STATUS", mav.MAVLINK_MSG_ID_ESTIMATOR_STATUS, 2.0, estimator_status, each=True),
)
#: The streams by message id.
STREAMS_BY_ID: Mapping[int, Stream] = MappingProxyType({s.msg_id: s for s in STREAMS})


#: Messages whose floats go out as they are: an INT32 PARAM_VALUE carries its integer in a
#: float's bytes and may look like a NaN; a downloaded mission item echoes the uploaded one,
#: where NaN means "not given" (MAVSDK's unused params).
UNSANITIZED = frozenset({mav.MAVLINK_MSG_ID_PARAM_VALUE, mav.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                         mav.MAVLINK_MSG_ID_MISSION_ITEM})
#: The counters a :class:`StreamPacker` keeps (names as in :class:`~mavlink_bridge.stats.BridgeStats`).
PACKER_COUNTS: tuple[str, ...] = ("sent", "encode_errors", "nonfinite_sanitized")


class StreamPacker:
    """Packs messages once for every link (:class:`~mavlink_bridge.codec.Prepared`), counting.

    :meth:`streams` packs the due streams straight from their field values, and re-uses
    the last packed payload of a keyed stream whose key is unchanged (:attr:`Stream.key`).
    Every float is made sendable (NaN and ±inf → 0, beyond the float32 range → clamped;
    counted in ``nonfinite_sanitized``); a message that cannot be packed (an integer out
    of its wire range: a builder bug) is dropped, logged and counted in ``encode_errors``.
    ``sent`` counts the stream messages packed by :meth:`streams`.

    Parameters
    ----------
    sysid, compid : int
        Our MAVLink ids (the packer never frames: they only label its encoder).
    """

    def __init__(self, sysid: int, compid: int) -> None:
        self._enc = FrameEncoder(sysid, compid)
        self._cache: dict[int, tuple[Hashable, Prepared]] = {}
        #: Monotonic counts, by the names of :data:`PACKER_COUNTS`.
        self.counts: dict[str, int] = dict.fromkeys(PACKER_COUNTS, 0)

    def message(self, msg: mav.MAVLink_message) -> Prepared | None:
        """``msg`` packed (see the class docstring); None if it cannot be."""
        sanitize = msg.get_msgId() not in UNSANITIZED
        return self._guarded(msg.get_type(), self._pack_message, msg, sanitize)

    def streams(self, due: Iterable[int], inp: TelemetryInput) -> list[Prepared]:
        """The messages of the ``due`` streams (ids of :data:`STREAMS`) for ``inp``, in that order."""
        out: list[Prepared] = []
        cache = self._cache
        for msg_id in due:
            stream = STREAMS_BY_ID[msg_id]
            if stream.each:
                for row in stream.values(inp):
                    prepared = self._guarded(stream.name, self._pack_row, stream, row)
                    if prepared is not None:
                        out.append(prepared)
                continue
            key = None if stream.key is None else stream.key(inp)
            if key is not None:
                hit = cache.get(msg_id)
                if hit is not None and hit[0] == key:
                    out.append(hit[1])
                    continue
            prepared = self._guarded(stream.name, self._pack_stream, stream, inp)
            if prepared is not None:
                out.append(prepared)
                if key is not None and not prepared.sanitized:
                    cache[msg_id] = (key, prepared)
        self.counts["sent"] += len(out)
        return out

    def _pack_message(self, msg: mav.MAVLink_message, sanitize: bool) -> Prepared:
        return self._enc.prepare(msg, sanitize=sanitize)

    def _pack_stream(self, stream: Stream, inp: TelemetryInput) -> Prepared:
        return self._enc.prepare_fields(stream.cls, stream.values(inp))

    def _pack_row(self, stream: Stream, row: tuple[object, ...]) -> Prepared:
        return self._enc.prepare_fields(stream.cls, row)

    def _guarded(self, name: str, pack: Callable[..., Prepared], *args: object) -> Prepared | None:
        try:
            prepared = pack(*args)
        except Exception:  # struct.error, OverflowError...: a builder bug; drop the message, count, log
            logger.exception("cannot pack %s", name)
            self.counts["encode_errors"] += 1
            return None
        if prepared.sanitized:
            self.counts["nonfinite_sanitized"] += prepared.sanitized
        return prepared
