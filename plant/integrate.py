"""Fixed-step integration of ``dx/dt = f(t, x, u, params)`` (python-control convention).

Integration is kept apart from the models so the same dynamics function plugs into
:func:`rk4_step` for the real-time loop and into ``scipy.integrate.solve_ivp`` for
reference runs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np

#: Type of the ``params`` argument handed through to the dynamics function.
P = TypeVar("P")


def rk4_step(
    f: Callable[[float, np.ndarray, np.ndarray, P], np.ndarray],
    t: float,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    params: P,
) -> np.ndarray:
    """Advance ``x`` by one classic fourth-order Runge–Kutta step of length ``dt``.

    The input ``u`` is held constant over the step (zero-order hold), as it is between
    two ticks of a sampled controller.

    Parameters
    ----------
    f : callable
        Dynamics ``f(t, x, u, params) -> dx/dt`` returning an array shaped like ``x``.
    t : float
        Time at the start of the step, s.
    x : ndarray
        State at ``t``.
    u : ndarray
        Input, held over ``[t, t + dt]``.
    dt : float
        Step length, s.
    params : object
        Passed unchanged to ``f``.

    Returns
    -------
    ndarray
        State at ``t + dt`` (a new array; ``x`` is not modified).

    Examples
    --------
    >>> import numpy as np
    >>> decay = lambda t, x, u, k: -k * x
    >>> float(rk4_step(decay, 0.0, np.array([1.0]), np.zeros(0), 0.1, 1.0)[0])
    0.9048375
    """
    half = 0.5 * dt
    k1 = f(t, x, u, params)
    k2 = f(t + half, x + half * k1, u, params)
    k3 = f(t + half, x + half * k2, u, params)
    k4 = f(t + dt, x + dt * k3, u, params)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
