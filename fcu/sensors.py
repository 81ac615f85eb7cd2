"""Measurement noise: seeded white Gaussian noise on what the laws read.

The emulated sensors are the truth plus, optionally, zero-mean white Gaussian noise
drawn independently every tick (the ``SIM_NOISE_*`` parameters, all 0 by default, so
by default the laws read the exact state). The random numbers come from one
:class:`numpy.random.Generator` seeded by ``fcu --seed N``: the same seed, parameters
and command script give the same trajectory, bit for bit, at any speed-up.

What is perturbed, per axis:

* the output ``y`` (angle, rad, or altitude, m) by ``SIM_NOISE_ANG`` / ``SIM_NOISE_Z``;
* the rate ``ẏ`` (rad/s, m/s) by ``SIM_NOISE_RATE`` / ``SIM_NOISE_VZ``;
* the LQR state ``x``: on the nonlinear plant it is ``(y, ẏ)`` and carries the same
  noisy values; on the paper plants it is the transfer function's canonical state,
  which has no physical sensor, so it stays exact (the paper's LQR assumes full state
  feedback).

Telemetry reports the true state (the response being graded), not the noisy reading.
Normals are drawn in blocks of :data:`BLOCK_TICKS` ticks (eight per tick: y and ẏ of
each axis, in :data:`plant.axes.AXES` order), which keeps the cost per tick near a
microsecond and makes the sequence depend only on the seed and the tick count.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fcu.laws import AxisMeasurement, Measurement
from plant.axes import AXES, Axis

#: Ticks of normals drawn at a time.
BLOCK_TICKS = 1024
_Z = Axis.Z


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the measurement noise (all ≥ 0; 0 = exact).

    Attributes
    ----------
    angle_rad : float
        Roll, pitch and yaw angle noise, rad.
    rate_radps : float
        Angular rate noise, rad/s.
    z_m : float
        Altitude noise, m.
    vz_mps : float
        Climb-rate noise, m/s.
    """

    angle_rad: float = 0.0
    rate_radps: float = 0.0
    z_m: float = 0.0
    vz_mps: float = 0.0

    @cached_property
    def enabled(self) -> bool:
        """True if any standard deviation is non-zero (cached: the loop asks every tick)."""
        return any((self.angle_rad, self.rate_radps, self.z_m, self.vz_mps))

    @classmethod
    def from_params(cls, get: Callable[[str], float]) -> SensorNoise:
        """From the ``SIM_NOISE_ANG``, ``SIM_NOISE_RATE``, ``SIM_NOISE_Z``, ``SIM_NOISE_VZ`` parameters."""
        return cls(float(get("SIM_NOISE_ANG")), float(get("SIM_NOISE_RATE")), float(get("SIM_NOISE_Z")),
                   float(get("SIM_NOISE_VZ")))


class NoisySensors:
    """Adds seeded noise to each tick's measurements (see the module docstring).

    Parameters
    ----------
    seed : int
        Seed of the generator (≥ 0).
    state_is_output_and_rate : bool
        True on the nonlinear plant, whose LQR state is ``(y, ẏ)`` and gets the noisy
        values; False on the paper plants (canonical state kept exact).
    """

    def __init__(self, seed: int, *, state_is_output_and_rate: bool) -> None:
        self._rng = np.random.default_rng(seed)
        self._state_from_output = state_is_output_and_rate
        self._block: list[float] = []
        self._i = 0

    def read(self, meas: Mapping[str, Measurement], noise: SensorNoise) -> dict[str, AxisMeasurement]:
        """The measurements of this tick with noise of standard deviations ``noise``.

        Consumes eight normals per call whatever the standard deviations are, so changing
        one mid-run does not shift the sequence seen by the others.
        """
        if self._i >= len(self._block):
            self._block = self._rng.standard_normal(8 * BLOCK_TICKS).tolist()
            self._i = 0
        n, i = self._block, self._i
        self._i = i + 8
        out: dict[str, AxisMeasurement] = {}
        for k, axis in enumerate(AXES):
            m = meas[axis]
            s_y, s_r = (noise.z_m, noise.vz_mps) if axis is _Z else (noise.angle_rad, noise.rate_radps)
            y = m.y + s_y * n[i + 2 * k]
            rate = m.rate + s_r * n[i + 2 * k + 1]
            out[axis] = AxisMeasurement(y, (y, rate) if self._state_from_output else m.x, rate)
        return out
