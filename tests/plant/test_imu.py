"""The instruments' statistics: white noise of the stated variance, random-walk biases growing
as σ_rw √t, the sample rates, the specific force, and streams of their own."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant.imu import (
    G_MPS2,
    MAG_RATE_HZ,
    Instruments,
    SensorSettings,
    specific_force,
    ticks_per_sample,
)
from plant.rotation import to_body, to_inertial
from plant.state import QuadState

DT = 1e-3
HOVER = QuadState(x_m=1.0, y_m=-2.0, z_m=10.0)
NO_DRIFT = dict(gyro_rw_radps_rts=0.0, accel_rw_mps2_rts=0.0, baro_rw_m_rts=0.0, gps_rw_m_rts=0.0)


def _record(settings: SensorSettings, n: int, seed: int = 1, s: QuadState = HOVER) -> dict[str, np.ndarray]:
    inst = Instruments(settings, DT, seed)
    rows: dict[str, list[object]] = {k: [] for k in ("gyro", "accel", "baro", "gps", "vel", "mag", "new")}
    for _ in range(n):
        raw = inst.sample(s)
        rows["gyro"].append(list(raw.gyro))
        rows["accel"].append(list(raw.accel))
        rows["baro"].append(raw.baro_m)
        rows["gps"].append(list(raw.gps_pos))
        rows["vel"].append(list(raw.gps_vel))
        rows["mag"].append(raw.heading_rad)
        rows["new"].append((raw.baro_new, raw.gps_new, raw.mag_new))
    return {k: np.array(v, dtype=float) for k, v in rows.items()}


def test_white_noise_has_the_stated_standard_deviation() -> None:
    """20 000 IMU samples: the sample standard deviation within 3 % (its own standard error is
    0.5 %); the mean within 4 standard errors of the truth."""
    cfg = SensorSettings(**NO_DRIFT)
    n = 20_000
    r = _record(cfg, n)
    for key, sd, truth in (("gyro", cfg.gyro_noise_radps, (0.0, 0.0, 0.0)),
                           ("accel", cfg.accel_noise_mps2, (0.0, 0.0, G_MPS2))):
        x = r[key]
        assert np.allclose(x.std(axis=0), sd, rtol=0.03), key
        assert np.all(np.abs(x.mean(axis=0) - truth) < 4 * sd / math.sqrt(n)), key
    baro = r["baro"][r["new"][:, 0] == 1]
    assert len(baro) == n // ticks_per_sample(cfg.baro_rate_hz, DT)
    assert abs(baro.std() / cfg.baro_noise_m - 1) < 0.1  # 1000 samples: standard error 2.2 %
    gps = r["gps"][r["new"][:, 1] == 1]
    assert np.allclose(gps.std(axis=0), cfg.gps_noise_m, rtol=0.1)
    vel = r["vel"][r["new"][:, 1] == 1]
    assert np.allclose(vel.std(axis=0), cfg.gps_vel_noise_mps, rtol=0.1)
    mag = r["mag"][r["new"][:, 2] == 1]
    assert abs(mag.std() / cfg.mag_noise_rad - 1) < 0.1


def test_biases_walk_as_sigma_sqrt_t() -> None:
    """250 seeds, 4 s each: the gyroscope's bias spread grows as σ_rw √t (within 15 %, the
    standard error of a standard deviation of 250 draws being 4.5 %), and the baro's too."""
    cfg = SensorSettings(gyro_noise_radps=0.0, accel_noise_mps2=0.0, baro_noise_m=0.0, gyro_rw_radps_rts=0.01,
                         baro_rw_m_rts=0.05)
    times, seeds = (1.0, 4.0), range(250)
    biases: dict[float, list[list[float]]] = {t: [] for t in times}
    baros: dict[float, list[float]] = {t: [] for t in times}
    for seed in seeds:
        inst = Instruments(cfg, DT, seed)
        for k in range(1, int(times[-1] / DT) + 1):
            inst.sample(HOVER)
            if k in (round(t / DT) for t in times):
                biases[k * DT].append(list(inst.gyro_bias))
                baros[k * DT].append(inst.baro_bias_m)
    for t in times:
        b = np.array(biases[round(t / DT) * DT])
        assert np.allclose(b.std(axis=0), cfg.gyro_rw_radps_rts * math.sqrt(t), rtol=0.15), t
        assert abs(np.std(baros[round(t / DT) * DT]) / (cfg.baro_rw_m_rts * math.sqrt(t)) - 1) < 0.15, t


def test_sample_rates_are_whole_periods() -> None:
    cfg = SensorSettings(baro_rate_hz=20.0, gps_rate_hz=8.0)
    r = _record(cfg, 1000)
    new = r["new"]
    assert new[:, 0].sum() == 20 and new[:, 1].sum() == 8 and new[:, 2].sum() == MAG_RATE_HZ
    assert np.flatnonzero(new[:, 1])[:2].tolist() == [0, 125]
    # Between samples the last one is held.
    assert np.all(r["baro"][1:50] == r["baro"][0]) and r["baro"][50] != r["baro"][0]
    assert ticks_per_sample(3000.0, DT) == 1 and ticks_per_sample(30.0, DT) == 33


def test_specific_force_and_rotations() -> None:
    level = specific_force(QuadState(), 0.0, 0.0, 0.0)
    assert level == (0.0, 0.0, G_MPS2)
    tilted = QuadState(roll_rad=0.3, pitch_rad=-0.2, yaw_rad=1.1)
    # A thrust of T along body z: the inertial acceleration R (0, 0, T) − g e_z is read back as (0, 0, T).
    ax, ay, az = to_inertial(0.3, -0.2, 1.1, 0.0, 0.0, 12.0)
    assert np.allclose(specific_force(tilted, ax, ay, az - G_MPS2), (0.0, 0.0, 12.0))
    v = (0.4, -1.3, 2.2)
    assert np.allclose(to_inertial(0.3, -0.2, 1.1, *to_body(0.3, -0.2, 1.1, *v)), v)
    # Gravity alone, read at a roll φ: (0, g sin φ, g cos φ).
    assert np.allclose(to_body(0.3, 0.0, 0.0, 0.0, 0.0, G_MPS2), (0.0, G_MPS2 * math.sin(0.3),
                                                                  G_MPS2 * math.cos(0.3)))


def test_the_accelerometer_reads_the_acceleration_over_the_last_period() -> None:
    inst = Instruments(SensorSettings(accel_noise_mps2=0.0, accel_rw_mps2_rts=0.0), DT, 0)
    inst.sample(QuadState(vz_mps=0.0))
    raw = inst.sample(QuadState(vx_mps=0.002, vz_mps=-0.001))
    assert np.allclose(raw.accel, (2.0, 0.0, G_MPS2 - 1.0))


def test_same_seed_same_readings_and_streams_of_their_own() -> None:
    cfg = SensorSettings()
    a, b = _record(cfg, 300, seed=7), _record(cfg, 300, seed=7)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    c = _record(cfg, 300, seed=8)
    assert not np.array_equal(a["gyro"], c["gyro"])
    # A silent gyroscope leaves the accelerometer's sequence as it was.
    quiet = _record(SensorSettings(gyro_noise_radps=0.0, gyro_rw_radps_rts=0.0), 300, seed=7)
    assert np.array_equal(quiet["accel"], a["accel"]) and np.all(quiet["gyro"] == 0.0)


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="gyro_noise_radps"):
        SensorSettings(gyro_noise_radps=-1.0)
    with pytest.raises(ValueError, match="rates"):
        SensorSettings(gps_rate_hz=0.0)
    with pytest.raises(ValueError, match="loop period"):
        Instruments(SensorSettings(), 0.0, 0)
