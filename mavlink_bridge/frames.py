"""The one conversion between the paper's frame and MAVLink's (NED, FRD).

Paper frame (``fcu.telemetry``, ``docs/architecture.md``): inertial x forward, y left,
z **up**; body x forward, y left, z up (FLU); Euler angles roll φ, pitch θ, yaw ψ,
Z-Y-X order (R = Rz(ψ) Ry(θ) Rx(φ)).

MAVLink: inertial North-East-Down with North = the paper's x; body
Forward-Right-Down; Euler angles and quaternions in the same Z-Y-X (3-2-1) order.

Both frame pairs differ by the same half turn about x, T = diag(1, −1, −1), so

* position and velocity: north = x, east = −y, down = −z;
* R_FRD = T R_FLU T, and since T Rz(ψ) T = Rz(−ψ), T Ry(θ) T = Ry(−θ),
  T Rx(φ) T = Rx(φ): roll_frd = φ, pitch_frd = −θ, yaw_frd = −ψ, exactly (and the
  Euler rates likewise);
* quaternions are built from the FRD Euler angles, ordered (w, x, y, z).

All functions are pure; angles in rad, lengths in m.
"""

from __future__ import annotations

import math

#: A quaternion ``(w, x, y, z)``.
Quaternion = tuple[float, float, float, float]
#: Three floats: a vector or an Euler triple.
Triple = tuple[float, float, float]

#: Earth radius of the flat-earth approximation, m (WGS-84 equatorial radius).
EARTH_RADIUS_M = 6378137.0
#: A setpoint quaternion is accepted if its norm is within this of 1 (then normalised).
QUATERNION_NORM_TOLERANCE = 1e-2


def ned_from_paper(x: float, y: float, z: float) -> Triple:
    """Paper (x fwd, y left, z up) → NED: ``(x, −y, −z)``; positions or velocities.

    Examples
    --------
    >>> ned_from_paper(1.0, 2.0, 3.0)
    (1.0, -2.0, -3.0)
    """
    return (x, -y, -z)


def paper_from_ned(north: float, east: float, down: float) -> Triple:
    """NED → paper: ``(north, −east, −down)`` (the inverse of :func:`ned_from_paper`)."""
    return (north, -east, -down)


def z_up_from_down(down_m: float) -> float:
    """A NED ``z`` (down, m) as the paper's z (up, m)."""
    return -down_m


def frd_euler_from_paper(roll: float, pitch: float, yaw: float) -> Triple:
    """Paper FLU Euler angles (or Euler rates) → FRD: ``(φ, −θ, −ψ)``."""
    return (roll, -pitch, -yaw)


def paper_euler_from_frd(roll: float, pitch: float, yaw: float) -> Triple:
    """FRD Euler angles (or rates) → paper FLU: ``(φ, −θ, −ψ)`` (its own inverse)."""
    return (roll, -pitch, -yaw)


def wrap_pi(angle: float) -> float:
    """``angle`` wrapped to [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> Quaternion:
    """Z-Y-X Euler angles (rad) → unit quaternion ``(w, x, y, z)``.

    Examples
    --------
    >>> [round(c, 6) for c in quaternion_from_euler(0.0, 0.0, math.pi / 2)]
    [0.707107, 0.0, 0.0, 0.707107]
    """
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def euler_from_quaternion(q: Quaternion) -> Triple:
    """Unit quaternion ``(w, x, y, z)`` → Z-Y-X Euler angles (roll, pitch, yaw), rad.

    Pitch is in [−π/2, π/2], roll and yaw in (−π, π]; at pitch ±π/2 (gimbal lock)
    roll and yaw are not unique and this returns one valid pair.
    """
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def normalized_quaternion(q: tuple[float, ...], tolerance: float = QUATERNION_NORM_TOLERANCE
                          ) -> Quaternion | None:
    """``q`` scaled to unit norm, or None if it has a non-finite component or its norm
    is not within ``tolerance`` of 1 (a setpoint that is probably not a rotation)."""
    if len(q) != 4 or not all(math.isfinite(c) for c in q):
        return None
    norm = math.sqrt(sum(c * c for c in q))
    if not abs(norm - 1.0) <= tolerance:
        return None
    w, x, y, z = (c / norm for c in q)
    return (w, x, y, z)


def frd_quaternion_from_paper(roll: float, pitch: float, yaw: float) -> Quaternion:
    """Paper FLU attitude → MAVLink's FRD/NED quaternion ``(w, x, y, z)``."""
    return quaternion_from_euler(*frd_euler_from_paper(roll, pitch, yaw))


def paper_euler_from_frd_quaternion(q: Quaternion) -> Triple:
    """MAVLink FRD/NED quaternion (unit, ``(w, x, y, z)``) → paper (φ, θ, ψ), rad."""
    return paper_euler_from_frd(*euler_from_quaternion(q))


def heading_cdeg(yaw_frd_rad: float) -> int:
    """Compass heading (FRD yaw, clockwise from north) in centidegrees, 0..35999."""
    if not math.isfinite(yaw_frd_rad):
        return 0
    return round(math.degrees(math.fmod(yaw_frd_rad, 2.0 * math.pi)) * 100.0) % 36000


def global_from_local(north_m: float, east_m: float, up_m: float,
                      home: tuple[float, float, float]) -> Triple:
    """Local NE offsets and height above home → (lat deg, lon deg, alt m AMSL).

    Flat-earth (equirectangular) approximation about ``home = (lat_deg, lon_deg,
    alt_m)``: dlat = north / R, dlon = east / (R cos lat_home), with R =
    :data:`EARTH_RADIUS_M`; good to millimetres over the emulator's few hundred metres.
    """
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(north_m / EARTH_RADIUS_M)
    coslat = max(math.cos(math.radians(lat0)), 1e-9)
    lon = lon0 + math.degrees(east_m / (EARTH_RADIUS_M * coslat))
    return (lat, lon, alt0 + up_m)


def local_from_global(lat_deg: float, lon_deg: float, alt_m: float,
                      home: tuple[float, float, float]) -> Triple:
    """(lat deg, lon deg, alt m AMSL) → local (north m, east m, up m) about ``home``.

    The inverse of :func:`global_from_local` (the same flat-earth approximation about
    ``home = (lat_deg, lon_deg, alt_m)``): north = R dlat, east = R cos(lat_home) dlon,
    up = alt − alt_home. The longitude difference is wrapped to [−180°, 180°), so a
    point just across the antimeridian is near, not a world away.

    Examples
    --------
    >>> home = (47.397742, 8.545594, 488.0)
    >>> n, e, u = local_from_global(*global_from_local(10.0, -20.0, 5.0, home), home)
    >>> round(n, 6), round(e, 6), round(u, 6)
    (10.0, -20.0, 5.0)
    """
    lat0, lon0, alt0 = home
    north = math.radians(lat_deg - lat0) * EARTH_RADIUS_M
    dlon = (lon_deg - lon0 + 180.0) % 360.0 - 180.0
    coslat = max(math.cos(math.radians(lat0)), 1e-9)
    east = math.radians(dlon) * EARTH_RADIUS_M * coslat
    return (north, east, alt_m - alt0)


def north_east_from_heading(forward: float, right: float, yaw_frd_rad: float) -> tuple[float, float]:
    """A horizontal vector along the heading (forward, right) → (north, east).

    MAVLink's BODY_NED / BODY_OFFSET_NED frames: rotated about the vertical by the FRD
    yaw (clockwise from north, rad) only, so a level forward offset stays level whatever
    the vehicle's roll and pitch.

    Examples
    --------
    >>> [round(c, 9) for c in north_east_from_heading(1.0, 0.0, math.pi / 2)]  # facing east
    [0.0, 1.0]
    """
    c, s = math.cos(yaw_frd_rad), math.sin(yaw_frd_rad)
    return (c * forward - s * right, s * forward + c * right)
