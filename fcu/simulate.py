"""Offline closed-loop step simulation of one law on one paper plant axis.

This is the firmware's own code path (the law's ``update`` and the exact ZOH plant
step, once per loop period), without the scheduler, so the tools can grade the
paper's 24 law × axis runs quickly and identically to what the emulator flies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcu.controller import STATE_INDEX, U_INDEX, QuadController
from fcu.laws import ControlLaw
from plant.airframe import Airframe
from plant.errors import ConfigError
from plant.linear import AXES, AxisPlant, DiscreteAxis
from plant.quadcopter import Quadcopter, hover_state


@dataclass(frozen=True)
class StepRun:
    """A simulated step response sampled at the loop period.

    Attributes
    ----------
    t_s : ndarray
        Sample times in s, ``0, dt, …, horizon``; the step is applied at t = 0.
    y : ndarray
        Output at each sample (rad or m), read before that tick's control.
    u : ndarray
        Control input computed at each sample and held for the next period.
    reference : float
        The step amplitude (rad or m); the output starts at 0.
    """

    t_s: np.ndarray
    y: np.ndarray
    u: np.ndarray
    reference: float


def simulate_step(plant: AxisPlant, law: ControlLaw, *, dt: float, horizon_s: float = 3.0,
                  reference: float = 1.0) -> StepRun:
    """Fly a step of ``reference`` at t = 0 from rest, for ``horizon_s`` s at period ``dt`` s.

    Each tick k reads ``y[k] = C x[k]`` and the state, computes ``u[k] =
    law.update(reference, measurement, dt)`` and steps the plant exactly over one
    period with ``u[k]`` held (zero-order hold). The law is reset first.
    """
    if not (np.isfinite(dt) and dt > 0.0) or not (np.isfinite(horizon_s) and horizon_s >= 2 * dt):
        raise ConfigError(f"need dt > 0 and a horizon of at least two periods, got dt={dt!r}, "
                          f"horizon={horizon_s!r}")
    n = round(horizon_s / dt)
    axis = DiscreteAxis(plant, dt)
    law.reset()
    ys = np.empty(n + 1)
    us = np.empty(n + 1)
    y = axis.y
    for k in range(n + 1):
        ys[k] = y
        u = law.update(reference, axis, dt)  # the plant axis is the measurement (y, x, rate)
        us[k] = u
        y = axis.step(u)
    return StepRun(np.arange(n + 1) * dt, ys, us, float(reference))


def simulate_nonlinear_step(controller: QuadController, axis: str, *, dt: float,
                            horizon_s: float = 3.0, reference: float = 1.0,
                            altitude_m: float = 10.0, vehicle: Airframe | None = None) -> StepRun:
    """Fly a step on one axis of the nonlinear quadcopter, the others holding their hover setpoint.

    The vehicle starts in hover at ``altitude_m`` (m, up; clear of the ground) with the
    rotors at hover speed. At t = 0 the setpoint of ``axis`` steps by ``reference`` (rad
    or m) and the run lasts ``horizon_s``. The reported ``y`` and ``reference`` are the
    deviation from the start value, so the grading is that of a unit step from 0.
    ``vehicle`` is the airframe flown (default the controller's own): a robustness study
    flies a perturbed vehicle under the nominal controller; it starts in its own hover.
    """
    if axis not in AXES:
        raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
    if not (np.isfinite(dt) and dt > 0.0) or not (np.isfinite(horizon_s) and horizon_s >= 2 * dt):
        raise ConfigError(f"need dt > 0 and a horizon of at least two periods, got dt={dt!r}, "
                          f"horizon={horizon_s!r}")
    flown = controller.airframe if vehicle is None else vehicle
    quad = Quadcopter(flown, hover_state(flown, z_m=altitude_m))
    x = quad.state_vector
    controller.reset(x)
    base = [0.0, 0.0, 0.0, altitude_m]
    setpoint = list(base)
    k_axis = AXES.index(axis)
    setpoint[k_axis] += reference
    i_state = STATE_INDEX[axis][0]
    n = round(horizon_s / dt)
    ys = np.empty(n + 1)
    us = np.empty(n + 1)
    for k in range(n + 1):
        ys[k] = x[i_state] - base[k_axis]
        result = controller.update(setpoint, x, dt)
        us[k] = result.u_achieved[U_INDEX[axis]]
        quad.step(result.omega_cmd_radps, dt)
        x = quad.state_vector
    return StepRun(np.arange(n + 1) * dt, ys, us, float(reference))
