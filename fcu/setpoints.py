"""What a flight mode or a ground station asks of the vehicle: the setpoint vocabulary.

Pure Python (no NumPy), so the MAVLink bridge builds these from the wire without importing
the firmware's numerical stack. Frame: the paper's (see :mod:`plant.state`): x forward
(north at yaw 0), y left (west), z up, from the take-off origin; angles roll φ, pitch θ,
yaw ψ (rad, counter-clockwise about z up). A field that is ``None`` is not given: the
mode keeps (holds) that quantity, as PX4 does for a NaN or masked field.

* :class:`Target`: for the outer loop (position → velocity → attitude/thrust,
  :mod:`fcu.guidance`): position and/or velocity per axis, and yaw or yaw rate.
* :class:`AttitudeTarget`: straight to the paper's attitude laws (OFFBOARD attitude):
  an attitude and/or body rates, and an optional collective thrust.
* :class:`Sticks`: one MANUAL_CONTROL sample, normalised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


def _all_finite_or_none(obj: object) -> bool:
    for f in fields(obj):  # type: ignore[arg-type]
        v = getattr(obj, f.name)
        if v is None:
            continue
        values = v if isinstance(v, tuple) else (v,)
        if not all(isinstance(c, (int, float)) and math.isfinite(c) for c in values):
            return False
    return True


@dataclass(frozen=True, slots=True)
class Target:
    """A position and/or velocity target for the outer loop (paper frame, from the origin).

    Per axis group: a position (``x_m``/``y_m``, ``z_m``) is flown to within the speed and
    acceleration limits; a velocity alone (``vx_mps``/``vy_mps``, ``vz_mps``) is flown as
    a velocity; with both, the velocity is the feed-forward along the way; with neither,
    the vehicle brakes and holds where it stops. x and y are given together or not at all.

    Attributes
    ----------
    x_m, y_m, z_m : float or None
        Position, m (z up, above the origin).
    vx_mps, vy_mps, vz_mps : float or None
        Velocity, m/s (vz up).
    yaw_rad : float or None
        Heading ψ, rad (counter-clockwise from x).
    yaw_rate_radps : float or None
        Yaw rate ψ̇, rad/s (used when ``yaw_rad`` is None).
    """

    x_m: float | None = None
    y_m: float | None = None
    z_m: float | None = None
    vx_mps: float | None = None
    vy_mps: float | None = None
    vz_mps: float | None = None
    yaw_rad: float | None = None
    yaw_rate_radps: float | None = None

    def valid(self) -> bool:
        """Every given field finite, and x/y (and vx/vy) given in pairs."""
        return (_all_finite_or_none(self) and (self.x_m is None) == (self.y_m is None)
                and (self.vx_mps is None) == (self.vy_mps is None))


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """An OFFBOARD attitude setpoint (SET_ATTITUDE_TARGET), paper frame.

    Attributes
    ----------
    attitude_rad : tuple of 3 float or None
        Roll φ, pitch θ, yaw ψ, rad; None: attitude not given (rates only).
    rates_radps : tuple of 3 float or None
        Euler rates φ̇, θ̇, ψ̇ (rad/s); with no attitude they move the attitude setpoint
        (the paper's attitude laws fly it), with one they are ignored.
    thrust : float or None
        Collective thrust command in [0, 1], the normalised rotor speed
        (:func:`fcu.control.thrust_from_command`); None: altitude is held by the paper's
        z law on the latest z target (or the altitude at OFFBOARD entry).
    """

    attitude_rad: tuple[float, float, float] | None = None
    rates_radps: tuple[float, float, float] | None = None
    thrust: float | None = None

    def valid(self) -> bool:
        """Finite fields, something given, thrust within [0, 1]."""
        return (_all_finite_or_none(self) and (self.attitude_rad is not None or self.rates_radps is not None)
                and (self.thrust is None or 0.0 <= self.thrust <= 1.0))


@dataclass(frozen=True, slots=True)
class Sticks:
    """One MANUAL_CONTROL sample, normalised (PX4's stick convention, mode 2).

    Attributes
    ----------
    pitch : float
        Pitch stick, [-1, 1], +1 forward (MANUAL_CONTROL x / 1000).
    roll : float
        Roll stick, [-1, 1], +1 right (y / 1000).
    throttle : float
        Throttle stick, [0, 1], 0.5 centre (z / 1000).
    yaw : float
        Yaw stick, [-1, 1], +1 clockwise seen from above (r / 1000).
    """

    pitch: float
    roll: float
    throttle: float
    yaw: float

    def valid(self) -> bool:
        """Finite and within the ranges above."""
        return (_all_finite_or_none(self) and -1.0 <= self.pitch <= 1.0 and -1.0 <= self.roll <= 1.0
                and 0.0 <= self.throttle <= 1.0 and -1.0 <= self.yaw <= 1.0)
