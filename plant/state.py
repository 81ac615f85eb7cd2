"""The quadcopter's 16-entry state vector: its layout, named indices and named view.

This module is the one place that knows which entry of the state is which; every
other module indexes the vector through :class:`StateIndex` and the slices below, or
reads :class:`QuadState` by field name. It is pure Python (no NumPy; it imports only
:mod:`plant.axes`), so the telemetry side can import it without the numerical stack.

Frames (the paper's §2 convention, see :mod:`plant.quadcopter`): inertial frame E with
x forward, y left, **z up** (the ground is ``z = 0``); Euler angles roll φ (about x),
pitch θ (about y), yaw ψ (about z); the Euler rates stand in for the body rates
p, q, r (eq 6).

Layout (:data:`N_STATES` entries)
---------------------------------
====== ==================================== ======== =========================
index  component                            unit     :class:`StateIndex`
====== ==================================== ======== =========================
0-2    position x, y, z in E                 m        ``X_M`` … ``Z_M``
3-5    velocity ẋ, ẏ, ż in E                 m/s      ``VX_MPS`` … ``VZ_MPS``
6-8    roll φ, pitch θ, yaw ψ                rad      ``ROLL_RAD`` … ``YAW_RAD``
9-11   Euler rates φ̇, θ̇, ψ̇                  rad/s    ``ROLL_RATE_RADPS`` …
12-15  rotor speeds Ω1 … Ω4 (>= 0)           rad/s    ``ROTOR1_RADPS`` …
====== ==================================== ======== =========================

The first :data:`N_RIGID` entries are the rigid-body state. The name of each of those
twelve members, in lower case, is the :class:`QuadState` field holding that entry
(:data:`SCALAR_FIELDS`); the four rotor speeds are its ``rotor_radps`` tuple.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from operator import attrgetter
from types import MappingProxyType

from plant.axes import Axis


class StateIndex(IntEnum):
    """Index of each entry of the state vector (module docstring: units and frames)."""

    X_M = 0
    Y_M = 1
    Z_M = 2
    VX_MPS = 3
    VY_MPS = 4
    VZ_MPS = 5
    ROLL_RAD = 6
    PITCH_RAD = 7
    YAW_RAD = 8
    ROLL_RATE_RADPS = 9
    PITCH_RATE_RADPS = 10
    YAW_RATE_RADPS = 11
    ROTOR1_RADPS = 12
    ROTOR2_RADPS = 13
    ROTOR3_RADPS = 14
    ROTOR4_RADPS = 15


#: Number of entries of the full state vector (rigid body + 4 rotor speeds).
N_STATES = len(StateIndex)
#: Position x, y, z in E, m.
POSITION = slice(StateIndex.X_M, StateIndex.Z_M + 1)
#: Velocity ẋ, ẏ, ż in E, m/s.
VELOCITY = slice(StateIndex.VX_MPS, StateIndex.VZ_MPS + 1)
#: Euler angles φ, θ, ψ, rad.
ATTITUDE = slice(StateIndex.ROLL_RAD, StateIndex.YAW_RAD + 1)
#: Euler rates φ̇, θ̇, ψ̇, rad/s.
RATES = slice(StateIndex.ROLL_RATE_RADPS, StateIndex.YAW_RATE_RADPS + 1)
#: Number of entries of the rigid-body state (everything before the rotor speeds).
N_RIGID = int(StateIndex.ROTOR1_RADPS)
#: Rotor speeds Ω1 … Ω4, rad/s.
ROTORS = slice(N_RIGID, N_STATES)
#: The rigid-body entries: position, velocity, angles and rates.
RIGID_BODY = slice(0, N_RIGID)

#: Per axis, the indices of its value and its rate: the angle (rad) and Euler rate (rad/s)
#: for roll, pitch and yaw, the height z (m, up) and vertical speed ż (m/s) for z.
AXIS_STATE_INDEX: Mapping[Axis, tuple[StateIndex, StateIndex]] = MappingProxyType({
    Axis.ROLL: (StateIndex.ROLL_RAD, StateIndex.ROLL_RATE_RADPS),
    Axis.PITCH: (StateIndex.PITCH_RAD, StateIndex.PITCH_RATE_RADPS),
    Axis.YAW: (StateIndex.YAW_RAD, StateIndex.YAW_RATE_RADPS),
    Axis.Z: (StateIndex.Z_M, StateIndex.VZ_MPS),
})
#: Indices of the paper's eq-38 state ``[z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇]``, in that order.
EQ38_STATE_INDICES: tuple[int, ...] = tuple(
    int(i) for axis in (Axis.Z, Axis.ROLL, Axis.PITCH, Axis.YAW) for i in AXIS_STATE_INDEX[axis])

#: The :class:`QuadState` field of each rigid-body entry, in state-vector order.
SCALAR_FIELDS: tuple[str, ...] = tuple(i.name.lower() for i in StateIndex if i < N_RIGID)


@dataclass(frozen=True)
class QuadState:
    """The vehicle state as named fields, in state-vector order (module docstring layout).

    Parameters
    ----------
    x_m, y_m, z_m : float
        Position of the centre of gravity in the inertial frame E (z up), m.
    vx_mps, vy_mps, vz_mps : float
        Velocity in E, m/s.
    roll_rad, pitch_rad, yaw_rad : float
        Euler angles φ, θ, ψ (eq 1-4), rad.
    roll_rate_radps, pitch_rate_radps, yaw_rate_radps : float
        Euler rates φ̇, θ̇, ψ̇, rad/s (used as body rates p, q, r, eq 6).
    rotor_radps : tuple of 4 float
        Rotor speeds Ω1 … Ω4, rad/s.

    The default is the vehicle at rest at the origin with the rotors stopped.
    """

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    vz_mps: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    roll_rate_radps: float = 0.0
    pitch_rate_radps: float = 0.0
    yaw_rate_radps: float = 0.0
    rotor_radps: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


_SCALARS = attrgetter(*SCALAR_FIELDS)
# The rotor indices as plain ints: an IntEnum member lookup goes through the metaclass
# (~75 ns each), and the plant builds a state every step.
_R1, _R2, _R3, _R4 = (int(StateIndex.ROTOR1_RADPS), int(StateIndex.ROTOR2_RADPS),
                      int(StateIndex.ROTOR3_RADPS), int(StateIndex.ROTOR4_RADPS))


def state_from_values(v: Sequence[float]) -> QuadState:
    """The :class:`QuadState` of 16 floats in state-vector order, without the dataclass ``__init__``.

    The generated ``__init__`` of a frozen dataclass sets its 13 fields one by one through
    ``object.__setattr__``, about 2 µs per call, a fifth of a plant step. Filling the
    instance dictionary directly gives the same (equal, frozen) object in a third of that.
    ``tests/plant/test_state.py`` checks that :data:`SCALAR_FIELDS` are the fields.

    Examples
    --------
    >>> state_from_values([float(i) for i in range(16)]).pitch_rate_radps
    10.0
    """
    state = object.__new__(QuadState)
    f = state.__dict__
    f.update(zip(SCALAR_FIELDS, v, strict=False))  # the first N_RIGID values: zip stops at the names
    f["rotor_radps"] = (v[_R1], v[_R2], v[_R3], v[_R4])
    return state


def state_values(state: QuadState) -> list[float]:
    """The 16 entries of ``state`` in state-vector order: the inverse of :func:`state_from_values`.

    Examples
    --------
    >>> state_values(QuadState(z_m=2.0, rotor_radps=(1.0, 2.0, 3.0, 4.0)))[StateIndex.Z_M:]
    [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]
    """
    return [*_SCALARS(state), *state.rotor_radps]
