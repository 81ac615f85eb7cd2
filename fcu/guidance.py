"""The outer loop above the paper's laws: position → velocity → attitude and altitude setpoints.

As PX4's position controller sits above its attitude controller, :class:`Guidance` turns
a :class:`fcu.setpoints.Target` into the setpoint the paper's four laws fly (roll, pitch,
yaw in rad, z in m up), so every mode flies through the same attitude and altitude laws
that ``stepcmd`` grades. Paper frame throughout (:mod:`fcu.setpoints`): x north, y west,
z up, yaw counter-clockwise.

Two stages, each run every :data:`GUIDANCE_PERIOD_S` of simulated time:

1. **Reference** (:func:`slew`, :func:`approach_speed`, :func:`jerk_limited_acceleration`):
   a position and velocity reference ``(p_ref, v_ref)`` moves toward the target with the
   speed, acceleration and jerk limits: horizontally ``MPC_XY_VEL_MAX`` (a mode's cruise
   speed below that), ``MPC_ACC_HOR`` and ``MPC_JERK_AUTO``; vertically
   ``MPC_Z_VEL_MAX_UP``/``_DN`` and ``MPC_ACC_UP_MAX``/``MPC_ACC_DOWN_MAX``. Toward a
   position the speed is ``min(limit, sqrt(a d), k d)`` for the distance ``d`` left: the
   stop needs at most half the acceleration limit on the square-root branch and at most
   the limit on the linear one, which leaves room for the jerk-limited ramps, so the
   reference arrives without overshoot (``tests/fcu/test_guidance.py``: within 1 mm). No
   position or velocity: the reference brakes and holds where it stopped; HOLD's braking
   distance from a speed ``v`` is PX4's ``v²/(2·MPC_ACC_HOR) + v·MPC_ACC_HOR/(2·MPC_JERK_AUTO)``
   (5.3 m from 5.1 m/s at the defaults).
2. **Tracking**: vertically the reference height *is* the paper's z setpoint (its
   altitude law is the vertical position loop). Horizontally, PX4's cascade:
   ``v_sp = v_ref + MPC_XY_P (p_ref − p)`` (within the speed limit), then
   ``a = a_ref + MPC_XY_VEL_P_ACC (v_sp − v) + MPC_XY_VEL_I_ACC ∫(v_sp − v)``, limited
   to ``g tan(MPC_TILTMAX_AIR)``, and the tilt that gives that acceleration at the
   current heading with the vertical thrust cancelling gravity (eq 36 solved at ż̈ = 0): ``θ = atan(a_f / g)``,
   ``φ = atan(−a_l cos θ / g)`` for ``a_f``, ``a_l`` along the heading and to its left.

The vehicle's state is read as :class:`plant.state.QuadState` (position, velocity and
heading, paper frame). Yaw: a target heading is approached at ``MPC_YAWRAUTO_MAX``, a yaw rate integrated,
and neither holds the heading; the yaw setpoint is kept continuous (no wrap).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from fcu.setpoints import Target
from plant.state import QuadState

#: The outer loop runs at this period of simulated time (s): PX4 runs its position
#: controller at 50–100 Hz, well below the attitude loop.
GUIDANCE_PERIOD_S = 0.01
#: Gain of the linear branch of the approach speed, 1/s (see :func:`approach_speed`).
APPROACH_GAIN_PER_S = 1.5
#: The reference is kept within this distance of the vehicle (m): a vehicle that cannot
#: follow (tilt-limited) is not chased by a reference running away from it.
LEASH_M = 5.0


@dataclass(frozen=True)
class GuidanceLimits:
    """The outer loop's limits and gains (PX4's names).

    Attributes
    ----------
    xy_vel_max_mps : float
        ``MPC_XY_VEL_MAX``: horizontal speed limit, m/s.
    z_vel_up_mps, z_vel_dn_mps : float
        ``MPC_Z_VEL_MAX_UP`` / ``_DN``: climb and descent speed limits, m/s.
    acc_hor_mps2 : float
        ``MPC_ACC_HOR``: horizontal acceleration limit of the reference, m/s².
    acc_up_mps2, acc_dn_mps2 : float
        ``MPC_ACC_UP_MAX`` / ``MPC_ACC_DOWN_MAX``: vertical acceleration limits, m/s².
    tilt_max_rad : float
        ``MPC_TILTMAX_AIR``: tilt limit of the outer loop's attitude, rad.
    xy_p : float
        ``MPC_XY_P``: horizontal position gain, 1/s.
    xy_vel_p, xy_vel_i : float
        ``MPC_XY_VEL_P_ACC`` (1/s), ``MPC_XY_VEL_I_ACC`` (1/s²): velocity loop gains.
    yaw_rate_max_radps : float
        ``MPC_YAWRAUTO_MAX``: yaw rate toward a target heading, rad/s.
    jerk_mps3 : float
        ``MPC_JERK_AUTO``: jerk limit of the horizontal reference, m/s³.
    g_mps2 : float
        Gravity, m/s².
    """

    xy_vel_max_mps: float = 12.0
    z_vel_up_mps: float = 3.0
    z_vel_dn_mps: float = 1.5
    acc_hor_mps2: float = 3.0
    acc_up_mps2: float = 4.0
    acc_dn_mps2: float = 3.0
    tilt_max_rad: float = math.radians(45.0)
    xy_p: float = 0.95
    xy_vel_p: float = 1.8
    xy_vel_i: float = 0.4
    yaw_rate_max_radps: float = math.radians(45.0)
    jerk_mps3: float = 8.0
    g_mps2: float = 9.81

    @classmethod
    def from_params(cls, get: Callable[[str], float | int], g_mps2: float) -> GuidanceLimits:
        """The limits from the parameter values (``get(name)``, PX4 units: deg, deg/s)."""
        return cls(xy_vel_max_mps=float(get("MPC_XY_VEL_MAX")), z_vel_up_mps=float(get("MPC_Z_VEL_MAX_UP")),
                   z_vel_dn_mps=float(get("MPC_Z_VEL_MAX_DN")), acc_hor_mps2=float(get("MPC_ACC_HOR")),
                   acc_up_mps2=float(get("MPC_ACC_UP_MAX")), acc_dn_mps2=float(get("MPC_ACC_DOWN_MAX")),
                   tilt_max_rad=math.radians(float(get("MPC_TILTMAX_AIR"))), xy_p=float(get("MPC_XY_P")),
                   xy_vel_p=float(get("MPC_XY_VEL_P_ACC")), xy_vel_i=float(get("MPC_XY_VEL_I_ACC")),
                   yaw_rate_max_radps=math.radians(float(get("MPC_YAWRAUTO_MAX"))),
                   jerk_mps3=float(get("MPC_JERK_AUTO")), g_mps2=float(g_mps2))


def approach_speed(distance_m: float, limit_mps: float, acc_mps2: float) -> float:
    """Speed (m/s, ≥ 0) toward a point ``distance_m`` away that stops there without overshoot.

    ``min(limit, sqrt(a d), k d)`` with ``k`` = :data:`APPROACH_GAIN_PER_S`: on the
    square-root branch the deceleration is ``a/2``, on the linear one ``k² d ≤ a`` (it
    starts where ``k d = sqrt(a d)``), so a reference slewed at ``a`` can follow it.
    """
    d = max(distance_m, 0.0)
    return min(limit_mps, math.sqrt(acc_mps2 * d), APPROACH_GAIN_PER_S * d)


def slew(value: float, toward: float, max_step: float) -> float:
    """``value`` moved toward ``toward`` by at most ``max_step`` (≥ 0)."""
    if toward > value + max_step:
        return value + max_step
    if toward < value - max_step:
        return value - max_step
    return toward


def nearest_angle(angle_rad: float, reference_rad: float) -> float:
    """``angle_rad`` plus the multiple of 2π that puts it within π of ``reference_rad``."""
    return reference_rad + (angle_rad - reference_rad + math.pi) % (2.0 * math.pi) - math.pi


def tilt_for_acceleration(ax_mps2: float, ay_mps2: float, yaw_rad: float, g_mps2: float
                          ) -> tuple[float, float]:
    """Roll and pitch (rad, paper frame) that accelerate the vehicle by ``(ax, ay)`` (m/s²,
    x north, y west) at heading ``yaw_rad`` with the vertical thrust carrying the weight.

    From eq 36 at ż̈ = 0: along the heading ``a_f = g tan θ``, to its left
    ``a_l = −g tan φ / cos θ``.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    a_f = c * ax_mps2 + s * ay_mps2
    a_l = -s * ax_mps2 + c * ay_mps2
    pitch = math.atan2(a_f, g_mps2)
    roll = math.atan2(-a_l * math.cos(pitch), g_mps2)
    return roll, pitch


def jerk_limited_acceleration(dv: tuple[float, float], a: tuple[float, float], acc_max: float,
                              jerk_max: float, dt: float) -> tuple[float, float]:
    """The reference's next acceleration (m/s², 2-D) toward closing the velocity error ``dv`` (m/s).

    The demand is ``min(acc_max, sqrt(2 J e))`` along the error, ``e`` being what is left
    of it once the acceleration now held (``a``) is ramped down to zero at the jerk limit
    ``J`` (that ramp still adds ``|a|²/(2 J)``), so the velocity arrives without
    overshoot; the acceleration moves toward the demand by at most ``J dt``.
    """
    ex, ey = dv
    ax, ay = a
    a_now = math.hypot(ax, ay)
    e = math.hypot(ex, ey)
    if e > 1e-12:
        ux, uy = ex / e, ey / e
        ahead = e - a_now * a_now / (2.0 * jerk_max)  # the ramp-down's share of the error
        mag = math.copysign(min(acc_max, math.sqrt(2.0 * jerk_max * abs(ahead))), ahead)
        tx, ty = ux * mag, uy * mag
    else:
        tx = ty = 0.0
    step = jerk_max * dt
    cx, cy = tx - ax, ty - ay
    c = math.hypot(cx, cy)
    if c > step:
        cx, cy = cx * step / c, cy * step / c
    ax, ay = ax + cx, ay + cy
    # The ramp-down does not reach zero in whole steps: never step past the velocity error.
    if ax * ax + ay * ay > 0.0 and (ax * dt) ** 2 + (ay * dt) ** 2 > e * e and ax * ex + ay * ey > 0.0:
        scale = e / (math.hypot(ax, ay) * dt)
        ax, ay = ax * scale, ay * scale
    return ax, ay


class Guidance:
    """The outer loop's state: references, velocity integral, yaw setpoint (module docstring).

    Parameters
    ----------
    limits : GuidanceLimits
        Limits and gains (replace :attr:`limits` to change them).
    """

    def __init__(self, limits: GuidanceLimits) -> None:
        self.limits = limits
        #: Position reference (m) and velocity reference (m/s), paper frame.
        self.p_ref = [0.0, 0.0, 0.0]
        self.v_ref = [0.0, 0.0, 0.0]
        self._a_ref = (0.0, 0.0)
        self._integral = [0.0, 0.0]
        self.yaw_sp = 0.0
        #: Horizontal speed limit of the current target (m/s; None: ``MPC_XY_VEL_MAX``).
        self.cruise_mps: float | None = None

    def reset(self, kin: QuadState, yaw_sp: float) -> None:
        """Start from the vehicle's state: the references at its position and velocity (so a
        moving vehicle brakes from its speed), no integral, yaw setpoint ``yaw_sp``."""
        self.p_ref = [kin.x_m, kin.y_m, kin.z_m]
        self.v_ref = [kin.vx_mps, kin.vy_mps, kin.vz_mps]
        self._a_ref = (0.0, 0.0)
        self._integral = [0.0, 0.0]
        self.yaw_sp = yaw_sp

    def hold_on_ground(self, kin: QuadState, ground_z_m: float) -> None:
        """On the ground: the horizontal reference stays with the vehicle (nothing to fly
        against the ground contact) and the height reference not below ``ground_z_m`` (m)."""
        p, v = self.p_ref, self.v_ref
        p[0], p[1] = kin.x_m, kin.y_m
        v[0] = v[1] = 0.0
        self._integral = [0.0, 0.0]
        if p[2] < ground_z_m:
            p[2] = ground_z_m
            v[2] = max(v[2], 0.0)

    def update(self, target: Target, kin: QuadState, dt: float, *, horizontal: bool = True
               ) -> tuple[float, float, float, float]:
        """One outer-loop period ``dt`` (s): the setpoint ``(roll, pitch, yaw, z)`` (rad, m up).

        ``horizontal=False`` leaves roll and pitch 0 and does not move the horizontal
        reference (a caller that sets the tilt itself, ALTCTL).
        """
        lim = self.limits
        if horizontal:
            roll, pitch = self._horizontal(target, kin, dt, lim)
        else:
            roll = pitch = 0.0
        z_sp = self._vertical(target, kin, dt, lim)
        return roll, pitch, self._yaw(target, kin, dt, lim), z_sp

    def _horizontal(self, target: Target, kin: QuadState, dt: float, lim: GuidanceLimits
                    ) -> tuple[float, float]:
        p, v = self.p_ref, self.v_ref
        limit = lim.xy_vel_max_mps if self.cruise_mps is None else min(self.cruise_mps, lim.xy_vel_max_mps)
        if target.x_m is not None and target.y_m is not None:
            ex, ey = target.x_m - p[0], target.y_m - p[1]
            dist = math.hypot(ex, ey)
            speed = approach_speed(dist, limit, lim.acc_hor_mps2)
            vdx, vdy = (ex / dist * speed, ey / dist * speed) if dist > 1e-9 else (0.0, 0.0)
            if target.vx_mps is not None and target.vy_mps is not None:  # feed-forward of a moving point
                vdx, vdy = vdx + target.vx_mps, vdy + target.vy_mps
                speed = math.hypot(vdx, vdy)
                if speed > limit:
                    vdx, vdy = vdx * limit / speed, vdy * limit / speed
        elif target.vx_mps is not None and target.vy_mps is not None:
            vdx, vdy = target.vx_mps, target.vy_mps
            speed = math.hypot(vdx, vdy)
            if speed > limit:
                vdx, vdy = vdx * limit / speed, vdy * limit / speed
        else:
            vdx = vdy = 0.0
        self._a_ref = ax_ref, ay_ref = jerk_limited_acceleration(
            (vdx - v[0], vdy - v[1]), self._a_ref, lim.acc_hor_mps2, lim.jerk_mps3, dt)
        v[0] += ax_ref * dt
        v[1] += ay_ref * dt
        p[0] += v[0] * dt
        p[1] += v[1] * dt
        # Keep the reference on its leash: a vehicle that cannot follow is waited for.
        lx, ly = p[0] - kin.x_m, p[1] - kin.y_m
        lead = math.hypot(lx, ly)
        if lead > LEASH_M:
            p[0], p[1] = kin.x_m + lx * LEASH_M / lead, kin.y_m + ly * LEASH_M / lead
        # PX4's velocity setpoint, within the speed limit: a vehicle lagging its reference
        # catches up at the limit, not above it.
        spx = v[0] + lim.xy_p * (p[0] - kin.x_m)
        spy = v[1] + lim.xy_p * (p[1] - kin.y_m)
        sp = math.hypot(spx, spy)
        if sp > limit:
            spx, spy = spx * limit / sp, spy * limit / sp
        vsx, vsy = spx - kin.vx_mps, spy - kin.vy_mps
        ax = self._a_ref[0] + lim.xy_vel_p * vsx + lim.xy_vel_i * self._integral[0]
        ay = self._a_ref[1] + lim.xy_vel_p * vsy + lim.xy_vel_i * self._integral[1]
        a_max = lim.g_mps2 * math.tan(lim.tilt_max_rad)
        a = math.hypot(ax, ay)
        if a > a_max:  # saturated: limit the acceleration and do not wind the integral up
            ax, ay = ax * a_max / a, ay * a_max / a
        else:
            self._integral[0] += vsx * dt
            self._integral[1] += vsy * dt
        return tilt_for_acceleration(ax, ay, kin.yaw_rad, lim.g_mps2)

    def _vertical(self, target: Target, kin: QuadState, dt: float, lim: GuidanceLimits) -> float:
        p, v = self.p_ref, self.v_ref
        if target.z_m is not None:
            e = target.z_m - p[2]
            up = e >= 0.0
            speed = approach_speed(abs(e), lim.z_vel_up_mps if up else lim.z_vel_dn_mps,
                                   lim.acc_up_mps2 if up else lim.acc_dn_mps2)
            vd = speed if up else -speed
            if target.vz_mps is not None:  # feed-forward
                vd = min(max(vd + target.vz_mps, -lim.z_vel_dn_mps), lim.z_vel_up_mps)
        elif target.vz_mps is not None:
            vd = min(max(target.vz_mps, -lim.z_vel_dn_mps), lim.z_vel_up_mps)
        else:
            vd = 0.0
        # Speeding up or slowing down decides the limit: up-acceleration when ż̈ > 0.
        acc = lim.acc_up_mps2 if vd > v[2] else lim.acc_dn_mps2
        v[2] = slew(v[2], vd, acc * dt)
        p[2] += v[2] * dt
        lead = p[2] - kin.z_m
        if abs(lead) > LEASH_M:
            p[2] = kin.z_m + math.copysign(LEASH_M, lead)
        return p[2]

    def _yaw(self, target: Target, kin: QuadState, dt: float, lim: GuidanceLimits) -> float:
        if target.yaw_rad is not None:
            goal = nearest_angle(target.yaw_rad, self.yaw_sp)
            self.yaw_sp = slew(self.yaw_sp, goal, lim.yaw_rate_max_radps * dt)
        elif target.yaw_rate_radps is not None:
            self.yaw_sp += target.yaw_rate_radps * dt
        return self.yaw_sp
