"""The outer loop's pure parts: approach speed, slewing, tilt for an acceleration, the references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fcu.guidance import (
    APPROACH_GAIN_PER_S,
    Guidance,
    GuidanceLimits,
    approach_speed,
    nearest_angle,
    slew,
    tilt_for_acceleration,
)
from fcu.setpoints import Target
from plant.airframe import load_airframe
from plant.quadcopter import rigid_body_dynamics
from plant.state import QuadState


@given(st.floats(0.0, 500.0), st.floats(0.1, 20.0), st.floats(0.5, 15.0))
def test_approach_speed_is_within_the_limit_and_stops_without_overshoot(d: float, limit: float,
                                                                        acc: float) -> None:
    v = approach_speed(d, limit, acc)
    assert 0.0 <= v <= limit
    # The deceleration the profile needs where it is: at most the limit on either branch.
    if 0.0 < v < limit:
        need = v * v / (2.0 * d) if v == pytest.approx(math.sqrt(acc * d)) else APPROACH_GAIN_PER_S * v
        assert need <= acc * (1 + 1e-9)


def test_a_reference_slewed_at_the_limit_arrives_without_overshoot() -> None:
    g = Guidance(GuidanceLimits())
    kin = QuadState(z_m=5.0)
    g.reset(kin, 0.0)
    dt = 0.01
    peak = 0.0
    for _ in range(3000):
        kin = QuadState(x_m=g.p_ref[0], y_m=g.p_ref[1], z_m=g.p_ref[2], vx_mps=g.v_ref[0], vy_mps=g.v_ref[1],
                         vz_mps=g.v_ref[2])
        g.update(Target(x_m=30.0, y_m=0.0, z_m=10.0), kin, dt)
        peak = max(peak, g.p_ref[0])
        assert math.hypot(g.v_ref[0], g.v_ref[1]) <= GuidanceLimits().xy_vel_max_mps + 1e-9
        assert -GuidanceLimits().z_vel_dn_mps - 1e-9 <= g.v_ref[2] <= GuidanceLimits().z_vel_up_mps + 1e-9
    assert g.p_ref[0] == pytest.approx(30.0, abs=1e-3) and peak <= 30.0 + 1e-3
    assert g.p_ref[2] == pytest.approx(10.0, abs=1e-3)


def test_braking_from_speed_takes_px4s_distance() -> None:
    """v²/(2a) + v a/(2 j): the deceleration ramps up at the jerk limit, then holds at a."""
    lim = GuidanceLimits(acc_hor_mps2=3.0, jerk_mps3=8.0)
    g = Guidance(lim)
    g.reset(QuadState(z_m=5.0, vx_mps=6.0), 0.0)
    dt = 0.001
    for _ in range(5000):
        g.update(Target(), QuadState(x_m=g.p_ref[0], z_m=5.0, vx_mps=g.v_ref[0]), dt)
    assert g.v_ref[0] == pytest.approx(0.0, abs=1e-9)
    assert g.p_ref[0] == pytest.approx(6.0**2 / (2 * 3.0) + 6.0 * 3.0 / (2 * 8.0), abs=0.1)


def test_slew_and_nearest_angle() -> None:
    assert slew(0.0, 1.0, 0.25) == 0.25 and slew(0.0, -1.0, 0.25) == -0.25 and slew(0.9, 1.0, 0.25) == 1.0
    assert nearest_angle(-math.pi + 0.1, math.pi - 0.1) == pytest.approx(math.pi + 0.1)
    assert nearest_angle(0.5, 4 * math.pi) == pytest.approx(4 * math.pi + 0.5)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0, math.pi])
@pytest.mark.parametrize(("ax", "ay"), [(2.0, 0.0), (0.0, -3.0), (1.5, 2.5)])
def test_the_tilt_gives_that_acceleration_on_the_plant(yaw: float, ax: float, ay: float) -> None:
    """The tilt from :func:`tilt_for_acceleration` with U1 = m g/(cos φ cos θ) accelerates the
    6-DOF model (eq 36) by exactly (ax, ay) with no vertical acceleration."""
    af = load_airframe()
    roll, pitch = tilt_for_acceleration(ax, ay, yaw, af.g_mps2)
    u1 = af.mass_kg * af.g_mps2 / (math.cos(roll) * math.cos(pitch))
    x = np.zeros(12)
    x[2], x[6], x[7], x[8] = 10.0, roll, pitch, yaw
    deriv = rigid_body_dynamics(0.0, x, np.array([u1, 0.0, 0.0, 0.0]), af)
    assert deriv[3] == pytest.approx(ax, abs=1e-9) and deriv[4] == pytest.approx(ay, abs=1e-9)
    assert deriv[5] == pytest.approx(0.0, abs=1e-9)


def test_a_velocity_with_a_position_is_its_feed_forward() -> None:
    """A point moving at 2 m/s (position and velocity both given) is followed at its speed."""
    g = Guidance(GuidanceLimits())
    g.reset(QuadState(z_m=5.0), 0.0)
    dt = 0.01
    for k in range(2000):
        t = k * dt
        kin = QuadState(x_m=g.p_ref[0], y_m=g.p_ref[1], z_m=g.p_ref[2], vx_mps=g.v_ref[0], vy_mps=g.v_ref[1],
                        vz_mps=g.v_ref[2])
        g.update(Target(x_m=2.0 * t, y_m=0.0, z_m=5.0, vx_mps=2.0, vy_mps=0.0), kin, dt)
    assert g.v_ref[0] == pytest.approx(2.0, abs=1e-3)
    assert g.p_ref[0] == pytest.approx(2.0 * 1999 * dt, abs=0.05)
