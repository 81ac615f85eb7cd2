"""Paper frame (x fwd, y left, z up; FLU) ⇄ MAVLink (NED, FRD)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mavlink_bridge.frames import (
    euler_from_quaternion,
    frd_euler_from_paper,
    frd_quaternion_from_paper,
    global_from_local,
    heading_cdeg,
    local_from_global,
    ned_from_paper,
    normalized_quaternion,
    north_east_from_heading,
    paper_euler_from_frd,
    paper_euler_from_frd_quaternion,
    paper_from_ned,
    quaternion_from_euler,
    wrap_pi,
    z_up_from_down,
)

T = np.diag([1.0, -1.0, -1.0])  # FLU <-> FRD and (x fwd, y left, z up) <-> NED


def _rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _rot_quat(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


angle = st.floats(-3.0, 3.0)
pitch_angle = st.floats(-1.5, 1.5)


def test_positions_and_velocities_known_values() -> None:
    assert ned_from_paper(1.0, 2.0, 3.0) == (1.0, -2.0, -3.0)  # forward = north, left = west, up = -down
    assert paper_from_ned(*ned_from_paper(1.0, 2.0, 3.0)) == (1.0, 2.0, 3.0)
    assert z_up_from_down(-2.5) == 2.5


def test_euler_known_values() -> None:
    # A left (counter-clockwise from above) yaw in the paper frame is a negative compass yaw.
    assert frd_euler_from_paper(0.0, 0.0, math.pi / 2) == (0.0, -0.0, -math.pi / 2)
    # Nose up is positive pitch in FRD; in FLU (y left) nose up is a negative rotation about y.
    assert frd_euler_from_paper(0.1, -0.2, 0.3) == (0.1, 0.2, -0.3)
    assert paper_euler_from_frd(*frd_euler_from_paper(0.1, 0.2, 0.3)) == (0.1, 0.2, 0.3)


def test_quaternion_known_values() -> None:
    assert quaternion_from_euler(0.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)
    w, x, y, z = quaternion_from_euler(0.0, 0.0, math.pi / 2)
    assert (w, x, y, z) == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)))
    w, x, y, z = frd_quaternion_from_paper(math.pi / 2, 0.0, 0.0)  # roll is the same in both
    assert (w, x, y, z) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0))


@given(angle, pitch_angle, angle)
def test_frd_rotation_is_the_half_turn_conjugate_of_the_paper_rotation(roll: float, pitch: float,
                                                                       yaw: float) -> None:
    # R_FRD (from FRD Euler angles) == T R_FLU T: the conversion is exact, not an approximation.
    r_flu = _rot_zyx(roll, pitch, yaw)
    r_frd = _rot_zyx(*frd_euler_from_paper(roll, pitch, yaw))
    np.testing.assert_allclose(r_frd, T @ r_flu @ T, atol=1e-12)
    np.testing.assert_allclose(_rot_quat(frd_quaternion_from_paper(roll, pitch, yaw)), r_frd, atol=1e-12)


@given(angle, pitch_angle, angle)
def test_euler_quaternion_round_trip(roll: float, pitch: float, yaw: float) -> None:
    back = euler_from_quaternion(quaternion_from_euler(roll, pitch, yaw))
    assert back == pytest.approx((roll, pitch, yaw), abs=1e-9)
    assert paper_euler_from_frd_quaternion(frd_quaternion_from_paper(roll, pitch, yaw)) == pytest.approx(
        (roll, pitch, yaw), abs=1e-9)


@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(-1e6, 1e6))
def test_position_round_trip(x: float, y: float, z: float) -> None:
    assert paper_from_ned(*ned_from_paper(x, y, z)) == (x, y, z)


def test_normalized_quaternion_refuses_non_rotations() -> None:
    assert normalized_quaternion((1.0, 0.0, 0.0, 0.0)) == (1.0, 0.0, 0.0, 0.0)
    assert normalized_quaternion((1.005, 0.0, 0.0, 0.0)) == (1.0, 0.0, 0.0, 0.0)  # renormalised
    assert normalized_quaternion((0.0, 0.0, 0.0, 0.0)) is None
    assert normalized_quaternion((2.0, 0.0, 0.0, 0.0)) is None
    assert normalized_quaternion((math.nan, 0.0, 0.0, 1.0)) is None
    assert normalized_quaternion((math.inf, 0.0, 0.0, 1.0)) is None
    assert normalized_quaternion((1.0, 0.0, 0.0)) is None


def test_global_from_local_flat_earth() -> None:
    home = (47.0, 8.0, 488.0)
    lat, lon, alt = global_from_local(1000.0, 0.0, 10.0, home)
    assert lat - 47.0 == pytest.approx(math.degrees(1000.0 / 6378137.0))
    assert (lon, alt) == (8.0, 498.0)
    _, lon, _ = global_from_local(0.0, 1000.0, 0.0, home)
    assert lon - 8.0 == pytest.approx(math.degrees(1000.0 / (6378137.0 * math.cos(math.radians(47.0)))))


def test_heading_and_wrap() -> None:
    assert heading_cdeg(0.0) == 0
    assert heading_cdeg(math.pi / 2) == 9000
    assert heading_cdeg(-math.pi / 2) == 27000
    assert heading_cdeg(math.nan) == 0
    assert wrap_pi(3 * math.pi) == pytest.approx(-math.pi)


HOMES = st.tuples(st.floats(-80.0, 80.0), st.floats(-180.0, 180.0), st.floats(-100.0, 5000.0))
OFFSETS = st.floats(-5000.0, 5000.0)


@given(OFFSETS, OFFSETS, st.floats(-500.0, 500.0), HOMES)
def test_local_global_round_trip(north: float, east: float, up: float,
                                 home: tuple[float, float, float]) -> None:
    back = local_from_global(*global_from_local(north, east, up, home), home)
    assert back == pytest.approx((north, east, up), abs=1e-6)


def test_local_from_global_known_values() -> None:
    home = (47.397742, 8.545594, 488.0)
    # 1e-3 deg of latitude is R·π/180·1e-3 = 111.32 m; of longitude, that × cos 47.4° = 75.34 m.
    north, east, up = local_from_global(47.398742, 8.546594, 498.0, home)
    assert (north, east, up) == pytest.approx((111.319, 75.353, 10.0), abs=1e-3)
    # Across the antimeridian: 0.002° of longitude east of 179.999° is near, not 360° away.
    _, east, _ = local_from_global(0.0, -179.999, 0.0, (0.0, 179.999, 0.0))
    assert east == pytest.approx(222.64, abs=0.01)


def test_north_east_from_heading() -> None:
    assert north_east_from_heading(1.0, 0.0, 0.0) == pytest.approx((1.0, 0.0))
    assert north_east_from_heading(1.0, 0.0, math.pi / 2) == pytest.approx((0.0, 1.0))  # facing east
    assert north_east_from_heading(0.0, 1.0, math.pi / 2) == pytest.approx((-1.0, 0.0))  # right = south
    assert north_east_from_heading(2.0, 1.0, math.pi) == pytest.approx((-2.0, -1.0))
