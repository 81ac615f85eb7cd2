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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from plant.airframe import Airframe
from plant.errors import SimulationError


@dataclass(frozen=True)
class MixResult:
    """Output of :func:`mix`; arrays are read-only, rotor order 1 … 4 (eq 28).

    Parameters
    ----------
    omega_cmd_radps : ndarray, shape (4,)
        Rotor-speed commands Ω_cmd,i = sqrt(Ω_i²), rad/s, inside the airframe's range.
    omega_sq : ndarray, shape (4,)
        Squared rotor speeds Ω_i², rad²/s², inside ``[omega_min², omega_max²]``.
    saturated : bool
        True if the unconstrained eq-29 solution left the rotor range, so the saturation
        priority (module docstring) was applied and ``u_achieved`` differs from the demand.
    u_achieved : ndarray, shape (4,)
        Wrench ``[U1, U2, U3, U4]`` (N, N m, N m, N m) that ``omega_sq`` produces (eq 28).
    """

    omega_cmd_radps: np.ndarray
    omega_sq: np.ndarray
    saturated: bool
    u_achieved: np.ndarray


@lru_cache(maxsize=16)
def _inverse(airframe: Airframe) -> np.ndarray:
    b, d, lb = airframe.thrust_factor_b, airframe.drag_factor_d, airframe.arm_length_m
    lb *= b
    inv = np.array(
        [
            [1 / (4 * b), 0.0, -1 / (2 * lb), 1 / (4 * d)],
            [1 / (4 * b), -1 / (2 * lb), 0.0, -1 / (4 * d)],
            [1 / (4 * b), 0.0, 1 / (2 * lb), 1 / (4 * d)],
            [1 / (4 * b), 1 / (2 * lb), 0.0, -1 / (4 * d)],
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


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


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
    try:
        want = np.asarray(u, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SimulationError(f"mix: U is not numeric: {u!r}") from exc
    if want.shape != (4,):
        raise SimulationError(f"mix: U must have shape (4,), got {want.shape}")
    if not np.isfinite(want).all():
        raise SimulationError(f"mix: U must be finite, got {want.tolist()}")

    inv = _inverse(airframe)
    lo, hi = airframe.omega_sq_min, airframe.omega_sq_max
    sq = inv @ want
    saturated = bool(sq.min() < lo or sq.max() > hi)
    if saturated:
        sq = _prioritise(want, inv, lo, hi)
    return MixResult(
        omega_cmd_radps=_readonly(np.sqrt(sq)),
        omega_sq=_readonly(sq),
        saturated=saturated,
        u_achieved=_readonly(airframe.allocation_matrix() @ sq),
    )


def _prioritise(want: np.ndarray, inv: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Ω² inside ``[lo, hi]`` by the priority roll/pitch > collective > yaw."""
    collective = inv[0, 0] * want[0]  # the U1 column of eq 29 is uniform: 1/(4b)
    rp = inv[:, 1] * want[1] + inv[:, 2] * want[2]
    yaw = inv[:, 3] * want[3]

    # 1. Roll/pitch: scale the differential down only if it cannot fit at all.
    span = hi - lo
    spread = float(rp.max() - rp.min())
    if spread > span:
        rp = rp * (span / spread)
    # 2. Collective: the nearest value that leaves room for the roll/pitch differential.
    c_lo, c_hi = lo - float(rp.min()), hi - float(rp.max())
    c = 0.5 * (c_lo + c_hi) if c_lo >= c_hi else min(max(collective, c_lo), c_hi)
    base = c + rp
    # 3. Yaw: the largest scale in [0, 1] that keeps every rotor in range.
    k = 1.0
    for b_i, y_i in zip(base.tolist(), yaw.tolist(), strict=True):
        if y_i > 0.0:
            k = min(k, (hi - b_i) / y_i)
        elif y_i < 0.0:
            k = min(k, (lo - b_i) / y_i)
    k = max(k, 0.0)
    return np.clip(base + k * yaw, lo, hi)
