"""Seeded measurement noise (fcu.sensors, ``--seed``, ``SIM_NOISE_*``)."""

from __future__ import annotations

import dataclasses
import math
import statistics

import pytest

from fcu.emulator import Emulator, ScriptedCommand
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.laws import AxisMeasurement
from fcu.loop import LoopConfig
from fcu.modes import FlightMode
from fcu.paramvalues import ParamValues
from fcu.sensors import NoisySensors, SensorNoise
from plant.airframe import load_airframe
from plant.errors import ConfigError

SCRIPT = (ScriptedCommand(0.0, lambda fw: fw.arm()),
          ScriptedCommand(0.0, lambda fw: fw.set_attitude_target(0.2, 0.0, 0.0)),
          ScriptedCommand(0.0, lambda fw: fw.set_mode(FlightMode.OFFBOARD)))


def _trajectory(seed: int, n: int = 300, **noise: float) -> list[tuple[float, ...]]:
    gs = load_gain_set("paper")
    values = ParamValues.from_gains(dataclasses.replace(gs, prefilter=True), load_airframe())
    values = values.with_values(noise)
    emu = Emulator(Firmware(values, "paper"), LoopConfig(speedup=None), script=SCRIPT, seed=seed)
    out = []
    for _ in range(n):
        emu.firmware.set_attitude_target(0.2, 0.0, 0.0)
        s = emu.step()
        out.append((s.roll_rad, s.pitch_rad, *s.u))
    return out


def test_noise_is_off_by_default_so_the_seed_changes_nothing() -> None:
    assert _trajectory(1) == _trajectory(2)


def test_same_seed_same_trajectory_other_seed_another() -> None:
    noisy = {"SIM_NOISE_ANG": 0.01, "SIM_NOISE_RATE": 0.05}
    a, b, c = _trajectory(7, **noisy), _trajectory(7, **noisy), _trajectory(8, **noisy)
    assert a == b and a != c
    assert a != _trajectory(7)  # the noise reaches the laws


def test_readings_have_the_configured_spread_and_paper_state_stays_exact() -> None:
    sensors = NoisySensors(3, state_is_output_and_rate=False)
    truth = {axis: AxisMeasurement(1.0, (0.5, 0.25, 0.125), 2.0) for axis in ("roll", "pitch", "yaw", "z")}
    noise = SensorNoise(angle_rad=0.01, rate_radps=0.1, z_m=0.2, vz_mps=0.3)
    reads = [sensors.read(truth, noise) for _ in range(4000)]
    for axis, (s_y, s_r) in {"roll": (0.01, 0.1), "yaw": (0.01, 0.1), "z": (0.2, 0.3)}.items():
        ys = [r[axis].y for r in reads]
        rates = [r[axis].rate for r in reads]
        assert statistics.fmean(ys) == pytest.approx(1.0, abs=4 * s_y / math.sqrt(len(ys)))
        assert statistics.stdev(ys) == pytest.approx(s_y, rel=0.06)
        assert statistics.stdev(rates) == pytest.approx(s_r, rel=0.06)
        assert all(r[axis].x == (0.5, 0.25, 0.125) for r in reads[:10])


def test_nonlinear_state_carries_the_noisy_output_and_rate() -> None:
    sensors = NoisySensors(0, state_is_output_and_rate=True)
    truth = {axis: AxisMeasurement(1.0, (1.0, 2.0), 2.0) for axis in ("roll", "pitch", "yaw", "z")}
    m = sensors.read(truth, SensorNoise(0.01, 0.1, 0.2, 0.3))["roll"]
    assert m.x == (m.y, m.rate) and m.y != 1.0


def test_noise_parameters_are_bounded_and_do_not_reset_the_laws() -> None:
    values = ParamValues.from_gains(load_gain_set("paper"), load_airframe())
    fw = Firmware(values, "paper")
    laws = fw.laws
    assert not fw.set_param("SIM_NOISE_ANG", -0.1).accepted
    assert not fw.set_param("SIM_NOISE_Z", math.nan).accepted
    assert fw.set_param("SIM_NOISE_Z", 0.05).accepted
    assert fw.sensor_noise == SensorNoise(z_m=0.05) and fw.laws is laws


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_bad_seed_is_refused(seed: object) -> None:
    values = ParamValues.from_gains(load_gain_set("paper"), load_airframe())
    with pytest.raises(ConfigError, match="seed"):
        Emulator(Firmware(values, "paper"), LoopConfig(speedup=None), seed=seed)  # type: ignore[arg-type]
