"""The air the nonlinear quadcopter flies in: steady wind, a 1-cosine gust and Dryden turbulence.

The paper's linear plants (eq 44–47) have no air: this model acts on the nonlinear 6-DOF
plant only, through the translational drag of :class:`plant.quadcopter.Quadcopter`
(``F = −k_dv (v − w)``, the airframe's ``linear_drag_nspm``; with no drag the wind has no
effect). Everything here is a function of its arguments and of a small explicit state
(:class:`WindState`); the time step ``dt`` is an argument, so one code path serves the
emulator and the offline rig (both through :class:`fcu.vehicle.NonlinearVehicle`).

Frames and signs
----------------
The paper frame E: x north, y west, z up (:mod:`mavlink_bridge.frames` maps it to NED).
The steady wind and the gust are given as PX4's SIH gives ``SIH_WIND_N`` and
``SIH_WIND_E``: the speed of the wind blowing **from** north and **from** east, m/s
(SIH's apparent velocity is ``v + wind``). The air's velocity in E is therefore
``w̄ = (−wind_n, +wind_e, 0)``: a wind from north pushes the vehicle south (−x).

Gust
----
One discrete gust of the 1-cosine shape (MIL-F-8785C's discrete gust; FAR/CS 25.341), in
time: for ``t0 <= t <= t0 + T``

    w_g(t) = (A / 2) (1 − cos(2π (t − t0) / T))

and 0 otherwise: it rises from 0 to the peak ``A`` (a vector, same from-north/from-east
convention as the steady wind) at ``t0 + T/2`` and falls back by ``t0 + T``. ``t`` is the
simulated time since the vehicle was made (``k·dt``).

Turbulence (Dryden, low altitude)
---------------------------------
The Dryden spectra of MIL-F-8785C (§3.7, atmospheric disturbances; also MIL-HDBK-1797,
which writes the same transverse spectra with half scale lengths), in temporal frequency
ω = VΩ (Taylor's frozen field, carried past the vehicle at speed V):

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²      (and w with L_w, σ_w)

normalised so that ``∫_0^∞ Φ dω = σ²`` (:func:`dryden_psd` gives the same per Hz). The
low-altitude model (h below 1000 ft) sets them from the height h and the wind speed at
6 m (20 ft), W20, with h in **feet** in the formulas:

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    σ_w = 0.1 W20,   σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4

(W20 = 15, 30, 45 kt, 7.7, 15.4, 23.2 m/s, for light, moderate and severe turbulence).
u is along the mean wind's direction of travel (north when there is no mean wind), v
horizontal across it, w vertical. Simplifications for a small multirotor, all
documented parameters of this module: the height is the vehicle's height above the
ground clamped to [:data:`H_MIN_M`, :data:`H_MAX_M`] (10 to 1000 ft, the model's range),
and the speed V is the vehicle's horizontal speed against the mean wind, at least
:data:`V_MIN_MPS` (a hovering vehicle in still air would otherwise freeze the field).

Discretisation: exact for the step. u is a first-order Gauss-Markov process of
variance σ_u² and time constant τ = L_u / V: ``ũ ← a ũ + √(1 − a²) n`` with
``a = e^{−dt/τ}`` on the unit-variance state ũ. v and w are the second-order filter
``(1 + √3 τ s) / (1 + τ s)²`` realised as two unit-variance first-order stages,
``τ ż1 = −z1 + √(2τ) ξ``, ``τ ż2 = z1 − z2``, output ``σ (√3 z1 + (1 − √3) z2) / √2``
(stationary covariance ``[[1, ½], [½, ½]]``); one step is ``z ← Φ z + L n`` with
``Φ = e^{−r} [[1, 0], [r, 1]]`` (``r = dt/τ``) and ``L`` the Cholesky factor of the
step's noise covariance (:func:`second_order_step`). The states start stationary (drawn
from their stationary distribution), and σ, L and V are re-evaluated every step.

Random numbers: one :class:`numpy.random.Generator` per state, seeded by the
emulator's ``--seed`` (its own stream, apart from the measurement noise of
:mod:`fcu.sensors`), drawn in blocks of :data:`BLOCK_TICKS` ticks; every call of
:func:`air_velocity` takes five (ũ, two for v, two for w) whether or not turbulence is
on, so the same seed and the same history of settings give the same air, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from math import cos, exp, expm1, hypot, pi, sqrt

import numpy as np

#: Ticks of normals drawn at a time (five per tick).
BLOCK_TICKS = 1024
_PER_TICK = 5
#: One foot, m.
FT_M = 0.3048
#: Height range of the low-altitude model, m (10 ft and 1000 ft).
H_MIN_M = 10.0 * FT_M
H_MAX_M = 1000.0 * FT_M
#: Lowest speed at which the turbulence field passes the vehicle, m/s.
V_MIN_MPS = 1.0
_SQRT3 = sqrt(3.0)
_SQRT_HALF = sqrt(0.5)
#: A stream of its own for the wind (the measurement noise uses the bare seed).
_WIND_STREAM = 0x57494E44


@dataclass(frozen=True)
class WindSettings:
    """What the air does (all 0 by default: still air).

    Attributes
    ----------
    north_mps, east_mps : float
        Steady wind blowing from north and from east, m/s (PX4's ``SIH_WIND_N``/``_E``).
    w20_mps : float
        Wind speed at 6 m (20 ft) of the Dryden low-altitude model, m/s; 0 = no turbulence.
    gust_north_mps, gust_east_mps : float
        Peak of the 1-cosine gust, from north and from east, m/s.
    gust_start_s : float
        Simulated time at which the gust starts, s.
    gust_duration_s : float
        Length T of the gust, s; 0 = no gust.
    """

    north_mps: float = 0.0
    east_mps: float = 0.0
    w20_mps: float = 0.0
    gust_north_mps: float = 0.0
    gust_east_mps: float = 0.0
    gust_start_s: float = 0.0
    gust_duration_s: float = 0.0

    @cached_property
    def enabled(self) -> bool:
        """True if the air moves at all (a steady wind, a gust or turbulence)."""
        return bool(self.north_mps or self.east_mps or self.w20_mps or self.gust
                    is not None)

    @cached_property
    def mean_air_mps(self) -> tuple[float, float]:
        """The steady wind as the air's velocity in E (x north, y west), m/s."""
        return (-self.north_mps, self.east_mps)

    @cached_property
    def gust(self) -> tuple[float, float, float, float] | None:
        """``(peak x, peak y, t0, T)`` of the gust in E (m/s, s), or None without one."""
        if self.gust_duration_s <= 0.0 or not (self.gust_north_mps or self.gust_east_mps):
            return None
        return (-self.gust_north_mps, self.gust_east_mps, self.gust_start_s, self.gust_duration_s)

    @cached_property
    def along(self) -> tuple[float, float]:
        """Unit vector of the mean wind's direction of travel in E (x north when still)."""
        wx, wy = self.mean_air_mps
        n = hypot(wx, wy)
        return (wx / n, wy / n) if n > 0.0 else (1.0, 0.0)


@dataclass(frozen=True)
class DrydenParams:
    """Intensities (m/s) and scale lengths (m) of the three turbulence components."""

    sigma_u: float
    sigma_v: float
    sigma_w: float
    length_u: float
    length_v: float
    length_w: float


def dryden_parameters(h_m: float, w20_mps: float) -> DrydenParams:
    """The low-altitude model's σ and L at height ``h_m`` (clamped to the model's range).

    MIL-F-8785C with h in ft: ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``,
    ``σ_w = 0.1 W20``, ``σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4``.

    Examples
    --------
    >>> p = dryden_parameters(5.0, 15.0)
    >>> round(p.sigma_w, 3), round(p.sigma_u, 3), round(p.length_w, 2), round(p.length_u, 1)
    (1.5, 2.912, 5.0, 36.6)
    """
    sigma_u, sigma_w, length_u, length_w = _dryden(h_m, w20_mps)
    return DrydenParams(sigma_u, sigma_u, sigma_w, length_u, length_u, length_w)


def _dryden(h_m: float, w20_mps: float) -> tuple[float, float, float, float]:
    """``(σ_u = σ_v, σ_w, L_u = L_v, L_w)`` of :func:`dryden_parameters`, as a plain tuple
    (the tick's path: no record built), with ``k^1.2`` as ``(k^0.4)³``."""
    h_ft = min(max(h_m, H_MIN_M), H_MAX_M) / FT_M
    k04 = (0.177 + 0.000823 * h_ft) ** 0.4
    sigma_w = 0.1 * w20_mps
    return sigma_w / k04, sigma_w, h_ft / (k04 * k04 * k04) * FT_M, h_ft * FT_M


def dryden_psd(f_hz: np.ndarray, sigma: float, length_m: float, speed_mps: float, *,
               longitudinal: bool) -> np.ndarray:
    """One-sided Dryden PSD per Hz, (m/s)²/Hz, at frequencies ``f_hz`` (``∫_0^∞ S df = σ²``).

    ``longitudinal`` selects Φ_u's first-order form, else Φ_v / Φ_w's (module docstring);
    ``S(f) = 2π Φ(2πf)``.
    """
    tau = length_m / speed_mps
    x2 = (2.0 * pi * np.asarray(f_hz, dtype=float) * tau) ** 2
    if longitudinal:
        return sigma**2 * 4.0 * tau / (1.0 + x2)
    return sigma**2 * 2.0 * tau * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2


def first_order_step(r: float) -> tuple[float, float]:
    """``(a, b)`` of one exact step of a unit-variance first-order process, ``r = dt/τ``:
    ``x ← a x + b n`` with ``a = e^{−r}``, ``b = √(1 − a²)``."""
    return exp(-r), sqrt(-expm1(-2.0 * r))


def _sinh_minus_x(r: float) -> float:
    """``sinh r − r`` without cancellation for small r."""
    if r < 0.1:
        r2 = r * r
        return r * r2 / 6.0 * (1.0 + r2 / 20.0 * (1.0 + r2 / 42.0 * (1.0 + r2 / 72.0)))
    return math.sinh(r) - r


def second_order_step(r: float) -> tuple[float, float, float, float]:
    """``(a, l11, l21, l22)`` of one exact step of the two-stage filter, ``r = dt/τ``.

    ``z1 ← a z1 + l11 n1``, ``z2 ← a (r z1 + z2) + l21 n1 + l22 n2``: ``Φ = e^{−r}[[1, 0],
    [r, 1]]`` and the Cholesky factor of the step's noise covariance ``Q``, with
    ``Q11 = 1 − e^{−2r}``, ``Q12 = e^{−r}(sinh r − r e^{−r})`` and
    ``det Q = e^{−2r}(sinh r − r)(sinh r + r)`` (module docstring; for ``r >= 1`` the same
    written in ``e^{−2r}``, which cannot overflow).

    Examples
    --------
    >>> a, l11, l21, l22 = second_order_step(50.0)  # a long step: the stationary covariance
    >>> round(l11**2, 9), round(l11 * l21, 9), round(l21**2 + l22**2, 9)
    (1.0, 0.5, 0.5)
    """
    a = exp(-r)
    q11 = -expm1(-2.0 * r)
    if r < 1.0:  # the sinh forms, free of cancellation for small r
        smx = _sinh_minus_x(r)
        sinh_r = smx + r
        q12 = a * (sinh_r - r * a)
        det = a * a * smx * (sinh_r + r)
    else:  # the same in e^{-2r} = a², free of overflow for large r
        e2 = a * a
        q12 = 0.5 * (q11 - 2.0 * r * e2)
        det = 0.25 * (q11 * q11 - 4.0 * r * r * e2)
    l11 = sqrt(q11)
    return a, l11, q12 / l11, sqrt(det / q11)


@dataclass
class WindState:
    """The wind's state between ticks: the filter states, the tick count and the normals.

    Build it with :func:`new_wind_state`. ``u`` is the unit-variance longitudinal state,
    ``v1, v2`` and ``w1, w2`` the two stages of the lateral and vertical filters.
    """

    rng: np.random.Generator
    ticks: int = 0
    u: float = 0.0
    v1: float = 0.0
    v2: float = 0.0
    w1: float = 0.0
    w2: float = 0.0
    block: list[float] = field(default_factory=list)
    i: int = 0


def new_wind_state(seed: int) -> WindState:
    """A state seeded by ``seed`` (>= 0), its filters drawn from their stationary distribution."""
    rng = np.random.default_rng([seed, _WIND_STREAM])
    n1, n2, n3, n4, n5 = rng.standard_normal(_PER_TICK).tolist()
    # z1 ~ N(0, 1); z2 | z1 = z1/2 + n/2 gives the stationary covariance [[1, 1/2], [1/2, 1/2]].
    return WindState(rng, u=n1, v1=n2, v2=0.5 * (n2 + n3), w1=n4, w2=0.5 * (n4 + n5))


def air_velocity(state: WindState, s: WindSettings, z_m: float, vx_mps: float, vy_mps: float,
                 dt: float) -> tuple[float, float, float]:
    """The air's velocity in E at this tick (m/s: x north, y west, z up), then advance ``state``.

    Parameters
    ----------
    state : WindState
        Advanced by one tick of ``dt``.
    s : WindSettings
        The steady wind, gust and turbulence level.
    z_m : float
        The vehicle's height above the ground, m (the turbulence's h).
    vx_mps, vy_mps : float
        The vehicle's horizontal velocity in E, m/s (the turbulence's speed V).
    dt : float
        The tick, s (> 0).

    Returns
    -------
    tuple of 3 float
        ``w̄ + gust + turbulence`` at the tick's start time ``k·dt``; held over the tick.
    """
    t = state.ticks * dt
    state.ticks += 1
    wx, wy = s.mean_air_mps
    wz = 0.0
    gust = s.gust
    if gust is not None:
        gx, gy, t0, length = gust
        if t0 <= t <= t0 + length:
            f = 0.5 * (1.0 - cos(2.0 * pi * (t - t0) / length))
            wx += f * gx
            wy += f * gy
    i = state.i
    if i >= len(state.block):
        state.block = state.rng.standard_normal(_PER_TICK * BLOCK_TICKS).tolist()
        i = 0
    state.i = i + _PER_TICK
    if not s.w20_mps:
        return wx, wy, wz
    n = state.block
    sigma_uv, sigma_w, length_uv, length_w = _dryden(z_m, s.w20_mps)
    mx, my = s.mean_air_mps
    speed = max(hypot(vx_mps - mx, vy_mps - my), V_MIN_MPS)
    # output this tick's sample, then advance every filter one exact step
    u = sigma_uv * state.u
    v = sigma_uv * _SQRT_HALF * (_SQRT3 * state.v1 + (1.0 - _SQRT3) * state.v2)
    w = sigma_w * _SQRT_HALF * (_SQRT3 * state.w1 + (1.0 - _SQRT3) * state.w2)
    r_uv = dt * speed / length_uv
    a, b = first_order_step(r_uv)
    state.u = a * state.u + b * n[i]
    state.v1, state.v2 = _advance(state.v1, state.v2, r_uv, n[i + 1], n[i + 2])
    state.w1, state.w2 = _advance(state.w1, state.w2, dt * speed / length_w, n[i + 3], n[i + 4])
    ex, ey = s.along
    return wx + ex * u - ey * v, wy + ey * u + ex * v, wz + w


def _advance(z1: float, z2: float, r: float, n1: float, n2: float) -> tuple[float, float]:
    a, l11, l21, l22 = second_order_step(r)
    return a * z1 + l11 * n1, a * (r * z1 + z2) + l21 * n1 + l22 * n2
