"""The four axis laws flying the nonlinear quadcopter together, through the mixer.

Each tick the firmware reads the state, runs one law per axis and turns the four
outputs into the wrench U of eq 27:

* ``U1 = (m·g + u_z) / (cos φ · cos θ)``: the hover feed-forward ``m g/(cos φ cos θ)``
  cancels gravity at any tilt, and dividing the altitude law's output ``u_z`` (N) by the
  same factor makes ``z̈ = u_z / m`` exactly (eq 32), so the z law sees the linear plant
  it was designed on. The tilt factor is floored at :data:`MIN_TILT_COS` (≈ 72°) so a
  vehicle on its side does not command unbounded thrust.
* ``U2, U3, U4 = u_roll, u_pitch, u_yaw`` (N m).

The mixer (:func:`fcu.mixer.mix`, eq 29 with saturation) turns U into rotor-speed
commands; when it saturates, the next tick's laws get ``limit=True`` (PID anti-windup).

The laws measure ``y`` = the angle (rad) or z (m, up) and ``x = (y, ẏ)``: the physical
states of the per-axis hover linearisation (:func:`hover_axis_models`) that the LQR is
designed on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fcu.laws import AxisMeasurement, ControlLaw, Measurement
from fcu.mixer import MixResult, mix
from plant.airframe import Airframe
from plant.errors import ConfigError
from plant.linear import AXES
from plant.quadcopter import QuadState, small_angle_model

#: Index of each axis's input in U = [U1, U2, U3, U4] (eq 27).
U_INDEX: dict[str, int] = {"z": 0, "roll": 1, "pitch": 2, "yaw": 3}
#: Index of (value, rate) of each axis in the 16-state vector of :mod:`plant.quadcopter`.
STATE_INDEX: dict[str, tuple[int, int]] = {"roll": (6, 9), "pitch": (7, 10), "yaw": (8, 11),
                                           "z": (2, 5)}
#: Floor of cos φ cos θ in the thrust feed-forward.
MIN_TILT_COS = 0.3


@dataclass(frozen=True)
class AxisStateSpace:
    """A continuous SISO model ``dx/dt = a x + b u, y = c x`` (an :class:`fcu.design.AxisModel`)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


def hover_axis_models(airframe: Airframe) -> dict[str, AxisStateSpace]:
    """Per-axis blocks of the §2.4 small-angle model about hover (eq 37 linearised).

    Each axis is a double integrator with state ``(y, ẏ)`` and input its wrench
    component: ``z̈ = u_z/m``, ``φ̈ = U2/I_x``, ``θ̈ = U3/I_y``, ``ψ̈ = U4/I_z``.
    """
    a_full, b_full = small_angle_model(airframe)
    eq38_block = {"z": 0, "roll": 1, "pitch": 2, "yaw": 3}  # position of the axis in eq 38
    models = {}
    for axis in AXES:
        i = 2 * eq38_block[axis]
        models[axis] = AxisStateSpace(a_full[i:i + 2, i:i + 2].copy(),
                                      b_full[i:i + 2, U_INDEX[axis]:U_INDEX[axis] + 1].copy(),
                                      np.array([[1.0, 0.0]]))
    return models


def axis_measurements(x: np.ndarray) -> dict[str, AxisMeasurement]:
    """What each axis law reads from the 16-state vector (truth; no estimator yet)."""
    out = {}
    for axis, (i, j) in STATE_INDEX.items():
        y, rate = float(x[i]), float(x[j])
        out[axis] = AxisMeasurement(y, (y, rate), rate)
    return out


def state_measurements(s: QuadState) -> dict[str, AxisMeasurement]:
    """As :func:`axis_measurements`, from a :class:`~plant.quadcopter.QuadState` (no array)."""
    return {"roll": AxisMeasurement(s.roll_rad, (s.roll_rad, s.roll_rate_radps), s.roll_rate_radps),
            "pitch": AxisMeasurement(s.pitch_rad, (s.pitch_rad, s.pitch_rate_radps), s.pitch_rate_radps),
            "yaw": AxisMeasurement(s.yaw_rad, (s.yaw_rad, s.yaw_rate_radps), s.yaw_rate_radps),
            "z": AxisMeasurement(s.z_m, (s.z_m, s.vz_mps), s.vz_mps)}


class QuadController:
    """Four axis laws, the thrust feed-forward and the mixer (see the module docstring).

    Parameters
    ----------
    laws : mapping of axis to ControlLaw
        One law per axis of :data:`plant.linear.AXES`.
    airframe : Airframe
        Mass, gravity and the mixer's geometry and limits.
    """

    def __init__(self, laws: Mapping[str, ControlLaw], airframe: Airframe) -> None:
        missing = [axis for axis in AXES if axis not in laws]
        if missing:
            raise ConfigError(f"controller needs a law for every axis, missing {missing}")
        self.laws = {axis: laws[axis] for axis in AXES}
        self.airframe = airframe
        self.saturated = False

    def reset(self, x: np.ndarray | None = None) -> None:
        """Reset every law, seeded with the current state when given."""
        meas = axis_measurements(x) if x is not None else None
        for axis, law in self.laws.items():
            law.reset(None if meas is None else meas[axis])
        self.saturated = False

    def update(self, setpoint: Sequence[float], x: np.ndarray, dt: float) -> MixResult:
        """One tick: setpoints (roll, pitch, yaw in rad, z in m, up) → rotor commands.

        Parameters
        ----------
        setpoint : sequence of 4 float
            In :data:`plant.linear.AXES` order.
        x : ndarray, shape (16,)
            The vehicle state (:mod:`plant.quadcopter` layout).
        dt : float
            Loop period, s.
        """
        meas = axis_measurements(x)
        u_axes = [law.update(float(r), meas[axis], dt, self.saturated)
                  for (axis, law), r in zip(self.laws.items(), setpoint, strict=True)]
        result = allocate(u_axes, meas, self.airframe)
        self.saturated = result.saturated
        return result


def allocate(u_axes: Sequence[float], meas: Mapping[str, Measurement], airframe: Airframe) -> MixResult:
    """Axis law outputs (roll, pitch, yaw in N m; z in N) → wrench U → mixer.

    ``U1 = (m g + u_z) / max(cos φ cos θ, MIN_TILT_COS)``, ``U2..U4`` the moments (see
    the module docstring); φ, θ are the measured angles in ``meas``.
    """
    u = [0.0, 0.0, 0.0, 0.0]
    for axis, value in zip(AXES, u_axes, strict=True):
        u[U_INDEX[axis]] = value
    tilt = max(math.cos(meas["roll"].y) * math.cos(meas["pitch"].y), MIN_TILT_COS)
    u[0] = (airframe.mass_kg * airframe.g_mps2 + u[0]) / tilt
    return mix(u, airframe)
