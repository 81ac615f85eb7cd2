"""The firmware mixer: desired thrust and moments ``U`` to rotor-speed commands (eq 29).

Eq 29 inverts the allocation of eq 28 (:meth:`plant.airframe.Airframe.allocation_matrix`).
The paper prints the moment columns of eq 29 as ``1/(2b)``; the exact inverse of eq 28 is
``1/(2lb)`` (the arm length l is missing in print, a typo: with l = 0.2 m the printed
matrix is not the inverse). This module uses the exact inverse, so mixing and the plant's
eq 28 round-trip.

Saturation priority
-------------------
Rotors can only produce ``Ω² ∈ [omega_min², omega_max²]``. When the unconstrained
solution of eq 29 leaves that range the mixer gives up, in this order (PX4-style,
"airmode off"), only as much as needed:

1. **Roll and pitch moments U2, U3 are kept first**: they stabilise the vehicle. They are
   reduced only if their differential alone does not fit in the rotor range at any
   collective, and then scaled together (the direction of the tilt moment is kept).
2. **Collective thrust U1 second**: the common part of all four rotors is shifted by the
   least amount that makes room for the roll/pitch differential: lowered near full
   throttle, raised near zero throttle.
3. **Yaw moment U4 last**: it is the weakest axis (``d ≪ l b``) and the least critical,
   so it is scaled towards zero (sign kept) by the largest factor in ``[0, 1]`` that
   keeps every rotor in range with 1 and 2 fixed. Collective thrust is never traded
   for yaw.

``MixResult.u_achieved`` reports the wrench the clipped rotors actually produce (eq 28),
which a controller can use to stop integral windup (ArduPilot ``limit`` flag).

Implementation
--------------
The mixer runs once per firmware tick on four numbers, so it works on plain floats
(numpy's per-call overhead would be most of its cost); the matrix of
:func:`allocation_inverse` is built from the same precomputed constants. :class:`Mixer`
holds one airframe's constants and returns the commands as tuples (what the control
core reads each tick); :func:`mix` wraps the same solution in a :class:`MixResult`,
which holds tuples and offers read-only ndarrays built on first access.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from math import isfinite, sqrt
from typing import NamedTuple

import numpy as np

from plant.airframe import Airframe
from plant.vector import Vector4, four_finite


@dataclass(frozen=True)
class MixResult:
    """Output of :func:`mix`, rotor order 1 … 4 (eq 28).

    The three vectors are stored as tuples of floats (cheap to build, to index and to
    iterate in the firmware's tick); the properties :attr:`omega_cmd_radps`,
    :attr:`omega_sq` and :attr:`u_achieved` give them as read-only ndarrays, each built
    on first access and then kept.

    Parameters
    ----------
    omega_cmd_tuple : tuple of 4 float
        Rotor-speed commands Ω_cmd,i = sqrt(Ω_i²), rad/s, inside the airframe's range.
    omega_sq_tuple : tuple of 4 float
        Squared rotor speeds Ω_i², rad²/s², inside ``[omega_min², omega_max²]``.
    saturated : bool
        True if the unconstrained eq-29 solution left the rotor range, so the saturation
        priority (module docstring) was applied and ``u_achieved`` differs from the demand.
    u_achieved_tuple : tuple of 4 float
        Wrench ``[U1, U2, U3, U4]`` (N, N m, N m, N m) that ``omega_sq`` produces (eq 28).
    """

    omega_cmd_tuple: Vector4
    omega_sq_tuple: Vector4
    saturated: bool
    u_achieved_tuple: Vector4

    @property
    def omega_cmd_radps(self) -> np.ndarray:
        """``omega_cmd_tuple`` as a read-only ndarray, shape (4,), rad/s."""
        return self._array("omega_cmd_tuple")

    @property
    def omega_sq(self) -> np.ndarray:
        """``omega_sq_tuple`` as a read-only ndarray, shape (4,), rad²/s²."""
        return self._array("omega_sq_tuple")

    @property
    def u_achieved(self) -> np.ndarray:
        """``u_achieved_tuple`` as a read-only ndarray, shape (4,), N and N m."""
        return self._array("u_achieved_tuple")

    def _array(self, name: str) -> np.ndarray:
        # Kept in the instance dict under a non-field key, as functools.cached_property
        # does (its per-instance lock costs more than the array on Python 3.11).
        cache = self.__dict__
        key = "_array_" + name
        a: np.ndarray | None = cache.get(key)
        if a is None:
            a = np.array(cache[name])
            a.setflags(write=False)
            cache[key] = a
        return a


class _MixConstants(NamedTuple):
    """The airframe's numbers as :func:`mix` uses them, computed once per airframe."""

    inv_4b: float  #: 1/(4b), eq 29 column U1, 1/(N s²)
    inv_2lb: float  #: 1/(2lb), eq 29 columns U2, U3 (arm length restored), 1/(N m s²)
    inv_4d: float  #: 1/(4d), eq 29 column U4, 1/(N m s²)
    b: float  #: eq 28, N s²
    lb: float  #: eq 28, N m s²
    d: float  #: eq 28, N m s²
    lo: float  #: omega_min², rad²/s²
    hi: float  #: omega_max², rad²/s²


@lru_cache(maxsize=16)
def _constants(airframe: Airframe) -> _MixConstants:
    b, d = airframe.thrust_factor_b, airframe.drag_factor_d
    lb = airframe.arm_length_m * b
    return _MixConstants(
        1 / (4 * b), 1 / (2 * lb), 1 / (4 * d), b, lb, d, airframe.omega_sq_min, airframe.omega_sq_max
    )


@lru_cache(maxsize=16)
def _inverse(airframe: Airframe) -> np.ndarray:
    c = _constants(airframe)
    i4b, i2lb, i4d = c.inv_4b, c.inv_2lb, c.inv_4d
    inv = np.array(
        [
            [i4b, 0.0, -i2lb, i4d],
            [i4b, -i2lb, 0.0, -i4d],
            [i4b, 0.0, i2lb, i4d],
            [i4b, i2lb, 0.0, -i4d],
        ]
    )
    inv.setflags(write=False)
    return inv


def allocation_inverse(airframe: Airframe) -> np.ndarray:
    """The exact inverse of eq 28: eq 29 with the arm length restored in the moment columns.

    Parameters
    ----------
    airframe : Airframe
        Supplies b, d and l.

    Returns
    -------
    ndarray, shape (4, 4)
        Read-only matrix mapping ``[U1, U2, U3, U4]`` (N, N m) to ``[Ω1², …, Ω4²]``
        (rad²/s²): ``Ω1² = U1/4b − U3/2lb + U4/4d``, ``Ω2² = U1/4b − U2/2lb − U4/4d``,
        ``Ω3² = U1/4b + U3/2lb + U4/4d``, ``Ω4² = U1/4b + U2/2lb − U4/4d``.
    """
    return _inverse(airframe)


def mix(u: np.ndarray | Sequence[float], airframe: Airframe) -> MixResult:
    """Rotor-speed commands for a desired wrench, eq 29 with saturation priority.

    Parameters
    ----------
    u : array_like, shape (4,)
        Desired ``[U1, U2, U3, U4]``: total thrust along body z (N) and roll, pitch, yaw
        moments about body x, y, z (N m), eq 26-27.
    airframe : Airframe
        Supplies b, d, l and the rotor speed range.

    Returns
    -------
    MixResult
        Exactly eq 29 if it fits in the rotor range (``saturated`` False); otherwise the
        priority of the module docstring: roll/pitch, then collective, then yaw.

    Raises
    ------
    SimulationError
        If ``u`` is not four finite numbers (the firmware treats this as a failsafe).

    Examples
    --------
    >>> from plant.airframe import load_airframe
    >>> af = load_airframe()
    >>> r = mix([af.hover_thrust_n, 0.0, 0.0, 0.0], af)
    >>> r.saturated, r.omega_cmd_radps.round(1).tolist()
    (False, [306.6, 306.6, 306.6, 306.6])
    >>> r = mix([af.hover_thrust_n, 0.0, 0.0, 1.0], af)   # far more yaw than rotors allow
    >>> r.saturated, r.u_achieved.round(4).tolist()
    (True, [11.772, 0.0, 0.0, 0.2821])
    """
    u1, u2, u3, u4 = _demand(u)
    return MixResult(*_mixer(airframe).solve(u1, u2, u3, u4))


class Mixer:
    """:func:`mix` for one airframe, its constants looked up once: the control core's mixer.

    :meth:`solve` takes the four components of ``U`` as numbers and returns the fields of
    a :class:`MixResult` as a tuple (no object per tick: the core reads the commands and the
    flag straight from it).

    Parameters
    ----------
    airframe : Airframe
        Supplies b, d, l and the rotor speed range.
    """

    __slots__ = ("_c", "airframe")

    def __init__(self, airframe: Airframe) -> None:
        self.airframe = airframe
        # A plain tuple, unpacked once a call: a NamedTuple's field lookup is not specialised by
        # the interpreter and cost as much as the eq-29 arithmetic.
        self._c = tuple(_constants(airframe))

    def solve(self, u1: float, u2: float, u3: float, u4: float) -> tuple[Vector4, Vector4, bool, Vector4]:
        """Eq 29 with saturation priority for ``U = [u1, u2, u3, u4]`` (N, N m, N m, N m).

        Returns
        -------
        tuple
            ``(omega_cmd, omega_sq, saturated, u_achieved)``: the fields of the
            :class:`MixResult` of :func:`mix` (rad/s, rad²/s², bool, N and N m).

        Raises
        ------
        SimulationError
            If a component is not finite.
        """
        if not isfinite(u1 + u2 + u3 + u4):  # a finite sum: all finite (else look closer)
            u1, u2, u3, u4 = _demand((u1, u2, u3, u4))
        inv_4b, inv_2lb, inv_4d, b, lb, d, lo, hi = self._c  # _MixConstants order
        # eq 29 (allocation_inverse), row by row. The sums are grouped as numpy's matrix
        # product groups them ((col 1 + col 3) + (col 2 + col 4)), so results equal
        # ``allocation_inverse(af) @ u`` to the last bit.
        collective, roll, pitch, yaw = inv_4b * u1, inv_2lb * u2, inv_2lb * u3, inv_4d * u4
        q1 = (collective - pitch) + yaw
        q2 = collective - (roll + yaw)
        q3 = (collective + pitch) + yaw
        q4 = collective + (roll - yaw)
        saturated = (q1 < lo or q2 < lo or q3 < lo or q4 < lo) or (q1 > hi or q2 > hi or q3 > hi or q4 > hi)
        if saturated:
            q1, q2, q3, q4 = _prioritise(collective, roll, pitch, yaw, lo, hi)
        # eq 28, as ``airframe.allocation_matrix() @ omega_sq`` computes it (products first,
        # the same grouping): a roll or pitch moment that cancels does so exactly in both.
        return (
            (sqrt(q1), sqrt(q2), sqrt(q3), sqrt(q4)),
            (q1, q2, q3, q4),
            saturated,
            (
                (b * q1 + b * q3) + (b * q2 + b * q4),
                lb * q4 - lb * q2,
                lb * q3 - lb * q1,
                (d * q1 + d * q3) - (d * q2 + d * q4),
            ),
        )


@lru_cache(maxsize=16)
def _mixer(airframe: Airframe) -> Mixer:
    return Mixer(airframe)


def _demand(u: np.ndarray | Sequence[float]) -> Vector4:
    """``u`` as four finite floats, or :class:`SimulationError`."""
    return four_finite(u, "mix: U")


def _prioritise(
    collective: float, roll: float, pitch: float, yaw: float, lo: float, hi: float
) -> Vector4:
    """Ω² inside ``[lo, hi]`` by the priority roll/pitch > collective > yaw.

    The arguments are the four eq-29 terms: ``U1/4b``, ``U2/2lb``, ``U3/2lb``, ``U4/4d``.
    The extremes and limits are taken by comparisons, as the builtins ``min`` and ``max``
    take them (the first of equal values, a NaN kept where they keep it), without their
    calls, which cost more than the rest of this function on a saturated tick.
    """
    # The roll/pitch part of each rotor's Ω² (eq 29 columns U2, U3) and the yaw part.
    r1, r2, r3, r4 = -pitch, -roll, pitch, roll
    r_min = r_max = r1
    for r in (r2, r3, r4):
        if r < r_min:
            r_min = r
        if r > r_max:
            r_max = r

    # 1. Roll/pitch: scale the differential down only if it cannot fit at all.
    span = hi - lo
    spread = r_max - r_min
    if spread > span:
        scale = span / spread  # > 0, so the extremes stay the extremes (rounding is monotonic)
        r1, r2, r3, r4 = r1 * scale, r2 * scale, r3 * scale, r4 * scale
        r_min, r_max = r_min * scale, r_max * scale
    # 2. Collective: the nearest value that leaves room for the roll/pitch differential.
    c_lo, c_hi = lo - r_min, hi - r_max
    if c_lo >= c_hi:
        c = 0.5 * (c_lo + c_hi)
    else:  # min(max(collective, c_lo), c_hi)
        c = c_lo if c_lo > collective else collective
        c = c_hi if c_hi < c else c
    b1, b2, b3, b4 = c + r1, c + r2, c + r3, c + r4
    # 3. Yaw: the largest scale in [0, 1] that keeps every rotor in range; rotors 1, 3 take +yaw,
    # 2, 4 take -yaw.
    k = 1.0
    if yaw > 0.0:
        for limit in ((hi - b1) / yaw, (lo - b2) / -yaw, (hi - b3) / yaw, (lo - b4) / -yaw):
            if limit < k:
                k = limit
    elif yaw < 0.0:
        for limit in ((lo - b1) / yaw, (hi - b2) / -yaw, (lo - b3) / yaw, (hi - b4) / -yaw):
            if limit < k:
                k = limit
    if 0.0 > k:
        k = 0.0
    q1, q2, q3, q4 = b1 + k * yaw, b2 - k * yaw, b3 + k * yaw, b4 - k * yaw
    return (
        lo if q1 < lo else hi if q1 > hi else q1,  # clip to [lo, hi]
        lo if q2 < lo else hi if q2 > hi else q2,
        lo if q3 < lo else hi if q3 > hi else q3,
        lo if q4 < lo else hi if q4 > hi else q4,
    )
