"""The nonlinear 6-DOF quadcopter of the paper's §2 (eq 36) with its four rotors.

Frames and angles (written down once, the paper's §2 convention)
-----------------------------------------------------------------
* Inertial frame E: x, y horizontal, **z up**; the ground is the plane ``z = 0``.
* Body frame B: x towards rotor 1, y towards rotor 4, z up (rotor axes). Rotors 1/3 sit
  at ``x = +l / -l``, rotors 2/4 at ``y = -l / +l`` (eq 21-22).
* Attitude: Euler angles roll φ (about x), pitch θ (about y), yaw ψ (about z), rad; the
  body-to-inertial rotation is eq 4.
* Angular velocity: as in the paper (eq 6, 34-36) the Euler rates (φ̇, θ̇, ψ̇) are used as
  the body rates (p, q, r). This is the paper's small-angle approximation of eq 5 and is
  implemented exactly as eq 36 is written, also at large angles.

State vector
------------
16 entries: position, velocity, Euler angles, Euler rates, rotor speeds. Their layout,
named indices (:class:`~plant.state.StateIndex`) and the named view :class:`QuadState`
are :mod:`plant.state`'s; this module re-exports the names it uses. The first 12
entries are the rigid-body state of :func:`rigid_body_dynamics`.

Rotors
------
Rotor i produces thrust ``bΩ_i²`` along body z and reaction torque ``dΩ_i²`` about body z;
eq 28 turns the four into the wrench ``U = [U1, U2, U3, U4]`` (total thrust N; roll,
pitch, yaw moments N m). The gyroscopic term uses ``Ω_r = −Ω1 + Ω2 − Ω3 + Ω4`` (eq 25).
Each motor is a first-order lag ``dΩ_i/dt = (Ω_cmd,i − Ω_i)/τ_m`` with the command
clipped to ``[omega_min, omega_max]``. J_r, the speed limits and τ_m are not in the
paper; see ``plant/data/airframe.yaml``.

Sign of the gyroscopic term: eq 24 (rotors 1/3 give +z reaction torque, so they spin
clockwise seen from above) and eq 25 (``Ω_r`` counts rotors 2/4 positive) together imply
the opposite sign to the one printed in eq 35, a common slip in this model family. The
term is implemented **as printed in eq 35** (``+J_r Ω_r θ̇ / I_x`` on φ̈); it vanishes at
hover, where ``Ω_r = 0``.

Air
---
The paper's eq 36 has no aerodynamics. The airframe's ``linear_drag_nspm`` k_dv (0 by
default, as PX4's SIH ``SIH_KDV``) adds a translational drag against the air,
``F = −k_dv (v − w)``, with w the air's velocity (:mod:`plant.wind`: steady wind, gust,
turbulence) held over each step; it is the only way the wind acts. With no drag and no
wind :meth:`Quadcopter.step` runs eq 36 exactly as before (:func:`_plant_rhs` alone).

Ground contact
--------------
The dynamics know no ground. :class:`Quadcopter` applies :func:`project_ground_contact`
after every integration step: a projection onto the admissible set ``z >= 0`` (no
penetration, no stiff spring), resting when thrust cannot lift the vehicle.

Implementation
--------------
The physics is written once, on plain Python floats: :func:`_plant_rhs` (eq 25, 28, 36
and the motor lag; the command clipping in :func:`_clip_commands`) and
:func:`_ground_contact`, with the airframe's numbers precomputed once per airframe
(:class:`_PlantConstants`). The public ndarray functions :func:`dynamics`,
:func:`rigid_body_dynamics` and :func:`project_ground_contact` wrap that core for
``solve_ivp``, linearisation and tests; :meth:`Quadcopter.step` calls it directly through
:func:`plant.integrate.rk4_step_16`. For a 16-entry state numpy's per-call overhead
dominates the arithmetic: a step on floats costs about a quarter of the same RK4 on
ndarrays (``bench/bench_plant.py``) and gives the same results up to rounding.
:meth:`Quadcopter.step` runs that RK4 of :func:`_plant_rhs` (still air, no drag) or of
:func:`_plant_rhs_air` written out in one function each, :mod:`plant.quadstep` (no call or
list per stage), which the tests hold to the same result to the last bit; the install compiles
it where it can, and :mod:`plant.kernel` says which of the two runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache
from math import cos, isfinite, sin
from typing import NamedTuple, NoReturn, TypeVar

import numpy as np

from plant.airframe import Airframe, load_airframe
from plant.errors import SimulationError
from plant.kernel import step_module
from plant.state import (
    N_RIGID,
    N_STATES,
    ROTORS,
    QuadState,
    StateIndex,
    state_from_values,
    state_values,
)
from plant.vector import four_finite

_P = TypeVar("_P")
# The entries the ground contact reads and writes, as plain ints (it runs every step).
_Z, _VX, _VY, _VZ = (int(i) for i in (StateIndex.Z_M, StateIndex.VX_MPS, StateIndex.VY_MPS,
                                      StateIndex.VZ_MPS))
_ROLL, _PITCH = int(StateIndex.ROLL_RAD), int(StateIndex.PITCH_RAD)
#: The air's velocity of a step without wind, m/s.
_STILL_AIR = (0.0, 0.0, 0.0)
#: The written-out RK4 steps (:mod:`plant.quadstep`, compiled or its source: :mod:`plant.kernel`).
still_air_step: Callable[..., list[float]] = step_module().still_air_step
air_step: Callable[..., list[float]] = step_module().air_step
_P_RATE, _Q_RATE, _R_RATE = (int(i) for i in (StateIndex.ROLL_RATE_RADPS, StateIndex.PITCH_RATE_RADPS,
                                              StateIndex.YAW_RATE_RADPS))


def pack_state(state: QuadState) -> np.ndarray:
    """Flatten a :class:`QuadState` into the 16-entry state vector (:mod:`plant.state` layout).

    Examples
    --------
    >>> x = pack_state(QuadState(z_m=2.0, rotor_radps=(1.0, 2.0, 3.0, 4.0)))
    >>> float(x[StateIndex.Z_M]), x[ROTORS].tolist()
    (2.0, [1.0, 2.0, 3.0, 4.0])
    """
    return np.array(state_values(state), dtype=float)


def unpack_state(x: np.ndarray) -> QuadState:
    """Inverse of :func:`pack_state`: the 16-entry vector ``x`` as a :class:`QuadState`.

    Raises
    ------
    SimulationError
        If ``x`` does not have 16 entries.
    """
    v = np.asarray(x, dtype=float).tolist()
    if len(v) != N_STATES:
        raise SimulationError(f"state vector must have {N_STATES} entries, got {len(v)}")
    return state_from_values(v)


def hover_state(
    airframe: Airframe,
    *,
    x_m: float = 0.0,
    y_m: float = 0.0,
    z_m: float = 0.0,
    yaw_rad: float = 0.0,
) -> QuadState:
    """Level hover at the given position: zero velocity and rates, all rotors at hover speed.

    The hover speed is ``sqrt(m g / 4b)`` (eq 20 with ``U1 = m g`` in eq 32).
    """
    w = airframe.hover_omega_radps
    return QuadState(x_m=x_m, y_m=y_m, z_m=z_m, yaw_rad=yaw_rad, rotor_radps=(w, w, w, w))


def rotor_wrench(omega_radps: np.ndarray | Sequence[float], airframe: Airframe) -> np.ndarray:
    """Thrust and moments ``U = [U1, U2, U3, U4]`` of four rotors, eq 27/28.

    Parameters
    ----------
    omega_radps : array_like, shape (4,)
        Rotor speeds Ω1 … Ω4, rad/s.
    airframe : Airframe
        Supplies b, d and l.

    Returns
    -------
    ndarray, shape (4,)
        ``U1`` total thrust along body z (N); ``U2, U3, U4`` moments about body x, y, z (N m).

    Examples
    --------
    >>> af = load_airframe()
    >>> w = af.hover_omega_radps
    >>> rotor_wrench([w, w, w, w], af).round(6).tolist()
    [11.772, 0.0, 0.0, 0.0]
    """
    w = np.asarray(omega_radps, dtype=float)
    return airframe.allocation_matrix() @ (w * w)


def gyro_rotor_speed(omega_radps: Sequence[float]) -> float:
    """Resultant rotor speed ``Ω_r = −Ω1 + Ω2 − Ω3 + Ω4`` of the gyroscopic term, rad/s (eq 25)."""
    w1, w2, w3, w4 = omega_radps
    return float(-w1 + w2 - w3 + w4)


class _PlantConstants(NamedTuple):
    """The airframe's numbers as the float core uses them, computed once per airframe."""

    b: float  #: thrust factor, N s²
    lb: float  #: arm length × thrust factor, N m s²
    d: float  #: drag factor, N m s²
    mass_kg: float
    g_mps2: float
    ix: float  #: I_x, kg m²
    iy: float  #: I_y, kg m²
    iz: float  #: I_z, kg m²
    iy_minus_iz: float  #: kg m²
    iz_minus_ix: float  #: kg m²
    ix_minus_iy: float  #: kg m²
    jr: float  #: rotor inertia J_r, kg m²
    omega_min: float  #: rad/s
    omega_max: float  #: rad/s
    tau: float  #: motor time constant, s
    weight_n: float  #: m g, N
    drag_per_kg: float  #: translational drag / mass, 1/s (0: eq 36 as printed)


@lru_cache(maxsize=32)
def _constants(p: Airframe) -> _PlantConstants:
    ix, iy, iz = p.ixx_kgm2, p.iyy_kgm2, p.izz_kgm2
    return _PlantConstants(
        b=p.thrust_factor_b,
        lb=p.arm_length_m * p.thrust_factor_b,
        d=p.drag_factor_d,
        mass_kg=p.mass_kg,
        g_mps2=p.g_mps2,
        ix=ix,
        iy=iy,
        iz=iz,
        iy_minus_iz=iy - iz,
        iz_minus_ix=iz - ix,
        ix_minus_iy=ix - iy,
        jr=p.rotor_inertia_kgm2,
        omega_min=p.omega_min_radps,
        omega_max=p.omega_max_radps,
        tau=p.motor_tau_s,
        weight_n=p.hover_thrust_n,
        drag_per_kg=p.linear_drag_nspm / p.mass_kg,
    )


def _clip_commands(u: Sequence[float], c: _PlantConstants) -> tuple[float, float, float, float]:
    """The motor model's input: commands clipped to ``[omega_min, omega_max]``, rad/s (the steps of
    :mod:`plant.quadstep` clip theirs the same way)."""
    lo, hi = c.omega_min, c.omega_max
    u1, u2, u3, u4 = u
    # min(max(u, lo), hi) without the builtin calls (a NaN passes through either way)
    return (
        lo if u1 < lo else hi if u1 > hi else u1,
        lo if u2 < lo else hi if u2 > hi else u2,
        lo if u3 < lo else hi if u3 > hi else u3,
        lo if u4 < lo else hi if u4 > hi else u4,
    )


def _plant_rhs(
    t: float,
    s: Sequence[float],
    cmd: tuple[float, float, float, float],
    c: _PlantConstants,
    wrench: tuple[float, float, float, float, float] | None = None,
) -> list[float]:
    """The physics, on plain floats: eq 36 driven by the rotors, and the motor lag.

    Parameters
    ----------
    t : float
        Time, s (unused).
    s : sequence of 16 float
        Full state (:mod:`plant.state` layout).
    cmd : tuple of 4 float
        Rotor-speed commands, already clipped by :func:`_clip_commands` (the command is
        held over a step, so it is clipped once per step, not in every RK4 stage).
    c : _PlantConstants
        The airframe.
    wrench : tuple of 5 float, optional
        ``(U1, U2, U3, U4, Ω_r)`` to drive eq 36 with instead of the rotors' eq 28 and
        eq 25 (:func:`rigid_body_dynamics`).

    Returns
    -------
    list of 16 float
        ``ds/dt``; the rotor entries (the motor lag) do not depend on ``wrench``.
    """
    # One unpacking in StateIndex order (named locals, no index per entry); the list
    # returned below is in the same order.
    _, _, _, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi, w1, w2, w3, w4 = s
    b, lb, d, mass, g, ix, iy, iz, iy_iz, iz_ix, ix_iy, jr, _, _, tau, _, _ = c  # one op, no lookups
    if wrench is None:
        q1, q2, q3, q4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
        u1 = b * (q1 + q2 + q3 + q4)  # eq 28
        u2 = lb * (q4 - q2)
        u3 = lb * (q3 - q1)
        u4 = d * (q1 - q2 + q3 - q4)
        omega_r = -w1 + w2 - w3 + w4  # eq 25
    else:
        u1, u2, u3, u4, omega_r = wrench
    sphi, cphi = sin(phi), cos(phi)
    sth, cth = sin(theta), cos(theta)
    spsi, cpsi = sin(psi), cos(psi)
    a = u1 / mass
    h = jr * omega_r
    c1, c2, c3, c4 = cmd
    return [
        vx,
        vy,
        vz,
        (cphi * cpsi * sth + sphi * spsi) * a,  # eq 36: translation (eq 32) ...
        (cphi * sth * spsi - sphi * cpsi) * a,
        cth * cphi * a - g,
        dphi,
        dtheta,
        dpsi,
        (iy_iz * dtheta * dpsi + h * dtheta + u2) / ix,  # ... rotation (eq 35)
        (iz_ix * dphi * dpsi - h * dphi + u3) / iy,
        (ix_iy * dphi * dtheta + u4) / iz,
        (c1 - w1) / tau,  # motor lag
        (c2 - w2) / tau,
        (c3 - w3) / tau,
        (c4 - w4) / tau,
    ]


def _plant_rhs_air(
    t: float,
    s: Sequence[float],
    u: tuple[tuple[float, float, float, float], tuple[float, float, float]],
    c: _PlantConstants,
) -> list[float]:
    """:func:`_plant_rhs` plus the translational drag against the air, on plain floats.

    ``u`` is ``(cmd, (wx, wy, wz))``: the clipped rotor commands and the air's velocity
    in E (m/s), both held over the step. The drag ``F = −k_dv (v − w)`` adds
    ``−(k_dv / m)(v − w)`` to the three accelerations. Only :meth:`Quadcopter.step` with
    a drag or a wind uses it, so a flight without either runs :func:`_plant_rhs` alone.
    """
    cmd, (wx, wy, wz) = u
    ds = _plant_rhs(t, s, cmd, c)
    k = c.drag_per_kg
    ds[_VX] -= k * (s[_VX] - wx)
    ds[_VY] -= k * (s[_VY] - wy)
    ds[_VZ] -= k * (s[_VZ] - wz)
    return ds


def _ground_contact(x: list[float], c: _PlantConstants) -> None:
    """:func:`project_ground_contact` on a list of 16 floats, in place."""
    if x[_Z] > 0.0:
        return
    x[_Z] = 0.0
    if x[_VZ] < 0.0:
        x[_VZ] = 0.0
    w1, w2, w3, w4 = x[ROTORS]
    thrust = c.b * (w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4)
    if thrust * cos(x[_ROLL]) * cos(x[_PITCH]) <= c.weight_n:
        x[_VX] = x[_VY] = x[_VZ] = 0.0
        x[_ROLL] = x[_PITCH] = 0.0
        x[_P_RATE] = x[_Q_RATE] = x[_R_RATE] = 0.0


def rigid_body_dynamics(
    t: float, x: np.ndarray, u: np.ndarray, params: Airframe, omega_r_radps: float = 0.0
) -> np.ndarray:
    """Rigid-body equations of motion, eq 36, driven by the wrench ``U`` directly.

    Python-control / ``solve_ivp`` convention ``dx = f(t, x, u, params)``; no motors,
    no ground. Euler rates stand in for body rates exactly as in eq 34-36.

    Parameters
    ----------
    t : float
        Time, s (unused: the model is time-invariant).
    x : ndarray, shape (12,)
        ``[x, y, z, ẋ, ẏ, ż, φ, θ, ψ, φ̇, θ̇, ψ̇]`` in m, m/s, rad, rad/s (frame E, z up).
    u : ndarray, shape (4,)
        ``[U1, U2, U3, U4]``: total thrust along body z (N), roll, pitch, yaw moment (N m),
        eq 26-28.
    params : Airframe
        Mass, inertias, rotor inertia J_r, g.
    omega_r_radps : float, optional
        Resultant rotor speed ``Ω_r`` of the gyroscopic term (eq 25), rad/s; 0 drops it.

    Returns
    -------
    ndarray, shape (12,)
        ``dx/dt``.

    Examples
    --------
    >>> af = load_airframe()
    >>> dx = rigid_body_dynamics(0.0, np.zeros(12), np.array([af.hover_thrust_n, 0, 0, 0]), af)
    >>> bool(np.all(dx == 0.0))
    True
    """
    u1, u2, u3, u4 = np.asarray(u, dtype=float).tolist()
    s = np.asarray(x, dtype=float).tolist()
    stopped = (0.0, 0.0, 0.0, 0.0)  # rotor entries for the core; their lag is dropped
    wrench = (u1, u2, u3, u4, float(omega_r_radps))
    rhs = _plant_rhs(t, [*s[:N_RIGID], *stopped], stopped, _constants(params), wrench)
    return np.array(rhs[:N_RIGID])


def dynamics(t: float, x: np.ndarray, u: np.ndarray, params: Airframe) -> np.ndarray:
    """Full plant: eq 36 driven by four first-order-lag rotors (thrust bΩ², torque dΩ², eq 28).

    Python-control / ``solve_ivp`` convention ``dx = f(t, x, u, params)``. The ground is
    not modelled here (see :func:`project_ground_contact`).

    Parameters
    ----------
    t : float
        Time, s (unused).
    x : ndarray, shape (16,)
        Full state (:mod:`plant.state` layout; rotor speeds in :data:`~plant.state.ROTORS`).
    u : ndarray, shape (4,)
        Commanded rotor speeds Ω_cmd,1 … Ω_cmd,4, rad/s; clipped to
        ``[omega_min_radps, omega_max_radps]``.
    params : Airframe
        The vehicle.

    Returns
    -------
    ndarray, shape (16,)
        ``dx/dt``: the rigid-body entries from :func:`rigid_body_dynamics` with ``U`` from
        eq 28 and ``Ω_r`` from eq 25, the rotor entries ``(clip(Ω_cmd) − Ω)/τ_m``; with
        the airframe's ``linear_drag_nspm`` > 0, its drag in still air (``−k_dv v / m``)
        on the accelerations.
    """
    c = _constants(params)
    s = np.asarray(x, dtype=float).tolist()
    cmd = _clip_commands(np.asarray(u, dtype=float).tolist(), c)
    if c.drag_per_kg:
        return np.array(_plant_rhs_air(t, s, (cmd, _STILL_AIR), c))
    return np.array(_plant_rhs(t, s, cmd, c))


def project_ground_contact(x: np.ndarray, params: Airframe) -> np.ndarray:
    """Project a full state onto the admissible set above the ground ``z = 0``.

    Applied after each integration step (not a penalty spring, so no stiffness and no
    penetration):

    1. airborne (``z > 0``): unchanged;
    2. otherwise ``z := 0`` and a downward velocity ``ż < 0`` is removed (inelastic touch);
    3. if moreover the vertical thrust cannot lift the vehicle,
       ``U1 cos φ cos θ <= m g`` (eq 32), it is *resting*: it sits level on its gear
       (``φ = θ = 0``; ψ kept), and ground friction holds it, so all velocities and Euler
       rates are zero. Rotor speeds are never changed.

    Parameters
    ----------
    x : ndarray, shape (16,)
        Full state (:mod:`plant.state` layout).
    params : Airframe
        The vehicle (mass, g, thrust factor).

    Returns
    -------
    ndarray, shape (16,)
        The projected state (always a new array).
    """
    out = np.asarray(x, dtype=float).tolist()
    _ground_contact(out, _constants(params))
    return np.array(out)


def linearize(
    f: Callable[[float, np.ndarray, np.ndarray, _P], np.ndarray],
    x0: np.ndarray,
    u0: np.ndarray,
    params: _P,
    *,
    rel_step: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians ``A = ∂f/∂x``, ``B = ∂f/∂u`` at ``(x0, u0)`` by central finite differences.

    Component ``i`` is perturbed by ``±rel_step · max(1, |v_i|)``; the error is
    ``O(step²)`` (zero for quadratic terms such as the rotor thrust bΩ²).

    Parameters
    ----------
    f : callable
        Dynamics ``f(t, x, u, params)``, evaluated at ``t = 0``.
    x0, u0 : ndarray
        Operating point.
    params : object
        Passed to ``f``.
    rel_step : float, optional
        Relative perturbation.

    Returns
    -------
    A, B : ndarray
        Shapes ``(n, n)`` and ``(n, m)``.
    """
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)

    def jac(v0: np.ndarray, g: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        cols = []
        for i in range(v0.size):
            h = rel_step * max(1.0, abs(float(v0[i])))
            e = np.zeros_like(v0)
            e[i] = h
            cols.append((g(v0 + e) - g(v0 - e)) / (2.0 * h))
        return np.column_stack(cols)

    a = jac(x0, lambda xv: f(0.0, xv, u0, params))
    b = jac(u0, lambda uv: f(0.0, x0, uv, params))
    return a, b


def linearize_hover(airframe: Airframe) -> tuple[np.ndarray, np.ndarray]:
    """Linearise the full plant :func:`dynamics` about level hover (finite differences).

    Operating point: :func:`hover_state` at the origin, ``Ω_cmd = Ω = hover speed``.

    Returns
    -------
    A : ndarray, shape (16, 16)
        State matrix of the 16-entry state (:mod:`plant.state` layout), including the
        motor lag ``−1/τ_m`` and the thrust/moment sensitivity ``2bΩ`` to rotor speed.
    B : ndarray, shape (16, 4)
        Input matrix for the commanded rotor speeds, rad/s.
    """
    x0 = pack_state(hover_state(airframe))
    u0 = x0[ROTORS].copy()
    return linearize(dynamics, x0, u0, airframe)


def linearize_hover_rigid_body(airframe: Airframe) -> tuple[np.ndarray, np.ndarray]:
    """Linearise :func:`rigid_body_dynamics` about level hover, ``U0 = [m g, 0, 0, 0]``.

    Returns
    -------
    A : ndarray, shape (12, 12)
        State matrix of ``[x, y, z, ẋ, ẏ, ż, φ, θ, ψ, φ̇, θ̇, ψ̇]``.
    B : ndarray, shape (12, 4)
        Input matrix for the wrench deviation ``[U1, U2, U3, U4]`` (N, N m).

    Rows/columns :data:`~plant.state.EQ38_STATE_INDICES` of ``A`` and rows of ``B`` give the paper's
    eq-38 state and equal :func:`small_angle_model`.
    """
    u0 = np.array([airframe.hover_thrust_n, 0.0, 0.0, 0.0])
    return linearize(rigid_body_dynamics, np.zeros(N_RIGID), u0, airframe)


def small_angle_model(airframe: Airframe) -> tuple[np.ndarray, np.ndarray]:
    """The §2.4 small-angle linear model (sin α ≈ α, cos α ≈ 1 in eq 37) about hover.

    State (eq 38) ``[z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇]`` (m, m/s, rad, rad/s), input the deviation
    of ``[U1, U2, U3, U4]`` from ``[m g, 0, 0, 0]`` (N, N m, eq 39):
    ``z̈ = U1/m``, ``φ̈ = U2/I_x``, ``θ̈ = U3/I_y``, ``ψ̈ = U4/I_z``.

    Returns
    -------
    A : ndarray, shape (8, 8)
    B : ndarray, shape (8, 4)

    Examples
    --------
    >>> A, B = small_angle_model(load_airframe())
    >>> float(B[1, 0]), float(A[0, 1])
    (0.8333333333333334, 1.0)
    """
    a = np.zeros((8, 8))
    b = np.zeros((8, 4))
    gains = (
        1.0 / airframe.mass_kg,
        1.0 / airframe.ixx_kgm2,
        1.0 / airframe.iyy_kgm2,
        1.0 / airframe.izz_kgm2,
    )
    for k, gain in enumerate(gains):
        a[2 * k, 2 * k + 1] = 1.0
        b[2 * k + 1, k] = gain
    return a, b


class Quadcopter:
    """The simulated vehicle: an :class:`Airframe`, its state, RK4 and ground contact.

    Each :meth:`step` integrates :func:`dynamics` with one classic RK4 step (commands
    held constant) and then applies :func:`project_ground_contact`; both run on the
    float core of this module (module docstring, "Implementation").

    Parameters
    ----------
    airframe : Airframe, optional
        The vehicle; default :func:`~plant.airframe.load_airframe` (Table 1).
    state : QuadState, optional
        Initial state; default at rest on the ground at the origin, rotors stopped.

    Attributes
    ----------
    values : list of 16 float
        The current state's entries (:mod:`plant.state` layout: m, m/s, rad, rad/s), the
        live list the next step replaces (a plain attribute: the loop reads it every tick):
        read it, do not change it (:attr:`state_vector` is a copy).

    Examples
    --------
    >>> quad = Quadcopter()
    >>> for _ in range(100):
    ...     s = quad.step([0.0, 0.0, 0.0, 0.0], 0.001)
    >>> s.z_m, s.vz_mps, round(quad.t_s, 6)
    (0.0, 0.0, 0.1)
    """

    def __init__(self, airframe: Airframe | None = None, state: QuadState | None = None) -> None:
        self._airframe = load_airframe() if airframe is None else airframe
        c = self._c = _constants(self._airframe)
        # What each step reads of the constants, looked up once: a NamedTuple's fields are not
        # specialised by the interpreter (a lookup costs as much as a float operation, an
        # unpacking of all 17 as a few dozen), an exact tuple's unpacking is.
        self._step_c = tuple(c)
        self._dt_max, self._drag = 0.5 * c.tau, bool(c.drag_per_kg)
        self.values: list[float] = [0.0] * N_STATES
        self._state: QuadState | None = None  # built from the values on demand, then kept
        self._t_s = 0.0
        self.reset(state)

    @property
    def airframe(self) -> Airframe:
        """The vehicle's parameters."""
        return self._airframe

    @property
    def t_s(self) -> float:
        """Simulated time since the last :meth:`reset`, s."""
        return self._t_s

    @property
    def state(self) -> QuadState:
        """The current state as a :class:`QuadState`."""
        if self._state is None:
            self._state = state_from_values(self.values)
        return self._state

    @property
    def state_vector(self) -> np.ndarray:
        """A copy of the current 16-entry state vector (:mod:`plant.state` layout)."""
        return np.array(self.values)

    def reset(self, state: QuadState | None = None) -> None:
        """Set the state (default: at rest at the origin, rotors stopped) and time to 0.

        Raises
        ------
        SimulationError
            If a value is not finite, the vehicle starts below the ground (``z < 0``), or a
            rotor speed is negative.
        """
        x = pack_state(QuadState() if state is None else state)
        if not np.isfinite(x).all():
            raise SimulationError(f"Quadcopter.reset: state must be finite, got {state}")
        if x[_Z] < 0.0:
            raise SimulationError(f"Quadcopter.reset: z_m = {x[_Z]:g} m is below the ground z = 0")
        if (x[ROTORS] < 0.0).any():
            raise SimulationError(f"Quadcopter.reset: negative rotor speed in {x[ROTORS].tolist()}")
        self.values = x.tolist()
        self._state = None
        self._t_s = 0.0

    def step(self, omega_cmd: np.ndarray | Sequence[float], dt: float,
             wind: tuple[float, float, float] | None = None) -> QuadState:
        """Advance by ``dt`` with the rotor-speed commands held constant.

        Parameters
        ----------
        omega_cmd : array_like, shape (4,)
            Commanded rotor speeds Ω_cmd,1 … Ω_cmd,4, rad/s (clipped to the airframe's
            range by the motor model).
        dt : float
            Step, s; ``0 < dt <= motor_tau_s / 2`` so that RK4 resolves the motor lag.
        wind : tuple of 3 float, optional
            The air's velocity in E (m/s, x north, y west, z up; :mod:`plant.wind`), held
            over the step; it acts through the airframe's drag ``linear_drag_nspm``.
            None: still air.

        Returns
        -------
        QuadState
            The state at the new time.

        Raises
        ------
        SimulationError
            If ``omega_cmd`` is not four finite numbers, ``dt`` is not a valid step, or
            the state becomes non-finite.
        """
        self.advance(omega_cmd, dt, wind)
        return self.state

    def advance(self, omega_cmd: np.ndarray | Sequence[float], dt: float,
                wind: tuple[float, float, float] | None = None) -> None:
        """:meth:`step` without building the :class:`QuadState` of the new time (the loop reads
        :attr:`values` or :attr:`state` when it needs them). Same arguments (rad/s, s, m/s)
        and errors."""
        u = omega_cmd
        # The mixer's command (a tuple of four finite floats) checked here at the cost of a
        # sum, anything else by four_finite (which converts it, or says what is wrong).
        if not (type(u) is tuple and len(u) == 4 and type(u[0]) is type(u[1]) is type(u[2]) is type(u[3])
                is float and isfinite(u[0] + u[1] + u[2] + u[3])):
            u = self._command(omega_cmd)
        if not (0.0 < dt <= self._dt_max):  # also False for a NaN
            self._bad_step(dt)
        try:  # the steps clip the commands to the rotor range (the motor model's input)
            if wind is None and not self._drag:  # eq 36 as printed: no air
                x_next = still_air_step(self.values, u, dt, self._step_c)
            else:
                air = _STILL_AIR if wind is None else wind
                x_next = air_step(self.values, u, air, dt, self._step_c)
        except ValueError as exc:  # math.sin(inf) in a stage: the step diverged
            raise self._diverged(dt, str(exc)) from exc
        # A finite sum means every entry is finite; only otherwise look closer (overflow).
        if not isfinite(sum(x_next)) and not all(map(isfinite, x_next)):
            raise self._diverged(dt, str(x_next))
        if not x_next[_Z] > 0.0:  # on or below the ground (airborne: nothing to project)
            _ground_contact(x_next, self._c)
        self.values = x_next
        self._state = None
        self._t_s += dt

    def _bad_step(self, dt: float) -> NoReturn:
        raise SimulationError(
            f"Quadcopter.step: dt = {dt!r} s must be in (0, {0.5 * self._c.tau:g}] "
            "(at most half the motor time constant)"
        )

    def _diverged(self, dt: float, detail: str) -> SimulationError:
        return SimulationError(
            f"Quadcopter.step: state became non-finite at t = {self._t_s + dt:g} s: {detail}"
        )

    def _command(self, omega_cmd: np.ndarray | Sequence[float]) -> tuple[float, float, float, float]:
        """``omega_cmd`` as four finite floats, or :class:`SimulationError`."""
        return four_finite(omega_cmd, "Quadcopter.step: omega_cmd", lambda: f" rad/s at t = {self._t_s:g} s")
