"""Fixed-step integration of ``dx/dt = f(t, x, u, params)`` (python-control convention).

Integration is kept apart from the models so the same dynamics function plugs into a
fixed-step RK4 for the real-time loop and into ``scipy.integrate.solve_ivp`` for
reference runs. Two implementations of the same classic RK4 step:

* :func:`rk4_step` works on ndarrays of any size (tests, tools, linear models);
* :func:`rk4_step_16` works on a 16-entry state held as plain Python floats, the size
  of the quadcopter plant, for the real-time loop. At this size numpy's per-call
  overhead (about 1 µs per array operation) dwarfs the arithmetic. Its element
  operations are written out (a comprehension over ``zip`` costs three times as much)
  and are the same operations in the same order as :func:`rk4_step`, so, given the same
  derivative values, both return the same numbers to the last bit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

#: Type of the ``params`` argument handed through to the dynamics function.
P = TypeVar("P")
#: Type of the ``u`` argument handed through to the dynamics function of :func:`rk4_step_16`.
U = TypeVar("U")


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


def rk4_step_16(
    f: Callable[[float, Sequence[float], U, P], Sequence[float]],
    t: float,
    x: Sequence[float],
    u: U,
    dt: float,
    params: P,
) -> list[float]:
    """:func:`rk4_step` for a 16-entry state of plain floats (see the module docstring).

    Parameters
    ----------
    f : callable
        Dynamics ``f(t, x, u, params) -> dx/dt``, taking and returning 16 floats.
    t : float
        Time at the start of the step, s.
    x : sequence of 16 float
        State at ``t``.
    u : object
        Input, held over ``[t, t + dt]``; passed unchanged to ``f``.
    dt : float
        Step length, s.
    params : object
        Passed unchanged to ``f``.

    Returns
    -------
    list of 16 float
        State at ``t + dt`` (a new list; ``x`` is not modified).

    Raises
    ------
    ValueError
        If ``x`` or a value returned by ``f`` does not have 16 entries.

    Examples
    --------
    >>> decay = lambda t, x, u, k: [-k * v for v in x]
    >>> round(rk4_step_16(decay, 0.0, [1.0] * 16, None, 0.1, 1.0)[15], 7)
    0.9048375
    """
    half = 0.5 * dt
    k1 = f(t, x, u, params)
    k2 = f(t + half, _axpy16(x, half, k1), u, params)
    k3 = f(t + half, _axpy16(x, half, k2), u, params)
    k4 = f(t + dt, _axpy16(x, dt, k3), u, params)
    return _rk4_combine16(x, dt / 6.0, k1, k2, k3, k4)


def _axpy16(x: Sequence[float], h: float, k: Sequence[float]) -> list[float]:
    """``x + h * k`` for 16 floats (an RK4 stage point)."""
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, x15 = x
    k0, k1, k2, k3, k4, k5, k6, k7, k8, k9, k10, k11, k12, k13, k14, k15 = k
    return [
        x0 + h * k0, x1 + h * k1, x2 + h * k2, x3 + h * k3,
        x4 + h * k4, x5 + h * k5, x6 + h * k6, x7 + h * k7,
        x8 + h * k8, x9 + h * k9, x10 + h * k10, x11 + h * k11,
        x12 + h * k12, x13 + h * k13, x14 + h * k14, x15 + h * k15,
    ]  # fmt: skip


def _rk4_combine16(
    x: Sequence[float],
    h: float,
    a: Sequence[float],
    b: Sequence[float],
    c: Sequence[float],
    d: Sequence[float],
) -> list[float]:
    """``x + h * (a + 2 (b + c) + d)`` for 16 floats (the RK4 update, ``h = dt/6``)."""
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, x15 = x
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15 = b
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15 = c
    d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11, d12, d13, d14, d15 = d
    return [
        x0 + h * (a0 + 2.0 * (b0 + c0) + d0),
        x1 + h * (a1 + 2.0 * (b1 + c1) + d1),
        x2 + h * (a2 + 2.0 * (b2 + c2) + d2),
        x3 + h * (a3 + 2.0 * (b3 + c3) + d3),
        x4 + h * (a4 + 2.0 * (b4 + c4) + d4),
        x5 + h * (a5 + 2.0 * (b5 + c5) + d5),
        x6 + h * (a6 + 2.0 * (b6 + c6) + d6),
        x7 + h * (a7 + 2.0 * (b7 + c7) + d7),
        x8 + h * (a8 + 2.0 * (b8 + c8) + d8),
        x9 + h * (a9 + 2.0 * (b9 + c9) + d9),
        x10 + h * (a10 + 2.0 * (b10 + c10) + d10),
        x11 + h * (a11 + 2.0 * (b11 + c11) + d11),
        x12 + h * (a12 + 2.0 * (b12 + c12) + d12),
        x13 + h * (a13 + 2.0 * (b13 + c13) + d13),
        x14 + h * (a14 + 2.0 * (b14 + c14) + d14),
        x15 + h * (a15 + 2.0 * (b15 + c15) + d15),
    ]
