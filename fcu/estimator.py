"""The state estimator between the instruments and the laws: complementary filters.

With ``SIM_ESTIMATOR`` 1 the laws and the outer loop of the nonlinear plant read this
estimate instead of the exact state; the instruments are :mod:`plant.imu`'s. It is the
pair of complementary filters PX4 flew before EKF2 (``SYS_MC_EST_GROUP`` 0,
"position_estimator_inav, attitude_estimator_q"):
``attitude_estimator_q``'s attitude filter and ``position_estimator_inav``'s inertial
navigation, with their parameters' names (``ATT_*``, ``INAV_*``) and default gains. The
paper plants never use it: the paper's laws read the exact state.

Attitude (every tick, Δt the loop period; the plant's Euler rates are its body rates, eq 6,
so the filter integrates the gyroscope into the Euler angles directly)::

    ω      = gyro − b̂                                    (rad/s, 3 axes)
    f_g    = accel − R̂ᵀ â_c                              (the gravity part of the specific force)
    φ_a    = atan2(f_g,y, f_g,z),  θ_a = atan2(−f_g,x, √(f_g,y² + f_g,z²))
    e      = (φ_a − φ̂, θ_a − θ̂, wrap(ψ_m − ψ̂))           (ψ_m: the heading source's last sample)
    (φ̂, θ̂) += Δt (ω_xy + W_ACC e_xy),   ψ̂ += Δt (ω_z + W_MAG e_z)
    b̂      −= Δt W_GYRO_BIAS (e_x, e_y, e_z if W_MAG > 0 else 0),  |b̂_i| ≤ BIAS_MAX

``â_c`` is the inertial acceleration the position filter below estimated over the last
tick, ``Δv̂ / Δt`` (``ATT_ACC_COMP`` 1; 0 assumes no acceleration): a quadcopter's
accelerometer sees only the rotors' thrust and the drag, which point along the body z axis
however the vehicle is tilted, so without that compensation a held tilt would be pulled back
to level at the rate ``W_ACC``. Since ``Δv̂ / Δt = R̂ accel − g e_z + (GPS corrections)``,
the compensated tilt error is driven by the GPS position and velocity innovations: the
velocity-aided attitude of a GPS/INS (PX4's attitude_estimator_q differences its position
estimator's velocity in the same way; the raw GPS velocity's differences, 20 Hz, are too
noisy here: 0.077 m/s of noise makes 2 m/s² of acceleration noise). Yaw is the gyroscope's
integral corrected by the heading source (``ATT_W_MAG``; 0: gyroscope only, and the yaw
drifts with the gyroscope's bias). The rates the laws read are ``ω`` through a first-order
low-pass of cut-off ``IMU_GYRO_CUTOFF`` (0: none).

Position (every tick, per axis, INAV's ``inertial_filter_predict`` / ``_correct``)::

    a      = R̂ accel − g e_z − (0, 0, b̂_az)             (m/s², z up)
    p̂     += v̂ Δt + a Δt²/2,   v̂ += a Δt                 (predict)
    p̂     += w e_p Δt,         v̂ += w² e_p Δt            (position correction, e_p = p_m − p̂)
    v̂     += w_v e_v Δt                                   (GPS velocity correction, e_v = v_m − v̂)
    b̂_az  −= W_ACC_BIAS w² e_z Δt                          (vertical accelerometer bias)

with the barometer's last sample for z (``w = INAV_W_Z_BARO``; characteristic polynomial
``s³ + w s² + w² s + W_ACC_BIAS w²``, stable for ``W_ACC_BIAS < w``) and the GPS's for x, y
(``w = INAV_W_XY_GPS_P``, ``w_v = INAV_W_XY_GPS_V``). The GPS altitude is not used; the
horizontal accelerometer bias is not estimated.

The estimate starts at the vehicle's true state, biases 0 (an aligned start: EKF2 aligns on
the ground before it reports a solution). Everything is plain floats in
:class:`EstimatorState`; :func:`update` changes it in place (no object per tick) and reads
nothing else, so a flight is a deterministic function of the seed, the settings and the
commands. :class:`Navigation` ties an :class:`~plant.imu.Instruments` to a state and is
what the emulator and the offline rig call, one implementation for both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from math import cos, sin

from fcu.laws import AxisMeasurement
from fcu.vehicle import state_measurements
from plant.imu import G_MPS2, Instruments, RawSample, SensorSettings
from plant.state import QuadState

#: Largest gyroscope bias the filter estimates, rad/s (attitude_estimator_q's ATT_BIAS_MAX default).
BIAS_MAX_RADPS = 0.05
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class EstimatorGains:
    """The filters' gains (the module docstring's equations).

    Attributes
    ----------
    w_acc : float
        ``ATT_W_ACC``: weight of the accelerometer's tilt, 1/s.
    w_mag : float
        ``ATT_W_MAG``: weight of the heading source, 1/s (0: yaw from the gyroscope only).
    w_gyro_bias : float
        ``ATT_W_GYRO_BIAS``: gyroscope bias gain, 1/s².
    acc_comp : bool
        ``ATT_ACC_COMP``: subtract the GPS-derived acceleration from the accelerometer.
    gyro_cutoff_hz : float
        ``IMU_GYRO_CUTOFF``: low-pass cut-off of the rates the laws read, Hz (0: none).
    w_z_baro : float
        ``INAV_W_Z_BARO``: weight of the barometer, 1/s.
    w_acc_bias : float
        ``INAV_W_ACC_BIAS``: vertical accelerometer bias gain, 1/s.
    w_xy_gps_p : float
        ``INAV_W_XY_GPS_P``: weight of the GPS position, 1/s.
    w_xy_gps_v : float
        ``INAV_W_XY_GPS_V``: weight of the GPS velocity, 1/s.
    """

    w_acc: float = 0.2
    w_mag: float = 0.1
    w_gyro_bias: float = 0.1
    acc_comp: bool = True
    gyro_cutoff_hz: float = 40.0
    w_z_baro: float = 0.5
    w_acc_bias: float = 0.05
    w_xy_gps_p: float = 1.0
    w_xy_gps_v: float = 2.0


@dataclass(slots=True)
class EstimatorState:
    """The estimate (paper frame: x forward, y left, z up; rad, m, s) and the filters' memory."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    #: The rates the laws read (filtered ``gyro − b̂``), rad/s.
    roll_rate_radps: float = 0.0
    pitch_rate_radps: float = 0.0
    yaw_rate_radps: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    vz_mps: float = 0.0
    #: Gyroscope bias estimate, rad/s.
    bias_p: float = 0.0
    bias_q: float = 0.0
    bias_r: float = 0.0
    #: Vertical accelerometer bias estimate, m/s².
    bias_az: float = 0.0
    #: The inertial acceleration â_c of the last tick (the velocity estimate's rate of change), m/s².
    acc_x: float = 0.0
    acc_y: float = 0.0
    acc_z: float = 0.0
    #: Last innovations (measurement − estimate): tilt (rad), heading (rad), baro (m), GPS x, y (m)
    #: and GPS horizontal velocity (m/s); the norm for the horizontal ones.
    innov_tilt_rad: float = 0.0
    innov_heading_rad: float = 0.0
    innov_baro_m: float = 0.0
    innov_gps_m: float = 0.0
    innov_gps_v_mps: float = 0.0


def aligned(s: QuadState) -> EstimatorState:
    """An estimate equal to the true state ``s`` (biases 0): the aligned start."""
    return EstimatorState(s.roll_rad, s.pitch_rad, s.yaw_rad, s.roll_rate_radps, s.pitch_rate_radps,
                          s.yaw_rate_radps, s.x_m, s.y_m, s.z_m, s.vx_mps, s.vy_mps, s.vz_mps)


def update(e: EstimatorState, raw: RawSample, dt: float, gains: EstimatorGains) -> None:
    """Advance the estimate ``e`` by one tick of ``dt`` s with the readings ``raw`` (module docstring)."""
    roll, pitch, yaw = e.roll_rad, e.pitch_rad, e.yaw_rad
    # R̂ (eq 4, plant.rotation) once for both directions.
    cf, sf, ct, st, cp, sp = cos(roll), sin(roll), cos(pitch), sin(pitch), cos(yaw), sin(yaw)
    r00, r01, r02 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    r10, r11, r12 = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    r20, r21, r22 = -st, ct * sf, ct * cf
    fx, fy, fz = raw.accel
    if gains.acc_comp:
        ax, ay, az = e.acc_x, e.acc_y, e.acc_z
        gx = fx - (r00 * ax + r10 * ay + r20 * az)
        gy = fy - (r01 * ax + r11 * ay + r21 * az)
        gz = fz - (r02 * ax + r12 * ay + r22 * az)
    else:
        gx, gy, gz = fx, fy, fz
    e_roll = math.atan2(gy, gz) - roll
    e_roll = (e_roll + math.pi) % _TWO_PI - math.pi
    e_pitch = math.atan2(-gx, math.hypot(gy, gz)) - pitch
    e_yaw = (raw.heading_rad - yaw + math.pi) % _TWO_PI - math.pi
    e.innov_tilt_rad = math.hypot(e_roll, e_pitch)
    e.innov_heading_rad = e_yaw
    wa, wm, wb = gains.w_acc, gains.w_mag, gains.w_gyro_bias * dt
    p, q, r = raw.gyro
    p -= e.bias_p
    q -= e.bias_q
    r -= e.bias_r
    e.roll_rad = roll + dt * (p + wa * e_roll)
    e.pitch_rad = pitch + dt * (q + wa * e_pitch)
    e.yaw_rad = yaw + dt * (r + wm * e_yaw)
    e.bias_p = min(BIAS_MAX_RADPS, max(-BIAS_MAX_RADPS, e.bias_p - wb * e_roll))
    e.bias_q = min(BIAS_MAX_RADPS, max(-BIAS_MAX_RADPS, e.bias_q - wb * e_pitch))
    if wm > 0.0:
        e.bias_r = min(BIAS_MAX_RADPS, max(-BIAS_MAX_RADPS, e.bias_r - wb * e_yaw))
    fc = gains.gyro_cutoff_hz
    if fc > 0.0:
        alpha = dt / (dt + 1.0 / (_TWO_PI * fc))
        e.roll_rate_radps += alpha * (p - e.roll_rate_radps)
        e.pitch_rate_radps += alpha * (q - e.pitch_rate_radps)
        e.yaw_rate_radps += alpha * (r - e.yaw_rate_radps)
    else:
        e.roll_rate_radps, e.pitch_rate_radps, e.yaw_rate_radps = p, q, r
    # Inertial navigation, with the attitude of the start of the tick.
    ax = r00 * fx + r01 * fy + r02 * fz
    ay = r10 * fx + r11 * fy + r12 * fz
    az = r20 * fx + r21 * fy + r22 * fz - G_MPS2 - e.bias_az
    half = 0.5 * dt * dt
    w = gains.w_z_baro
    ez = raw.baro_m - e.z_m
    e.innov_baro_m = ez
    vz0 = e.vz_mps
    e.z_m += e.vz_mps * dt + az * half + w * ez * dt
    e.vz_mps += az * dt + w * w * ez * dt
    e.bias_az -= gains.w_acc_bias * w * w * ez * dt
    w, wv = gains.w_xy_gps_p, gains.w_xy_gps_v
    ex, ey = raw.gps_pos[0] - e.x_m, raw.gps_pos[1] - e.y_m
    e.innov_gps_m = math.hypot(ex, ey)
    e.x_m += e.vx_mps * dt + ax * half + w * ex * dt
    e.y_m += e.vy_mps * dt + ay * half + w * ey * dt
    vx, vy = e.vx_mps, e.vy_mps
    gvx, gvy = raw.gps_vel[0], raw.gps_vel[1]
    evx, evy = gvx - vx, gvy - vy
    e.innov_gps_v_mps = math.hypot(evx, evy)
    e.vx_mps += ax * dt + (w * w * ex + wv * evx) * dt
    e.vy_mps += ay * dt + (w * w * ey + wv * evy) * dt
    # â_c for the next tick: the velocity estimate's rate of change (the GPS-aided acceleration).
    e.acc_x, e.acc_y, e.acc_z = (e.vx_mps - vx) / dt, (e.vy_mps - vy) / dt, (e.vz_mps - vz0) / dt


#: Innovation gates in standard deviations, EKF2's defaults: ``EKF2_GPS_V_GATE``,
#: ``EKF2_GPS_P_GATE``, ``EKF2_BARO_GATE``, ``EKF2_MAG_GATE``.
GATES_SD = (5.0, 5.0, 5.0, 3.0)


def innovation_ratios(e: EstimatorState, sensors: SensorSettings) -> tuple[float, float, float, float]:
    """ESTIMATOR_STATUS's innovation test ratios of the last innovations: GPS velocity, GPS
    horizontal position, barometric altitude and heading, each ``(innovation / (gate σ))²``
    with σ the instrument's noise and the gate :data:`GATES_SD` (EKF2's form, the innovation's
    variance taken as the measurement's; 1 or more would be rejected there); 0 for an exact
    instrument (σ 0)."""
    def ratio(innov: float, gate: float, sd: float) -> float:
        return (innov / (gate * sd)) ** 2 if sd > 0.0 else 0.0
    gv, gp, gb, gm = GATES_SD
    return (ratio(e.innov_gps_v_mps, gv, sensors.gps_vel_noise_mps),
            ratio(e.innov_gps_m, gp, sensors.gps_noise_m), ratio(e.innov_baro_m, gb, sensors.baro_noise_m),
            ratio(e.innov_heading_rad, gm, sensors.mag_noise_rad))


def kinematics(e: EstimatorState) -> QuadState:
    """The estimate as a :class:`~plant.state.QuadState` for the outer loop (rotor speeds 0)."""
    return QuadState(x_m=e.x_m, y_m=e.y_m, z_m=e.z_m, vx_mps=e.vx_mps, vy_mps=e.vy_mps, vz_mps=e.vz_mps,
                     roll_rad=e.roll_rad, pitch_rad=e.pitch_rad, yaw_rad=e.yaw_rad,
                     roll_rate_radps=e.roll_rate_radps, pitch_rate_radps=e.pitch_rate_radps,
                     yaw_rate_radps=e.yaw_rate_radps)


@dataclass(frozen=True)
class NavigationSettings:
    """The instruments' settings and the filters' gains (from :func:`navigation_settings`)."""

    sensors: SensorSettings = field(default_factory=SensorSettings)
    gains: EstimatorGains = field(default_factory=EstimatorGains)


def navigation_settings(get: Callable[[str], float]) -> NavigationSettings | None:
    """The parameters' sensors and estimator, or None with ``SIM_ESTIMATOR`` 0 (the exact state)."""
    if not int(get("SIM_ESTIMATOR")):
        return None
    f = lambda name: float(get(name))  # noqa: E731
    sensors = SensorSettings(f("SIM_GYRO_NOISE"), f("SIM_GYRO_RW"), f("SIM_ACC_NOISE"), f("SIM_ACC_RW"),
                             f("SIM_BARO_NOISE"), f("SIM_BARO_RW"), f("SIM_BARO_RATE"), f("SIM_GPS_NOISE"),
                             f("SIM_GPS_V_NOISE"), f("SIM_GPS_RW"), f("SIM_GPS_RATE"), f("SIM_MAG_NOISE"))
    gains = EstimatorGains(f("ATT_W_ACC"), f("ATT_W_MAG"), f("ATT_W_GYRO_BIAS"),
                           bool(int(get("ATT_ACC_COMP"))), f("IMU_GYRO_CUTOFF"), f("INAV_W_Z_BARO"),
                           f("INAV_W_ACC_BIAS"), f("INAV_W_XY_GPS_P"), f("INAV_W_XY_GPS_V"))
    return NavigationSettings(sensors, gains)


class Navigation:
    """Instruments and estimator of one vehicle: each tick, sample the truth, estimate, and
    give the laws the estimate (see the module docstring).

    Parameters
    ----------
    settings : NavigationSettings
        Instruments and gains; :meth:`configure` changes them in flight.
    dt : float
        Loop period, s.
    seed : int
        Seed of the instruments (``fcu --seed``).
    """

    def __init__(self, settings: NavigationSettings, dt: float, seed: int) -> None:
        self.instruments = Instruments(settings.sensors, dt, seed)
        self.gains = settings.gains
        self.settings = settings
        self.dt = dt
        self.state: EstimatorState | None = None
        #: Called with the readings and the tick's index before the estimator reads them
        #: (sensor faults act here), or None.
        self.on_raw: Callable[[RawSample, int], object] | None = None
        self._k = 0
        self._kin: QuadState | None = None

    def configure(self, settings: NavigationSettings) -> None:
        """New settings from the next tick on (biases, streams and the estimate carry on)."""
        self.settings = settings
        self.instruments.settings = settings.sensors
        self.gains = settings.gains

    def realign(self) -> None:
        """Start the estimate again at the next read, aligned on the vehicle's state then (after a
        reset of the vehicle: its velocity jumped, which the accelerometer must not read)."""
        self.state = None
        self.instruments.restart()

    @property
    def raw(self) -> RawSample | None:
        """The last tick's readings (None before the first)."""
        return self.instruments.raw

    def read(self, truth: QuadState) -> dict[str, AxisMeasurement]:
        """Sample the instruments at the true state ``truth``, update the estimate, and return
        what the laws read of it."""
        raw = self.instruments.sample(truth)
        if self.on_raw is not None:
            self.on_raw(raw, self._k)
        self._k += 1
        self._kin = None
        e = self.state
        if e is None:
            e = self.state = aligned(truth)
        update(e, raw, self.dt, self.gains)
        return state_measurements(e)

    def kinematics(self) -> QuadState:
        """The estimate for the outer loop (:func:`kinematics`; built once a tick)."""
        kin = self._kin
        if kin is None:
            e = self.state
            if e is None:
                raise RuntimeError("no estimate before the first read")
            kin = self._kin = kinematics(e)
        return kin
