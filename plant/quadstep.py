"""The quadcopter's RK4 step, written out in one function: the offline rig's hot path.

:func:`still_air_step` is ``rk4_step_16(_plant_rhs, t, x, _clip_commands(cmd, c), dt, c)`` of
:mod:`plant.quadcopter` (eq 36 and the motor lag, no drag) with the four stages of the
right-hand side and :func:`plant.integrate.rk4_step_16`'s stage points and update inlined:
the same operations on the same values in the same order, so the same result to the last
bit (``tests/plant/test_quadcopter.py`` checks it on random states), without the five calls
and the eight lists of 16 floats per step. The stage points skip the position (no
derivative reads it), and the derivatives that are state entries (velocities, Euler rates)
are the stage point's own values, named once (``b0``-``b2``, ``b6``-``b8`` of stage 2 are
its point's velocities and rates). The gyroscopic sum ``-Ω1 + Ω2 - Ω3 + Ω4`` is written
``Ω2 - Ω1 - Ω3 + Ω4``: IEEE subtraction is the addition of the negation, so the same
rounding without the negation. :func:`air_step` is the same step with the drag against
the air (``_plant_rhs_air``: a flight with wind or a drag).

It is plain Python on floats and imports only :mod:`math`, so it can also be compiled to a
C extension with mypyc (``mypyc plant/quadstep.py`` from the repository root; a C compiler
and the ``lint`` extra's mypy): Python then imports the extension instead of this file, and
the step runs on C doubles, the same IEEE operations and the same libm ``sin``/``cos`` as
here, so again the same result to the last bit (the same test holds the compiled step to
this source). Nothing needs the compiled step: it only makes the offline rig faster
(``bench/bench_rig.py`` says which one ran).
"""

from __future__ import annotations

from collections.abc import Sequence
from math import cos, sin


def still_air_step(x: Sequence[float], cmd: tuple[float, float, float, float], dt: float,
                   c: Sequence[float]) -> list[float]:
    """One RK4 step of eq 36 and the motor lag in still air (see the module docstring).

    Parameters
    ----------
    x : sequence of 16 float
        The state (:mod:`plant.state` layout: m, m/s, rad, rad/s).
    cmd : tuple of 4 float
        The rotor commands, rad/s; the step clips them to the rotor range ``[omega_min,
        omega_max]`` of ``c`` (the motor model's input, ``plant.quadcopter._clip_commands``).
    dt : float
        Step, s.
    c : sequence of 17 float
        The airframe's constants, ``plant.quadcopter._PlantConstants``.

    Returns
    -------
    list of 16 float
        The state after ``dt``.

    Raises
    ------
    ValueError
        ``math.sin`` of an infinite angle in a stage (the step diverged).
    """
    px, py, pz, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi, w1, w2, w3, w4 = x
    b, lb, d, mass, g, ix, iy, iz, iy_iz, iz_ix, ix_iy, jr, lo, hi, tau, _, _ = c
    c1, c2, c3, c4 = cmd
    # The motor model's input, clipped once (the command is held over the step): min(max(u, lo), hi)
    # as plant.quadcopter._clip_commands takes it (a NaN passes).
    c1 = lo if c1 < lo else hi if c1 > hi else c1
    c2 = lo if c2 < lo else hi if c2 > hi else c2
    c3 = lo if c3 < lo else hi if c3 > hi else c3
    c4 = lo if c4 < lo else hi if c4 > hi else c4
    half = 0.5 * dt
    # stage 1 at x: k1 = a*
    q1, q2, q3, q4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    sphi, cphi = sin(phi), cos(phi)
    sth, cth = sin(theta), cos(theta)
    spsi, cpsi = sin(psi), cos(psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (w2 - w1 - w3 + w4)
    a3 = (cphi * cpsi * sth + sphi * spsi) * a
    a4 = (cphi * sth * spsi - sphi * cpsi) * a
    a5 = cth * cphi * a - g
    a9 = (iy_iz * dtheta * dpsi + h * dtheta + lb * (q4 - q2)) / ix
    a10 = (iz_ix * dphi * dpsi - h * dphi + lb * (q3 - q1)) / iy
    a11 = (ix_iy * dphi * dtheta + d * (q1 - q2 + q3 - q4)) / iz
    a12 = (c1 - w1) / tau
    a13 = (c2 - w2) / tau
    a14 = (c3 - w3) / tau
    a15 = (c4 - w4) / tau
    # stage 2 at x + half k1: k2 = b* (b0-b2, b6-b8 are also the point's velocities and rates)
    b0, b1, b2 = vx + half * a3, vy + half * a4, vz + half * a5
    s_phi, s_th, s_psi = phi + half * dphi, theta + half * dtheta, psi + half * dpsi
    b6, b7, b8 = dphi + half * a9, dtheta + half * a10, dpsi + half * a11
    s1, s2, s3, s4 = w1 + half * a12, w2 + half * a13, w3 + half * a14, w4 + half * a15
    q1, q2, q3, q4 = s1 * s1, s2 * s2, s3 * s3, s4 * s4
    sphi, cphi = sin(s_phi), cos(s_phi)
    sth, cth = sin(s_th), cos(s_th)
    spsi, cpsi = sin(s_psi), cos(s_psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (s2 - s1 - s3 + s4)
    b3 = (cphi * cpsi * sth + sphi * spsi) * a
    b4 = (cphi * sth * spsi - sphi * cpsi) * a
    b5 = cth * cphi * a - g
    b9 = (iy_iz * b7 * b8 + h * b7 + lb * (q4 - q2)) / ix
    b10 = (iz_ix * b6 * b8 - h * b6 + lb * (q3 - q1)) / iy
    b11 = (ix_iy * b6 * b7 + d * (q1 - q2 + q3 - q4)) / iz
    b12 = (c1 - s1) / tau
    b13 = (c2 - s2) / tau
    b14 = (c3 - s3) / tau
    b15 = (c4 - s4) / tau
    # stage 3 at x + half k2: k3 = e* (e0-e2, e6-e8 likewise)
    e0, e1, e2 = vx + half * b3, vy + half * b4, vz + half * b5
    s_phi, s_th, s_psi = phi + half * b6, theta + half * b7, psi + half * b8
    e6, e7, e8 = dphi + half * b9, dtheta + half * b10, dpsi + half * b11
    s1, s2, s3, s4 = w1 + half * b12, w2 + half * b13, w3 + half * b14, w4 + half * b15
    q1, q2, q3, q4 = s1 * s1, s2 * s2, s3 * s3, s4 * s4
    sphi, cphi = sin(s_phi), cos(s_phi)
    sth, cth = sin(s_th), cos(s_th)
    spsi, cpsi = sin(s_psi), cos(s_psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (s2 - s1 - s3 + s4)
    e3 = (cphi * cpsi * sth + sphi * spsi) * a
    e4 = (cphi * sth * spsi - sphi * cpsi) * a
    e5 = cth * cphi * a - g
    e9 = (iy_iz * e7 * e8 + h * e7 + lb * (q4 - q2)) / ix
    e10 = (iz_ix * e6 * e8 - h * e6 + lb * (q3 - q1)) / iy
    e11 = (ix_iy * e6 * e7 + d * (q1 - q2 + q3 - q4)) / iz
    e12 = (c1 - s1) / tau
    e13 = (c2 - s2) / tau
    e14 = (c3 - s3) / tau
    e15 = (c4 - s4) / tau
    # stage 4 at x + dt k3, then x + dt/6 (k1 + 2 (k2 + k3) + k4)
    s_vx, s_vy, s_vz = vx + dt * e3, vy + dt * e4, vz + dt * e5
    s_phi, s_th, s_psi = phi + dt * e6, theta + dt * e7, psi + dt * e8
    s_dphi, s_dth, s_dpsi = dphi + dt * e9, dtheta + dt * e10, dpsi + dt * e11
    s1, s2, s3, s4 = w1 + dt * e12, w2 + dt * e13, w3 + dt * e14, w4 + dt * e15
    q1, q2, q3, q4 = s1 * s1, s2 * s2, s3 * s3, s4 * s4
    sphi, cphi = sin(s_phi), cos(s_phi)
    sth, cth = sin(s_th), cos(s_th)
    spsi, cpsi = sin(s_psi), cos(s_psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (s2 - s1 - s3 + s4)
    f3 = (cphi * cpsi * sth + sphi * spsi) * a
    f4 = (cphi * sth * spsi - sphi * cpsi) * a
    f5 = cth * cphi * a - g
    f9 = (iy_iz * s_dth * s_dpsi + h * s_dth + lb * (q4 - q2)) / ix
    f10 = (iz_ix * s_dphi * s_dpsi - h * s_dphi + lb * (q3 - q1)) / iy
    f11 = (ix_iy * s_dphi * s_dth + d * (q1 - q2 + q3 - q4)) / iz
    k6 = dt / 6.0
    return [
        px + k6 * (vx + 2.0 * (b0 + e0) + s_vx),
        py + k6 * (vy + 2.0 * (b1 + e1) + s_vy),
        pz + k6 * (vz + 2.0 * (b2 + e2) + s_vz),
        vx + k6 * (a3 + 2.0 * (b3 + e3) + f3),
        vy + k6 * (a4 + 2.0 * (b4 + e4) + f4),
        vz + k6 * (a5 + 2.0 * (b5 + e5) + f5),
        phi + k6 * (dphi + 2.0 * (b6 + e6) + s_dphi),
        theta + k6 * (dtheta + 2.0 * (b7 + e7) + s_dth),
        psi + k6 * (dpsi + 2.0 * (b8 + e8) + s_dpsi),
        dphi + k6 * (a9 + 2.0 * (b9 + e9) + f9),
        dtheta + k6 * (a10 + 2.0 * (b10 + e10) + f10),
        dpsi + k6 * (a11 + 2.0 * (b11 + e11) + f11),
        w1 + k6 * (a12 + 2.0 * (b12 + e12) + (c1 - s1) / tau),
        w2 + k6 * (a13 + 2.0 * (b13 + e13) + (c2 - s2) / tau),
        w3 + k6 * (a14 + 2.0 * (b14 + e14) + (c3 - s3) / tau),
        w4 + k6 * (a15 + 2.0 * (b15 + e15) + (c4 - s4) / tau),
    ]




def air_step(x: Sequence[float], cmd: tuple[float, float, float, float], wind: tuple[float, float, float],
             dt: float, c: Sequence[float]) -> list[float]:
    """:func:`still_air_step` with the translational drag against the air: ``rk4_step_16`` of
    ``plant.quadcopter._plant_rhs_air`` written out the same way (each stage's accelerations
    less ``k_dv/m (v - w)``, as there). ``wind`` is the air's velocity in E (m/s), held over
    the step; the other arguments, the result and the error as :func:`still_air_step`'s (the
    drag per mass is the constants' last entry).
    """
    px, py, pz, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi, w1, w2, w3, w4 = x
    b, lb, d, mass, g, ix, iy, iz, iy_iz, iz_ix, ix_iy, jr, lo, hi, tau, _, k = c
    wx, wy, wz = wind
    c1, c2, c3, c4 = cmd
    # The motor model's input, clipped once (the command is held over the step): min(max(u, lo), hi)
    # as plant.quadcopter._clip_commands takes it (a NaN passes).
    c1 = lo if c1 < lo else hi if c1 > hi else c1
    c2 = lo if c2 < lo else hi if c2 > hi else c2
    c3 = lo if c3 < lo else hi if c3 > hi else c3
    c4 = lo if c4 < lo else hi if c4 > hi else c4
    half = 0.5 * dt
    # stage 1 at x: k1 = a*
    q1, q2, q3, q4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    sphi, cphi = sin(phi), cos(phi)
    sth, cth = sin(theta), cos(theta)
    spsi, cpsi = sin(psi), cos(psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (w2 - w1 - w3 + w4)
    a3 = (cphi * cpsi * sth + sphi * spsi) * a - k * (vx - wx)
    a4 = (cphi * sth * spsi - sphi * cpsi) * a - k * (vy - wy)
    a5 = cth * cphi * a - g - k * (vz - wz)
    a9 = (iy_iz * dtheta * dpsi + h * dtheta + lb * (q4 - q2)) / ix
    a10 = (iz_ix * dphi * dpsi - h * dphi + lb * (q3 - q1)) / iy
    a11 = (ix_iy * dphi * dtheta + d * (q1 - q2 + q3 - q4)) / iz
    a12 = (c1 - w1) / tau
    a13 = (c2 - w2) / tau
    a14 = (c3 - w3) / tau
    a15 = (c4 - w4) / tau
    # stage 2 at x + half k1: k2 = b* (b0-b2, b6-b8 are also the point's velocities and rates)
    b0, b1, b2 = vx + half * a3, vy + half * a4, vz + half * a5
    s_phi, s_th, s_psi = phi + half * dphi, theta + half * dtheta, psi + half * dpsi
    b6, b7, b8 = dphi + half * a9, dtheta + half * a10, dpsi + half * a11
    s1, s2, s3, s4 = w1 + half * a12, w2 + half * a13, w3 + half * a14, w4 + half * a15
    q1, q2, q3, q4 = s1 * s1, s2 * s2, s3 * s3, s4 * s4
    sphi, cphi = sin(s_phi), cos(s_phi)
    sth, cth = sin(s_th), cos(s_th)
    spsi, cpsi = sin(s_psi), cos(s_psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (s2 - s1 - s3 + s4)
    b3 = (cphi * cpsi * sth + sphi * spsi) * a - k * (b0 - wx)
    b4 = (cphi * sth * spsi - sphi * cpsi) * a - k * (b1 - wy)
    b5 = cth * cphi * a - g - k * (b2 - wz)
    b9 = (iy_iz * b7 * b8 + h * b7 + lb * (q4 - q2)) / ix
    b10 = (iz_ix * b6 * b8 - h * b6 + lb * (q3 - q1)) / iy
    b11 = (ix_iy * b6 * b7 + d * (q1 - q2 + q3 - q4)) / iz
    b12 = (c1 - s1) / tau
    b13 = (c2 - s2) / tau
    b14 = (c3 - s3) / tau
    b15 = (c4 - s4) / tau
    # stage 3 at x + half k2: k3 = e* (e0-e2, e6-e8 likewise)
    e0, e1, e2 = vx + half * b3, vy + half * b4, vz + half * b5
    s_phi, s_th, s_psi = phi + half * b6, theta + half * b7, psi + half * b8
    e6, e7, e8 = dphi + half * b9, dtheta + half * b10, dpsi + half * b11
    s1, s2, s3, s4 = w1 + half * b12, w2 + half * b13, w3 + half * b14, w4 + half * b15
    q1, q2, q3, q4 = s1 * s1, s2 * s2, s3 * s3, s4 * s4
    sphi, cphi = sin(s_phi), cos(s_phi)
    sth, cth = sin(s_th), cos(s_th)
    spsi, cpsi = sin(s_psi), cos(s_psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (s2 - s1 - s3 + s4)
    e3 = (cphi * cpsi * sth + sphi * spsi) * a - k * (e0 - wx)
    e4 = (cphi * sth * spsi - sphi * cpsi) * a - k * (e1 - wy)
    e5 = cth * cphi * a - g - k * (e2 - wz)
    e9 = (iy_iz * e7 * e8 + h * e7 + lb * (q4 - q2)) / ix
    e10 = (iz_ix * e6 * e8 - h * e6 + lb * (q3 - q1)) / iy
    e11 = (ix_iy * e6 * e7 + d * (q1 - q2 + q3 - q4)) / iz
    e12 = (c1 - s1) / tau
    e13 = (c2 - s2) / tau
    e14 = (c3 - s3) / tau
    e15 = (c4 - s4) / tau
    # stage 4 at x + dt k3, then x + dt/6 (k1 + 2 (k2 + k3) + k4)
    s_vx, s_vy, s_vz = vx + dt * e3, vy + dt * e4, vz + dt * e5
    s_phi, s_th, s_psi = phi + dt * e6, theta + dt * e7, psi + dt * e8
    s_dphi, s_dth, s_dpsi = dphi + dt * e9, dtheta + dt * e10, dpsi + dt * e11
    s1, s2, s3, s4 = w1 + dt * e12, w2 + dt * e13, w3 + dt * e14, w4 + dt * e15
    q1, q2, q3, q4 = s1 * s1, s2 * s2, s3 * s3, s4 * s4
    sphi, cphi = sin(s_phi), cos(s_phi)
    sth, cth = sin(s_th), cos(s_th)
    spsi, cpsi = sin(s_psi), cos(s_psi)
    a = b * (q1 + q2 + q3 + q4) / mass
    h = jr * (s2 - s1 - s3 + s4)
    f3 = (cphi * cpsi * sth + sphi * spsi) * a - k * (s_vx - wx)
    f4 = (cphi * sth * spsi - sphi * cpsi) * a - k * (s_vy - wy)
    f5 = cth * cphi * a - g - k * (s_vz - wz)
    f9 = (iy_iz * s_dth * s_dpsi + h * s_dth + lb * (q4 - q2)) / ix
    f10 = (iz_ix * s_dphi * s_dpsi - h * s_dphi + lb * (q3 - q1)) / iy
    f11 = (ix_iy * s_dphi * s_dth + d * (q1 - q2 + q3 - q4)) / iz
    k6 = dt / 6.0
    return [
        px + k6 * (vx + 2.0 * (b0 + e0) + s_vx),
        py + k6 * (vy + 2.0 * (b1 + e1) + s_vy),
        pz + k6 * (vz + 2.0 * (b2 + e2) + s_vz),
        vx + k6 * (a3 + 2.0 * (b3 + e3) + f3),
        vy + k6 * (a4 + 2.0 * (b4 + e4) + f4),
        vz + k6 * (a5 + 2.0 * (b5 + e5) + f5),
        phi + k6 * (dphi + 2.0 * (b6 + e6) + s_dphi),
        theta + k6 * (dtheta + 2.0 * (b7 + e7) + s_dth),
        psi + k6 * (dpsi + 2.0 * (b8 + e8) + s_dpsi),
        dphi + k6 * (a9 + 2.0 * (b9 + e9) + f9),
        dtheta + k6 * (a10 + 2.0 * (b10 + e10) + f10),
        dpsi + k6 * (a11 + 2.0 * (b11 + e11) + f11),
        w1 + k6 * (a12 + 2.0 * (b12 + e12) + (c1 - s1) / tau),
        w2 + k6 * (a13 + 2.0 * (b13 + e13) + (c2 - s2) / tau),
        w3 + k6 * (a14 + 2.0 * (b14 + e14) + (c3 - s3) / tau),
        w4 + k6 * (a15 + 2.0 * (b15 + e15) + (c4 - s4) / tau),
    ]


