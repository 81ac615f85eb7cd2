"""Design-time computations: LQR gains (eq 55–57) and the unit-DC reference prefilter.

Both run once at start-up (or when a parameter changes), never in the loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Protocol

import numpy as np
import scipy.linalg

from plant.errors import ConfigError


class AxisModel(Protocol):
    """A continuous SISO model ``dx/dt = a x + b u, y = c x`` of one axis.

    :class:`plant.linear.AxisPlant` (the paper plants) and the per-axis hover
    linearisation of the nonlinear quadcopter (:func:`fcu.profile.hover_axis_models`)
    both provide it.
    """

    @property
    def a(self) -> np.ndarray: ...
    @property
    def b(self) -> np.ndarray: ...
    @property
    def c(self) -> np.ndarray: ...


def lqr_gain(model: AxisModel, q_diag: Sequence[float], r: float) -> tuple[float, ...]:
    """Optimal state-feedback gain K of eq 55–57 for ``Q = diag(q_diag)``, ``R = r``.

    Solves the continuous algebraic Riccati equation (eq 56) with SciPy's
    ``solve_continuous_are`` and forms ``K = R⁻¹ Bᵀ P`` (eq 57), as the paper did with
    MATLAB's ``lqr``; on the paper plants this reproduces Table 4. These are the calls
    ``control.lqr`` makes when Slycot is absent (bit for bit the same K), without
    importing python-control (about a second) into the vehicle process.

    Parameters
    ----------
    model : AxisModel
        The design realisation; K multiplies its state.
    q_diag : sequence of float
        Diagonal of Q (≥ 0), one weight per state.
    r : float
        Input weight R (> 0).

    Returns
    -------
    tuple of float
        K, one gain per state, for ``u = −K x``.

    Raises
    ------
    ConfigError
        Wrong number of weights, negative or non-finite weights, or no stabilising
        solution (for example an unobservable unstable mode through Q).
    """
    n = model.a.shape[0]
    q = [float(v) for v in q_diag]
    if len(q) != n:
        raise ConfigError(f"LQR Q needs {n} diagonal weights for this axis, got {len(q)}")
    if not all(np.isfinite(v) and v >= 0.0 for v in q):
        raise ConfigError(f"LQR Q weights must be finite and >= 0, got {q}")
    if not (np.isfinite(r) and r > 0.0):
        raise ConfigError(f"LQR R must be finite and > 0, got {r!r}")
    a = np.array(model.a, ndmin=2, dtype=float)
    b = np.array(model.b, ndmin=2, dtype=float)
    weights = np.array([*q, float(r)])
    return _solved(a.tobytes(), a.shape, b.tobytes(), b.shape, weights.tobytes())


@lru_cache(maxsize=256)
def _solved(a: bytes, a_shape: tuple[int, ...], b: bytes, b_shape: tuple[int, ...], weights: bytes
            ) -> tuple[float, ...]:
    """K of :func:`lqr_gain` for the model's matrices and the weights ``[*diag(Q), R]`` (as the
    bytes of float arrays: every bit of every input is the key), kept: a campaign, the robustness
    study and the tuner's flights design the same laws over and over (a Riccati solve is about
    half a millisecond, a tenth of a short flight), and the same inputs give the same K, so the
    one kept is the one the solve would return."""
    am = np.frombuffer(a).reshape(a_shape).copy()
    bm = np.frombuffer(b).reshape(b_shape).copy()
    w = np.frombuffer(weights)
    q, r = [float(v) for v in w[:-1]], float(w[-1])
    rm = np.array([[r]])
    try:
        p = scipy.linalg.solve_continuous_are(am, bm, np.diag(q), rm)
        k = np.linalg.solve(rm, bm.T @ p)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"LQR design failed for Q=diag({q}), R={r}: {exc}") from exc
    gains = tuple(float(v) for v in np.asarray(k).ravel())
    if not all(np.isfinite(gains)):
        raise ConfigError(f"LQR design gave a non-finite gain for Q=diag({q}), R={r}")
    return gains


def unit_dc_prefilter(model: AxisModel, dc_form: tuple[float, float, tuple[float, ...]]) -> float:
    """Static reference gain F that makes the closed loop's DC gain exactly 1.

    With a constant reference the law's derivative terms vanish and it reduces to
    ``u = g_r·F·r − g_y·y − k·x`` (``dc_form = (g_r, g_y, k)``, k empty for output
    feedback). The steady state of ``0 = a x + b u`` then gives
    ``y/r = −g_r·F·c (a − b(g_y c + k))⁻¹ b``, and F is its inverse.

    Raises
    ------
    ConfigError
        If the closed loop has no finite nonzero DC gain (no steady state to correct).
    """
    g_r, g_y, k = dc_form
    n = model.a.shape[0]
    kx = np.zeros((1, n)) if not k else np.asarray(k, dtype=float).reshape(1, n)
    m = model.a - model.b @ (g_y * model.c + kx)
    try:
        dc = float(-(model.c @ np.linalg.solve(m, model.b))[0, 0]) * g_r
    except np.linalg.LinAlgError as exc:
        raise ConfigError("prefilter impossible: the closed loop has no steady state") from exc
    if not np.isfinite(dc) or abs(dc) < 1e-12:
        raise ConfigError(f"prefilter impossible: closed-loop DC gain is {dc!r}")
    return 1.0 / dc
