"""Offline closed-loop step simulation of one law on one paper plant axis.

This is the firmware's own code path (the law's ``update`` and the exact ZOH plant
step, once per loop period), without the scheduler, so the tools can grade the
paper's 24 law × axis runs quickly and identically to what the emulator flies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcu.laws import AxisMeasurement, ControlLaw
from plant.errors import ConfigError
from plant.linear import AxisPlant, DiscreteAxis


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
        u = law.update(reference, AxisMeasurement(y, axis.x), dt)
        us[k] = u
        y = axis.step(u)
    return StepRun(np.arange(n + 1) * dt, ys, us, float(reference))
