"""The quadcopter's instruments: gyroscope, accelerometer, barometer, GPS and a heading source.

Each instrument samples the true state of the nonlinear plant (:class:`plant.state.QuadState`)
at its own rate and adds white Gaussian noise and, except the heading source, a bias that
drifts as a random walk:

====================  ==========================  ===================  ======================
instrument            measures (paper frame)      sampled              bias
====================  ==========================  ===================  ======================
gyroscope             body rates (Euler rates)    every tick           random walk, 3 axes
accelerometer         specific force, body frame  every tick           random walk, 3 axes
barometer             altitude z, m               ``baro_rate_hz``     random walk
GPS                   x, y (m); ẋ, ẏ, ż (m/s)     ``gps_rate_hz``      random walk on x, y
heading source        yaw ψ, rad                  :data:`MAG_RATE_HZ`  none
====================  ==========================  ===================  ======================

Models, for a sample k of period Δt (the loop period for the IMU, the sample period of the
others; ``n`` a standard normal drawn for each sample and component):

* measurement ``m_k = truth_k + b_k + σ n``;
* bias ``b_{k+1} = b_k + σ_rw √Δt n`` (starts at 0; its standard deviation after a time
  t is ``σ_rw √t``).

The specific force is what an accelerometer reads: ``f_B = Rᵀ (a_E + g e_z)`` with R the
body-to-inertial rotation of eq 4 (Z-Y-X Euler angles), ``a_E`` the inertial
acceleration over the last period, ``(v_k − v_{k−1}) / Δt`` (so the ground's reaction, the
drag and the wind are in it), and ``e_z`` up: in a level hover it reads ``(0, 0, g)``. The
gyroscope reads the Euler rates, which the plant uses as the body rates (the paper's eq 6).
The heading source stands for the magnetometer: it reads the yaw directly.

Sample rates are whole numbers of loop periods: the nearest one to ``1 / (rate Δt)``, at
least 1; a sensor samples on the ticks ``k`` with ``k mod n = 0``. Between samples the last
one is held (``*_new`` says which sensors sampled this tick).

Random numbers: one :class:`numpy.random.Generator` per instrument, seeded by
``[seed, stream]`` with a stream number of each instrument's own (:data:`STREAMS`; the
measurement noise of :mod:`fcu.sensors` uses the bare seed and the wind
:mod:`plant.wind` its own), drawn in blocks: the sequences do not depend on the other
instruments, on the settings' values or on the others' streams.

Defaults (:class:`SensorSettings`): the noise levels of PX4's SIH simulator (the median of
its three per-axis figures for the IMU; its barometer and horizontal GPS figures), which
takes them from Bulka and Nahon, "Autonomous fixed-wing aerobatics: from theory to flight",
ICRA 2018; SIH's rates (baro and GPS 20 Hz, magnetometer 50 Hz). SIH models no bias; the
random walks' defaults are ours, of the order of a consumer MEMS IMU's bias instability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant.rotation import to_body
from plant.state import QuadState

#: Standard gravity used for the specific force, m/s² (the airframe's g is the same value).
G_MPS2 = 9.81
#: The heading source's sample rate, Hz (PX4's SIH publishes its magnetometer at 50 Hz).
MAG_RATE_HZ = 50.0
#: Stream numbers of the instruments' generators (``default_rng([seed, stream])``).
STREAMS = {"gyro": 101, "accel": 102, "baro": 103, "gps": 104, "mag": 105}
#: Samples of normals drawn at a time per instrument.
BLOCK_SAMPLES = 512


@dataclass(frozen=True)
class SensorSettings:
    """Noise, bias drift and rates of the instruments (all ≥ 0; a noise of 0 is exact).

    Attributes
    ----------
    gyro_noise_radps : float
        Gyroscope white noise, standard deviation of a sample, rad/s.
    gyro_rw_radps_rts : float
        Gyroscope bias random walk, rad/s/√s.
    accel_noise_mps2 : float
        Accelerometer white noise, m/s².
    accel_rw_mps2_rts : float
        Accelerometer bias random walk, m/s²/√s.
    baro_noise_m : float
        Barometric altitude noise, m.
    baro_rw_m_rts : float
        Barometric altitude bias random walk, m/√s.
    baro_rate_hz : float
        Barometer sample rate, Hz (> 0).
    gps_noise_m : float
        GPS horizontal position noise, m.
    gps_vel_noise_mps : float
        GPS velocity noise, m/s.
    gps_rw_m_rts : float
        GPS horizontal position bias random walk, m/√s.
    gps_rate_hz : float
        GPS sample rate, Hz (> 0).
    mag_noise_rad : float
        Heading noise, rad.
    """

    gyro_noise_radps: float = 0.07
    gyro_rw_radps_rts: float = 1e-3
    accel_noise_mps2: float = 1.4
    accel_rw_mps2_rts: float = 3e-3
    baro_noise_m: float = 0.14
    baro_rw_m_rts: float = 0.01
    baro_rate_hz: float = 20.0
    gps_noise_m: float = 0.2
    gps_vel_noise_mps: float = 0.077
    gps_rw_m_rts: float = 0.02
    gps_rate_hz: float = 20.0
    mag_noise_rad: float = 0.05

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"sensor setting {name} must be a finite number >= 0, got {value!r}")
        if self.baro_rate_hz <= 0.0 or self.gps_rate_hz <= 0.0:
            raise ValueError("sensor sample rates must be > 0 Hz")


def ticks_per_sample(rate_hz: float, dt: float) -> int:
    """The whole number of loop periods ``dt`` (s) between samples at ``rate_hz``: the nearest, ≥ 1."""
    return max(1, round(1.0 / (rate_hz * dt)))


class RawSample:
    """The instruments' readings at one tick (paper frame; mutable: the faults may alter them).

    Attributes
    ----------
    gyro : list of 3 float
        Body rates p, q, r, rad/s.
    accel : list of 3 float
        Specific force in the body frame (x forward, y left, z up), m/s².
    baro_m : float
        Barometric altitude (z up), m; the last sample.
    gps_pos : list of 2 float
        GPS x, y, m; the last sample.
    gps_vel : list of 3 float
        GPS ẋ, ẏ, ż, m/s; the last sample.
    heading_rad : float
        Heading ψ, rad; the last sample.
    baro_new, gps_new, mag_new : bool
        That sensor sampled this tick.
    """

    __slots__ = ("accel", "baro_m", "baro_new", "gps_new", "gps_pos", "gps_vel", "gyro", "heading_rad",
                 "mag_new")

    def __init__(self, s: QuadState) -> None:
        self.gyro = [s.roll_rate_radps, s.pitch_rate_radps, s.yaw_rate_radps]
        self.accel = list(specific_force(s, 0.0, 0.0, 0.0))
        self.baro_m = s.z_m
        self.gps_pos = [s.x_m, s.y_m]
        self.gps_vel = [s.vx_mps, s.vy_mps, s.vz_mps]
        self.heading_rad = s.yaw_rad
        self.baro_new = self.gps_new = self.mag_new = False


def specific_force(s: QuadState, ax: float, ay: float, az: float) -> tuple[float, float, float]:
    """``f_B = Rᵀ (a + g e_z)`` (m/s², body frame) at the attitude of ``s`` for the inertial
    acceleration ``(ax, ay, az)`` (m/s², z up)."""
    return to_body(s.roll_rad, s.pitch_rad, s.yaw_rad, ax, ay, az + G_MPS2)


class _Normals:
    """Standard normals of one instrument's generator, ``per`` a sample, drawn in blocks."""

    __slots__ = ("_block", "_i", "_per", "_rng")

    def __init__(self, seed: int, stream: int, per: int) -> None:
        import numpy as np  # here: the instruments are made at run time, never on an import path

        self._rng = np.random.default_rng([seed, stream])
        self._per = per
        self._block: list[float] = []
        self._i = 0

    def take(self) -> tuple[list[float], int]:
        """The block and the index of this sample's first normal."""
        i = self._i
        if i >= len(self._block):
            self._block = self._rng.standard_normal(self._per * BLOCK_SAMPLES).tolist()
            i = 0
        self._i = i + self._per
        return self._block, i


class Instruments:
    """The instruments of one vehicle (see the module docstring), sampled once a tick.

    Parameters
    ----------
    settings : SensorSettings
        Noise, drift and rates; :attr:`settings` may be replaced between ticks (the biases,
        the streams and the sample clocks carry on).
    dt : float
        Loop period, s (> 0).
    seed : int
        Seed of the instruments' streams (≥ 0).
    """

    def __init__(self, settings: SensorSettings, dt: float, seed: int) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"loop period must be > 0 s, got {dt!r}")
        self.dt = dt
        self.settings = settings
        self._gyro_n = _Normals(seed, STREAMS["gyro"], 6)
        self._accel_n = _Normals(seed, STREAMS["accel"], 6)
        self._baro_n = _Normals(seed, STREAMS["baro"], 2)
        self._gps_n = _Normals(seed, STREAMS["gps"], 7)
        self._mag_n = _Normals(seed, STREAMS["mag"], 1)
        #: Biases: gyro (rad/s), accel (m/s²), baro (m), GPS x, y (m).
        self.gyro_bias = [0.0, 0.0, 0.0]
        self.accel_bias = [0.0, 0.0, 0.0]
        self.baro_bias_m = 0.0
        self.gps_bias_m = [0.0, 0.0]
        self._k = 0
        self._prev: QuadState | None = None
        self.raw: RawSample | None = None

    @property
    def settings(self) -> SensorSettings:
        """Noise, drift and rates (settable between ticks)."""
        return self._settings

    @settings.setter
    def settings(self, settings: SensorSettings) -> None:
        self._settings = settings
        dt = self.dt
        self._n_baro = ticks_per_sample(settings.baro_rate_hz, dt)
        self._n_gps = ticks_per_sample(settings.gps_rate_hz, dt)
        self._n_mag = ticks_per_sample(MAG_RATE_HZ, dt)
        self._rdt = math.sqrt(dt)

    def restart(self) -> None:
        """The next sample has no previous state: its acceleration is 0 (after a reset of the
        vehicle). Biases, streams and sample clocks carry on."""
        self._prev = None

    def sample(self, s: QuadState) -> RawSample:
        """The readings of this tick for the true state ``s`` (the tick counter advances)."""
        cfg, dt, k = self._settings, self.dt, self._k
        self._k = k + 1
        prev = self._prev
        self._prev = s
        raw = self.raw
        if raw is None:
            raw = self.raw = RawSample(s)
        if prev is None:
            ax = ay = az = 0.0
        else:
            ax = (s.vx_mps - prev.vx_mps) / dt
            ay = (s.vy_mps - prev.vy_mps) / dt
            az = (s.vz_mps - prev.vz_mps) / dt
        rdt = self._rdt
        n, i = self._gyro_n.take()
        b, sd, rw = self.gyro_bias, cfg.gyro_noise_radps, cfg.gyro_rw_radps_rts * rdt
        g = raw.gyro
        g[0] = s.roll_rate_radps + b[0] + sd * n[i]
        g[1] = s.pitch_rate_radps + b[1] + sd * n[i + 1]
        g[2] = s.yaw_rate_radps + b[2] + sd * n[i + 2]
        b[0] += rw * n[i + 3]
        b[1] += rw * n[i + 4]
        b[2] += rw * n[i + 5]
        fx, fy, fz = specific_force(s, ax, ay, az)
        n, i = self._accel_n.take()
        b, sd, rw = self.accel_bias, cfg.accel_noise_mps2, cfg.accel_rw_mps2_rts * rdt
        a = raw.accel
        a[0] = fx + b[0] + sd * n[i]
        a[1] = fy + b[1] + sd * n[i + 1]
        a[2] = fz + b[2] + sd * n[i + 2]
        b[0] += rw * n[i + 3]
        b[1] += rw * n[i + 4]
        b[2] += rw * n[i + 5]
        nb = self._n_baro
        raw.baro_new = k % nb == 0
        if raw.baro_new:
            n, i = self._baro_n.take()
            raw.baro_m = s.z_m + self.baro_bias_m + cfg.baro_noise_m * n[i]
            self.baro_bias_m += cfg.baro_rw_m_rts * math.sqrt(nb * dt) * n[i + 1]
        ng = self._n_gps
        raw.gps_new = k % ng == 0
        if raw.gps_new:
            n, i = self._gps_n.take()
            gb, sp, sv = self.gps_bias_m, cfg.gps_noise_m, cfg.gps_vel_noise_mps
            raw.gps_pos[0] = s.x_m + gb[0] + sp * n[i]
            raw.gps_pos[1] = s.y_m + gb[1] + sp * n[i + 1]
            v = raw.gps_vel
            v[0] = s.vx_mps + sv * n[i + 2]
            v[1] = s.vy_mps + sv * n[i + 3]
            v[2] = s.vz_mps + sv * n[i + 4]
            rw = cfg.gps_rw_m_rts * math.sqrt(ng * dt)
            gb[0] += rw * n[i + 5]
            gb[1] += rw * n[i + 6]
        raw.mag_new = k % self._n_mag == 0
        if raw.mag_new:
            n, i = self._mag_n.take()
            raw.heading_rad = s.yaw_rad + cfg.mag_noise_rad * n[i]
        return raw
